//! Fast δ-clearance queries: "is this point / segment at least δ px from every obstacle and
//! wall?" — the SampleFree(δ) and ObstacleFree tests of Algorithm 1.
//!
//! The exact answer needs the distance to every obstacle polygon; this module precomputes, for
//! one δ, a grid of [`FINE_CELL_PX`] cells classified once against the scene:
//!
//! * **free** — every point of the (closed) cell is at least δ from every obstacle;
//! * **blocked** — every point of the cell is closer than δ to some obstacle;
//! * **mixed** — neither; the cell keeps the (few) obstacles that come within δ of it, and a
//!   query that reaches it is decided exactly against those.
//!
//! The classification uses the 1-Lipschitz property of the distance to a set: with `d` the
//! distance at the cell centre and `r` the half diagonal, the cell is free when `d − r ≥ δ` and
//! blocked when `d + r < δ`. It is built in two levels (coarse cells of [`COARSE_CELL_PX`] pick
//! the candidate obstacles, fine cells use only those), so construction costs a few thousand
//! polygon distances instead of one per fine cell and obstacle. Answers are exact: a query
//! only skips the polygon test where the classification proves the outcome.
//!
//! The distance used for "blocked" is the signed one (negative inside an obstacle, by the depth
//! to its boundary), which is 1-Lipschitz too: a cell whose centre lies deeper than `r − δ`
//! inside an obstacle is blocked even when δ is smaller than the half diagonal.
//!
//! A segment query that the classification of its midpoint cell does not settle tests the
//! obstacles listed in the [`LIST_CELL_PX`] cells it passes through (every obstacle within δ
//! of the cell). A convex obstacle is tested with separating axes first (its edge normals and
//! the segment's normal): a gap of at least the clearance proves the segment clear, no gap at
//! all proves it blocked, and only the near misses in between take the exact edge distances.

use crate::grid::{Grid, CELL_MARGIN_PX};
use dom_proto::{Aabb, Point, Polygon, Scene, Segment};

/// Side of the classified cells, px. Smaller cells leave fewer "mixed" cells near obstacles
/// (fewer exact tests per query) but take longer to build; 4 px is the best of that trade on
/// the 500×300, 60-obstacle benchmark scenes (`dom bench plan`).
pub const FINE_CELL_PX: f64 = 4.0;

/// Side of the coarse cells that select candidate obstacles for the fine cells, px.
pub const COARSE_CELL_PX: f64 = 32.0;

/// How far beyond δ the map records clearance lower bounds, px. A segment whose midpoint's
/// cell is known to be at least δ + half its length from every obstacle is free without
/// walking it (the distance is 1-Lipschitz); this covers edges up to 2 × this long. Larger
/// values cover longer edges in open space but cost more polygon distances to build.
pub const LIPSCHITZ_REACH_PX: f64 = 16.0;

/// Side of the cells that list, for segment queries, the obstacles within δ of them, px. A
/// steer step (25 px by default) passes through 2–4 of them.
pub const LIST_CELL_PX: f64 = 16.0;

/// Margin of the separating-axis decisions, px: a gap must beat the clearance by this much to
/// prove a segment clear, and be below −this to prove it blocked; everything closer takes the
/// exact test, so float round-off of the projections never changes an answer.
const SAT_MARGIN_PX: f64 = 1e-7;

/// Relative tolerance of the convexity check: a vertex may lie this far (relative to the
/// edge line's offset) beyond an edge line of a convex polygon, from the round-off of its
/// coordinates. The halfspaces then differ from the polygon by far less than
/// [`MIN_CLEARANCE_PX`].
const CONVEX_TOL_REL: f64 = 1e-12;

/// Obstacles with more vertices than this are always tested exactly (the convexity check at
/// build time is quadratic in the vertex count).
const SAT_MAX_VERTICES: usize = 64;

/// Smallest clearance a "free" point must have, px. A clearance requirement of δ = 0 means
/// "outside every obstacle, not touching it"; this turns it into `clearance ≥ MIN_CLEARANCE_PX`
/// so that one comparison serves every δ.
pub const MIN_CLEARANCE_PX: f64 = 1e-6;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Cell {
    Free,
    Blocked,
    /// Candidate obstacles are `cands[start..end]`.
    Mixed {
        start: u32,
        end: u32,
    },
}

