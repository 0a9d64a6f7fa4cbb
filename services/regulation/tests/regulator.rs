//! Closed-loop tests of the regulator against the kinematic test plant of `common`.

mod common;

use common::*;
use dom_proto::msg::Phase;
use dom_proto::scenario::{ArmName, ControllerKind, FeatureSpec};
use dom_proto::{PassageCrossing, Point, Scene};
use dom_regulation::{EePathEnd, Event, RegulationError, Regulator};
use nalgebra::DMatrix;

fn point_feature(id: &str, target: Point) -> Vec<FeatureSpec> {
    vec![FeatureSpec::Point {
        point: id.into(),
        target,
    }]
}

/// One arm rigidly holding two points (p at the grasp, q 30 px below it): A = [I; I].
fn two_point_plant(scene: Scene, features: &[FeatureSpec]) -> Plant {
    let r0 = Point::new(80.0, 150.0);
    Plant::new(
        &["p", "q"],
        &[ArmName::Left],
        vec![r0, r0 + Point::new(0.0, 30.0)],
        vec![r0],
        DMatrix::from_row_slice(4, 2, &[1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0]),
        scene,
        features,
    )
}

/// The two-point plant on an open table and a path-set regulator given the straight plan
/// to `sd` (pivot `p` to `sd[0]`, its target).
fn on_a_straight_plan(sd: [Point; 2]) -> (Plant, Regulator) {
    let features = point_feature("p", sd[0]);
    let plant = two_point_plant(Scene::new(640.0, 480.0, vec![]), &features);
    let mut reg = Regulator::new(config(&plant, &features, ControllerKind::Pathset)).unwrap();
    reg.set_plan(straight_plan(&plant.ids, &plant.s(), &sd, "p"))
        .unwrap();
    (plant, reg)
}

fn kinds(log: &[(dom_proto::msg::PerceptionState, dom_regulation::StepOutput)]) -> Vec<String> {
    log.iter()
        .flat_map(|(_, o)| o.events.iter())
        .map(|e| {
            format!("{e:?}")
                .split([' ', '{', '('])
                .next()
                .unwrap_or("")
                .to_string()
        })
        .collect()
}

#[test]
fn exploration_identifies_the_true_jacobian() {
    // Two arms, three points, a coupled A.
    let a = DMatrix::from_row_slice(
        6,
        4,
        &[
            1.0, 0.0, 0.0, 0.0, //
            0.0, 1.0, 0.0, 0.0, //
            0.5, 0.1, 0.5, -0.1, //
            -0.1, 0.5, 0.1, 0.5, //
            0.0, 0.0, 1.0, 0.0, //
            0.0, 0.0, 0.0, 1.0,
        ],
    );
    let features = point_feature("m", Point::new(300.0, 200.0));
    let mut plant = Plant::new(
        &["l", "m", "r"],
        &[ArmName::Left, ArmName::Right],
        vec![
            Point::new(100.0, 200.0),
            Point::new(150.0, 200.0),
            Point::new(200.0, 200.0),
        ],
        vec![Point::new(100.0, 200.0), Point::new(200.0, 200.0)],
        a.clone(),
        Scene::new(640.0, 480.0, vec![]),
        &features,
    );
    let mut reg = Regulator::new(config(&plant, &features, ControllerKind::Pathset)).unwrap();
    let mut k = 0;
    let mut done = None;
    while k < 200 {
        let (_, out) = step(&mut reg, &mut plant, k);
        k += 1;
        if let Some(Event::ExplorationDone { samples }) = out
            .events
            .iter()
            .find(|e| matches!(e, Event::ExplorationDone { .. }))
        {
            done = Some(*samples);
            break;
        }
        assert_eq!(out.status.phase, Phase::Exploring);
        assert!(!out.command.hold);
    }
    assert!(done.is_some_and(|n| n >= 4), "exploration did not finish");
    let j = reg.jacobian().unwrap();
    assert!((j - &a).norm() < 1e-6, "J_d = {j}, A = {a}");
    // The end-effectors came back to where they started.
    assert!(plant.r[0].dist(Point::new(100.0, 200.0)) < 1e-6);
    assert!(plant.r[1].dist(Point::new(200.0, 200.0)) < 1e-6);
    assert_eq!(reg.phase(), Phase::Planning);
}

