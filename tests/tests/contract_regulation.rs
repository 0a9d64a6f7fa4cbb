//! Contract test of the regulation service through Zenoh alone. The test plays every
//! neighbour of regulation on the wire:
//!
//! * the planning queryables (target, planner, transfer): served here, counting and
//!   recording each request and answering with the real planning libraries;
//! * perception: a kinematic world where the feedback point moves rigidly with the
//!   end-effector (integrating regulation's own commands), turned into perception states by
//!   the perception library and published on `perception/state`;
//! * actuation and the plant: actuation reports (`pause_requested`) and arm states (e-stop).
//!
//! It checks the lifecycle on the wire (exploring → planning through the three queryables →
//! tracking), one command and one status per perception state, pause on an actuation report
//! with `pause_requested` (auto-resume after a fault, explicit resume after an e-stop), the
//! control queryable, and that bad payloads are rejected, counted and leave the service alive.

use dom_perception::Perception;
use dom_proto::keys::{Keys, Service};
use dom_proto::msg::{
    ActuationReport, ArmMode, ControlAction, ControlReply, ControlRequest, Observation,
    PathSetRequest, PerceptionState, Phase, PivotPlanReply, PivotPlanRequest, RegulationStatus,
    TargetReply, TargetRequest, TaskPlan, VelocityCommand,
};
use dom_proto::scenario::{ArmName, ClockKind, CostKind};
use dom_proto::wire::{encode, Envelope, Message};
use dom_proto::{Point, Polygon, Scenario};
use dom_regulation::service::RegulationOptions;
use dom_runtime::typed::{query, serve_rpc};
use dom_runtime::{wait_alive, RpcFailure, ServeError, Shutdown};
use dom_tests::{
    arm_state, kinds, put_msg, put_raw, raw_query, rejects, rig, scenario, start_service,
    with_version, Probe, Served,
};
use std::sync::{Arc, Mutex};
use std::time::Duration;

const T: Duration = Duration::from_secs(60);
const FRAME_NS: u64 = 40_000_000;
const DT: f64 = 0.04;

type Log<R> = Arc<Mutex<Vec<R>>>;

/// Serves `key` with `handler`, recording every request that decoded.
async fn fake_service<Req, Rep>(
    session: &zenoh::Session,
    keys: &Keys,
    service: Service,
    key: String,
    shutdown: &Shutdown,
    handler: fn(&Req) -> Result<Rep, RpcFailure>,
) -> Log<Req>
where
    Req: Message + Clone + Send + Sync + 'static,
    Rep: Message + Send + 'static,
{
    let log: Log<Req> = Arc::default();
    let seen = log.clone();
    // stops on the test's `shutdown`, with regulation
    let stop = shutdown.clone();
    start_service(session, keys, service, |node, _| async move {
        serve_rpc::<Req, Rep, _>(&node, key, stop, move |req: Envelope<Req>| {
            seen.lock().unwrap().push(req.body.clone());
            handler(&req.body)
        })
        .await
    })
    .await;
    log
}

/// The world: one arm grasping a rigid sheet; the feedback point and the silhouette move
/// with the end-effector.
struct World {
    perception: Perception,
    r0: Point,
    r: Point,
    s0: Point,
    contour0: Vec<Point>,
}

impl World {
    fn new(s: &Scenario) -> World {
        let (object, _) = s.closed_loop().unwrap();
        let r0 = object.rest_to_image(object.grasps[0].at);
        let s0 = object.rest_feedback()[0].1;
        let [w, h] = object.size;
        let o = object.origin;
        World {
            perception: Perception::new(s).unwrap(),
            r0,
            r: r0,
            s0,
            contour0: Polygon::rect(o, Point::new(w, h)).vertices().to_vec(),
        }
    }
    fn state(&mut self, frame: u64) -> PerceptionState {
        let d = self.r - self.r0;
        let contour: Vec<Point> = self.contour0.iter().map(|&p| p + d).collect();
        self.perception
            .update(
                frame,
                frame * FRAME_NS,
                &[Some(self.s0 + d)],
                &contour,
                &[(ArmName::Right, self.r)],
            )
            .unwrap()
    }
    /// Applies regulation's command for one period.
    fn apply(&mut self, c: &VelocityCommand) {
        if c.hold {
            return;
        }
        for a in &c.arms {
            assert_eq!(a.arm, ArmName::Right, "only the grasping arm is commanded");
            self.r += a.vel_px_s * DT;
        }
    }
}

