//! Contract tests of the actuation service through Zenoh alone: publish arm states and
//! regulation's image-space velocity commands, check the arm commands (m/s, each arm's base
//! frame, via the calibration), the limits, the c₂ guard, stops on hold / fault / e-stop, the
//! watchdog (realtime clock), and that bad commands are refused, counted, change nothing and
//! leave the service alive.

use dom_proto::keys::{Keys, Service};
use dom_proto::msg::{
    ActuationReport, ArmCommand, ArmMode, ArmState, ArmVelocity, FaultCode, VelocityCommand,
};
use dom_proto::scenario::{ArmName, ClockKind};
use dom_proto::wire::encode;
use dom_proto::{Point, Scenario};
use dom_runtime::{wait_alive, ServeError, Shutdown};
use dom_tests::{
    arm_state, fresh_keys, kinds, put_msg, put_raw, rejects, rig, scenario_toml, session,
    start_service, with_version, Probe, Served,
};
use std::collections::HashMap;
use std::time::{Duration, Instant};

const T: Duration = Duration::from_secs(20);
const MS: u64 = 1_000_000;
/// 25 Hz.
const PERIOD: u64 = 40 * MS;
/// The scenario's calibration scale.
const PX_PER_M: f64 = 500.0;

/// E1 = [300, 340] × [0, 200]; px_per_m 500; the left base at the bottom-left corner with
/// yaw 0, the right base at the bottom-right corner rotated by 90°; 0.5 m/s, no practical
/// acceleration limit; c₂ threshold 10 px; 25 Hz.
const SCENE: &str = r#"
name = "actuation-contract"
[workspace]
width = 640
height = 480
px_per_m = 500
[[obstacles]]
name = "E1"
polygon = [[300, 0], [340, 0], [340, 200], [300, 200]]
[object]
kind = "sheet"
origin = [100, 250]
size = [100, 100]
[[object.grasps]]
arm = "left"
at = [10, 50]
[[object.grasps]]
arm = "right"
at = [90, 50]
[[object.feedback]]
id = "s1"
at = [50, 50]
[task]
features = [ { kind = "point", point = "s1", target = [500, 300] } ]
[constraints]
ee_obstacle_px = 10
[control]
rate_hz = 25
[[arms]]
name = "left"
base_px = [0, 480]
max_speed_m_s = 0.5
max_accel_m_s2 = 1000
[[arms]]
name = "right"
base_px = [640, 480]
yaw_deg = 90
max_speed_m_s = 0.5
max_accel_m_s2 = 1000
"#;

/// Far from every obstacle and wall.
const LEFT_FREE: Point = Point { x: 150.0, y: 300.0 };
const RIGHT_FREE: Point = Point { x: 450.0, y: 300.0 };

fn command(frame: u64, arms: &[(ArmName, Point)], hold: bool) -> VelocityCommand {
    VelocityCommand {
        arms: arms
            .iter()
            .map(|&(arm, vel_px_s)| ArmVelocity { arm, vel_px_s })
            .collect(),
        hold,
        source_seq: frame,
    }
}

