//! Scenario sections read by the simulated plant and by actuation: the object's material,
//! the camera, and each arm's calibration (image → arm base frame) and limits.

use super::{non_negative, positive, ArmName, ObjectKind, Scenario, ScenarioError, Workspace};
use crate::geom::Point;
use serde::{Deserialize, Serialize};

/// Material parameters of the deformable object and the settings of its simulation.
///
/// The object is simulated with XPBD on particles of unit mass. A compliance α is the inverse
/// stiffness of one constraint in px per unit force (force = unit mass × px/s²): 0 is rigid,
/// larger is softer. The effective softness at the substep h is α / h². Compliances that are
/// absent take the default of the object's kind ([`MaterialSpec::compliances`]): a `sheet` is
/// stiff in stretch and soft under compression (it squeezes through a gap narrower than
/// itself), a `strip` (foam) resists compression and bends, a `cable` is a stiff chain that
/// bends.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct MaterialSpec {
    /// Simulation grid nodes along the length and across the width; absent means chosen from
    /// the size (about one node per 10 px, at least 2 × 2; one row for a cable).
    pub resolution: Option<[usize; 2]>,
    /// Compliance of edges under stretch (small: stiff in stretch), px per unit force.
    pub stretch_compliance: Option<f64>,
    /// Compliance of edges under compression (large: a sheet squeezes easily), px per unit
    /// force.
    pub compression_compliance: Option<f64>,
    /// Compliance of shear (diagonal) edges under stretch, px per unit force.
    pub shear_compliance: Option<f64>,
    /// Compliance of in-plane bending (turning angle between consecutive segments along the
    /// length), rad per unit force·px. Used by `strip` and `cable`; a sheet has no bending
    /// term.
    pub bend_compliance: Option<f64>,
    /// Compliance of triangle area under compression (the area term resists area loss
    /// softly; stretch is held by the edges), px² per unit force.
    pub area_compliance: Option<f64>,
    /// Smallest triangle area as a fraction of its rest area, in (0, 1): below it the area
    /// term is rigid, so triangles never collapse or invert.
    pub min_area_ratio: f64,
    /// Velocity damping: the fraction of a particle's velocity removed per second, in [0, 1).
    pub damping: f64,
    /// Coulomb friction coefficient against obstacles (≥ 0).
    pub friction: f64,
    /// Viscous table drag: the fraction of a free particle's velocity removed per second,
    /// in [0, 1).
    pub table_friction: f64,
    /// Coulomb friction coefficient of the object on the table (≥ 0): a free particle's
    /// speed drops by `table_mu · g` per second, g = 9.81 m/s² scaled by `px_per_m`.
    pub table_mu: f64,
    /// Largest stretch strain an arm can pull the object to, in (0, 1): the arm's force
    /// limit expressed on this material. When the material next to a grasp is stretched
    /// beyond it, the arm does not move further in the direction that stretches it (it
    /// stalls against the taut object). Absent: 0.02 for a sheet or cable, 0.08 for a
    /// (foam) strip, which stretches more at the same force.
    pub pull_limit_strain: Option<f64>,
    /// Simulation substep rate, Hz (≥ 500).
    pub substep_hz: f64,
    /// Constraint solver iterations per substep (1 … 50).
    pub iterations: usize,
}

impl Default for MaterialSpec {
    fn default() -> Self {
        MaterialSpec {
            resolution: None,
            stretch_compliance: None,
            compression_compliance: None,
            shear_compliance: None,
            bend_compliance: None,
            area_compliance: None,
            min_area_ratio: 0.2,
            damping: 0.5,
            friction: 0.3,
            table_friction: 0.9,
            table_mu: 0.3,
            pull_limit_strain: None,
            substep_hz: 1000.0,
            iterations: 1,
        }
    }
}

/// The compliances of a material once the kind's defaults are filled in (see
/// [`MaterialSpec`] for units).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Compliances {
    pub stretch: f64,
    pub compression: f64,
    pub shear: f64,
    pub bend: f64,
    pub area: f64,
}

