//! Scenario files (TOML): the scene, the object, the task and the parameters of one run.
//!
//! The field names are a contract that other tools and people write to (docs/design.md,
//! "Scenario files"): new sections may be added, existing names are never renamed. Unknown
//! keys are errors, and every error names the key, the value and what was expected:
//!
//! ```
//! use dom_proto::Scenario;
//! let err = Scenario::from_toml_str(
//!     "name = \"x\"\n[workspace]\nwidth = -640\nheight = 480\n",
//! ).unwrap_err();
//! assert_eq!(err.key(), Some("workspace.width"));
//! assert!(err.to_string().contains("-640"));
//! ```
//!
//! Required: `name`, `workspace.width`, `workspace.height`. Everything else has a default.
//! Numbers may be written as integers or floats. A closed-loop run needs `object` (with grasps
//! and feedback points) and `task` ([`Scenario::closed_loop`]); planning tools also accept a
//! bare pivot problem with top-level `start` and `goal` and no object
//! ([`Scenario::problem`]).

pub mod departure;
pub mod derive;
mod sim;

pub use departure::{Departure, Stage};
pub use sim::{ArmSpec, CameraSpec, MaterialSpec};

use crate::geom::{Point, Polygon};
use crate::scene::{Obstacle, Scene};
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;
use std::path::Path as FsPath;

/// Why a scenario file was refused.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("cannot read scenario file {path}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// The text is not TOML, or a value has the wrong type or an unknown key is present.
    #[error("scenario key `{key}`: {message}")]
    Parse { key: String, message: String },
    /// The value has the right type but is not acceptable.
    #[error("scenario key `{key}`: got {value}, expected {expected}")]
    Invalid {
        key: String,
        value: String,
        expected: String,
    },
}

impl ScenarioError {
    /// The dotted key the error is about (`workspace.width`, `obstacles[2].polygon`, …),
    /// when there is one.
    pub fn key(&self) -> Option<&str> {
        match self {
            ScenarioError::Io { .. } => None,
            ScenarioError::Parse { key, .. } | ScenarioError::Invalid { key, .. } => Some(key),
        }
    }
    fn invalid(key: impl Into<String>, value: impl std::fmt::Display, expected: &str) -> Self {
        ScenarioError::Invalid {
            key: key.into(),
            value: value.to_string(),
            expected: expected.to_string(),
        }
    }
}

/// A whole scenario file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    pub name: String,
    #[serde(default)]
    pub description: String,
    pub workspace: Workspace,
    #[serde(default)]
    pub obstacles: Vec<ObstacleSpec>,
    /// Start of a bare pivot problem (no object), px.
    #[serde(default)]
    pub start: Option<Point>,
    /// Goal of a bare pivot problem (no object), px.
    #[serde(default)]
    pub goal: Option<Point>,
    #[serde(default)]
    pub object: Option<ObjectSpec>,
    #[serde(default)]
    pub task: Option<TaskSpec>,
    #[serde(default)]
    pub constraints: Constraints,
    #[serde(default)]
    pub planner: PlannerParams,
    #[serde(default)]
    pub control: ControlParams,
    #[serde(default)]
    pub run: RunParams,
    #[serde(default)]
    pub camera: CameraSpec,
    /// Arm calibration and limits; arms not listed get [`ArmSpec::default_for`].
    #[serde(default)]
    pub arms: Vec<ArmSpec>,
}

/// The image (the configuration space of planning) and the pixel scale at the table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Workspace {
    /// Image width, px.
    pub width: f64,
    /// Image height, px.
    pub height: f64,
    /// Pixels per metre at the table plane (arm calibration scale).
    #[serde(default = "default_px_per_m")]
    pub px_per_m: f64,
}

fn default_px_per_m() -> f64 {
    1000.0
}

/// One obstacle polygon, px, any orientation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ObstacleSpec {
    pub name: String,
    pub polygon: Polygon,
}

/// What the deformable object is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ObjectKind {
    /// A cloth-like sheet (triangulated grid).
    Sheet,
    /// A narrow band with bending stiffness (foam strip, folded fabric strip).
    Strip,
    /// A thin chain with bending stiffness (a cable).
    Cable,
}

/// Which arm.
#[derive(
    Clone,
    Copy,
    Debug,
    PartialEq,
    Eq,
    PartialOrd,
    Ord,
    Hash,
    Serialize,
    Deserialize,
    schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum ArmName {
    Left,
    Right,
}

impl ArmName {
    pub const ALL: [ArmName; 2] = [ArmName::Left, ArmName::Right];
    pub fn as_str(self) -> &'static str {
        match self {
            ArmName::Left => "left",
            ArmName::Right => "right",
        }
    }
}

/// The deformable object at rest. Material points (`at`) are px in the object's rest frame:
/// (0, 0) is the top-left corner of the rest shape, which sits at `origin` in the image.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    pub kind: ObjectKind,
    /// Image position of the rest frame's origin, px.
    pub origin: Point,
    /// Rest size `[length along x, width along y]`, px. For a cable the second number is its
    /// thickness.
    pub size: [f64; 2],
    /// Rotation of the rest shape about `origin`, degrees (image frame).
    #[serde(default)]
    pub rotation_deg: f64,
    #[serde(default)]
    pub grasps: Vec<GraspSpec>,
    #[serde(default)]
    pub feedback: Vec<FeedbackSpec>,
    /// Material points pinned to the table (rest frame, px).
    #[serde(default)]
    pub anchors: Vec<Point>,
    #[serde(default)]
    pub material: MaterialSpec,
}

