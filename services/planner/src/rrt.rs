//! RRT* of Algorithm 1 with the node cost of Algorithm 2 (eq. 10–11), on a grid of node
//! buckets ([`NodeGrid`]).
//!
//! * **SampleFree(δ)** draws uniform points of the image until one is at least δ from every
//!   obstacle and wall (at most [`MAX_SAMPLE_ATTEMPTS`] draws per iteration); with probability
//!   `goal_bias` the goal itself is the sample.
//! * **Nearest / Near** are exact [`NodeGrid`] queries. Near is chosen by `params.near`
//!   ([`NearKind`]): by default the k(n) = ⌈[`K_NEAREST_FACTOR`] · ln n⌉ nearest nodes
//!   (k-nearest RRT*) no farther than `near_radius_px`; with [`NearKind::Radius`] every node
//!   within a radius that shrinks like γ (ln n / n)^{1/2} (the RRT* rate in 2-D), capped by
//!   `near_radius_px` and never below `step_px`. Both are asymptotically optimal; k-nearest
//!   looks at ~50 nodes at 10⁴ nodes where the radius looks at ~150–190.
//! * **Steer** moves at most `step_px` from the nearest node towards the sample.
//! * **ObstacleFree** requires the whole edge to keep clearance δ (the δ-interior), see
//!   [`crate::clearance`]. The start and goal may themselves be closer than δ to an obstacle
//!   (with δ = k_δ · d(s, C) and k_δ > 1 they are by construction); an edge at such an end
//!   point only has to keep that end point's own clearance, min(δ, d(end, C)).
//! * **GetParent / Rewire** use the node cost. With the composite cost a node stores its path
//!   length L and the minimum width of the valid passages its path crosses; an edge that
//!   crosses passages (found with the [`PassageIndex`]) lowers that minimum. Because the
//!   composite cost of a node depends on the whole path from the root, a rewire changes the
//!   cost of the whole subtree below the rewired node: it is recomputed (children lists).
//!   A rewire is refused when the node is an ancestor of the new node (it would close a
//!   cycle), and it needs a strict improvement by [`IMPROVEMENT_EPS_REL`] so that float ties
//!   and duplicate points never flip parents back and forth.
//! * **Labels.** Len/f_P has no optimal substructure: the cheapest path to a point need not be
//!   the best prefix for the points beyond it (a short path through a narrow passage beats a
//!   long wide one at the point, and loses to it once both go on through open space). So with
//!   the composite cost (and a monotone [`CostModel`]) a tree point keeps up to
//!   [`MAX_LABELS`] labels, each a path from the root with its own parent label: the Pareto
//!   set of its (L, f_P(w)) pairs, bounded (see `admit` for the rule and the pruning when
//!   full). GetParent gives the new point the Pareto set of what its Near labels offer;
//!   Rewire offers every Near point a label through each label of the new point, a dominated
//!   label being replaced in place (its subtree follows). Labels that cannot beat the best
//!   goal path found so far (`hopeless`) are not added. Each label is a [`TreeNode`] of the
//!   returned [`Tree`]. With the length costs a point keeps one label and the planner is the
//!   plain RRT* ([`RrtStar::with_labels`] switches the labels off for the composite cost).
//! * The run stops at whichever ends first: `iterations` or `time_budget_ms` of wall clock.
//!   With the time budget reached first the result depends on the machine's speed; with the
//!   iteration budget reached first the same seed gives the same plan.
//!
//! The best path ends exactly at the goal: among the labels of the tree points within
//! `goal_radius_px` of the goal (the goal point itself, once a goal-biased step reaches it,
//! included) the one whose path, completed by a free edge to the goal, has the lowest cost.

use crate::carry::{CarriedPoints, Carry, CarryEnds};
use crate::clearance::ClearanceMap;
use crate::cost::{CostModel, NO_PASSAGE};
use crate::error::{Endpoint, PlanError};
use crate::nodegrid::{Neighbour, NodeGrid};
use crate::passages::PassageIndex;
use dom_proto::scenario::{CostKind, NearKind, PlannerParams};
use dom_proto::{Passage, Path, Point, Rng, Scene, Segment};
use std::time::Instant;

/// Draws per iteration before SampleFree gives up (the iteration then adds no node).
pub const MAX_SAMPLE_ATTEMPTS: usize = 64;

/// A candidate parent must lower a node's cost by more than this fraction (of 1 + cost) to
/// be taken; it breaks float ties deterministically and keeps rewiring from oscillating.
pub const IMPROVEMENT_EPS_REL: f64 = 1e-9;

/// Samples closer than this to an existing node are dropped (duplicates would give
/// zero-length edges), px.
pub const DUPLICATE_EPS_PX: f64 = 1e-9;

/// The wall clock is read every this many iterations.
pub const TIME_CHECK_EVERY: usize = 16;

/// γ of the shrinking Near radius r(n) = γ (ln n / n)^{1/2} is this factor times
/// (μ / π)^{1/2}: the 2-D γ_RRT* bound 2 (1 + 1/d)^{1/d} (μ(X_free)/ζ_d)^{1/d}, with μ(X_free)
/// estimated from the δ-clearance map ([`ClearanceMap::free_fraction`]).
pub const RADIUS_GAMMA_FACTOR: f64 = 2.449_489_742_783_178; // 2·√(3/2)

/// k_RRT of the k-nearest Near set k(n) = ⌈k_RRT · ln n⌉ ([`NearKind::KNearest`]): 2e, above
/// the bound e (1 + 1/d) = 1.5 e for d = 2 that makes k-nearest RRT* asymptotically optimal
/// (Karaman & Frazzoli 2011, Theorem 38).
pub const K_NEAREST_FACTOR: f64 = 2.0 * std::f64::consts::E;

/// The most (path length, narrowest width) labels a tree point keeps with the composite cost
/// ([`RrtStar::with_labels`]): its Pareto set, bounded. With the length costs a point keeps one.
pub const MAX_LABELS: usize = 4;

/// Stream number of the planner's generator derived from `params.seed`.
pub const PLANNER_RNG_STREAM: u64 = 0x504c_414e; // "PLAN"

/// One node of the RRT* tree: one label of a tree point, a path from the root to that point.
/// With the length costs every point has one label; with the composite cost a point may have
/// up to [`MAX_LABELS`] (its Pareto set of (L, w), [`RrtStar::with_labels`]), each its own
/// node with its own parent.
#[derive(Clone, Debug, PartialEq)]
pub struct TreeNode {
    /// Position, px.
    pub point: Point,
    /// The tree point (RRT* vertex, in order of insertion, 0 the start) this node is a label
    /// of; the node's own index when every point has one label.
    pub vertex: usize,
    /// Parent node index; `None` for the root (the start).
    pub parent: Option<usize>,
    /// Children node indices.
    pub children: Vec<usize>,
    /// Length of the edge from the parent, px (0 for the root).
    pub edge_len: f64,
    /// Narrowest valid passage the edge from the parent crosses, px ([`NO_PASSAGE`] if none
    /// or when the cost ignores passages).
    pub edge_width: f64,
    /// Path length from the root, L, px.
    pub len: f64,
    /// Minimum crossed passage width of the path from the root, px ([`NO_PASSAGE`] if none).
    pub width: f64,
    /// Node cost (eq. 10 for the composite cost, L otherwise).
    pub cost: f64,
    /// Clearance every edge at this node must keep, px: δ, or less for a start/goal that is
    /// itself closer than δ to an obstacle.
    pub required_clearance: f64,
}

/// A broken tree invariant, found by [`Tree::check_invariants`].
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TreeInvariantError {
    /// The tree has no node at all.
    #[error("the tree has no root")]
    Empty,
    /// Node 0 (the start) has a parent.
    #[error("the root has a parent")]
    RootHasParent,
    /// A non-root node has no parent, itself as parent, or an out-of-range one.
    #[error("node {node} has no valid parent")]
    BadParent {
        /// The node.
        node: usize,
    },
    /// Parent and children links disagree.
    #[error("node {node} is missing from, or repeated in, its parent's children")]
    ChildLinks {
        /// The node.
        node: usize,
    },
    /// A node cannot be reached from the root along children links: a parent cycle.
    #[error("node {node} is not reachable from the root (a parent cycle)")]
    Unreachable {
        /// The node.
        node: usize,
    },
    /// A node's tree point is out of range, or nodes of one point have different positions.
    #[error("node {node} has no valid tree point")]
    BadVertex {
        /// The node.
        node: usize,
    },
    /// A stored value differs from its recomputation from the root.
    #[error(
        "node {node}: stored {what} {stored} but recomputation from the root gives {recomputed}"
    )]
    Inconsistent {
        /// The node.
        node: usize,
        /// Which value: "edge length", "edge width", "length", "width" or "cost".
        what: &'static str,
        /// The stored value.
        stored: f64,
        /// The recomputed value.
        recomputed: f64,
    },
}

/// The RRT* tree: nodes (labels of tree points, [`TreeNode`]) with parent and children links
/// and their costs.
#[derive(Clone, Debug)]
pub struct Tree {
    nodes: Vec<TreeNode>,
    model: CostModel,
    /// Number of tree points (distinct `TreeNode::vertex`).
    points: usize,
}

/// Relative tolerance of [`Tree::check_invariants`] for recomputed lengths and costs.
pub const INVARIANT_TOL_REL: f64 = 1e-9;

impl Tree {
    /// Every node; index 0 is the root.
    pub fn nodes(&self) -> &[TreeNode] {
        &self.nodes
    }

    /// The cost model of the node costs.
    pub fn model(&self) -> &CostModel {
        &self.model
    }

    /// Number of tree points (RRT* vertices): [`Tree::nodes`] counts their labels, which is
    /// the same number unless a point keeps more than one label.
    pub fn points(&self) -> usize {
        self.points
    }

