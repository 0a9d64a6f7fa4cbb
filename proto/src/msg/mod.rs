//! Wire messages of the pipeline (docs/design.md, "Key space"): each is a [`Message`] with a
//! schema name and a `validate` that refuses non-finite numbers and inconsistent sizes.
//!
//! Units: image space in px (and px/s), arm base frames in m (and m/s).

pub mod base64;
pub mod plant;

pub use plant::{ArmMode, ArmState, CameraImage, FaultCode, Observation, Truth};

use crate::geom::Point;
use crate::scenario::ArmName;
use crate::wire::{check_all_finite, check_point, Invalid, Message};
use serde::{Deserialize, Serialize};

/// Largest speed any command may carry before it is refused outright as corrupt, m/s.
/// Far above any arm's limit (Flexiv Rizon: about 1 m/s Cartesian); limits are enforced by
/// actuation and the arm, this bound only rejects garbage.
pub const ABSURD_SPEED_M_S: f64 = 10.0;
/// Largest image-space speed a regulation command may carry before it is refused, px/s.
pub const ABSURD_SPEED_PX_S: f64 = 10_000.0;

/// One arm's image-space end-effector velocity, px/s.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct ArmVelocity {
    pub arm: ArmName,
    pub vel_px_s: Point,
}

/// Regulation → actuation: the end-effector velocities for control step `seq`.
/// `hold` asks actuation to bring the arms to rest (pause, stuck handling, end of task).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct VelocityCommand {
    pub arms: Vec<ArmVelocity>,
    pub hold: bool,
    /// Sequence number of the perception state the command was computed from.
    pub source_seq: u64,
}

impl VelocityCommand {
    /// Zero velocity for the given arms, with `hold` set.
    pub fn zero(arms: &[ArmName]) -> VelocityCommand {
        VelocityCommand {
            arms: arms
                .iter()
                .map(|&arm| ArmVelocity {
                    arm,
                    vel_px_s: Point::ZERO,
                })
                .collect(),
            hold: true,
            source_seq: 0,
        }
    }
}

impl Message for VelocityCommand {
    const SCHEMA: &'static str = "dom.VelocityCommand";
    fn validate(&self) -> Result<(), Invalid> {
        let mut seen = Vec::new();
        for (i, a) in self.arms.iter().enumerate() {
            check_point(&format!("arms[{i}].vel_px_s"), a.vel_px_s)?;
            if a.vel_px_s.norm() > ABSURD_SPEED_PX_S {
                return Err(Invalid::new(
                    format!("arms[{i}].vel_px_s"),
                    "speed beyond any sane bound",
                ));
            }
            if seen.contains(&a.arm) {
                return Err(Invalid::new(format!("arms[{i}].arm"), "arm listed twice"));
            }
            seen.push(a.arm);
        }
        Ok(())
    }
}

/// Actuation → arm: Cartesian end-effector velocity in the arm's base frame, m/s.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct ArmCommand {
    pub arm: ArmName,
    pub vel_m_s: [f64; 2],
    /// The observation frame this command answers (lockstep: the plant steps once every arm
    /// has answered the frame it published).
    pub frame: u64,
}

impl Message for ArmCommand {
    const SCHEMA: &'static str = "dom.ArmCommand";
    fn validate(&self) -> Result<(), Invalid> {
        check_all_finite("vel_m_s", &self.vel_m_s)?;
        if self.vel_m_s[0].hypot(self.vel_m_s[1]) > ABSURD_SPEED_M_S {
            return Err(Invalid::new("vel_m_s", "speed beyond any sane bound"));
        }
        Ok(())
    }
}

/// A dense row-major matrix on the wire (Jacobians).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Matrix {
    pub rows: usize,
    pub cols: usize,
    /// `rows × cols` numbers, row after row.
    pub data: Vec<f64>,
}