impl ObjectSpec {
    /// Image position of a rest-frame material point, px.
    pub fn rest_to_image(&self, at: Point) -> Point {
        self.origin + at.rotated(self.rotation_deg.to_radians())
    }
    /// The feedback point `id`, if declared.
    pub fn feedback_point(&self, id: &str) -> Option<&FeedbackSpec> {
        self.feedback.iter().find(|f| f.id == id)
    }
    /// d(s_i, C) of eq. (9) at rest for the material point `at`: its distance to the rest
    /// shape's boundary, px.
    pub fn rest_boundary_distance(&self, at: Point) -> f64 {
        let [w, h] = self.size;
        at.x.min(at.y).min(w - at.x).min(h - at.y).max(0.0)
    }
    /// The arms that grasp the object, sorted and without repeats.
    pub fn arms(&self) -> Vec<ArmName> {
        let mut arms: Vec<ArmName> = self.grasps.iter().map(|g| g.arm).collect();
        arms.sort();
        arms.dedup();
        arms
    }
    /// Initial image positions of the feedback points (S₀ at rest), in declaration order.
    pub fn rest_feedback(&self) -> Vec<(String, Point)> {
        self.feedback
            .iter()
            .map(|f| (f.id.clone(), self.rest_to_image(f.at)))
            .collect()
    }
}

/// An arm attached rigidly at a material point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GraspSpec {
    pub arm: ArmName,
    /// Rest-frame material point, px.
    pub at: Point,
}

/// A feedback point s_i (a tracked material point).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct FeedbackSpec {
    pub id: String,
    /// Rest-frame material point, px.
    pub at: Point,
}

/// The task: the target feature y_d, as a list of feature terms.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TaskSpec {
    pub features: Vec<FeatureSpec>,
    /// The pivot s_p; when absent, Algorithm 5 chooses it.
    #[serde(default)]
    pub pivot: Option<String>,
}

/// One term of the feature vector y = F(S) and its target.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum FeatureSpec {
    /// The image position of a feedback point (2 components). Point terms are *complete*.
    Point { point: String, target: Point },
    /// The angle at `vertex` between the sides to `a` and `b` (1 component, degrees in the
    /// file, radians in y), as in the bending-move task (§VI-D).
    Angle {
        vertex: String,
        a: String,
        b: String,
        target_deg: f64,
    },
    /// The distance between two feedback points, px (1 component).
    Distance { a: String, b: String, target: f64 },
    /// The centroid of some feedback points, px (2 components).
    Centroid { points: Vec<String>, target: Point },
}

impl FeatureSpec {
    /// Feedback point ids this term reads.
    pub fn points(&self) -> Vec<&str> {
        match self {
            FeatureSpec::Point { point, .. } => vec![point],
            FeatureSpec::Angle { vertex, a, b, .. } => vec![vertex, a, b],
            FeatureSpec::Distance { a, b, .. } => vec![a, b],
            FeatureSpec::Centroid { points, .. } => points.iter().map(String::as_str).collect(),
        }
    }
}

/// Constraint thresholds and the DO shape constraint c₃ terms.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Constraints {
    /// c₁ threshold: DO–obstacle distance below which the constraint acts, px.
    #[serde(default = "default_do_px")]
    pub do_obstacle_px: f64,
    /// c₂ threshold: end-effector–obstacle distance below which the constraint acts, px.
    #[serde(default = "default_ee_px")]
    pub ee_obstacle_px: f64,
    #[serde(default)]
    pub shape: Vec<ShapeConstraint>,
}

fn default_do_px() -> f64 {
    15.0
}
fn default_ee_px() -> f64 {
    10.0
}

impl Default for Constraints {
    fn default() -> Self {
        Constraints {
            do_obstacle_px: default_do_px(),
            ee_obstacle_px: default_ee_px(),
            shape: Vec::new(),
        }
    }
}

/// One c₃ term h ∈ [h̲, h̄].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ShapeConstraint {
    /// |‖s_a − s_b‖ / ‖s_a,0 − s_b,0‖ − 1| ≤ max_change (e.g. 0.02 for the 2 % side change).
    LengthRatio {
        a: String,
        b: String,
        max_change: f64,
    },
    /// The angle at `vertex` between the sides to `a` and `b` stays in [min_deg, max_deg].
    AngleRange {
        vertex: String,
        a: String,
        b: String,
        min_deg: f64,
        max_deg: f64,
    },
}

/// Which cost the pivot planner minimises.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum CostKind {
    /// Len(σ) / f_P(σ) of eq. (10)–(11).
    Composite,
    /// Path length only.
    Length,
    /// Path length, sampling in the δ-interior only (no passage encoding).
    Clearance,
}

impl std::str::FromStr for CostKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "composite" => Ok(CostKind::Composite),
            "length" => Ok(CostKind::Length),
            "clearance" => Ok(CostKind::Clearance),
            _ => Err(format!(
                "unknown cost `{s}`, expected composite, length or clearance"
            )),
        }
    }
}