    /// The points from the root to node `i` (empty when `i` is out of range).
    pub fn branch(&self, i: usize) -> Vec<Point> {
        let mut out = Vec::new();
        let mut cur = (i < self.nodes.len()).then_some(i);
        while let Some(k) = cur {
            out.push(self.nodes[k].point);
            cur = self.nodes[k].parent;
            if out.len() > self.nodes.len() {
                break; // only a broken tree gets here; check_invariants reports it
            }
        }
        out.reverse();
        out
    }

    /// Checks that the tree is a tree rooted at node 0 (consistent parent/children links,
    /// every node reachable, so no parent cycle) and that every node's stored L, minimum
    /// width and cost equal their recomputation from the root along the parent links; with
    /// `passages`, the edge widths are recomputed from the passage index too. Meant for
    /// tests and debugging: it costs O(n) (plus one crossing query per edge).
    pub fn check_invariants(
        &self,
        passages: Option<&PassageIndex>,
    ) -> Result<(), TreeInvariantError> {
        let n = self.nodes.len();
        let root = self.nodes.first().ok_or(TreeInvariantError::Empty)?;
        if root.parent.is_some() {
            return Err(TreeInvariantError::RootHasParent);
        }
        for (i, node) in self.nodes.iter().enumerate().skip(1) {
            let p = match node.parent {
                Some(p) if p < n && p != i => p,
                _ => return Err(TreeInvariantError::BadParent { node: i }),
            };
            if self.nodes[p].children.iter().filter(|&&c| c == i).count() != 1 {
                return Err(TreeInvariantError::ChildLinks { node: i });
            }
        }
        let mut at: Vec<Option<Point>> = vec![None; self.points];
        for (i, node) in self.nodes.iter().enumerate() {
            match at.get_mut(node.vertex) {
                Some(Some(p)) if *p == node.point => {}
                Some(slot @ None) => *slot = Some(node.point),
                _ => return Err(TreeInvariantError::BadVertex { node: i }),
            }
        }
        for (i, node) in self.nodes.iter().enumerate() {
            if node
                .children
                .iter()
                .any(|&c| c >= n || self.nodes[c].parent != Some(i))
            {
                return Err(TreeInvariantError::ChildLinks { node: i });
            }
        }
        let close = |a: f64, b: f64| {
            a == b
                || (a.is_finite()
                    && b.is_finite()
                    && (a - b).abs() <= INVARIANT_TOL_REL * (1.0 + a.abs().max(b.abs())))
        };
        let mut seen = vec![false; n];
        seen[0] = true;
        let mut stack = vec![0usize];
        let check_root = [
            ("length", root.len, 0.0),
            ("width", root.width, NO_PASSAGE),
            ("cost", root.cost, self.model.cost(0.0, NO_PASSAGE)),
        ];
        for (what, stored, recomputed) in check_root {
            if !close(stored, recomputed) {
                return Err(TreeInvariantError::Inconsistent {
                    node: 0,
                    what,
                    stored,
                    recomputed,
                });
            }
        }
        while let Some(p) = stack.pop() {
            let parent = &self.nodes[p];
            for &c in &parent.children {
                if seen[c] {
                    return Err(TreeInvariantError::Unreachable { node: c });
                }
                seen[c] = true;
                let node = &self.nodes[c];
                let edge_len = parent.point.dist(node.point);
                let edge_width = match passages {
                    Some(idx) if self.model.uses_passages() => {
                        idx.min_crossed_width(&Segment::new(parent.point, node.point))
                    }
                    _ => node.edge_width,
                };
                let len = parent.len + edge_len;
                let width = parent.width.min(edge_width);
                let cost = self.model.cost(len, width);
                for (what, stored, recomputed) in [
                    ("edge length", node.edge_len, edge_len),
                    ("edge width", node.edge_width, edge_width),
                    ("length", node.len, len),
                    ("width", node.width, width),
                    ("cost", node.cost, cost),
                ] {
                    if !close(stored, recomputed) {
                        return Err(TreeInvariantError::Inconsistent {
                            node: c,
                            what,
                            stored,
                            recomputed,
                        });
                    }
                }
                stack.push(c);
            }
        }
        if let Some(i) = seen.iter().position(|s| !s) {
            return Err(TreeInvariantError::Unreachable { node: i });
        }
        Ok(())
    }
}

/// The best start→goal path of a run.
#[derive(Clone, Debug, PartialEq)]
pub struct GoalPath {
    /// From the start exactly to the goal.
    pub path: Path,
    /// Its cost (eq. 10 for the composite cost, px of length otherwise).
    pub cost: f64,
    /// Its length, px.
    pub length: f64,
    /// The minimum width of the valid passages it crosses, px ([`NO_PASSAGE`] if none or
    /// when the cost ignores passages).
    pub min_passage_width: f64,
    /// The tree node the path leaves from for the goal (the goal node itself when the tree
    /// reached the goal exactly).
    pub node: usize,
}

/// What one RRT* run produced.
#[derive(Clone, Debug)]
pub struct RrtRun {
    /// The best path to the goal, `None` when the goal region was never reached.
    pub best: Option<GoalPath>,
    /// Iterations run (≤ `params.iterations`; fewer when the time budget ended the run).
    pub iterations: usize,
    /// Wall-clock time of the run, ms (excluding the set-up of [`RrtStar::new`]).
    pub elapsed_ms: f64,
    /// The final tree.
    pub tree: Tree,
}

impl RrtRun {
    /// Number of tree points ([`Tree::points`]; [`Tree::nodes`] has one per label).
    pub fn nodes(&self) -> usize {
        self.tree.points()
    }

    /// Whether the goal region was reached.
    pub fn reached_goal(&self) -> bool {
        self.best.is_some()
    }
}

/// A prepared planner for one scene, cost and clearance δ: the valid passages, their index
/// and the δ-clearance map are built once and reused by every [`RrtStar::run`].
#[derive(Clone, Debug)]
pub struct RrtStar<'s> {
    scene: &'s Scene,
    params: PlannerParams,
    model: CostModel,
    map: ClearanceMap<'s>,
    passages: Vec<Passage>,
    index: PassageIndex,
    /// γ of the shrinking Near radius, px.
    gamma: f64,
    /// Estimated area of the δ-interior, px².
    free_area: f64,
    /// Points carried with the pivot ([`crate::carry`]), if any.
    carry: Option<Carry<'s>>,
    /// Labels kept per tree point, 1..=[`MAX_LABELS`] ([`RrtStar::with_labels`]).
    labels: usize,
}

fn check_param(
    name: &'static str,
    value: f64,
    ok: bool,
    expected: &'static str,
) -> Result<(), PlanError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(PlanError::BadParameter {
            name,
            value,
            expected,
        })
    }
}

/// Validates the parameters the planner uses (the scenario loader checks them too, but
/// callers may build `PlannerParams` by hand).
pub fn validate(scene: &Scene, params: &PlannerParams, clearance: f64) -> Result<(), PlanError> {
    let (w, h) = (scene.width, scene.height);
    if !(w.is_finite() && h.is_finite() && w > 0.0 && h > 0.0) {
        return Err(PlanError::BadScene {
            width: w,
            height: h,
        });
    }
    let p = params;
    check_param(
        "iterations",
        p.iterations as f64,
        p.iterations > 0,
        "at least 1",
    )?;
    check_param(
        "time_budget_ms",
        p.time_budget_ms,
        p.time_budget_ms > 0.0,
        "a positive time, ms",
    )?;
    check_param(
        "step_px",
        p.step_px,
        p.step_px > 0.0,
        "a positive length, px",
    )?;
    check_param(
        "near_radius_px",
        p.near_radius_px,
        p.near_radius_px > 0.0,
        "a positive length, px",
    )?;
    check_param(
        "goal_radius_px",
        p.goal_radius_px,
        p.goal_radius_px > 0.0,
        "a positive length, px",
    )?;
    check_param(
        "goal_bias",
        p.goal_bias,
        (0.0..=1.0).contains(&p.goal_bias),
        "a probability in [0, 1]",
    )?;
    check_param(
        "min_passage_px",
        p.min_passage(),
        p.min_passage() >= 0.0,
        "a width ≥ 0, px",
    )?;
    check_param(
        "eps_narrow",
        p.eps_narrow,
        p.eps_narrow > 0.0,
        "a positive value",
    )?;
    if let Some(e) = p.eps_open_px {
        check_param("eps_open_px", e, e > 0.0, "a positive width, px")?;
    }
    check_param(
        "clearance",
        clearance,
        clearance >= 0.0,
        "a clearance δ ≥ 0, px",
    )?;
    Ok(())
}

/// The exact clearance of an end point, or why it cannot be planned from/to.
/// Slack taken off a start or goal's own clearance when it is the clearance its edges must
/// keep, px (see [`RrtStar::run`]).
pub const ENDPOINT_CLEARANCE_SLACK_PX: f64 = 1e-6;

fn endpoint_clearance(scene: &Scene, which: Endpoint, p: Point) -> Result<f64, PlanError> {
    if !p.is_finite() {
        return Err(PlanError::NotFinite {
            which,
            x: p.x,
            y: p.y,
        });
    }
    if !scene.in_image(p) {
        return Err(PlanError::OutsideImage {
            which,
            x: p.x,
            y: p.y,
            width: scene.width,
            height: scene.height,
        });
    }
    let (d, i) = scene.clearance(p);
    if d < crate::clearance::MIN_CLEARANCE_PX {
        return Err(PlanError::NotFree {
            which,
            x: p.x,
            y: p.y,
            obstacle: scene.obstacles()[i].name.clone(),
        });
    }
    Ok(d)
}