impl Matrix {
    /// From a nalgebra matrix.
    pub fn from_dmatrix(m: &nalgebra::DMatrix<f64>) -> Matrix {
        let mut data = Vec::with_capacity(m.nrows() * m.ncols());
        for r in 0..m.nrows() {
            for c in 0..m.ncols() {
                data.push(m[(r, c)]);
            }
        }
        Matrix {
            rows: m.nrows(),
            cols: m.ncols(),
            data,
        }
    }
    /// As a nalgebra matrix (call [`Matrix::check`] first on untrusted input).
    pub fn to_dmatrix(&self) -> nalgebra::DMatrix<f64> {
        nalgebra::DMatrix::from_row_slice(self.rows, self.cols, &self.data)
    }
    /// Sizes agree and every entry is finite.
    pub fn check(&self, field: &str) -> Result<(), Invalid> {
        if self.rows.checked_mul(self.cols) != Some(self.data.len()) {
            return Err(Invalid::new(
                field,
                format!(
                    "{} entries for a {}×{} matrix",
                    self.data.len(),
                    self.rows,
                    self.cols
                ),
            ));
        }
        check_all_finite(field, &self.data)
    }
}

/// One feedback point as perception estimates it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct PointEstimate {
    pub id: String,
    /// Image position, px: the tracked one, or the last good one when the tracker lost it.
    pub at: Point,
    /// Whether this frame tracked it (false: `at` is the last good value).
    pub fresh: bool,
    /// Frames since it was last tracked (0 when fresh).
    pub age_frames: u32,
}

/// The closest approach of the object (its silhouette) to the obstacles: d(O, E) of eq. (1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct ObjectClearance {
    /// px (0 when the silhouette touches or overlaps an obstacle).
    pub distance_px: f64,
    /// p_o, the closest point of the object, px.
    pub on_object: Point,
    /// The closest point of the obstacle, px.
    pub on_obstacle: Point,
    pub obstacle: String,
    /// Index (in S) of the feedback point nearest to p_o inside the silhouette (eq. 30).
    pub nearest_feedback: usize,
}

/// An end-effector's distance to the obstacles: d(r, E).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct EeClearance {
    pub arm: ArmName,
    /// End-effector image position, px.
    pub at: Point,
    pub distance_px: f64,
    pub on_obstacle: Point,
    pub obstacle: String,
}

/// Perception → regulation: the feedback vector and everything computed from it (§II-A).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct PerceptionState {
    /// The observation frame this was computed from.
    pub frame: u64,
    /// That frame's stamp, ns.
    pub frame_stamp_ns: u64,
    /// S, in the scenario's feedback order.
    pub points: Vec<PointEstimate>,
    /// y = F(S).
    pub y: Vec<f64>,
    /// e_y = y − y_d (angle components wrapped to (−π, π]).
    pub y_error: Vec<f64>,
    /// J_y = ∂y/∂S, m × 2K.
    pub jy: Matrix,
    /// h = H(S), its bounds and Jacobian (c₃).
    pub h: Vec<f64>,
    pub h_lo: Vec<f64>,
    pub h_hi: Vec<f64>,
    pub jh: Matrix,
    /// d(O, E); `None` when the silhouette is unknown.
    pub object_clearance: Option<ObjectClearance>,
    /// d(r, E) per arm.
    pub ee: Vec<EeClearance>,
    /// The object's silhouette as observed in this frame (the camera's contour), px; empty
    /// when unknown. Regulation plans σ_EE so that the object it carries keeps clear where
    /// it can. Absent in messages of earlier builds (read as empty).
    #[serde(default)]
    pub contour: Vec<Point>,
}

impl Message for PerceptionState {
    const SCHEMA: &'static str = "dom.PerceptionState";
    fn validate(&self) -> Result<(), Invalid> {
        for (i, p) in self.points.iter().enumerate() {
            check_point(&format!("points[{i}].at"), p.at)?;
        }
        for (i, p) in self.contour.iter().enumerate() {
            check_point(&format!("contour[{i}]"), *p)?;
        }
        check_all_finite("y", &self.y)?;
        check_all_finite("y_error", &self.y_error)?;
        if self.y.len() != self.y_error.len() {
            return Err(Invalid::new("y_error", "length differs from y"));
        }
        self.jy.check("jy")?;
        if self.jy.rows != self.y.len() || self.jy.cols != 2 * self.points.len() {
            return Err(Invalid::new("jy", "must be len(y) × 2·len(points)"));
        }
        check_all_finite("h", &self.h)?;
        check_all_finite("h_lo", &self.h_lo)?;
        check_all_finite("h_hi", &self.h_hi)?;
        if self.h_lo.len() != self.h.len() || self.h_hi.len() != self.h.len() {
            return Err(Invalid::new("h_lo", "bounds must have the length of h"));
        }
        self.jh.check("jh")?;
        if self.jh.rows != self.h.len()
            || (self.jh.rows > 0 && self.jh.cols != 2 * self.points.len())
        {
            return Err(Invalid::new("jh", "must be len(h) × 2·len(points)"));
        }
        if let Some(c) = &self.object_clearance {
            crate::wire::check_finite("object_clearance.distance_px", c.distance_px)?;
            check_point("object_clearance.on_object", c.on_object)?;
            check_point("object_clearance.on_obstacle", c.on_obstacle)?;
            if c.nearest_feedback >= self.points.len() {
                return Err(Invalid::new(
                    "object_clearance.nearest_feedback",
                    "not an index of points",
                ));
            }
        }
        for (i, e) in self.ee.iter().enumerate() {
            check_point(&format!("ee[{i}].at"), e.at)?;
            crate::wire::check_finite(&format!("ee[{i}].distance_px"), e.distance_px)?;
        }
        Ok(())
    }
}

