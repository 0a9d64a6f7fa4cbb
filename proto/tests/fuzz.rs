//! Fuzzing of every wire decoder (`dom_proto::wire::decode::<T>` for every message type a
//! service decodes), on the stable toolchain with the in-house fuzzer of `fuzzkit`.
//!
//! Targets (each a `#[test]`, so cargo runs them in parallel; each runs for `DOM_FUZZ_SECS`,
//! default 60 s — see `fuzzkit` for the seed and replay knobs):
//! * `decoders_structured` — valid encodings of every message type, mutated as JSON trees:
//!   numbers set to extremes (±1e308, 5e-324, u64::MAX, −1, −0, …), values of the wrong type,
//!   strings emptied or made long, arrays emptied, shortened, grown or duplicated, keys removed,
//!   renamed or added, the envelope's version, schema, seq and stamp changed, bodies swapped
//!   between types;
//! * `decoders_bytes` — the same encodings mutated as bytes (bit flips, truncation, splices,
//!   inserted and deleted runs, non-finite number spellings such as `NaN`, `Infinity`, `1e400`,
//!   broken escapes and UTF-8), plus JSON-flavoured random bytes and deep nesting.
//!
//! Every input is given to every decoder. A decoder must return (never panic), and:
//! an error is one of the typed [`DecodeError`] kinds with a message; an accepted message has
//! the decoder's schema and version, passes its own `validate`, re-encodes to bytes that decode
//! to the same message, and is safe to use: the geometry it carries (paths, polygons, scenes,
//! matrices) can be queried by the dom-proto API the services call, with finite results.
//!
//! `regression_corpus` replays inputs the fuzzers found, each with what its own decoder must
//! say about it (docs/testing.md, "Fuzzing").

#[path = "fuzzkit/mod.rs"]
mod fuzzkit;

use dom_proto::msg::plant::{
    ArmPoint, BendAngle, ClearFaultRequest, EeObstacle, EePixel, EstopRequest, ImageEncoding,
    PlantReply, RejectCounters, RejectReason, TrackedPoint, TruthPoint,
};
use dom_proto::msg::*;
use dom_proto::scenario::{
    ArmName, Constraints, ControllerKind, CostKind, FeatureSpec, ObstacleSpec, PlannerParams,
    ShapeConstraint, TaskSpec,
};
use dom_proto::wire::{decode, encode, DecodeError, Message, SCHEMA_VERSION};
use dom_proto::{Passage, PassageCrossing, Path, PathSet, Point, PointPath, Polygon, Rng, Segment};
use fuzzkit::{choose, mutate_list, Verdict};
use serde_json::{json, Value};

// --- one valid message of every type ---------------------------------------------------------

fn p(x: f64, y: f64) -> Point {
    Point::new(x, y)
}

fn path(pts: &[(f64, f64)]) -> Path {
    Path::new(pts.iter().map(|&(x, y)| p(x, y)).collect()).expect("a valid path")
}

fn obstacle(name: &str, x: f64, y: f64) -> ObstacleSpec {
    ObstacleSpec {
        name: name.into(),
        polygon: Polygon::new(vec![
            p(x, y),
            p(x + 40.0, y),
            p(x + 40.0, y + 200.0),
            p(x, y + 200.0),
        ])
        .expect("a valid polygon"),
    }
}

fn scene() -> SceneSpec {
    SceneSpec {
        width: 640.0,
        height: 480.0,
        obstacles: vec![obstacle("E1", 200.0, 0.0), obstacle("E2", 200.0, 260.0)],
    }
}

fn passage() -> Passage {
    Passage {
        a: "E1".into(),
        b: "E2".into(),
        a_index: 0,
        b_index: 1,
        segment: Segment::new(p(220.0, 200.0), p(220.0, 260.0)),
        width: 60.0,
    }
}

fn crossing() -> PassageCrossing {
    PassageCrossing {
        passage: 0,
        obstacles: ["E1".into(), "E2".into()],
        tau: 0.4,
        point: p(220.0, 230.0),
        width: 60.0,
    }
}

fn pivot_path() -> Path {
    path(&[(100.0, 230.0), (220.0, 230.0), (400.0, 240.0)])
}

fn named(id: &str, x: f64, y: f64) -> NamedPoint {
    NamedPoint {
        id: id.into(),
        at: p(x, y),
    }
}

fn task() -> TaskSpec {
    TaskSpec {
        features: vec![
            FeatureSpec::Point {
                point: "s1".into(),
                target: p(400.0, 240.0),
            },
            FeatureSpec::Distance {
                a: "s1".into(),
                b: "s2".into(),
                target: 50.0,
            },
        ],
        pivot: Some("s1".into()),
    }
}

fn constraints() -> Constraints {
    Constraints {
        shape: vec![ShapeConstraint::LengthRatio {
            a: "s1".into(),
            b: "s2".into(),
            max_change: 0.02,
        }],
        ..Constraints::default()
    }
}

fn status() -> RegulationStatus {
    RegulationStatus {
        phase: Phase::Tracking,
        controller: ControllerKind::Pathset,
        frame: 42,
        activation: [true, true, false],
        feature_error: 12.5,
        pivot_error_px: 10.0,
        tracking_error_px: 2.5,
        tau_pivot: 0.3,
        in_risky_segment: false,
        local_path_width_px: 60.0,
        stuck_events: 1,
        relaxed_s: 0.0,
        message: "tracking".into(),
    }
}