/// How RRT* picks the Near() set for choose-parent and rewire (Karaman & Frazzoli 2011).
/// Both variants are asymptotically optimal.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum NearKind {
    /// k-nearest RRT*: the k(n) = ⌈2e · ln n⌉ nearest nodes (k_RRT = 2e > e(1 + 1/d) in 2-D),
    /// none farther than `near_radius_px`. About 50 neighbours at 10⁴ nodes.
    #[default]
    KNearest,
    /// Radius RRT*: every node within r(n) = γ (ln n / n)^{1/2}, capped by `near_radius_px`
    /// and never below `step_px`.
    Radius,
}

impl std::str::FromStr for NearKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "k_nearest" => Ok(NearKind::KNearest),
            "radius" => Ok(NearKind::Radius),
            _ => Err(format!(
                "unknown near variant `{s}`, expected k_nearest or radius"
            )),
        }
    }
}

/// Parameters of the pivot planner (Algorithms 1–2) and path-set generation (§IV).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerParams {
    pub seed: u64,
    pub cost: CostKind,
    /// RRT* iterations N.
    pub iterations: usize,
    /// Wall-clock budget for one pivot plan, ms (the plan stops at whichever budget ends first).
    pub time_budget_ms: f64,
    /// Steer step: the longest new edge, px.
    pub step_px: f64,
    /// Radius of Near(), px (the neighbourhood for choose-parent and rewire): the cap of the
    /// shrinking radius with `near = "radius"`, the farthest neighbour with `"k_nearest"`.
    pub near_radius_px: f64,
    /// How Near() is chosen: `"k_nearest"` (default) or `"radius"`, see [`NearKind`].
    pub near: NearKind,
    /// A node within this distance of the goal reaches the goal region, px.
    pub goal_radius_px: f64,
    /// Probability of sampling the goal itself.
    pub goal_bias: f64,
    /// Sampling clearance δ, px: samples lie in the δ-interior of X_free. When absent it is
    /// k_δ · d(s_p, C) for an object (§III-A), and 2 px for a bare pivot problem.
    pub clearance_px: Option<f64>,
    /// k_δ of §III-A (δ = k_δ · d(s_i, C)).
    pub k_delta: f64,
    /// f̲_P of eq. (11): passages narrower than this are rejected, px.
    /// When absent: for a task, the narrowest the object can be made
    /// ([`derive::min_passable_width_px`]); else [`derive::DEFAULT_MIN_PASSAGE_PX`]. Read it
    /// with [`PlannerParams::min_passage`].
    pub min_passage_px: Option<f64>,
    /// ε̲_P of eq. (11): the f_P given to a path through a too-narrow passage.
    pub eps_narrow: f64,
    /// ε̄_P of eq. (11): the f_P of a path through no passage, px. When absent, the image
    /// diagonal (a path through no passage is as good as one through the widest possible gap).
    pub eps_open_px: Option<f64>,
    /// δ̲ of eq. (20): clearance kept by the repositioned pivot inside a passage, px. When
    /// absent, derived for a task ([`derive`](mod@derive));
    /// [`PlannerParams::reposition_clearance`] reads it.
    pub reposition_clearance_px: Option<f64>,
    /// Straight run after a narrow passage, px (0: none, the paper's path set). Beyond the
    /// crossing of a passage narrower than the object's chord, σ_p* goes on straight along the
    /// passage's normal for this far (clipped by obstacles and by the goal) before it turns
    /// towards the goal, and the other points keep their compressed offsets over that run, so
    /// the part of the object trailing the feedback points is drawn straight through the
    /// passage rather than wrapped round its exit corner (see dom-transfer's `exit`). When
    /// absent, derived for a task from the object's trailing length ([`derive`](mod@derive));
    /// [`PlannerParams::exit_run`] reads it.
    pub passage_exit_run_px: Option<f64>,
    /// Spacing of the smoothed, densified paths handed to tracking, px.
    pub densify_px: f64,
    /// Planning departures from the paper switched off (the ablation; none by default).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub off: Vec<Departure>,
}

/// Whether a stage's `off` list is empty of departures of other stages.
fn check_stage(key: &str, off: &[Departure], stage: Stage) -> Result<(), ScenarioError> {
    match off.iter().find(|d| d.stage() != stage) {
        Some(d) => Err(ScenarioError::invalid(
            key,
            d,
            match stage {
                Stage::Planning => "a planning departure (the control ones go in control.off)",
                Stage::Control => "a control departure (the planning ones go in planner.off)",
            },
        )),
        None => Ok(()),
    }
}

/// δ of a bare pivot problem when `planner.clearance_px` is not set, px.
pub const BARE_PIVOT_CLEARANCE_PX: f64 = 2.0;

impl PlannerParams {
    /// Whether departure `d` is on (not in `off`).
    pub fn on(&self, d: Departure) -> bool {
        !self.off.contains(&d)
    }

    /// The sampling clearance δ of a pivot plan (§III-A): `clearance_px` when set; else
    /// k_δ · d(s_p, C) for a feedback point at distance `point_clearance` px from the
    /// object's boundary (Algorithm 1, line 1); else [`BARE_PIVOT_CLEARANCE_PX`].
    pub fn pivot_clearance(&self, point_clearance: Option<f64>) -> f64 {
        match (self.clearance_px, point_clearance) {
            (Some(c), _) => c,
            (None, Some(d)) => self.k_delta * d,
            (None, None) => BARE_PIVOT_CLEARANCE_PX,
        }
    }

