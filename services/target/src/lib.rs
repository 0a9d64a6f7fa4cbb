//! # dom-target — target determination for the visual feedback vector
//!
//! Appendix A of the paper: Algorithm 5 and the optimisation (12). Given the initial
//! feedback vector S₀, the task's feature terms (y_d) and the constraints, it
//!
//! 1. builds the feature map y = F(S) and the shape map h = H(S) ([`features`]),
//! 2. picks the pivot s_p among the complete points ([`pivot`], Algorithm 5 line 1),
//! 3. registers S₀|c onto S_d|c and forms the reference S_d,ref ([`registration`], lines 2–7),
//! 4. solves (12) for the incomplete points ([`solve`], line 8).
//!
//! Pure library: no I/O, no async. Entry point: [`determine_target`].
//!
//! The Zenoh service wrapper is the module `service`, compiled only with the cargo feature
//! `service` (enabled by dom-cli and dom-tests): without it this crate depends on neither
//! zenoh, tokio nor clap.

pub mod error;
pub mod pivot;
pub mod qp;
pub mod registration;
#[cfg(feature = "service")]
pub mod service;
pub mod solve;

/// The feature and shape maps live in dom-proto (perception and regulation use them too).
pub use dom_proto::features;
pub use dom_proto::features::{
    ComponentKind, FeatureError, FeatureMap, FeatureTerm, ShapeMap, ShapeTerm,
};
pub use error::TargetError;
pub use pivot::select_pivot;
pub use qp::QpFailure;
pub use registration::{extract_rotation, reference_configuration, rotation_matrix};
pub use solve::SolveStatus;

use dom_proto::scenario::{Constraints, TaskSpec};
use dom_proto::{Point, Scene};
use serde::{Deserialize, Serialize};

/// Default λ of J = (1 − λ) D − λ d: equal weight on manipulation cost and obstacle distance.
pub const LAMBDA_DEFAULT: f64 = 0.5;
/// Default SQP iteration limit (per start).
pub const MAX_ITERATIONS_DEFAULT: usize = 200;
/// Default feasibility tolerance for `Converged` (per constraint, in its unit: rad, px or
/// ratio).
pub const TOLERANCE_DEFAULT: f64 = 1e-7;
/// Default ε, px, of the smooth surrogate √(‖·‖² + ε²) − ε of the norms in D.
pub const NORM_EPS_PX_DEFAULT: f64 = 1.0;
/// |sin α| below which an angle term is taken as straight (or folded) at the start, where α
/// is not differentiable and the solve is run once per bending side.
pub const STRAIGHT_SIN: f64 = 1e-6;
/// Size, as a fraction of the side length, of the sideways nudge of a side point that picks
/// a bending side at a straight start angle.
pub const BRANCH_NUDGE: f64 = 1e-3;

/// Parameters of target determination.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TargetParams {
    /// λ ∈ [0, 1]: weight of the obstacle distance d(S, E) against the manipulation cost D.
    pub lambda: f64,
    /// c₁ threshold δ, px: every point of S_d keeps at least this clearance. `None` uses
    /// `constraints.do_obstacle_px`.
    pub clearance_px: Option<f64>,
    /// SQP iteration limit per start (≥ 1).
    pub max_iterations: usize,
    /// Feasibility tolerance (> 0) for the `Converged` status.
    pub tolerance: f64,
    /// ε (> 0), px, of the smooth norm surrogate in D.
    pub norm_eps_px: f64,
}

impl Default for TargetParams {
    fn default() -> Self {
        TargetParams {
            lambda: LAMBDA_DEFAULT,
            clearance_px: None,
            max_iterations: MAX_ITERATIONS_DEFAULT,
            tolerance: TOLERANCE_DEFAULT,
            norm_eps_px: NORM_EPS_PX_DEFAULT,
        }
    }
}

impl TargetParams {
    fn validate(&self) -> Result<(), TargetError> {
        let bad = |name, value: f64, expected| TargetError::InvalidParam {
            name,
            value,
            expected,
        };
        if !(0.0..=1.0).contains(&self.lambda) {
            return Err(bad("lambda", self.lambda, "a number in [0, 1]"));
        }
        if let Some(c) = self.clearance_px {
            if !(c.is_finite() && c >= 0.0) {
                return Err(bad("clearance_px", c, "a finite number >= 0"));
            }
        }
        if self.max_iterations == 0 {
            return Err(bad("max_iterations", 0.0, "at least 1"));
        }
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return Err(bad("tolerance", self.tolerance, "a finite number > 0"));
        }
        if !(self.norm_eps_px.is_finite() && self.norm_eps_px > 0.0) {
            return Err(bad("norm_eps_px", self.norm_eps_px, "a finite number > 0"));
        }
        Ok(())
    }
}