fn arm_state(arm: ArmName) -> ArmState {
    ArmState {
        arm,
        mode: ArmMode::Operational,
        estop: false,
        ee_px: p(120.0, 250.0),
        ee_base_m: [0.12, 0.23],
        velocity_m_s: [0.01, 0.0],
        commanded_m_s: [0.01, 0.0],
        pull_limited: false,
        last_seq: Some(17),
        accepted: 17,
        rejects: RejectCounters {
            late: 1,
            ..RejectCounters::default()
        },
        last_reject: Some(RejectReason::Late {
            age_ms: 120.0,
            max_ms: 100.0,
        }),
    }
}

fn perception_state() -> PerceptionState {
    PerceptionState {
        frame: 42,
        frame_stamp_ns: 1_400_000_000,
        points: vec![
            PointEstimate {
                id: "s1".into(),
                at: p(150.0, 230.0),
                fresh: true,
                age_frames: 0,
            },
            PointEstimate {
                id: "s2".into(),
                at: p(150.0, 280.0),
                fresh: false,
                age_frames: 2,
            },
        ],
        y: vec![150.0, 230.0, 50.0],
        y_error: vec![-250.0, -10.0, 0.0],
        jy: Matrix {
            rows: 3,
            cols: 4,
            data: vec![1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0],
        },
        h: vec![1.0],
        h_lo: vec![0.98],
        h_hi: vec![1.02],
        jh: Matrix {
            rows: 1,
            cols: 4,
            data: vec![0.0, -0.02, 0.0, 0.02],
        },
        object_clearance: Some(ObjectClearance {
            distance_px: 30.0,
            on_object: p(170.0, 230.0),
            on_obstacle: p(200.0, 200.0),
            obstacle: "E1".into(),
            nearest_feedback: 0,
        }),
        ee: vec![EeClearance {
            arm: ArmName::Left,
            at: p(120.0, 250.0),
            distance_px: 80.0,
            on_obstacle: p(200.0, 200.0),
            obstacle: "E1".into(),
        }],
        contour: vec![p(160.0, 220.0), p(180.0, 220.0), p(170.0, 240.0)],
    }
}

fn task_plan() -> TaskPlan {
    let s2 = path(&[(100.0, 280.0), (220.0, 250.0), (400.0, 290.0)]);
    TaskPlan {
        ids: vec!["s1".into(), "s2".into()],
        s0: vec![p(100.0, 230.0), p(100.0, 280.0)],
        sd: vec![p(400.0, 240.0), p(400.0, 290.0)],
        path_set: PathSet {
            pivot: "s1".into(),
            paths: vec![
                PointPath {
                    point: "s1".into(),
                    path: pivot_path(),
                },
                PointPath {
                    point: "s2".into(),
                    path: s2,
                },
            ],
        },
        passages: vec![passage()],
        crossings: vec![crossing()],
        chords_px: vec![50.0],
        exit_run_px: 0.0,
        method: dom_proto::msg::PlanMethod::General,
        feasible: true,
        strong_homotopic_like: true,
    }
}

fn truth() -> Truth {
    Truth {
        stamp_ns: 1_400_000_000,
        feedback: vec![TruthPoint {
            id: "s1".into(),
            px: p(150.0, 230.0),
        }],
        ee: vec![ArmPoint {
            arm: ArmName::Left,
            px: p(120.0, 250.0),
        }],
        particles: vec![p(100.0, 220.0), p(110.0, 220.0), p(100.0, 230.0)],
        element_stretch: vec![1.0, 1.01],
        max_strain: 0.01,
        in_contact: false,
        do_obstacle_px: 30.0,
        do_nearest_obstacle: "E1".into(),
        max_penetration_px: 0.0,
        max_edge_penetration_px: 0.0,
        ee_obstacle: vec![EeObstacle {
            arm: ArmName::Left,
            px: 80.0,
            obstacle: "E1".into(),
        }],
        bend_deg: vec![BendAngle {
            vertex: "s1".into(),
            a: "s2".into(),
            b: "s3".into(),
            deg: 170.0,
        }],
    }
}