    /// δ̲ of eq. (20), px: `reposition_clearance_px`, else
    /// [`derive::DEFAULT_REPOSITION_CLEARANCE_PX`].
    pub fn reposition_clearance(&self) -> f64 {
        self.reposition_clearance_px
            .unwrap_or(derive::DEFAULT_REPOSITION_CLEARANCE_PX)
    }

    /// f̲_P of eq. (11), px: `min_passage_px`, else [`derive::DEFAULT_MIN_PASSAGE_PX`].
    pub fn min_passage(&self) -> f64 {
        self.min_passage_px
            .unwrap_or(derive::DEFAULT_MIN_PASSAGE_PX)
    }

    /// The straight run after a narrow passage, px: `passage_exit_run_px`, else 0 (the
    /// paper's path set).
    pub fn exit_run(&self) -> f64 {
        if !self.on(Departure::ExitRuns) {
            return 0.0;
        }
        self.passage_exit_run_px.unwrap_or(0.0)
    }
}

impl Default for PlannerParams {
    fn default() -> Self {
        PlannerParams {
            seed: 1,
            cost: CostKind::Composite,
            iterations: 10_000,
            time_budget_ms: 2_000.0,
            step_px: 25.0,
            near_radius_px: 60.0,
            near: NearKind::KNearest,
            goal_radius_px: 5.0,
            goal_bias: 0.05,
            clearance_px: None,
            k_delta: 1.2,
            min_passage_px: None,
            eps_narrow: 1e-3,
            eps_open_px: None,
            reposition_clearance_px: None,
            passage_exit_run_px: None,
            densify_px: 2.0,
            off: Vec::new(),
        }
    }
}

/// Which controller runs the task.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ControllerKind {
    /// Path-set tracking with constraint regulation (§V).
    Pathset,
    /// The pure deformation controller of eq. (34) with its feature rows weighted by the
    /// success tolerances (dom-regulation's `baseline::feature_weights`), the law the
    /// path-set controller's fine phase also uses.
    Baseline,
    /// Eq. (34) exactly as the paper writes it: ṙ = −(J_y J_d)⁺ K_F e_y, unweighted.
    BaselinePaper,
}

impl std::str::FromStr for ControllerKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "pathset" => Ok(ControllerKind::Pathset),
            "baseline" => Ok(ControllerKind::Baseline),
            "baseline-paper" | "baseline_paper" => Ok(ControllerKind::BaselinePaper),
            _ => Err(format!(
                "unknown controller `{s}`, expected pathset, baseline or baseline-paper"
            )),
        }
    }
}

impl ControllerKind {
    pub fn as_str(self) -> &'static str {
        match self {
            ControllerKind::Pathset => "pathset",
            ControllerKind::Baseline => "baseline",
            ControllerKind::BaselinePaper => "baseline_paper",
        }
    }

    /// Whether this is a pure deformation controller (eq. 34): no plan, no path set.
    pub fn is_baseline(self) -> bool {
        matches!(
            self,
            ControllerKind::Baseline | ControllerKind::BaselinePaper
        )
    }
}

/// Parameters of regulation (§V).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct ControlParams {
    pub controller: ControllerKind,
    /// Control rate, Hz (the paper: 25 Hz).
    pub rate_hz: f64,
    /// K_S, the path-set tracking gain (scalar times identity), 1/s.
    pub k_s: f64,
    /// K_F, the baseline feature gain of eq. (34), 1/s.
    pub k_f: f64,
    /// ξ, the forward shift along the path (fraction of τ).
    pub xi: f64,
    /// Radius around s_d,p inside which tracking targets saturate at the path ends, px.
    pub pivot_radius_px: f64,
    /// Consecutive violations without progress that count as stuck.
    pub stuck_repeats: u32,
    /// k_c1 of eq. (30).
    pub k_c1: f64,
    /// Gain of c₂'s repulsion, 1/s: an end-effector inside c₂'s activation distance backs
    /// out at k_c2 px/s per px it is inside.
    pub k_c2: f64,
    /// Gain of the c₃ gradient step.
    pub k_c3: f64,
    /// Broyden update rate of the deformation Jacobian, in (0, 1].
    pub broyden_rate: f64,
    /// Size of each exploratory end-effector move that initialises J_d, px.
    pub explore_px: f64,
    /// Largest end-effector speed regulation asks for, px/s.
    pub max_ee_speed_px_s: f64,
    /// Control departures from the paper switched off (the ablation; none by default).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub off: Vec<Departure>,
}

impl ControlParams {
    /// Whether departure `d` is on (not in `off`).
    pub fn on(&self, d: Departure) -> bool {
        !self.off.contains(&d)
    }
}

impl Default for ControlParams {
    fn default() -> Self {
        ControlParams {
            controller: ControllerKind::Pathset,
            rate_hz: 25.0,
            k_s: 1.0,
            k_f: 1.0,
            xi: 0.05,
            pivot_radius_px: 20.0,
            stuck_repeats: 5,
            k_c1: 1.0,
            k_c2: 10.0,
            k_c3: 1.0,
            broyden_rate: 0.3,
            explore_px: 4.0,
            max_ee_speed_px_s: 60.0,
            off: Vec::new(),
        }
    }
}

/// Which clock drives the run (docs/design.md, "Time").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ClockKind {
    Lockstep,
    Realtime,
}