/// What regulation is doing.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// Waiting for a start request or the first perception state.
    Idle,
    /// Small exploratory end-effector motions initialising the deformation Jacobian.
    Exploring,
    /// Requesting the target, the pivot plan and the path set.
    Planning,
    /// Path-set tracking (or the baseline controller) towards the targets.
    Tracking,
    /// Tracking a locally planned end-effector path σ_EE after a stuck event (§V-C).
    EePath,
    /// The pivot is within the preset radius: targets fixed at S_d (final fine phase).
    Fine,
    /// Held still (arm fault, e-stop, stale input, or a pause request).
    Paused,
    /// The task reached its targets within tolerance.
    Succeeded,
    /// The task cannot go on (planning failed, unrecoverable fault).
    Failed,
    /// The time limit passed.
    TimedOut,
    /// Stopped on request.
    Stopped,
}

impl Phase {
    /// Whether the task has ended.
    pub fn is_final(self) -> bool {
        matches!(
            self,
            Phase::Succeeded | Phase::Failed | Phase::TimedOut | Phase::Stopped
        )
    }
}

/// Regulation status, published at control rate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct RegulationStatus {
    pub phase: Phase,
    pub controller: crate::scenario::ControllerKind,
    /// Perception frame of the last control update.
    pub frame: u64,
    /// The activation vector a = [a₁, a₂, a₃] of eq. (7) (a₂ is always true).
    pub activation: [bool; 3],
    /// ‖e_y‖ with angle terms in degrees·(1 px/°) — a single progress figure.
    pub feature_error: f64,
    /// ‖s_p − s_d,p‖, px.
    pub pivot_error_px: f64,
    /// ‖e_S‖ of eq. (33), px.
    pub tracking_error_px: f64,
    /// τ_e,p: the pivot's progress along its path.
    pub tau_pivot: f64,
    /// Whether the pivot is inside a risky segment W (eq. 25).
    pub in_risky_segment: bool,
    /// Local path width μ at the pivot's path position, px (eq. 24).
    pub local_path_width_px: f64,
    pub stuck_events: u32,
    /// Seconds with c₁ relaxed so far.
    pub relaxed_s: f64,
    /// Why the phase is what it is, for people.
    pub message: String,
}

impl Message for RegulationStatus {
    const SCHEMA: &'static str = "dom.RegulationStatus";
    fn validate(&self) -> Result<(), Invalid> {
        check_all_finite(
            "errors",
            &[
                self.feature_error,
                self.pivot_error_px,
                self.tracking_error_px,
                self.tau_pivot,
                self.local_path_width_px,
                self.relaxed_s,
            ],
        )
    }
}