impl<'s> RrtStar<'s> {
    /// Prepares a planner for `scene` with cost `cost` (overriding `params.cost`) and
    /// sampling clearance δ = `clearance` px. Fails on out-of-range parameters.
    pub fn new(
        scene: &'s Scene,
        params: &PlannerParams,
        cost: CostKind,
        clearance: f64,
    ) -> Result<RrtStar<'s>, PlanError> {
        validate(scene, params, clearance)?;
        let passages = if cost == CostKind::Composite {
            crate::passages::passages_for(scene, params)
        } else {
            Vec::new()
        };
        Ok(Self::with_passages(
            scene, params, cost, clearance, passages,
        ))
    }

    /// Like [`RrtStar::new`] with the valid passages already found (they do not depend on
    /// the cost or δ). Parameters are assumed validated ([`validate`]).
    pub(crate) fn with_passages(
        scene: &'s Scene,
        params: &PlannerParams,
        cost: CostKind,
        clearance: f64,
        passages: Vec<Passage>,
    ) -> RrtStar<'s> {
        let diagonal = scene.width.hypot(scene.height);
        let model = CostModel::new(cost, params, diagonal);
        let index = PassageIndex::new(
            scene,
            if model.uses_passages() {
                &passages
            } else {
                &[]
            },
        );
        let map = ClearanceMap::new(scene, clearance);
        let free_area = scene.width * scene.height * map.free_fraction();
        let gamma = RADIUS_GAMMA_FACTOR * (free_area / std::f64::consts::PI).sqrt();
        RrtStar {
            scene,
            params: params.clone(),
            model,
            map,
            passages,
            index,
            gamma,
            free_area,
            carry: None,
            labels: MAX_LABELS,
        }
    }

    /// The same planner keeping at most `k` labels per tree point (clamped to
    /// 1..=[`MAX_LABELS`]; the default is [`MAX_LABELS`]). Only the composite cost with a
    /// monotone model ([`CostModel::is_monotone`]) uses more than one: its cost Len/f_P has no
    /// optimal substructure, so a point keeps the Pareto set of its (L, w) labels — one label
    /// dominates another when its L is not longer and its w not narrower — and a path to the
    /// goal may leave from any of them. `k = 1` is the plain RRT* of one label per point
    /// (the lowest cost), which can lose the better goal path.
    pub fn with_labels(mut self, k: usize) -> RrtStar<'s> {
        self.labels = k.clamp(1, MAX_LABELS);
        self
    }

    /// Labels kept per tree point in this planner's runs: [`RrtStar::with_labels`] for a
    /// monotone composite cost, 1 otherwise (the length costs have optimal substructure, and
    /// without monotony a narrower prefix is not always worse).
    pub fn labels_per_point(&self) -> usize {
        if self.model.uses_passages() && self.model.is_monotone() {
            self.labels
        } else {
            1
        }
    }

    /// The same planner, its paths also keeping every point of `carried` clear
    /// ([`crate::carry`]).
    pub fn carrying(mut self, carried: &CarriedPoints) -> RrtStar<'s> {
        self.carry = Some(Carry::new(self.scene, carried));
        self
    }

    /// Whether the carried points (none: true) stay clear while the pivot goes `a` → `b`.
    fn carried_free(&self, ends: Option<&CarryEnds>, a: Point, b: Point) -> bool {
        match (&self.carry, ends) {
            (Some(c), Some(e)) => c.edge_free(e, a, b),
            _ => true,
        }
    }

    /// The valid passages of the scene (empty unless the cost is composite).
    pub fn passages(&self) -> &[Passage] {
        &self.passages
    }

    /// The passage index the composite cost uses.
    pub fn passage_index(&self) -> &PassageIndex {
        &self.index
    }

    /// The cost model.
    pub fn model(&self) -> &CostModel {
        &self.model
    }

    /// The δ-clearance map (δ as used, after raising 0 to the minimum clearance).
    pub fn clearance_map(&self) -> &ClearanceMap<'s> {
        &self.map
    }

    /// The narrowest valid passage the edge a→b crosses ([`NO_PASSAGE`] if none, or when the
    /// cost ignores passages).
    fn edge_width(&self, a: Point, b: Point) -> f64 {
        if self.model.uses_passages() {
            self.index.min_crossed_width(&Segment::new(a, b))
        } else {
            NO_PASSAGE
        }
    }

    /// Near(new) in a tree of `n` nodes (the new one counted), by `params.near`.
    fn near(&self, nodes: &NodeGrid, q: Point, n: usize, out: &mut Vec<Neighbour>) {
        let p = &self.params;
        match p.near {
            NearKind::KNearest => nodes.k_nearest(q, k_nearest(n), p.near_radius_px, out),
            NearKind::Radius => nodes.within(q, self.near_radius(n), out),
        }
    }

    fn near_radius(&self, n: usize) -> f64 {
        let p = &self.params;
        let nf = n.max(2) as f64;
        let shrink = self.gamma * (nf.ln() / nf).sqrt();
        shrink.min(p.near_radius_px).max(p.step_px)
    }

    fn sample_free(&self, rng: &mut Rng) -> Option<Point> {
        for _ in 0..MAX_SAMPLE_ATTEMPTS {
            let p = Point::new(
                rng.range(0.0, self.scene.width),
                rng.range(0.0, self.scene.height),
            );
            if self.map.point_free(p) {
                return Some(p);
            }
        }
        None
    }

    /// Grows the tree from `start` towards `goal` (Algorithm 1) and returns the best path
    /// found, if any. Fails when the start or goal is not finite, outside the image, or not
    /// free (inside or touching an obstacle or wall). Not reaching the goal is not an error
    /// here: `best` is `None` ([`crate::plan_pivot`] turns it into [`PlanError::NoPath`]).
    pub fn run(&self, start: Point, goal: Point) -> Result<RrtRun, PlanError> {
        let t0 = Instant::now();
        let delta = self.map.delta();
        // An end point's own clearance less a hair: every edge at it contains it, and the
        // exact segment query recomputes that distance another way, so with the clearance
        // itself as the requirement a rounding tie refused every edge at the end point (a
        // replan from s1 = (283.47, 291.07), 16.57 px from a corner, grew no tree at all).
        let start_req = (endpoint_clearance(self.scene, Endpoint::Start, start)?
            - ENDPOINT_CLEARANCE_SLACK_PX)
            .min(delta);
        let goal_req = (endpoint_clearance(self.scene, Endpoint::Goal, goal)?
            - ENDPOINT_CLEARANCE_SLACK_PX)
            .min(delta);
        let carry = match &self.carry {
            Some(c) => Some(c.ends(self.scene, start, goal)?),
            None => None,
        };
        let ce = carry.as_ref();
        let p = &self.params;
        let model = self.model;
        let mut rng = Rng::derive(p.seed, PLANNER_RNG_STREAM);
        let mut g = Growing::new(
            start,
            start_req,
            &model,
            p.iterations,
            self.labels_per_point(),
        );
        let mut kd = NodeGrid::new(
            self.scene.width,
            self.scene.height,
            p.iterations + 1,
            self.free_area,
        );
        kd.add(start, 0u32);
        let mut s = Scratch {
            k: self.labels_per_point(),
            goal,
            incumbent: f64::INFINITY,
            ..Scratch::default()
        };
        let mut iterations = 0usize;
        let budget = p.time_budget_ms;
        let mut goal_node: Option<usize> = None;
        for it in 0..p.iterations {
            if it % TIME_CHECK_EVERY == 0 && it > 0 && t0.elapsed().as_secs_f64() * 1e3 >= budget {
                break;
            }
            iterations += 1;
            // SampleFree(δ), with goal bias
            let target = if rng.chance(p.goal_bias) {
                goal
            } else {
                match self.sample_free(&mut rng) {
                    Some(q) => q,
                    None => continue,
                }
            };
            let Some(nn) = kd.nearest(target) else {
                break; // unreachable: the root is stored and every target is finite
            };
            let nearest = nn.item as usize;
            let d_near = nn.dist_sq.sqrt();
            if d_near < DUPLICATE_EPS_PX {
                continue;
            }
            let from = g.pts[nearest];
            // Steer
            let new_p = if d_near <= p.step_px {
                target
            } else {
                from + (target - from) * (p.step_px / d_near)
            };
            let is_goal = new_p == goal;
            let new_req = if is_goal { goal_req } else { delta };
            if !is_goal && !self.map.point_free(new_p) {
                continue;
            }
            // ObstacleFree(nearest, new)
            let req = new_req.min(g.req[nearest]);
            if !self.map.segment_free_with(&Segment::new(from, new_p), req)
                || !self.carried_free(ce, from, new_p)
            {
                continue;
            }
            // Near
            self.near(&kd, new_p, g.len() + 1, &mut s.near);
            self.choose_parents(&g, &mut s, nearest, new_p, new_req, ce);
            let new_v = g.push_point(new_p, new_req);
            for (hot, &(parent, d, w)) in s.set_hot.iter().zip(&s.set_edge) {
                g.push_label(new_v, parent as usize, d, w, *hot);
            }
            kd.add(new_p, new_v as u32);
            if is_goal {
                goal_node = Some(new_v);
            }
            self.rewire(&mut g, &mut s, new_v, new_req, ce);
            if s.k > 1 {
                self.track_incumbent(&g, &mut s, new_v, goal_req, ce, it);
            }
        }
        let best = self.best_goal_label(&g, &kd, goal, goal_req, ce, goal_node);
        let (tree, remap) = g.into_tree(model);
        debug_assert_eq!(tree.check_invariants(Some(&self.index)), Ok(()));
        let best = best.and_then(|b| goal_path(&tree, &remap, goal, b));
        Ok(RrtRun {
            best,
            iterations,
            elapsed_ms: t0.elapsed().as_secs_f64() * 1e3,
            tree,
        })
    }

    /// GetParent's start: the labels the nearest point `nearest` gives the new point at
    /// `new_p` into `s.set_hot` / `s.set_edge`, the Near buffers reset, and the other Near
    /// labels that may still count sorted into `s.cands` ([`parent_candidates`]). Returns the
    /// new point's distance bound to the goal and the incumbent for [`hopeless`] (0 and ∞
    /// with one label, where nothing is hopeless).
    fn seed_parents(
        &self,
        g: &Growing,
        s: &mut Scratch,
        nearest: usize,
        new_p: Point,
    ) -> (f64, f64) {
        let (model, k) = (self.model, s.k);
        let from = g.pts[nearest];
        let d0 = from.dist(new_p);
        let w0 = self.edge_width(from, new_p);
        // with more than one label, the goal-path bound ([`hopeless`])
        let (to_goal, inc) = if k > 1 {
            (goal_dist_bound(new_p, s.goal), s.incumbent)
        } else {
            (0.0, f64::INFINITY)
        };
        s.set_hot.clear();
        s.set_edge.clear();
        for &l in g.labels_of(nearest) {
            let h = g.nodes[l as usize].hot;
            let hot = Hot::with_cost(&model, h.len + d0, h.width.min(w0));
            let hop = hopeless(hot.len, hot.lbf, to_goal, inc);
            offer((k, hop), &mut s.set_hot, &mut s.set_edge, hot, (l, d0, w0));
        }
        s.near_free.clear();
        s.near_free.resize(s.near.len(), 0);
        s.near_w.clear();
        s.near_w.resize(s.near.len(), f64::NAN);
        s.near_d.clear();
        s.near_d.extend(s.near.iter().map(|nb| nb.dist_sq.sqrt()));
        // with one label, the cost bound; with more, the labels from the nearest point
        let (thr, set) = if k == 1 {
            (improvement_threshold(s.set_hot[0].cost), &[][..])
        } else {
            s.set_bounds.clear();
            s.set_bounds.extend(
                s.set_hot
                    .iter()
                    .map(|h| (improvement_threshold(h.len), h.lbf)),
            );
            (f64::INFINITY, &s.set_bounds[..])
        };
        parent_candidates(
            (&s.near, &s.near_d),
            g,
            nearest,
            (thr, to_goal, inc),
            set,
            &mut s.near_free,
            &mut s.cands,
        );
        // by (lower bound, label): the lower bound is positive and finite, so its bits sort
        // like its value
        s.cands.sort_unstable();
        (to_goal, inc)
    }

    /// GetParent: into `s.set_hot` / `s.set_edge`, the labels of a new point at `new_p`
    /// (clearance `new_req` px) from its Near points `s.near`, the first of which,
    /// `nearest`, has a known free edge. The nearest point's labels first, then the other
    /// Near labels by increasing cost lower bound: with one label per point, stopping once
    /// the bound cannot beat the best; with more, skipping a candidate that could not enter
    /// the Pareto set even if its edge crossed no passage ([`admit`]). Each free edge's
    /// narrowest crossed passage is found in full (not only below the parent's minimum
    /// width, which would be enough for the cost): the chosen edge stores it, and one walk is
    /// cheaper than a bounded one now and a full one for the winner.
    fn choose_parents(
        &self,
        g: &Growing,
        s: &mut Scratch,
        nearest: usize,
        new_p: Point,
        new_req: f64,
        ce: Option<&CarryEnds>,
    ) {
        let (model, k) = (self.model, s.k);
        let (to_goal, inc) = self.seed_parents(g, s, nearest, new_p);
        for &key in &s.cands {
            let (lb, l, j) = candidate_parts(key);
            let h = g.nodes[l].hot;
            let d = s.near_d[j];
            let bound = Hot {
                len: h.len + d,
                width: h.width,
                cost: lb,
                lbf: h.lbf,
            };
            let hop = hopeless(bound.len, bound.lbf, to_goal, inc);
            if admit(k, &s.set_hot, &bound, hop) == Admit::Reject {
                if k == 1 {
                    break; // sorted by the bound: no later candidate beats the best either
                }
                continue;
            }
            // ObstacleFree first: most candidates that pass the bound are blocked (behind an
            // obstacle), and the answer is kept for Rewire
            let i = s.near[j].item as usize;
            if s.near_free[j] == 0 {
                let req = new_req.min(g.req[i]);
                let free = self
                    .map
                    .segment_free_with(&Segment::new(g.pts[i], new_p), req)
                    && self.carried_free(ce, g.pts[i], new_p);
                s.near_free[j] = if free { 1 } else { 2 };
            }
            if s.near_free[j] == 2 {
                continue;
            }
            if s.near_w[j].is_nan() {
                s.near_w[j] = self.edge_width(g.pts[i], new_p);
            }
            let w = s.near_w[j];
            let hot = Hot::with_cost(&model, h.len + d, h.width.min(w));
            let hop = hopeless(hot.len, hot.lbf, to_goal, inc);
            offer(
                (k, hop),
                &mut s.set_hot,
                &mut s.set_edge,
                hot,
                (l as u32, d, w),
            );
        }
    }

    /// Rewire (Algorithm 1, line 10): offers every Near point `s.near[j]` (distance
    /// `s.near_d[j]` px, edge state `s.near_free[j]`) a label through each label of the new
    /// point `new_v` (clearance `new_req` px), in Near order, and carries out what [`admit`]
    /// decides; with one label per point, [`RrtStar::rewire_one`]. The checks are pure, so
    /// their order only matters for speed: the cheap ones first, then ObstacleFree (about
    /// half fail) before the passage walk. More than one label implies a monotone cost, so no
    /// rewire closes a cycle ([`admit`]). Not inlined: apart from the main loop, its loop
    /// keeps its slices in registers.
    #[inline(never)]
    fn rewire(
        &self,
        g: &mut Growing,
        s: &mut Scratch,
        new_v: usize,
        new_req: f64,
        ce: Option<&CarryEnds>,
    ) {
        if s.k == 1 {
            return self.rewire_one(g, s, new_v, new_req, ce);
        }
        debug_assert!(self.model.is_monotone());
        let new_p = g.pts[new_v];
        // the new point's labels: (label, values, point of its parent); a rewire never
        // changes them (the new point has no Near entry of its own)
        let mut new_labels = [(0usize, Hot::ZERO, 0usize); MAX_LABELS];
        let ids = g.labels_of(new_v);
        for (slot, &l) in new_labels.iter_mut().zip(ids) {
            let l = l as usize;
            let parent_v = g.vertex[g.nodes[l].parent as usize] as usize;
            *slot = (l, g.nodes[l].hot, parent_v);
        }
        let new_labels = &new_labels[..ids.len()];
        for (nb, (&d, &free)) in s.near.iter().zip(s.near_d.iter().zip(&s.near_free)) {
            let x = nb.item as usize;
            if (x == 0) | (free == 2) | (d < DUPLICATE_EPS_PX) {
                continue;
            }

            // read on first need: the point, its distance to the goal ([`hopeless`]), the
            // edge state and width
            let mut px: Option<Point> = None;
            let mut to_goal: Option<f64> = None;
            let mut free = free;
            let mut w_edge: Option<f64> = None;
            for &(l, hn, parent_v) in new_labels {
                if parent_v == x {
                    continue;
                }
                // the best this label can give x: the lower bound is linear in the length
                let bound = Hot {
                    len: hn.len + d,
                    width: hn.width,
                    cost: (hn.len + d) * hn.lbf,
                    lbf: hn.lbf,
                };
                // x has labels, so a hopeless candidate is rejected ([`admit`])
                if admit(s.k, g.mirrored(x), &bound, false) == Admit::Reject {
                    continue;
                }
                let px = *px.get_or_insert(g.pts[x]);
                let mut is_hopeless = |h: &Hot| {
                    let to_goal = *to_goal.get_or_insert_with(|| goal_dist_bound(px, s.goal));
                    hopeless(h.len, h.lbf, to_goal, s.incumbent)
                };
                if is_hopeless(&bound) {
                    continue;
                }
                if free == 0 {
                    let req = new_req.min(g.req[x]);
                    let ok = self.map.segment_free_with(&Segment::new(new_p, px), req)
                        && self.carried_free(ce, new_p, px);
                    free = if ok { 1 } else { 2 };
                }
                if free == 2 {
                    break;
                }
                // in full: most edges that get here are rewired, and store it
                let w = *w_edge.get_or_insert_with(|| self.edge_width(new_p, px));
                let hot = Hot::with_cost(&self.model, hn.len + d, hn.width.min(w));
                let a = admit(s.k, g.mirrored(x), &hot, is_hopeless(&hot));
                g.apply(x, a, l, (d, w), hot, &self.model, &mut s.stack);
            }
        }
    }

    /// [`RrtStar::rewire`] with one label per point (label i is point i): re-links every
    /// Near point that the new point `new_v` gives a strictly lower cost, in one branch-free
    /// test per Near point before any edge is looked at.
    fn rewire_one(
        &self,
        g: &mut Growing,
        s: &mut Scratch,
        new_v: usize,
        new_req: f64,
        ce: Option<&CarryEnds>,
    ) {
        let model = self.model;
        let hn = g.nodes[new_v].hot;
        let parent = g.nodes[new_v].parent as usize;
        let new_p = g.pts[new_v];
        // see rewire: only a non-monotone cost can close a cycle
        let monotone = model.is_monotone();
        let mut ancestors_marked = monotone;
        for (nb, (&d, &free)) in s.near.iter().zip(s.near_d.iter().zip(&s.near_free)) {
            let x = nb.item as usize;
            let cost_x = g.nodes[x].hot.cost;
            // the lower bound is linear in the length: (L + d) · lower_bound(1, w)
            let lb = (hn.len + d) * hn.lbf;
            if !((lb < improvement_threshold(cost_x))
                & (x != parent)
                & (x != 0)
                & (free != 2)
                & (d >= DUPLICATE_EPS_PX))
            {
                continue;
            }
            if !ancestors_marked {
                g.mark_ancestors(new_v);
                ancestors_marked = true;
            }
            if !monotone && g.is_marked(x) {
                continue; // would close a parent cycle
            }
            let req = new_req.min(g.req[x]);
            let px = g.pts[x];
            if free == 0
                && !(self.map.segment_free_with(&Segment::new(new_p, px), req)
                    && self.carried_free(ce, new_p, px))
            {
                continue;
            }
            // in full: most edges that get here are rewired, and store it
            let w = self.edge_width(new_p, px);
            let c = model.cost(hn.len + d, hn.width.min(w));
            if c >= improvement_threshold(cost_x) {
                continue;
            }
            g.reparent(x, new_v, d, w, &model, &mut s.stack);
        }
    }

    /// With more than one label per point, keeps `s.incumbent` (the cheapest goal path so
    /// far) up to date: records the new point `new_v` when it is within `goal_radius_px` of the
    /// goal with a free edge to it (clearance `goal_req` px), and re-evaluates the recorded
    /// points' labels then and every [`TIME_CHECK_EVERY`] iterations (`it`), as rewiring
    /// lowers their costs.
    fn track_incumbent(
        &self,
        g: &Growing,
        s: &mut Scratch,
        new_v: usize,
        goal_req: f64,
        ce: Option<&CarryEnds>,
        it: usize,
    ) {
        let p = g.pts[new_v];
        let goal = s.goal;
        let mut added = false;
        if p.dist(goal) <= self.params.goal_radius_px {
            let req = goal_req.min(g.req[new_v]);
            if p == goal
                || (self.map.segment_free_with(&Segment::new(p, goal), req)
                    && self.carried_free(ce, p, goal))
            {
                s.goal_pts
                    .push((new_v, p.dist(goal), self.edge_width(p, goal)));
                added = true;
            }
        }
        if !added && (!it.is_multiple_of(TIME_CHECK_EVERY) || s.goal_pts.is_empty()) {
            return;
        }
        for &(v, d, we) in &s.goal_pts {
            for &l in g.labels_of(v) {
                let h = g.nodes[l as usize].hot;
                let c = self.model.cost(h.len + d, h.width.min(we));
                s.incumbent = s.incumbent.min(c);
            }
        }
    }

    /// The best way to the goal: among the tree points within `goal_radius_px` of `goal`
    /// (and the goal point itself, `goal_node`), every label of every point whose edge to the
    /// goal is free (clearance `goal_req` px), or that is at the goal; the one whose path
    /// completed to the goal costs least. Returns (label, cost, length px, minimum width px),
    /// `None` when no label reaches the goal.
    fn best_goal_label(
        &self,
        g: &Growing,
        kd: &NodeGrid,
        goal: Point,
        goal_req: f64,
        ce: Option<&CarryEnds>,
        goal_node: Option<usize>,
    ) -> Option<(usize, f64, f64, f64)> {
        let r = self.params.goal_radius_px;
        let mut found = Vec::new();
        kd.within(goal, r, &mut found);
        let mut near: Vec<usize> = found.iter().map(|nb| nb.item as usize).collect();
        near.extend(goal_node);
        near.sort_unstable();
        near.dedup();
        let mut best: Option<(usize, f64, f64, f64)> = None;
        for v in near {
            let p = g.pts[v];
            // (edge length, edge width) to the goal
            let edge = if p == goal {
                None
            } else {
                let req = goal_req.min(g.req[v]);
                if !self.map.segment_free_with(&Segment::new(p, goal), req)
                    || !self.carried_free(ce, p, goal)
                {
                    continue;
                }
                Some((p.dist(goal), self.edge_width(p, goal)))
            };
            for &l in g.labels_of(v) {
                let h = g.nodes[l as usize].hot;
                let (cost, len, width) = match edge {
                    None => (h.cost, h.len, h.width),
                    Some((d, we)) => {
                        let w = h.width.min(we);
                        (self.model.cost(h.len + d, w), h.len + d, w)
                    }
                };
                if best.is_none_or(|b| cost < b.1) {
                    best = Some((l as usize, cost, len, width));
                }
            }
        }
        best
    }
}