/// The precomputed δ-clearance classification of a scene (see the module docs).
#[derive(Clone, Debug)]
pub struct ClearanceMap<'s> {
    scene: &'s Scene,
    delta: f64,
    grid: Grid,
    cells: Vec<Cell>,
    cands: Vec<u32>,
    /// Per cell, a lower bound of the clearance of every point of the cell, px (capped a
    /// little above δ + [`LIPSCHITZ_REACH_PX`]).
    lower: Vec<f32>,
    /// The estimate [`ClearanceMap::free_fraction`] returns.
    free_fraction: f64,
    /// The grid of [`LIST_CELL_PX`] cells; cell `c` lists the obstacles
    /// `list_items[list_starts[c]..list_starts[c + 1]]`.
    list_grid: Grid,
    list_starts: Vec<u32>,
    list_items: Vec<u32>,
    /// Per obstacle, its separating-axis data: `planes[p0..p1]` (empty for a non-convex
    /// obstacle, which is always tested exactly).
    shapes: Vec<(u32, u32)>,
    /// Outward unit edge normals and offsets `(nx, ny, o)` of the convex obstacles: the
    /// obstacle is `{x : nx·x.x + ny·x.y ≤ o}` for all its planes.
    planes: Vec<[f64; 3]>,
}

impl<'s> ClearanceMap<'s> {
    /// Classifies the image of `scene` for clearance `delta` px (values below
    /// [`MIN_CLEARANCE_PX`], including 0, are raised to it). `delta` must be finite and the
    /// image size positive; the planner validates both before building a map.
    pub fn new(scene: &'s Scene, delta: f64) -> ClearanceMap<'s> {
        let delta = delta.max(MIN_CLEARANCE_PX);
        let grid = Grid::new(scene.width, scene.height, FINE_CELL_PX);
        let coarse = Grid::new(scene.width, scene.height, COARSE_CELL_PX);
        let per = (COARSE_CELL_PX / FINE_CELL_PX).round() as usize;
        let r_coarse = COARSE_CELL_PX * std::f64::consts::FRAC_1_SQRT_2 + CELL_MARGIN_PX;
        let r_fine = FINE_CELL_PX * std::f64::consts::FRAC_1_SQRT_2 + CELL_MARGIN_PX;
        let obstacles = scene.obstacles();
        let mut cells = vec![Cell::Free; grid.len()];
        let mut lower = vec![0.0_f32; grid.len()];
        let reach = delta + LIPSCHITZ_REACH_PX;
        let mut cands: Vec<u32> = Vec::new();
        let mut coarse_cands: Vec<(u32, f64)> = Vec::new();
        let mut fine_cands: Vec<u32> = Vec::new();
        // free_fraction: 2 per cell at least δ + r from every obstacle, 0 per cell whose centre
        // is closer than δ − r (unsigned distance), 1 otherwise
        let mut score = 0usize;
        for cy in 0..coarse.ny {
            for cx in 0..coarse.nx {
                let c = coarse.cell_center(cx, cy);
                coarse_cands.clear();
                let mut d_min = f64::INFINITY;
                // Candidates: every obstacle within reach + R of the centre. The others are
                // farther than `far(f)` from a fine-cell centre f (1-Lipschitz distance).
                for (i, o) in obstacles.iter().enumerate() {
                    // squared: no hypot (the same test, reach + r > 0)
                    if o.polygon.aabb().dist_to_point_sq(c) > (reach + r_coarse).powi(2) {
                        continue;
                    }
                    let d = o.polygon.distance(c);
                    d_min = d_min.min(d);
                    if d <= reach + r_coarse {
                        coarse_cands.push((i as u32, d));
                    }
                }
                let fine_range_x = cx * per..((cx + 1) * per).min(grid.nx);
                let fine_range_y = cy * per..((cy + 1) * per).min(grid.ny);
                // lower bound at a fine centre f from the non-candidates
                let far = |f: Point| reach + r_coarse - f.dist(c);
                if coarse_cands.is_empty() {
                    // all fine cells stay free
                    for iy in fine_range_y.clone() {
                        for ix in fine_range_x.clone() {
                            let f = grid.cell_center(ix, iy);
                            lower[grid.index(ix, iy)] = (far(f) - r_fine).max(0.0) as f32;
                            score += 2;
                        }
                    }
                    continue;
                }
                if d_min + r_coarse < delta {
                    for iy in fine_range_y.clone() {
                        for ix in fine_range_x.clone() {
                            cells[grid.index(ix, iy)] = Cell::Blocked;
                        }
                    }
                    continue;
                }
                for iy in fine_range_y.clone() {
                    for ix in fine_range_x.clone() {
                        let f = grid.cell_center(ix, iy);
                        fine_cands.clear();
                        // the least signed distance (negative inside an obstacle)
                        let mut s_f = f64::INFINITY;
                        for &(i, _) in coarse_cands.iter() {
                            let poly = &obstacles[i as usize].polygon;
                            if poly.aabb().dist_to_point_sq(f) > (reach + r_fine).powi(2) {
                                continue;
                            }
                            let d = poly.signed_distance(f);
                            s_f = s_f.min(d);
                            if d <= delta + r_fine {
                                fine_cands.push(i);
                            }
                        }
                        let d_f = s_f.max(0.0);
                        let idx = grid.index(ix, iy);
                        // Skipped candidates are farther than reach + r_fine, and so are the
                        // non-candidates: far(f) ≥ reach + r_fine since |f − c| ≤ R − r_fine.
                        let lb_center = d_f.min(reach + r_fine);
                        lower[idx] = (lb_center - r_fine).max(0.0) as f32;
                        let free = d_f - r_fine >= delta || fine_cands.is_empty();
                        score += if free {
                            2
                        } else if d_f + r_fine < delta {
                            0
                        } else {
                            1
                        };
                        cells[idx] = if free {
                            Cell::Free
                        } else if s_f + r_fine < delta {
                            Cell::Blocked
                        } else {
                            let start = cands.len() as u32;
                            cands.extend_from_slice(&fine_cands);
                            Cell::Mixed {
                                start,
                                end: cands.len() as u32,
                            }
                        };
                    }
                }
            }
        }
        let (list_grid, list_starts, list_items) = obstacle_lists(scene, delta);
        let (shapes, planes) = separating_axes(scene);
        ClearanceMap {
            scene,
            delta,
            free_fraction: score as f64 / (2 * cells.len().max(1)) as f64,
            grid,
            cells,
            cands,
            lower,
            list_grid,
            list_starts,
            list_items,
            shapes,
            planes,
        }
    }

    /// An estimate of the fraction of the image in the δ-interior, over the [`FINE_CELL_PX`]
    /// cells: with `d` the distance from a cell's centre to the nearest obstacle (0 inside one)
    /// and `r` the cell's half diagonal, a cell counts fully when `d ≥ δ + r`, not at all when
    /// `d + r < δ`, and half otherwise.
    pub fn free_fraction(&self) -> f64 {
        self.free_fraction
    }

    /// The δ this map answers for, px (after raising to [`MIN_CLEARANCE_PX`]).
    pub fn delta(&self) -> f64 {
        self.delta
    }

    /// The scene the map was built for.
    pub fn scene(&self) -> &'s Scene {
        self.scene
    }