/// Every decoder under test: the schema name, and a function decoding and checking one input.
type Decoder = (&'static str, fn(&[u8]) -> Result<Verdict, String>);

macro_rules! decoders {
    ($($t:ty),* $(,)?) => {
        [$((<$t as Message>::SCHEMA, check_one::<$t> as fn(&[u8]) -> Result<Verdict, String>)),*]
    };
}

/// Every wire message type, from the one registry of dom-proto (`for_each_message!`).
fn all_decoders() -> Vec<Decoder> {
    dom_proto::for_each_message!(decoders).to_vec()
}

/// One valid encoding of every message type (the seed corpus), with different seq/stamps.
fn corpus() -> Vec<Vec<u8>> {
    let mut v = vec![
        encode(
            7,
            1_400_000_000,
            &Observation {
                seq: 42,
                stamp_ns: 1_400_000_000,
                feedback: vec![
                    TrackedPoint {
                        id: "s1".into(),
                        px: Some(p(150.0, 230.0)),
                    },
                    TrackedPoint {
                        id: "s2".into(),
                        px: None,
                    },
                ],
                contour: vec![
                    p(100.0, 220.0),
                    p(200.0, 220.0),
                    p(200.0, 300.0),
                    p(100.0, 300.0),
                ],
                ee: vec![EePixel {
                    arm: ArmName::Left,
                    px: p(120.0, 250.0),
                }],
            },
        ),
        encode(
            8,
            1_400_000_000,
            &CameraImage {
                seq: 42,
                stamp_ns: 1_400_000_000,
                frame_id: "camera".into(),
                width: 4,
                height: 3,
                encoding: ImageEncoding::Rgb8,
                step: 12,
                data: (0..36u8).map(|b| b.wrapping_mul(37)).collect(),
            },
        ),
        encode(8, 1_400_000_000, &arm_state(ArmName::Left)),
        encode(9, 1_400_000_000, &truth()),
        encode(1, 0, &EstopRequest { engage: true }),
        encode(
            2,
            0,
            &ClearFaultRequest {
                arm: ArmName::Right,
            },
        ),
        encode(
            3,
            0,
            &PlantReply {
                arms: vec![arm_state(ArmName::Left), arm_state(ArmName::Right)],
            },
        ),
        encode(
            10,
            1_400_000_000,
            &VelocityCommand {
                arms: vec![
                    ArmVelocity {
                        arm: ArmName::Left,
                        vel_px_s: p(12.0, -3.0),
                    },
                    ArmVelocity {
                        arm: ArmName::Right,
                        vel_px_s: p(0.0, 1.0),
                    },
                ],
                hold: false,
                source_seq: 42,
            },
        ),
        encode(
            11,
            1_400_000_000,
            &ArmCommand {
                arm: ArmName::Left,
                vel_m_s: [0.012, -0.003],
                frame: 42,
            },
        ),
        encode(12, 1_400_000_000, &perception_state()),
        encode(13, 1_400_000_000, &status()),
        encode(14, 1_400_000_000, &task_plan()),
        encode(15, 0, &scene()),
        encode(
            16,
            0,
            &TargetRequest {
                scene: scene(),
                s0: vec![named("s1", 100.0, 230.0), named("s2", 100.0, 280.0)],
                task: task(),
                constraints: constraints(),
            },
        ),
        encode(
            17,
            0,
            &TargetReply {
                pivot: "s1".into(),
                s_d: vec![named("s1", 400.0, 240.0), named("s2", 400.0, 290.0)],
                residual: 0.001,
                max_violation: 0.0,
                iterations: 12,
                status: dom_proto::msg::TargetStatus::Converged,
            },
        ),
        encode(
            18,
            0,
            &PivotPlanRequest {
                scene: scene(),
                start: p(100.0, 230.0),
                goal: p(400.0, 240.0),
                params: PlannerParams::default(),
                cost: CostKind::Composite,
                clearance_px: 6.0,
                carried: Some(dom_proto::msg::CarriedPoints {
                    offsets: vec![p(40.0, -20.0)],
                    clearance_px: 14.0,
                    free_near_goal_px: 50.0,
                }),
                approach: Some(p(-60.0, 0.0)),
            },
        ),
        encode(
            19,
            0,
            &PivotPlanReply {
                path: pivot_path(),
                cost: 321.0,
                length: 301.0,
                min_passage_width: Some(60.0),
                clearance_px: 6.0,
                passages: vec![passage()],
                crossings: vec![crossing()],
                iterations: 10_000,
                elapsed_ms: 150.0,
            },
        ),
        encode(
            20,
            0,
            &PathSetRequest {
                scene: scene(),
                passages: vec![passage()],
                s0: vec![named("s1", 100.0, 230.0), named("s2", 100.0, 280.0)],
                sd: vec![named("s1", 400.0, 240.0), named("s2", 400.0, 290.0)],
                pivot: "s1".into(),
                pivot_path: pivot_path(),
                crossings: vec![crossing()],
                pivot_path_delta_p: Some(pivot_path()),
                params: PlannerParams::default(),
            },
        ),
        encode(
            21,
            1_400_000_000,
            &ActuationReport {
                arms: vec![ArmActuation {
                    arm: ArmName::Left,
                    sent_m_s: Some([0.01, 0.0]),
                    limited: false,
                    guard_active: true,
                    watchdog_tripped: false,
                    ee_clearance_px: Some(80.0),
                }],
                accepted: 40,
                rejected: 1,
                watchdog_trips: 0,
                hold: false,
                pause_requested: false,
            },
        ),
        encode(
            22,
            0,
            &ControlRequest {
                action: ControlAction::Replan,
            },
        ),
        encode(23, 0, &ControlReply { status: status() }),
        encode(
            26,
            1_400_000_000,
            &EePathPlan {
                frame: 42,
                stuck_event: 1,
                paths: vec![ArmEePath {
                    arm: ArmName::Left,
                    path: path(&[(120.0, 250.0), (140.0, 300.0), (180.0, 310.0)]),
                }],
                ended: None,
            },
        ),
        encode(
            27,
            1_500_000_000,
            &EePathPlan {
                frame: 45,
                stuck_event: 1,
                paths: Vec::new(),
                ended: Some(EePathEnd::PivotPassed),
            },
        ),
    ];
    // and a few variants the structure mutations would take long to reach
    let mut fault = arm_state(ArmName::Right);
    fault.mode = ArmMode::Fault(FaultCode::WorkspaceLimit);
    fault.last_reject = Some(RejectReason::Stale { seq: 3, last: 9 });
    v.push(encode(24, 0, &fault));
    v.push(encode(25, 0, &VelocityCommand::zero(&ArmName::ALL)));
    v.push(encode(
        26,
        0,
        &RpcFailure {
            kind: dom_proto::msg::RpcFailureKind::Infeasible,
            message: "no path".into(),
        },
    ));
    v
}

// --- the checks -------------------------------------------------------------------------------

/// What a service may do with an accepted message: query the geometry it carries with the
/// dom-proto API. Any panic here, or a non-finite answer, means the decoder let through
/// something it should have refused.
trait Exercise {
    fn exercise(&self) -> Result<(), String> {
        Ok(())
    }
}

fn finite(what: &str, v: f64) -> Result<(), String> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(format!("{what} is {v}"))
    }
}

