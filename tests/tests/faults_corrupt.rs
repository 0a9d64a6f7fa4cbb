//! Corrupted and truncated payloads on every subscribed key of a running closed loop
//! (realtime single-point, `dom run`'s embedded stack): the fault injector mangles a few
//! percent of the samples of every key a service subscribes to — observations, arm states,
//! perception states, velocity commands, actuation status, arm commands, regulation status
//! and plan. Every mangled sample must be refused and counted by every subscriber of its key
//! (and nothing else refused as undecodable), no service may fail or panic, the arm may move
//! only on intact commands (the plant refused every mangled one), and the run ends with a
//! clear status and no end-effector contact.
//!
//! Realtime only: in lockstep a refused perception state or command leaves its frame
//! unanswered and the plant waits out its lockstep timeout for each (the plant steps over
//! its own lost frames at once; tests/tests/faults_drop.rs).

use dom_cli::run::{run_embedded_with, RunAttach, RunConfig};
use dom_proto::keys::Service;
use dom_proto::scenario::{ArmName, ClockKind, ControllerKind};
use dom_runtime::faults::{self, Action, FaultSpec, Rule};
use dom_tests::{fresh_keys, scenario, session};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn mangled_payloads_on_every_subscribed_key_are_refused_and_counted() {
    let mut s = scenario("single-point");
    s.run.duration_s = 12.0;
    let session = session().await;
    let keys = fresh_keys("corrupt");
    // every key some service subscribes to, with its subscribers (truth, which only the
    // run's report reads, stays clean: it is the measurement)
    let subscribed: Vec<(String, Vec<Service>)> = vec![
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
    let cfg = RunConfig::new(s, ControllerKind::Pathset, ClockKind::Realtime, seed);
    let attach = RunAttach {
        session: Some(session.clone()),
        keys: Some(keys.clone()),
        ..RunAttach::default()
    };
    let out = run_embedded_with(&cfg, attach)
        .await
        .unwrap_or_else(|e| panic!("{e:#}"));
    let r = out.report;
    eprintln!("{}", r.summary());
    // the nodes are gone with the run; their counters are still held here
    let stats = handle.node_stats();
    faults::uninstall(&session);
    assert!(r.service_errors.is_empty(), "{:?}", r.service_errors);
    assert_eq!(r.ee_obstacle_contacts, 0, "{}", r.summary());
    let phase = r.final_phase.expect("regulation reported a status");
    assert!(phase.is_final(), "{phase:?}: {}", r.message);
    assert!(r.frames > 100, "the loop hardly ran: {} frames", r.frames);

    let mut total = 0;
    for (key, subs) in &subscribed {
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
    // every stream that runs at the frame rate was hit
    for (key, _) in subscribed.iter().take(8) {
        let n = handle.count_of(key, Action::Corrupt) + handle.count_of(key, Action::Truncate);
        assert!(n > 0, "{key}: nothing was mangled");
    }
    eprintln!("{total} samples mangled in all");
}
