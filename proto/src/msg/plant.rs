//! Messages of the plant (the simulated arms and camera, or a real rig's drivers): camera
//! observations, arm states, arm-level types, and the simulation's ground truth.

use crate::geom::Point;
use crate::scenario::ArmName;
use crate::wire::{check_all_finite, check_finite, check_point, Invalid, Message};
use serde::{Deserialize, Serialize};

/// A feedback point as the tracker reports it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct TrackedPoint {
    pub id: String,
    /// Image position, px; `None` when the tracker lost the point in this frame.
    pub px: Option<Point>,
}

/// An end-effector's image position.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct EePixel {
    pub arm: ArmName,
    /// px.
    pub px: Point,
}

/// One camera frame: what the controllers see.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Observation {
    /// Frame number, from 0.
    pub seq: u64,
    /// Sim time of the exposure, ns.
    pub stamp_ns: u64,
    /// Feedback points in the scenario's declaration order.
    pub feedback: Vec<TrackedPoint>,
    /// The object's silhouette as polygon vertices, px.
    pub contour: Vec<Point>,
    /// End-effectors, left first.
    pub ee: Vec<EePixel>,
}

impl Message for Observation {
    const SCHEMA: &'static str = "dom.Observation";
    fn validate(&self) -> Result<(), Invalid> {
        for (i, f) in self.feedback.iter().enumerate() {
            if let Some(p) = f.px {
                check_point(&format!("feedback[{i}].px"), p)?;
            }
        }
        for (i, p) in self.contour.iter().enumerate() {
            check_point(&format!("contour[{i}]"), *p)?;
        }
        for (i, e) in self.ee.iter().enumerate() {
            check_point(&format!("ee[{i}].px"), e.px)?;
        }
        Ok(())
    }
}

/// Why an arm faulted.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum FaultCode {
    ObstacleCollision,
    WorkspaceLimit,
    CommandTimeout,
    TooManyLateCommands,
}

/// The mode of an arm's state machine (like the Flexiv RDK's).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ArmMode {
    /// Not enabled: the arm holds still and rejects commands.
    Idle,
    /// Following velocity commands.
    Operational,
    /// Stopped after a fault, until the fault is cleared.
    Fault(FaultCode),
}

/// Why an arm refused a command. A refused command never moves anything.
#[derive(
    Clone, Copy, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema, thiserror::Error,
)]
#[serde(rename_all = "snake_case")]
pub enum RejectReason {
    #[error("e-stop engaged")]
    EStop,
    #[error("arm not operational (mode {0:?})")]
    NotOperational(ArmMode),
    #[error("velocity is not finite")]
    NotFinite,
    #[error("speed {speed_m_s} m/s beyond the sanity bound {bound_m_s} m/s")]
    TooLarge { speed_m_s: f64, bound_m_s: f64 },
    #[error("seq {seq} is not after the last accepted seq {last}")]
    Stale { seq: u64, last: u64 },
    #[error("command is {age_ms} ms old (at most {max_ms} ms)")]
    Late { age_ms: f64, max_ms: f64 },
}

/// Refused commands, by reason.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema,
)]
pub struct RejectCounters {
    pub estop: u64,
    pub not_operational: u64,
    pub not_finite: u64,
    pub too_large: u64,
    pub stale: u64,
    pub late: u64,
}

impl RejectCounters {
    /// All refusals.
    pub fn total(&self) -> u64 {
        self.estop
            + self.not_operational
            + self.not_finite
            + self.too_large
            + self.stale
            + self.late
    }
}

/// What an arm reports (telemetry, published at the camera rate).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct ArmState {
    pub arm: ArmName,
    pub mode: ArmMode,
    /// Whether the e-stop is engaged.
    pub estop: bool,
    /// End-effector position in the image, px.
    pub ee_px: Point,
    /// End-effector position in the base frame, m.
    pub ee_base_m: [f64; 2],
    /// Actual end-effector velocity in the base frame, m/s.
    pub velocity_m_s: [f64; 2],
    /// The velocity being followed (last accepted command, speed-limited), m/s.
    pub commanded_m_s: [f64; 2],
    /// Whether the arm is stalled against the taut object (its pull limit).
    pub pull_limited: bool,
    /// Last accepted command's seq.
    pub last_seq: Option<u64>,
    /// Accepted commands.
    pub accepted: u64,
    pub rejects: RejectCounters,
    pub last_reject: Option<RejectReason>,
}

impl Message for ArmState {
    const SCHEMA: &'static str = "dom.ArmState";
    fn validate(&self) -> Result<(), Invalid> {
        check_point("ee_px", self.ee_px)?;
        check_all_finite("ee_base_m", &self.ee_base_m)?;
        check_all_finite("velocity_m_s", &self.velocity_m_s)?;
        check_all_finite("commanded_m_s", &self.commanded_m_s)
    }
}

/// A feedback point's exact position (ground truth).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct TruthPoint {
    pub id: String,
    /// px.
    pub px: Point,
}

/// An end-effector's exact position (ground truth).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct ArmPoint {
    pub arm: ArmName,
    /// px.
    pub px: Point,
}

/// Distance from an end-effector to the nearest obstacle or wall (ground truth).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct EeObstacle {
    pub arm: ArmName,
    /// px.
    pub px: f64,
    /// Name of the nearest obstacle (or wall).
    pub obstacle: String,
}

/// The angle at `vertex` between the sides to `a` and `b` (ground truth).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct BendAngle {
    pub vertex: String,
    pub a: String,
    pub b: String,
    /// Degrees in [0, 180] (180 = straight).
    pub deg: f64,
}

/// A fault as it happened.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct FaultEvent {
    /// Sim time, ns.
    pub t_ns: u64,
    pub arm: ArmName,
    pub code: FaultCode,
}