    /// Whether `p` is at least δ px from every obstacle and wall. Points outside the image
    /// (or not finite) are never free.
    pub fn point_free(&self, p: Point) -> bool {
        if !p.is_finite() || !self.scene.in_image(p) {
            return false;
        }
        let (ix, iy) = self.grid.cell_of(p);
        match self.cells[self.grid.index(ix, iy)] {
            Cell::Free => true,
            Cell::Blocked => false,
            Cell::Mixed { start, end } => self.cands[start as usize..end as usize]
                .iter()
                .all(|&i| point_clear(&self.scene.obstacles()[i as usize].polygon, p, self.delta)),
        }
    }

    /// Whether every point of the segment is at least δ px from every obstacle and wall.
    pub fn segment_free(&self, s: &Segment) -> bool {
        self.segment_free_with(s, self.delta)
    }

    /// Whether every point of the segment is at least `clearance` px from every obstacle and
    /// wall. The grid answers for this map's δ; any other `clearance` (edges at a start or
    /// goal that is closer to an obstacle than δ) falls back to the exact scene query.
    pub fn segment_free_with(&self, s: &Segment, clearance: f64) -> bool {
        if !s.a.is_finite() || !s.b.is_finite() || !self.scene.in_image(s.a) {
            return false;
        }
        if !self.scene.in_image(s.b) {
            return false;
        }
        let clearance = clearance.max(MIN_CLEARANCE_PX);
        if clearance != self.delta {
            // The classification proves things about δ only.
            return exact_segment_free(self.scene, s, clearance);
        }
        // Lipschitz fast path: every point is within half the length of the midpoint.
        let m = s.a.lerp(s.b, 0.5);
        let (mx, my) = self.grid.cell_of(m);
        let mid = self.grid.index(mx, my);
        let half = 0.5 * s.a.dist_sq(s.b).sqrt();
        if f64::from(self.lower[mid]) >= self.delta + half + LOWER_BOUND_SLACK_PX {
            return true;
        }
        // ... and the other way round: an edge through an obstacle usually has its midpoint in
        // a blocked cell (every point of it closer than δ to an obstacle)
        if self.cells[mid] == Cell::Blocked {
            return false;
        }
        // Obstacles already tested for this segment: neighbouring list cells mostly share
        // their obstacles. Past the buffer, obstacles are simply re-tested.
        let mut tested = [u32::MAX; TESTED_BUFFER];
        let mut n_tested = 0usize;
        let sb = s.aabb();
        self.list_grid.walk(s, |c| {
            let list =
                &self.list_items[self.list_starts[c] as usize..self.list_starts[c + 1] as usize];
            for &i in list {
                if tested[..n_tested].contains(&i) {
                    continue;
                }
                if n_tested < TESTED_BUFFER {
                    tested[n_tested] = i;
                    n_tested += 1;
                }
                if !self.obstacle_clear(i as usize, s, &sb, clearance) {
                    return false;
                }
            }
            true
        })
    }

