//! dom-regulation: the path-set tracking controller of §V as a pure state machine.
//!
//! [`Regulator`] consumes one [`PerceptionState`](dom_proto::msg::PerceptionState) per control
//! step and answers with an image-space [`VelocityCommand`](dom_proto::msg::VelocityCommand)
//! per grasping arm, a [`RegulationStatus`](dom_proto::msg::RegulationStatus) and the
//! [`Event`]s of the step. No I/O, no clock of its own: time is the `t_s` handed to
//! [`Regulator::step`]. A service wraps it.
//!
//! Lifecycle: `Idle → Exploring → (Planning) → Tracking ↔ EePath → Fine → Succeeded`, with
//! `TimedOut` at `run.duration_s`, `Paused` on request and `Stopped` on request.
//!
//! Modules, by concern:
//! - [`jacobian`]: the deformation Jacobian J_d (exploration least squares, Broyden updates,
//!   damped pseudo-inverse);
//! - [`tracking`]: the pivot-coordinated path-set tracking error (eq. 28, 33) and the fine phase;
//! - [`risk`]: risky segments W (eq. 25), the a₁ rule (eq. 26) and the local path width μ
//!   (eq. 24);
//! - [`constraints`]: constraint velocities (Table I, eq. 30) and their prioritised
//!   nullspace combination (eq. 31);
//! - [`cone`]: the exact projection onto the guards' cone that the nullspace projectors are;
//! - [`stuck`]: stuck detection (§V-C, §VI-C);
//! - [`ee_path`]: local end-effector path planning and tracking σ_EE (§V-C);
//! - [`baseline`]: the pure deformation controller of eq. (34);
//! - [`controller`]: the lifecycle gluing them ([`Regulator`]).
//!
//! End-effector velocity vectors ṙ stack the arms in the order of
//! [`RegulatorConfig::arms`]: arm `a` occupies entries `2a` (x) and `2a + 1` (y), which are
//! also the columns of J_d. Feedback point `i` occupies rows `2i`, `2i + 1` of J_d.

pub mod baseline;
pub mod cone;
pub mod config;
pub mod constraints;
pub mod controller;
pub mod ee_path;
pub mod error;
pub mod jacobian;
pub mod risk;
#[cfg(feature = "service")]
pub mod service;
pub mod stuck;
pub mod tracking;

pub use config::RegulatorConfig;
pub use controller::{EePathEnd, Event, Regulator, StepOutput};
pub use error::RegulationError;
