//! # dom-sim — the simulated dual-arm plant
//!
//! Stands in for the hardware in every test, demo and benchmark: a deformable object on a
//! table seen by a top-down camera, held by one or two arms.
//!
//! * [`object`] — the object as an XPBD particle mesh in the image plane (px, unit-mass
//!   particles): `sheet` (triangulated grid: stretch, shear, area; soft under compression,
//!   stiff in stretch), `strip` (a band that also resists bending), `cable` (a chain with
//!   bending). Fixed substep (default 1 kHz), quasi-static on a table (damping, viscous and
//!   Coulomb table friction), optional anchored material points.
//! * [`contact`] — particles and boundary edges against obstacle polygons and the image
//!   border walls, with Coulomb friction.
//! * [`arm`] — end-effectors commanded by Cartesian velocity (m/s, base frame) with speed,
//!   acceleration and workspace limits, a Flexiv-like state machine, faults, e-stop,
//!   command validation.
//! * [`camera`] — what a tracker reports at the camera rate ([`Observation`]); ground truth
//!   is separate ([`Truth`]) and never reaches a controller.
//! * [`pixels`] — the rendered camera: the table, obstacles, the printed object and the arms
//!   as an RGB8 image ([`dom_proto::msg::CameraImage`]), with noise and lighting drift.
//! * [`plant`] — [`Plant`]: all of it stepped together, deterministic for a seed.
//! * [`script`] — scripted arm waypoints (a TOML moves file) driven by a P-controller.
//! * [`render`] — `frames.svg` and `truth.csv` of a scripted run.
//! * [`mod@bench`] — speed figures.
//! * [`tasks`] — random closed-loop task scenarios of six families, feasible by construction
//!   (`dom gen task`, `dom suite --generated`).
//!
//! ```
//! use dom_sim::{ArmCommand, Plant};
//! use dom_proto::{scenario::ArmName, Scenario};
//! let s = Scenario::from_toml_str(r#"
//!     name = "doc"
//!     [workspace]
//!     width = 640
//!     height = 480
//!     [object]
//!     kind = "sheet"
//!     origin = [200, 200]
//!     size = [120, 80]
//!     [[object.grasps]]
//!     arm = "left"
//!     at = [120, 40]
//!     [[object.feedback]]
//!     id = "s1"
//!     at = [0, 40]
//! "#).unwrap();
//! let mut plant = Plant::new(&s, 7).unwrap();
//! // 0.05 m/s along the left arm's base x (image x for yaw 0), for one second.
//! for k in 1..=25 {
//!     let cmd = ArmCommand { seq: k, stamp_ns: plant.time_ns(), velocity_m_s: [0.05, 0.0] };
//!     plant.command(ArmName::Left, cmd).unwrap();
//!     plant.step(0.04).unwrap();
//! }
//! let t = plant.truth();
//! assert!((t.ee[0].px.x - 368.75).abs() < 0.5); // 50 px, less the 50 ms ramp at 1 m/s²
//! assert!(t.feedback[0].px.x > 240.0); // the trailing edge was dragged along
//! assert!(t.max_strain < 0.05);
//! ```

pub mod arm;
pub mod bench;
pub mod camera;
pub mod contact;
pub mod object;
pub mod pixels;
pub mod plant;
pub mod render;
pub mod script;
#[cfg(feature = "service")]
pub mod service;
pub mod tasks;

pub use arm::{
    ee_in_contact, ArmCommand, ArmMode, ArmState, FaultCode, RejectCounters, RejectReason,
    EE_CONTACT_SLACK_PX, SANITY_SPEED_FACTOR,
};
pub use bench::{bench_sim, BenchFigure};
pub use camera::{EePixel, Observation, TrackedPoint};
pub use plant::{ArmPoint, BendAngle, EeClearance, FaultEvent, Plant, Truth, TruthPoint};
pub use script::{run_script, MovesFile, ScriptError, ScriptRun, Waypoint};

use dom_proto::geom::Point;

/// Why the plant refused something.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The scenario does not validate.
    #[error(transparent)]
    Scenario(#[from] dom_proto::ScenarioError),
    /// There is nothing to simulate.
    #[error("the scenario has no [object] to simulate")]
    NoObject,
    /// A grasping arm's end-effector starts outside its workspace box.
    #[error("arm `{arm}` would start at [{}, {}] px, outside its workspace box", at.x, at.y)]
    ArmOutsideWorkspace { arm: String, at: Point },
    /// A grasping arm's end-effector starts touching an obstacle.
    #[error("arm `{arm}` would start at [{}, {}] px, touching obstacle `{obstacle}`", at.x, at.y)]
    ArmInCollision {
        arm: String,
        at: Point,
        obstacle: String,
    },
    /// A step duration that is not finite or out of range.
    #[error("time step {0} s is not a duration in [0, 3600] s")]
    BadStep(f64),
    /// The e-stop is engaged.
    #[error("the e-stop is engaged")]
    EStopEngaged,
    /// The arm is faulted; clear the fault first.
    #[error("arm `{arm}` is faulted ({code:?}); clear the fault first")]
    Faulted { arm: String, code: FaultCode },
}
