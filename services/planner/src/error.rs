//! Errors of the planner.

use std::fmt;

/// Which end of the planning problem an error is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Endpoint {
    Start,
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
    NotFinite { which: Endpoint, x: f64, y: f64 },
    /// The start or goal lies outside the image.
    #[error("the {which} point ({x}, {y}) is outside the image [0, {width}] × [0, {height}] px")]
    OutsideImage {
        which: Endpoint,
        x: f64,
        y: f64,
        width: f64,
        height: f64,
    },
    /// The start or goal is inside (or on the boundary of) an obstacle or a border wall.
    #[error("the {which} point ({x}, {y}) is not free: it touches obstacle `{obstacle}`")]
    NotFree {
        which: Endpoint,
        x: f64,
        y: f64,
        obstacle: String,
    },
    /// A planner parameter (or the clearance δ) is out of range.
    #[error("planner parameter `{name}` is {value}, expected {expected}")]
    BadParameter {
        name: &'static str,
        value: f64,
        expected: &'static str,
    },
    /// The scene's image size is not positive and finite.
    #[error("the scene size {width} × {height} px is not positive and finite")]
    BadScene { width: f64, height: f64 },
    /// The tree never reached the goal region within the iteration and time budgets.
    #[error(
        "no path from start to goal found in {iterations} iterations ({nodes} tree nodes, {elapsed_ms:.1} ms)"
    )]
    NoPath {
        iterations: usize,
        nodes: usize,
        elapsed_ms: f64,
    },
}