    /// Whether the segment (with box `sb`) keeps at least `c` px from obstacle `i`: the same
    /// answer as [`segment_clear`], with separating axes first for a convex obstacle.
    #[inline]
    fn obstacle_clear(&self, i: usize, s: &Segment, sb: &Aabb, c: f64) -> bool {
        let poly = &self.scene.obstacles()[i].polygon;
        if !poly.aabb().inflated(c).overlaps(sb) {
            return true;
        }
        let (p0, p1) = self.shapes[i];
        if p0 == p1 {
            return segment_clear(poly, s, c);
        }
        let hi = c + SAT_MARGIN_PX;
        let mut g_max = f64::NEG_INFINITY;
        for &[nx, ny, o] in &self.planes[p0 as usize..p1 as usize] {
            let g = (nx * s.a.x + ny * s.a.y - o).min(nx * s.b.x + ny * s.b.y - o);
            if g >= hi {
                return true;
            }
            g_max = g_max.max(g);
        }
        // the segment's own axis, unnormalised: m = (−d.y, d.x), |m|² = |d|²
        let d = s.b - s.a;
        let l2 = d.norm_sq();
        let (mut lo, mut up) = (f64::INFINITY, f64::NEG_INFINITY);
        for v in poly.vertices() {
            let p = d.x * (v.y - s.a.y) - d.y * (v.x - s.a.x);
            lo = lo.min(p);
            up = up.max(p);
        }
        let g_seg = lo.max(-up);
        if g_seg > 0.0 && g_seg * g_seg >= hi * hi * l2 {
            return true;
        }
        if g_max < -SAT_MARGIN_PX
            && g_seg < 0.0
            && g_seg * g_seg > SAT_MARGIN_PX * SAT_MARGIN_PX * l2
        {
            return false; // no separating axis: the segment meets the obstacle
        }
        segment_clear(poly, s, c)
    }
}

/// The [`LIST_CELL_PX`] grid and, per cell, the obstacles that may come within `delta` of it
/// (their box grown by δ meets the cell and their distance from the cell's centre is at most
/// δ plus the half diagonal), as `(grid, starts, items)`.
fn obstacle_lists(scene: &Scene, delta: f64) -> (Grid, Vec<u32>, Vec<u32>) {
    let grid = Grid::new(scene.width, scene.height, LIST_CELL_PX);
    let r = LIST_CELL_PX * std::f64::consts::FRAC_1_SQRT_2 + CELL_MARGIN_PX;
    let mut per_cell: Vec<Vec<u32>> = vec![Vec::new(); grid.len()];
    for (i, o) in scene.obstacles().iter().enumerate() {
        let bb = o.polygon.aabb().inflated(delta + CELL_MARGIN_PX);
        let (x0, y0) = grid.cell_of(bb.min);
        let (x1, y1) = grid.cell_of(bb.max);
        for iy in y0..=y1 {
            for ix in x0..=x1 {
                if !grid.cell_box(ix, iy).overlaps(&bb) {
                    continue;
                }
                if o.polygon.distance(grid.cell_center(ix, iy)) <= delta + r {
                    per_cell[grid.index(ix, iy)].push(i as u32);
                }
            }
        }
    }
    let mut starts = Vec::with_capacity(grid.len() + 1);
    let mut items = Vec::new();
    for v in &per_cell {
        starts.push(items.len() as u32);
        items.extend_from_slice(v);
    }
    starts.push(items.len() as u32);
    (grid, starts, items)
}