#[test]
fn broyden_tracks_a_changed_jacobian_along_the_motion() {
    let features = point_feature("p", Point::new(400.0, 150.0));
    let mut plant = two_point_plant(Scene::new(640.0, 480.0, vec![]), &features);
    let mut reg = Regulator::new(config(&plant, &features, ControllerKind::Baseline)).unwrap();
    // Explore with A, then the object becomes stiffer in x for q (A changes).
    let mut k = 0;
    while reg.jacobian().is_none() {
        step(&mut reg, &mut plant, k);
        k += 1;
    }
    let s_now = plant.s();
    plant.s0 = s_now;
    plant.r0 = plant.r.clone();
    plant.a = DMatrix::from_row_slice(4, 2, &[1.0, 0.0, 0.0, 1.0, 0.6, 0.0, 0.0, 1.0]);
    for _ in 0..60 {
        step(&mut reg, &mut plant, k);
        k += 1;
    }
    let j = reg.jacobian().unwrap();
    // The motion is along +x: the x column must have converged to the new one.
    assert!((j[(2, 0)] - 0.6).abs() < 0.02, "J_d = {j}");
    assert!((j[(0, 0)] - 1.0).abs() < 0.02, "J_d = {j}");
}

#[test]
fn tracking_a_straight_path_set_succeeds_with_monotone_tau() {
    let sd = [Point::new(380.0, 260.0), Point::new(380.0, 290.0)];
    let features = point_feature("p", sd[0]);
    let mut plant = two_point_plant(Scene::new(640.0, 480.0, vec![]), &features);
    let mut reg = Regulator::new(config(&plant, &features, ControllerKind::Pathset)).unwrap();
    let plan = straight_plan(&plant.ids, &plant.s(), &sd, "p");
    reg.set_plan(plan).unwrap();
    let log = run(&mut reg, &mut plant, 2000);
    let last = &log.last().unwrap().1;
    assert_eq!(
        last.status.phase,
        Phase::Succeeded,
        "{}",
        last.status.message
    );
    assert!(last.command.hold);
    assert!(last.command.arms.iter().all(|a| a.vel_px_s == Point::ZERO));
    assert!(plant.s()[0].dist(sd[0]) <= 5.0);
    let mut tau = 0.0;
    for (_, o) in &log {
        assert!(o.status.tau_pivot >= tau, "τ went back");
        tau = o.status.tau_pivot;
        assert!(o.command.arms[0].vel_px_s.norm() <= 60.0 + 1e-9);
    }
    let ev = kinds(&log);
    let pos = |name: &str| ev.iter().position(|e| e == name).unwrap_or(usize::MAX);
    assert!(pos("Started") < pos("ExplorationDone"));
    assert!(pos("ExplorationDone") < pos("TrackingStarted"));
    assert!(pos("TrackingStarted") < pos("FineEntered"));
    assert!(pos("FineEntered") < pos("Succeeded") && pos("Succeeded") < usize::MAX);
    // The path was followed: the pivot stayed near its straight path.
    let path = dom_proto::Path::straight(Point::new(80.0, 150.0), sd[0]).unwrap();
    for (st, _) in &log {
        let (_, _, d) = path.project_full(st.points[0].at);
        assert!(d < 10.0, "pivot left its path by {d} px");
    }
}

/// A held estimate (the tracker lost the point and repeats where it was) never ends the task:
/// the pivot is at its target, but success waits for a fresh frame.
#[test]
fn success_waits_for_fresh_feedback_points() {
    let sd = [Point::new(380.0, 260.0), Point::new(380.0, 290.0)];
    let (mut plant, mut reg) = on_a_straight_plan(sd);
    let mut k = 0;
    while k < 2000 && step(&mut reg, &mut plant, k).1.status.phase != Phase::Fine {
        k += 1;
    }
    assert!(
        plant.s()[0].dist(sd[0]) > 5.0,
        "held from before the tolerance"
    );
    plant.held_frames = 2;
    for _ in 0..500 {
        k += 1;
        let (_, out) = step(&mut reg, &mut plant, k);
        assert_eq!(out.status.phase, Phase::Fine, "{}", out.status.message);
    }
    assert!(plant.s()[0].dist(sd[0]) <= 5.0, "{:?}", plant.s()[0]);
    plant.held_frames = 0;
    let (_, out) = step(&mut reg, &mut plant, k + 1);
    assert_eq!(out.status.phase, Phase::Succeeded, "{}", out.status.message);
}