fn finite_point(what: &str, q: Point) -> Result<(), String> {
    finite(&format!("{what}.x"), q.x)?;
    finite(&format!("{what}.y"), q.y)
}

fn exercise_path(what: &str, path: &Path) -> Result<(), String> {
    finite(&format!("{what}: length"), path.length())?;
    for tau in [0.0, 0.37, 0.5, 1.0] {
        finite_point(&format!("{what}: point_at({tau})"), path.point_at(tau))?;
    }
    let _ = path.tangent_at(0.5);
    let start = path.start();
    finite(&format!("{what}: project(start)"), path.project(start))?;
    finite(&format!("{what}: project(0,0)"), path.project(Point::ZERO))?;
    let sub = path.sub_path(0.25, 0.75);
    finite(&format!("{what}: sub_path length"), sub.length())?;
    finite(
        &format!("{what}: reversed length"),
        path.reversed().length(),
    )?;
    Ok(())
}

fn exercise_polygon(what: &str, poly: &Polygon) -> Result<(), String> {
    finite(&format!("{what}: area"), poly.area())?;
    finite_point(&format!("{what}: centroid"), poly.centroid())?;
    let c = poly.vertices()[0];
    let _ = poly.contains(c);
    finite(&format!("{what}: distance"), poly.distance(Point::ZERO))?;
    Ok(())
}

fn exercise_scene(what: &str, s: &SceneSpec) -> Result<(), String> {
    for (i, o) in s.obstacles.iter().enumerate() {
        exercise_polygon(&format!("{what}.obstacles[{i}]"), &o.polygon)?;
    }
    let scene = s.scene();
    let (d, _) = scene.clearance(Point::new(s.width * 0.5, s.height * 0.5));
    finite(&format!("{what}: clearance at the centre"), d)?;
    Ok(())
}

fn exercise_passages(what: &str, ps: &[Passage]) -> Result<(), String> {
    for (i, q) in ps.iter().enumerate() {
        finite_point(&format!("{what}[{i}].center"), q.center())?;
        finite(&format!("{what}[{i}].width"), q.width)?;
    }
    Ok(())
}

fn exercise_matrix(what: &str, m: &Matrix) -> Result<(), String> {
    m.check(what)
        .map_err(|e| format!("{what}: accepted but check fails: {e}"))?;
    let d = m.to_dmatrix();
    if d.nrows() != m.rows || d.ncols() != m.cols {
        return Err(format!("{what}: to_dmatrix has the wrong size"));
    }
    Ok(())
}

impl Exercise for Observation {}

impl Exercise for CameraImage {
    fn exercise(&self) -> Result<(), String> {
        // a validated image has every pixel in its buffer
        match self.rgb(self.width - 1, self.height - 1) {
            Some(_) => Ok(()),
            None => Err("last pixel outside the buffer".into()),
        }
    }
}
impl Exercise for ArmState {}
impl Exercise for Truth {}
impl Exercise for EstopRequest {}
impl Exercise for ClearFaultRequest {}
impl Exercise for PlantReply {}
impl Exercise for ArmCommand {}
impl Exercise for RegulationStatus {}
impl Exercise for TargetReply {}
impl Exercise for ActuationReport {}
impl Exercise for ControlRequest {}
impl Exercise for ControlReply {}
impl Exercise for RpcFailure {}

impl Exercise for EePathPlan {
    fn exercise(&self) -> Result<(), String> {
        for (i, p) in self.paths.iter().enumerate() {
            exercise_path(&format!("paths[{i}]"), &p.path)?;
        }
        Ok(())
    }
}

impl Exercise for VelocityCommand {
    fn exercise(&self) -> Result<(), String> {
        for (i, a) in self.arms.iter().enumerate() {
            finite(&format!("arms[{i}] speed"), a.vel_px_s.norm())?;
        }
        Ok(())
    }
}

impl Exercise for PerceptionState {
    fn exercise(&self) -> Result<(), String> {
        exercise_matrix("jy", &self.jy)?;
        exercise_matrix("jh", &self.jh)
    }
}