impl Compliances {
    /// Defaults of an object kind.
    pub fn default_for(kind: ObjectKind) -> Compliances {
        match kind {
            ObjectKind::Sheet => Compliances {
                stretch: 1e-8,
                compression: 2e-3,
                shear: 1e-6,
                bend: 0.0,
                area: 2e-1,
            },
            ObjectKind::Strip => Compliances {
                stretch: 1e-6,
                compression: 1e-6,
                shear: 1e-6,
                bend: 2e-6,
                area: 1e-5,
            },
            ObjectKind::Cable => Compliances {
                stretch: 1e-8,
                compression: 1e-7,
                shear: 1e-7,
                bend: 5e-6,
                area: 1e-5,
            },
        }
    }
}

impl MaterialSpec {
    /// The compliances with the absent ones taken from the defaults of `kind`.
    pub fn compliances(&self, kind: ObjectKind) -> Compliances {
        let d = Compliances::default_for(kind);
        Compliances {
            stretch: self.stretch_compliance.unwrap_or(d.stretch),
            compression: self.compression_compliance.unwrap_or(d.compression),
            shear: self.shear_compliance.unwrap_or(d.shear),
            bend: self.bend_compliance.unwrap_or(d.bend),
            area: self.area_compliance.unwrap_or(d.area),
        }
    }
    /// The pull-limit strain, with the default of `kind` when absent.
    pub fn pull_limit(&self, kind: ObjectKind) -> f64 {
        self.pull_limit_strain.unwrap_or(match kind {
            ObjectKind::Strip => 0.08,
            ObjectKind::Sheet | ObjectKind::Cable => 0.02,
        })
    }
}

/// The top-down camera (what the tracker reports).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct CameraSpec {
    /// Frame rate, Hz.
    pub rate_hz: f64,
    /// Standard deviation of the tracking noise on each feedback point coordinate, px.
    pub noise_px: f64,
    /// Probability that a feedback point is not tracked in a frame.
    pub dropout: f64,
}

impl Default for CameraSpec {
    fn default() -> Self {
        CameraSpec {
            rate_hz: 30.0,
            noise_px: 0.3,
            dropout: 0.0,
        }
    }
}

/// One arm: where its base frame is in the image, and its limits.
///
/// The base frame is right-handed with z up, seen from the top camera: its x axis points along
/// the image direction `yaw_deg` (0 = image x), its y axis 90° counter-clockwise on the table,
/// which is *up* on the screen for yaw 0 (image y points down).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ArmSpec {
    pub name: ArmName,
    /// Image position of the base frame origin, px.
    pub base_px: Point,
    /// Direction of the base x axis in the image, degrees.
    #[serde(default)]
    pub yaw_deg: f64,
    /// Largest Cartesian end-effector speed, m/s.
    #[serde(default = "default_max_speed")]
    pub max_speed_m_s: f64,
    /// Largest Cartesian end-effector acceleration, m/s².
    #[serde(default = "default_max_accel")]
    pub max_accel_m_s2: f64,
    /// Reachable box in the base frame, `[[x_min, y_min], [x_max, y_max]]`, m. Absent: the
    /// part of the base frame the image covers.
    #[serde(default)]
    pub workspace_m: Option<[[f64; 2]; 2]>,
    /// A command stream silent for longer than this brings the arm to rest and faults it, ms.
    #[serde(default = "default_timeout")]
    pub command_timeout_ms: f64,
    /// A command older than this when it arrives (sim time − its stamp) is rejected as late,
    /// ms.
    #[serde(default = "default_max_age")]
    pub max_command_age_ms: f64,
    /// This many late commands in a row fault the arm (`TooManyLateCommands`).
    #[serde(default = "default_max_late")]
    pub max_late_commands: u32,
    /// Radius of the end-effector seen from the top, px: an obstacle closer than this to the
    /// end-effector's centre is a collision (0: the centre touching an obstacle).
    #[serde(default = "default_ee_radius")]
    pub ee_radius_px: f64,
    /// Radius of the gripper's jaws on the object, px: every simulation node within it of
    /// the grasp point is held rigidly (at least the nodes around the grasp point).
    #[serde(default = "default_gripper_radius")]
    pub gripper_radius_px: f64,
}

fn default_max_speed() -> f64 {
    0.1
}
fn default_max_accel() -> f64 {
    1.0
}
fn default_timeout() -> f64 {
    100.0
}
fn default_max_age() -> f64 {
    100.0
}
fn default_max_late() -> u32 {
    5
}
fn default_ee_radius() -> f64 {
    2.0
}
fn default_gripper_radius() -> f64 {
    6.0
}