/// The [`GoalPath`] of the goal label `(label, cost, length, width)` of
/// [`RrtStar::best_goal_label`] in `tree` (`remap`: label → tree node, from
/// [`Growing::into_tree`]). `None` if the label was dropped or its path is degenerate.
fn goal_path(
    tree: &Tree,
    remap: &[u32],
    goal: Point,
    (label, cost, length, min_passage_width): (usize, f64, f64, f64),
) -> Option<GoalPath> {
    let node = *remap.get(label)?;
    if node == NO_NODE {
        return None;
    }
    let node = node as usize;
    let mut pts = tree.branch(node);
    if pts.last() != Some(&goal) {
        pts.push(goal);
    }
    let path = Path::new(pts).ok()?;
    Some(GoalPath {
        path,
        cost,
        length,
        min_passage_width,
        node,
    })
}

/// Whether a label of `len` px from the root and unit cost bound `lbf` ([`Hot`]) at a point
/// `to_goal` px from the goal cannot lead to a goal path cheaper than `incumbent`: any
/// extension of it is at least `len + to_goal` long and no wider, so it costs at least
/// (len + to_goal) · lbf. `incumbent` is the cheapest goal path found so far (∞ before one).
#[inline]
fn hopeless(len: f64, lbf: f64, to_goal: f64, incumbent: f64) -> bool {
    (len + to_goal) * lbf >= incumbent
}