/// Per obstacle, the range of its planes (outward unit edge normals with offsets) when it is
/// convex — every vertex on the inner side of every edge line — and an empty range otherwise.
fn separating_axes(scene: &Scene) -> (Vec<(u32, u32)>, Vec<[f64; 3]>) {
    let mut shapes = Vec::with_capacity(scene.obstacles().len());
    let mut planes = Vec::new();
    for o in scene.obstacles() {
        let v = o.polygon.vertices();
        let n = v.len();
        let start = planes.len();
        let inv_n = 1.0 / n as f64;
        let centre = v
            .iter()
            .fold(Point::new(0.0, 0.0), |acc, &p| acc + p * inv_n);
        let mut convex = n <= SAT_MAX_VERTICES;
        for i in 0..n {
            if !convex {
                break;
            }
            let (a, b) = (v[i], v[(i + 1) % n]);
            let e = b - a;
            let len = e.norm();
            if !(len > 0.0 && len.is_finite()) {
                convex = false;
                break;
            }
            let mut nrm = Point::new(e.y / len, -e.x / len);
            if nrm.dot(centre - a) > 0.0 {
                nrm = -nrm;
            }
            // the offset is the largest projection, so that the plane holds every vertex
            // exactly; convex: no vertex beyond the edge's own line (round-off aside)
            let on_edge = nrm.dot(a);
            let off = v.iter().map(|&w| nrm.dot(w)).fold(on_edge, f64::max);
            if off - on_edge > CONVEX_TOL_REL * (1.0 + on_edge.abs()) {
                convex = false;
                break;
            }
            planes.push([nrm.x, nrm.y, off]);
        }
        if !convex {
            planes.truncate(start);
        }
        shapes.push((start as u32, planes.len() as u32));
    }
    (shapes, planes)
}

/// Margin taken off the stored (f32) clearance lower bounds before trusting them, px: covers
/// the f32 rounding of values of a few hundred px.
const LOWER_BOUND_SLACK_PX: f64 = 1e-3;

/// How many already-tested obstacles one segment query remembers.
const TESTED_BUFFER: usize = 16;

/// Exact test against every obstacle: the segment keeps at least `clearance` px (> 0) from
/// every obstacle and wall.
pub fn exact_segment_free(scene: &Scene, s: &Segment, clearance: f64) -> bool {
    scene
        .obstacles()
        .iter()
        .all(|o| segment_clear(&o.polygon, s, clearance))
}

/// Whether the point is at least `c` px (> 0) from the solid polygon. Squared distances with
/// early exits; the same answer as `polygon.distance(p) >= c`.
pub fn point_clear(poly: &Polygon, p: Point, c: f64) -> bool {
    if poly.aabb().dist_to_point_sq(p) >= c * c {
        return true;
    }
    let c2 = c * c;
    let v = poly.vertices();
    let n = v.len();
    for i in 0..n {
        let e = Segment::new(v[i], v[(i + 1) % n]);
        if e.dist_sq_to_point(p) < c2 {
            return false;
        }
    }
    !poly.contains(p)
}

