//! # dom-proto — the shared language of dom
//!
//! Everything that more than one crate of dom has to agree on lives here:
//!
//! * [`geom`] — 2-D value types in image space (pixels, origin top-left, x right, y down):
//!   [`Point`], [`Segment`], [`Aabb`], [`Polygon`], and the exact distance / intersection
//!   queries that the planner, transfer, perception and the plant all use.
//! * [`path`] — [`Path`], a polyline with the arc-length parameter τ ∈ [0, 1] of the paper
//!   (§III-B), with concatenation (eq. 13) and translation (eq. 17).
//! * [`passage`] — [`Passage`] (an obstacle pair, its segment and width, §III-B) and the
//!   crossings of a path through passages.
//! * [`pathset`] — [`PathSet`], one path per feedback point.
//! * [`scenario`] — the TOML scenario file of docs/design.md, with validation that names the
//!   key, the value and what was expected.
//! * [`schema`] — the JSON Schemas of the wire messages, generated from their types, their
//!   Foxglove form, and [`for_each_message!`], the one list of message types.
//! * [`rng`] — the one seeded random generator of the project, so that a seed means the same
//!   run on every machine and every dependency version.
//!
//! The crate has no I/O other than reading a scenario file and no async code: every pure
//! library of dom can be used and tested without a Zenoh session.

pub mod geom;
pub mod passage;
pub mod path;
pub mod pathset;
pub mod rng;
pub mod scenario;
pub mod scene;

pub use geom::{Aabb, Point, Polygon, Segment};
pub use passage::{Passage, PassageCrossing};
pub use path::{Path, PathError};
pub use pathset::{PathSet, PointPath};
pub use rng::Rng;
pub use scenario::{Scenario, ScenarioError};
pub use scene::{Obstacle, Scene};
pub mod bench;
pub mod features;
pub mod keys;
pub mod msg;
pub mod schema;
pub mod svg;
pub mod wire;