/// A lower bound of the distance from `p` to `goal`, px: √(Δx² + Δy²) (cheaper than
/// `hypot`) less a relative 10⁻¹², more than its rounding error.
#[inline]
fn goal_dist_bound(p: Point, goal: Point) -> f64 {
    let (dx, dy) = (p.x - goal.x, p.y - goal.y);
    (dx * dx + dy * dy).sqrt() * (1.0 - 1e-12)
}

/// Offers a candidate label (values `hot`, edge `(parent label, length px, width px)`) to the
/// labels being chosen for a new point (`hots`, `edges`, in step), keeping at most `k`
/// ([`admit`]).
fn offer(
    (k, hopeless): (usize, bool),
    hots: &mut Vec<Hot>,
    edges: &mut Vec<(u32, f64, f64)>,
    hot: Hot,
    edge: (u32, f64, f64),
) {
    match admit(k, hots, &hot, hopeless) {
        Admit::Reject => {}
        Admit::Push => {
            hots.push(hot);
            edges.push(edge);
        }
        Admit::Replace { slot, also } => {
            hots[slot] = hot;
            edges[slot] = edge;
            for s in (0..hots.len()).rev() {
                if also & (1 << s) != 0 {
                    hots.remove(s);
                    edges.remove(s);
                }
            }
        }
    }
}

/// Scratch buffers of one run, reused by every iteration.
#[derive(Default)]
struct Scratch {
    /// Near of the new point.
    near: Vec<Neighbour>,
    /// Per Near point (by position in the Near list): its distance to the new point, px.
    near_d: Vec<f64>,
    /// Per Near point: whether its edge to the new point is free (0 unknown, 1 free,
    /// 2 blocked); GetParent and Rewire look at the same edges.
    near_free: Vec<u8>,
    /// Per Near point: the narrowest passage its edge to the new point crosses, px (NaN
    /// while unknown); GetParent's, for the labels of one point.
    near_w: Vec<f64>,
    /// GetParent candidates as sortable keys: (lower bound bits, label, position in Near).
    cands: Vec<u128>,
    /// Subtree walks.
    stack: Vec<u32>,
    /// GetParent's labels for the new point: their values…
    set_hot: Vec<Hot>,
    /// …and their (parent label, edge length px, edge width px).
    set_edge: Vec<(u32, f64, f64)>,
    /// GetParent's first filter with more than one label ([`parent_candidates`]).
    set_bounds: Vec<(f64, f64)>,
    /// Labels per point ([`RrtStar::labels_per_point`]).
    k: usize,
    /// The goal of the run.
    goal: Point,
    /// With more than one label per point: the cheapest goal path found so far (∞ before
    /// one), from `goal_pts`; see [`hopeless`].
    incumbent: f64,
    /// With more than one label per point: the points within `goal_radius_px` of the goal
    /// with a free edge to it, with that edge's length and narrowest width, px.
    goal_pts: Vec<(usize, f64, f64)>,
}

/// k(n) = ⌈[`K_NEAREST_FACTOR`] · ln n⌉ of k-nearest RRT*, at least 1.
pub fn k_nearest(n: usize) -> usize {
    let nf = n.max(2) as f64;
    ((K_NEAREST_FACTOR * nf.ln()).ceil() as usize).max(1)
}

/// GetParent's first filter: into `cands`, the [`candidate_key`]s of the labels of the Near
/// points `near` (distances `near_d` px; other than `nearest`, not duplicates of the new
/// point) whose cost lower bound is below `thr`, that are not [`hopeless`] (`to_goal` px
/// from the goal, against `incumbent`) and that no label of `set` rules out even if their
/// edge crossed no passage (`set`: per label already chosen, the [`improvement_threshold`]
/// of its length and its `lbf`; [`admit`] with more than one label), in Near order.
/// `near_free` (sized like `near`) marks `nearest` free and the others unknown. With one
/// label per point (label i is point i) the loop is branch-free. Not inlined: on its own,
/// the loop keeps its slices in registers.
#[inline(never)]
fn parent_candidates(
    (near, near_d): (&[Neighbour], &[f64]),
    g: &Growing,
    nearest: usize,
    (thr, to_goal, incumbent): (f64, f64, f64),
    set: &[(f64, f64)],
    near_free: &mut [u8],
    cands: &mut Vec<u128>,
) {
    if !g.mirror {
        // one label per point, label i is point i: branch-free
        cands.clear();
        cands.resize(near.len(), 0);
        let mut nc = 0usize;
        for (j, ((nb, &d), free)) in near
            .iter()
            .zip(near_d)
            .zip(near_free.iter_mut())
            .enumerate()
        {
            let i = nb.item as usize;
            let h = &g.nodes[i].hot;
            let lb = (h.len + d) * h.lbf;
            let is_nearest = i == nearest;
            *free = u8::from(is_nearest);
            cands[nc] = candidate_key(lb, i, j);
            nc += usize::from(!is_nearest & (d >= DUPLICATE_EPS_PX) & (lb < thr));
        }
        cands.truncate(nc);
        return;
    }
    cands.clear();
    for (j, ((nb, &d), free)) in near
        .iter()
        .zip(near_d)
        .zip(near_free.iter_mut())
        .enumerate()
    {
        let i = nb.item as usize;
        let is_nearest = i == nearest;
        *free = u8::from(is_nearest);
        if is_nearest | (d < DUPLICATE_EPS_PX) {
            continue;
        }
        for (slot, &l) in g.labels_of(i).iter().enumerate() {
            let h = g.hot_at(i, slot, l as usize);
            let lb = (h.len + d) * h.lbf;
            let len = h.len + d;
            if (lb < thr)
                & !hopeless(len, h.lbf, to_goal, incumbent)
                & !set.iter().any(|&(t, f)| (len >= t) & (h.lbf >= f))
            {
                cands.push(candidate_key(lb, l as usize, j));
            }
        }
    }
}

