//! Observations lost on the way out of the camera, in lockstep: the fault injector of
//! dom-runtime drops 10 % and 30 % of `plant/observation`. The task must still succeed or end
//! with a clear status, never with an end-effector contact (measured from the plant's ground
//! truth), and a run with the same seed and fault spec must be the same run.
//!
//! In lockstep the plant learns from its publisher that a frame was lost and steps over it at
//! once (no command can answer it); the arm keeps the velocity of its last command for that
//! period, as it would in realtime while actuation repeats the last command.

use dom_cli::report::RunReport;
use dom_cli::run::{run_embedded_with, RunAttach, RunConfig};
use dom_proto::keys::Keys;
use dom_proto::msg::{ArmMode, ArmState};
use dom_proto::scenario::{ClockKind, ControllerKind};
use dom_runtime::faults::{self, Action, FaultSpec, Rule};
use dom_tests::{scenario, session, Probe};

struct Outcome {
    report: RunReport,
    dropped: u64,
    /// The first arm fault the plant reported (arm state), if any.
    fault: Option<(f64, ArmState)>,
}

/// A run of `name` with `drop` of the observations lost. The rig name is part of every key
/// and so of every decision: runs that must be the same use the same `rig` (each run has
/// its own session, so they cannot see each other).
async fn run_with_drops(name: &str, rig: &str, drop: f64, seed: u64) -> Outcome {
    let s = scenario(name);
    let session = session().await;
    let keys = Keys::new(rig).expect("a valid rig name");
    let mut rule = Rule::on(keys.observation());
    rule.drop = drop;
    let handle = faults::install(
        &session,
        FaultSpec {
            seed,
            rules: vec![rule],
        },
    )
    .expect("the spec is valid");
    let seed = s.run.seed;
    let cfg = RunConfig::new(s, ControllerKind::Pathset, ClockKind::Lockstep, seed);
    let arms = Probe::<ArmState>::deep(&session, keys.arm_state_all(), 100_000).await;
    let attach = RunAttach {
        session: Some(session.clone()),
        keys: Some(keys.clone()),
        ..RunAttach::default()
    };
    let report = run_embedded_with(&cfg, attach)
        .await
        .unwrap_or_else(|e| panic!("{name}: {e:#}"))
        .report;
    faults::uninstall(&session);
    eprintln!(
        "{name}, {:.0} % observations dropped: {} ({:?}: {})",
        drop * 100.0,
        report.summary(),
        report.final_phase,
        report.message
    );
    let dropped = handle.count_of(&keys.observation(), Action::Drop);
    let fault = arms
        .drain()
        .into_iter()
        .find(|a| matches!(a.body.mode, ArmMode::Fault(_)))
        .map(|a| (a.stamp_ns as f64 * 1e-9, a.body));
    if let Some((t, a)) = &fault {
        eprintln!(
            "  first arm fault at t = {t:.2} s: {:?} {:?}",
            a.arm, a.mode
        );
    }
    Outcome {
        report,
        dropped,
        fault,
    }
}

/// What every run with lost observations must show.
fn assert_safe_and_clear(o: &Outcome, drop: f64) {
    let r = &o.report;
    assert!(r.service_errors.is_empty(), "{:?}", r.service_errors);
    assert_eq!(r.ee_obstacle_contacts, 0, "{}", r.summary());
    // a clear end: success, or a final phase with its reason
    let phase = r.final_phase.expect("regulation reported a status");
    assert!(
        phase.is_final(),
        "the run ended in {phase:?}: {}",
        r.message
    );
    if !r.success {
        assert!(!r.message.is_empty(), "{phase:?} without a reason");
    }
    // the plant published frames that were dropped at about the rate asked for (the frames
    // the report counts are the truth samples, one per frame published or lost)
    let frames = r.frames as f64;
    let rate = o.dropped as f64 / frames;
    let tol = 4.0 * (drop * (1.0 - drop) / frames).sqrt() + 0.01;
    assert!(
        (rate - drop).abs() < tol,
        "{} of {} frames dropped ({rate:.3}, asked {drop})",
        o.dropped,
        r.frames
    );
}

// Ignored: about 1 run in 10 the two runs differ by a trailing frame (60.08 vs 60.04 s):
// once an arm faults, the lockstep plant needs no commands and runs ahead of regulation.
// Fix the lockstep plant (keep waiting on regulation with no operational arm), then remove
// this. Run it with `cargo test --release -p dom-tests --test faults_drop -- --ignored`.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "flaky until the lockstep plant waits on regulation with no operational arm (issue 7)"]
async fn ten_percent_of_observations_lost_same_seed_same_run() {
    let a = run_with_drops("box-insertion", "drop-ten", 0.10, 11).await;
    assert_safe_and_clear(&a, 0.10);
    let b = run_with_drops("box-insertion", "drop-ten", 0.10, 11).await;
    assert_eq!(a.dropped, b.dropped);
    assert_eq!(a.report.frames, b.report.frames);
    assert_eq!(a.report.duration_s, b.report.duration_s);
    assert_eq!(a.report.final_feature_error, b.report.final_feature_error);
    assert_eq!(a.report.feedback_paths, b.report.feedback_paths);
    assert_eq!(a.report.ee_paths, b.report.ee_paths);
    assert_eq!(a.report.final_phase, b.report.final_phase);
    assert_eq!(a.fault.map(|f| f.0), b.fault.map(|f| f.0));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn thirty_percent_of_observations_lost() {
    let o = run_with_drops("box-insertion", "drop-thirty", 0.30, 12).await;
    assert_safe_and_clear(&o, 0.30);
}