impl Exercise for TaskPlan {
    fn exercise(&self) -> Result<(), String> {
        let k = self
            .pivot_index()
            .ok_or("accepted without the pivot among ids")?;
        if k >= self.s0.len() || k >= self.sd.len() {
            return Err("pivot index beyond s0/sd".into());
        }
        if self.path_set.pivot_path().is_none() {
            return Err("accepted without a pivot path".into());
        }
        for (i, pp) in self.path_set.paths.iter().enumerate() {
            exercise_path(&format!("path_set.paths[{i}]"), &pp.path)?;
        }
        exercise_passages("passages", &self.passages)
    }
}

impl Exercise for SceneSpec {
    fn exercise(&self) -> Result<(), String> {
        exercise_scene("scene", self)
    }
}

impl Exercise for TargetRequest {
    fn exercise(&self) -> Result<(), String> {
        exercise_scene("scene", &self.scene)
    }
}

impl Exercise for PivotPlanRequest {
    fn exercise(&self) -> Result<(), String> {
        exercise_scene("scene", &self.scene)
    }
}

impl Exercise for PivotPlanReply {
    fn exercise(&self) -> Result<(), String> {
        exercise_path("path", &self.path)?;
        exercise_passages("passages", &self.passages)
    }
}

impl Exercise for PathSetRequest {
    fn exercise(&self) -> Result<(), String> {
        exercise_scene("scene", &self.scene)?;
        exercise_path("pivot_path", &self.pivot_path)?;
        if let Some(d) = &self.pivot_path_delta_p {
            exercise_path("pivot_path_delta_p", d)?;
        }
        exercise_passages("passages", &self.passages)
    }
}

const KINDS: [&str; 5] = ["not_json", "version", "schema", "body", "invalid"];

/// Decodes `bytes` as a `T` and checks the outcome (see the module doc).
fn check_one<T: Message + Exercise + PartialEq + std::fmt::Debug>(
    bytes: &[u8],
) -> Result<Verdict, String> {
    match decode::<T>(bytes) {
        Err(e) => {
            if !KINDS.contains(&e.kind()) || e.to_string().trim().is_empty() {
                return Err(format!("{}: untyped or empty error {e:?}", T::SCHEMA));
            }
            let detail = match &e {
                DecodeError::Invalid { invalid, .. } => {
                    if invalid.field.is_empty() || invalid.reason.is_empty() {
                        return Err(format!("{}: invalid without field or reason", T::SCHEMA));
                    }
                    invalid.field.clone()
                }
                DecodeError::Body { reason, .. } => {
                    reason.split(" at line").next().unwrap_or("").to_string()
                }
                _ => String::new(),
            };
            Ok(Verdict {
                signature: format!("{}:{}:{detail}", T::SCHEMA, e.kind()),
            })
        }
        Ok(env) => {
            if env.v != SCHEMA_VERSION || env.schema != T::SCHEMA {
                return Err(format!(
                    "{}: accepted version {} schema {:?}",
                    T::SCHEMA,
                    env.v,
                    env.schema
                ));
            }
            env.body
                .validate()
                .map_err(|e| format!("{}: accepted but validate fails: {e}", T::SCHEMA))?;
            // a relay (recorder, replay) re-encodes what it decoded: that must decode again
            // to the same message
            let again = encode(env.seq, env.stamp_ns, &env.body);
            match decode::<T>(&again) {
                Ok(e2) if e2 == env => {}
                Ok(e2) => {
                    return Err(format!(
                        "{}: re-encoding changes the message: {}",
                        T::SCHEMA,
                        first_difference(&again, &encode(e2.seq, e2.stamp_ns, &e2.body))
                    ))
                }
                Err(e) => {
                    return Err(format!(
                        "{}: accepted, but its re-encoding is refused: {e}",
                        T::SCHEMA
                    ))
                }
            }
            env.body
                .exercise()
                .map_err(|e| format!("{}: accepted but unsafe to use: {e}", T::SCHEMA))?;
            Ok(Verdict {
                signature: format!("accepted:{}", T::SCHEMA),
            })
        }
    }
}

/// Where two encodings first differ, with some context.
fn first_difference(a: &[u8], b: &[u8]) -> String {
    let i = a.iter().zip(b).take_while(|(x, y)| x == y).count();
    let ctx = |s: &[u8]| {
        String::from_utf8_lossy(&s[i.saturating_sub(60)..(i + 60).min(s.len())]).into_owned()
    };
    format!("at byte {i}: …{}… became …{}…", ctx(a), ctx(b))
}

/// Every decoder on one input; the signature joins the outcomes.
fn check_all(decoders: &[Decoder], bytes: &[u8]) -> Result<Verdict, String> {
    let mut sig = Vec::with_capacity(decoders.len());
    for (schema, check) in decoders {
        let v = check(bytes).map_err(|e| format!("decoding as {schema}: {e}"))?;
        // only the outcomes of the decoder the bytes were meant for make it into the
        // signature, or every input would look new
        if v.signature.starts_with("accepted") || bytes_name_schema(bytes, schema) {
            sig.push(v.signature);
        }
    }
    Ok(Verdict {
        signature: sig.join("|"),
    })
}