/// A cost `new` improves on `old` when it is below this ([`IMPROVEMENT_EPS_REL`]).
#[inline]
fn improvement_threshold(old: f64) -> f64 {
    old - IMPROVEMENT_EPS_REL * (1.0 + old.abs())
}

/// The sort key of a GetParent candidate: node `i` at position `j` of the Near list with cost
/// lower bound `lb` (positive and finite, so its bits order like its value); keys order by
/// (lb, i).
fn candidate_key(lb: f64, i: usize, j: usize) -> u128 {
    (u128::from(lb.to_bits()) << 64) | ((i as u128) << 32) | j as u128
}

/// `(lb, i, j)` of a [`candidate_key`].
fn candidate_parts(key: u128) -> (f64, usize, usize) {
    (
        f64::from_bits((key >> 64) as u64),
        ((key >> 32) as u32) as usize,
        (key as u32) as usize,
    )
}

/// The per-node values the Near loops read, packed together for the cache.
#[derive(Clone, Copy, Debug)]
struct Hot {
    len: f64,
    width: f64,
    cost: f64,
    /// `model.lower_bound(1, width)`: the cost lower bound of any extension of length ℓ
    /// (from the root) is ℓ · lbf.
    lbf: f64,
}

impl Hot {
    /// A placeholder (buffers).
    const ZERO: Hot = Hot {
        len: 0.0,
        width: 0.0,
        cost: 0.0,
        lbf: 0.0,
    };

    fn new(model: &CostModel, len: f64, width: f64, cost: f64) -> Hot {
        Hot {
            len,
            width,
            cost,
            lbf: model.lower_bound(1.0, width),
        }
    }

    /// [`Hot::new`] with the cost computed, `model.cost(len, width)`.
    #[inline]
    fn with_cost(model: &CostModel, len: f64, width: f64) -> Hot {
        let (cost, lbf) = model.cost_and_unit_bound(len, width);
        Hot {
            len,
            width,
            cost,
            lbf,
        }
    }
}

/// What GetParent, Rewire and the subtree updates read and write of a node, in one cache line.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct Node {
    hot: Hot,
    /// (edge length, edge width) from the parent
    edge: (f64, f64),
    parent: u32,
    /// Children as intrusive doubly linked lists (no allocation per node): the first child,
    /// and each node's previous and next sibling ([`NO_NODE`] at the ends).
    first_child: u32,
    prev_sibling: u32,
    next_sibling: u32,
}

/// The label ids (indices into [`Growing::nodes`]) of one tree point, the first `n` used.
#[derive(Clone, Copy, Debug)]
struct LabelIds {
    ids: [u32; MAX_LABELS],
    n: u8,
}

impl LabelIds {
    const EMPTY: LabelIds = LabelIds {
        ids: [NO_NODE; MAX_LABELS],
        n: 0,
    };

    fn one(l: usize) -> LabelIds {
        let mut set = LabelIds::EMPTY;
        set.ids[0] = l as u32;
        set.n = 1;
        set
    }

    fn as_slice(&self) -> &[u32] {
        &self.ids[..usize::from(self.n)]
    }
}

/// The tree while it grows. A tree point (RRT* vertex: `pts`, `req`, `labels`) holds one or
/// more labels; a label (`nodes`, `vertex`, `mark`) is a path from the root, with its parent
/// label, its children and its L, minimum width and cost. With one label per point label i
/// is point i. The labels' cache lines are apart from the points (the Near loops touch the
/// points only for the few edges they test).
struct Growing {
    pts: Vec<Point>,
    req: Vec<f64>,
    /// Per point, its labels.
    labels: Vec<LabelIds>,
    nodes: Vec<Node>,
    /// Per label, its point ([`NO_NODE`] once the label was dropped, [`Growing::drop_label`]).
    vertex: Vec<u32>,
    /// Per label, the stamp of the last [`Growing::mark_ancestors`] that marked it.
    mark: Vec<u32>,
    /// The current mark stamp (0 marks nothing).
    stamp: u32,
    /// Whether the last marking ran into a parent cycle (then every label counts as marked).
    mark_cycle: bool,
    /// Whether `mirror_hot` mirrors the label values (with more than one label per point;
    /// with one, label i is point i and the Near loops read the label itself).
    mirror: bool,
    /// Per point (when `mirror`), the values of its labels in the order of [`LabelIds`]: the
    /// Near loops read one point's labels from one place.
    mirror_hot: Vec<[Hot; MAX_LABELS]>,
}

/// `parent` of the root.
const NO_PARENT: u32 = u32::MAX;

/// The end of a child list, an unused label slot, a dropped label's point.
const NO_NODE: u32 = u32::MAX;

impl Growing {
    /// A tree of the root `start` (clearance `start_req` px), room for `capacity` points,
    /// keeping `k` labels per point.
    fn new(start: Point, start_req: f64, model: &CostModel, capacity: usize, k: usize) -> Growing {
        let cap = capacity.min(1 << 20) + 1;
        let label_cap = if k > 1 { 2 * cap } else { cap };
        let mut g = Growing {
            pts: Vec::with_capacity(cap),
            req: Vec::with_capacity(cap),
            labels: Vec::with_capacity(cap),
            nodes: Vec::with_capacity(label_cap),
            vertex: Vec::with_capacity(label_cap),
            mark: Vec::with_capacity(label_cap),
            stamp: 0,
            mark_cycle: false,
            mirror: k > 1,
            mirror_hot: Vec::with_capacity(if k > 1 { cap } else { 0 }),
        };
        let root = Hot::new(model, 0.0, NO_PASSAGE, model.cost(0.0, NO_PASSAGE));
        g.pts.push(start);
        g.req.push(start_req);
        g.labels.push(LabelIds::one(0));
        if g.mirror {
            g.mirror_hot.push([root; MAX_LABELS]);
        }
        g.nodes.push(Node {
            hot: root,
            edge: (0.0, NO_PASSAGE),
            parent: NO_PARENT,
            first_child: NO_NODE,
            prev_sibling: NO_NODE,
            next_sibling: NO_NODE,
        });
        g.vertex.push(0);
        g.mark.push(0);
        g
    }

    /// Number of tree points.
    fn len(&self) -> usize {
        self.pts.len()
    }

    /// The labels of point `v`.
    fn labels_of(&self, v: usize) -> &[u32] {
        self.labels[v].as_slice()
    }

    /// The values of the labels of point `v` when [`Growing::mirror`] is on (else empty).
    #[inline]
    fn mirrored(&self, v: usize) -> &[Hot] {
        match self.mirror_hot.get(v) {
            Some(h) => &h[..usize::from(self.labels[v].n)],
            None => &[],
        }
    }

    /// The values of label `l`, the `slot`-th of its point `v`.
    #[inline]
    fn hot_at(&self, v: usize, slot: usize, l: usize) -> &Hot {
        if self.mirror {
            &self.mirror_hot[v][slot]
        } else {
            &self.nodes[l].hot
        }
    }

    /// Stores the values of label `l`, mirrored into its point's [`LabelIds`].
    #[inline]
    fn set_hot(&mut self, l: usize, hot: Hot) {
        self.nodes[l].hot = hot;
        if self.mirror {
            let v = self.vertex[l] as usize;
            let set = &self.labels[v];
            let n = usize::from(set.n);
            if let Some(slot) = set.ids[..n].iter().position(|&x| x as usize == l) {
                self.mirror_hot[v][slot] = hot;
            }
        }
    }

    /// Adds a point with no label yet ([`Growing::push_label`] gives it its first).
    fn push_point(&mut self, p: Point, req: f64) -> usize {
        let v = self.pts.len();
        self.pts.push(p);
        self.req.push(req);
        self.labels.push(LabelIds::EMPTY);
        if self.mirror {
            self.mirror_hot.push([Hot::ZERO; MAX_LABELS]);
        }
        v
    }

    /// Adds a label to point `v` (which has fewer than [`MAX_LABELS`]) under label `parent`
    /// with the edge (`d` px, narrowest width `w` px) and its values `hot`.
    fn push_label(&mut self, v: usize, parent: usize, d: f64, w: f64, hot: Hot) -> usize {
        let l = self.nodes.len();
        self.nodes.push(Node {
            hot,
            edge: (d, w),
            parent: parent as u32,
            first_child: NO_NODE,
            prev_sibling: NO_NODE,
            next_sibling: NO_NODE,
        });
        self.vertex.push(v as u32);
        self.mark.push(0);
        self.link_child(parent, l);
        let set = &mut self.labels[v];
        debug_assert!(usize::from(set.n) < MAX_LABELS);
        set.ids[usize::from(set.n)] = l as u32;
        if self.mirror {
            self.mirror_hot[v][usize::from(set.n)] = hot;
        }
        set.n += 1;
        l
    }

