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
//! * The run stops at whichever ends first: `iterations` or `time_budget_ms` of wall clock.
//!   With the time budget reached first the result depends on the machine's speed; with the
//!   iteration budget reached first the same seed gives the same plan.
//!
//! The best path ends exactly at the goal: among the tree nodes within `goal_radius_px` of the
//! goal (the goal node itself, once a goal-biased step reaches it, included) the one whose
//! path, completed by a free edge to the goal, has the lowest cost.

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

/// Stream number of the planner's generator derived from `params.seed`.
pub const PLANNER_RNG_STREAM: u64 = 0x504c_414e; // "PLAN"

/// One node of the RRT* tree.
#[derive(Clone, Debug, PartialEq)]
pub struct TreeNode {
    /// Position, px.
    pub point: Point,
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

/// The RRT* tree: nodes with parent and children links and their costs.
#[derive(Clone, Debug)]
pub struct Tree {
    nodes: Vec<TreeNode>,
    model: CostModel,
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
    /// Number of tree nodes.
    pub fn nodes(&self) -> usize {
        self.tree.nodes().len()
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
        let mut g = Growing::new(start, start_req, &model, p.iterations);
        let mut kd = NodeGrid::new(
            self.scene.width,
            self.scene.height,
            p.iterations + 1,
            self.free_area,
        );
        kd.add(start, 0u32);
        let mut near: Vec<Neighbour> = Vec::new();
        let improves = |new: f64, old: f64| new < improvement_threshold(old);
        // GetParent candidates as sortable keys: (lower bound bits, node, position in Near)
        let mut cands: Vec<u128> = Vec::new();
        // per Near node (by position in the Near list): its distance to the new node, px
        let mut near_d: Vec<f64> = Vec::new();
        // per Near node (by position in the Near list): whether its edge to the new node is
        // free (0 unknown, 1 free, 2 blocked); GetParent and Rewire look at the same edges.
        let mut near_free: Vec<u8> = Vec::new();
        let mut stack: Vec<u32> = Vec::new();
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
            self.near(&kd, new_p, g.len() + 1, &mut near);
            // GetParent: the nearest node first (its edge is known free), then the others by
            // increasing cost lower bound, stopping once the bound cannot beat the best.
            // Each free edge's narrowest crossed passage is found in full (not only below
            // the parent's minimum width, which would be enough for the cost): the chosen
            // edge stores it, and one walk is cheaper than a bounded one now and a full one
            // for the winner.
            let d0 = from.dist(new_p);
            let h0 = g.nodes[nearest].hot;
            let w0 = self.edge_width(from, new_p);
            let mut best = (nearest, d0, w0, model.cost(h0.len + d0, h0.width.min(w0)));
            near_free.clear();
            near_free.resize(near.len(), 0);
            near_d.clear();
            near_d.extend(near.iter().map(|nb| nb.dist_sq.sqrt()));
            parent_candidates(
                &near,
                &near_d,
                &g.nodes,
                nearest,
                improvement_threshold(best.3),
                &mut near_free,
                &mut cands,
            );
            // by (lower bound, node): the lower bound is positive and finite, so its bits sort
            // like its value
            cands.sort_unstable();
            for &key in &cands {
                let (lb, i, j) = candidate_parts(key);
                if !improves(lb, best.3) {
                    break;
                }
                let d = near_d[j];
                // ObstacleFree first: most candidates that pass the bound are blocked (behind
                // an obstacle), and the answer is kept for Rewire
                let req = new_req.min(g.req[i]);
                let free = self
                    .map
                    .segment_free_with(&Segment::new(g.pts[i], new_p), req)
                    && self.carried_free(ce, g.pts[i], new_p);
                near_free[j] = if free { 1 } else { 2 };
                if !free {
                    continue;
                }
                let h = g.nodes[i].hot;
                let w = self.edge_width(g.pts[i], new_p);
                let c = model.cost(h.len + d, h.width.min(w));
                if improves(c, best.3) {
                    best = (i, d, w, c);
                }
            }
            let (parent, d, w, c) = best;
            let hp = g.nodes[parent].hot;
            let new_i = g.push(
                new_p,
                parent,
                d,
                w,
                Hot::new(&model, hp.len + d, hp.width.min(w), c),
                new_req,
            );
            kd.add(new_p, new_i as u32);
            if is_goal {
                goal_node = Some(new_i);
            }
            self.rewire(
                &mut g, &near, &near_d, &near_free, new_i, parent, new_req, ce, &mut stack,
            );
        }
        let tree = g.into_tree(model);
        debug_assert_eq!(tree.check_invariants(Some(&self.index)), Ok(()));
        let best = self.best_goal_path(&tree, &kd, goal, goal_req, ce, goal_node);
        Ok(RrtRun {
            best,
            iterations,
            elapsed_ms: t0.elapsed().as_secs_f64() * 1e3,
            tree,
        })
    }

