//! End to end, in lockstep: the plant and every service on one in-process session, the
//! paper's tasks, measured from the plant's ground truth.

use dom_cli::report::RunReport;
use dom_cli::run::{run_embedded, RunConfig};
use dom_proto::msg::Phase;
use dom_proto::scenario::{ClockKind, ControllerKind};
use dom_tests::scenario;

async fn run(name: &str, controller: ControllerKind) -> RunReport {
    let seed = scenario(name).run.seed;
    run_seed(name, controller, seed).await
}

async fn run_seed(name: &str, controller: ControllerKind, seed: u64) -> RunReport {
    let s = scenario(name);
    let cfg = RunConfig::new(s, controller, ClockKind::Lockstep, seed);
    let r = run_embedded(&cfg)
        .await
        .unwrap_or_else(|e| panic!("{name}: {e:#}"));
    assert!(
        r.service_errors.is_empty(),
        "{name}: {:?}",
        r.service_errors
    );
    eprintln!("{}", r.summary());
    r
}

fn assert_clean_success(r: &RunReport) {
    assert!(r.success, "{}", r.summary());
    assert_eq!(r.final_phase, Some(Phase::Succeeded), "{}", r.message);
    assert_eq!(r.ee_obstacle_contacts, 0, "{}", r.summary());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn single_point_gets_stuck_plans_an_ee_path_and_succeeds() {
    // The scenario's own seed, the README's first example: the sheet hanging below the
    // grasp must be carried clear of E1 by σ_EE (regulation's ee_path module docs).
    let r = run("single-point", ControllerKind::Pathset).await;
    assert_clean_success(&r);
    assert!(
        r.stuck_events >= 1,
        "the stuck → σ_EE → resume sequence did not happen"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn same_seed_same_run() {
    let a = run("single-point", ControllerKind::Pathset).await;
    let b = run("single-point", ControllerKind::Pathset).await;
    assert_eq!(a.duration_s, b.duration_s);
    assert_eq!(a.final_feature_error, b.final_feature_error);
    assert_eq!(a.feedback_paths, b.feedback_paths);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn realtime_clock_runs_on_the_wall_clock() {
    let mut s = scenario("single-point");
    s.run.duration_s = 2.0;
    let cfg = RunConfig::new(s, ControllerKind::Pathset, ClockKind::Realtime, 1);
    let r = run_embedded(&cfg).await.unwrap();
    assert!(r.service_errors.is_empty(), "{:?}", r.service_errors);
    // the camera runs at 30 Hz of wall time; the run ends on the time limit (the plant's
    // clock starts a moment before the driver's stopwatch: allow one camera period)
    assert!(r.wall_s >= 2.0 - 1.0 / 30.0, "{}", r.wall_s);
    let rate = r.frames as f64 / r.duration_s;
    // at most 30 frames per simulated second; under heavy load the plant may publish only
    // the newest of several frames captured in one catch-up step
    assert!(
        (10.0..=31.0).contains(&rate),
        "{} frames in {:.2} s",
        r.frames,
        r.duration_s
    );
    assert_eq!(r.ee_obstacle_contacts, 0);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn box_insertion_succeeds_without_contact() {
    let r = run("box-insertion", ControllerKind::Pathset).await;
    assert_clean_success(&r);
    // the object is led into the box without touching it
    assert!(r.do_obstacle_contact_s == 0.0, "{}", r.summary());
    assert!(r.max_strain < 0.1, "{}", r.summary());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cable_insertion_relaxes_c1_at_the_port_and_goes_in() {
    // §VI-F: the head must enter a 16 px slot where c₁ (15 px) cannot hold; σ_p ends in it
    // without crossing the passage's segment, so only the c₁-infeasible-passage rule
    // (risk::c1_infeasible_segments) relaxes c₁ there (before it, c₁ pushed the head back
    // out of the port until stuck detection sent the arm round a σ_EE detour)
    let r = run("cable-insertion", ControllerKind::Pathset).await;
    assert_clean_success(&r);
    assert!(r.relaxed_s > 0.5, "c₁ was never relaxed: {}", r.summary());
    assert_eq!(r.stuck_events, 0, "{}", r.summary());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bending_move_into_the_box_path_set_succeeds_where_the_baseline_touches() {
    // §VI-D: bend the strip to 100° while its vertex goes into the ⊔ box
    let r = run("bending-move", ControllerKind::Pathset).await;
    assert_clean_success(&r);
    assert!(r.do_obstacle_contact_s == 0.0, "{}", r.summary());
    assert!(r.final_angle_error_deg <= 5.0, "{}", r.summary());
    // the pure deformation controller (eq. 34) drives the strip straight at the box
    let b = run("bending-move", ControllerKind::Baseline).await;
    assert_eq!(b.ee_obstacle_contacts, 0, "{}", b.summary());
    assert!(
        !b.success && b.do_obstacle_contact_s > 1.0,
        "the baseline was expected to touch the box and fail: {}",
        b.summary()
    );
}

/// The last true position of every feedback point, with its distance to its scenario target.
fn final_errors(name: &str, r: &RunReport) -> Vec<(String, dom_proto::Point, f64)> {
    let s = scenario(name);
    let (_, task) = s.closed_loop().expect("a closed-loop scenario");
    r.feedback_paths
        .iter()
        .map(|(id, path)| {
            let end = *path.last().expect("a trajectory");
            let target = task
                .features
                .iter()
                .find_map(|f| match f {
                    dom_proto::scenario::FeatureSpec::Point { point, target } if point == id => {
                        Some(*target)
                    }
                    _ => None,
                })
                .expect("a point target");
            (id.clone(), end, end.dist(target))
        })
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn narrow_passage_sheet_is_squeezed_through_the_wider_gap_where_the_baseline_stops() {
    // §VI-F: the pivot path takes the 110 px gap (E2, E3); the 160 px sheet is squeezed through
    // it with the compression held over the gap and the exit run, and drawn straight out
    // before it turns up to S_d
    let r = run("narrow-passage", ControllerKind::Pathset).await;
    assert_clean_success(&r);
    for (id, end, err) in final_errors("narrow-passage", &r) {
        assert!(end.x > 360.0 + 150.0, "{id} did not get through: {end:?}");
        assert!(err <= 5.0, "{id} ends {err:.1} px from its target");
    }
    // the pure deformation controller pulls straight at the targets, into the obstacles,
    // and stays there; c₂ keeps its end-effectors off them (the README: no end-effector
    // contact with either controller)
    let b = run("narrow-passage", ControllerKind::Baseline).await;
    assert!(!b.success, "{}", b.summary());
    assert_eq!(b.ee_obstacle_contacts, 0, "{}", b.summary());
    for (id, end, _) in final_errors("narrow-passage", &b) {
        assert!(end.x < 360.0, "the baseline's {id} got through: {end:?}");
    }
    assert!(b.do_obstacle_contact_s > 10.0, "{}", b.summary());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn squeeze_sheet_goes_through_the_gap_without_pulling_the_sheet_apart() {
    // two arms pull a 120 px sheet through an 80 px gap, on the scenario's own seed: the path
    // set brings the grasps together through it and the sheet comes out unstretched
    let r = run("squeeze-sheet", ControllerKind::Pathset).await;
    assert_clean_success(&r);
    // every feedback point (only the centre has a target) ends past the gap's far side
    for (id, path) in &r.feedback_paths {
        let end = *path.last().expect("a trajectory");
        assert!(end.x > 340.0, "{id} did not get through: {end:?}");
    }
    assert!(r.max_strain < 0.05, "{}", r.summary());
    // the baseline pulls straight at the targets: through as well on this seed, with the
    // sheet stretched (21 % against 2 %), and no end-effector contact either
    let b = run("squeeze-sheet", ControllerKind::Baseline).await;
    assert_eq!(b.ee_obstacle_contacts, 0, "{}", b.summary());
    assert!(
        b.max_strain > 2.0 * r.max_strain,
        "{} / {}",
        b.summary(),
        r.summary()
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn foam_block_path_set_keeps_clear_and_above_90_degrees_where_the_baseline_touches() {
    // §VI-E: bend the strip to 121° past the foam block, on the scenario's own seed.
    let r = run("foam-block", ControllerKind::Pathset).await;
    assert_clean_success(&r);
    assert_eq!(r.do_obstacle_contact_s, 0.0, "{}", r.summary());
    let bend = r.min_bend_deg.expect("the task has an angle feature");
    assert!(bend >= 90.0, "the strip was over-bent to {bend:.1}°");
    // the pure deformation controller (eq. 34) drags the strip across the block and bends
    // it past the 90° the constraint allows (it has no c₃)
    let b = run("foam-block", ControllerKind::Baseline).await;
    assert_eq!(b.ee_obstacle_contacts, 0, "{}", b.summary());
    assert!(
        !b.success && b.do_obstacle_contact_s > 1.0,
        "the baseline was expected to touch the block and fail: {}",
        b.summary()
    );
    let b_bend = b.min_bend_deg.expect("the task has an angle feature");
    assert!(
        b_bend < 90.0,
        "the baseline was expected to over-bend the strip: {b_bend:.1}°"
    );
}