    /// Takes label `l` (no children left) out of the tree and of its point's labels. Its slot
    /// in `nodes` stays, marked dropped; [`Growing::into_tree`] leaves it out.
    fn drop_label(&mut self, l: usize) {
        let parent = self.nodes[l].parent;
        if parent != NO_PARENT {
            self.unlink_child(parent as usize, l);
        }
        let v = self.vertex[l] as usize;
        self.vertex[l] = NO_NODE;
        let set = &mut self.labels[v];
        let n = usize::from(set.n);
        if let Some(pos) = set.ids[..n].iter().position(|&x| x as usize == l) {
            set.ids.copy_within(pos + 1..n, pos);
            set.ids[n - 1] = NO_NODE;
            if self.mirror {
                self.mirror_hot[v].copy_within(pos + 1..n, pos);
            }
            set.n -= 1;
        }
    }

    /// Puts `x` at the head of `parent`'s child list.
    fn link_child(&mut self, parent: usize, x: usize) {
        let head = self.nodes[parent].first_child;
        self.nodes[x].prev_sibling = NO_NODE;
        self.nodes[x].next_sibling = head;
        if head != NO_NODE {
            self.nodes[head as usize].prev_sibling = x as u32;
        }
        self.nodes[parent].first_child = x as u32;
    }

    /// Takes `x` out of the child list of its parent `parent`.
    fn unlink_child(&mut self, parent: usize, x: usize) {
        let (prev, next) = (self.nodes[x].prev_sibling, self.nodes[x].next_sibling);
        if prev == NO_NODE {
            self.nodes[parent].first_child = next;
        } else {
            self.nodes[prev as usize].next_sibling = next;
        }
        if next != NO_NODE {
            self.nodes[next as usize].prev_sibling = prev;
        }
        self.nodes[x].prev_sibling = NO_NODE;
        self.nodes[x].next_sibling = NO_NODE;
    }

    /// The children of `k`, most recently linked first.
    fn children(&self, k: usize) -> impl Iterator<Item = u32> + '_ {
        let mut c = self.nodes[k].first_child;
        std::iter::from_fn(move || {
            (c != NO_NODE).then(|| {
                let out = c;
                c = self.nodes[c as usize].next_sibling;
                out
            })
        })
    }

    /// Marks `b` and its ancestors, unmarking every other node ([`Growing::is_marked`]).
    fn mark_ancestors(&mut self, b: usize) {
        if self.stamp == u32::MAX {
            self.mark.fill(0);
            self.stamp = 0;
        }
        self.stamp += 1;
        self.mark_cycle = false;
        let mut k = b as u32;
        let mut steps = 0usize;
        while k != NO_PARENT {
            self.mark[k as usize] = self.stamp;
            k = self.nodes[k as usize].parent;
            steps += 1;
            if steps > self.pts.len() {
                self.mark_cycle = true; // a cycle already: refuse anything more
                return;
            }
        }
    }

    /// Whether `a` was marked by the last [`Growing::mark_ancestors`] (every node is when that
    /// found a parent cycle).
    fn is_marked(&self, a: usize) -> bool {
        self.mark_cycle || self.mark[a] == self.stamp
    }

    /// Re-links label `x` under label `new_parent` with the given edge and recomputes L, the
    /// minimum width and the cost of `x` and of its whole subtree.
    fn reparent(
        &mut self,
        x: usize,
        new_parent: usize,
        d: f64,
        w: f64,
        model: &CostModel,
        stack: &mut Vec<u32>,
    ) {
        let old = self.nodes[x].parent;
        if old != NO_PARENT {
            self.unlink_child(old as usize, x);
        }
        self.nodes[x].parent = new_parent as u32;
        self.nodes[x].edge = (d, w);
        self.link_child(new_parent, x);
        stack.clear();
        stack.push(x as u32);
        self.propagate(model, stack);
    }

    /// Recomputes L, the minimum width and the cost of the labels on `stack` and of their
    /// subtrees from their parents' values (emptying `stack`).
    fn propagate(&mut self, model: &CostModel, stack: &mut Vec<u32>) {
        while let Some(k) = stack.pop() {
            let k = k as usize;
            let hp = self.nodes[self.nodes[k].parent as usize].hot;
            let (el, ew) = self.nodes[k].edge;
            let len = hp.len + el;
            let width = hp.width.min(ew);
            self.set_hot(k, Hot::with_cost(model, len, width));
            let mut c = self.nodes[k].first_child;
            while c != NO_NODE {
                stack.push(c);
                c = self.nodes[c as usize].next_sibling;
            }
        }
    }

    /// Moves the children of label `from` under label `to` (a label of the same point, so
    /// the edges stay) and recomputes their subtrees.
    fn move_children(&mut self, from: usize, to: usize, model: &CostModel, stack: &mut Vec<u32>) {
        stack.clear();
        while self.nodes[from].first_child != NO_NODE {
            let c = self.nodes[from].first_child as usize;
            self.unlink_child(from, c);
            self.nodes[c].parent = to as u32;
            self.link_child(to, c);
            stack.push(c as u32);
        }
        self.propagate(model, stack);
    }

    /// Carries out `admit` for a candidate label of point `v` under label `parent` with the
    /// edge (`d` px, width `w` px) and values `hot`: a new label, or the replaced label
    /// re-linked in place (its subtree follows) and the other dominated ones merged into it.
    /// Returns whether the labels of `v` changed.
    #[allow(clippy::too_many_arguments)]
    fn apply(
        &mut self,
        v: usize,
        admit: Admit,
        parent: usize,
        (d, w): (f64, f64),
        hot: Hot,
        model: &CostModel,
        stack: &mut Vec<u32>,
    ) -> bool {
        match admit {
            Admit::Reject => false,
            Admit::Push => {
                self.push_label(v, parent, d, w, hot);
                true
            }
            Admit::Replace { slot, also } => {
                let set = self.labels[v];
                let keep = set.ids[slot] as usize;
                self.reparent(keep, parent, d, w, model, stack);
                for (s, &m) in set.as_slice().iter().enumerate() {
                    if also & (1 << s) != 0 {
                        self.move_children(m as usize, keep, model, stack);
                        self.drop_label(m as usize);
                    }
                }
                true
            }
        }
    }

    /// The finished tree: one [`TreeNode`] per label still in use, in label order, and for
    /// every label its index in the tree ([`NO_NODE`] for a dropped one).
    fn into_tree(self, model: CostModel) -> (Tree, Vec<u32>) {
        let mut remap = vec![NO_NODE; self.nodes.len()];
        let mut n = 0u32;
        for (l, r) in remap.iter_mut().enumerate() {
            if self.vertex[l] != NO_NODE {
                *r = n;
                n += 1;
            }
        }
        let nodes = (0..self.nodes.len())
            .filter(|&l| self.vertex[l] != NO_NODE)
            .map(|l| {
                let v = self.vertex[l] as usize;
                let node = &self.nodes[l];
                let mut children: Vec<usize> = self
                    .children(l)
                    .map(|c| remap[c as usize] as usize)
                    .collect();
                children.sort_unstable();
                TreeNode {
                    point: self.pts[v],
                    vertex: v,
                    parent: (node.parent != NO_PARENT)
                        .then(|| remap[node.parent as usize] as usize),
                    children,
                    edge_len: node.edge.0,
                    edge_width: node.edge.1,
                    len: node.hot.len,
                    width: node.hot.width,
                    cost: node.hot.cost,
                    required_clearance: self.req[v],
                }
            })
            .collect();
        let tree = Tree {
            nodes,
            model,
            points: self.pts.len(),
        };
        (tree, remap)
    }
}

/// What GetParent or Rewire does with a candidate label at a tree point ([`admit`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Admit {
    /// Dropped: a kept label dominates it (or, with one label, costs no more).
    Reject,
    /// Kept as a new label.
    Push,
    /// Kept in place of label `slot` (position in the point's labels); the labels at the
    /// positions of the bit mask `also` are dominated by it too and go.
    Replace {
        /// The position of the label it replaces.
        slot: usize,
        /// Bit mask of the positions of the other labels it dominates.
        also: u8,
    },
}