fn bytes_name_schema(bytes: &[u8], schema: &str) -> bool {
    let needle = format!("\"{schema}\"");
    bytes.windows(needle.len()).any(|w| w == needle.as_bytes())
}

// --- structure-aware mutation of JSON trees --------------------------------------------------

/// The schema names of every message type (the registry's).
static SCHEMAS: std::sync::LazyLock<Vec<&'static str>> = std::sync::LazyLock::new(|| {
    dom_proto::schema::message_types()
        .iter()
        .map(|t| t.schema)
        .collect()
});

fn extreme_number(rng: &mut Rng) -> Value {
    match rng.below(24) {
        0 => json!(0),
        1 => json!(-0.0),
        2 => json!(1e308),
        3 => json!(-1e308),
        4 => json!(f64::MAX),
        5 => json!(f64::MIN),
        6 => json!(5e-324),
        7 => json!(f64::MIN_POSITIVE),
        8 => json!(u64::MAX),
        9 => json!(i64::MIN),
        10 => json!(-1),
        11 => json!(9_007_199_254_740_993u64),
        12 => json!(4_294_967_296u64),
        13 => json!(u32::MAX),
        14 => json!(1e-12),
        15 => json!(1e15),
        16 => json!(1e6),
        17 => json!(-1e6),
        18 => json!(0.5),
        19 => json!(usize::MAX / 2),
        20 => json!(rng.range(-1e4, 1e4)),
        21 => json!(rng.next_u64() % 1000),
        22 => json!(1e154),
        _ => json!(-1e-300),
    }
}

fn other_value(rng: &mut Rng) -> Value {
    match rng.below(16) {
        0 => Value::Null,
        1 => json!(true),
        2 => json!(""),
        3 => json!("s1"),
        4 => json!([]),
        5 => json!({}),
        6 => json!([0]),
        7 => json!([[0, 0]]),
        8 => json!("NaN"),
        9 => json!("left"),
        10 => json!("middle"),
        11 => json!({"fault": "workspace_limit"}),
        12 => json!([1e308, -1e308]),
        13 => json!([[0, 0], [1e308, 0], [-1e308, 0]]),
        14 => json!([[0, 0], [1e-5, 0], [0, 1e-5]]),
        _ => extreme_number(rng),
    }
}

/// Paths (as index lists) of every node of `v`.
fn node_paths(v: &Value, here: &mut Vec<PathStep>, out: &mut Vec<Vec<PathStep>>) {
    out.push(here.clone());
    match v {
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                here.push(PathStep::Index(i));
                node_paths(x, here, out);
                here.pop();
            }
        }
        Value::Object(m) => {
            for (k, x) in m {
                here.push(PathStep::Key(k.clone()));
                node_paths(x, here, out);
                here.pop();
            }
        }
        _ => {}
    }
}

#[derive(Clone, Debug)]
enum PathStep {
    Index(usize),
    Key(String),
}

fn node_mut<'a>(v: &'a mut Value, path: &[PathStep]) -> Option<&'a mut Value> {
    let mut cur = v;
    for s in path {
        cur = match (s, cur) {
            (PathStep::Index(i), Value::Array(a)) => a.get_mut(*i)?,
            (PathStep::Key(k), Value::Object(m)) => m.get_mut(k)?,
            _ => return None,
        };
    }
    Some(cur)
}

/// One structural mutation at a random node of `v`; `donor` is another message's tree.
fn mutate_tree(rng: &mut Rng, v: &mut Value, donor: &Value) {
    // the envelope itself, a fifth of the time
    if rng.chance(0.2) {
        if let Value::Object(m) = v {
            match rng.below(7) {
                0 => {
                    let nv = choose(
                        rng,
                        &[
                            json!(0),
                            json!(2),
                            json!(u32::MAX),
                            json!(4_294_967_297u64),
                            json!(-1),
                            json!(1.0),
                            json!("1"),
                            Value::Null,
                        ],
                    )
                    .clone();
                    m.insert("v".into(), nv);
                }
                1 => {
                    m.insert("schema".into(), json!(*choose(rng, &SCHEMAS[..])));
                }
                2 => {
                    let k = *choose(rng, &["seq", "stamp_ns"]);
                    let nv = choose(
                        rng,
                        &[
                            json!(-1),
                            json!(u64::MAX),
                            json!(1.5),
                            json!(1e20),
                            Value::Null,
                        ],
                    )
                    .clone();
                    m.insert(k.into(), nv);
                }
                3 => {
                    if let Some(b) = donor.get("body") {
                        m.insert("body".into(), b.clone());
                    }
                }
                4 => {
                    let k = *choose(rng, &["v", "schema", "seq", "stamp_ns", "body"]);
                    m.remove(k);
                }
                5 => {
                    m.insert("extra".into(), json!(1));
                }
                _ => {
                    *v = choose(
                        rng,
                        &[json!([]), json!(null), json!("x"), json!(1), json!({})],
                    )
                    .clone();
                }
            }
            return;
        }
    }
    let mut paths = Vec::new();
    node_paths(v, &mut Vec::new(), &mut paths);
    let path = choose(rng, &paths).clone();
    let Some(node) = node_mut(v, &path) else {
        return;
    };
    match node {
        Value::Number(_) => {
            *node = if rng.chance(0.8) {
                extreme_number(rng)
            } else {
                other_value(rng)
            }
        }
        Value::String(s) => match rng.below(6) {
            0 => s.clear(),
            1 => *s = "x".repeat(1 + rng.below(10_000) as usize),
            2 => {
                *s = choose(
                    rng,
                    &[
                        "s1",
                        "s2",
                        "s3",
                        "left",
                        "right",
                        "middle",
                        "E1",
                        "wall_top",
                        "operational",
                        "fault",
                        "\u{0}",
                        "é\u{202e}",
                    ],
                )
                .to_string()
            }
            3 => *s = choose(rng, &SCHEMAS[..]).to_string(),
            _ => *node = other_value(rng),
        },
        Value::Array(a) => {
            if !mutate_list(rng, a, 300, other_value) {
                *node = other_value(rng);
            }
        }
        Value::Object(m) => match rng.below(5) {
            0 if !m.is_empty() => {
                let keys: Vec<String> = m.keys().cloned().collect();
                m.remove(choose(rng, &keys));
            }
            1 if !m.is_empty() => {
                let keys: Vec<String> = m.keys().cloned().collect();
                let k = choose(rng, &keys).clone();
                if let Some(x) = m.remove(&k) {
                    m.insert(format!("{k}_"), x);
                }
            }
            2 => {
                m.insert("unknown".into(), other_value(rng));
            }
            _ => *node = other_value(rng),
        },
        Value::Bool(b) => {
            if rng.chance(0.5) {
                *b = !*b;
            } else {
                *node = other_value(rng);
            }
        }
        Value::Null => *node = other_value(rng),
    }
}