/// Whether the segment keeps at least `c` px (> 0) from the solid polygon. Squared
/// distances with early exits; the same answer as `polygon.dist_to_segment(s) >= c`.
///
/// Per polygon edge, a box test first: an edge whose box, grown by `c`, is disjoint from the
/// segment's box is more than `c` away (along x or y alone) and needs no distance.
pub fn segment_clear(poly: &Polygon, s: &Segment, c: f64) -> bool {
    let bb = poly.aabb().inflated(c);
    let sb = s.aabb();
    if !bb.overlaps(&sb) {
        return true;
    }
    let c2 = c * c;
    let v = poly.vertices();
    let n = v.len();
    // the segment's box grown by c: an edge must overlap it to come within c
    let (x0, x1, y0, y1) = (sb.min.x - c, sb.max.x + c, sb.min.y - c, sb.max.y + c);
    for i in 0..n {
        let (p, q) = (v[i], v[(i + 1) % n]);
        if p.x.max(q.x) < x0 || p.x.min(q.x) > x1 || p.y.max(q.y) < y0 || p.y.min(q.y) > y1 {
            continue;
        }
        let e = Segment::new(p, q);
        if segment_dist_sq_below(&e, s, c2) {
            return false;
        }
    }
    // No edge within c: the segment is either wholly outside or wholly inside.
    !poly.contains(s.a)
}

/// Whether the squared distance between two closed segments is below `c2`: the four
/// end-point distances first (the usual way to come close), the crossing test last.
fn segment_dist_sq_below(e: &Segment, s: &Segment, c2: f64) -> bool {
    e.dist_sq_to_point(s.a) < c2
        || e.dist_sq_to_point(s.b) < c2
        || s.dist_sq_to_point(e.a) < c2
        || s.dist_sq_to_point(e.b) < c2
        || e.intersects(s)
}

/// Squared distance from a point to a box (0 inside).
trait AabbDistSq {
    fn dist_to_point_sq(&self, p: Point) -> f64;
}