impl std::str::FromStr for ClockKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "lockstep" => Ok(ClockKind::Lockstep),
            "realtime" => Ok(ClockKind::Realtime),
            _ => Err(format!(
                "unknown clock `{s}`, expected lockstep or realtime"
            )),
        }
    }
}

/// Run-level settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct RunParams {
    pub clock: ClockKind,
    pub seed: u64,
    /// The run ends unsuccessfully after this much simulated time, s.
    pub duration_s: f64,
    /// Success tolerance for point and distance terms, px.
    pub tolerance_px: f64,
    /// Success tolerance for angle terms, degrees.
    pub tolerance_deg: f64,
}

impl Default for RunParams {
    fn default() -> Self {
        RunParams {
            clock: ClockKind::Lockstep,
            seed: 1,
            duration_s: 60.0,
            tolerance_px: 5.0,
            tolerance_deg: 5.0,
        }
    }
}

/// The planning problem a scenario describes.
#[derive(Clone, Debug, PartialEq)]
pub enum Problem<'a> {
    /// A bare pivot problem: plan one point from `start` to `goal`.
    Pivot { start: Point, goal: Point },
    /// A deformable object and a task.
    Object {
        object: &'a ObjectSpec,
        task: &'a TaskSpec,
    },
}

impl Scenario {
    /// Switches departure `d` off, in the parameters of its stage.
    pub fn switch_off(&mut self, d: Departure) {
        let off = match d.stage() {
            Stage::Planning => &mut self.planner.off,
            Stage::Control => &mut self.control.off,
        };
        if !off.contains(&d) {
            off.push(d);
        }
    }

