//! The arms under faults, in realtime (where the watchdog, the arms' own timeouts and an
//! operator's e-stop act on the wall clock): the single-point task runs embedded as `dom run`
//! runs it, while the test injects faults with dom-runtime's fault injector and the plant's
//! queryables, and checks what the arms do from the plant's own arm states.
//!
//! * commands delayed past two control periods: actuation's watchdog brings the arms to rest
//!   (counted in `watchdog_trips`) before the arm's own command timeout would fault it;
//! * an arm fault mid-task (the right arm's command stream is lost until the arm's command
//!   timeout faults it): regulation pauses, the arm stays at rest, and the task resumes by
//!   itself after `clear_fault`;
//! * e-stop mid-task: both arms at rest at once, nothing moves after the release nor after
//!   the arms are enabled again, until regulation is asked to resume.
//!
//! Lockstep does not apply: there the plant waits for the commands of each frame, so a late
//! command is only late on the wall clock, and the plant time the watchdog runs on does not
//! move.

use dom_cli::report::RunReport;
use dom_cli::run::{run_embedded_with, RunAttach, RunConfig};
use dom_proto::keys::Keys;
use dom_proto::msg::{
    ActuationReport, ArmMode, ArmState, ControlAction, FaultCode, Phase, RegulationStatus,
};
use dom_proto::scenario::{ArmName, ClockKind, ControllerKind};
use dom_proto::Point;
use dom_runtime::faults::{self, Action, DelayMs, FaultHandle, FaultSpec, Rule};
use dom_runtime::Shutdown;
use dom_tests::{
    clear_fault, control, estop, fresh_keys, scenario, session, speed, wait_for, Probe,
};
use std::time::Duration;

/// One realtime run at a time: they share two cores with everything else.
static SERIAL: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

/// Speed below which an arm is at rest, m/s (0.1 mm/s).
const REST_M_S: f64 = 1e-4;
/// Speed above which an arm is moving, m/s.
const MOVING_M_S: f64 = 5e-3;

struct Rig {
    session: zenoh::Session,
    keys: Keys,
    faults: FaultHandle,
    stop: Shutdown,
    run: tokio::task::JoinHandle<Result<RunReport, String>>,
    arms: Probe<ArmState>,
    status: Probe<RegulationStatus>,
    act: Probe<ActuationReport>,
    period_s: f64,
}

/// Starts single-point in realtime with the rules `rules(keys)` installed (disabled ones
/// wait for the test) and waits until the right arm moves.
async fn start(prefix: &str, rules: impl FnOnce(&Keys, f64) -> Vec<Rule>) -> Rig {
    let mut s = scenario("single-point");
    s.run.duration_s = 60.0;
    let period_s = 1.0 / s.control.rate_hz;
    let session = session().await;
    let keys = fresh_keys(prefix);
    let faults = faults::install(
        &session,
        FaultSpec {
            seed: 5,
            rules: rules(&keys, period_s),
        },
    )
    .expect("the spec is valid");
    let arms = Probe::<ArmState>::deep(&session, keys.arm_state(ArmName::Right), 100_000).await;
    let status = Probe::<RegulationStatus>::deep(&session, keys.regulation_status(), 100_000).await;
    let act = Probe::<ActuationReport>::deep(&session, keys.actuation_status(), 100_000).await;
    let stop = Shutdown::new();
    let seed = s.run.seed;
    let cfg = RunConfig::new(s, ControllerKind::Pathset, ClockKind::Realtime, seed);
    let attach = RunAttach {
        session: Some(session.clone()),
        keys: Some(keys.clone()),
        stop: Some(stop.clone()),
        ..RunAttach::default()
    };
    let run = tokio::spawn(async move {
        run_embedded_with(&cfg, attach)
            .await
            .map(|o| o.report)
            .map_err(|e| format!("{e:#}"))
    });
    let rig = Rig {
        session,
        keys,
        faults,
        stop,
        run,
        arms,
        status,
        act,
        period_s,
    };
    // the exploratory motions and planning come first (generous): then mid-task
    assert!(
        wait_for(&rig.status, Duration::from_secs(90), |s| s.body.phase
            == Phase::Tracking)
        .await
        .is_some(),
        "the task never got to tracking: {:?}",
        rig.last_status()
    );
    rig.arms.drain();
    assert!(
        wait_for(&rig.arms, Duration::from_secs(90), |a| speed(&a.body)
            > MOVING_M_S)
        .await
        .is_some(),
        "the right arm never moved"
    );
    rig
}

