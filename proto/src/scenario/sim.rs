//! Scenario sections read by the simulated plant and by actuation: the object's material,
//! the camera, and each arm's calibration (image → arm base frame) and limits.

use super::{non_negative, positive, ArmName, Scenario, ScenarioError, Workspace};
use crate::geom::Point;
use serde::{Deserialize, Serialize};

/// Material parameters of the deformable object (XPBD compliances are in px/N-like
/// simulation units: 0 is rigid, larger is softer).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MaterialSpec {
    /// Simulation grid nodes along the length and across the width; absent means chosen from
    /// the size (about one node per 10 px, at least 2 × 2; one row for a cable).
    pub resolution: Option<[usize; 2]>,
    /// Compliance of edges under stretch (small: stiff in stretch).
    pub stretch_compliance: f64,
    /// Compliance of edges under compression (large: a sheet squeezes easily).
    pub compression_compliance: f64,
    /// Compliance of shear (diagonal) edges.
    pub shear_compliance: f64,
    /// Compliance of bending.
    pub bend_compliance: f64,
    /// Compliance of triangle area preservation.
    pub area_compliance: f64,
    /// Velocity damping per second, in [0, 1).
    pub damping: f64,
    /// Coulomb friction coefficient against obstacles.
    pub friction: f64,
    /// Table friction: the fraction of a free particle's velocity removed per second.
    pub table_friction: f64,
}

impl Default for MaterialSpec {
    fn default() -> Self {
        MaterialSpec {
            resolution: None,
            stretch_compliance: 1e-7,
            compression_compliance: 1e-3,
            shear_compliance: 1e-4,
            bend_compliance: 1e-2,
            area_compliance: 1e-3,
            damping: 0.5,
            friction: 0.3,
            table_friction: 0.9,
        }
    }
}

/// The top-down camera (what the tracker reports).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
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
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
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

pub(super) fn validate(s: &Scenario) -> Result<(), ScenarioError> {
    let c = &s.camera;
    positive("camera.rate_hz", c.rate_hz)?;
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
        }
        for (k, v) in [
            ("stretch_compliance", m.stretch_compliance),
            ("compression_compliance", m.compression_compliance),
            ("shear_compliance", m.shear_compliance),
            ("bend_compliance", m.bend_compliance),
            ("area_compliance", m.area_compliance),
            ("friction", m.friction),
        ] {
            non_negative(&format!("object.material.{k}"), v)?;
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
        if !a.base_px.is_finite() {
            return Err(ScenarioError::invalid(
                format!("arms[{i}].base_px"),
                super::fmt_point(a.base_px),
                "a finite point",
            ));
        }
        super::finite(&format!("arms[{i}].yaw_deg"), a.yaw_deg)?;
        positive(&format!("arms[{i}].max_speed_m_s"), a.max_speed_m_s)?;
        positive(&format!("arms[{i}].max_accel_m_s2"), a.max_accel_m_s2)?;
        positive(
            &format!("arms[{i}].command_timeout_ms"),
            a.command_timeout_ms,
        )?;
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