impl ArmSpec {
    /// The arm of `name` with default calibration: bases at the bottom-left (left arm) and
    /// bottom-right (right arm) image corners, yaw 0, default limits.
    pub fn default_for(name: ArmName, ws: &Workspace) -> ArmSpec {
        let base_px = match name {
            ArmName::Left => Point::new(0.0, ws.height),
            ArmName::Right => Point::new(ws.width, ws.height),
        };
        ArmSpec {
            name,
            base_px,
            yaw_deg: 0.0,
            max_speed_m_s: default_max_speed(),
            max_accel_m_s2: default_max_accel(),
            workspace_m: None,
            command_timeout_ms: default_timeout(),
            max_command_age_ms: default_max_age(),
            max_late_commands: default_max_late(),
            ee_radius_px: default_ee_radius(),
            gripper_radius_px: default_gripper_radius(),
        }
    }
    /// Image directions (unit, px) of the base x and y axes.
    pub fn axes_px(&self) -> (Point, Point) {
        let (s, c) = self.yaw_deg.to_radians().sin_cos();
        (Point::new(c, s), Point::new(s, -c))
    }
    /// A displacement in the image (px) as a displacement in the base frame (m).
    pub fn image_vec_to_base(&self, v_px: Point, px_per_m: f64) -> [f64; 2] {
        let (ex, ey) = self.axes_px();
        [v_px.dot(ex) / px_per_m, v_px.dot(ey) / px_per_m]
    }
    /// A displacement in the base frame (m) as a displacement in the image (px).
    pub fn base_vec_to_image(&self, v_m: [f64; 2], px_per_m: f64) -> Point {
        let (ex, ey) = self.axes_px();
        (ex * v_m[0] + ey * v_m[1]) * px_per_m
    }
    /// An image point (px) in the base frame (m).
    pub fn image_to_base(&self, p_px: Point, px_per_m: f64) -> [f64; 2] {
        self.image_vec_to_base(p_px - self.base_px, px_per_m)
    }
    /// A base-frame point (m) in the image (px).
    pub fn base_to_image(&self, p_m: [f64; 2], px_per_m: f64) -> Point {
        self.base_px + self.base_vec_to_image(p_m, px_per_m)
    }
    /// The reachable box in the base frame, m.
    pub fn workspace_box_m(&self, ws: &Workspace) -> [[f64; 2]; 2] {
        if let Some(b) = self.workspace_m {
            return b;
        }
        let corners = [
            Point::new(0.0, 0.0),
            Point::new(ws.width, 0.0),
            Point::new(ws.width, ws.height),
            Point::new(0.0, ws.height),
        ];
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for c in corners {
            let b = self.image_to_base(c, ws.px_per_m);
            for k in 0..2 {
                lo[k] = lo[k].min(b[k]);
                hi[k] = hi[k].max(b[k]);
            }
        }
        [lo, hi]
    }
}

/// Slowest simulation substep rate accepted, Hz.
pub const MIN_SUBSTEP_HZ: f64 = 500.0;
/// Fastest simulation substep rate accepted, Hz (faster would make a substep shorter than
/// the plant's nanosecond clock resolves well, and a second of sim time very slow).
pub const MAX_SUBSTEP_HZ: f64 = 10_000.0;
/// Most mesh nodes (`resolution[0] × resolution[1]`) accepted.
pub const MAX_NODES: usize = 10_000;
/// Most solver iterations per substep accepted.
pub const MAX_ITERATIONS: usize = 50;