impl Rig {
    /// Ends the run and checks it ended cleanly and without an end-effector contact.
    async fn finish(self) -> RunReport {
        self.stop.trigger();
        let r = self
            .run
            .await
            .expect("the run task does not panic")
            .expect("the run completes");
        eprintln!("{}", r.summary());
        assert!(r.service_errors.is_empty(), "{:?}", r.service_errors);
        assert_eq!(r.ee_obstacle_contacts, 0, "{}", r.summary());
        faults::uninstall(&self.session);
        r
    }

    /// Every right-arm state for `d`: at rest, where it was, and in the given mode.
    /// Asserts that every arm state for `d` is at rest at `at`; returns their modes.
    async fn assert_still(&self, d: Duration, at: Point, what: &str) -> Vec<ArmMode> {
        let until = tokio::time::Instant::now() + d;
        let mut modes = Vec::new();
        while let Some(a) = self
            .arms
            .next_within(until.saturating_duration_since(tokio::time::Instant::now()))
            .await
        {
            modes.push(a.body.mode);
            assert!(
                speed(&a.body) < REST_M_S && a.body.ee_px.dist(at) < 0.5,
                "{what}: the arm moved: {:?} at {:?} (was at {at:?})",
                a.body.velocity_m_s,
                a.body.ee_px
            );
        }
        assert!(
            modes.len() >= 5,
            "{what}: only {} arm states in {d:?}",
            modes.len()
        );
        modes
    }

