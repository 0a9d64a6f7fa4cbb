//! # dom-planner — passage-aware pivot path planning (paper §III-A, §III-B)
//!
//! A pure library (no I/O, no async): given a [`Scene`] (obstacle polygons plus the four
//! image-border walls), a start and a goal in image space (px), it
//!
//! 1. finds the valid passages of the scene ([`passages`]): the closest-point segment of every
//!    obstacle pair that no third obstacle blocks;
//! 2. plans the pivot path with RRT* (Algorithm 1, [`rrt`]) under one of three costs
//!    ([`cost`]): path length, the composite cost Len/f_P of eq. (10)–(11) that trades length
//!    against the narrowest passage crossed (Algorithm 2), or path length in the δ-interior;
//! 3. lists the passages the path crosses, in order ([`crossings`]: P_σ(1)).
//!
//! [`plan_pivot`] does all three. [`scenes`] generates random benchmark scenes and
//! [`bench`](mod@bench) times the planner.
//!
//! ## Choosing δ
//!
//! Every cost samples and checks edges in the δ-interior int_δ(X_free): points and edges keep
//! at least δ px from every obstacle and wall. The caller chooses δ:
//! * a bare pivot problem (no object): `params.clearance_px`, else
//!   [`BARE_PIVOT_CLEARANCE_PX`];
//! * a feedback point of an object (Algorithm 1, line 1): `params.clearance_px`, else
//!   δ = k_δ · d(s_i, C) with `params.k_delta`;
//! * [`CostKind::Clearance`] is meant for the transfer-assumption check of §IV-A: the caller
//!   passes δ_p = max(Θ(S₀, s₀,p), Θ(S_d, s_d,p)) of Algorithm 3, so that a path found lies
//!   in int_δp(X_free). It minimises length like [`CostKind::Length`]; only the δ differs.
//!
//! [`default_clearance`] implements the first two rules.
//!
//! The Zenoh service wrapper is the module `service`, compiled only with the cargo feature
//! `service` (enabled by dom-cli and dom-tests): without it this crate depends on neither
//! zenoh, tokio nor clap.

#![warn(missing_docs)]

pub mod bench;
pub mod carry;
pub mod clearance;
pub mod cost;
pub mod crossings;
mod error;
mod grid;
pub mod nodegrid;
pub mod passages;
pub mod rrt;
pub mod scenes;
#[cfg(feature = "service")]
pub mod service;

pub use bench::{bench_plan, BenchFigure};
pub use carry::CarriedPoints;
pub use clearance::ClearanceMap;
pub use cost::{CostModel, NO_PASSAGE};
pub use crossings::path_crossings;
pub use error::{Endpoint, PlanError};
pub use nodegrid::NodeGrid;
pub use passages::{find_passages, PassageIndex};
pub use rrt::{k_nearest, GoalPath, RrtRun, RrtStar, Tree, TreeInvariantError, TreeNode};
pub use scenes::{
    random_obstacles, random_pivot_scenario, random_scene, SceneGenConfig, SceneGenError,
};

pub use dom_proto::scenario::{CostKind, NearKind, PlannerParams};
use dom_proto::{Passage, PassageCrossing, Path, Point, Scene, Segment};
use serde::Serialize;
use std::time::Instant;

/// δ of a bare pivot problem when `clearance_px` is not set, px (defined in dom-proto).
pub use dom_proto::scenario::BARE_PIVOT_CLEARANCE_PX;

/// The sampling clearance δ for a plan (see "Choosing δ" in the crate docs): `clearance_px`
/// when set; else k_δ · `point_clearance` for a feedback point whose distance to the
/// obstacles d(s_i, C) is `point_clearance` px; else [`BARE_PIVOT_CLEARANCE_PX`].
pub fn default_clearance(params: &PlannerParams, point_clearance: Option<f64>) -> f64 {
    params.pivot_clearance(point_clearance)
}

/// A planned pivot path with everything downstream stages need.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PivotPlan {
    /// From the start exactly to the goal, px.
    pub path: Path,
    /// The cost that was minimised.
    pub cost_kind: CostKind,
    /// The path's cost: eq. (10) for the composite cost, its length in px otherwise.
    pub cost: f64,
    /// The path's length, px.
    pub length: f64,
    /// The narrowest valid passage the path crosses, px (`None` if it crosses none).
    pub min_passage_width: Option<f64>,
    /// The δ the plan was made with, px.
    pub clearance: f64,
    /// Every valid passage of the scene (walls included); `crossings` index this list.
    pub passages: Vec<Passage>,
    /// P_σ(1): the passages the path crosses, in order of τ.
    pub crossings: Vec<PassageCrossing>,
    /// RRT* iterations run.
    pub iterations: usize,
    /// Tree points at the end ([`Tree::points`]; with the composite cost a point may keep
    /// several labels, [`rrt::MAX_LABELS`]).
    pub nodes: usize,
    /// Wall-clock time of the whole plan (passages, maps, tree, crossings), ms.
    pub elapsed_ms: f64,
}

