//! Observations lost on the way out of the camera, in lockstep: the fault injector of
//! dom-runtime drops 10 % and 30 % of `plant/observation`. The task must still succeed or end
//! with a clear status, never with an end-effector contact (measured from the plant's ground
//! truth), no arm may fault, and a run with the same seed and fault spec must be the same run.
//!
//! In lockstep the plant learns from its publisher that a frame was lost. One lost frame is
//! stepped over at once (no command can answer it; the arm keeps the velocity of its last
//! command for that period, as it would in realtime while actuation repeats it); on the
//! second frame in a row without a command actuation's lockstep watchdog answers with zero
//! (dom-actuation, "The lockstep watchdog"), so the arm rests instead of faulting on its own
//! 100 ms command timeout. Each run of two or more lost frames is one watchdog trip.

use dom_cli::report::RunReport;
use dom_cli::run::{run_embedded_with, RunAttach, RunConfig};
use dom_proto::keys::Keys;
use dom_proto::msg::{ActuationReport, ArmMode, ArmState, FaultCode, Observation, Phase};
use dom_proto::scenario::{ArmName, ClockKind, ControllerKind};
use dom_proto::Scenario;
use dom_runtime::faults::{self, Action, FaultSpec, Rule};
use dom_tests::{scenario, session, Probe};

struct Outcome {
    report: RunReport,
    /// Observations lost among the frames of the run (the plant publishes a few more
    /// between the end of the run and its shutdown; those are not counted).
    dropped: u64,
    /// The first arm fault the plant reported (arm state), if any.
    fault: Option<(f64, ArmState)>,
    /// Actuation's watchdog trips, as its last status reports them.
    watchdog_trips: u64,
    /// Runs of two or more lost frames in a row between the first and the last frame that
    /// came through (each one trip of the lockstep watchdog).
    lost_runs: u64,
}

/// A run of `s` with `drop` of the observations lost. The rig name is part of every key
/// and so of every decision: runs that must be the same use the same `rig` (each run has
/// its own session, so they cannot see each other).
async fn run_with_drops(s: Scenario, rig: &str, drop: f64, seed: u64) -> Outcome {
    let name = s.name.clone();
    let s_rate_hz = s.control.rate_hz;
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
    let status = Probe::<ActuationReport>::deep(&session, keys.actuation_status(), 100_000).await;
    let frames = Probe::<Observation>::deep(&session, keys.observation(), 100_000).await;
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
    let dropped_all = handle.count_of(&keys.observation(), Action::Drop);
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
    // what happened within the run: frames 0 .. report.frames (one truth sample each, lost
    // or not), statuses up to the end of the last one
    let in_run = report.frames as u64;
    let period_ns = (1e9 / s_rate_hz) as u64;
    let end_ns = (report.duration_s * 1e9) as u64 + period_ns / 2;
    let watchdog_trips = status
        .drain()
        .iter()
        .rev()
        .find(|s| s.stamp_ns <= end_ns)
        .map_or(0, |s| s.body.watchdog_trips);
    let seqs: Vec<u64> = frames
        .drain()
        .iter()
        .map(|o| o.body.seq)
        .filter(|&q| q < in_run)
        .collect();
    let dropped = in_run - seqs.len() as u64;
    assert!(
        dropped <= dropped_all,
        "{dropped} of {dropped_all} drops in the run"
    );
    let lost_runs = seqs
        .windows(2)
        .filter(|w| w[1] - w[0] > 2) // two or more frames missing in between
        .count() as u64;
    eprintln!(
        "  {} frames came through; {lost_runs} runs of two or more lost frames; {watchdog_trips} watchdog trips",
        seqs.len()
    );
    Outcome {
        report,
        dropped,
        fault,
        watchdog_trips,
        lost_runs,
    }
}

/// What every run with lost observations must show.
fn assert_safe_and_clear(o: &Outcome, drop: f64) {
    assert_clear_end(o, drop);
    // lost frames stop the arm (the watchdog), they do not fault it
    assert!(o.fault.is_none(), "an arm faulted: {:?}", o.fault);
    assert!(o.lost_runs > 0, "no two frames in a row were lost");
    // one trip per run of lost frames; the last one may come after the last status
    assert!(
        o.watchdog_trips <= o.lost_runs && o.watchdog_trips + 1 >= o.lost_runs,
        "{} watchdog trips for {} runs of two or more lost frames",
        o.watchdog_trips,
        o.lost_runs
    );
}

/// A clear end, no end-effector contact, the frames lost at the rate asked for.
fn assert_clear_end(o: &Outcome, drop: f64) {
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

/// The claim of docs/reliability.md for 10 % and 30 % loss: box-insertion succeeds (by the plant's truth,
/// and regulation says so).
fn assert_succeeds(o: &Outcome) {
    let r = &o.report;
    assert!(r.success, "{}", r.summary());
    assert_eq!(r.final_phase, Some(Phase::Succeeded), "{}", r.message);
}

/// Two runs with the same seed and fault spec are the same run.
fn assert_same_run(a: &Outcome, b: &Outcome) {
    assert_eq!(a.dropped, b.dropped);
    assert_eq!(a.report.frames, b.report.frames);
    assert_eq!(a.report.duration_s, b.report.duration_s);
    assert_eq!(a.report.final_feature_error, b.report.final_feature_error);
    assert_eq!(a.report.feedback_paths, b.report.feedback_paths);
    assert_eq!(a.report.ee_paths, b.report.ee_paths);
    assert_eq!(a.report.final_phase, b.report.final_phase);
    assert_eq!(a.fault.as_ref().map(|f| f.0), b.fault.as_ref().map(|f| f.0));
    assert_eq!(a.watchdog_trips, b.watchdog_trips);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn ten_percent_of_observations_lost_same_seed_same_run() {
    let a = run_with_drops(scenario("box-insertion"), "drop-ten", 0.10, 11).await;
    assert_safe_and_clear(&a, 0.10);
    assert_succeeds(&a);
    let b = run_with_drops(scenario("box-insertion"), "drop-ten", 0.10, 11).await;
    assert_same_run(&a, &b);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn thirty_percent_of_observations_lost() {
    let o = run_with_drops(scenario("box-insertion"), "drop-thirty", 0.30, 12).await;
    assert_safe_and_clear(&o, 0.30);
    assert_succeeds(&o);
}

/// An arm whose own command timeout (50 ms) is shorter than the 80 ms one lost frame leaves
/// its command stream silent: the first lost frame faults it, nothing clears the fault, and
/// the task stays paused with no operational arm until the time limit. The lockstep plant
/// must still step in lock with regulation (it waits for actuation's zero for the faulted
/// arm, which comes only once regulation has answered the frame), so the same seed gives
/// the same run, to the last frame.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn with_the_only_arm_faulted_the_plant_stays_in_lock_with_regulation() {
    let fragile = || {
        let mut s = scenario("box-insertion");
        s.run.duration_s = 10.0;
        let mut right = s.arm(ArmName::Right);
        right.command_timeout_ms = 50.0;
        s.arms.retain(|a| a.name != ArmName::Right);
        s.arms.push(right);
        s
    };
    let a = run_with_drops(fragile(), "drop-fault", 0.10, 13).await;
    assert_clear_end(&a, 0.10);
    let (t, arm) = a.fault.clone().expect("a lost frame faulted the arm");
    assert_eq!(arm.mode, ArmMode::Fault(FaultCode::CommandTimeout));
    assert!(t < 5.0, "first fault at {t} s");
    assert!(!a.report.success);
    let b = run_with_drops(fragile(), "drop-fault", 0.10, 13).await;
    assert_same_run(&a, &b);
}