    /// Reads and validates a scenario file.
    pub fn load(path: impl AsRef<FsPath>) -> Result<Scenario, ScenarioError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Scenario::from_toml_str(&text)
    }

    /// Parses and validates scenario text.
    pub fn from_toml_str(text: &str) -> Result<Scenario, ScenarioError> {
        let de = toml::Deserializer::parse(text).map_err(|e| ScenarioError::Parse {
            key: "(file)".into(),
            message: flatten_toml_message(&e.to_string()),
        })?;
        let scenario: Scenario = serde_path_to_error::deserialize(de).map_err(|e| {
            let key = e.path().to_string();
            let message = flatten_toml_message(&e.into_inner().to_string());
            ScenarioError::Parse {
                key: if key.is_empty() || key == "." {
                    "(top level)".into()
                } else {
                    key
                },
                message,
            }
        })?;
        scenario.validate()?;
        Ok(scenario)
    }

    /// Serialises back to TOML (used by scenario generators).
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("a scenario always serialises to TOML")
    }

    /// The planning problem, or an error naming what is missing.
    pub fn problem(&self) -> Result<Problem<'_>, ScenarioError> {
        match (&self.object, &self.task, self.start, self.goal) {
            (Some(object), Some(task), _, _) => Ok(Problem::Object { object, task }),
            (Some(_), None, _, _) => Err(ScenarioError::invalid(
                "task",
                "nothing",
                "a [task] section for a scenario with an [object]",
            )),
            (None, _, Some(start), Some(goal)) => Ok(Problem::Pivot { start, goal }),
            (None, _, _, _) => Err(ScenarioError::invalid(
                "object",
                "nothing",
                "an [object] section with a [task], or top-level `start` and `goal` points",
            )),
        }
    }

    /// The object and task of a closed-loop run, or an error naming what is missing.
    pub fn closed_loop(&self) -> Result<(&ObjectSpec, &TaskSpec), ScenarioError> {
        match self.problem()? {
            Problem::Object { object, task } => Ok((object, task)),
            Problem::Pivot { .. } => Err(ScenarioError::invalid(
                "object",
                "nothing (a bare pivot problem)",
                "an [object] with grasps and feedback points, for a closed-loop run",
            )),
        }
    }

    /// The planning scene: the obstacles and the four image-border walls.
    pub fn scene(&self) -> Scene {
        Scene::new(
            self.workspace.width,
            self.workspace.height,
            self.obstacles
                .iter()
                .map(|o| Obstacle {
                    name: o.name.clone(),
                    polygon: o.polygon.clone(),
                })
                .collect(),
        )
    }

    /// The arm spec of `arm`: the one in the file, else the default.
    pub fn arm(&self, arm: ArmName) -> ArmSpec {
        self.arms
            .iter()
            .find(|a| a.name == arm)
            .cloned()
            .unwrap_or_else(|| ArmSpec::default_for(arm, &self.workspace))
    }

    /// Checks every value that has the right type but may still be wrong.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        if self.name.trim().is_empty() {
            return Err(ScenarioError::invalid("name", "\"\"", "a non-empty name"));
        }
        let ws = &self.workspace;
        image_size("workspace.width", ws.width)?;
        image_size("workspace.height", ws.height)?;
        in_range(
            "workspace.px_per_m",
            ws.px_per_m,
            PX_PER_M_RANGE,
            "a scale in px/m",
        )?;
        let mut names = BTreeSet::new();
        for (i, o) in self.obstacles.iter().enumerate() {
            let key = format!("obstacles[{i}].name");
            if o.name.trim().is_empty() {
                return Err(ScenarioError::invalid(
                    key,
                    "\"\"",
                    "a non-empty obstacle name",
                ));
            }
            if o.name.starts_with("wall_") {
                return Err(ScenarioError::invalid(
                    key,
                    format!("{:?}", o.name),
                    "a name not starting with `wall_` (reserved for the image border)",
                ));
            }
            if !names.insert(o.name.as_str()) {
                return Err(ScenarioError::invalid(
                    key,
                    format!("{:?}", o.name),
                    "a name used by no other obstacle",
                ));
            }
        }
        match (self.start, self.goal) {
            (Some(_), None) => {
                return Err(ScenarioError::invalid(
                    "goal",
                    "nothing",
                    "a goal point, since `start` is given",
                ))
            }
            (None, Some(_)) => {
                return Err(ScenarioError::invalid(
                    "start",
                    "nothing",
                    "a start point, since `goal` is given",
                ))
            }
            (Some(s), Some(g)) => {
                if self.object.is_some() {
                    return Err(ScenarioError::invalid(
                        "start",
                        fmt_point(s),
                        "no `start`/`goal` in a scenario with an [object] (they come from the object and task)",
                    ));
                }
                self.in_image("start", s)?;
                self.in_image("goal", g)?;
                self.free_point("start", s)?;
                self.free_point("goal", g)?;
            }
            (None, None) => {}
        }
        if let Some(obj) = &self.object {
            self.validate_object(obj)?;
        }
        if let Some(task) = &self.task {
            let Some(obj) = &self.object else {
                return Err(ScenarioError::invalid(
                    "object",
                    "nothing",
                    "an [object] section, since a [task] is given",
                ));
            };
            validate_task(task, obj, &self.workspace)?;
        }
        let c = &self.constraints;
        non_negative("constraints.do_obstacle_px", c.do_obstacle_px)?;
        non_negative("constraints.ee_obstacle_px", c.ee_obstacle_px)?;
        for (i, s) in c.shape.iter().enumerate() {
            let key = format!("constraints.shape[{i}]");
            let ids: Vec<&str> = match s {
                ShapeConstraint::LengthRatio { a, b, max_change } => {
                    non_negative(&format!("{key}.max_change"), *max_change)?;
                    vec![a, b]
                }
                ShapeConstraint::AngleRange {
                    vertex,
                    a,
                    b,
                    min_deg,
                    max_deg,
                } => {
                    finite(&format!("{key}.min_deg"), *min_deg)?;
                    finite(&format!("{key}.max_deg"), *max_deg)?;
                    if min_deg > max_deg {
                        return Err(ScenarioError::invalid(
                            format!("{key}.max_deg"),
                            max_deg,
                            "max_deg ≥ min_deg",
                        ));
                    }
                    vec![vertex, a, b]
                }
            };
            self.known_points(&key, &ids)?;
        }
        self.validate_planner()?;
        self.validate_control()?;
        let r = &self.run;
        positive("run.duration_s", r.duration_s)?;
        in_range(
            "run.duration_s",
            r.duration_s,
            (f64::MIN_POSITIVE, MAX_DURATION_S),
            "a duration in s",
        )?;
        positive("run.tolerance_px", r.tolerance_px)?;
        positive("run.tolerance_deg", r.tolerance_deg)?;
        sim::validate(self)?;
        Ok(())
    }

    fn validate_object(&self, obj: &ObjectSpec) -> Result<(), ScenarioError> {
        point_finite("object.origin", obj.origin)?;
        let lim = crate::scene::MAX_IMAGE_PX;
        if obj.origin.x.abs() > lim || obj.origin.y.abs() > lim {
            return Err(ScenarioError::invalid(
                "object.origin",
                fmt_point(obj.origin),
                &format!("a point within ±{lim} px"),
            ));
        }
        positive("object.size[0]", obj.size[0])?;
        positive("object.size[1]", obj.size[1])?;
        for (k, v) in [
            ("object.size[0]", obj.size[0]),
            ("object.size[1]", obj.size[1]),
        ] {
            in_range(k, v, (f64::MIN_POSITIVE, lim), "a size in px")?;
        }
        finite("object.rotation_deg", obj.rotation_deg)?;
        let in_rest = |key: String, p: Point| -> Result<(), ScenarioError> {
            if p.is_finite() && p.x >= 0.0 && p.y >= 0.0 && p.x <= obj.size[0] && p.y <= obj.size[1]
            {
                Ok(())
            } else {
                Err(ScenarioError::invalid(
                    key,
                    fmt_point(p),
                    &format!(
                        "a material point inside the object's rest shape [0, {}] × [0, {}] px",
                        obj.size[0], obj.size[1]
                    ),
                ))
            }
        };
        if obj.grasps.is_empty() {
            return Err(ScenarioError::invalid(
                "object.grasps",
                "[]",
                "at least one [[object.grasps]] entry (left or right arm)",
            ));
        }
        let mut arms = BTreeSet::new();
        for (i, g) in obj.grasps.iter().enumerate() {
            in_rest(format!("object.grasps[{i}].at"), g.at)?;
            if !arms.insert(g.arm) {
                return Err(ScenarioError::invalid(
                    format!("object.grasps[{i}].arm"),
                    format!("{:?}", g.arm.as_str()),
                    "each arm to grasp at most once",
                ));
            }
        }
        if obj.feedback.is_empty() {
            return Err(ScenarioError::invalid(
                "object.feedback",
                "[]",
                "at least one [[object.feedback]] point",
            ));
        }
        let mut ids = BTreeSet::new();
        for (i, f) in obj.feedback.iter().enumerate() {
            if f.id.trim().is_empty() || !ids.insert(f.id.as_str()) {
                return Err(ScenarioError::invalid(
                    format!("object.feedback[{i}].id"),
                    format!("{:?}", f.id),
                    "a non-empty id used by no other feedback point",
                ));
            }
            in_rest(format!("object.feedback[{i}].at"), f.at)?;
        }
        for (i, a) in obj.anchors.iter().enumerate() {
            in_rest(format!("object.anchors[{i}]"), *a)?;
        }
        Ok(())
    }

    fn known_points(&self, key: &str, ids: &[&str]) -> Result<(), ScenarioError> {
        for id in ids {
            let known = self
                .object
                .as_ref()
                .is_some_and(|o| o.feedback_point(id).is_some());
            if !known {
                return Err(ScenarioError::invalid(
                    key.to_string(),
                    format!("{id:?}"),
                    "the id of a declared [[object.feedback]] point",
                ));
            }
        }
        Ok(())
    }

    fn validate_planner(&self) -> Result<(), ScenarioError> {
        let p = &self.planner;
        if p.iterations == 0 {
            return Err(ScenarioError::invalid(
                "planner.iterations",
                0,
                "at least 1 iteration",
            ));
        }
        positive("planner.time_budget_ms", p.time_budget_ms)?;
        positive("planner.step_px", p.step_px)?;
        positive("planner.near_radius_px", p.near_radius_px)?;
        positive("planner.goal_radius_px", p.goal_radius_px)?;
        if !(0.0..=1.0).contains(&p.goal_bias) {
            return Err(ScenarioError::invalid(
                "planner.goal_bias",
                p.goal_bias,
                "a probability in [0, 1]",
            ));
        }
        if let Some(c) = p.clearance_px {
            non_negative("planner.clearance_px", c)?;
        }
        positive("planner.k_delta", p.k_delta)?;
        if let Some(v) = p.min_passage_px {
            non_negative("planner.min_passage_px", v)?;
        }
        positive("planner.eps_narrow", p.eps_narrow)?;
        if let Some(e) = p.eps_open_px {
            positive("planner.eps_open_px", e)?;
        }
        if let Some(v) = p.reposition_clearance_px {
            non_negative("planner.reposition_clearance_px", v)?;
        }
        if let Some(v) = p.passage_exit_run_px {
            non_negative("planner.passage_exit_run_px", v)?;
        }
        positive("planner.densify_px", p.densify_px)?;
        check_stage("planner.off", &p.off, Stage::Planning)
    }

    fn validate_control(&self) -> Result<(), ScenarioError> {
        let c = &self.control;
        in_range("control.rate_hz", c.rate_hz, RATE_HZ_RANGE, "a rate in Hz")?;
        positive("control.k_s", c.k_s)?;
        positive("control.k_f", c.k_f)?;
        if !(c.xi > 0.0 && c.xi <= 1.0) {
            return Err(ScenarioError::invalid(
                "control.xi",
                c.xi,
                "a forward shift in (0, 1]",
            ));
        }
        positive("control.pivot_radius_px", c.pivot_radius_px)?;
        if c.stuck_repeats == 0 {
            return Err(ScenarioError::invalid(
                "control.stuck_repeats",
                0,
                "at least 1",
            ));
        }
        non_negative("control.k_c1", c.k_c1)?;
        non_negative("control.k_c2", c.k_c2)?;
        non_negative("control.k_c3", c.k_c3)?;
        if !(c.broyden_rate > 0.0 && c.broyden_rate <= 1.0) {
            return Err(ScenarioError::invalid(
                "control.broyden_rate",
                c.broyden_rate,
                "a rate in (0, 1]",
            ));
        }
        positive("control.explore_px", c.explore_px)?;
        positive("control.max_ee_speed_px_s", c.max_ee_speed_px_s)?;
        check_stage("control.off", &c.off, Stage::Control)
    }

    fn in_image(&self, key: &str, p: Point) -> Result<(), ScenarioError> {
        let ws = &self.workspace;
        if p.is_finite() && p.x >= 0.0 && p.y >= 0.0 && p.x <= ws.width && p.y <= ws.height {
            Ok(())
        } else {
            Err(ScenarioError::invalid(
                key,
                fmt_point(p),
                &format!(
                    "a point inside the image [0, {}] × [0, {}] px",
                    ws.width, ws.height
                ),
            ))
        }
    }

    fn free_point(&self, key: &str, p: Point) -> Result<(), ScenarioError> {
        if let Some(o) = self.obstacles.iter().find(|o| o.polygon.contains(p)) {
            return Err(ScenarioError::invalid(
                key,
                fmt_point(p),
                &format!("a point outside every obstacle (it is inside `{}`)", o.name),
            ));
        }
        Ok(())
    }
}

