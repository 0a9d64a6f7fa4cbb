//! Valid passages of a scene (§III-B) and a grid index for crossing tests.
//!
//! For every pair of obstacles (E_i, E_j) of the scene — the four border walls included — the
//! passage segment joins the closest points of the two polygons and its width is the segment's
//! length. The pair is a *valid* passage when
//!
//! * the width is larger than [`MIN_PASSAGE_WIDTH_PX`] (touching or overlapping obstacles leave
//!   no gap), and
//! * the segment is free of every *other* obstacle (the visibility condition of the paper's
//!   ref. \[52\]): it may touch its own two obstacles at its ends, but touching a third one
//!   invalidates it.
//!
//! Walls: adjacent walls overlap at the image corners (width 0), so they never form a passage.
//! Opposite walls (top–bottom, left–right) are kept only if valid like any pair; their closest
//! points are found at an image corner, outside the image, where the segment runs along a side
//! wall, so the visibility condition rejects them — in practice wall–wall pairs are never
//! passages, which is intended: a "passage" as wide as the image carries no information.
//! An obstacle–wall pair is a passage like any other (the gap between an obstacle and the
//! image border).

use crate::grid::Grid;
use dom_proto::scenario::{Departure, PlannerParams};
use dom_proto::{Aabb, Passage, Point, Polygon, Scene, Segment};

/// Narrowest gap counted as a passage, px: obstacles closer than this touch.
pub const MIN_PASSAGE_WIDTH_PX: f64 = 1e-9;

/// Side of the cells of the [`PassageIndex`], px. Passage segments are registered in every
/// cell they touch; an edge of ≤ one steer step then tests only the few passages registered
/// along its way.
pub const PASSAGE_CELL_PX: f64 = 16.0;

/// The valid passages a plan with `params` uses: [`find_passages`], less the obstacle–wall
/// ones when [`Departure::WallPassages`] is off (§III-B pairs obstacles only).
pub fn passages_for(scene: &Scene, params: &PlannerParams) -> Vec<Passage> {
    let mut ps = find_passages(scene);
    if !params.on(Departure::WallPassages) {
        ps.retain(|p| !scene.is_wall(p.a_index) && !scene.is_wall(p.b_index));
    }
    ps
}

/// All valid passages of `scene`, walls included, ordered by obstacle pair (a < b by scene
/// index). See the module docs for what counts as valid. Never fails: a scene without a
/// valid pair gives an empty list.
pub fn find_passages(scene: &Scene) -> Vec<Passage> {
    let obs = scene.obstacles();
    let mut out = Vec::new();
    for i in 0..obs.len() {
        for j in (i + 1)..obs.len() {
            let (pa, pb, width) = closest_points_between(&obs[i].polygon, &obs[j].polygon);
            if !(width.is_finite() && width > MIN_PASSAGE_WIDTH_PX) {
                continue;
            }
            let segment = Segment::new(pa, pb);
            if !visible(scene, &segment, i, j) {
                continue;
            }
            out.push(Passage {
                a: obs[i].name.clone(),
                b: obs[j].name.clone(),
                a_index: i,
                b_index: j,
                segment,
                width,
            });
        }
    }
    out
}

/// Margins of the edge-pair pruning of [`closest_points_between`] (relative, and absolute in
/// px): an edge pair is skipped only when its boxes are farther apart than the best distance
/// found by more than any round-off of that distance.
const PRUNE_REL: f64 = 1e-9;
const PRUNE_ABS_PX: f64 = 1e-9;

/// The closest points of two solid polygons and their distance (px): the same answer as
/// `Polygon::closest_points_to_polygon` (the same edge pairs in the same order, ties kept by
/// the first), skipping the edge pairs whose bounding boxes are already farther apart than
/// the best pair so far (they could not replace it).
pub fn closest_points_between(p: &Polygon, o: &Polygon) -> (Point, Point, f64) {
    if let Some(&v) = o.vertices().iter().find(|&&v| p.contains(v)) {
        return (v, v, 0.0);
    }
    if let Some(&v) = p.vertices().iter().find(|&&v| o.contains(v)) {
        return (v, v, 0.0);
    }
    let (pv, ov) = (p.vertices(), o.vertices());
    let (n, m) = (pv.len(), ov.len());
    let mut best = (pv[0], ov[0], f64::INFINITY);
    for i in 0..n {
        let e = Segment::new(pv[i], pv[(i + 1) % n]);
        let eb = e.aabb();
        for j in 0..m {
            let f = Segment::new(ov[j], ov[(j + 1) % m]);
            if best.2.is_finite() {
                let fb = f.aabb();
                let dx = (eb.min.x - fb.max.x).max(fb.min.x - eb.max.x).max(0.0);
                let dy = (eb.min.y - fb.max.y).max(fb.min.y - eb.max.y).max(0.0);
                let bound = best.2 * (1.0 + PRUNE_REL) + PRUNE_ABS_PX;
                if dx * dx + dy * dy > bound * bound {
                    continue;
                }
            }
            let (a, b, d) = e.closest_points(&f);
            if d < best.2 {
                best = (a, b, d);
            }
        }
    }
    best
}