    /// Rewire (Algorithm 1, line 10): re-links every Near node `near[j]` (distance `near_d[j]`
    /// px, edge state `near_free[j]`) that the new node `new_i` (parent `parent`, clearance
    /// `new_req` px) gives a strictly lower cost, in Near order. The checks are pure, so their
    /// order only matters for speed: the cheap ones first, then ObstacleFree (about half
    /// fail) before the passage walk. Not inlined: apart from the main loop, its loop keeps
    /// its slices in registers.
    #[allow(clippy::too_many_arguments)]
    #[inline(never)]
    fn rewire(
        &self,
        g: &mut Growing,
        near: &[Neighbour],
        near_d: &[f64],
        near_free: &[u8],
        new_i: usize,
        parent: usize,
        new_req: f64,
        ce: Option<&CarryEnds>,
        stack: &mut Vec<u32>,
    ) {
        let model = self.model;
        let hn = g.nodes[new_i].hot;
        let new_p = g.pts[new_i];
        // the ancestors of the new node (a rewire of a non-ancestor keeps them), marked on
        // first need: rewiring one of them would close a parent cycle. A monotone cost never
        // lets a path through the new node beat an ancestor's cost, so there is nothing to
        // mark.
        let mut ancestors_marked = model.is_monotone();
        for (nb, (&d, &free)) in near.iter().zip(near_d.iter().zip(near_free)) {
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
                g.mark_ancestors(new_i);
                ancestors_marked = true;
            }
            if !model.is_monotone() && g.is_marked(x) {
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
            g.reparent(x, new_i, d, w, &model, stack);
        }
    }

