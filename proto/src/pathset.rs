//! Path sets Σ_S: one path per feedback point (§III-C).

use crate::path::Path;
use serde::{Deserialize, Serialize};

/// The path of one feedback point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct PointPath {
    /// Feedback point id, as in the scenario (`s1`, …).
    pub point: String,
    pub path: Path,
}

/// A path set: the paths of every feedback point, from S₀ to S_d, and which one is the pivot.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct PathSet {
    /// Id of the pivot feedback point s_p.
    pub pivot: String,
    pub paths: Vec<PointPath>,
}

impl PathSet {
    /// The path of feedback point `id`, if it is in the set.
    pub fn get(&self, id: &str) -> Option<&Path> {
        self.paths.iter().find(|p| p.point == id).map(|p| &p.path)
    }
    /// The pivot's path.
    pub fn pivot_path(&self) -> Option<&Path> {
        self.get(&self.pivot)
    }
    pub fn len(&self) -> usize {
        self.paths.len()
    }
    pub fn is_empty(&self) -> bool {
        self.paths.is_empty()
    }
}

/// Θ(S, s_p) of §IV-A: the largest distance from the pivot to a point of S, px.
pub fn theta(points: &[crate::Point], pivot: crate::Point) -> f64 {
    points.iter().map(|p| p.dist(pivot)).fold(0.0, f64::max)
}

/// δ_p of eq. (16): max(Θ(S₀, s₀,p), Θ(S_d, s_d,p)), px — the clearance a pivot path needs
/// for its forward transfer to stay free (transfer assumption 1).
pub fn delta_p(
    s0: &[crate::Point],
    s0p: crate::Point,
    sd: &[crate::Point],
    sdp: crate::Point,
) -> f64 {
    theta(s0, s0p).max(theta(sd, sdp))
}