#[test]
fn set_plan_after_exploration_leaves_planning() {
    let sd = [Point::new(200.0, 150.0), Point::new(200.0, 180.0)];
    let features = point_feature("p", sd[0]);
    let mut plant = two_point_plant(Scene::new(640.0, 480.0, vec![]), &features);
    let mut reg = Regulator::new(config(&plant, &features, ControllerKind::Pathset)).unwrap();
    let mut k = 0;
    let mut planning_steps = 0;
    while k < 100 {
        let (_, out) = step(&mut reg, &mut plant, k);
        k += 1;
        if out.status.phase == Phase::Planning {
            assert!(out.command.hold);
            planning_steps += 1;
            if planning_steps == 3 {
                break;
            }
        }
    }
    assert_eq!(planning_steps, 3);
    let bad = straight_plan(&["x".to_string(), "q".to_string()], &plant.s(), &sd, "x");
    assert!(matches!(reg.set_plan(bad), Err(RegulationError::Plan(_))));
    reg.set_plan(straight_plan(&plant.ids, &plant.s(), &sd, "p"))
        .unwrap();
    let (_, out) = step(&mut reg, &mut plant, k);
    assert!(out
        .events
        .iter()
        .any(|e| matches!(e, Event::PlanAccepted { .. })));
    assert!(matches!(out.status.phase, Phase::Tracking | Phase::Fine));
    assert!(!out.command.hold);
}

#[test]
fn a1_is_off_inside_a_risky_segment_and_on_outside() {
    let sd = [Point::new(480.0, 150.0), Point::new(480.0, 180.0)];
    let features = point_feature("p", sd[0]);
    let mut plant = two_point_plant(Scene::new(640.0, 480.0, vec![]), &features);
    let mut reg = Regulator::new(config(&plant, &features, ControllerKind::Pathset)).unwrap();
    let mut plan = straight_plan(&plant.ids, &plant.s(), &sd, "p");
    let pivot = plan.path_set.pivot_path().unwrap().clone();
    let crossing = |tau: f64, width: f64| PassageCrossing {
        passage: 0,
        obstacles: ["a".into(), "b".into()],
        tau,
        point: pivot.point_at(tau),
        width,
    };
    plan.passages = vec![dom_proto::Passage {
        a: "a".into(),
        b: "b".into(),
        a_index: 0,
        b_index: 1,
        segment: dom_proto::Segment::new(Point::new(280.0, 100.0), Point::new(280.0, 130.0)),
        width: 30.0,
    }];
    // One narrow crossing (width 30 ≤ chord 40) and one wide one (width 100 > chord 40).
    plan.crossings = vec![crossing(0.5, 30.0), crossing(0.8, 100.0)];
    plan.chords_px = vec![40.0, 40.0];
    reg.set_plan(plan).unwrap();
    let w = reg.risky_segments().to_vec();
    assert_eq!(w.len(), 1);
    let log = run(&mut reg, &mut plant, 3000);
    assert_eq!(log.last().unwrap().1.status.phase, Phase::Succeeded);
    let (mut saw_off, mut saw_on) = (false, false);
    let mut relaxed = 0.0;
    for (_, o) in log.iter().filter(|(_, o)| {
        matches!(o.status.phase, Phase::Tracking | Phase::Fine)
            && !o.events.iter().any(|e| matches!(e, Event::TrackingStarted))
    }) {
        let inside = w[0].contains(o.status.tau_pivot);
        assert_eq!(o.status.in_risky_segment, inside);
        assert_eq!(
            o.status.activation[0], !inside,
            "a₁ at τ = {}",
            o.status.tau_pivot
        );
        assert!(o.status.activation[1]);
        saw_off |= inside;
        saw_on |= !inside;
        if inside {
            relaxed += DT;
        }
    }
    assert!(saw_off && saw_on);
    let last = &log.last().unwrap().1.status;
    assert!(
        (last.relaxed_s - relaxed).abs() < 2.0 * DT,
        "{} vs {relaxed}",
        last.relaxed_s
    );
    let ev = kinds(&log);
    assert_eq!(ev.iter().filter(|e| *e == "RiskySegmentEntered").count(), 1);
    assert_eq!(ev.iter().filter(|e| *e == "RiskySegmentLeft").count(), 1);
    assert!(log
        .iter()
        .all(|(_, o)| o.status.local_path_width_px > 0.0 || o.status.phase == Phase::Exploring));
}

