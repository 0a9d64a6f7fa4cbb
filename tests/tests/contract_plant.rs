//! Contract test of the plant service (the simulated arms and camera) through Zenoh alone:
//! act as actuation (arm commands on `actuation/arm/<arm>/command`) and check what the plant
//! publishes (observation, arm states, truth), that lockstep steps once per answered frame,
//! that commands move the arms, that the e-stop and clear-fault queryables answer like the
//! hardware, and that bad commands are refused (counted, the arm stays at rest) and leave the
//! plant alive.

use dom_proto::keys::{Keys, Service};
use dom_proto::msg::plant::{ClearFaultRequest, EstopRequest, PlantReply, RejectReason};
use dom_proto::msg::{ArmCommand, ArmMode, ArmState, Observation, Truth};
use dom_proto::scenario::{ArmName, ClockKind};
use dom_proto::wire::encode;
use dom_proto::Point;
use dom_runtime::typed::query;
use dom_runtime::{wait_alive, QueryError};
use dom_sim::service::PlantOptions;
use dom_tests::{
    kinds, put_msg, put_raw, raw_query, rejects, rig, scenario, start_service, with_version, Probe,
};
use std::collections::HashMap;
use std::time::Duration;

const T: Duration = Duration::from_secs(20);
const FRAME_NS: u64 = 40_000_000;
/// How long the plant waits for the commands of a frame in this test.
const LOCKSTEP_TIMEOUT: Duration = Duration::from_secs(2);

/// One published frame: the observation and, published just before it, the arm states and
/// the truth.
struct Frame {
    obs: Observation,
    left: ArmState,
    right: ArmState,
    truth: Truth,
}

struct Wire {
    session: zenoh::Session,
    keys: Keys,
    seqs: HashMap<ArmName, u64>,
    obs: Probe<Observation>,
    arms: Probe<ArmState>,
    truth: Probe<Truth>,
}

impl Wire {
    /// The next frame, checked for consistency.
    async fn frame(&self) -> Frame {
        let o = self.obs.next(T).await;
        assert_eq!(o.stamp_ns, o.body.stamp_ns);
        let mut got: HashMap<ArmName, ArmState> = HashMap::new();
        for _ in 0..2 {
            let (key, s) = self.arms.next_keyed(T).await;
            assert_eq!(
                key,
                self.keys.arm_state(s.body.arm),
                "a state on its arm's key"
            );
            assert_eq!(s.stamp_ns, o.stamp_ns, "arm states of the same frame");
            got.insert(s.body.arm, s.body);
        }
        let t = self.truth.next(T).await.body;
        assert_eq!(t.stamp_ns, o.stamp_ns);
        let f = Frame {
            left: got.remove(&ArmName::Left).expect("the left arm's state"),
            right: got.remove(&ArmName::Right).expect("the right arm's state"),
            obs: o.body,
            truth: t,
        };
        assert_eq!(
            f.obs.stamp_ns,
            f.obs.seq * FRAME_NS,
            "lockstep: one frame per period"
        );
        // the camera sees the end-effectors where the arms report them
        assert_eq!(f.obs.ee.len(), 2);
        assert_eq!(f.obs.ee[0].arm, ArmName::Left);
        assert_eq!(f.obs.ee[0].px, f.left.ee_px);
        assert_eq!(f.obs.ee[1].px, f.right.ee_px);
        assert_eq!(f.truth.ee[0].px, f.left.ee_px);
        f
    }
    /// The newest frame already published (draining older ones).
    async fn latest(&self) -> Observation {
        tokio::time::sleep(Duration::from_millis(100)).await;
        let _ = self.arms.drain();
        let _ = self.truth.drain();
        self.obs.drain().pop().expect("a frame was published").body
    }
    fn next_seq(&mut self, arm: ArmName) -> u64 {
        let s = self.seqs.entry(arm).or_insert(5000);
        *s += 1;
        *s
    }
    async fn command(&mut self, arm: ArmName, vel_m_s: [f64; 2], frame: u64) {
        let seq = self.next_seq(arm);
        let c = ArmCommand {
            arm,
            vel_m_s,
            frame,
        };
        put_msg(
            &self.session,
            &self.keys.arm_command(arm),
            seq,
            frame * FRAME_NS,
            &c,
        )
        .await;
    }
    /// Commands both arms for `frame` and returns the next frame.
    async fn step(&mut self, frame: u64, left: [f64; 2], right: [f64; 2]) -> Frame {
        self.command(ArmName::Left, left, frame).await;
        self.command(ArmName::Right, right, frame).await;
        let f = self.frame().await;
        assert_eq!(f.obs.seq, frame + 1, "the plant stepped once");
        f
    }
}