fn structured(rng: &mut Rng, pool: &fuzzkit::Pool) -> Vec<u8> {
    let base = pool.pick(rng);
    let donor = pool.pick(rng);
    let Ok(mut v) = serde_json::from_slice::<Value>(base) else {
        return fuzzkit::mutate_bytes(rng, base, donor, 4);
    };
    let donor: Value = serde_json::from_slice(donor).unwrap_or(Value::Null);
    for _ in 0..1 + rng.below(4) {
        mutate_tree(rng, &mut v, &donor);
    }
    serde_json::to_vec(&v).unwrap_or_default()
}

const JSON_SOUP: &[&str] = &[
    "{",
    "}",
    "[",
    "]",
    ",",
    ":",
    "\"",
    "\"v\"",
    "\"schema\"",
    "\"body\"",
    "\"seq\"",
    "1",
    "0",
    "-",
    ".",
    "e",
    "null",
    "true",
    "false",
    "\"dom.ArmCommand\"",
    "\"left\"",
    "[0.0,0.0]",
    " ",
    "\\",
    "\"vel_m_s\"",
    "\"arm\"",
    "\"frame\"",
    "NaN",
    "1e400",
];

fn bytes(rng: &mut Rng, pool: &fuzzkit::Pool) -> Vec<u8> {
    match rng.below(20) {
        0 => {
            let n = rng.below(256);
            (0..n).map(|_| rng.next_u64() as u8).collect()
        }
        1 | 2 => fuzzkit::soup(rng, JSON_SOUP, 200),
        3 => {
            // deep nesting, in the body or as the whole payload
            let max_depth = if rng.chance(0.5) { 200 } else { 100_000 };
            let depth = 1 + rng.below(max_depth) as usize;
            let (open, close) = *choose(rng, &[("[", "]"), ("{\"a\":", "}")]);
            let inner = format!("{}0{}", open.repeat(depth), close.repeat(depth));
            if rng.chance(0.5) {
                inner.into_bytes()
            } else {
                format!("{{\"v\":1,\"schema\":\"dom.TaskPlan\",\"seq\":1,\"stamp_ns\":1,\"body\":{inner}}}")
                    .into_bytes()
            }
        }
        _ => {
            let base = pool.pick(rng);
            let other = pool.pick(rng);
            fuzzkit::mutate_bytes(rng, base, other, 8)
        }
    }
}

/// Least cases a second of `decoders_structured`, about a tenth of its rate on 2 cores
/// beside the other target (docs/benchmarks.md, "Fuzzing"): a run below it fails.
const MIN_STRUCTURED_PER_S: f64 = 100.0;
/// Least cases a second of `decoders_bytes`, chosen as for `decoders_structured`.
const MIN_BYTES_PER_S: f64 = 100.0;

#[test]
fn decoders_structured() {
    let decoders = all_decoders();
    fuzzkit::run(
        "decoders_structured",
        "-p dom-proto --test fuzz decoders_structured",
        0xD0_F022_0001,
        MIN_STRUCTURED_PER_S,
        corpus(),
        structured,
        |b| check_all(&decoders, b),
    );
}

#[test]
fn decoders_bytes() {
    let decoders = all_decoders();
    fuzzkit::run(
        "decoders_bytes",
        "-p dom-proto --test fuzz decoders_bytes",
        0xD0_F022_0002,
        MIN_BYTES_PER_S,
        corpus(),
        bytes,
        |b| check_all(&decoders, b),
    );
}

