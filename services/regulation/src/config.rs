//! The regulator's configuration and its validation.

use crate::error::RegulationError;
use dom_proto::features::FeatureMap;
use dom_proto::scenario::{ArmName, Constraints, ControlParams, FeatureSpec, RunParams};
use dom_proto::Scene;
use nalgebra::DMatrix;

/// Everything a [`Regulator`](crate::Regulator) needs besides the plan and the inputs.
#[derive(Clone, Debug, PartialEq)]
pub struct RegulatorConfig {
    /// Gains and thresholds of §V, and which controller runs (path-set or baseline).
    pub control: ControlParams,
    /// c₁ / c₂ thresholds, px. (c₃ bounds arrive with every perception state.)
    pub constraints: Constraints,
    /// Time limit and success tolerances.
    pub run: RunParams,
    /// The grasping arms; their order is the column order of J_d and of ṙ.
    pub arms: Vec<ArmName>,
    /// The obstacles (and image walls), for σ_EE planning and the local path width μ.
    pub scene: Scene,
    /// Feedback ids in the order of S.
    pub ids: Vec<String>,
    /// The task's feature terms (y = F(S)); they tell which components of y are angles.
    pub features: Vec<FeatureSpec>,
    /// The prior J₀ of J_d (2K × 2A, see [`crate::jacobian::rigid_carry_prior`]) the
    /// exploration fit is regularised towards and Broyden leaks towards; `None`: none.
    pub jd_prior: Option<DMatrix<f64>>,
    /// Rest distance between the two arms' grasps, px, for the stretch guard
    /// ([`crate::constraints::stretch_guard`]); `None` with one arm.
    pub grasp_rest_px: Option<f64>,
}

fn positive(name: &str, v: f64) -> Result<(), RegulationError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(RegulationError::Config(format!(
            "{name} must be a finite number > 0, got {v}"
        )))
    }
}

fn non_negative(name: &str, v: f64) -> Result<(), RegulationError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(RegulationError::Config(format!(
            "{name} must be a finite number >= 0, got {v}"
        )))
    }
}

impl RegulatorConfig {
    /// Checks every gain and threshold and builds the feature map.
    ///
    /// Fails with [`RegulationError::Config`] for a gain or threshold out of range (non-finite,
    /// a rate or speed ≤ 0, ξ outside [0, 1], a Broyden rate outside (0, 1], no arms, an arm
    /// listed twice, an empty scene) and with [`RegulationError::Feature`] when the feature
    /// terms do not fit `ids`.
    pub fn validate(&self) -> Result<FeatureMap, RegulationError> {
        let c = &self.control;
        positive("control.rate_hz", c.rate_hz)?;
        positive("control.k_s", c.k_s)?;
        positive("control.k_f", c.k_f)?;
        non_negative("control.xi", c.xi)?;
        if c.xi > 1.0 {
            return Err(RegulationError::Config(format!(
                "control.xi must be in [0, 1], got {}",
                c.xi
            )));
        }
        non_negative("control.pivot_radius_px", c.pivot_radius_px)?;
        if c.stuck_repeats == 0 {
            return Err(RegulationError::Config(
                "control.stuck_repeats must be >= 1".into(),
            ));
        }
        non_negative("control.k_c1", c.k_c1)?;
        non_negative("control.k_c2", c.k_c2)?;
        non_negative("control.k_c3", c.k_c3)?;
        positive("control.broyden_rate", c.broyden_rate)?;
        if c.broyden_rate > 1.0 {
            return Err(RegulationError::Config(format!(
                "control.broyden_rate must be in (0, 1], got {}",
                c.broyden_rate
            )));
        }
        positive("control.explore_px", c.explore_px)?;
        positive("control.max_ee_speed_px_s", c.max_ee_speed_px_s)?;
        non_negative(
            "constraints.do_obstacle_px",
            self.constraints.do_obstacle_px,
        )?;
        non_negative(
            "constraints.ee_obstacle_px",
            self.constraints.ee_obstacle_px,
        )?;
        positive("run.duration_s", self.run.duration_s)?;
        positive("run.tolerance_px", self.run.tolerance_px)?;
        positive("run.tolerance_deg", self.run.tolerance_deg)?;
        positive("scene.width", self.scene.width)?;
        positive("scene.height", self.scene.height)?;
        if self.arms.is_empty() {
            return Err(RegulationError::Config(
                "at least one grasping arm is needed".into(),
            ));
        }
        for (i, a) in self.arms.iter().enumerate() {
            if self.arms[..i].contains(a) {
                return Err(RegulationError::Config(format!(
                    "arm {} listed twice",
                    a.as_str()
                )));
            }
        }
        Ok(FeatureMap::new(&self.ids, &self.features)?)
    }

    /// The nominal control period 1 / rate_hz, s.
    pub fn nominal_dt(&self) -> f64 {
        1.0 / self.control.rate_hz
    }
}