fn at_rest(s: &ArmState) -> bool {
    s.velocity_m_s == [0.0; 2] && s.commanded_m_s == [0.0; 2]
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn plant_service_contract() {
    let (session, keys) = rig("plant").await;
    let s = scenario("narrow-passage");
    let mut w = Wire {
        session: session.clone(),
        keys: keys.clone(),
        seqs: HashMap::new(),
        obs: Probe::new(&session, keys.observation()).await,
        arms: Probe::new(&session, keys.arm_state_all()).await,
        truth: Probe::new(&session, keys.truth()).await,
    };
    let mut opts = PlantOptions::new(ClockKind::Lockstep, 3);
    opts.lockstep_timeout = LOCKSTEP_TIMEOUT;
    let served = {
        let s = s.clone();
        start_service(&session, &keys, Service::Plant, |node, stop| async move {
            dom_sim::service::serve(&node, &s, opts, stop).await
        })
        .await
    };
    let stats = served.stats.clone();

    // frame 0, at rest: the feedback points where the scenario puts them
    let f0 = w.frame().await;
    assert_eq!(f0.obs.seq, 0);
    let ids: Vec<&str> = f0.obs.feedback.iter().map(|f| f.id.as_str()).collect();
    assert_eq!(ids, ["s1", "s2"]);
    let (object, _) = s.closed_loop().expect("a closed-loop scenario");
    let rest: Vec<Point> = object
        .feedback
        .iter()
        .map(|f| object.rest_to_image(f.at))
        .collect();
    for (i, r) in rest.iter().enumerate() {
        assert!(
            f0.truth.feedback[i].px.dist(*r) < 0.5,
            "{:?}",
            f0.truth.feedback[i]
        );
        let seen = f0.obs.feedback[i].px.expect("no dropouts by default");
        assert!(
            seen.dist(f0.truth.feedback[i].px) < 3.0,
            "camera noise is 0.3 px"
        );
    }
    assert!(f0.obs.contour.len() >= 4);
    assert!(!f0.truth.particles.is_empty() && !f0.truth.in_contact);
    assert_eq!(f0.truth.ee_obstacle.len(), 2);
    for a in [&f0.left, &f0.right] {
        assert_eq!(a.mode, ArmMode::Operational);
        assert!(!a.estop && at_rest(a) && a.accepted == 0 && a.last_seq.is_none());
    }
    // the grasps: left at (230, 180), right at (230, 300); base frames at the bottom corners
    assert!(
        f0.left.ee_px.dist(Point::new(230.0, 180.0)) < 1.0,
        "{:?}",
        f0.left.ee_px
    );
    assert!(f0.right.ee_px.dist(Point::new(230.0, 300.0)) < 1.0);
    let [bx, by] = f0.left.ee_base_m;
    assert!((bx - f0.left.ee_px.x / 1000.0).abs() < 1e-9);
    assert!((by - (480.0 - f0.left.ee_px.y) / 1000.0).abs() < 1e-9);
    // nothing steps before both arms answered the frame
    w.command(ArmName::Left, [0.02, 0.0], 0).await;
    assert!(w
        .obs
        .next_within(Duration::from_millis(300))
        .await
        .is_none());

    // ten frames at 0.02 m/s along base x (image x): 0.4 s → about 8 px (minus the 20 ms
    // ramp at 1 m/s²)
    w.command(ArmName::Right, [0.02, 0.0], 0).await;
    let mut f = w.frame().await;
    assert_eq!(f.obs.seq, 1);
    for k in 1..10 {
        f = w.step(k, [0.02, 0.0], [0.02, 0.0]).await;
    }
    for (a, a0) in [(&f.left, &f0.left), (&f.right, &f0.right)] {
        let dx = a.ee_px.x - a0.ee_px.x;
        assert!((7.5..8.1).contains(&dx), "moved {dx} px");
        assert!((a.ee_px.y - a0.ee_px.y).abs() < 1e-6);
        assert_eq!(a.commanded_m_s, [0.02, 0.0]);
        assert!((a.velocity_m_s[0] - 0.02).abs() < 1e-9 && a.velocity_m_s[1].abs() < 1e-9);
        assert_eq!(a.accepted, 10);
    }
    assert_eq!(f.left.last_seq, Some(w.seqs[&ArmName::Left]));
    assert!(
        f.truth.feedback[0].px.x - f0.truth.feedback[0].px.x > 3.0,
        "the sheet follows the grasps"
    );
    // zero: the arms come to rest
    w.step(10, [0.0; 2], [0.0; 2]).await;
    let f = w.step(11, [0.0; 2], [0.0; 2]).await;
    assert!(at_rest(&f.left) && at_rest(&f.right));
    let rest_ee = f.left.ee_px;

    // a command beyond the arm's sanity bound (10 × 0.1 m/s) is refused by the arm itself:
    // counted in its state, nothing moves
    let f = w.step(12, [5.0, 0.0], [0.0; 2]).await;
    assert_eq!(f.left.rejects.too_large, 1);
    assert!(matches!(
        f.left.last_reject,
        Some(RejectReason::TooLarge { .. })
    ));
    assert!(at_rest(&f.left) && f.left.ee_px == rest_ee);

    // bad payloads never answer a frame: refused at the door, counted, and the arm stays at
    // rest; the plant steps only when its lockstep timeout passes (a miss)
    let key = keys.arm_command(ArmName::Left);
    let frame = 13;
    let nan = ArmCommand {
        arm: ArmName::Left,
        vel_m_s: [f64::NAN, 0.0],
        frame,
    };
    let good = ArmCommand {
        arm: ArmName::Left,
        vel_m_s: [0.01, 0.0],
        frame,
    };
    let next = w.seqs[&ArmName::Left] + 1;
    put_msg(&session, &key, next, frame * FRAME_NS, &nan).await; // body
    let inf = String::from_utf8(encode(next, frame * FRAME_NS, &good))
        .unwrap()
        .replace("[0.01,0.0]", "[1e999,0.0]");
    put_raw(&session, &key, inf.into_bytes()).await; // not_json
    put_raw(&session, &key, b"\xff\xfe".to_vec()).await; // not_json
    put_raw(&session, &key, with_version(0, next, &good)).await; // version
    put_raw(
        &session,
        &key,
        encode(next, 0, &EstopRequest { engage: false }),
    )
    .await; // schema
    let absurd = ArmCommand {
        arm: ArmName::Left,
        vel_m_s: [50.0, 0.0],
        frame,
    };
    put_msg(&session, &key, next, frame * FRAME_NS, &absurd).await; // invalid
    put_msg(&session, &key, next - 1, frame * FRAME_NS, &good).await; // stale
    let right_nan = ArmCommand {
        arm: ArmName::Right,
        vel_m_s: [0.0, f64::NAN],
        frame,
    };
    let rnext = w.seqs[&ArmName::Right] + 1;
    put_msg(
        &session,
        &keys.arm_command(ArmName::Right),
        rnext,
        frame * FRAME_NS,
        &right_nan,
    )
    .await; // body
    assert!(
        w.obs
            .next_within(Duration::from_millis(500))
            .await
            .is_none(),
        "a refused command answered the frame"
    );
    let f = w.frame().await; // after the lockstep timeout
    assert_eq!(f.obs.seq, frame + 1);
    // accepted: left frames 0–11 (frame 12's was refused by the arm), right frames 0–12
    for (a, accepted) in [(&f.left, 12), (&f.right, 13)] {
        assert!(at_rest(a), "{a:?}");
        assert_eq!(a.accepted, accepted, "no bad command reached the arm");
        assert_eq!(a.rejects.not_finite, 0);
    }
    assert_eq!(f.left.ee_px, rest_ee);
    assert_eq!(
        rejects(&stats),
        kinds(&[
            ("body", 2),
            ("invalid", 1),
            ("not_json", 2),
            ("schema", 1),
            ("stale", 1),
            ("version", 1),
        ])
    );
    // still answers a good input
    let f = w.step(frame + 1, [0.0; 2], [0.0; 2]).await;
    assert_eq!(f.left.accepted, 13);

    // e-stop: both arms stop at once and refuse commands
    let estop = query::<EstopRequest, PlantReply>(
        &session,
        &keys.estop_rpc(),
        0,
        &EstopRequest { engage: true },
        T,
    )
    .await
    .unwrap();
    assert_eq!(estop.body.arms.len(), 2);
    assert!(estop.body.arms.iter().all(|a| a.estop && at_rest(a)));
    let last = w.latest().await.seq;
    w.command(ArmName::Left, [0.01, 0.0], last).await;
    let after = w.latest().await;
    assert!(after.seq > last, "in e-stop the plant waits for no command");
    let st = |r: &PlantReply, arm: ArmName| r.arms.iter().find(|a| a.arm == arm).cloned().unwrap();
    // clearing a fault is refused while the e-stop is engaged
    match query::<ClearFaultRequest, PlantReply>(
        &session,
        &keys.clear_fault_rpc(),
        0,
        &ClearFaultRequest { arm: ArmName::Left },
        T,
    )
    .await
    {
        Err(QueryError::Remote { kind, .. }) => {
            assert_eq!(kind, dom_proto::msg::RpcFailureKind::BadRequest)
        }
        other => panic!("expected a refusal, got {other:?}"),
    }
    // release: the arms stay Idle until enabled
    let released = query::<EstopRequest, PlantReply>(
        &session,
        &keys.estop_rpc(),
        0,
        &EstopRequest { engage: false },
        T,
    )
    .await
    .unwrap();
    let left = st(&released.body, ArmName::Left);
    assert!(!left.estop && left.mode == ArmMode::Idle, "{left:?}");
    assert_eq!(left.rejects.estop, 1, "the command in e-stop was refused");
    assert_eq!(left.ee_px, f.left.ee_px, "nothing moved in e-stop");
    assert_eq!(st(&released.body, ArmName::Right).mode, ArmMode::Idle);
    // clear-fault enables them again
    for arm in [ArmName::Left, ArmName::Right] {
        let r = query::<ClearFaultRequest, PlantReply>(
            &session,
            &keys.clear_fault_rpc(),
            0,
            &ClearFaultRequest { arm },
            T,
        )
        .await
        .unwrap();
        assert_eq!(st(&r.body, arm).mode, ArmMode::Operational);
    }

    // bad requests to the queryables are answered with an error and counted
    assert!(!raw_query(&session, &keys.estop_rpc(), b"stop!".to_vec()).await);
    let unknown_arm = String::from_utf8(encode(0, 0, &ClearFaultRequest { arm: ArmName::Left }))
        .unwrap()
        .replace("\"left\"", "\"middle\"");
    assert!(!raw_query(&session, &keys.clear_fault_rpc(), unknown_arm.into_bytes()).await);
    assert!(
        !raw_query(
            &session,
            &keys.clear_fault_rpc(),
            encode(0, 0, &EstopRequest { engage: true })
        )
        .await
    );

    // alive, operational, and stepping on good commands again
    assert!(wait_alive(&session, &keys, Service::Plant, Duration::from_secs(2)).await);
    let last = w.latest().await.seq;
    let f = w.step(last, [0.0, 0.01], [0.0, 0.01]).await;
    assert_eq!(f.left.mode, ArmMode::Operational);
    assert_eq!(f.left.commanded_m_s, [0.0, 0.01]);
    assert_eq!(
        rejects(&stats),
        kinds(&[
            ("body", 3),
            ("invalid", 1),
            ("not_json", 3),
            ("schema", 2),
            ("stale", 1),
            ("version", 1),
        ])
    );

    let counters = served.stop().await.unwrap();
    assert_eq!(counters.misses, 1, "{counters:?}");
    assert_eq!(
        counters.refused, 2,
        "too large, and in e-stop: {counters:?}"
    );
    assert!(counters.frames > 16);
}

/// Realtime: the arms' states are streamed between camera frames (at
/// `REALTIME_ARM_STATE_HZ`), on the plant's clock and in order, so that a stop is seen within
/// 10 ms and not a camera period later.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn realtime_plant_streams_arm_states_faster_than_the_camera() {
    let (session, keys) = rig("plant-rt").await;
    let s = scenario("narrow-passage");
    let obs = Probe::<Observation>::new(&session, keys.observation()).await;
    let arms = Probe::<ArmState>::new(&session, keys.arm_state_all()).await;
    let served = {
        let s = s.clone();
        let opts = PlantOptions::new(ClockKind::Realtime, 3);
        start_service(&session, &keys, Service::Plant, |node, stop| async move {
            dom_sim::service::serve(&node, &s, opts, stop).await
        })
        .await
    };
    // skip the start-up, then listen for a second of wall time
    let _ = obs.next(T).await;
    let _ = (obs.drain(), arms.drain());
    tokio::time::sleep(Duration::from_secs(1)).await;
    let frames = obs.drain();
    let states = arms.drain();
    served.stop().await.unwrap();

    eprintln!(
        "realtime plant: {} camera frames in 1 s (limit 20)",
        frames.len()
    );
    assert!(
        frames.len() >= 20,
        "about 30 camera frames: {}",
        frames.len()
    );
    for arm in [ArmName::Left, ArmName::Right] {
        let stamps: Vec<u64> = states
            .iter()
            .filter(|e| e.body.arm == arm)
            .map(|e| e.stamp_ns)
            .collect();
        assert!(
            stamps.len() >= 2 * frames.len(),
            "{arm:?}: {} states for {} frames (100 Hz expected)",
            stamps.len(),
            frames.len()
        );
        assert!(
            stamps.windows(2).all(|w| w[0] < w[1]),
            "{arm:?}: states in plant-time order"
        );
        let widest = stamps.windows(2).map(|w| w[1] - w[0]).max().unwrap_or(0);
        // in plant time a gap is at most one period plus the longest single step
        let bound = 1e9 / dom_sim::service::REALTIME_ARM_STATE_HZ
            + dom_sim::service::REALTIME_MAX_STEP_MS * 1e6;
        assert!(
            widest as f64 <= bound,
            "{arm:?}: a gap of {widest} ns between states"
        );
    }
}
