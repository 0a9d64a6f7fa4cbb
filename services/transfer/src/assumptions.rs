//! δ_p (eq. 16) and the transfer assumptions of §IV-A.

use crate::collide::{min_clearance, point_free};
use dom_proto::{Path, Point, Scene};
use serde::Serialize;

/// Θ(S, s_p) and δ_p (eq. 16) live in dom-proto: regulation needs them too.
pub use dom_proto::pathset::{delta_p, theta};

/// The directly transferred target configuration S_d,ref = S₀ + (s_d,p − s_0,p) (§IV-A).
pub fn sd_ref(s0: &[Point], s0p: Point, sdp: Point) -> Vec<Point> {
    let v = sdp - s0p;
    s0.iter().map(|&p| p + v).collect()
}

/// Which transfer assumption of §IV-A holds, and why not.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AssumptionReport {
    /// δ_p of eq. (16), px.
    pub delta_p: f64,
    /// Assumption 1: a pivot path was found in int_δp(X_free) (the caller planned with
    /// clearance δ_p and passed the result).
    pub pivot_path_in_interior: bool,
    /// Smallest clearance of that δ_p pivot path, px (for information; the path is taken as
    /// given), `None` when there is no such path.
    pub delta_path_min_clearance: Option<f64>,
    /// S_d,ref, one point per feedback point, px.
    pub sd_ref: Vec<Point>,
    /// Feedback ids whose s_d,ref is not free (within the requested clearance).
    pub sd_ref_colliding: Vec<String>,
    /// Assumption 2: every point of S_d,ref is free.
    pub sd_ref_feasible: bool,
    /// Both assumptions hold: the basic procedure (Algorithm 3) applies.
    pub holds: bool,
    /// Human-readable explanations of every failed assumption (empty when `holds`).
    pub reasons: Vec<String>,
}

/// Checks the transfer assumptions: (1) `delta_path` is the pivot path planned in
/// int_δp(X_free), `None` when the planner found none; (2) S_d,ref keeps more than
/// `clearance` px (use 0 for plain collision-freeness) from every obstacle and wall.
///
/// `ids`, `s0` and `sd` are parallel slices and `pivot` indexes them; the function never
/// fails, out-of-range input only makes the report say the assumptions fail.
pub fn check_assumptions(
    scene: &Scene,
    ids: &[String],
    s0: &[Point],
    sd: &[Point],
    pivot: usize,
    delta_path: Option<&Path>,
    clearance: f64,
) -> AssumptionReport {
    let mut reasons = Vec::new();
    let (Some(&s0p), Some(&sdp)) = (s0.get(pivot), sd.get(pivot)) else {
        return AssumptionReport {
            delta_p: 0.0,
            pivot_path_in_interior: false,
            delta_path_min_clearance: None,
            sd_ref: Vec::new(),
            sd_ref_colliding: Vec::new(),
            sd_ref_feasible: false,
            holds: false,
            reasons: vec![format!("pivot index {pivot} is out of range")],
        };
    };
    let dp = delta_p(s0, s0p, sd, sdp);
    let pivot_path_in_interior = delta_path.is_some();
    if !pivot_path_in_interior {
        reasons.push(format!(
            "assumption 1 fails: no pivot path was found in int_δp(X_free) with δ_p = {dp:.1} px"
        ));
    }
    let refs = sd_ref(s0, s0p, sdp);
    let colliding: Vec<String> = refs
        .iter()
        .enumerate()
        .filter(|(_, &p)| !point_free(scene, p, clearance.max(0.0)))
        .map(|(i, _)| ids.get(i).cloned().unwrap_or_else(|| format!("#{i}")))
        .collect();
    let sd_ref_feasible = colliding.is_empty();
    if !sd_ref_feasible {
        reasons.push(format!(
            "assumption 2 fails: S_d,ref is not feasible, s_d,ref of {} collides",
            colliding.join(", ")
        ));
    }
    AssumptionReport {
        delta_p: dp,
        pivot_path_in_interior,
        delta_path_min_clearance: delta_path.map(|p| min_clearance(scene, p)),
        sd_ref: refs,
        sd_ref_colliding: colliding,
        sd_ref_feasible,
        holds: pivot_path_in_interior && sd_ref_feasible,
        reasons,
    }
}
