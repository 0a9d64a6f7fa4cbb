//! Errors of the planner.

use dom_proto::Point;
use std::fmt;

/// Which end of the planning problem an error is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Endpoint {
    /// The start point (the tree's root).
    Start,
    /// The goal point.
    Goal,
}

impl fmt::Display for Endpoint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Endpoint::Start => "start",
            Endpoint::Goal => "goal",
        })
    }
}

/// Why a plan could not be made. Bad input never panics; it gives one of these.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// The start or goal has a NaN or infinite coordinate.
    #[error("the {which} point ({x}, {y}) is not finite")]
    NotFinite {
        /// Start or goal.
        which: Endpoint,
        /// x, px.
        x: f64,
        /// y, px.
        y: f64,
    },
    /// The start or goal lies outside the image.
    #[error("the {which} point ({x}, {y}) is outside the image [0, {width}] × [0, {height}] px")]
    OutsideImage {
        /// Start or goal.
        which: Endpoint,
        /// x, px.
        x: f64,
        /// y, px.
        y: f64,
        /// Image width, px.
        width: f64,
        /// Image height, px.
        height: f64,
    },
    /// The start or goal is inside (or on the boundary of) an obstacle or a border wall.
    #[error("the {which} point ({x}, {y}) is not free: it touches obstacle `{obstacle}`")]
    NotFree {
        /// Start or goal.
        which: Endpoint,
        /// x, px.
        x: f64,
        /// y, px.
        y: f64,
        /// Name of the obstacle (or wall, `wall_top` …) it touches.
        obstacle: String,
    },
    /// A planner parameter (or the clearance δ) is out of range.
    #[error("planner parameter `{name}` is {value}, expected {expected}")]
    BadParameter {
        /// The parameter's field name in `PlannerParams` (or `clearance` for δ).
        name: &'static str,
        /// Its value.
        value: f64,
        /// What was expected.
        expected: &'static str,
    },
    /// The scene's image size is not positive and finite.
    #[error("the scene size {width} × {height} px is not positive and finite")]
    BadScene {
        /// Image width, px.
        width: f64,
        /// Image height, px.
        height: f64,
    },
    /// A point carried with the pivot ([`crate::carry`]) touches an obstacle or wall where
    /// the pivot starts or ends: no path can carry it.
    #[error("the point carried at offset ({dx:.1}, {dy:.1}) px from the pivot is not free at the {which}: it touches obstacle `{obstacle}`")]
    CarriedNotFree {
        /// Start or goal.
        which: Endpoint,
        /// The carried point's offset from the pivot, x, px.
        dx: f64,
        /// Its offset, y, px.
        dy: f64,
        /// Name of the obstacle (or wall) it touches.
        obstacle: String,
    },
    /// The straight last stretch asked for ([`crate::with_final_approach`]) touches an
    /// obstacle or wall.
    #[error("the straight approach from ({:.1}, {:.1}) to the goal ({:.1}, {:.1}) touches an obstacle", from.x, from.y, to.x, to.y)]
    ApproachBlocked {
        /// Where the stretch starts (`goal + approach`), px.
        from: Point,
        /// The goal, px.
        to: Point,
    },
    /// The tree never reached the goal region within the iteration and time budgets.
    #[error(
        "no path from start to goal found in {iterations} iterations ({nodes} tree nodes, {elapsed_ms:.1} ms)"
    )]
    NoPath {
        /// Iterations run.
        iterations: usize,
        /// Tree nodes grown.
        nodes: usize,
        /// Time spent, ms.
        elapsed_ms: f64,
    },
}