/// The result of Algorithm 5.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TargetResult {
    /// Id of the pivot s_p.
    pub pivot: String,
    /// S_d, px, in the order of S₀.
    pub s_d: Vec<(String, Point)>,
    /// S_d,ref, px, in the order of S₀.
    pub s_ref: Vec<(String, Point)>,
    /// Rotation R_Sc extracted from the complete points, rad.
    pub rotation_rad: f64,
    /// ‖F(S_d) − y_d‖₂ (angle components wrapped; mixed px / rad).
    pub residual: f64,
    /// Largest violation of c₁ for the incomplete points (px below the clearance threshold)
    /// and of c₃ (distance outside [h̲, h̄]) at S_d; 0 when all hold. These are the
    /// constraints the solve is responsible for.
    pub max_violation: f64,
    /// Largest c₁ violation, px, of the complete points at their given targets (0 when they
    /// all keep the clearance). The task fixes these points, so this does not affect
    /// `status`; a task may well put a target close to an obstacle (e.g. into a slot), and
    /// constraint regulation relaxes c₁ there.
    pub complete_clearance_violation: f64,
    /// J(S₀, S_d) = (1 − λ) D − λ d with exact norms and clearances, px (0 when every point
    /// is complete).
    pub objective: f64,
    /// SQP iterations of the returned solve (0 when no solve was needed).
    pub iterations: usize,
    pub status: SolveStatus,
}

/// Algorithm 5: determines S_d and the pivot.
///
/// `s0` is S₀ as (id, position) pairs in the order of S; `task` gives the feature terms
/// (y_d) and an optional explicit pivot; `constraints` gives the c₁ threshold and the c₃
/// terms. When every point is complete S_d is the targets (no solve); otherwise (12) is
/// solved from S_d,ref — twice, once per bending side, when an angle term involving a free
/// point is straight at S_d,ref — and the better result is kept (feasible first, then lower
/// objective).
///
/// Fails with a [`TargetError`] for bad input: no or duplicate ids, NaN / infinite
/// coordinates or targets, unknown ids in the task or constraints, ill-posed terms, a task
/// with no complete point, a bad explicit pivot, bad parameters. A solve that does not
/// converge is not an error: see [`TargetResult::status`].
pub fn determine_target(
    scene: &Scene,
    s0: &[(String, Point)],
    task: &TaskSpec,
    constraints: &Constraints,
    params: &TargetParams,
) -> Result<TargetResult, TargetError> {
    params.validate()?;
    let ids: Vec<&str> = s0.iter().map(|(id, _)| id.as_str()).collect();
    let pts: Vec<Point> = s0.iter().map(|(_, p)| *p).collect();
    if let Some((id, _)) = s0.iter().find(|(_, p)| !p.is_finite()) {
        return Err(TargetError::NonFinite {
            what: format!("S₀ position of `{id}`"),
        });
    }
    let clearance_px = params.clearance_px.unwrap_or(constraints.do_obstacle_px);
    if !(clearance_px.is_finite() && clearance_px >= 0.0) {
        return Err(TargetError::InvalidParam {
            name: "do_obstacle_px",
            value: clearance_px,
            expected: "a finite number >= 0",
        });
    }
    let fmap = FeatureMap::new(&ids, &task.features)?;
    let smap = ShapeMap::new(&ids, &constraints.shape, &pts)?;
    let pivot = select_pivot(&fmap, &pts, task.pivot.as_deref())?;
    let targets = fmap.point_targets();
    let (s_ref, rotation_rad) = reference_configuration(&pts, &targets, pivot)?;

    let problem = solve::Problem {
        scene,
        features: &fmap,
        shape: &smap,
        s_ref: &s_ref,
        fixed: &targets,
        clearance_px,
        lambda: params.lambda,
        norm_eps_px: params.norm_eps_px,
    };
    let settings = solve::SolveSettings {
        max_iterations: params.max_iterations,
        tolerance: params.tolerance,
    };
    let mut best: Option<(Vec<Point>, Summary, SolveStatus, usize)> = None;
    for start in starts(&fmap, &smap, &s_ref, &targets) {
        let rep = problem.solve_from(&start, &settings)?;
        let sum = summarise(&problem, &rep.s)?;
        let better = match &best {
            None => true,
            Some((_, b, _, _)) => sum.better_than(b, params.tolerance),
        };
        if better {
            best = Some((rep.s, sum, rep.status, rep.iterations));
        }
    }
    let (s_d, sum, mut status, iterations) = best.ok_or(TargetError::NoFeedbackPoints)?;
    // Never call a point that misses the tolerance converged; and when the fixed part of the
    // problem (feature / shape terms that read only complete points) is violated, no solver
    // can help: the task is inconsistent, hence infeasible.
    if (matches!(status, SolveStatus::Converged) && !sum.feasible(params.tolerance))
        || (!matches!(status, SolveStatus::SolverFailed { .. })
            && sum.fixed_violation > 10.0 * params.tolerance)
    {
        status = SolveStatus::Infeasible;
    }
    let named = |v: &[Point]| -> Vec<(String, Point)> {
        ids.iter()
            .map(|s| s.to_string())
            .zip(v.iter().copied())
            .collect()
    };
    Ok(TargetResult {
        pivot: ids[pivot].to_string(),
        s_d: named(&s_d),
        s_ref: named(&s_ref),
        rotation_rad,
        residual: sum.residual,
        max_violation: sum.max_violation,
        complete_clearance_violation: sum.complete_clearance,
        objective: sum.objective,
        iterations,
        status,
    })
}