impl AabbDistSq for dom_proto::Aabb {
    fn dist_to_point_sq(&self, p: Point) -> f64 {
        let dx = (self.min.x - p.x).max(0.0).max(p.x - self.max.x);
        let dy = (self.min.y - p.y).max(0.0).max(p.y - self.max.y);
        dx * dx + dy * dy
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dom_proto::{Obstacle, Polygon, Rng};

    fn scene() -> Scene {
        let mut obs = Vec::new();
        let mut rng = Rng::new(3);
        for k in 0..25 {
            let c = Point::new(rng.range(20.0, 280.0), rng.range(20.0, 180.0));
            let a = rng.range(0.0, 3.0);
            let v: Vec<Point> = (0..3)
                .map(|j| c + Point::new(12.0, 0.0).rotated(a + j as f64 * 2.1))
                .collect();
            obs.push(Obstacle {
                name: format!("T{k}"),
                polygon: Polygon::new(v).unwrap(),
            });
        }
        Scene::new(300.0, 200.0, obs)
    }

    #[test]
    fn point_queries_match_exact_distances() {
        let s = scene();
        for delta in [0.0, 2.0, 7.5, 20.0] {
            let m = ClearanceMap::new(&s, delta);
            let mut rng = Rng::new(11);
            let mut seen = [0usize; 2];
            for _ in 0..4000 {
                let p = Point::new(rng.range(-5.0, 305.0), rng.range(-5.0, 205.0));
                let exact = s.in_image(p) && s.clearance(p).0 >= delta.max(MIN_CLEARANCE_PX);
                assert_eq!(m.point_free(p), exact, "delta {delta} point {p:?}");
                seen[exact as usize] += 1;
            }
            assert!(seen[0] > 0 && seen[1] > 0, "both outcomes exercised");
        }
    }

    #[test]
    fn segment_queries_match_exact_distances() {
        let s = scene();
        for delta in [0.0, 3.0, 10.0] {
            let m = ClearanceMap::new(&s, delta);
            let mut rng = Rng::new(5);
            let mut seen = [0usize; 2];
            for _ in 0..3000 {
                let a = Point::new(rng.range(0.0, 300.0), rng.range(0.0, 200.0));
                let len = rng.range(0.0, 60.0);
                let b = a + Point::new(len, 0.0).rotated(rng.range(0.0, 6.3));
                let seg = Segment::new(a, b);
                let inside = s.in_image(a) && s.in_image(b);
                for c in [delta, delta * 0.5, delta + 2.0] {
                    let c_eff = c.max(MIN_CLEARANCE_PX);
                    let exact = inside
                        && s.obstacles()
                            .iter()
                            .all(|o| o.polygon.dist_to_segment(&seg) >= c_eff);
                    assert_eq!(
                        m.segment_free_with(&seg, c),
                        exact,
                        "delta {delta} clearance {c} segment {seg:?}"
                    );
                    seen[exact as usize] += 1;
                }
            }
            assert!(seen[0] > 0 && seen[1] > 0, "both outcomes exercised");
        }
    }

    #[test]
    fn segment_queries_match_exact_distances_near_convex_and_concave_obstacles() {
        // squares, rotated rectangles and an L (not convex: always tested exactly), with
        // segments aimed at their corners so that many come within a hair of δ
        let mut obs = Vec::new();
        let mut rng = Rng::new(17);
        for k in 0..12 {
            let c = Point::new(rng.range(30.0, 270.0), rng.range(30.0, 170.0));
            let a = rng.range(0.0, 3.2);
            let (w, h) = if k % 2 == 0 {
                (10.0, 10.0)
            } else {
                (16.0, 8.0)
            };
            let v: Vec<Point> = [(-w, -h), (w, -h), (w, h), (-w, h)]
                .iter()
                .map(|&(x, y)| c + Point::new(x, y).rotated(a))
                .collect();
            obs.push(Obstacle {
                name: format!("R{k}"),
                polygon: Polygon::new(v).unwrap(),
            });
        }
        let l = [
            (0.0, 0.0),
            (30.0, 0.0),
            (30.0, 10.0),
            (10.0, 10.0),
            (10.0, 30.0),
            (0.0, 30.0),
        ];
        obs.push(Obstacle {
            name: "L".into(),
            polygon: Polygon::new(
                l.iter()
                    .map(|&(x, y)| Point::new(140.0 + x, 80.0 + y))
                    .collect(),
            )
            .unwrap(),
        });
        let s = Scene::new(300.0, 200.0, obs);
        let corners: Vec<Point> = s
            .obstacles()
            .iter()
            .flat_map(|o| o.polygon.vertices().to_vec())
            .filter(|&p| s.in_image(p))
            .collect();
        for delta in [0.0, 2.0, 6.0] {
            let m = ClearanceMap::new(&s, delta);
            let mut seen = [0usize; 2];
            for t in 0..6000 {
                let a = Point::new(rng.range(0.0, 300.0), rng.range(0.0, 200.0));
                let b = if t % 2 == 0 {
                    // towards a corner, stopping short of it or passing it by about δ
                    let c = corners[t % corners.len()];
                    let off =
                        Point::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)) * (delta + 0.5);
                    a.lerp(c + off, rng.range(0.5, 1.5))
                } else {
                    a + Point::new(rng.range(0.0, 60.0), 0.0).rotated(rng.range(0.0, 6.3))
                };
                let seg = Segment::new(a, b);
                let inside = s.in_image(a) && s.in_image(b);
                let c_eff = delta.max(MIN_CLEARANCE_PX);
                let exact = inside
                    && s.obstacles()
                        .iter()
                        .all(|o| o.polygon.dist_to_segment(&seg) >= c_eff);
                assert_eq!(m.segment_free(&seg), exact, "delta {delta} segment {seg:?}");
                seen[exact as usize] += 1;
            }
            assert!(
                seen[0] > 500 && seen[1] > 500,
                "both outcomes exercised: {seen:?}"
            );
        }
    }

    #[test]
    fn clearance_lower_bounds_hold() {
        let s = scene();
        for delta in [0.0, 2.0, 9.0] {
            let m = ClearanceMap::new(&s, delta);
            let mut rng = Rng::new(21);
            let mut useful = 0;
            for _ in 0..5000 {
                let p = Point::new(rng.range(0.0, 300.0), rng.range(0.0, 200.0));
                let (ix, iy) = m.grid.cell_of(p);
                let lb = f64::from(m.lower[m.grid.index(ix, iy)]);
                let exact = s.clearance(p).0;
                assert!(
                    lb <= exact + 1e-4,
                    "delta {delta}: bound {lb} > clearance {exact} at {p:?}"
                );
                if lb >= m.delta() + 12.5 {
                    useful += 1;
                }
            }
            assert!(
                useful > 500,
                "the fast path applies in open space ({useful})"
            );
        }
    }

    #[test]
    fn axis_aligned_and_border_segments() {
        let s = scene();
        let m = ClearanceMap::new(&s, 1.0);
        // along the top border: 0 px from the wall
        assert!(!m.segment_free(&Segment::new(Point::new(5.0, 0.0), Point::new(50.0, 0.0))));
        // outside the image
        assert!(!m.point_free(Point::new(-1.0, 10.0)));
        assert!(!m.point_free(Point::new(f64::NAN, 10.0)));
    }
}