struct Wire {
    session: zenoh::Session,
    keys: Keys,
    world: World,
    frame: u64,
    seq: u64,
    report_seq: u64,
    arm_seq: u64,
    commands: Probe<VelocityCommand>,
    status: Probe<RegulationStatus>,
    plans: Probe<TaskPlan>,
}

impl Wire {
    /// Publishes the next perception state and returns regulation's answer to it (checked:
    /// exactly one command and one status, for this frame, with its stamp); the world follows
    /// the command.
    async fn step(&mut self) -> (VelocityCommand, RegulationStatus) {
        let k = self.frame;
        self.frame += 1;
        let st = self.world.state(k);
        self.seq += 1;
        put_msg(
            &self.session,
            &self.keys.perception_state(),
            self.seq,
            k * FRAME_NS,
            &st,
        )
        .await;
        let c = self.commands.next(T).await;
        let s = self.status.next(T).await;
        assert_eq!(c.body.source_seq, k, "the command answers frame {k}");
        // the status names the frame of the last control update: this one, unless the task
        // has ended
        if s.body.phase.is_final() {
            assert!(s.body.frame < k);
        } else {
            assert_eq!(s.body.frame, k, "the status is frame {k}'s");
        }
        assert_eq!((c.stamp_ns, s.stamp_ns), (k * FRAME_NS, k * FRAME_NS));
        assert!(
            self.commands.drain().is_empty() && self.status.drain().is_empty(),
            "one command and one status per perception state"
        );
        for a in &c.body.arms {
            assert!(a.vel_px_s.norm() <= 60.0 + 1e-9, "max_ee_speed_px_s: {a:?}");
            if c.body.hold {
                assert_eq!(a.vel_px_s, Point::ZERO, "a hold is zero");
            }
        }
        self.world.apply(&c.body);
        (c.body, s.body)
    }
    async fn report(&mut self, pause_requested: bool) {
        self.report_seq += 1;
        let r = ActuationReport {
            arms: vec![],
            accepted: 0,
            rejected: 0,
            watchdog_trips: 0,
            hold: false,
            pause_requested,
        };
        put_msg(
            &self.session,
            &self.keys.actuation_status(),
            self.report_seq,
            self.frame * FRAME_NS,
            &r,
        )
        .await;
    }
    async fn arm(&mut self, estop: bool) {
        self.arm_seq += 1;
        let s = arm_state(ArmName::Right, self.world.r, ArmMode::Operational, estop);
        put_msg(
            &self.session,
            &self.keys.arm_state(ArmName::Right),
            self.arm_seq,
            self.frame * FRAME_NS,
            &s,
        )
        .await;
    }
    async fn control(&self, action: ControlAction) -> RegulationStatus {
        query::<ControlRequest, ControlReply>(
            &self.session,
            &self.keys.regulation_rpc(),
            0,
            &ControlRequest { action },
            T,
        )
        .await
        .unwrap()
        .body
        .status
    }
}

/// The regulation service on `keys` (lockstep, the scenario's controller), alive.
async fn serve_regulation(
    session: &zenoh::Session,
    keys: &Keys,
    s: &Scenario,
) -> Served<Result<(), ServeError>> {
    let s = s.clone();
    start_service(
        session,
        keys,
        Service::Regulation,
        |node, stop| async move {
            let opts = RegulationOptions {
                controller: None,
                clock: ClockKind::Lockstep,
            };
            dom_regulation::service::serve(&node, &s, opts, stop).await
        },
    )
    .await
}

