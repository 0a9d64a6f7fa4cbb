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

use crate::grid::{Grid, CELL_MARGIN_PX};
use dom_proto::{Point, Polygon, Scene, Segment};

/// Side of the classified cells, px. Smaller cells leave fewer "mixed" cells near obstacles
/// (fewer exact tests per query) but take longer to build; 4 px measured best on the
/// 500×300, 60-obstacle benchmark scenes.
pub const FINE_CELL_PX: f64 = 4.0;

/// Side of the coarse cells that select candidate obstacles for the fine cells, px.
pub const COARSE_CELL_PX: f64 = 32.0;

/// How far beyond δ the map records clearance lower bounds, px. A segment whose midpoint's
/// cell is known to be at least δ + half its length from every obstacle is free without
/// walking it (the distance is 1-Lipschitz); this covers edges up to 2 × this long. Larger
/// values cover longer edges in open space but cost more polygon distances to build.
pub const LIPSCHITZ_REACH_PX: f64 = 16.0;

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
                        let mut d_f = f64::INFINITY;
                        for &(i, _) in coarse_cands.iter() {
                            let poly = &obstacles[i as usize].polygon;
                            if poly.aabb().dist_to_point_sq(f) > (reach + r_fine).powi(2) {
                                continue;
                            }
                            let d = poly.distance(f);
                            d_f = d_f.min(d);
                            if d <= delta + r_fine {
                                fine_cands.push(i);
                            }
                        }
                        let idx = grid.index(ix, iy);
                        // Skipped candidates are farther than reach + r_fine, and so are the
                        // non-candidates: far(f) ≥ reach + r_fine since |f − c| ≤ R − r_fine.
                        let lb_center = d_f.min(reach + r_fine);
                        lower[idx] = (lb_center - r_fine).max(0.0) as f32;
                        cells[idx] = if d_f - r_fine >= delta || fine_cands.is_empty() {
                            Cell::Free
                        } else if d_f + r_fine < delta {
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
        ClearanceMap {
            scene,
            delta,
            grid,
            cells,
            cands,
            lower,
        }
    }

    /// An estimate of the fraction of the image in the δ-interior: free cells count fully,
    /// mixed cells half.
    pub fn free_fraction(&self) -> f64 {
        let score: usize = self
            .cells
            .iter()
            .map(|c| match c {
                Cell::Free => 2,
                Cell::Mixed { .. } => 1,
                Cell::Blocked => 0,
            })
            .sum();
        score as f64 / (2 * self.cells.len().max(1)) as f64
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
        let obstacles = self.scene.obstacles();
        // Obstacles already tested for this segment: a segment crosses few mixed cells and
        // they mostly share their candidates. Past the buffer, obstacles are simply re-tested.
        let mut tested = [u32::MAX; TESTED_BUFFER];
        let mut n_tested = 0usize;
        self.grid.walk(s, |c| match self.cells[c] {
            Cell::Free => true,
            Cell::Blocked => false,
            Cell::Mixed { start, end } => {
                for &i in &self.cands[start as usize..end as usize] {
                    if tested[..n_tested].contains(&i) {
                        continue;
                    }
                    if n_tested < TESTED_BUFFER {
                        tested[n_tested] = i;
                        n_tested += 1;
                    }
                    if !segment_clear(&obstacles[i as usize].polygon, s, clearance) {
                        return false;
                    }
                }
                true
            }
        })
    }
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