/// One arm at `r0` carrying a point 40 px below it (J_d = I), and a block spanning
/// x 200–240, y 60–170.
fn below_a_block(r0: Point, features: &[FeatureSpec]) -> Plant {
    let scene = Scene::new(
        640.0,
        480.0,
        vec![rect("block", (200.0, 60.0), (40.0, 110.0))],
    );
    Plant::new(
        &["p"],
        &[ArmName::Left],
        vec![r0 + Point::new(0.0, 40.0)],
        vec![r0],
        DMatrix::identity(2, 2),
        scene,
        features,
    )
}

#[test]
fn c2_keeps_the_end_effector_clear_and_never_approaches() {
    // The grasp (EE) is 40 px above the tracked point; the point's path passes under a block
    // that the EE would run into.
    let sd = [Point::new(400.0, 200.0)];
    let features = point_feature("p", sd[0]);
    let mut plant = below_a_block(Point::new(80.0, 160.0), &features);
    let cfg = config(&plant, &features, ControllerKind::Pathset);
    let thr = cfg.constraints.ee_obstacle_px;
    let mut reg = Regulator::new(cfg).unwrap();
    reg.set_plan(straight_plan(&plant.ids, &plant.s(), &sd, "p"))
        .unwrap();
    let log = run(&mut reg, &mut plant, 4000);
    let mut min_clear = f64::INFINITY;
    let mut close_steps = 0;
    for (st, o) in &log {
        let e = &st.ee[0];
        min_clear = min_clear.min(e.distance_px);
        if e.distance_px < thr + 60.0 * DT && !o.command.hold {
            close_steps += 1;
            let n = (e.at - e.on_obstacle).normalized().unwrap();
            let approach = -o.command.arms[0].vel_px_s.dot(n);
            assert!(approach <= 1e-9, "approaching at {approach} px/s");
        }
    }
    assert!(close_steps > 0, "the EE never came near the block");
    assert!(min_clear >= thr - 0.5, "EE clearance fell to {min_clear}");
    assert!(plant.ee_clearance(0) >= thr - 0.5);
    assert_eq!(log.last().unwrap().1.status.phase, Phase::Succeeded);
}

#[test]
fn c2_backs_the_arm_out_even_when_the_task_asks_far_beyond_the_top_speed() {
    // The EE starts 7 px below a block, inside c₂'s threshold; the target is 380 px to the
    // right, so the baseline law asks for several times the top speed along the block.
    let features = point_feature("p", Point::new(600.0, 217.0));
    let mut plant = below_a_block(Point::new(220.0, 177.0), &features);
    let cfg = config(&plant, &features, ControllerKind::Baseline);
    let (k_c2, top) = (cfg.control.k_c2, cfg.control.max_ee_speed_px_s);
    let activate = cfg.constraints.ee_obstacle_px + top * DT;
    let mut reg = Regulator::new(cfg).unwrap();
    let mut checked = 0;
    for k in 0..200 {
        let (st, o) = step(&mut reg, &mut plant, k);
        let e = &st.ee[0];
        if o.status.phase != Phase::Tracking || e.distance_px >= activate || o.command.hold {
            continue;
        }
        let n = (e.at - e.on_obstacle).normalized().unwrap();
        let out = o.command.arms[0].vel_px_s.dot(n);
        let push = (k_c2 * (activate - e.distance_px)).min(top);
        assert!(
            out >= 0.5 * push,
            "step {k}: backs out at {out:.1} px/s of c₂'s {push:.1} (d = {:.1} px)",
            e.distance_px
        );
        checked += 1;
    }
    assert!(checked > 0, "the arm never tracked inside c₂'s threshold");
    assert!(plant.ee_clearance(0) >= activate - 1.0);
}