    fn last_status(&self) -> Option<RegulationStatus> {
        self.status.drain().pop().map(|e| e.body)
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn commands_delayed_past_two_control_periods_trip_the_watchdog() {
    let _one = SERIAL.lock().await;
    let rig = start("watchdog", |k, period| {
        // three control periods: every command arrives older than the watchdog allows
        let mut r = Rule::on(k.velocity_command());
        r.delay_ms = Some(DelayMs::Fixed(3.0 * period * 1e3));
        r.enabled = false;
        vec![r]
    })
    .await;
    let trips_before = rig.act.drain().last().map_or(0, |a| a.body.watchdog_trips);
    rig.faults.set_enabled(0, true);
    let t0 = std::time::Instant::now();
    let tripped = wait_for(&rig.act, Duration::from_secs(5), |a| {
        a.body.watchdog_trips > trips_before && a.body.arms.iter().all(|x| x.watchdog_tripped)
    })
    .await
    .expect("the watchdog did not trip");
    let trip_ms = t0.elapsed().as_secs_f64() * 1e3;
    // the arm decelerates within its acceleration limit, then stays at rest
    let rest = wait_for(&rig.arms, Duration::from_secs(5), |a| {
        speed(&a.body) < REST_M_S
    })
    .await
    .expect("the arm did not come to rest");
    let rest_ms = t0.elapsed().as_secs_f64() * 1e3;
    eprintln!(
        "watchdog tripped {trip_ms:.0} ms and the arm was at rest {rest_ms:.0} ms after the \
         commands started arriving {:.0} ms late (trips {} -> {})",
        3.0 * rig.period_s * 1e3,
        trips_before,
        tripped.body.watchdog_trips
    );
    let mut modes = rig
        .assert_still(
            Duration::from_millis(1500),
            rest.body.ee_px,
            "while commands are late",
        )
        .await;
    // actuation kept the stream alive with zeros: the arm never faulted on its own timeout
    // (every state since the trip, the ones assert_still read and any queued after them)
    assert!(
        rig.faults
            .count_of(&rig.keys.velocity_command(), Action::Delay)
            > 10
    );
    modes.extend(rig.arms.drain().iter().map(|a| a.body.mode));
    modes.push(rest.body.mode);
    assert!(
        modes.iter().all(|m| *m == ArmMode::Operational),
        "{modes:?}"
    );
    // fresh commands again: the watchdog lets go and the arm moves
    rig.faults.set_enabled(0, false);
    assert!(
        wait_for(&rig.arms, Duration::from_secs(10), |a| speed(&a.body)
            > MOVING_M_S)
        .await
        .is_some(),
        "the arm did not move again with fresh commands"
    );
    let r = rig.finish().await;
    assert!(r.final_phase.is_some());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_arm_fault_mid_task_pauses_and_the_task_resumes_after_clear_fault() {
    let _one = SERIAL.lock().await;
    let rig = start("armfault", |k, _| {
        // the right arm's command stream is lost: the arm's own timeout faults it
        let mut r = Rule::on(k.arm_command(ArmName::Right));
        r.drop = 1.0;
        r.enabled = false;
        vec![r]
    })
    .await;
    rig.faults.set_enabled(0, true);
    let faulted = wait_for(&rig.arms, Duration::from_secs(5), |a| {
        a.body.mode == ArmMode::Fault(FaultCode::CommandTimeout)
    })
    .await
    .expect("the arm did not fault");
    rig.faults.set_enabled(0, false);
    // regulation pauses on actuation's pause request
    assert!(
        wait_for(&rig.status, Duration::from_secs(5), |s| s.body.phase
            == Phase::Paused)
        .await
        .is_some(),
        "regulation did not pause: {:?}",
        rig.last_status()
    );
    // the faulted arm decelerated to rest and stays there
    let rest = wait_for(&rig.arms, Duration::from_secs(5), |a| {
        speed(&a.body) < REST_M_S
    })
    .await
    .expect("the faulted arm did not come to rest");
    rig.assert_still(Duration::from_secs(1), rest.body.ee_px, "while faulted")
        .await;
    let st = rig.last_status().expect("status keeps coming while paused");
    assert_eq!(st.phase, Phase::Paused, "{}", st.message);
    eprintln!(
        "faulted at t = {:.2} s; paused: {}",
        faulted.stamp_ns as f64 * 1e-9,
        st.message
    );
    // clear the fault: the arm is operational and regulation resumes by itself
    let arms = clear_fault(&rig.session, &rig.keys, ArmName::Right).await;
    assert!(arms
        .iter()
        .any(|a| a.arm == ArmName::Right && a.mode == ArmMode::Operational));
    let resumed = wait_for(&rig.status, Duration::from_secs(5), |s| {
        s.body.phase != Phase::Paused
    })
    .await
    .expect("regulation did not resume after clear_fault");
    assert!(
        !matches!(resumed.body.phase, Phase::Failed | Phase::Stopped),
        "{:?}: {}",
        resumed.body.phase,
        resumed.body.message
    );
    assert!(
        wait_for(&rig.arms, Duration::from_secs(10), |a| speed(&a.body)
            > MOVING_M_S)
        .await
        .is_some(),
        "the arm did not move again after clear_fault"
    );
    rig.finish().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn estop_mid_task_stops_both_arms_until_released_and_resumed() {
    let _one = SERIAL.lock().await;
    let rig = start("estop", |_, _| Vec::new()).await;
    let both = Probe::<ArmState>::deep(&rig.session, rig.keys.arm_state_all(), 100_000).await;
    let engaged = estop(&rig.session, &rig.keys, true).await;
    // the plant answers after the substep that engaged it: both arms already at rest
    assert_eq!(engaged.len(), 2);
    for a in &engaged {
        assert!(a.estop, "{:?}", a.arm);
        assert_eq!(speed(a), 0.0, "{:?} still moving in e-stop", a.arm);
    }
    let at = |arm: ArmName, arms: &[ArmState]| {
        arms.iter()
            .find(|a| a.arm == arm)
            .map(|a| a.ee_px)
            .expect("both arms reported")
    };
    let right_at = at(ArmName::Right, &engaged);
    // every state published after it (the next one comes within one camera period) too
    let first = both.next(Duration::from_secs(1)).await;
    assert!(first.body.estop && speed(&first.body) == 0.0);
    rig.assert_still(Duration::from_secs(1), right_at, "in e-stop")
        .await;
    for a in both.drain() {
        assert!(a.body.estop && speed(&a.body) == 0.0, "{:?}", a.body);
        assert!(a.body.ee_px.dist(at(a.body.arm, &engaged)) < 1e-9);
    }
    assert!(
        wait_for(&rig.status, Duration::from_secs(2), |s| s.body.phase
            == Phase::Paused)
        .await
        .is_some(),
        "regulation did not pause on the e-stop"
    );
    // released: the arms are idle; enabled again: operational; still nothing moves
    let released = estop(&rig.session, &rig.keys, false).await;
    assert!(released.iter().all(|a| !a.estop && a.mode == ArmMode::Idle));
    rig.assert_still(Duration::from_millis(500), right_at, "released")
        .await;
    for arm in ArmName::ALL {
        let arms = clear_fault(&rig.session, &rig.keys, arm).await;
        assert!(arms
            .iter()
            .any(|a| a.arm == arm && a.mode == ArmMode::Operational));
    }
    rig.assert_still(Duration::from_secs(1), right_at, "enabled, not resumed")
        .await;
    let st = rig.last_status().expect("status keeps coming while paused");
    assert_eq!(st.phase, Phase::Paused, "resumed by itself: {}", st.message);
    // resumed on request: the task goes on
    let after = control(&rig.session, &rig.keys, ControlAction::Resume).await;
    assert_ne!(after.phase, Phase::Paused, "{}", after.message);
    assert!(
        wait_for(&rig.arms, Duration::from_secs(10), |a| speed(&a.body)
            > MOVING_M_S)
        .await
        .is_some(),
        "the arm did not move after resume"
    );
    rig.finish().await;
}