/// Whether a point that keeps at most `k` labels, now `have`, keeps the candidate label `c`
/// (values from the root; `lbf` is 1/f_P with a monotone model, [`Hot`]), and in place of
/// which.
///
/// * `k = 1` — plain RRT*: `c` replaces the label if its cost is lower by more than
///   [`IMPROVEMENT_EPS_REL`].
/// * `k > 1` — Pareto set: `c` is rejected unless, against every kept label, it is shorter
///   (by more than [`IMPROVEMENT_EPS_REL`]) or strictly wider (larger f_P). It then replaces
///   every kept label it dominates (L ≤ and f_P ≥): the first in place, the others merged
///   into it. Dominating none, it is added while fewer than `k` are kept; with `k` kept it
///   replaces the costliest one if it costs less by [`IMPROVEMENT_EPS_REL`] (so the lowest
///   cost is never lost, as in plain RRT*), and is rejected otherwise.
///
/// With `k > 1` a `hopeless` candidate (one that cannot beat the best goal path found so far,
/// [`hopeless`]) is rejected too, unless the point has no label yet: it dominates only labels
/// that are hopeless as well, and it would only cost Near and subtree work.
///
/// Never accepts a descendant of a kept label (it is longer and no wider), so re-linking a
/// kept label onto `c`'s parent never closes a cycle when the cost is monotone.
#[inline]
fn admit(k: usize, have: &[Hot], c: &Hot, hopeless: bool) -> Admit {
    if have.is_empty() {
        return Admit::Push;
    }
    if k <= 1 {
        return if c.cost < improvement_threshold(have[0].cost) {
            Admit::Replace { slot: 0, also: 0 }
        } else {
            Admit::Reject
        };
    }
    if hopeless {
        return Admit::Reject;
    }
    let mut dominated = 0u8;
    for (s, h) in have.iter().enumerate() {
        let shorter = c.len < improvement_threshold(h.len);
        let wider = c.lbf < h.lbf;
        if !(shorter || wider) {
            return Admit::Reject;
        }
        if c.len <= h.len && c.lbf <= h.lbf {
            dominated |= 1 << s;
        }
    }
    if dominated != 0 {
        let slot = dominated.trailing_zeros() as usize;
        return Admit::Replace {
            slot,
            also: dominated & !(1 << slot),
        };
    }
    if have.len() < k {
        return Admit::Push;
    }
    let (slot, worst) = have
        .iter()
        .enumerate()
        .fold((0, f64::NEG_INFINITY), |(bs, bc), (s, h)| {
            if h.cost > bc {
                (s, h.cost)
            } else {
                (bs, bc)
            }
        });
    if c.cost < improvement_threshold(worst) {
        Admit::Replace { slot, also: 0 }
    } else {
        Admit::Reject
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dom_proto::{Obstacle, Polygon};

    fn grown() -> (Scene, PlannerParams) {
        let scene = Scene::new(
            200.0,
            120.0,
            vec![Obstacle {
                name: "A".into(),
                polygon: Polygon::rect(Point::new(90.0, 30.0), Point::new(20.0, 60.0)),
            }],
        );
        let params = PlannerParams {
            iterations: 400,
            time_budget_ms: 1e9,
            ..PlannerParams::default()
        };
        (scene, params)
    }

    #[test]
    fn the_checker_catches_broken_trees() {
        let (scene, params) = grown();
        let planner = RrtStar::new(&scene, &params, CostKind::Composite, 2.0).unwrap();
        let run = planner
            .run(Point::new(10.0, 60.0), Point::new(190.0, 60.0))
            .unwrap();
        let idx = planner.passage_index();
        assert_eq!(run.tree.check_invariants(Some(idx)), Ok(()));
        let n = run.tree.nodes().len();
        assert!(n > 50);
        // a wrong cost deep in the tree
        let mut t = run.tree.clone();
        let leaf = (1..n).find(|&i| t.nodes[i].children.is_empty()).unwrap();
        t.nodes[leaf].cost *= 1.5;
        assert!(matches!(
            t.check_invariants(Some(idx)),
            Err(TreeInvariantError::Inconsistent { what: "cost", .. })
        ));
        // a parent cycle: two nodes made each other's parent (links kept consistent)
        let mut t = run.tree.clone();
        let a = (1..n).find(|&i| t.nodes[i].parent != Some(0)).unwrap();
        let b = t.nodes[a].parent.unwrap();
        let b_parent = t.nodes[b].parent.unwrap();
        t.nodes[b_parent].children.retain(|&c| c != b);
        t.nodes[b].parent = Some(a);
        t.nodes[a].children.push(b);
        assert!(matches!(
            t.check_invariants(None),
            Err(TreeInvariantError::Unreachable { .. })
        ));
        // a stale minimum passage width below a rewired node
        let mut t = run.tree.clone();
        let k = (1..n)
            .find(|&i| t.nodes[i].width != NO_PASSAGE)
            .expect("some path crosses a passage (A–wall gaps)");
        t.nodes[k].width = NO_PASSAGE;
        assert!(matches!(
            t.check_invariants(None),
            Err(TreeInvariantError::Inconsistent { what: "width", .. })
        ));
    }

    /// The composite model of the example: f_P = w for 10 < w < 1000.
    fn label_model() -> CostModel {
        let p = PlannerParams {
            min_passage_px: Some(10.0),
            eps_open_px: Some(1000.0),
            ..PlannerParams::default()
        };
        CostModel::new(CostKind::Composite, &p, 1000.0)
    }

    #[test]
    fn a_dearer_wider_label_is_kept_and_wins_further_on() {
        let m = label_model();
        let a = Hot::with_cost(&m, 100.0, 30.0); // cost 3.33
        let b = Hot::with_cost(&m, 400.0, 100.0); // cost 4
        assert!(a.cost < b.cost);
        // one label: B never replaces A; the Pareto set keeps both
        assert_eq!(admit(1, &[a], &b, false), Admit::Reject);
        assert_eq!(admit(MAX_LABELS, &[a], &b, false), Admit::Push);
        // 200 px on through no passage, B is the better prefix: 600/100 = 6 < 300/30 = 10
        let on = |h: &Hot| Hot::with_cost(&m, h.len + 200.0, h.width.min(NO_PASSAGE));
        assert!(on(&b).cost < on(&a).cost);
        assert_eq!((on(&a).cost, on(&b).cost), (10.0, 6.0));
    }

    #[test]
    fn admit_keeps_a_bounded_pareto_set() {
        let m = label_model();
        let h = |len: f64, w: f64| Hot::with_cost(&m, len, w);
        let have = [h(100.0, 30.0), h(200.0, 50.0), h(300.0, 80.0)];
        // dominated (longer, no wider) or equal: rejected
        assert_eq!(admit(4, &have, &h(150.0, 30.0), false), Admit::Reject);
        assert_eq!(admit(4, &have, &h(200.0, 50.0), false), Admit::Reject);
        // shorter and wider than the last two: the first in place, the other merged
        assert_eq!(
            admit(4, &have, &h(190.0, 90.0), false),
            Admit::Replace {
                slot: 1,
                also: 0b100
            }
        );
        // non-dominated with room: added; hopeless: rejected unless the point has none
        let c = h(250.0, 60.0);
        assert_eq!(admit(4, &have, &c, false), Admit::Push);
        assert_eq!(admit(4, &have, &c, true), Admit::Reject);
        assert_eq!(admit(4, &[], &c, true), Admit::Push);
        // full: the costliest label (200/50 = 4) goes for a cheaper one (250/60 = 4.17 is
        // not), else the candidate is rejected
        assert_eq!(admit(3, &have, &c, false), Admit::Reject);
        let cheap = h(160.0, 45.0); // 3.56, dominating none
        assert_eq!(
            admit(3, &have, &cheap, false),
            Admit::Replace { slot: 1, also: 0 }
        );
        // one label: the cost alone decides, by more than IMPROVEMENT_EPS_REL
        assert_eq!(admit(1, &have[..1], &cheap, false), Admit::Reject);
        assert_eq!(
            admit(1, &have[..1], &h(120.0, 40.0), false),
            Admit::Replace { slot: 0, also: 0 }
        );
        assert_eq!(admit(1, &have[..1], &have[0], false), Admit::Reject);
    }

    #[test]
    fn labels_are_tree_nodes_and_goal_paths_follow_them() {
        let (scene, params) = grown();
        let planner = RrtStar::new(&scene, &params, CostKind::Composite, 2.0).unwrap();
        assert_eq!(planner.labels_per_point(), MAX_LABELS);
        let run = planner
            .run(Point::new(10.0, 60.0), Point::new(190.0, 60.0))
            .unwrap();
        let t = &run.tree;
        assert_eq!(t.check_invariants(Some(planner.passage_index())), Ok(()));
        assert!(t.nodes().len() >= t.points());
        let best = run.best.expect("reaches the goal");
        let mut pts = t.branch(best.node);
        if pts.last() != Some(&Point::new(190.0, 60.0)) {
            pts.push(Point::new(190.0, 60.0));
        }
        assert_eq!(best.path.points(), &pts[..]);
        // a node given another point's position is caught
        let mut broken = t.clone();
        let i = (1..broken.nodes.len())
            .find(|&i| broken.nodes[i].vertex != broken.nodes[i - 1].vertex)
            .unwrap();
        broken.nodes[i].vertex = broken.nodes[i - 1].vertex;
        assert!(broken.check_invariants(None).is_err());
        // the length cost keeps one label per point: node i is point i
        let planner = RrtStar::new(&scene, &params, CostKind::Length, 2.0).unwrap();
        assert_eq!(planner.labels_per_point(), 1);
        let run = planner
            .run(Point::new(10.0, 60.0), Point::new(190.0, 60.0))
            .unwrap();
        assert_eq!(run.tree.nodes().len(), run.tree.points());
        assert!(run
            .tree
            .nodes()
            .iter()
            .enumerate()
            .all(|(i, n)| n.vertex == i));
    }

    #[test]
    fn start_closer_than_delta_is_allowed() {
        // δ = 10 but the start is 3 px from the wall: its edges need only 3 px
        let (scene, params) = grown();
        let planner = RrtStar::new(&scene, &params, CostKind::Length, 10.0).unwrap();
        let run = planner
            .run(Point::new(3.0, 60.0), Point::new(190.0, 60.0))
            .unwrap();
        let best = run.best.expect("reaches the goal");
        assert_eq!(best.path.start(), Point::new(3.0, 60.0));
        let req = run.tree.nodes()[0].required_clearance;
        assert!(
            (req - (3.0 - ENDPOINT_CLEARANCE_SLACK_PX)).abs() < 1e-12,
            "{req}"
        );
    }

    #[test]
    fn a_start_whose_clearance_ties_with_its_edges_grows_a_tree() {
        // A realtime replan of the narrow-passage task from s1 = (283.47, 291.07), 16.57 px
        // from E2's corner with δ = 18, grew no tree: with the start's own clearance as its
        // edges' requirement, the exact segment query refused every edge by a rounding tie.
        let rect = |x0: f64, y0: f64, x1: f64, y1: f64| {
            Polygon::rect(Point::new(x0, y0), Point::new(x1 - x0, y1 - y0))
        };
        let scene = Scene::new(
            640.0,
            480.0,
            vec![
                Obstacle {
                    name: "E1".into(),
                    polygon: rect(300.0, 0.0, 360.0, 130.0),
                },
                Obstacle {
                    name: "E2".into(),
                    polygon: rect(300.0, 210.0, 360.0, 290.0),
                },
                Obstacle {
                    name: "E3".into(),
                    polygon: rect(300.0, 400.0, 360.0, 480.0),
                },
            ],
        );
        let params = PlannerParams::default();
        let planner = RrtStar::new(&scene, &params, CostKind::Length, 18.0).unwrap();
        let start = Point::new(283.4652487436741, 291.0688827542177);
        let run = planner.run(start, Point::new(555.0, 175.0)).unwrap();
        assert!(
            run.tree.nodes().len() > 1000,
            "{} nodes",
            run.tree.nodes().len()
        );
        let best = run.best.expect("reaches the goal");
        assert_eq!(best.path.start(), start);
    }
}