/// The reported quantities of a candidate S_d.
struct Summary {
    residual: f64,
    max_violation: f64,
    objective: f64,
    /// Largest residual or violation of the terms that read complete points only.
    fixed_violation: f64,
    /// Largest c₁ violation of the complete points.
    complete_clearance: f64,
}

impl Summary {
    fn feasible(&self, tol: f64) -> bool {
        // The residual is a 2-norm over components: allow the tolerance per component.
        self.residual <= tol * 10.0 && self.max_violation <= tol * 10.0
    }
    fn better_than(&self, o: &Summary, tol: f64) -> bool {
        match (self.feasible(tol), o.feasible(tol)) {
            (true, false) => true,
            (false, true) => false,
            (true, true) => self.objective < o.objective,
            (false, false) => self.residual + self.max_violation < o.residual + o.max_violation,
        }
    }
}

fn summarise(p: &solve::Problem<'_>, s: &[Point]) -> Result<Summary, TargetError> {
    let is_fixed = |pts: &[usize]| pts.iter().all(|&i| p.fixed[i].is_some());
    let err = p.features.error(s)?;
    let residual = err.norm();
    let mut fixed_violation: f64 = 0.0;
    for (r, pts) in p.features.row_points().iter().enumerate() {
        if is_fixed(pts) {
            fixed_violation = fixed_violation.max(err[r].abs());
        }
    }
    let mut max_violation: f64 = 0.0;
    let mut complete_clearance: f64 = 0.0;
    for (i, q) in s.iter().enumerate() {
        let (d, _) = p.scene.clearance(*q);
        if p.fixed[i].is_some() {
            complete_clearance = complete_clearance.max(p.clearance_px - d);
        } else {
            max_violation = max_violation.max(p.clearance_px - d);
        }
    }
    if p.shape.dim() > 0 {
        let v = p.shape.violation(s)?;
        max_violation = max_violation.max(v.max());
        for (k, t) in p.shape.terms().iter().enumerate() {
            if is_fixed(&t.points()) {
                fixed_violation = fixed_violation.max(v[k]);
            }
        }
    }
    let free: Vec<usize> = (0..s.len()).filter(|&i| p.fixed[i].is_none()).collect();
    let objective = if free.is_empty() {
        0.0
    } else {
        let n = free.len() as f64;
        let dd: f64 = free.iter().map(|&i| s[i].dist(p.s_ref[i])).sum::<f64>() / n;
        let dc: f64 = free.iter().map(|&i| p.scene.clearance(s[i]).0).sum::<f64>() / n;
        (1.0 - p.lambda) * dd - p.lambda * dc
    };
    Ok(Summary {
        residual,
        max_violation: max_violation.max(0.0),
        objective,
        fixed_violation,
        complete_clearance: complete_clearance.max(0.0),
    })
}

/// Starting configurations: S_d,ref, or — when an angle term that involves a free side point
/// is straight or folded at S_d,ref, where α is not differentiable — S_d,ref with that side
/// point nudged to one side and to the other, so that both bending sides are explored.
fn starts(
    fmap: &FeatureMap,
    smap: &ShapeMap,
    s_ref: &[Point],
    fixed: &[Option<Point>],
) -> Vec<Vec<Point>> {
    let mut angles: Vec<(usize, usize, usize)> = Vec::new();
    for t in fmap.terms() {
        if let FeatureTerm::Angle { vertex, a, b, .. } = t {
            angles.push((*vertex, *a, *b));
        }
    }
    for t in smap.terms() {
        if let ShapeTerm::AngleRange { vertex, a, b, .. } = t {
            angles.push((*vertex, *a, *b));
        }
    }
    let mut plus = s_ref.to_vec();
    let mut minus = s_ref.to_vec();
    let mut nudged = false;
    for (v, a, b) in angles {
        let (u, w) = (s_ref[a] - s_ref[v], s_ref[b] - s_ref[v]);
        let (nu, nw) = (u.norm(), w.norm());
        if nu == 0.0 || nw == 0.0 || (u.cross(w) / (nu * nw)).abs() >= STRAIGHT_SIN {
            continue;
        }
        // Nudge a free side point perpendicular to its side.
        let side = [(a, u), (b, w)]
            .into_iter()
            .find(|(i, _)| fixed[*i].is_none());
        if let Some((i, dir)) = side {
            let n = dir.perp() * BRANCH_NUDGE;
            plus[i] += n;
            minus[i] -= n;
            nudged = true;
        }
    }
    if nudged {
        vec![plus, minus]
    } else {
        vec![s_ref.to_vec()]
    }
}

#[cfg(test)]
mod tests;
