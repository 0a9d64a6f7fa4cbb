//! Corrupted and truncated payloads on the subscribed keys of a running closed loop
//! (single-point, `dom run`'s embedded stack): the fault injector mangles a few percent of
//! the samples of each key. Every mangled sample must be refused and counted by every
//! subscriber of its key (and nothing else refused as undecodable), no service may fail or
//! panic, the arm may move only on intact commands, and the run ends with a clear status and
//! no end-effector contact.
//!
//! * **realtime**: every key some service subscribes to — observations, arm states,
//!   perception states, velocity commands, actuation status, arm commands, regulation
//!   status and plan;
//! * **lockstep**: the keys whose loss lockstep answers by itself, deterministically —
//!   the plant's own observations (its publisher says a mangled frame is lost, so it steps
//!   over it as over a dropped one: tests/tests/faults_drop.rs) and the right arm's states
//!   (the plant knows those went out mangled; actuation and regulation keep the state they
//!   had), and the keys off the frame's chain (actuation status, regulation status and
//!   plan); the same seed and spec must give the same run. The chain from a frame to its
//!   answer does not apply: a mangled perception state, velocity command or arm command
//!   leaves a frame that went out unanswered, and nothing but the plant's wall-clock
//!   lockstep timeout (30 s by default) can step over it — neither deterministic nor quick.
//!   The left arm's state stays intact too: actuation's plant clock moves on the arm
//!   states, and a frame with every arm state lost would leave it one frame behind, so the
//!   frame's command would be refused as from the future and the frame left unanswered in
//!   the same way.

use dom_cli::report::RunReport;
use dom_cli::run::{run_embedded_with, RunAttach, RunConfig};
use dom_proto::keys::{Keys, Service};
use dom_proto::msg::Phase;
use dom_proto::scenario::{ArmName, ClockKind, ControllerKind};
use dom_runtime::faults::{self, Action, FaultSpec, Rule};
use dom_tests::{fresh_keys, scenario, session};

/// Keys with their subscribers.
type Subscribed = Vec<(String, Vec<Service>)>;