/// The visibility condition: `segment` touches no obstacle other than `i` and `j`.
pub fn visible(scene: &Scene, segment: &Segment, i: usize, j: usize) -> bool {
    let bb = segment.aabb();
    scene.obstacles().iter().enumerate().all(|(k, o)| {
        k == i
            || k == j
            || !o.polygon.aabb().overlaps(&bb)
            || !o.polygon.intersects_segment(segment)
    })
}

/// A uniform-grid index of passage segments, so that the crossing test of an edge
/// (Algorithm 2, line 5) looks only at the passages registered in the cells the edge passes
/// through instead of at every valid passage.
#[derive(Clone, Debug)]
pub struct PassageIndex {
    grid: Grid,
    /// `starts[c]..starts[c+1]` indexes `items` and `entries` for cell c.
    starts: Vec<u32>,
    items: Vec<u32>,
    /// Per cell item, the passage's data inline (a query reads a cell's run in order).
    entries: Vec<CellEntry>,
    segments: Vec<Segment>,
    /// The narrowest indexed passage, px (∞ when none).
    min_width: f64,
}

impl PassageIndex {
    /// Indexes `passages` over the image of `scene`. Only the part of a passage segment inside
    /// the image is registered: the edges it is tested against lie in the image.
    pub fn new(scene: &Scene, passages: &[Passage]) -> PassageIndex {
        let grid = Grid::new(scene.width, scene.height, PASSAGE_CELL_PX);
        let mut per_cell: Vec<Vec<u32>> = vec![Vec::new(); grid.len()];
        for (k, p) in passages.iter().enumerate() {
            if let Some(s) = clip_to_image(&p.segment, scene.width, scene.height) {
                grid.for_each_touching(&s, |c| per_cell[c].push(k as u32));
            }
        }
        let mut starts = Vec::with_capacity(grid.len() + 1);
        let mut items = Vec::new();
        for v in per_cell.iter_mut() {
            // narrowest first: a query for passages narrower than a limit stops at the first
            // one that is not, and at the first crossing
            v.sort_by(|&a, &b| {
                passages[a as usize]
                    .width
                    .total_cmp(&passages[b as usize].width)
                    .then(a.cmp(&b))
            });
            starts.push(items.len() as u32);
            items.extend_from_slice(v);
        }
        starts.push(items.len() as u32);
        let entries = items
            .iter()
            .map(|&k| {
                let p = &passages[k as usize];
                CellEntry {
                    width: p.width,
                    bbox: p.segment.aabb(),
                    segment: p.segment,
                }
            })
            .collect();
        PassageIndex {
            grid,
            starts,
            items,
            entries,
            segments: passages.iter().map(|p| p.segment).collect(),
            min_width: passages
                .iter()
                .map(|p| p.width)
                .fold(f64::INFINITY, f64::min),
        }
    }

    /// Number of indexed passages.
    pub fn len(&self) -> usize {
        self.segments.len()
    }

    /// Whether no passage is indexed.
    pub fn is_empty(&self) -> bool {
        self.segments.is_empty()
    }

    /// The width of the narrowest indexed passage that the edge crosses (shares a point
    /// with), px, or `f64::INFINITY` when it crosses none.
    pub fn min_crossed_width(&self, edge: &Segment) -> f64 {
        self.min_crossed_width_below(edge, f64::INFINITY)
    }