/// The plan regulation tracks: the path set with its pivot path's passage list, as the
/// planning services produced it (regulation never recomputes it). Also latched on
/// `regulation/plan` for the dashboard and the recorder.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct TaskPlan {
    /// Feedback ids, in scenario order; `s0`, `sd` follow it.
    pub ids: Vec<String>,
    /// S₀ the plan starts from, px.
    pub s0: Vec<Point>,
    /// S_d from target determination, px.
    pub sd: Vec<Point>,
    /// The smoothed, densified path set Σ_S (its `pivot` names s_p).
    pub path_set: crate::PathSet,
    /// Every valid passage of the scene.
    pub passages: Vec<crate::Passage>,
    /// P_σp(1) of the pivot's path *in `path_set`*, in order of its τ.
    pub crossings: Vec<crate::PassageCrossing>,
    /// ‖Σ_t ∩ P_σp(1, i)‖ (eq. 19) for each crossing, px: a crossing whose passage is not
    /// wider than its chord is a narrow passage (eq. 25).
    pub chords_px: Vec<f64>,
    /// The straight run the path set makes after each narrow passage (the planner's
    /// `passage_exit_run_px` it was built with), px: the object is still in the passage over
    /// that run, so c₁ stays relaxed over it (0: none).
    #[serde(default)]
    pub exit_run_px: f64,
    /// How the path set was built (§IV).
    pub method: PlanMethod,
    pub feasible: bool,
    pub strong_homotopic_like: bool,
}

impl TaskPlan {
    /// Index of the pivot in `ids`.
    pub fn pivot_index(&self) -> Option<usize> {
        self.ids.iter().position(|i| *i == self.path_set.pivot)
    }
}

impl Message for TaskPlan {
    const SCHEMA: &'static str = "dom.TaskPlan";
    fn validate(&self) -> Result<(), Invalid> {
        let k = self.ids.len();
        if self.s0.len() != k || self.sd.len() != k || self.path_set.len() != k {
            return Err(Invalid::new(
                "ids",
                "s0, sd and path_set must have one entry per id",
            ));
        }
        for (i, id) in self.ids.iter().enumerate() {
            if self.ids[..i].contains(id) {
                return Err(Invalid::new(format!("ids[{i}]"), "id listed twice"));
            }
            if self.path_set.get(id).is_none() {
                return Err(Invalid::new(
                    format!("ids[{i}]"),
                    format!("no path in path_set for {id:?}"),
                ));
            }
        }
        if self.pivot_index().is_none() {
            return Err(Invalid::new("path_set.pivot", "not one of ids"));
        }
        if self.chords_px.len() != self.crossings.len() {
            return Err(Invalid::new("chords_px", "one chord per crossing"));
        }
        check_all_finite("chords_px", &self.chords_px)?;
        for (i, p) in self.s0.iter().chain(&self.sd).enumerate() {
            check_point(&format!("s0/sd[{i}]"), *p)?;
        }
        for c in &self.crossings {
            if c.passage >= self.passages.len() {
                return Err(Invalid::new("crossings", "passage index out of range"));
            }
        }
        Ok(())
    }
}

/// How a σ_EE episode ended (§V-C).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum EePathEnd {
    /// Every end-effector reached the end of its σ_EE.
    Reached,
    /// The pivot reached σ_EE's target position on σ_p (the collision region is passed).
    PivotPassed,
    /// The time budget of σ_EE ran out.
    TimedOut,
    /// The end-effectors made no headway along σ_EE for a while (the object holds them:
    /// caught on an obstacle, or taut at the arms' pull limit); tracking resumes, and stuck
    /// detection may plan a new σ_EE from where they are.
    Stalled,
}

/// One arm's local end-effector path σ_EE, image px.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct ArmEePath {
    pub arm: ArmName,
    pub path: crate::Path,
}

/// σ_EE on the wire (§V-C): after a stuck event regulation plans one local, clearance-keeping
/// path per end-effector and tracks it with the object's constraints off. Latched on
/// `regulation/ee_path` whenever an episode starts (`paths` non-empty, `ended` empty) and
/// when it ends (`paths` empty, `ended` says how), for the dashboard, the recorder and the
/// run report.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct EePathPlan {
    /// Perception frame at which the episode started or ended.
    pub frame: u64,
    /// The stuck event the episode answers (1 for the first).
    pub stuck_event: u32,
    /// One path per grasping arm while σ_EE is tracked; empty once it ended.
    pub paths: Vec<ArmEePath>,
    /// How the episode ended; `None` while it runs.
    pub ended: Option<EePathEnd>,
}