    fn best_goal_path(
        &self,
        tree: &Tree,
        kd: &NodeGrid,
        goal: Point,
        goal_req: f64,
        ce: Option<&CarryEnds>,
        goal_node: Option<usize>,
    ) -> Option<GoalPath> {
        let nodes = tree.nodes();
        let r = self.params.goal_radius_px;
        let mut found = Vec::new();
        kd.within(goal, r, &mut found);
        let mut near: Vec<usize> = found.iter().map(|nb| nb.item as usize).collect();
        near.extend(goal_node);
        near.sort_unstable();
        near.dedup();
        let mut best: Option<(f64, usize, f64, f64)> = None;
        for i in near {
            let n = &nodes[i];
            let (cost, len, width) = if n.point == goal {
                (n.cost, n.len, n.width)
            } else {
                let req = goal_req.min(n.required_clearance);
                if !self
                    .map
                    .segment_free_with(&Segment::new(n.point, goal), req)
                    || !self.carried_free(ce, n.point, goal)
                {
                    continue;
                }
                let d = n.point.dist(goal);
                let w = n.width.min(self.edge_width(n.point, goal));
                (self.model.cost(n.len + d, w), n.len + d, w)
            };
            if best.is_none_or(|b| cost < b.0) {
                best = Some((cost, i, len, width));
            }
        }
        let (cost, node, length, min_passage_width) = best?;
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
}

/// k(n) = ⌈[`K_NEAREST_FACTOR`] · ln n⌉ of k-nearest RRT*, at least 1.
pub fn k_nearest(n: usize) -> usize {
    let nf = n.max(2) as f64;
    ((K_NEAREST_FACTOR * nf.ln()).ceil() as usize).max(1)
}

/// GetParent's first filter, branch-free: into `cands`, the [`candidate_key`]s of the Near
/// nodes (other than `nearest`, not duplicates of the new point) whose cost lower bound is
/// below `thr`, in Near order; `near_free` (sized like `near`) marks `nearest` free and the
/// others unknown. Not inlined: on its own, the loop keeps its slices in registers.
#[inline(never)]
fn parent_candidates(
    near: &[Neighbour],
    near_d: &[f64],
    nodes: &[Node],
    nearest: usize,
    thr: f64,
    near_free: &mut [u8],
    cands: &mut Vec<u128>,
) {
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
        let h = &nodes[i].hot;
        let lb = (h.len + d) * h.lbf;
        let is_nearest = i == nearest;
        *free = u8::from(is_nearest);
        cands[nc] = candidate_key(lb, i, j);
        nc += usize::from(!is_nearest & (d >= DUPLICATE_EPS_PX) & (lb < thr));
    }
    cands.truncate(nc);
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

/// The tree while it grows: the nodes' cache lines, and their points and clearances apart (the
/// Near loops touch the points only for the few edges they test).
struct Growing {
    pts: Vec<Point>,
    nodes: Vec<Node>,
    req: Vec<f64>,
    /// Per node, the stamp of the last [`Growing::mark_ancestors`] that marked it.
    mark: Vec<u32>,
    /// The current mark stamp (0 marks nothing).
    stamp: u32,
    /// Whether the last marking ran into a parent cycle (then every node counts as marked).
    mark_cycle: bool,
}

/// `parent` of the root.
const NO_PARENT: u32 = u32::MAX;

/// The end of a child list.
const NO_NODE: u32 = u32::MAX;

impl Growing {
    fn new(start: Point, start_req: f64, model: &CostModel, capacity: usize) -> Growing {
        let cap = capacity.min(1 << 20) + 1;
        let mut g = Growing {
            pts: Vec::with_capacity(cap),
            nodes: Vec::with_capacity(cap),
            req: Vec::with_capacity(cap),
            mark: Vec::with_capacity(cap),
            stamp: 0,
            mark_cycle: false,
        };
        g.pts.push(start);
        g.nodes.push(Node {
            hot: Hot::new(model, 0.0, NO_PASSAGE, model.cost(0.0, NO_PASSAGE)),
            edge: (0.0, NO_PASSAGE),
            parent: NO_PARENT,
            first_child: NO_NODE,
            prev_sibling: NO_NODE,
            next_sibling: NO_NODE,
        });
        g.req.push(start_req);
        g.mark.push(0);
        g
    }

    fn len(&self) -> usize {
        self.pts.len()
    }

    fn push(&mut self, p: Point, parent: usize, d: f64, w: f64, hot: Hot, req: f64) -> usize {
        let i = self.pts.len();
        self.pts.push(p);
        self.nodes.push(Node {
            hot,
            edge: (d, w),
            parent: parent as u32,
            first_child: NO_NODE,
            prev_sibling: NO_NODE,
            next_sibling: NO_NODE,
        });
        self.req.push(req);
        self.mark.push(0);
        self.link_child(parent, i);
        i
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

    /// Re-links `x` under `new_parent` with the given edge and recomputes L, the minimum
    /// width and the cost of `x` and of its whole subtree.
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
        while let Some(k) = stack.pop() {
            let k = k as usize;
            let hp = self.nodes[self.nodes[k].parent as usize].hot;
            let (el, ew) = self.nodes[k].edge;
            let len = hp.len + el;
            let width = hp.width.min(ew);
            self.nodes[k].hot = Hot::with_cost(model, len, width);
            let mut c = self.nodes[k].first_child;
            while c != NO_NODE {
                stack.push(c);
                c = self.nodes[c as usize].next_sibling;
            }
        }
    }

    fn into_tree(self, model: CostModel) -> Tree {
        let nodes = self
            .pts
            .iter()
            .enumerate()
            .map(|(i, &point)| TreeNode {
                point,
                parent: (self.nodes[i].parent != NO_PARENT)
                    .then_some(self.nodes[i].parent as usize),
                children: {
                    let mut ch: Vec<usize> = self.children(i).map(|c| c as usize).collect();
                    ch.sort_unstable();
                    ch
                },
                edge_len: self.nodes[i].edge.0,
                edge_width: self.nodes[i].edge.1,
                len: self.nodes[i].hot.len,
                width: self.nodes[i].hot.width,
                cost: self.nodes[i].hot.cost,
                required_clearance: self.req[i],
            })
            .collect();
        Tree { nodes, model }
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