/// A thin wall across the straight path of a single grasped point, and a path-set
/// regulator with the straight plan through it.
fn walled_single_point() -> (Plant, Regulator) {
    let scene = Scene::new(
        640.0,
        480.0,
        vec![rect("wall", (240.0, 120.0), (20.0, 160.0))],
    );
    let r0 = Point::new(100.0, 200.0);
    let sd = [Point::new(450.0, 200.0)];
    let features = point_feature("p", sd[0]);
    let plant = Plant::new(
        &["p"],
        &[ArmName::Left],
        vec![r0],
        vec![r0],
        DMatrix::identity(2, 2),
        scene,
        &features,
    );
    let mut reg = Regulator::new(config(&plant, &features, ControllerKind::Pathset)).unwrap();
    reg.set_plan(straight_plan(&plant.ids, &plant.s(), &sd, "p"))
        .unwrap();
    (plant, reg)
}

#[test]
fn an_ee_path_the_arm_cannot_follow_is_given_up_as_stalled() {
    // Once σ_EE starts, the arm is held in place (the object
    // caught on something): the regulator must not wait out σ_EE's whole time budget.
    let (mut plant, mut reg) = walled_single_point();
    let (mut planned_at, mut ended) = (None, None);
    for k in 0..3000 {
        let st = plant.state();
        let t = k as f64 * DT;
        let out = reg.step(t, &st);
        for e in &out.events {
            match e {
                Event::EePathPlanned { .. } if planned_at.is_none() => planned_at = Some(t),
                Event::EePathEnded { how } if ended.is_none() => ended = Some((t, *how)),
                _ => {}
            }
        }
        if ended.is_some() {
            break;
        }
        if out.status.phase != Phase::EePath {
            plant.apply(&out.command, DT);
        }
    }
    let planned_at = planned_at.expect("the arm got stuck and σ_EE was planned");
    let (t_end, how) = ended.expect("σ_EE ended");
    assert_eq!(how, EePathEnd::Stalled);
    let waited = t_end - planned_at;
    let stall = dom_regulation::ee_path::EE_STALL_S;
    assert!(
        (stall - DT..=stall + 2.0 * DT).contains(&waited),
        "gave up after {waited} s"
    );
}

#[test]
fn blocked_single_point_gets_stuck_plans_ee_path_and_resumes() {
    let (mut plant, mut reg) = walled_single_point();
    let log = run(&mut reg, &mut plant, 5000);
    let last = &log.last().unwrap().1;
    assert_eq!(
        last.status.phase,
        Phase::Succeeded,
        "{}",
        last.status.message
    );
    assert!(last.status.stuck_events >= 1);
    let ev: Vec<String> = kinds(&log)
        .into_iter()
        .filter(|e| !e.starts_with("Plan") && !e.starts_with("Risky"))
        .collect();
    assert_eq!(
        &ev[..],
        &[
            "Started",
            "ExplorationDone",
            "TrackingStarted",
            "Stuck",
            "EePathPlanned",
            "EePathEnded",
            "TrackingStarted",
            "FineEntered",
            "Succeeded"
        ],
        "{ev:?}"
    );
    // σ_EE goes around the wall with the EE clearance, and the EE really followed it.
    let paths = log
        .iter()
        .flat_map(|(_, o)| o.events.iter())
        .find_map(|e| match e {
            Event::EePathPlanned { paths } => Some(paths.clone()),
            _ => None,
        })
        .unwrap();
    assert_eq!(paths.len(), 1);
    for seg in paths[0].segments().skip(1) {
        assert!(plant.scene.segment_clearance(&seg) >= 10.0 - 1e-6);
    }
    assert!(paths[0].end().x > 260.0, "σ_EE must lead past the wall");
    let ended = log
        .iter()
        .flat_map(|(_, o)| o.events.iter())
        .find_map(|e| match e {
            Event::EePathEnded { how } => Some(*how),
            _ => None,
        })
        .unwrap();
    assert!(matches!(ended, EePathEnd::Reached | EePathEnd::PivotPassed));
    // Before the stuck event the point stayed out of the wall (c₁ and c₂ held it).
    let stuck_at = log
        .iter()
        .position(|(_, o)| o.events.iter().any(|e| matches!(e, Event::Stuck { .. })))
        .unwrap();
    for (st, _) in &log[..stuck_at] {
        assert!(st.points[0].at.x < 240.0 - 5.0);
    }
    // In EePath c₁ is relaxed.
    assert!(log
        .iter()
        .filter(|(_, o)| o.status.phase == Phase::EePath)
        .all(|(_, o)| !o.status.activation[0] && o.status.activation[1]));
    let mut tau = 0.0;
    for (_, o) in &log {
        assert!(o.status.tau_pivot >= tau);
        tau = o.status.tau_pivot;
    }
}