    /// The width of the narrowest crossed passage if it is narrower than `limit`, else
    /// `f64::INFINITY`. Passages at least `limit` wide are skipped before any geometry, so
    /// with `limit` = the minimum width a path already has, this answers "does this edge
    /// change the path's minimum width, and to what" cheaply:
    /// `min(limit, min_crossed_width(e)) == min(limit, min_crossed_width_below(e, limit))`.
    pub fn min_crossed_width_below(&self, edge: &Segment, limit: f64) -> f64 {
        let mut best = limit;
        if self.segments.is_empty() {
            return f64::INFINITY;
        }
        let edge = &canonical(edge);
        let eb = edge.aabb();
        if limit <= self.min_width {
            return f64::INFINITY; // no passage is narrower than the limit
        }
        self.grid.walk(edge, |c| {
            // a cell's passages are sorted narrowest first
            for e in &self.entries[self.starts[c] as usize..self.starts[c + 1] as usize] {
                let w = e.width;
                if w >= best {
                    break;
                }
                if e.bbox.overlaps(&eb) && crosses(edge, &e.segment) {
                    best = w;
                    break;
                }
            }
            true
        });
        if best < limit {
            best
        } else {
            f64::INFINITY
        }
    }

    /// Indices of the passages the edge crosses, sorted, without repeats.
    pub fn crossed(&self, edge: &Segment) -> Vec<usize> {
        let mut out = Vec::new();
        let edge = &canonical(edge);
        self.grid.walk(edge, |c| {
            for &k in &self.items[self.starts[c] as usize..self.starts[c + 1] as usize] {
                if crosses(edge, &self.segments[k as usize]) {
                    out.push(k as usize);
                }
            }
            true
        });
        out.sort_unstable();
        out.dedup();
        out
    }
}

/// A passage as a cell of the [`PassageIndex`] lists it.
#[derive(Clone, Copy, Debug)]
struct CellEntry {
    width: f64,
    bbox: Aabb,
    segment: Segment,
}

/// The segment with its end points in lexicographic order, so that a crossing test gives the
/// same answer for an edge travelled either way (float round-off included).
fn canonical(s: &Segment) -> Segment {
    if (s.a.x, s.a.y) <= (s.b.x, s.b.y) {
        *s
    } else {
        Segment::new(s.b, s.a)
    }
}

/// Whether an edge crosses a passage segment: the two closed segments share a point, and they
/// are not collinear (sliding along a passage segment is not passing through it).
pub fn crosses(edge: &Segment, passage: &Segment) -> bool {
    crossing_params(edge, passage).is_some()
}

/// Relative size of the cross product below which two segments count as parallel (the
/// tolerance of `Segment::intersection_params`).
const PARALLEL_EPS_REL: f64 = 1e-12;

/// Parameters `(t, u)` ∈ [0, 1]² of the point shared by `edge` (t) and `passage` (u), or
/// `None` when they do not meet or are parallel. The same test as
/// `Segment::intersection_params`, without square roots (it runs for every edge of the tree).
pub fn crossing_params(edge: &Segment, passage: &Segment) -> Option<(f64, f64)> {
    let r = edge.b - edge.a;
    let s = passage.b - passage.a;
    let den = r.cross(s);
    let scale = r.norm_sq() * s.norm_sq();
    if den * den <= PARALLEL_EPS_REL * PARALLEL_EPS_REL * scale || den == 0.0 {
        return None;
    }
    let qp = passage.a - edge.a;
    let t = qp.cross(s) / den;
    let u = qp.cross(r) / den;
    ((0.0..=1.0).contains(&t) && (0.0..=1.0).contains(&u)).then_some((t, u))
}

