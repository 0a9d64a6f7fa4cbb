//! Regulation gone mid-task, realtime, in process ([`dom_tests::Stack`]): actuation stops
//! both arms when regulation's liveliness token goes — killed (its task aborted mid-await,
//! as a crash: the token goes with it) or stopped gracefully (its shutdown token, as
//! `dom serve` on SIGTERM) — at once, not on its watchdog, so that no arm faults on its own
//! 100 ms command timeout. bending-move: a strip held by both arms.
//!
//! Checked, from the plant's arm states and actuation's status:
//! * both arms at rest within [`STOP_LIMIT_MS`] of plant time after regulation's last
//!   command (docs/deployment.md's 100 ms, `deploy/test.sh`'s limit for the same claim across
//!   containers);
//! * killed right after one of regulation's commands, both arms are at rest within
//!   [`TOKEN_LIMIT_MS`] of it, before actuation's 80 ms watchdog could have tripped: the
//!   zero came from the token's withdrawal; actuation counts that loss as one watchdog trip
//!   and no other trip follows;
//! * no arm faulted, for a second after.
//!
//! Timing: the limits are plant time (the realtime plant's stamps), 100 ms and 60 ms; the
//! wall-clock waits are generous bounds for the task to reach tracking (90 s) and for the
//! arms to stop (3 s).
use dom_proto::keys::Service;
use dom_proto::msg::{ActuationReport, ArmMode, ArmState, VelocityCommand};
use dom_proto::scenario::{ArmName, ClockKind};
use dom_tests::{fresh_keys, scenario, session, speed, wait_for, Probe, Stack};
use std::collections::BTreeMap;
use std::time::Duration;

static SERIAL: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

/// Both arms at rest within this much plant time of regulation's last command, ms.
const STOP_LIMIT_MS: f64 = 100.0;
/// ... and within this much when regulation goes right after a command: below the 80 ms
/// watchdog (`WATCHDOG_PERIODS` × 40 ms), so the stop came from the token's withdrawal, ms.
const TOKEN_LIMIT_MS: f64 = 60.0;
const REST_M_S: f64 = 1e-4;
const MOVING_M_S: f64 = 5e-3;

#[derive(Clone, Copy, Debug)]
enum Gone {
    Killed,
    Stopped,
}

async fn regulation_gone_stops_both_arms_at_once(how: Gone) {
    let _one = SERIAL.lock().await;
    let s = scenario("bending-move");
    let session = session().await;
    let keys = fresh_keys(&format!("regulation-{how:?}").to_lowercase());
    let arms = Probe::<ArmState>::deep(&session, keys.arm_state_all(), 200_000).await;
    let cmds = Probe::<VelocityCommand>::deep(&session, keys.velocity_command(), 100_000).await;
    let act = Probe::<ActuationReport>::deep(&session, keys.actuation_status(), 100_000).await;
    let mut stack = Stack::new(session.clone(), keys.clone(), s, ClockKind::Realtime);
    stack.start_all().await;
    // both arms moving under regulation's commands
    let mut speeds: BTreeMap<ArmName, f64> = BTreeMap::new();
    let moving = wait_for(&arms, Duration::from_secs(90), |a| {
        speeds.insert(a.body.arm, speed(&a.body));
        speeds.len() == 2 && speeds.values().all(|v| *v > MOVING_M_S)
    })
    .await;
    assert!(moving.is_some(), "both arms never moved together");
    let trips_before = act.drain().pop().map(|a| a.body.watchdog_trips);
    // right after one of regulation's commands, so that its watchdog (80 ms from that
    // command) cannot be what stops the arms within TOKEN_LIMIT_MS
    cmds.drain();
    let mut last_cmd = cmds.next(Duration::from_secs(5)).await;
    let t0 = std::time::Instant::now();
    match how {
        Gone::Killed => stack.kill(Service::Regulation).await,
        Gone::Stopped => stack.stop(Service::Regulation).await,
    }
    // both arms at rest: the first arm-state stamp from which both report rest
    let mut last: BTreeMap<ArmName, (f64, ArmMode)> = BTreeMap::new();
    let rest = wait_for(&arms, Duration::from_secs(3), |a| {
        last.insert(a.body.arm, (speed(&a.body), a.body.mode));
        last.len() == 2 && last.values().all(|(v, _)| *v < REST_M_S)
    })
    .await
    .expect("the arms did not come to rest without regulation");
    let wall_ms = t0.elapsed().as_secs_f64() * 1e3;
    if let Some(later) = cmds.drain().pop() {
        last_cmd = later;
    }
    let plant_ms = (rest.stamp_ns as f64 - last_cmd.stamp_ns as f64) * 1e-6;
    eprintln!(
        "regulation {how:?}: both arms at rest {plant_ms:.0} ms (plant time) after its last \
         command, {wall_ms:.0} ms (wall) after it went"
    );
    assert!(
        plant_ms <= STOP_LIMIT_MS,
        "{how:?}: at rest {plant_ms:.0} ms after regulation's last command (limit {STOP_LIMIT_MS} ms)"
    );
    assert!(
        plant_ms < TOKEN_LIMIT_MS,
        "{how:?}: at rest {plant_ms:.0} ms after regulation's last command: not at once on \
         the token, the watchdog (80 ms) may have stopped the arms"
    );
    // a second later: nothing faulted, nothing moves, and the watchdog never tripped
    tokio::time::sleep(Duration::from_secs(1)).await;
    for a in arms.drain() {
        assert_eq!(a.body.mode, ArmMode::Operational, "{how:?}: {:?}", a.body);
        assert!(speed(&a.body) < REST_M_S, "{how:?}: moved: {:?}", a.body);
    }
    let trips_after = act.drain().pop().map(|a| a.body.watchdog_trips);
    assert!(
        trips_before.is_some() && trips_after.is_some(),
        "actuation reported"
    );
    // the source loss counts as one trip (dom_actuation::Actuator::source_lost); a watchdog
    // trip after it would be a second
    assert_eq!(
        trips_after,
        trips_before.map(|t| t + 1),
        "{how:?}: one trip, the source loss"
    );
    let errors = stack.shutdown().await;
    assert!(errors.is_empty(), "{errors:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn regulation_killed_actuation_stops_both_arms_on_its_token() {
    regulation_gone_stops_both_arms_at_once(Gone::Killed).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn regulation_stopped_actuation_stops_both_arms_on_its_token() {
    regulation_gone_stops_both_arms_at_once(Gone::Stopped).await;
}