#[test]
fn baseline_reaches_the_target_in_free_space() {
    let target = Point::new(300.0, 320.0);
    let features = point_feature("p", target);
    let mut plant = two_point_plant(Scene::new(640.0, 480.0, vec![]), &features);
    let mut reg = Regulator::new(config(&plant, &features, ControllerKind::Baseline)).unwrap();
    let log = run(&mut reg, &mut plant, 2000);
    let last = &log.last().unwrap().1;
    assert_eq!(last.status.phase, Phase::Succeeded);
    assert_eq!(last.status.controller, ControllerKind::Baseline);
    assert!(plant.s()[0].dist(target) <= 5.0);
    let ev = kinds(&log);
    assert!(!ev.iter().any(|e| e == "PlanNeeded"));
    assert!(log
        .iter()
        .filter(|(_, o)| o.status.phase == Phase::Tracking)
        .all(|(_, o)| o.status.activation == [false, true, false]));
}

#[test]
fn bad_perception_states_are_refused_with_a_hold() {
    let features = point_feature("p", Point::new(300.0, 150.0));
    let mut plant = two_point_plant(Scene::new(640.0, 480.0, vec![]), &features);
    let mut reg = Regulator::new(config(&plant, &features, ControllerKind::Pathset)).unwrap();
    let good = plant.state();
    reg.step(0.0, &good);
    let phase = reg.phase();

    let mut missing_point = plant.state();
    missing_point.points.pop();
    let mut nan_y = plant.state();
    nan_y.y_error[0] = f64::NAN;
    let mut bad_jy = plant.state();
    bad_jy.jy.data.pop();
    let mut no_arm = plant.state();
    no_arm.ee.clear();
    let mut wrong_id = plant.state();
    wrong_id.points[1].id = "zz".into();
    let mut nan_point = plant.state();
    nan_point.points[0].at.x = f64::NAN;
    let mut short_y = plant.state();
    short_y.y.pop();
    short_y.y_error.pop();
    short_y.jy.rows -= 1;
    short_y.jy.data.truncate(short_y.jy.rows * short_y.jy.cols);
    for (k, st) in [
        missing_point,
        nan_y,
        bad_jy,
        no_arm,
        wrong_id,
        nan_point,
        short_y,
    ]
    .iter()
    .enumerate()
    {
        let out = reg.step(0.04 * (k + 1) as f64, st);
        assert!(
            matches!(out.error, Some(RegulationError::State { .. })),
            "case {k}: {:?}",
            out.error
        );
        assert!(out.command.hold);
        assert!(out.command.arms.iter().all(|a| a.vel_px_s == Point::ZERO));
        assert!(out
            .events
            .iter()
            .any(|e| matches!(e, Event::InputRejected { .. })));
        assert_eq!(reg.phase(), phase);
    }
    let st = plant.state();
    assert!(reg.step(0.5, &st).error.is_none());
    let back = reg.step(0.3, &st);
    assert!(matches!(back.error, Some(RegulationError::Time { .. })));
    let nan_t = reg.step(f64::NAN, &st);
    assert!(matches!(nan_t.error, Some(RegulationError::Time { .. })));
    assert!(nan_t.command.hold);
    assert!(nan_t.command.hold);
    // A good state is accepted again.
    assert!(reg.step(1.0, &st).error.is_none());
}

#[test]
fn times_out_and_then_holds() {
    let features = point_feature("p", Point::new(300.0, 150.0));
    let mut plant = two_point_plant(Scene::new(640.0, 480.0, vec![]), &features);
    let mut cfg = config(&plant, &features, ControllerKind::Pathset);
    cfg.run.duration_s = 2.0;
    let mut reg = Regulator::new(cfg).unwrap();
    // No plan is ever given: the regulator waits in Planning until the time limit.
    let log = run(&mut reg, &mut plant, 200);
    let (_, last) = log.last().unwrap();
    assert_eq!(last.status.phase, Phase::TimedOut);
    assert!(last.events.iter().any(|e| matches!(e, Event::TimedOut)));
    assert!(last.command.hold);
    assert_eq!(log.len(), 51); // t = 0 … 2.0 s at 25 Hz
    let st = plant.state();
    let after = reg.step(10.0, &st);
    assert_eq!(after.status.phase, Phase::TimedOut);
    assert!(after.command.hold && after.events.is_empty());
}