impl Message for EePathPlan {
    const SCHEMA: &'static str = "dom.EePathPlan";
    fn validate(&self) -> Result<(), Invalid> {
        if self.paths.is_empty() == self.ended.is_none() {
            return Err(Invalid::new(
                "paths",
                "paths while σ_EE runs, or none and how it ended",
            ));
        }
        let mut seen = Vec::new();
        for (i, p) in self.paths.iter().enumerate() {
            if seen.contains(&p.arm) {
                return Err(Invalid::new("paths", "an arm appears twice"));
            }
            seen.push(p.arm);
            if p.path.points().len() < 2 {
                return Err(Invalid::new("paths", "a path needs at least two points"));
            }
            for (j, q) in p.path.points().iter().enumerate() {
                check_point(&format!("paths[{i}][{j}]"), *q)?;
            }
        }
        Ok(())
    }
}

// --- planning queryables ----------------------------------------------------------------

/// A scene on the wire: the image size and the obstacle polygons (the walls are implied).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct SceneSpec {
    pub width: f64,
    pub height: f64,
    pub obstacles: Vec<crate::scenario::ObstacleSpec>,
}

impl SceneSpec {
    /// The scene of a scenario.
    pub fn of(s: &crate::Scenario) -> SceneSpec {
        SceneSpec {
            width: s.workspace.width,
            height: s.workspace.height,
            obstacles: s.obstacles.clone(),
        }
    }
    /// The planning scene (obstacles and the four walls).
    pub fn scene(&self) -> crate::Scene {
        crate::Scene::new(
            self.width,
            self.height,
            self.obstacles
                .iter()
                .map(|o| crate::Obstacle {
                    name: o.name.clone(),
                    polygon: o.polygon.clone(),
                })
                .collect(),
        )
    }
    fn check(&self) -> Result<(), Invalid> {
        use crate::scene::{MAX_IMAGE_PX, MIN_IMAGE_PX};
        for (field, v) in [("scene.width", self.width), ("scene.height", self.height)] {
            if !(MIN_IMAGE_PX..=MAX_IMAGE_PX).contains(&v) {
                return Err(Invalid::new(
                    field,
                    format!("{v} is not an image size in [{MIN_IMAGE_PX}, {MAX_IMAGE_PX}] px"),
                ));
            }
        }
        Ok(())
    }
}

/// The scene of a run on the wire (`plant/scene`): published once by whoever starts the plant
/// (`dom run`, `dom serve plant`), so that viewers (dashboard, recorder, Foxglove) can draw the
/// obstacles. Polygons are checked finite and non-degenerate when they decode.
impl Message for SceneSpec {
    const SCHEMA: &'static str = "dom.SceneSpec";
    fn validate(&self) -> Result<(), Invalid> {
        self.check()
    }
}

/// A feedback point id and its position, px.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct NamedPoint {
    pub id: String,
    pub at: Point,
}

fn check_named(field: &str, pts: &[NamedPoint]) -> Result<(), Invalid> {
    for (i, p) in pts.iter().enumerate() {
        check_point(&format!("{field}[{i}].at"), p.at)?;
    }
    Ok(())
}

/// Regulation → target: determine S_d and the pivot (Algorithm 5, eq. 12).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct TargetRequest {
    pub scene: SceneSpec,
    /// S₀: the current feedback vector.
    pub s0: Vec<NamedPoint>,
    pub task: crate::scenario::TaskSpec,
    pub constraints: crate::scenario::Constraints,
}

impl Message for TargetRequest {
    const SCHEMA: &'static str = "dom.TargetRequest";
    fn validate(&self) -> Result<(), Invalid> {
        self.scene.check()?;
        check_named("s0", &self.s0)
    }
}

/// The target service's answer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct TargetReply {
    pub pivot: String,
    pub s_d: Vec<NamedPoint>,
    /// ‖F(S_d) − y_d‖ achieved.
    pub residual: f64,
    /// Largest constraint violation at S_d.
    pub max_violation: f64,
    pub iterations: usize,
    /// How the solve of eq. (12) ended.
    pub status: TargetStatus,
}

/// How the target's solve of eq. (12) ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum TargetStatus {
    /// A feasible stationary point: residual and violation within the tolerance.
    Converged,
    /// The iteration limit was reached; S_d is the last iterate.
    MaxIterations,
    /// S_d violates the constraints beyond the tolerance.
    Infeasible,
    /// The QP solver failed.
    SolverFailed,
}