fn close(a: [f64; 2], b: [f64; 2]) -> bool {
    (a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9
}

/// The test's side of the wire: the plant's arm states and regulation's commands in, the
/// arm commands and the status out.
struct Wire {
    session: zenoh::Session,
    keys: Keys,
    seqs: HashMap<String, u64>,
    left: Probe<ArmCommand>,
    right: Probe<ArmCommand>,
    status: Probe<ActuationReport>,
}

impl Wire {
    async fn new(session: &zenoh::Session, keys: &Keys) -> Wire {
        Wire {
            session: session.clone(),
            keys: keys.clone(),
            seqs: HashMap::new(),
            left: Probe::new(session, keys.arm_command(ArmName::Left)).await,
            right: Probe::new(session, keys.arm_command(ArmName::Right)).await,
            status: Probe::new(session, keys.actuation_status()).await,
        }
    }
    fn next_seq(&mut self, key: &str) -> u64 {
        let s = self.seqs.entry(key.to_string()).or_insert(1000);
        *s += 1;
        *s
    }
    /// The last seq sent on `key`.
    fn last_seq(&self, key: &str) -> u64 {
        self.seqs[key]
    }
    async fn state(&mut self, stamp: u64, s: ArmState) {
        let key = self.keys.arm_state(s.arm);
        let seq = self.next_seq(&key);
        put_msg(&self.session, &key, seq, stamp, &s).await;
    }
    async fn states(&mut self, stamp: u64, left: Point, right: Point) {
        self.state(
            stamp,
            arm_state(ArmName::Left, left, ArmMode::Operational, false),
        )
        .await;
        self.state(
            stamp,
            arm_state(ArmName::Right, right, ArmMode::Operational, false),
        )
        .await;
    }
    async fn command(&mut self, stamp: u64, c: &VelocityCommand) -> u64 {
        let key = self.keys.velocity_command();
        let seq = self.next_seq(&key);
        put_msg(&self.session, &key, seq, stamp, c).await;
        seq
    }
    /// One lockstep tick's outputs: the status, then one command per arm.
    async fn tick(&self) -> (ActuationReport, ArmCommand, ArmCommand) {
        let st = self.status.next(T).await.body;
        let l = self.left.next(T).await.body;
        let r = self.right.next(T).await.body;
        assert_eq!((l.arm, r.arm), (ArmName::Left, ArmName::Right));
        (st, l, r)
    }
    /// A full lockstep frame: both arms' states, then the command; returns the outputs.
    async fn frame(
        &mut self,
        k: u64,
        left: Point,
        right: Point,
        arms: &[(ArmName, Point)],
    ) -> (ActuationReport, ArmCommand, ArmCommand) {
        self.states(k * PERIOD, left, right).await;
        self.command(k * PERIOD, &command(k, arms, false)).await;
        let out = self.tick().await;
        assert_eq!(
            (out.1.frame, out.2.frame),
            (k, k),
            "commands answer frame {k}"
        );
        out
    }
}

/// The actuation service on `keys`, alive.
async fn serve(
    session: &zenoh::Session,
    keys: &Keys,
    s: &Scenario,
    clock: ClockKind,
) -> Served<Result<(), ServeError>> {
    let s = s.clone();
    start_service(session, keys, Service::Actuation, move |node, stop| async move {
        dom_actuation::service::serve(&node, &s, clock, stop).await
    })
    .await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn actuation_service_contract_lockstep() {
    let (session, keys) = rig("actuation").await;
    let s = scenario_toml(SCENE);
    let mut w = Wire::new(&session, &keys).await;
    let served = serve(&session, &keys, &s, ClockKind::Lockstep).await;
    let (l, r) = (ArmName::Left, ArmName::Right);

    // calibration: image px/s → base m/s. Left (yaw 0): x along image x, y up the image.
    // Right (yaw 90°): x along image y (down), y along image x.
    let (st, cl, cr) = w
        .frame(
            0,
            LEFT_FREE,
            RIGHT_FREE,
            &[(l, Point::new(50.0, -25.0)), (r, Point::new(40.0, 30.0))],
        )
        .await;
    assert!(
        close(cl.vel_m_s, [50.0 / PX_PER_M, 25.0 / PX_PER_M]),
        "{:?}",
        cl.vel_m_s
    );
    assert!(
        close(cr.vel_m_s, [30.0 / PX_PER_M, 40.0 / PX_PER_M]),
        "{:?}",
        cr.vel_m_s
    );
    assert_eq!(st.accepted, 1);
    assert_eq!(st.rejected, 0);
    assert!(!st.hold && !st.pause_requested);
    assert_eq!(st.arms.len(), 2);
    for a in &st.arms {
        assert!(
            !a.limited && !a.guard_active && !a.watchdog_tripped,
            "{a:?}"
        );
    }
    assert!(close(st.arms[0].sent_m_s.unwrap(), cl.vel_m_s));
    // ee_clearance: left at (150, 300) is 150 px from the left wall
    assert!((st.arms[0].ee_clearance_px.unwrap() - 150.0).abs() < 1e-9);

    // an arm the command does not list gets zero
    let (_, cl, cr) = w
        .frame(1, LEFT_FREE, RIGHT_FREE, &[(l, Point::new(-50.0, 0.0))])
        .await;
    assert!(close(cl.vel_m_s, [-0.1, 0.0]) && close(cr.vel_m_s, [0.0, 0.0]));

    // speed limit: 400 px/s = 0.8 m/s → 0.5 m/s, same direction
    let (st, cl, _) = w
        .frame(2, LEFT_FREE, RIGHT_FREE, &[(l, Point::new(400.0, 0.0))])
        .await;
    assert!(close(cl.vel_m_s, [0.5, 0.0]), "{:?}", cl.vel_m_s);
    assert!(st.arms[0].limited && !st.arms[1].limited);

    // the c₂ guard: 12 px from E1 (threshold 10) within one period of look-ahead, at most
    // (12 − 10) px / 40 ms = 50 px/s of approach is allowed
    let near12 = Point::new(288.0, 100.0);
    let (st, cl, _) = w
        .frame(3, near12, RIGHT_FREE, &[(l, Point::new(100.0, 0.0))])
        .await;
    assert!(close(cl.vel_m_s, [0.1, 0.0]), "{:?}", cl.vel_m_s);
    assert!(st.arms[0].guard_active);
    // 8 px from E1, closer than the threshold: no approach at all; sliding along is kept
    let near8 = Point::new(292.0, 100.0);
    let (st, cl, _) = w
        .frame(4, near8, RIGHT_FREE, &[(l, Point::new(50.0, 30.0))])
        .await;
    assert!(close(cl.vel_m_s, [0.0, -0.06]), "{:?}", cl.vel_m_s);
    assert!(st.arms[0].guard_active);
    assert!((st.arms[0].ee_clearance_px.unwrap() - 8.0).abs() < 1e-9);
    let (_, cl, _) = w
        .frame(5, near8, RIGHT_FREE, &[(l, Point::new(100.0, 0.0))])
        .await;
    assert!(close(cl.vel_m_s, [0.0, 0.0]), "{:?}", cl.vel_m_s);
    // moving away is allowed
    let (st, cl, _) = w
        .frame(6, near8, RIGHT_FREE, &[(l, Point::new(-50.0, 0.0))])
        .await;
    assert!(close(cl.vel_m_s, [-0.1, 0.0]), "{:?}", cl.vel_m_s);
    assert!(!st.arms[0].guard_active);

    // hold: zero for every arm
    w.states(7 * PERIOD, LEFT_FREE, RIGHT_FREE).await;
    w.command(7 * PERIOD, &command(7, &[(l, Point::new(50.0, 0.0))], true))
        .await;
    let (st, cl, cr) = w.tick().await;
    assert!(st.hold);
    assert!(close(cl.vel_m_s, [0.0; 2]) && close(cr.vel_m_s, [0.0; 2]));

    // a fault of one arm holds every arm and asks regulation to pause
    w.state(
        8 * PERIOD,
        arm_state(l, LEFT_FREE, ArmMode::Operational, false),
    )
    .await;
    w.state(
        8 * PERIOD,
        arm_state(
            r,
            RIGHT_FREE,
            ArmMode::Fault(FaultCode::ObstacleCollision),
            false,
        ),
    )
    .await;
    let move_both = [(l, Point::new(50.0, 0.0)), (r, Point::new(50.0, 0.0))];
    w.command(8 * PERIOD, &command(8, &move_both, false)).await;
    let (st, cl, cr) = w.tick().await;
    assert!(st.pause_requested);
    assert!(close(cl.vel_m_s, [0.0; 2]) && close(cr.vel_m_s, [0.0; 2]));
    // an e-stop: the e-stopped arm gets no command at all, the other holds
    w.state(
        9 * PERIOD,
        arm_state(l, LEFT_FREE, ArmMode::Operational, false),
    )
    .await;
    w.state(
        9 * PERIOD,
        arm_state(r, RIGHT_FREE, ArmMode::Operational, true),
    )
    .await;
    w.command(9 * PERIOD, &command(9, &move_both, false)).await;
    let st = w.status.next(T).await.body;
    assert!(st.pause_requested);
    assert_eq!(st.arms[1].sent_m_s, None, "never command an arm in e-stop");
    let cl = w.left.next(T).await.body;
    assert!(close(cl.vel_m_s, [0.0; 2]) && cl.frame == 9);
    // released: both move again on a command accepted after the pause
    let (st, cl, cr) = w.frame(10, LEFT_FREE, RIGHT_FREE, &move_both).await;
    assert!(!st.pause_requested);
    assert!(close(cl.vel_m_s, [0.1, 0.0]) && close(cr.vel_m_s, [0.0, 0.1]));
    assert!(
        w.right.drain().is_empty(),
        "no command for the right arm during its e-stop"
    );

    // bad commands: refused, counted, no tick (in lockstep a tick answers an accepted
    // command), and the previous command is unchanged
    let key = keys.velocity_command();
    w.states(11 * PERIOD, LEFT_FREE, RIGHT_FREE).await;
    let good = command(11, &[(l, Point::new(25.0, 0.0))], false);
    put_raw(&session, &key, b"garbage".to_vec()).await; // not_json
    put_raw(&session, &key, with_version(7, u64::MAX, &good)).await; // version
    put_raw(
        &session,
        &key,
        encode(
            u64::MAX,
            11 * PERIOD,
            &arm_state(l, LEFT_FREE, ArmMode::Idle, false),
        ),
    )
    .await; // schema
    let next = w.last_seq(&key) + 1;
    let nan = command(11, &[(l, Point::new(f64::NAN, 0.0))], false);
    put_msg(&session, &key, next, 11 * PERIOD, &nan).await; // body (NaN → null)
    let absurd = command(11, &[(l, Point::new(20_000.0, 0.0))], false);
    put_msg(&session, &key, next, 11 * PERIOD, &absurd).await; // invalid
    let twice = command(
        11,
        &[(l, Point::new(1.0, 0.0)), (l, Point::new(2.0, 0.0))],
        false,
    );
    put_msg(&session, &key, next, 11 * PERIOD, &twice).await; // invalid
    let last = w.last_seq(&key);
    put_msg(&session, &key, last, 11 * PERIOD, &good).await; // stale: repeated seq
    put_msg(&session, &key, last - 3, 11 * PERIOD, &good).await; // stale: older seq
                                                                 // decodes, but 3 periods old: refused by the actuator
    w.command(
        8 * PERIOD,
        &command(11, &[(l, Point::new(25.0, 0.0))], false),
    )
    .await;
    assert!(
        w.status
            .next_within(Duration::from_millis(300))
            .await
            .is_none(),
        "a refused command gives no tick"
    );
    assert!(w.left.drain().is_empty() && w.right.drain().is_empty());
    // the good one: the first output after the refused ones
    w.command(11 * PERIOD, &good).await;
    let (st, cl, cr) = w.tick().await;
    assert_eq!(cl.frame, 11);
    assert!(close(cl.vel_m_s, [0.05, 0.0]) && close(cr.vel_m_s, [0.0; 2]));
    assert_eq!(st.rejected, 1, "the actuator refused the old command");
    assert_eq!(st.accepted, 12);
    assert_eq!(
        rejects(&served.stats),
        kinds(&[
            ("body", 1),
            ("command", 1),
            ("invalid", 2),
            ("not_json", 1),
            ("schema", 1),
            ("stale", 2),
            ("version", 1),
        ])
    );

    // bad arm states are refused and counted too (NaN ee → null → body)
    let sk = keys.arm_state(l);
    let sseq = w.next_seq(&sk);
    let mut bad = arm_state(l, LEFT_FREE, ArmMode::Operational, false);
    bad.ee_px = Point::new(f64::NAN, 1.0);
    put_msg(&session, &sk, sseq, 12 * PERIOD, &bad).await;
    put_raw(&session, &sk, b"\x00\x01".to_vec()).await;

    // still alive and answering
    assert!(wait_alive(&session, &keys, Service::Actuation, Duration::from_secs(2)).await);
    let (_, cl, _) = w
        .frame(12, LEFT_FREE, RIGHT_FREE, &[(l, Point::new(0.0, 50.0))])
        .await;
    assert!(close(cl.vel_m_s, [0.0, -0.1]), "{:?}", cl.vel_m_s);
    assert_eq!(served.stats.rejected_total(), 11);

    served.stop().await.unwrap();
}

/// A command stamped in the future (beyond the 1 ms skew the actuator tolerates) is refused
/// as `FromFuture` (counted under `command`), in lockstep as in realtime. Accepting it moves
/// actuation's clock in lockstep (every good command after it is then "too old"), and in
/// realtime the watchdog measures its age from the future stamp, so it never expires it.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn actuation_refuses_commands_from_the_future() {
    const HOUR_NS: u64 = 3_600_000 * MS;
    let session = session().await;
    let s = scenario_toml(SCENE);
    let l = ArmName::Left;
    let go = [(l, Point::new(50.0, 0.0))];
    let mut failures = Vec::new();

    // lockstep
    let keys = fresh_keys("actuation-future");
    let mut w = Wire::new(&session, &keys).await;
    let served = serve(&session, &keys, &s, ClockKind::Lockstep).await;
    w.frame(0, LEFT_FREE, RIGHT_FREE, &go).await;
    w.states(PERIOD, LEFT_FREE, RIGHT_FREE).await;
    w.command(HOUR_NS, &command(1, &go, false)).await;
    if let Some(st) = w.status.next_within(Duration::from_millis(300)).await {
        failures.push(format!(
            "lockstep: a command stamped 1 h ahead was accepted and ticked at {} ns",
            st.stamp_ns
        ));
        let _ = (w.left.drain(), w.right.drain());
    }
    w.states(PERIOD, LEFT_FREE, RIGHT_FREE).await;
    w.command(PERIOD, &command(1, &go, false)).await;
    match w.status.next_within(Duration::from_millis(300)).await {
        Some(_) => {
            let cl = w.left.next(T).await.body;
            if !close(cl.vel_m_s, [0.1, 0.0]) {
                failures.push(format!("lockstep: the next good command gave {cl:?}"));
            }
        }
        None => failures.push("lockstep: the next good command was refused".into()),
    }
    if rejects(&served.stats) != kinds(&[("command", 1)]) {
        failures.push(format!("lockstep: rejects {:?}", rejects(&served.stats)));
    }
    served.stop().await.unwrap();

    // realtime
    let keys = fresh_keys("actuation-future-rt");
    let mut w = Wire::new(&session, &keys).await;
    let served = serve(&session, &keys, &s, ClockKind::Realtime).await;
    let t0 = Instant::now();
    let now_ns = move || t0.elapsed().as_nanos() as u64;
    let stop_states = Shutdown::new();
    let plant = realtime_plant(&session, &keys, now_ns, &stop_states);
    let _ = w.left.next(T).await;
    let sent = Instant::now();
    w.command(now_ns() + HOUR_NS, &command(0, &go, false)).await;
    let mut last_moving = None;
    while sent.elapsed() < Duration::from_millis(600) {
        let c = w.left.next(T).await.body;
        if c.vel_m_s != [0.0; 2] {
            last_moving = Some(sent.elapsed());
        }
    }
    if let Some(at) = last_moving {
        failures.push(format!(
            "realtime: a command stamped 1 h ahead moved the arm, still {at:?} after it was \
             sent (the watchdog allows 80 ms)"
        ));
    }
    stop_states.trigger();
    plant.await.unwrap();
    served.stop().await.unwrap();

    assert!(failures.is_empty(), "{failures:#?}");
}

/// Realtime: actuation ticks on the wall clock at the control rate; a command runs until
/// the watchdog zeroes it, two control periods after it arrived without a fresh one; stale
/// and NaN commands do not restart it.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn actuation_watchdog_realtime() {
    let (session, keys) = rig("actuation-rt").await;
    let s = scenario_toml(SCENE);
    let mut w = Wire::new(&session, &keys).await;
    let served = serve(&session, &keys, &s, ClockKind::Realtime).await;
    let l = ArmName::Left;

    // the plant: arm states every 10 ms, stamped with the time since the run started
    let t0 = Instant::now();
    let now_ns = move || t0.elapsed().as_nanos() as u64;
    let stop_states = Shutdown::new();
    let plant = realtime_plant(&session, &keys, now_ns, &stop_states);

    // ticks come on the wall clock, commanding zero while nothing was commanded
    for _ in 0..3 {
        let c = w.left.next(T).await.body;
        assert!(close(c.vel_m_s, [0.0; 2]));
    }
    let _ = w.left.drain();
    let _ = w.status.drain();

    /// Sends a command and returns when the watchdog zeroed it: (time of the first moving
    /// tick, time of the first zero tick after it), since the command was sent.
    async fn until_watchdog(w: &mut Wire, stamp: u64, c: &VelocityCommand) -> (Duration, Duration) {
        let sent = Instant::now();
        w.command(stamp, c).await;
        let mut moving = None;
        loop {
            let cmd = w.left.next(T).await.body;
            let at = sent.elapsed();
            if cmd.vel_m_s != [0.0; 2] {
                assert!(close(cmd.vel_m_s, [0.1, 0.0]), "{:?}", cmd.vel_m_s);
                moving.get_or_insert(at);
            } else if let Some(m) = moving {
                return (m, at);
            }
            assert!(at < Duration::from_secs(5), "the command never ran");
        }
    }

    let go = command(0, &[(l, Point::new(50.0, 0.0))], false);
    let (moving, zeroed) = until_watchdog(&mut w, now_ns(), &go).await;
    eprintln!(
        "watchdog: moving after {moving:?}, zeroed after {zeroed:?} (limits 200 ms, 78-400 ms)"
    );
    // it runs from the next tick (one period at most, plus scheduling), and stops once it
    // is more than two periods old, at the first tick after that
    assert!(moving < Duration::from_millis(200), "{moving:?}");
    assert!(
        zeroed >= Duration::from_millis(78),
        "the watchdog zeroed a command only {zeroed:?} old"
    );
    assert!(zeroed < Duration::from_millis(400), "{zeroed:?}");
    // the status says so
    let mut tripped = None;
    for _ in 0..50 {
        let st = w.status.next(T).await.body;
        if st.watchdog_trips > 0 {
            tripped = Some(st);
            break;
        }
    }
    let st = tripped.expect("a status reports the trip");
    assert_eq!(st.watchdog_trips, 1);
    assert!(st.arms.iter().all(|a| a.watchdog_tripped));

    // a stale (repeated seq) copy and a NaN command do not restart the arm
    let key = keys.velocity_command();
    let last = w.last_seq(&key);
    put_msg(&session, &key, last, now_ns(), &go).await;
    let nan = command(0, &[(l, Point::new(f64::NAN, 0.0))], false);
    put_msg(&session, &key, last + 1, now_ns(), &nan).await;
    let _ = w.left.drain();
    for _ in 0..4 {
        let c = w.left.next(T).await.body;
        assert!(
            close(c.vel_m_s, [0.0; 2]),
            "a refused command moved the arm"
        );
    }
    // a fresh command runs again, and the watchdog ends it again
    let (_, zeroed) = until_watchdog(&mut w, now_ns(), &go).await;
    assert!(zeroed >= Duration::from_millis(78), "{zeroed:?}");
    assert_eq!(rejects(&served.stats), kinds(&[("body", 1), ("stale", 1)]));
    assert!(wait_alive(&session, &keys, Service::Actuation, Duration::from_secs(2)).await);

    stop_states.trigger();
    plant.await.unwrap();
    served.stop().await.unwrap();
}

/// The plant of a realtime test: both arms' states every 10 ms, operational, far from the
/// obstacles, stamped with `now_ns()` (time since the run started).
fn realtime_plant(
    session: &zenoh::Session,
    keys: &Keys,
    now_ns: impl Fn() -> u64 + Send + 'static,
    stop: &Shutdown,
) -> tokio::task::JoinHandle<()> {
    let (session, keys, stop) = (session.clone(), keys.clone(), stop.clone());
    tokio::spawn(async move {
        let mut seq = 1u64;
        loop {
            for (arm, ee) in [(ArmName::Left, LEFT_FREE), (ArmName::Right, RIGHT_FREE)] {
                let st = arm_state(arm, ee, ArmMode::Operational, false);
                put_msg(&session, &keys.arm_state(arm), seq, now_ns(), &st).await;
            }
            seq += 1;
            tokio::select! {
                _ = stop.wait() => return,
                _ = tokio::time::sleep(Duration::from_millis(10)) => {}
            }
        }
    })
}