/// The part of `s` inside `[0, w] × [0, h]` (Liang–Barsky), if any.
fn clip_to_image(s: &Segment, w: f64, h: f64) -> Option<Segment> {
    let d = s.b - s.a;
    let (mut t0, mut t1) = (0.0_f64, 1.0_f64);
    for (p, q) in [
        (-d.x, s.a.x),
        (d.x, w - s.a.x),
        (-d.y, s.a.y),
        (d.y, h - s.a.y),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
            if t0 > t1 {
                return None;
            }
        }
    }
    Some(Segment::new(s.a.lerp(s.b, t0), s.a.lerp(s.b, t1)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use dom_proto::{Obstacle, Point, Polygon, Rng};

    fn rect(name: &str, x: f64, y: f64, w: f64, h: f64) -> Obstacle {
        Obstacle {
            name: name.into(),
            polygon: Polygon::rect(Point::new(x, y), Point::new(w, h)),
        }
    }

    fn find<'a>(ps: &'a [Passage], a: &str, b: &str) -> Option<&'a Passage> {
        ps.iter()
            .find(|p| (p.a == a && p.b == b) || (p.a == b && p.b == a))
    }

    #[test]
    fn two_boxes_make_a_passage_with_the_right_width() {
        let s = Scene::new(
            200.0,
            100.0,
            vec![
                rect("A", 20.0, 20.0, 30.0, 30.0),
                rect("B", 80.0, 25.0, 30.0, 30.0),
            ],
        );
        let ps = find_passages(&s);
        let ab = find(&ps, "A", "B").expect("A–B is a passage");
        assert!((ab.width - 30.0).abs() < 1e-12);
        assert_eq!(ab.segment.a.x, 50.0);
        assert_eq!(ab.segment.b.x, 80.0);
        // obstacle–wall passages exist: A is 20 px from the top wall
        let at = find(&ps, "A", "wall_top").expect("A–wall_top");
        assert!((at.width - 20.0).abs() < 1e-12);
        // no wall–wall passages
        assert!(ps
            .iter()
            .all(|p| !(s.is_wall(p.a_index) && s.is_wall(p.b_index))));
    }

    #[test]
    fn pruned_closest_points_match_the_polygon_method() {
        let mut rng = Rng::new(4);
        let shape = |rng: &mut Rng| {
            let c = Point::new(rng.range(0.0, 200.0), rng.range(0.0, 200.0));
            let n = 3 + (rng.range(0.0, 3.0) as usize);
            let a = rng.range(0.0, 6.3);
            let v: Vec<Point> = (0..n)
                .map(|k| {
                    c + Point::new(rng.range(5.0, 25.0), 0.0)
                        .rotated(a + k as f64 * std::f64::consts::TAU / n as f64)
                })
                .collect();
            Polygon::new(v).unwrap()
        };
        for _ in 0..2000 {
            let (p, o) = (shape(&mut rng), shape(&mut rng));
            assert_eq!(
                closest_points_between(&p, &o),
                p.closest_points_to_polygon(&o)
            );
        }
    }

    #[test]
    fn empty_scene_has_no_passages() {
        let s = Scene::new(640.0, 480.0, vec![]);
        assert!(find_passages(&s).is_empty());
    }

    #[test]
    fn a_third_obstacle_blocks_visibility() {
        let open = vec![
            rect("A", 20.0, 40.0, 20.0, 20.0),
            rect("B", 120.0, 40.0, 20.0, 20.0),
        ];
        let s = Scene::new(200.0, 100.0, open.clone());
        assert!(find(&find_passages(&s), "A", "B").is_some());
        let mut blocked = open;
        blocked.push(rect("C", 70.0, 30.0, 10.0, 40.0));
        let s = Scene::new(200.0, 100.0, blocked);
        let ps = find_passages(&s);
        assert!(find(&ps, "A", "B").is_none(), "C sits on the A–B segment");
        assert!(find(&ps, "A", "C").is_some());
        assert!(find(&ps, "C", "B").is_some());
    }

    #[test]
    fn touching_obstacles_form_no_passage() {
        let s = Scene::new(
            200.0,
            100.0,
            vec![
                rect("A", 20.0, 20.0, 30.0, 30.0),
                rect("B", 50.0, 20.0, 30.0, 30.0),
            ],
        );
        assert!(find(&find_passages(&s), "A", "B").is_none());
    }

    #[test]
    fn index_agrees_with_brute_force() {
        let mut obs = Vec::new();
        let mut rng = Rng::new(9);
        for k in 0..30 {
            let x = rng.range(0.0, 280.0);
            let y = rng.range(0.0, 180.0);
            obs.push(rect(
                &format!("R{k}"),
                x,
                y,
                rng.range(3.0, 15.0),
                rng.range(3.0, 15.0),
            ));
        }
        let s = Scene::new(300.0, 200.0, obs);
        let ps = find_passages(&s);
        assert!(ps.len() > 20);
        let idx = PassageIndex::new(&s, &ps);
        for _ in 0..3000 {
            let a = Point::new(rng.range(0.0, 300.0), rng.range(0.0, 200.0));
            let b = a + Point::new(rng.range(0.0, 50.0), 0.0).rotated(rng.range(0.0, 6.3));
            let b = Point::new(b.x.clamp(0.0, 300.0), b.y.clamp(0.0, 200.0));
            let e = Segment::new(a, b);
            let brute: Vec<usize> = (0..ps.len())
                .filter(|&k| crosses(&e, &ps[k].segment))
                .collect();
            assert_eq!(idx.crossed(&e), brute);
            let w = brute
                .iter()
                .map(|&k| ps[k].width)
                .fold(f64::INFINITY, f64::min);
            assert_eq!(idx.min_crossed_width(&e), w);
        }
    }
}