/// How a path set was built (§IV).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum PlanMethod {
    /// Forward path transfer (Algorithm 3).
    Forward,
    /// Pivot repositioning and deformable transfer (Algorithm 4).
    General,
    /// A bare pivot problem: one path, no transfer.
    PivotOnly,
}

impl PlanMethod {
    /// The method's wire name.
    pub fn as_str(self) -> &'static str {
        match self {
            PlanMethod::Forward => "forward",
            PlanMethod::General => "general",
            PlanMethod::PivotOnly => "pivot_only",
        }
    }
}

impl std::fmt::Display for PlanMethod {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl Message for TargetReply {
    const SCHEMA: &'static str = "dom.TargetReply";
    fn validate(&self) -> Result<(), Invalid> {
        check_named("s_d", &self.s_d)?;
        check_all_finite("residual", &[self.residual, self.max_violation])
    }
}

/// Regulation → planner: plan the pivot path (Algorithms 1–2).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct PivotPlanRequest {
    pub scene: SceneSpec,
    pub start: Point,
    pub goal: Point,
    pub params: crate::scenario::PlannerParams,
    pub cost: crate::scenario::CostKind,
    /// Sampling clearance δ, px.
    pub clearance_px: f64,
    /// Points carried rigidly with the pivot (the grasping end-effectors), which the path
    /// must keep clear too; absent: the pivot alone.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub carried: Option<CarriedPoints>,
    /// The path's last stretch, as an offset from the goal, px: the path reaches
    /// `goal + approach` and goes from there straight to the goal (a head pushed into a port
    /// goes in along its axis). Absent: the path ends however the planner finds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub approach: Option<Point>,
}

/// Most points a pivot plan carries along (one per grasping arm, and then some).
pub const MAX_CARRIED_POINTS: usize = 8;

/// Points carried rigidly with the pivot: wherever the pivot path puts the pivot p, farther
/// than `free_near_goal_px` from the goal, every `p + offset` must keep `clearance_px` from
/// every obstacle and image wall.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct CarriedPoints {
    /// Offsets from the pivot, image px.
    pub offsets: Vec<Point>,
    /// px, ≥ 0.
    pub clearance_px: f64,
    /// Within this distance of the goal the carried points are not checked, px, ≥ 0 (the
    /// object takes its target shape there, not its start shape).
    #[serde(default)]
    pub free_near_goal_px: f64,
}

impl CarriedPoints {
    fn check(&self) -> Result<(), Invalid> {
        if self.offsets.len() > MAX_CARRIED_POINTS {
            return Err(Invalid::new(
                "carried.offsets",
                format!(
                    "{} offsets, more than {MAX_CARRIED_POINTS}",
                    self.offsets.len()
                ),
            ));
        }
        for (i, o) in self.offsets.iter().enumerate() {
            check_point(&format!("carried.offsets[{i}]"), *o)?;
        }
        for (field, v) in [
            ("carried.clearance_px", self.clearance_px),
            ("carried.free_near_goal_px", self.free_near_goal_px),
        ] {
            crate::wire::check_finite(field, v)?;
            if v < 0.0 {
                return Err(Invalid::new(field, "a distance ≥ 0 px"));
            }
        }
        Ok(())
    }
}

impl Message for PivotPlanRequest {
    const SCHEMA: &'static str = "dom.PivotPlanRequest";
    fn validate(&self) -> Result<(), Invalid> {
        self.scene.check()?;
        check_point("start", self.start)?;
        check_point("goal", self.goal)?;
        crate::wire::check_finite("clearance_px", self.clearance_px)?;
        if let Some(a) = self.approach {
            check_point("approach", a)?;
        }
        self.carried.as_ref().map_or(Ok(()), CarriedPoints::check)
    }
}

/// The planner's answer: the pivot path and its passage list.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct PivotPlanReply {
    pub path: crate::Path,
    pub cost: f64,
    pub length: f64,
    pub min_passage_width: Option<f64>,
    pub clearance_px: f64,
    /// Every valid passage of the scene.
    pub passages: Vec<crate::Passage>,
    /// P_σ(1), in order.
    pub crossings: Vec<crate::PassageCrossing>,
    pub iterations: usize,
    pub elapsed_ms: f64,
}

impl Message for PivotPlanReply {
    const SCHEMA: &'static str = "dom.PivotPlanReply";
}