#[test]
fn pause_holds_resume_continues_stop_ends() {
    let sd = [Point::new(300.0, 150.0), Point::new(300.0, 180.0)];
    let (mut plant, mut reg) = on_a_straight_plan(sd);
    let mut k = 0;
    while reg.phase() != Phase::Tracking {
        step(&mut reg, &mut plant, k);
        k += 1;
    }
    for _ in 0..10 {
        step(&mut reg, &mut plant, k);
        k += 1;
    }
    reg.pause("operator");
    let before = plant.r[0];
    for i in 0..5 {
        let (_, out) = step(&mut reg, &mut plant, k);
        k += 1;
        assert_eq!(out.status.phase, Phase::Paused);
        assert!(out.command.hold);
        if i == 0 {
            assert!(out.events.iter().any(|e| matches!(e, Event::Paused { .. })));
        }
    }
    assert_eq!(plant.r[0], before);
    reg.resume();
    let (_, out) = step(&mut reg, &mut plant, k);
    k += 1;
    assert!(out.events.iter().any(|e| matches!(e, Event::Resumed)));
    assert_eq!(out.status.phase, Phase::Tracking);
    assert!(!out.command.hold);
    reg.stop();
    let (_, out) = step(&mut reg, &mut plant, k);
    assert_eq!(out.status.phase, Phase::Stopped);
    assert!(out.command.hold);
    assert!(reg
        .set_plan(straight_plan(&plant.ids, &plant.s(), &sd, "p"))
        .is_err());
}

#[test]
fn bad_configurations_are_refused() {
    let features = point_feature("p", Point::new(300.0, 150.0));
    let plant = two_point_plant(Scene::new(640.0, 480.0, vec![]), &features);
    let good = config(&plant, &features, ControllerKind::Pathset);
    let mut c = good.clone();
    c.control.rate_hz = 0.0;
    assert!(matches!(Regulator::new(c), Err(RegulationError::Config(_))));
    let mut c = good.clone();
    c.control.broyden_rate = 1.5;
    assert!(matches!(Regulator::new(c), Err(RegulationError::Config(_))));
    let mut c = good.clone();
    c.arms = vec![ArmName::Left, ArmName::Left];
    assert!(matches!(Regulator::new(c), Err(RegulationError::Config(_))));
    let mut c = good.clone();
    c.arms.clear();
    assert!(matches!(Regulator::new(c), Err(RegulationError::Config(_))));
    let mut c = good.clone();
    c.features = point_feature("nope", Point::ZERO);
    assert!(matches!(
        Regulator::new(c),
        Err(RegulationError::Feature(_))
    ));
    let mut c = good;
    c.control.k_s = f64::NAN;
    assert!(matches!(Regulator::new(c), Err(RegulationError::Config(_))));
}

#[test]
fn dual_arm_path_set_tracking_succeeds() {
    // Two arms hold the ends of a strip; the middle point follows both (coupled A).
    let a = DMatrix::from_row_slice(
        6,
        4,
        &[
            1.0, 0.0, 0.0, 0.0, //
            0.0, 1.0, 0.0, 0.0, //
            0.5, 0.0, 0.5, 0.0, //
            0.0, 0.5, 0.0, 0.5, //
            0.0, 0.0, 1.0, 0.0, //
            0.0, 0.0, 0.0, 1.0,
        ],
    );
    let s0 = vec![
        Point::new(100.0, 300.0),
        Point::new(150.0, 300.0),
        Point::new(200.0, 300.0),
    ];
    let shift = Point::new(250.0, -120.0);
    let sd: Vec<Point> = s0.iter().map(|p| *p + shift).collect();
    let features = point_feature("m", sd[1]);
    let mut plant = Plant::new(
        &["l", "m", "r"],
        &[ArmName::Left, ArmName::Right],
        s0.clone(),
        vec![s0[0], s0[2]],
        a,
        Scene::new(640.0, 480.0, vec![]),
        &features,
    );
    let mut reg = Regulator::new(config(&plant, &features, ControllerKind::Pathset)).unwrap();
    reg.set_plan(straight_plan(&plant.ids, &s0, &sd, "m"))
        .unwrap();
    let log = run(&mut reg, &mut plant, 3000);
    let last = &log.last().unwrap().1;
    assert_eq!(
        last.status.phase,
        Phase::Succeeded,
        "{}",
        last.status.message
    );
    assert_eq!(last.command.arms.len(), 2);
    let s = plant.s();
    assert!(s[1].dist(sd[1]) <= 5.0);
    // Path-set tracking kept the strip's shape (both ends near their own targets too).
    assert!(s[0].dist(sd[0]) < 10.0 && s[2].dist(sd[2]) < 10.0);
}