/// A run of single-point on `keys` with 3 % + 3 % of the samples of every key of
/// `subscribed` mangled; checks that each was refused and counted by each subscriber, and
/// that the first `at_frame_rate` keys (streams at the frame rate) were hit at all; returns
/// the report.
async fn run_mangled(
    clock: ClockKind,
    keys: Keys,
    subscribed: &Subscribed,
    at_frame_rate: usize,
    duration_s: Option<f64>,
) -> RunReport {
    let mut s = scenario("single-point");
    if let Some(d) = duration_s {
        s.run.duration_s = d;
    }
    let session = session().await;
    let rules = subscribed
        .iter()
        .map(|(k, _)| {
            let mut r = Rule::on(k.clone());
            r.corrupt = 0.03;
            r.truncate = 0.03;
            r
        })
        .collect();
    let handle = faults::install(&session, FaultSpec { seed: 9, rules }).expect("valid spec");
    let seed = s.run.seed;
    let cfg = RunConfig::new(s, ControllerKind::Pathset, clock, seed);
    let attach = RunAttach {
        session: Some(session.clone()),
        keys: Some(keys.clone()),
        ..RunAttach::default()
    };
    let out = run_embedded_with(&cfg, attach)
        .await
        .unwrap_or_else(|e| panic!("{e:#}"));
    let r = out.report;
    eprintln!("{clock:?}: {}", r.summary());
    // the nodes are gone with the run; their counters are still held here
    let stats = handle.node_stats();
    faults::uninstall(&session);
    assert!(r.service_errors.is_empty(), "{:?}", r.service_errors);
    assert_eq!(r.ee_obstacle_contacts, 0, "{}", r.summary());
    let phase = r.final_phase.expect("regulation reported a status");
    assert!(phase.is_final(), "{phase:?}: {}", r.message);
    assert!(r.frames > 100, "the loop hardly ran: {} frames", r.frames);

    let mut total = 0;
    for (key, subs) in subscribed {
        let mangled =
            handle.count_of(key, Action::Corrupt) + handle.count_of(key, Action::Truncate);
        total += mangled;
        for service in subs {
            let (_, st) = stats
                .iter()
                .find(|(s, _)| s == service)
                .unwrap_or_else(|| panic!("{service} registered no counters"));
            let refused = st.rejected_on(key).get("not_json").copied().unwrap_or(0);
            eprintln!("{key}: {mangled} mangled, {service} refused {refused}");
            // each mangled sample refused (a few sent as the run stopped may be unread),
            // nothing intact refused as undecodable
            assert!(
                refused <= mangled && refused + 3 >= mangled,
                "{key}: {mangled} mangled, {service} refused {refused} as not JSON"
            );
        }
    }
    for (key, _) in subscribed.iter().take(at_frame_rate) {
        let n = handle.count_of(key, Action::Corrupt) + handle.count_of(key, Action::Truncate);
        assert!(n > 0, "{key}: nothing was mangled");
    }
    eprintln!("{total} samples mangled in all");
    r
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn mangled_payloads_on_every_subscribed_key_are_refused_and_counted() {
    let keys = fresh_keys("corrupt");
    // every key some service subscribes to, with its subscribers (truth, which only the
    // run's report reads, stays clean: it is the measurement)
    let subscribed: Subscribed = vec![
        (keys.observation(), vec![Service::Perception]),
        (
            keys.arm_state(ArmName::Right),
            vec![Service::Regulation, Service::Actuation],
        ),
        (
            keys.arm_state(ArmName::Left),
            vec![Service::Regulation, Service::Actuation],
        ),
        (keys.perception_state(), vec![Service::Regulation]),
        (keys.velocity_command(), vec![Service::Actuation]),
        (keys.actuation_status(), vec![Service::Regulation]),
        (keys.arm_command(ArmName::Right), vec![Service::Plant]),
        (keys.regulation_status(), vec![Service::Cli]),
        (keys.regulation_plan(), vec![Service::Cli]),
    ];
    let r = run_mangled(
        ClockKind::Realtime,
        keys,
        &subscribed,
        8,
        Some(REALTIME_LIMIT_S),
    )
    .await;
    // cut by the test's limit (single-point needs about twice as long), not failed, stopped
    // or faulted: the task was still going when the limit came
    assert_eq!(r.final_phase, Some(Phase::TimedOut), "{}", r.summary());
    assert!(
        (r.duration_s - REALTIME_LIMIT_S).abs() < 0.5,
        "{}",
        r.summary()
    );
}

/// The realtime run's limit, s (sim time = wall time): long enough for the loop to run
/// through exploring, planning and tracking under corruption, short of the task's end.
const REALTIME_LIMIT_S: f64 = 12.0;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn lockstep_mangled_frames_and_states_are_refused_counted_and_the_run_is_the_same() {
    // the rig name is part of every key and so of every decision: both runs use the same
    let keys = Keys::new("corrupt-lockstep").expect("a valid rig name");
    let subscribed: Subscribed = vec![
        (keys.observation(), vec![Service::Perception]),
        (
            keys.arm_state(ArmName::Right),
            vec![Service::Regulation, Service::Actuation],
        ),
        (keys.actuation_status(), vec![Service::Regulation]),
        (keys.regulation_status(), vec![Service::Cli]),
        (keys.regulation_plan(), vec![Service::Cli]),
    ];
    // to the scenario's own limit: the task succeeds despite the corruption
    let a = run_mangled(ClockKind::Lockstep, keys.clone(), &subscribed, 4, None).await;
    assert!(a.success, "{}", a.summary());
    assert_eq!(a.final_phase, Some(Phase::Succeeded), "{}", a.message);
    let b = run_mangled(ClockKind::Lockstep, keys, &subscribed, 4, None).await;
    assert_eq!(a.frames, b.frames);
    assert_eq!(a.duration_s, b.duration_s);
    assert_eq!(a.final_feature_error, b.final_feature_error);
    assert_eq!(a.feedback_paths, b.feedback_paths);
    assert_eq!(a.ee_paths, b.ee_paths);
    assert_eq!(a.final_phase, b.final_phase);
}