/// Regulation → transfer: build the path set (§IV).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct PathSetRequest {
    pub scene: SceneSpec,
    pub passages: Vec<crate::Passage>,
    pub s0: Vec<NamedPoint>,
    pub sd: Vec<NamedPoint>,
    pub pivot: String,
    /// σ_p planned with the small δ.
    pub pivot_path: crate::Path,
    /// Its crossings.
    pub crossings: Vec<crate::PassageCrossing>,
    /// σ_p planned in the δ_p-interior, when the planner found one (assumption 1).
    pub pivot_path_delta_p: Option<crate::Path>,
    pub params: crate::scenario::PlannerParams,
}

impl Message for PathSetRequest {
    const SCHEMA: &'static str = "dom.PathSetRequest";
    fn validate(&self) -> Result<(), Invalid> {
        self.scene.check()?;
        check_named("s0", &self.s0)?;
        check_named("sd", &self.sd)?;
        if self.s0.len() != self.sd.len() {
            return Err(Invalid::new("sd", "one target per point of s0"));
        }
        Ok(())
    }
}

/// One arm in an [`ActuationReport`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct ArmActuation {
    pub arm: ArmName,
    /// The command sent this tick, m/s in the base frame (`None`: nothing sent, e.g. e-stop).
    pub sent_m_s: Option<[f64; 2]>,
    /// The speed or acceleration limit changed the velocity.
    pub limited: bool,
    /// The c₂ guard removed an approach component.
    pub guard_active: bool,
    /// The watchdog holds the arm.
    pub watchdog_tripped: bool,
    /// d(r, E) at the last reported end-effector position, px.
    pub ee_clearance_px: Option<f64>,
}

/// Actuation status, published at every tick: limits, guard, watchdog, faults.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct ActuationReport {
    pub arms: Vec<ArmActuation>,
    pub accepted: u64,
    pub rejected: u64,
    pub watchdog_trips: u64,
    pub hold: bool,
    /// An arm is faulted or in e-stop: regulation must pause.
    pub pause_requested: bool,
}

impl Message for ActuationReport {
    const SCHEMA: &'static str = "dom.ActuationReport";
}

/// What a client asks regulation to do.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ControlAction {
    /// Hold the arms (the task state is kept).
    Pause,
    /// Continue after a pause (also after an e-stop was released).
    Resume,
    /// End the task (`Stopped`).
    Stop,
    /// Plan again from the current feedback vector, then continue tracking.
    Replan,
    /// Only report the status.
    Status,
}

/// Request to regulation's control queryable.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct ControlRequest {
    pub action: ControlAction,
}

impl Message for ControlRequest {
    const SCHEMA: &'static str = "dom.ControlRequest";
}

/// Regulation's answer: its status after the request.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct ControlReply {
    pub status: RegulationStatus,
}

impl Message for ControlReply {
    const SCHEMA: &'static str = "dom.ControlReply";
}

/// The error body of a failed query (sent with `reply_err` by every queryable).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct RpcFailure {
    /// What kind of failure, for machines.
    pub kind: RpcFailureKind,
    /// What a person needs to know.
    pub message: String,
}

impl Message for RpcFailure {
    const SCHEMA: &'static str = "dom.RpcFailure";
}

/// The kind of a failed query.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum RpcFailureKind {
    /// The request did not decode or validate, or the service refused its content.
    BadRequest,
    /// The reply to a nested query did not make sense.
    BadReply,
    /// The planner found no path (in the free space it was asked to keep to).
    NoPath,
    /// The service ran but found no answer (an infeasible task).
    Infeasible,
    /// The service failed on its own side.
    Internal,
    /// A kind this build does not know (a newer peer).
    #[serde(other)]
    Unknown,
}

impl RpcFailureKind {
    /// The kind's wire name.
    pub fn as_str(self) -> &'static str {
        match self {
            RpcFailureKind::BadRequest => "bad_request",
            RpcFailureKind::BadReply => "bad_reply",
            RpcFailureKind::NoPath => "no_path",
            RpcFailureKind::Infeasible => "infeasible",
            RpcFailureKind::Internal => "internal",
            RpcFailureKind::Unknown => "unknown",
        }
    }
}

impl std::fmt::Display for RpcFailureKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}
