//! Wire messages of the pipeline (DESIGN.md): each is a [`Message`] with a schema name and a
//! `validate` that refuses non-finite numbers and inconsistent sizes.
//!
//! Units: image space in px (and px/s), arm base frames in m (and m/s).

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
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArmVelocity {
    pub arm: ArmName,
    pub vel_px_s: Point,
}

/// Regulation → actuation: the end-effector velocities for control step `seq`.
/// `hold` asks actuation to bring the arms to rest (pause, stuck handling, end of task).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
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
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArmCommand {
    pub arm: ArmName,
    pub vel_m_s: [f64; 2],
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