fn moving(phase: Phase) -> bool {
    matches!(phase, Phase::Tracking | Phase::EePath | Phase::Fine)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn regulation_service_contract() {
    let (session, keys) = rig("regulation").await;
    let s = scenario("single-point");
    let shutdown = Shutdown::new();
    let targets = fake_service::<TargetRequest, TargetReply>(
        &session,
        &keys,
        Service::Target,
        keys.target_rpc(),
        &shutdown,
        dom_target::service::handle,
    )
    .await;
    let pivots = fake_service::<PivotPlanRequest, PivotPlanReply>(
        &session,
        &keys,
        Service::Planner,
        keys.planner_rpc(),
        &shutdown,
        dom_planner::service::handle,
    )
    .await;
    let sets = fake_service::<PathSetRequest, TaskPlan>(
        &session,
        &keys,
        Service::Transfer,
        keys.transfer_rpc(),
        &shutdown,
        dom_transfer::service::handle,
    )
    .await;

    let mut w = Wire {
        session: session.clone(),
        keys: keys.clone(),
        world: World::new(&s),
        frame: 0,
        seq: 10,
        report_seq: 10,
        arm_seq: 10,
        commands: Probe::new(&session, keys.velocity_command()).await,
        status: Probe::new(&session, keys.regulation_status()).await,
        plans: Probe::new(&session, keys.regulation_plan()).await,
    };
    let served = serve_regulation(&session, &keys, &s).await;
    let stats = served.stats.clone();
    assert_eq!(w.control(ControlAction::Status).await.phase, Phase::Idle);

    // exploration: small moves of the end-effector, no planning yet
    let (c, st) = w.step().await;
    assert_eq!(st.phase, Phase::Exploring);
    assert!(!c.hold && c.arms.len() == 1 && c.arms[0].vel_px_s.norm() > 0.0);
    let mut explored = 1;
    let planned_at = loop {
        let (c, st) = w.step().await;
        if st.phase == Phase::Exploring {
            assert!(!c.hold);
            assert!(
                targets.lock().unwrap().is_empty(),
                "no planning while exploring"
            );
            explored += 1;
            assert!(explored < 100, "exploration does not end");
            continue;
        }
        // J_d identified: planning through the three queryables, within this frame
        assert!(c.hold, "the planning frame holds");
        // this frame's status may still say Planning (the plan came within the frame); the
        // next one tracks
        assert!(st.phase == Phase::Planning || moving(st.phase), "{st:?}");
        break w.frame - 1;
    };
    assert_eq!(explored, 24, "1 arm × 2 axes × 4 moves × 3 steps");
    let target_reqs = targets.lock().unwrap().clone();
    let pivot_reqs = pivots.lock().unwrap().clone();
    let set_reqs = sets.lock().unwrap().clone();
    assert_eq!(target_reqs.len(), 1);
    assert_eq!(pivot_reqs.len(), 2, "passage-aware, then δ_p-interior");
    assert_eq!(set_reqs.len(), 1);
    // planning starts from the current S (the point is back at rest after exploring)
    let s_now = w.world.s0 + (w.world.r - w.world.r0);
    assert_eq!(target_reqs[0].s0.len(), 1);
    assert!(target_reqs[0].s0[0].at.dist(s_now) < 1e-9);
    assert!(target_reqs[0]
        .scene
        .obstacles
        .iter()
        .any(|o| o.name == "E1"));
    let goal = Point::new(460.0, 240.0);
    assert_eq!(pivot_reqs[0].cost, s.planner.cost);
    assert_eq!(pivot_reqs[1].cost, CostKind::Clearance);
    // one feedback point: δ_p = 0, so the assumption-1 path keeps the pivot plan's δ
    assert!(pivot_reqs[0].clearance_px > 0.0);
    assert_eq!(pivot_reqs[1].clearance_px, pivot_reqs[0].clearance_px);
    // one grasping arm: both plans carry its end-effector, at its offset from the pivot
    let r_now = w.world.r;
    for p in &pivot_reqs {
        assert!(
            p.start.dist(s_now) < 1e-9 && p.goal.dist(goal) < 1e-6,
            "{p:?}"
        );
        let carried = p.carried.as_ref().expect("the one grasp is carried");
        assert_eq!(carried.offsets.len(), 1);
        assert!(carried.offsets[0].dist(r_now - s_now) < 1e-6, "{carried:?}");
        assert!(
            carried.clearance_px > s.constraints.ee_obstacle_px,
            "{carried:?}"
        );
    }
    assert_eq!(set_reqs[0].pivot, "s1");
    assert!(set_reqs[0].sd[0].at.dist(goal) < 1e-6);
    // the plan is published once, as transfer built it
    let plan = w.plans.next(T).await;
    assert_eq!(plan.stamp_ns, planned_at * FRAME_NS);
    assert_eq!(plan.body.ids, ["s1"]);
    assert!(plan.body.feasible);
    assert_eq!(plan.body.path_set.pivot, "s1");
    assert!(w.plans.drain().is_empty());

    // tracking: the arm moves
    for _ in 0..5 {
        let (c, st) = w.step().await;
        assert!(moving(st.phase), "{st:?}");
        assert!(!c.hold && c.arms[0].vel_px_s.norm() > 0.0, "{c:?}");
    }
    let tracking = w.control(ControlAction::Status).await.phase;
    assert!(moving(tracking));

    // an arm fault reported by actuation pauses; clearing it resumes by itself
    w.report(true).await;
    for _ in 0..2 {
        let (c, st) = w.step().await;
        assert_eq!(st.phase, Phase::Paused);
        assert!(c.hold);
    }
    w.report(false).await;
    let (c, st) = w.step().await;
    assert!(moving(st.phase), "{st:?}");
    assert!(!c.hold);

    // an e-stop: paused, and after the release it waits for an explicit resume
    w.arm(true).await;
    w.report(true).await;
    let (c, st) = w.step().await;
    assert_eq!(st.phase, Phase::Paused);
    assert!(c.hold);
    w.arm(false).await;
    w.report(false).await;
    for _ in 0..2 {
        let (c, st) = w.step().await;
        assert_eq!(
            st.phase,
            Phase::Paused,
            "no resume without a request after an e-stop"
        );
        assert!(c.hold);
    }
    w.control(ControlAction::Resume).await;
    let (c, st) = w.step().await;
    assert!(!c.hold && moving(st.phase), "{st:?}");

    // pause and resume on request
    w.control(ControlAction::Pause).await;
    let (c, st) = w.step().await;
    assert!(c.hold && st.phase == Phase::Paused);
    w.control(ControlAction::Resume).await;
    let (c, st) = w.step().await;
    assert!(!c.hold && moving(st.phase), "{st:?}");

    // bad perception states: refused at the door and counted, no answer at all
    let key = keys.perception_state();
    let k = w.frame;
    let good = w.world.state(k);
    w.frame += 1;
    put_raw(&session, &key, b"garbage".to_vec()).await; // not_json
    put_raw(&session, &key, with_version(2, w.seq + 1, &good)).await; // version
    let obs = Observation {
        seq: k,
        stamp_ns: k * FRAME_NS,
        feedback: vec![],
        contour: vec![],
        ee: vec![],
    };
    put_raw(&session, &key, encode(w.seq + 1, k * FRAME_NS, &obs)).await; // schema
    let mut nan = good.clone();
    nan.y_error[0] = f64::NAN;
    put_msg(&session, &key, w.seq + 1, k * FRAME_NS, &nan).await; // body (NaN → null)
    let mut sizes = good.clone();
    sizes.jy.rows += 1;
    put_msg(&session, &key, w.seq + 1, k * FRAME_NS, &sizes).await; // invalid
    put_msg(&session, &key, w.seq, k * FRAME_NS, &good).await; // stale
                                                               // bad actuation reports and control requests too
    put_raw(&session, &keys.actuation_status(), b"{}".to_vec()).await; // not_json
    assert!(!raw_query(&session, &keys.regulation_rpc(), b"resume".to_vec()).await); // not_json
    let stop_twice = String::from_utf8(encode(
        0,
        0,
        &ControlRequest {
            action: ControlAction::Stop,
        },
    ))
    .unwrap()
    .replace("\"stop\"", "\"explode\"");
    assert!(!raw_query(&session, &keys.regulation_rpc(), stop_twice.into_bytes()).await); // body
    assert!(
        w.commands
            .next_within(Duration::from_millis(300))
            .await
            .is_none(),
        "a refused state was answered"
    );
    assert!(w.status.drain().is_empty());
    // the good one of that frame is answered, normally
    w.seq += 1;
    put_msg(&session, &key, w.seq, k * FRAME_NS, &good).await;
    let c = w.commands.next(T).await.body;
    let st = w.status.next(T).await.body;
    assert_eq!((c.source_seq, st.frame), (k, k));
    assert!(!c.hold && moving(st.phase));
    w.world.apply(&c);

    // states that decode but regulation cannot use (unknown feedback id, time going back)
    // are answered with a hold, and counted
    let mut unknown = w.world.state(w.frame);
    unknown.points[0].id = "s9".into();
    w.seq += 1;
    put_msg(&session, &key, w.seq, w.frame * FRAME_NS, &unknown).await;
    let c = w.commands.next(T).await.body;
    let st = w.status.next(T).await.body;
    assert!(c.hold && c.source_seq == w.frame, "{c:?}");
    assert!(st.message.contains("s9"), "{}", st.message);
    w.frame += 1;
    let mut back = w.world.state(w.frame);
    back.frame_stamp_ns = FRAME_NS; // long before the last state
    w.seq += 1;
    put_msg(&session, &key, w.seq, FRAME_NS, &back).await;
    let c = w.commands.next(T).await.body;
    let _ = w.status.next(T).await;
    assert!(c.hold && c.source_seq == w.frame);
    w.frame += 1;
    assert_eq!(
        rejects(&stats),
        kinds(&[
            ("body", 2),
            ("invalid", 1),
            ("not_json", 3),
            ("regulation", 2),
            ("schema", 1),
            ("stale", 1),
            ("version", 1),
        ])
    );

    // still alive, still tracking, and stopping on request
    assert!(wait_alive(&session, &keys, Service::Regulation, Duration::from_secs(2)).await);
    let (c, st) = w.step().await;
    assert!(!c.hold && moving(st.phase), "{st:?}");
    w.control(ControlAction::Stop).await;
    let (c, st) = w.step().await;
    assert!(c.hold && st.phase == Phase::Stopped);
    assert_eq!(targets.lock().unwrap().len(), 1, "planned once");

    shutdown.trigger();
    served.stop().await.unwrap();
}

/// The control queryable answers with regulation's status *after* the request
/// (`ControlReply`), so a client sees its pause, resume or stop take effect.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn regulation_control_reply_is_the_status_after_the_request() {
    let (session, keys) = rig("regulation-control").await;
    let s = scenario("single-point");
    let served = serve_regulation(&session, &keys, &s).await;
    let control = |action| {
        let (session, key) = (session.clone(), keys.regulation_rpc());
        async move {
            query::<ControlRequest, ControlReply>(&session, &key, 0, &ControlRequest { action }, T)
                .await
                .unwrap()
                .body
                .status
                .phase
        }
    };
    assert_eq!(control(ControlAction::Status).await, Phase::Idle);
    let paused = control(ControlAction::Pause).await;
    let status = control(ControlAction::Status).await;
    let resumed = control(ControlAction::Resume).await;
    let stopped = control(ControlAction::Stop).await;
    let after = control(ControlAction::Status).await;
    served.stop().await.unwrap();
    assert_eq!(
        [paused, status, resumed, stopped, after],
        [
            Phase::Paused,
            Phase::Paused,
            Phase::Idle,
            Phase::Stopped,
            Phase::Stopped
        ]
    );
}
