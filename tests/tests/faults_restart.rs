//! Services killed and started again in-process, in realtime and in lockstep: the plant and
//! every service run as their own tasks on one session ([`dom_tests::Stack`]); a kill aborts
//! a service's task mid-await, as a crash would, so its subscribers, queryables and
//! liveliness token go.
//!
//! * perception killed mid-run, realtime: regulation gets no state, sends no command, and
//!   actuation's watchdog brings the arm to rest — nothing moves on the last (stale) data;
//!   perception started again, the task goes on and succeeds, no
//!   end-effector contact;
//! * perception killed mid-run, lockstep: the frame being answered gets no answer, so the
//!   plant waits — plant time stands still, nothing moves at all; started again, perception
//!   never sees that frame (it went out while perception was gone), so the plant steps over
//!   it on its lockstep timeout (a miss; shortened to 3 s here, 30 s by default) and the task
//!   goes on and succeeds, no end-effector contact;
//! * the planner killed while it answers a replan (both clocks): regulation keeps the plan
//!   it had ("replanning failed; tracking the old plan"); the arm rests while regulation
//!   waits for the planning services (realtime: actuation's watchdog; lockstep: the plant
//!   waits for the frame's answer); the planner started again, the next replan gives a new
//!   plan. In lockstep the task runs at full speed between the test's steps and could end
//!   before the second replan, so regulation is paused around the replans there (a paused
//!   regulation still answers every frame, with holds, so the plant keeps stepping, and it
//!   still replans on request) and resumed after.

use dom_cli::report::Recorder;
use dom_proto::keys::Service;
use dom_proto::msg::{
    ArmMode, ArmState, ControlAction, Phase, PivotPlanReply, PivotPlanRequest, RegulationStatus,
    TaskPlan, Truth, VelocityCommand,
};
use dom_proto::scenario::{ArmName, ClockKind, ControllerKind, Scenario};
use dom_proto::wire::Envelope;
use dom_runtime::typed::serve_rpc;
use dom_runtime::Node;
use dom_tests::{control, fresh_keys, scenario, session, speed, wait_for, Probe, Stack, PIPELINE};
use std::time::Duration;

static SERIAL: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

const REST_M_S: f64 = 1e-4;
const MOVING_M_S: f64 = 5e-3;