/// The seed corpus decodes, each message by its own decoder (else the fuzzers would mutate
/// garbage), and every decoder passes its checks on every seed.
#[test]
fn seed_corpus_is_valid() {
    let decoders = all_decoders();
    for bytes in corpus() {
        let v: Value = serde_json::from_slice(&bytes).expect("seed is JSON");
        let schema = v["schema"].as_str().expect("seed has a schema").to_string();
        let (_, check) = decoders
            .iter()
            .find(|(s, _)| *s == schema)
            .expect("every seed's type is under test");
        let verdict = check(&bytes).unwrap_or_else(|e| panic!("{schema}: {e}"));
        assert_eq!(verdict.signature, format!("accepted:{schema}"));
        check_all(&decoders, &bytes).unwrap_or_else(|e| panic!("{schema}: {e}"));
    }
    // every decoder has a seed
    for (schema, _) in &decoders {
        assert!(
            corpus().iter().any(|b| bytes_name_schema(b, schema)),
            "no seed for {schema}"
        );
    }
}

/// Inputs the fuzzers found (minimised by hand), each with what its own decoder must now say.
/// Every one also passes every decoder's checks.
#[test]
fn regression_corpus() {
    let scene_spec = |body: &str| {
        format!(r#"{{"v":1,"schema":"dom.SceneSpec","seq":1,"stamp_ns":0,"body":{body}}}"#)
    };
    let cases: Vec<(&str, &str, String, Option<&str>)> = vec![
        (
            // a vertex at ±1e308: the area overflowed to NaN, the polygon was accepted and
            // every distance query on it answered NaN
            "polygon area NaN",
            "dom.SceneSpec",
            scene_spec(
                r#"{"width":640.0,"height":480.0,"obstacles":[{"name":"E2","polygon":[[200.0,260.0],[1e+308,-1e+308],[240.0,460.0],[200.0,460.0]]}]}"#,
            ),
            Some("body"),
        ),
        (
            // the same through the path-set request: area +inf
            "polygon area inf",
            "dom.SceneSpec",
            scene_spec(
                r#"{"width":640.0,"height":480.0,"obstacles":[{"name":"E1","polygon":[[200.0,0.0],[240.0,0.0],[240.0,200.0],[1.5e308,200.0]]}]}"#,
            ),
            Some("body"),
        ),
        (
            // a path whose length overflows: point_at(0) indexed cum[-1] (a panic)
            "path length inf",
            "dom.PivotPlanReply",
            r#"{"v":1,"schema":"dom.PivotPlanReply","seq":1,"stamp_ns":0,"body":{"path":[[-1e308,0.0],[1e308,0.0]],"cost":1.0,"length":1.0,"min_passage_width":null,"clearance_px":1.0,"passages":[],"crossings":[],"iterations":1,"elapsed_ms":1.0}}"#.to_string(),
            Some("body"),
        ),
        (
            // an image 1e-5 px wide: building its border walls panicked (degenerate rectangle)
            "tiny scene",
            "dom.SceneSpec",
            scene_spec(r#"{"width":1e-5,"height":1e-5,"obstacles":[]}"#),
            Some("invalid"),
        ),
        (
            // an image 1e308 px wide: the walls' coordinates overflowed (a panic)
            "huge scene",
            "dom.SceneSpec",
            scene_spec(r#"{"width":1e308,"height":480.0,"obstacles":[]}"#),
            Some("invalid"),
        ),
        (
            // the pivot's path renamed: the plan named s1 the pivot but had no path for it
            "task plan without the pivot's path",
            "dom.TaskPlan",
            r#"{"v":1,"schema":"dom.TaskPlan","seq":14,"stamp_ns":0,"body":{"chords_px":[],"crossings":[],"feasible":true,"ids":["s1","s2"],"method":"general","passages":[],"path_set":{"paths":[{"path":[[100.0,230.0],[400.0,240.0]],"point":"wall_top"},{"path":[[100.0,280.0],[400.0,290.0]],"point":"s2"}],"pivot":"s1"},"s0":[[100.0,230.0],[100.0,280.0]],"sd":[[400.0,240.0],[400.0,290.0]],"strong_homotopic_like":true}}"#.to_string(),
            Some("invalid"),
        ),
        (
            // a polygon closed by its first vertex twice: each decode dropped one, so a relayed
            // polygon changed on every hop
            "polygon closed twice",
            "dom.SceneSpec",
            scene_spec(
                r#"{"width":640.0,"height":480.0,"obstacles":[{"name":"E1","polygon":[[200.0,0.0],[240.0,0.0],[240.0,200.0],[200.0,200.0],[200.0,0.0],[200.0,0.0],[200.0,0.0]]}]}"#,
            ),
            None,
        ),
    ];
    let decoders = all_decoders();
    for (name, schema, input, want) in cases {
        check_all(&decoders, input.as_bytes()).unwrap_or_else(|e| panic!("{name}: {e}"));
        let (_, check) = decoders
            .iter()
            .find(|(s, _)| *s == schema)
            .expect("a decoder under test");
        let sig = check(input.as_bytes())
            .unwrap_or_else(|e| panic!("{name}: {e}"))
            .signature;
        match want {
            None => assert_eq!(sig, format!("accepted:{schema}"), "{name}"),
            Some(kind) => assert!(
                sig.starts_with(&format!("{schema}:{kind}:")),
                "{name}: {sig}"
            ),
        }
    }
}