fn validate_task(task: &TaskSpec, obj: &ObjectSpec, ws: &Workspace) -> Result<(), ScenarioError> {
    if task.features.is_empty() {
        return Err(ScenarioError::invalid(
            "task.features",
            "[]",
            "at least one feature term",
        ));
    }
    let known = |key: String, id: &str| -> Result<(), ScenarioError> {
        if obj.feedback_point(id).is_some() {
            Ok(())
        } else {
            Err(ScenarioError::invalid(
                key,
                format!("{id:?}"),
                "the id of a declared [[object.feedback]] point",
            ))
        }
    };
    let mut complete = BTreeSet::new();
    for (i, f) in task.features.iter().enumerate() {
        let key = format!("task.features[{i}]");
        for id in f.points() {
            known(key.clone(), id)?;
        }
        match f {
            FeatureSpec::Point { point, target } => {
                let p = *target;
                if !(p.is_finite()
                    && p.x >= 0.0
                    && p.y >= 0.0
                    && p.x <= ws.width
                    && p.y <= ws.height)
                {
                    return Err(ScenarioError::invalid(
                        format!("{key}.target"),
                        fmt_point(p),
                        &format!(
                            "a point inside the image [0, {}] × [0, {}] px",
                            ws.width, ws.height
                        ),
                    ));
                }
                if !complete.insert(point.as_str()) {
                    return Err(ScenarioError::invalid(
                        format!("{key}.point"),
                        format!("{point:?}"),
                        "at most one point target per feedback point",
                    ));
                }
            }
            FeatureSpec::Angle {
                vertex,
                a,
                b,
                target_deg,
            } => {
                if !(target_deg.is_finite() && *target_deg > 0.0 && *target_deg < 180.0) {
                    return Err(ScenarioError::invalid(
                        format!("{key}.target_deg"),
                        target_deg,
                        "an angle in (0, 180) degrees",
                    ));
                }
                if vertex == a || vertex == b || a == b {
                    return Err(ScenarioError::invalid(
                        format!("{key}.vertex"),
                        format!("{vertex:?}"),
                        "three distinct feedback points (vertex, a, b)",
                    ));
                }
            }
            FeatureSpec::Distance { a, b, target } => {
                positive(&format!("{key}.target"), *target)?;
                if a == b {
                    return Err(ScenarioError::invalid(
                        format!("{key}.b"),
                        format!("{b:?}"),
                        "a point other than `a`",
                    ));
                }
            }
            FeatureSpec::Centroid { points, target } => {
                point_finite(&format!("{key}.target"), *target)?;
                if points.is_empty() {
                    return Err(ScenarioError::invalid(
                        format!("{key}.points"),
                        "[]",
                        "at least one feedback point",
                    ));
                }
            }
        }
    }
    if complete.is_empty() {
        return Err(ScenarioError::invalid(
            "task.features",
            "no point term",
            "a complete feature: at least one `point` term that fixes a feedback point's target",
        ));
    }
    if let Some(p) = &task.pivot {
        if !complete.contains(p.as_str()) {
            return Err(ScenarioError::invalid(
                "task.pivot",
                format!("{p:?}"),
                "a feedback point with a `point` target (the pivot must be complete)",
            ));
        }
    }
    Ok(())
}

