//! RRT* of Algorithm 1 with the node cost of Algorithm 2 (eq. 10–11), on a kd-tree.
//!
//! * **SampleFree(δ)** draws uniform points of the image until one is at least δ from every
//!   obstacle and wall (at most [`MAX_SAMPLE_ATTEMPTS`] draws per iteration); with probability
//!   `goal_bias` the goal itself is the sample.
//! * **Nearest / Near** are kd-tree queries (kiddo). The Near radius shrinks like
//!   γ (ln n / n)^{1/2} (the RRT* rate in 2-D), capped by `near_radius_px` and never below
//!   `step_px`.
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

use crate::clearance::ClearanceMap;
use crate::cost::{CostModel, NO_PASSAGE};
use crate::error::{Endpoint, PlanError};
use crate::passages::{find_passages, PassageIndex};
use dom_proto::scenario::{CostKind, PlannerParams};
use dom_proto::{Passage, Path, Point, Rng, Scene, Segment};
use kiddo::{KdTree, SquaredEuclidean};
use std::time::Instant;

/// Draws per iteration before SampleFree gives up (the iteration then adds no node).
pub const MAX_SAMPLE_ATTEMPTS: usize = 64;

/// A candidate parent must lower a node's cost by more than this fraction (of 1 + cost) to
/// be taken; it breaks float ties deterministically and keeps rewiring from oscillating.
pub const IMPROVEMENT_EPS_REL: f64 = 1e-9;

/// Samples closer than this to an existing node are dropped (duplicates would give
/// zero-length edges and degenerate kd-tree buckets), px.
pub const DUPLICATE_EPS_PX: f64 = 1e-9;

/// The wall clock is read every this many iterations.
pub const TIME_CHECK_EVERY: usize = 16;