pub(super) fn validate(s: &Scenario) -> Result<(), ScenarioError> {
    let c = &s.camera;
    super::in_range(
        "camera.rate_hz",
        c.rate_hz,
        super::RATE_HZ_RANGE,
        "a rate in Hz",
    )?;
    non_negative("camera.noise_px", c.noise_px)?;
    if !(0.0..1.0).contains(&c.dropout) {
        return Err(ScenarioError::invalid(
            "camera.dropout",
            c.dropout,
            "a probability in [0, 1)",
        ));
    }
    let m = s.object.as_ref().map(|o| &o.material);
    if let Some(m) = m {
        if let Some(r) = m.resolution {
            if r[0] < 2 || r[1] < 1 {
                return Err(ScenarioError::invalid(
                    "object.material.resolution",
                    format!("[{}, {}]", r[0], r[1]),
                    "at least 2 nodes along the length and 1 across",
                ));
            }
            if r[0].saturating_mul(r[1]) > MAX_NODES {
                return Err(ScenarioError::invalid(
                    "object.material.resolution",
                    format!("[{}, {}]", r[0], r[1]),
                    &format!("at most {MAX_NODES} nodes in all"),
                ));
            }
        }
        for (k, v) in [
            ("stretch_compliance", m.stretch_compliance),
            ("compression_compliance", m.compression_compliance),
            ("shear_compliance", m.shear_compliance),
            ("bend_compliance", m.bend_compliance),
            ("area_compliance", m.area_compliance),
        ] {
            if let Some(v) = v {
                non_negative(&format!("object.material.{k}"), v)?;
            }
        }
        non_negative("object.material.friction", m.friction)?;
        non_negative("object.material.table_mu", m.table_mu)?;
        for (k, v) in [
            ("min_area_ratio", Some(m.min_area_ratio)),
            ("pull_limit_strain", m.pull_limit_strain),
        ] {
            let Some(v) = v else { continue };
            if !(v > 0.0 && v < 1.0) {
                return Err(ScenarioError::invalid(
                    format!("object.material.{k}"),
                    v,
                    "a fraction in (0, 1)",
                ));
            }
        }
        if !(MIN_SUBSTEP_HZ..=MAX_SUBSTEP_HZ).contains(&m.substep_hz) {
            return Err(ScenarioError::invalid(
                "object.material.substep_hz",
                m.substep_hz,
                &format!("a rate in [{MIN_SUBSTEP_HZ}, {MAX_SUBSTEP_HZ}] Hz"),
            ));
        }
        if !(1..=MAX_ITERATIONS).contains(&m.iterations) {
            return Err(ScenarioError::invalid(
                "object.material.iterations",
                m.iterations,
                "1 to 50 iterations per substep",
            ));
        }
        for (k, v) in [("damping", m.damping), ("table_friction", m.table_friction)] {
            if !(0.0..1.0).contains(&v) {
                return Err(ScenarioError::invalid(
                    format!("object.material.{k}"),
                    v,
                    "a fraction in [0, 1)",
                ));
            }
        }
    }
    let mut seen = Vec::new();
    for (i, a) in s.arms.iter().enumerate() {
        if seen.contains(&a.name) {
            return Err(ScenarioError::invalid(
                format!("arms[{i}].name"),
                format!("{:?}", a.name.as_str()),
                "each arm listed at most once",
            ));
        }
        seen.push(a.name);
        if !a.base_px.in_range() {
            return Err(ScenarioError::invalid(
                format!("arms[{i}].base_px"),
                super::fmt_point(a.base_px),
                &format!("a finite point within ±{} px", crate::geom::MAX_COORD_PX),
            ));
        }
        super::finite(&format!("arms[{i}].yaw_deg"), a.yaw_deg)?;
        positive(&format!("arms[{i}].max_speed_m_s"), a.max_speed_m_s)?;
        positive(&format!("arms[{i}].max_accel_m_s2"), a.max_accel_m_s2)?;
        positive(
            &format!("arms[{i}].command_timeout_ms"),
            a.command_timeout_ms,
        )?;
        positive(
            &format!("arms[{i}].max_command_age_ms"),
            a.max_command_age_ms,
        )?;
        if a.max_late_commands == 0 {
            return Err(ScenarioError::invalid(
                format!("arms[{i}].max_late_commands"),
                0,
                "at least 1",
            ));
        }
        non_negative(&format!("arms[{i}].ee_radius_px"), a.ee_radius_px)?;
        non_negative(&format!("arms[{i}].gripper_radius_px"), a.gripper_radius_px)?;
        if let Some(b) = a.workspace_m {
            if !(b[0][0] < b[1][0] && b[0][1] < b[1][1]) {
                return Err(ScenarioError::invalid(
                    format!("arms[{i}].workspace_m"),
                    format!("{b:?}"),
                    "[[x_min, y_min], [x_max, y_max]] with min < max",
                ));
            }
        }
    }
    Ok(())
}