/// Ground truth of the simulation at one instant, for evaluation only: no controller may read
/// it (it travels on `plant/truth`, which no control service subscribes to).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Truth {
    /// Sim time, ns.
    pub stamp_ns: u64,
    /// Feedback points, exact, in declaration order.
    pub feedback: Vec<TruthPoint>,
    /// End-effectors, exact, left first.
    pub ee: Vec<ArmPoint>,
    /// Every particle of the mesh, px.
    pub particles: Vec<Point>,
    /// Per element (triangle, or chain segment) the largest stretch ratio of its edges.
    pub element_stretch: Vec<f64>,
    /// Largest stretch strain (max element_stretch − 1).
    pub max_strain: f64,
    /// Whether the object touches an obstacle or wall (within the contact tolerance).
    pub in_contact: bool,
    /// Smallest distance from the object to an obstacle or wall, px.
    pub do_obstacle_px: f64,
    /// The obstacle or wall it is measured to.
    pub do_nearest_obstacle: String,
    /// Deepest particle penetration into an obstacle or wall, px (0 when none).
    pub max_penetration_px: f64,
    /// Deepest point of a boundary edge inside an obstacle or wall, px (0 when none).
    pub max_edge_penetration_px: f64,
    /// End-effector clearances, left first.
    pub ee_obstacle: Vec<EeObstacle>,
    /// Angles at interior feedback points and at each angle feature of the task.
    pub bend_deg: Vec<BendAngle>,
}

impl Message for Truth {
    const SCHEMA: &'static str = "dom.Truth";
    fn validate(&self) -> Result<(), Invalid> {
        check_finite("max_strain", self.max_strain)?;
        check_finite("do_obstacle_px", self.do_obstacle_px)?;
        for (i, p) in self.feedback.iter().enumerate() {
            check_point(&format!("feedback[{i}].px"), p.px)?;
        }
        Ok(())
    }
}

/// Request to the plant's e-stop queryable.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct EstopRequest {
    /// true: engage (both arms stop at once); false: release (arms stay Idle until enabled).
    pub engage: bool,
}

impl Message for EstopRequest {
    const SCHEMA: &'static str = "dom.EstopRequest";
}

/// Request to the plant's clear-fault queryable: clears the arm's fault and enables it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct ClearFaultRequest {
    pub arm: ArmName,
}

impl Message for ClearFaultRequest {
    const SCHEMA: &'static str = "dom.ClearFaultRequest";
}

/// The plant's answer to an e-stop or clear-fault request: the arm states after it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct PlantReply {
    pub arms: Vec<ArmState>,
}

impl Message for PlantReply {
    const SCHEMA: &'static str = "dom.PlantReply";
}

/// Largest side of a [`CameraImage`], px: anything larger is refused as corrupt.
pub const MAX_IMAGE_SIDE_PX: u32 = 8192;

/// The pixel layout of a [`CameraImage`] (Foxglove `RawImage` encoding names).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ImageEncoding {
    /// 8-bit red, green, blue per pixel, rows top to bottom.
    Rgb8,
}

impl ImageEncoding {
    /// Bytes per pixel.
    pub fn bytes_per_pixel(self) -> u32 {
        match self {
            ImageEncoding::Rgb8 => 3,
        }
    }
}

/// One frame of the top-down camera (`plant/camera`), with the fields of Foxglove's
/// `foxglove.RawImage`: what the simulated plant renders and what a real camera's driver (or
/// `dom serve camera --frames DIR`) publishes. Pixel (i, j) covers image space
/// [i, i+1) × [j, j+1) px, so its centre is (i + ½, j + ½) (docs/design.md, "Units and
/// frames").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct CameraImage {
    /// Frame number, from 0 (the plant's: the same as its [`Observation::seq`]).
    pub seq: u64,
    /// Time of the exposure, ns (plant time, as [`Observation::stamp_ns`]).
    pub stamp_ns: u64,
    /// The camera's frame (`camera`).
    pub frame_id: String,
    /// px.
    pub width: u32,
    /// px.
    pub height: u32,
    pub encoding: ImageEncoding,
    /// Bytes per row (at least `width` × bytes per pixel).
    pub step: u32,
    /// The pixels, `step` × `height` bytes; base64 in the JSON envelope.
    #[serde(with = "super::base64::serde_bytes")]
    #[schemars(with = "String")]
    pub data: Vec<u8>,
}

impl CameraImage {
    /// The RGB of pixel (x, y); `None` outside the image or for a short buffer.
    pub fn rgb(&self, x: u32, y: u32) -> Option<[u8; 3]> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let i = y as usize * self.step as usize + x as usize * 3;
        self.data.get(i..i + 3).map(|p| [p[0], p[1], p[2]])
    }
}

impl Message for CameraImage {
    const SCHEMA: &'static str = "dom.CameraImage";
    fn validate(&self) -> Result<(), Invalid> {
        for (field, side) in [("width", self.width), ("height", self.height)] {
            if side == 0 || side > MAX_IMAGE_SIDE_PX {
                return Err(Invalid::new(
                    field,
                    format!("{side} px is not in 1..={MAX_IMAGE_SIDE_PX}"),
                ));
            }
        }
        let row = u64::from(self.width) * u64::from(self.encoding.bytes_per_pixel());
        if u64::from(self.step) < row {
            return Err(Invalid::new(
                "step",
                format!("{} bytes is less than a row ({row} bytes)", self.step),
            ));
        }
        let need = u64::from(self.step) * u64::from(self.height);
        if self.data.len() as u64 != need {
            return Err(Invalid::new(
                "data",
                format!("{} bytes, expected step × height = {need}", self.data.len()),
            ));
        }
        Ok(())
    }
}
