//! Passages between obstacles (§III-B) and the crossings of a path through them.

use crate::geom::{Point, Segment};
use serde::{Deserialize, Serialize};

/// A generic passage (E_i, E_j) between two obstacles.
///
/// `segment` joins the closest points of the two obstacle polygons, so `width` (its length) is
/// the narrowest gap between them. A passage is *valid* when its segment is free of every other
/// obstacle (the visibility condition); only valid passages are kept by the planner.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Passage {
    /// Name of the first obstacle (as in the scenario; the border walls are `wall_top`,
    /// `wall_right`, `wall_bottom`, `wall_left`).
    pub a: String,
    /// Name of the second obstacle.
    pub b: String,
    /// Index of the first obstacle in the scene's obstacle list (walls included).
    pub a_index: usize,
    /// Index of the second obstacle in the scene's obstacle list.
    pub b_index: usize,
    /// From the closest point on obstacle `a` to the closest point on obstacle `b`, px.
    pub segment: Segment,
    /// Length of `segment`, px.
    pub width: f64,
}

impl Passage {
    /// The centre of the passage segment.
    pub fn center(&self) -> Point {
        self.segment.midpoint()
    }
}

/// One crossing of a path through a passage: the entries of the ordered list P_σ(1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PassageCrossing {
    /// Index into the list of valid passages the path was planned against.
    pub passage: usize,
    /// Obstacle names of the passage, for people reading a plan.
    pub obstacles: [String; 2],
    /// Path parameter τ ∈ [0, 1] at the crossing.
    pub tau: f64,
    /// The crossing point on the passage segment, px.
    pub point: Point,
    /// Width of the passage, px.
    pub width: f64,
}