/// Every right-arm state for `d` at rest where the first one was.
async fn assert_still(arms: &Probe<ArmState>, d: Duration, what: &str) {
    let until = tokio::time::Instant::now() + d;
    let mut at = None;
    let mut n = 0;
    while let Some(a) = arms
        .next_within(until.saturating_duration_since(tokio::time::Instant::now()))
        .await
    {
        n += 1;
        let p = *at.get_or_insert(a.body.ee_px);
        assert!(
            speed(&a.body) < REST_M_S && a.body.ee_px.dist(p) < 0.5,
            "{what}: the arm moved: {:?} at {:?}",
            a.body.velocity_m_s,
            a.body.ee_px
        );
    }
    assert!(n >= 5, "{what}: only {n} arm states in {d:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn perception_killed_mid_run_nothing_moves_on_stale_data_then_it_recovers() {
    let _one = SERIAL.lock().await;
    let s = scenario("single-point");
    let session = session().await;
    let keys = fresh_keys("kill-perception");
    let arms = Probe::<ArmState>::deep(&session, keys.arm_state(ArmName::Right), 100_000).await;
    let cmds = Probe::<VelocityCommand>::deep(&session, keys.velocity_command(), 100_000).await;
    let status = Probe::<RegulationStatus>::deep(&session, keys.regulation_status(), 100_000).await;
    let truth = Probe::<Truth>::deep(&session, keys.truth(), 100_000).await;
    let mut stack = Stack::new(
        session.clone(),
        keys.clone(),
        s.clone(),
        ClockKind::Realtime,
    );
    stack.start_all().await;
    assert!(
        wait_for(&arms, Duration::from_secs(90), |a| speed(&a.body)
            > MOVING_M_S)
        .await
        .is_some(),
        "the arm never moved"
    );
    stack.kill(Service::Perception).await;
    let t0 = std::time::Instant::now();
    // a command already on its way may still come; then nothing
    tokio::time::sleep(Duration::from_millis(200)).await;
    cmds.drain();
    let rest = wait_for(&arms, Duration::from_secs(3), |a| speed(&a.body) < REST_M_S)
        .await
        .expect("the arm did not come to rest without perception");
    eprintln!(
        "perception killed: arm at rest after {:.0} ms",
        t0.elapsed().as_secs_f64() * 1e3
    );
    let _ = rest;
    assert_still(&arms, Duration::from_millis(1500), "perception dead").await;
    let late = cmds.drain();
    assert!(
        late.is_empty(),
        "regulation commanded without perception: {} commands",
        late.len()
    );
    // started again: the task goes on and succeeds
    stack.start(Service::Perception).await;
    moves_again_then_ends_clean(stack, &s, &arms, &status, &truth, Vec::new(), 10).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn lockstep_perception_killed_the_plant_waits_then_steps_over_the_unanswered_frame() {
    let _one = SERIAL.lock().await;
    let s = scenario("single-point");
    let session = session().await;
    let keys = fresh_keys("kill-perception-lockstep");
    let arms = Probe::<ArmState>::deep(&session, keys.arm_state(ArmName::Right), 100_000).await;
    let status = Probe::<RegulationStatus>::deep(&session, keys.regulation_status(), 100_000).await;
    let truth = Probe::<Truth>::deep(&session, keys.truth(), 100_000).await;
    let mut stack = Stack::new(
        session.clone(),
        keys.clone(),
        s.clone(),
        ClockKind::Lockstep,
    );
    let timeout = Duration::from_secs(3);
    stack.lockstep_timeout = timeout;
    stack.start_all().await;
    assert!(
        wait_for(&arms, Duration::from_secs(60), |a| speed(&a.body)
            > MOVING_M_S)
        .await
        .is_some(),
        "the arm never moved"
    );
    stack.kill(Service::Perception).await;
    let t0 = std::time::Instant::now();
    // a frame already answered may still be stepped; then plant time stands still
    tokio::time::sleep(Duration::from_millis(300)).await;
    arms.drain();
    let mut seen: Vec<Truth> = truth.drain().into_iter().map(|t| t.body).collect();
    let last = seen.last().cloned().expect("frames before the kill");
    assert!(
        truth
            .next_within(timeout - Duration::from_millis(700))
            .await
            .is_none(),
        "the plant stepped without an answer"
    );
    assert!(arms.drain().is_empty(), "the arm states went on");
    eprintln!(
        "perception killed: plant time stands at {:.2} s",
        last.stamp_ns as f64 * 1e-9
    );
    // started again: the unanswered frame is stepped over on the lockstep timeout, then the
    // frames are answered again and the arm moves
    stack.start(Service::Perception).await;
    let next = truth.next(Duration::from_secs(10)).await.body;
    let waited = t0.elapsed();
    seen.push(next.clone());
    eprintln!(
        "the plant stepped again {:.0} ms after the kill, at {:.2} s",
        waited.as_secs_f64() * 1e3,
        next.stamp_ns as f64 * 1e-9
    );
    assert!(next.stamp_ns > last.stamp_ns);
    assert!(
        waited >= timeout - Duration::from_millis(300),
        "stepped after {waited:?}, before the lockstep timeout"
    );
    moves_again_then_ends_clean(stack, &s, &arms, &status, &truth, seen, 20).await;
}

/// With perception back: the arm moves again within `move_within_s`, the task succeeds, no
/// service failed, and over the whole run (`seen`, then what `truth` holds) no end-effector
/// touched an obstacle and the arm never left operational mode.
async fn moves_again_then_ends_clean(
    stack: Stack,
    s: &Scenario,
    arms: &Probe<ArmState>,
    status: &Probe<RegulationStatus>,
    truth: &Probe<Truth>,
    mut seen: Vec<Truth>,
    move_within_s: u64,
) {
    assert!(
        wait_for(arms, Duration::from_secs(move_within_s), |a| speed(&a.body)
            > MOVING_M_S)
        .await
        .is_some(),
        "the arm did not move again with perception back"
    );
    let end = wait_for(status, Duration::from_secs(120), |st| {
        st.body.phase.is_final()
    })
    .await
    .expect("the task did not end");
    eprintln!("ended {:?}: {}", end.body.phase, end.body.message);
    assert_eq!(
        end.body.phase,
        Phase::Succeeded,
        "perception's restart cost the task: {}",
        end.body.message
    );
    let errors = stack.shutdown().await;
    assert!(errors.is_empty(), "{errors:?}");
    let mut rec = Recorder::new(s, ControllerKind::Pathset, s.run.seed).unwrap();
    seen.extend(truth.drain().into_iter().map(|t| t.body));
    for t in &seen {
        rec.on_truth(t);
    }
    let r = rec.finish(Some(&end.body), &[]);
    eprintln!("{}", r.summary());
    assert_eq!(r.ee_obstacle_contacts, 0, "{}", r.summary());
    assert!(arms
        .drain()
        .iter()
        .all(|a| a.body.mode == ArmMode::Operational));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn planner_killed_during_a_replan_the_old_plan_is_kept_then_replanning_works() {
    planner_killed_during_a_replan(ClockKind::Realtime).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn lockstep_planner_killed_during_a_replan_the_old_plan_is_kept_then_replanning_works() {
    planner_killed_during_a_replan(ClockKind::Lockstep).await;
}

async fn planner_killed_during_a_replan(clock: ClockKind) {
    let _one = SERIAL.lock().await;
    let lockstep = clock == ClockKind::Lockstep;
    let mut s = scenario("single-point");
    if lockstep {
        // paused, the plant steps at full speed: room for the test's steps (module docs)
        s.run.duration_s = 600.0;
    }
    let session = session().await;
    let keys = fresh_keys("kill-planner");
    let arms = Probe::<ArmState>::deep(&session, keys.arm_state(ArmName::Right), 100_000).await;
    let status = Probe::<RegulationStatus>::deep(&session, keys.regulation_status(), 100_000).await;
    let plans = Probe::<TaskPlan>::deep(&session, keys.regulation_plan(), 100_000).await;
    let mut stack = Stack::new(session.clone(), keys.clone(), s, clock);
    // the planner is the real one, behind a handler that says when a request has come
    let (seen_tx, mut seen) = tokio::sync::mpsc::unbounded_channel::<()>();
    for service in PIPELINE {
        if service != Service::Planner {
            stack.start(service).await;
            continue;
        }
        let node = Node::on_session(session.clone(), keys.clone(), Service::Planner)
            .await
            .unwrap();
        let tx = seen_tx.clone();
        stack
            .start_custom(Service::Planner, |stop| async move {
                serve_rpc::<PivotPlanRequest, PivotPlanReply, _>(
                    &node,
                    node.keys().planner_rpc(),
                    stop,
                    move |req: Envelope<PivotPlanRequest>| {
                        let _ = tx.send(());
                        dom_planner::service::handle(&req.body)
                    },
                )
                .await
                .map_err(|e| e.to_string())
            })
            .await;
    }
    let first_plan = plans.next(Duration::from_secs(90)).await;
    assert!(
        wait_for(&arms, Duration::from_secs(60), |a| speed(&a.body)
            > MOVING_M_S)
        .await
        .is_some(),
        "the arm never moved"
    );
    if lockstep {
        control(&session, &keys, ControlAction::Pause).await;
    }
    while seen.try_recv().is_ok() {}
    let before = control(&session, &keys, ControlAction::Replan).await;
    assert!(!before.phase.is_final(), "{:?}", before.phase);
    // the planner has the replan's first request: kill it now
    tokio::time::timeout(Duration::from_secs(20), seen.recv())
        .await
        .expect("regulation did not ask the planner");
    stack.kill(Service::Planner).await;
    let t0 = std::time::Instant::now();
    // regulation gives up on the replan, says so in the status of the step that follows, and
    // keeps tracking the old plan (read up to that status: it may be out before this line)
    let next = wait_for(&status, Duration::from_secs(45), |s| {
        s.body.message.starts_with("replanning failed")
    })
    .await
    .expect("no status said the replan failed");
    eprintln!(
        "{clock:?}: planner killed; regulation back after {:.0} ms in {:?}: {}",
        t0.elapsed().as_secs_f64() * 1e3,
        next.body.phase,
        next.body.message
    );
    // still on the plan it had: a phase with a plan (not planning again, not ended)
    assert!(
        matches!(
            next.body.phase,
            Phase::Tracking | Phase::EePath | Phase::Fine | Phase::Paused
        ),
        "after the failed replan {:?} (was {:?}): {}",
        next.body.phase,
        before.phase,
        next.body.message
    );
    if !lockstep {
        // and it tracks the old plan: the arm moves again before the planner is back
        assert!(
            wait_for(&arms, Duration::from_secs(20), |a| speed(&a.body)
                > MOVING_M_S)
            .await
            .is_some(),
            "the arm did not move on the old plan"
        );
    }
    assert!(plans.drain().is_empty(), "a plan came without a planner");
    // planner back: the next replan plans anew and the task goes on
    stack.start(Service::Planner).await;
    control(&session, &keys, ControlAction::Replan).await;
    let second_plan = plans.next(Duration::from_secs(60)).await;
    assert!(second_plan.stamp_ns > first_plan.stamp_ns);
    if lockstep {
        control(&session, &keys, ControlAction::Resume).await;
    }
    assert!(
        wait_for(&arms, Duration::from_secs(20), |a| speed(&a.body)
            > MOVING_M_S)
        .await
        .is_some(),
        "the arm did not move on the new plan"
    );
    // the newest status; none may have come since the last read (the arm moved at once)
    let st = match status.drain().pop() {
        Some(st) => st.body,
        None => status.next(Duration::from_secs(5)).await.body,
    };
    assert!(
        !matches!(st.phase, Phase::Failed | Phase::Stopped),
        "{:?}: {}",
        st.phase,
        st.message
    );
    let errors = stack.shutdown().await;
    assert!(errors.is_empty(), "{errors:?}");
}