#[test]
fn exploration_without_motion_fails_the_task() {
    let features = point_feature("p", Point::new(300.0, 150.0));
    let mut plant = two_point_plant(Scene::new(640.0, 480.0, vec![]), &features);
    let mut reg = Regulator::new(config(&plant, &features, ControllerKind::Pathset)).unwrap();
    let mut events = Vec::new();
    for k in 0..200 {
        // The arms never move (a stuck actuation): commands are not applied.
        let st = plant.state();
        let out = reg.step(k as f64 * DT, &st);
        events.extend(out.events);
        if out.status.phase.is_final() {
            break;
        }
    }
    assert_eq!(reg.phase(), Phase::Failed);
    let failures = events
        .iter()
        .filter(|e| matches!(e, Event::ExplorationFailed { .. }))
        .count();
    assert_eq!(failures, 2);
    assert!(matches!(events.last(), Some(Event::Failed { .. })));
}

/// The fastest commanded speed while tracking the path set (phase `Tracking`), px/s.
fn tracking_speed_max(
    log: &[(dom_proto::msg::PerceptionState, dom_regulation::StepOutput)],
) -> f64 {
    log.iter()
        .filter(|(_, o)| o.status.phase == Phase::Tracking)
        .map(|(_, o)| o.command.arms[0].vel_px_s.norm())
        .fold(0.0, f64::max)
}

#[test]
fn tracking_runs_at_the_arm_limit_in_the_open_and_slows_near_obstacles() {
    let sd = [Point::new(380.0, 260.0), Point::new(380.0, 290.0)];
    let features = point_feature("p", sd[0]);
    let run_in = |scene: Scene| {
        let mut plant = two_point_plant(scene, &features);
        let cfg = config(&plant, &features, ControllerKind::Pathset);
        let v_max = cfg.control.max_ee_speed_px_s;
        let mut reg = Regulator::new(cfg).unwrap();
        reg.set_plan(straight_plan(&plant.ids, &plant.s(), &sd, "p"))
            .unwrap();
        let log = run(&mut reg, &mut plant, 2000);
        assert_eq!(log.last().unwrap().1.status.phase, Phase::Succeeded);
        (tracking_speed_max(&log), v_max, log.len())
    };
    let (open, v_max, open_steps) = run_in(Scene::new(640.0, 480.0, vec![]));
    assert!(open > 0.95 * v_max, "{open} px/s of {v_max}");
    // a wall running along the path 20 px below q's path: 5 px of room beyond c₁ (15 px),
    // so the targets lead by the paper's ξ only
    let along = Point::new(300.0, 110.0) * (1.0 / 300f64.hypot(110.0));
    let n = Point::new(-along.y, along.x);
    let a = Point::new(80.0, 180.0) + n * 20.0;
    let b = Point::new(380.0, 290.0) + n * 20.0;
    let wall = dom_proto::scene::Obstacle {
        name: "W".into(),
        polygon: dom_proto::Polygon::new(vec![a, b, b + n * 30.0, a + n * 30.0]).unwrap(),
    };
    let (near, _, near_steps) = run_in(Scene::new(640.0, 480.0, vec![wall]));
    assert!(near < 0.6 * v_max, "{near} px/s near the wall");
    assert!(near_steps > open_steps, "{near_steps} ≤ {open_steps}");
}