/// toml's messages span several lines (with a source excerpt); keep them on one line.
fn flatten_toml_message(m: &str) -> String {
    m.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && *l != "|")
        .collect::<Vec<_>>()
        .join(" ")
}

pub(crate) fn fmt_point(p: Point) -> String {
    format!("[{}, {}]", p.x, p.y)
}

pub(crate) fn finite(key: &str, v: f64) -> Result<(), ScenarioError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(ScenarioError::invalid(key, v, "a finite number"))
    }
}

pub(crate) fn positive(key: &str, v: f64) -> Result<(), ScenarioError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ScenarioError::invalid(key, v, "a positive number"))
    }
}

/// Accepted `workspace.px_per_m`, px/m.
pub const PX_PER_M_RANGE: (f64, f64) = (1.0, 1e6);
/// Accepted `control.rate_hz` and `camera.rate_hz`, Hz.
pub const RATE_HZ_RANGE: (f64, f64) = (0.1, 1000.0);
/// Longest `run.duration_s` accepted, s (about eleven days).
pub const MAX_DURATION_S: f64 = 1e6;

/// `v` in `[lo, hi]`, else an error that shows the range.
pub(crate) fn in_range(
    key: &str,
    v: f64,
    (lo, hi): (f64, f64),
    what: &str,
) -> Result<(), ScenarioError> {
    if (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(ScenarioError::invalid(
            key,
            v,
            &format!("{what} in [{lo}, {hi}]"),
        ))
    }
}

/// A width or height of the image: [`crate::scene::MIN_IMAGE_PX`] to
/// [`crate::scene::MAX_IMAGE_PX`] px.
pub(crate) fn image_size(key: &str, v: f64) -> Result<(), ScenarioError> {
    use crate::scene::{MAX_IMAGE_PX, MIN_IMAGE_PX};
    if (MIN_IMAGE_PX..=MAX_IMAGE_PX).contains(&v) {
        Ok(())
    } else if v.is_finite() && v > 0.0 {
        Err(ScenarioError::invalid(
            key,
            v,
            &format!("an image size in [{MIN_IMAGE_PX}, {MAX_IMAGE_PX}] px"),
        ))
    } else {
        Err(ScenarioError::invalid(key, v, "a positive number"))
    }
}

pub(crate) fn non_negative(key: &str, v: f64) -> Result<(), ScenarioError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(ScenarioError::invalid(key, v, "a number ≥ 0"))
    }
}

pub(crate) fn point_finite(key: &str, p: Point) -> Result<(), ScenarioError> {
    if p.is_finite() {
        Ok(())
    } else {
        Err(ScenarioError::invalid(key, fmt_point(p), "a finite point"))
    }
}

#[cfg(test)]
mod tests;