/// γ of the shrinking Near radius r(n) = γ (ln n / n)^{1/2} is this factor times
/// (A / π)^{1/2}, A the image area: the 2-D γ_RRT* bound 2 (1 + 1/d)^{1/d} (μ(X_free)/ζ_d)^{1/d}
/// with the image area as an upper bound of μ(X_free).
pub const RADIUS_GAMMA_FACTOR: f64 = 2.449_489_742_783_178; // 2·√(3/2)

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
    #[error("the tree has no root")]
    Empty,
    #[error("the root has a parent")]
    RootHasParent,
    #[error("node {node} has no valid parent")]
    BadParent { node: usize },
    #[error("node {node} is missing from, or repeated in, its parent's children")]
    ChildLinks { node: usize },
    #[error("node {node} is not reachable from the root (a parent cycle)")]
    Unreachable { node: usize },
    #[error(
        "node {node}: stored {what} {stored} but recomputation from the root gives {recomputed}"
    )]
    Inconsistent {
        node: usize,
        what: &'static str,
        stored: f64,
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
            (a == b) || (a - b).abs() <= INVARIANT_TOL_REL * (1.0 + a.abs().max(b.abs()))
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
        p.min_passage_px,
        p.min_passage_px >= 0.0,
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
            find_passages(scene)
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
        let widest = passages.iter().map(|p| p.width).fold(0.0, f64::max);
        let model = CostModel::new(cost, params, diagonal, widest);
        let index = PassageIndex::new(
            scene,
            if model.uses_passages() {
                &passages
            } else {
                &[]
            },
        );
        RrtStar {
            scene,
            params: params.clone(),
            model,
            map: ClearanceMap::new(scene, clearance),
            passages,
            index,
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

    fn edge_width(&self, a: Point, b: Point) -> f64 {
        if self.model.uses_passages() {
            self.index.min_crossed_width(&Segment::new(a, b))
        } else {
            NO_PASSAGE
        }
    }

    fn near_radius(&self, n: usize) -> f64 {
        let p = &self.params;
        let gamma = RADIUS_GAMMA_FACTOR
            * (self.scene.width * self.scene.height / std::f64::consts::PI).sqrt();
        let nf = n.max(2) as f64;
        let shrink = gamma * (nf.ln() / nf).sqrt();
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
        let start_req = endpoint_clearance(self.scene, Endpoint::Start, start)?.min(delta);
        let goal_req = endpoint_clearance(self.scene, Endpoint::Goal, goal)?.min(delta);
        let p = &self.params;
        let model = self.model;
        let mut rng = Rng::derive(p.seed, PLANNER_RNG_STREAM);
        let mut nodes: Vec<TreeNode> = Vec::with_capacity(p.iterations.min(1 << 20) + 1);
        nodes.push(TreeNode {
            point: start,
            parent: None,
            children: Vec::new(),
            edge_len: 0.0,
            edge_width: NO_PASSAGE,
            len: 0.0,
            width: NO_PASSAGE,
            cost: model.cost(0.0, NO_PASSAGE),
            required_clearance: start_req,
        });
        let mut kd: KdTree<f64, 2> = KdTree::with_capacity(p.iterations.clamp(64, 1 << 20));
        kd.add(&[start.x, start.y], 0);
        let improves = |new: f64, old: f64| new < old - IMPROVEMENT_EPS_REL * (1.0 + old.abs());
        let mut cands: Vec<(f64, usize, f64)> = Vec::new();
        let mut stack: Vec<usize> = Vec::new();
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
            let nn = kd.nearest_one::<SquaredEuclidean>(&[target.x, target.y]);
            let nearest = nn.item as usize;
            let d_near = nn.distance.sqrt();
            if d_near < DUPLICATE_EPS_PX {
                continue;
            }
            let from = nodes[nearest].point;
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
            let req = new_req.min(nodes[nearest].required_clearance);
            if !self.map.segment_free_with(&Segment::new(from, new_p), req) {
                continue;
            }
            // Near
            let r = self.near_radius(nodes.len() + 1);
            let near = kd.within_unsorted::<SquaredEuclidean>(&[new_p.x, new_p.y], r * r);
            // GetParent: the nearest node first (its edge is known free), then the others by
            // increasing cost lower bound, stopping once the bound cannot beat the best.
            let d0 = from.dist(new_p);
            let w0 = self.edge_width(from, new_p);
            let mut best = (
                nearest,
                d0,
                w0,
                model.cost(nodes[nearest].len + d0, nodes[nearest].width.min(w0)),
            );
            cands.clear();
            for nb in &near {
                let i = nb.item as usize;
                if i == nearest {
                    continue;
                }
                let d = nb.distance.sqrt();
                if d < DUPLICATE_EPS_PX {
                    continue;
                }
                cands.push((model.lower_bound(nodes[i].len + d, nodes[i].width), i, d));
            }
            cands.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            for &(lb, i, d) in &cands {
                if !improves(lb, best.3) {
                    break;
                }
                let w = self.edge_width(nodes[i].point, new_p);
                let c = model.cost(nodes[i].len + d, nodes[i].width.min(w));
                if !improves(c, best.3) {
                    continue;
                }
                let req = new_req.min(nodes[i].required_clearance);
                if self
                    .map
                    .segment_free_with(&Segment::new(nodes[i].point, new_p), req)
                {
                    best = (i, d, w, c);
                }
            }
            let (parent, d, w, c) = best;
            let new_i = nodes.len();
            let len = nodes[parent].len + d;
            nodes.push(TreeNode {
                point: new_p,
                parent: Some(parent),
                children: Vec::new(),
                edge_len: d,
                edge_width: w,
                len,
                width: nodes[parent].width.min(w),
                cost: c,
                required_clearance: new_req,
            });
            nodes[parent].children.push(new_i);
            kd.add(&[new_p.x, new_p.y], new_i as u64);
            if is_goal {
                goal_node = Some(new_i);
            }
            // Rewire
            for nb in &near {
                let x = nb.item as usize;
                if x == parent || x == 0 {
                    continue;
                }
                let d = nb.distance.sqrt();
                if d < DUPLICATE_EPS_PX {
                    continue;
                }
                let (new_len, new_w) = (nodes[new_i].len, nodes[new_i].width);
                if !improves(model.lower_bound(new_len + d, new_w), nodes[x].cost) {
                    continue;
                }
                let w = self.edge_width(new_p, nodes[x].point);
                let c = model.cost(new_len + d, new_w.min(w));
                if !improves(c, nodes[x].cost) {
                    continue;
                }
                if is_ancestor(&nodes, x, new_i) {
                    continue; // would close a parent cycle
                }
                let req = new_req.min(nodes[x].required_clearance);
                if !self
                    .map
                    .segment_free_with(&Segment::new(new_p, nodes[x].point), req)
                {
                    continue;
                }
                // re-link x under new_i
                if let Some(old) = nodes[x].parent {
                    if let Some(pos) = nodes[old].children.iter().position(|&k| k == x) {
                        nodes[old].children.swap_remove(pos);
                    }
                }
                nodes[x].parent = Some(new_i);
                nodes[x].edge_len = d;
                nodes[x].edge_width = w;
                nodes[new_i].children.push(x);
                propagate(&mut nodes, &model, x, &mut stack);
            }
        }
        let tree = Tree { nodes, model };
        let best = self.best_goal_path(&tree, &kd, goal, goal_req, goal_node);
        Ok(RrtRun {
            best,
            iterations,
            elapsed_ms: t0.elapsed().as_secs_f64() * 1e3,
            tree,
        })
    }

    fn best_goal_path(
        &self,
        tree: &Tree,
        kd: &KdTree<f64, 2>,
        goal: Point,
        goal_req: f64,
        goal_node: Option<usize>,
    ) -> Option<GoalPath> {
        let nodes = tree.nodes();
        let r = self.params.goal_radius_px;
        let mut near: Vec<usize> = kd
            .within_unsorted::<SquaredEuclidean>(&[goal.x, goal.y], r * r)
            .iter()
            .map(|nb| nb.item as usize)
            .collect();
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

/// Whether `a` is `b` or one of its ancestors.
fn is_ancestor(nodes: &[TreeNode], a: usize, b: usize) -> bool {
    let mut cur = Some(b);
    let mut steps = 0usize;
    while let Some(k) = cur {
        if k == a {
            return true;
        }
        cur = nodes[k].parent;
        steps += 1;
        if steps > nodes.len() {
            return true; // a cycle already: refuse anything more
        }
    }
    false
}

/// Recomputes L, the minimum width and the cost of `root` and its whole subtree from their
/// parents.
fn propagate(nodes: &mut [TreeNode], model: &CostModel, root: usize, stack: &mut Vec<usize>) {
    stack.clear();
    stack.push(root);
    while let Some(x) = stack.pop() {
        if let Some(p) = nodes[x].parent {
            let (pl, pw) = (nodes[p].len, nodes[p].width);
            let n = &mut nodes[x];
            n.len = pl + n.edge_len;
            n.width = pw.min(n.edge_width);
            n.cost = model.cost(n.len, n.width);
        }
        stack.extend_from_slice(&nodes[x].children);
    }
}