/// Plans the pivot path from `start` to `goal` in `scene` with RRT* under `cost` (which
/// overrides `params.cost`) in the δ-interior, δ = `clearance` px (see "Choosing δ").
///
/// Stops after `params.iterations` iterations or `params.time_budget_ms`, whichever comes
/// first; the same seed and an iteration-bounded run give the same plan.
///
/// With the composite cost, a path through a passage at most `min_passage_px` wide costs
/// Len/ε̲_P (eq. 11) and so loses to any path avoiding such passages; it is still returned
/// when it is the only one found — `min_passage_width` then shows it.
///
/// Fails with [`PlanError`] when a parameter is out of range, the start or goal is not finite,
/// outside the image or not free (touching an obstacle or wall), or when no path reached the
/// goal region within the budgets ([`PlanError::NoPath`]).
pub fn plan_pivot(
    scene: &Scene,
    start: Point,
    goal: Point,
    params: &PlannerParams,
    cost: CostKind,
    clearance: f64,
) -> Result<PivotPlan, PlanError> {
    plan_pivot_carrying(scene, start, goal, params, cost, clearance, None)
}

/// [`plan_pivot`], the path also keeping the points of `carried` (offsets from the pivot)
/// clear ([`carry`]). Fails as [`plan_pivot`] does, and with
/// [`PlanError::CarriedNotFree`] when a carried point touches an obstacle at the start or
/// the goal.
pub fn plan_pivot_carrying(
    scene: &Scene,
    start: Point,
    goal: Point,
    params: &PlannerParams,
    cost: CostKind,
    clearance: f64,
    carried: Option<&CarriedPoints>,
) -> Result<PivotPlan, PlanError> {
    let t0 = Instant::now();
    rrt::validate(scene, params, clearance)?;
    let passages = passages::passages_for(scene, params);
    let mut planner = RrtStar::with_passages(scene, params, cost, clearance, passages);
    if let Some(c) = carried {
        planner = planner.carrying(c);
    }
    let run = planner.run(start, goal)?;
    let nodes = run.tree.points();
    let best = run.best.ok_or(PlanError::NoPath {
        iterations: run.iterations,
        nodes,
        elapsed_ms: t0.elapsed().as_secs_f64() * 1e3,
    })?;
    let passages = planner.passages().to_vec();
    let crossings = path_crossings(&best.path, &passages);
    let min_passage_width = crossings.iter().map(|c| c.width).reduce(f64::min);
    Ok(PivotPlan {
        length: best.path.length(),
        path: best.path,
        cost_kind: cost,
        cost: best.cost,
        min_passage_width,
        clearance,
        passages,
        crossings,
        iterations: run.iterations,
        nodes,
        elapsed_ms: t0.elapsed().as_secs_f64() * 1e3,
    })
}

/// `plan`, a path to `goal + approach`, continued straight to `goal`: the last stretch
/// of a pivot that must arrive along one axis (a head pushed into a port). Its length and
/// passage crossings are the whole path's; its cost adds the stretch's length.
///
/// Fails with [`PlanError::ApproachBlocked`] when the straight stretch touches an obstacle
/// or wall.
pub fn with_final_approach(
    scene: &Scene,
    mut plan: PivotPlan,
    goal: Point,
) -> Result<PivotPlan, PlanError> {
    let via = plan.path.end();
    let last = Segment::new(via, goal);
    if !scene.segment_free(&last, 0.0) {
        return Err(PlanError::ApproachBlocked {
            from: via,
            to: goal,
        });
    }
    let Ok(tail) = Path::straight(via, goal) else {
        return Ok(plan); // the approach is empty: the path already ends at the goal
    };
    let Ok(path) = plan.path.concat(&tail) else {
        return Ok(plan);
    };
    plan.cost += last.length();
    plan.length = path.length();
    plan.crossings = path_crossings(&path, &plan.passages);
    plan.min_passage_width = plan.crossings.iter().map(|c| c.width).reduce(f64::min);
    plan.path = path;
    Ok(plan)
}
