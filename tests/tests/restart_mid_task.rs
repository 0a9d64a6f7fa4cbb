//! A regulation started again mid-task plans from where the object is and finishes the task,
//! in lockstep: the task scenarios killed once their pivot is half-way along its path — the
//! sheet of narrow-passage squeezed in its passage, the cable of cable-insertion on its way
//! into the port, single-point's sheet between its obstacles. The new regulation explores
//! J_d again, plans from the current feedback points and end-effectors, and tracks that plan
//! to the target.
//!
//! The kill leaves one frame unanswered, which the plant steps over on its lockstep timeout
//! (3 s here); the run's time limit is extended by [`RESTART_ALLOWANCE_S`] of plant time for
//! the second exploration and plan.

use dom_cli::report::Recorder;
use dom_proto::keys::Service;
use dom_proto::msg::{Phase, RegulationStatus, Truth};
use dom_proto::scenario::{ClockKind, ControllerKind};
use dom_tests::{fresh_keys, scenario, session, wait_for, Probe, Stack};
use std::time::Duration;

static SERIAL: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

/// Plant time added to the run's time limit for the restart, s.
const RESTART_ALLOWANCE_S: f64 = 20.0;

/// Runs `name` in lockstep, kills regulation once τ_e,p ≥ `at_tau`, starts it again, and
/// asserts that the task then succeeds in the plant's truth with no end-effector contact.
async fn restarted_mid_task(name: &str, at_tau: f64) {
    let _one = SERIAL.lock().await;
    let mut s = scenario(name);
    s.run.duration_s += RESTART_ALLOWANCE_S;
    let session = session().await;
    let keys = fresh_keys(&format!("restart-{name}"));
    let status = Probe::<RegulationStatus>::deep(&session, keys.regulation_status(), 100_000).await;
    let truth = Probe::<Truth>::deep(&session, keys.truth(), 100_000).await;
    let mut stack = Stack::new(
        session.clone(),
        keys.clone(),
        s.clone(),
        ClockKind::Lockstep,
    );
    stack.lockstep_timeout = Duration::from_secs(3);
    stack.start_all().await;
    let mid = wait_for(&status, Duration::from_secs(120), |st| {
        st.body.tau_pivot >= at_tau || st.body.phase.is_final()
    })
    .await
    .expect("the pivot never got half-way");
    assert!(
        !mid.body.phase.is_final(),
        "{name} ended ({:?}) before the restart",
        mid.body.phase
    );
    stack.kill(Service::Regulation).await;
    eprintln!(
        "{name}: regulation killed at frame {} (τ {:.2}, pivot {:.0} px from its target)",
        mid.body.frame, mid.body.tau_pivot, mid.body.pivot_error_px
    );
    stack.start(Service::Regulation).await;
    // the new regulation starts over (exploring, then a plan from where the object is)
    let restarted = wait_for(&status, Duration::from_secs(60), |st| {
        st.body.frame > mid.body.frame && st.body.phase == Phase::Exploring
    })
    .await
    .expect("the restarted regulation did not start over");
    let end = wait_for(&status, Duration::from_secs(240), |st| {
        st.body.frame > restarted.body.frame && st.body.phase.is_final()
    })
    .await
    .expect("the task did not end after the restart");
    let errors = stack.shutdown().await;
    assert!(errors.is_empty(), "{errors:?}");
    let mut rec = Recorder::new(&s, ControllerKind::Pathset, s.run.seed).unwrap();
    for t in truth.drain() {
        rec.on_truth(&t.body);
    }
    let r = rec.finish(Some(&end.body), &[]);
    eprintln!("{}", r.summary());
    assert_eq!(end.body.phase, Phase::Succeeded, "{}", end.body.message);
    assert!(r.success, "{}", r.summary());
    assert_eq!(r.ee_obstacle_contacts, 0, "{}", r.summary());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_sheet_squeezed_half_through_its_passage_is_finished_by_a_new_regulation() {
    restarted_mid_task("narrow-passage", 0.5).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_cable_half_way_to_its_port_is_finished_by_a_new_regulation() {
    restarted_mid_task("cable-insertion", 0.5).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_sheet_half_way_between_obstacles_is_finished_by_a_new_regulation() {
    restarted_mid_task("single-point", 0.5).await;
}
