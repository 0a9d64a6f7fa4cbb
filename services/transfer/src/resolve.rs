//! Collision resolution after deformable transfer (§IV-B.2, last paragraph; §VI-E):
//!
//! * [`push_out`] — "Collision in the vicinity of the passage can be resolved by adding more
//!   repositioning points in the collision region to push the path away from obstacles": the
//!   colliding segments are subdivided (the new vertices are the extra repositioning points),
//!   every such vertex closer than the clearance to an obstacle is moved towards the guide
//!   path (σ_p*, like the path-guided optimisation the paper cites) until it is clear, or
//!   along the obstacle's outward normal when the guide does not help, the moved region is
//!   smoothed locally, and this repeats for at most [`MAX_PUSH_ROUNDS`] rounds.
//! * [`detour_around`] — for an obstacle that is not part of a crossed passage (the foam
//!   block of §VI-E), the colliding portion is guided around an inflated convex polygon of the
//!   obstacle, on the side the guide path passes.

use crate::collide::{colliding_segments, path_is_free, point_free};
use crate::TransferError;
use dom_proto::{Path, Point, Polygon, Scene, Segment};
use serde::Serialize;

/// Spacing (px) of the extra repositioning points inserted into colliding segments.
pub const PUSH_SPACING_PX: f64 = 3.0;

/// Maximum number of subdivide–push–smooth rounds of [`push_out`].
pub const MAX_PUSH_ROUNDS: usize = 12;

/// Samples along the segment from a vertex to its guide point when looking for the first
/// clear position.
pub const PUSH_SEARCH_STEPS: usize = 24;

/// Bisection steps refining that first clear position.
pub const PUSH_BISECTION_STEPS: usize = 10;

/// Laplacian smoothing passes over the moved vertices after each round.
pub const SMOOTH_PASSES: usize = 3;

/// Weight of the neighbours' midpoint in one Laplacian smoothing step (0: none, 1: full).
pub const LAPLACE_WEIGHT: f64 = 0.5;

/// Vertices of a colliding segment and this many segments on either side are subdivided and
/// may be moved.
pub const PUSH_NEIGHBOUR_SEGMENTS: usize = 1;

/// The detour polygon is the obstacle's convex hull grown by this many times the clearance.
pub const DETOUR_MARGIN_FACTOR: f64 = 2.0;

/// Sides of the regular polygon used to grow the hull (a circumscribed polygon, so every
/// point of the grown boundary keeps at least the margin from the obstacle).
pub const DETOUR_ROUND_SIDES: usize = 8;

/// Samples of the guide path used to decide on which side of an obstacle it passes.
pub const SIDE_SAMPLES: usize = 32;

/// What collision resolution did to one path.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ResolveReport {
    /// Push rounds run.
    pub rounds: usize,
    /// Vertices moved in total.
    pub pushed_vertices: usize,
    /// Names of the obstacles the path was guided around (§VI-E).
    pub detours: Vec<String>,
    /// Whether the path is collision-free afterwards.
    pub free: bool,
}

/// Pushes the colliding parts of `path` out of the obstacles (see the module docs), keeping
/// its end points. `guide` is the path to move towards (σ_p* for transferred paths, σ_p for the
/// repositioned pivot), compared at equal τ; `clearance` (px, > 0) is the distance moved
/// vertices must reach. Returns the new path and how many rounds and moves it took; the path
/// may still collide if [`MAX_PUSH_ROUNDS`] were not enough (see `ResolveReport::free`).
pub fn push_out(
    scene: &Scene,
    path: &Path,
    guide: &Path,
    clearance: f64,
    report: &mut ResolveReport,
) -> Result<Path, TransferError> {
    let mut cur = path.clone();
    for _ in 0..MAX_PUSH_ROUNDS {
        let bad = colliding_segments(scene, &cur);
        if bad.is_empty() {
            break;
        }
        report.rounds += 1;
        let pts = cur.points();
        let nseg = pts.len() - 1;
        let mut active_seg = vec![false; nseg];
        for &b in &bad {
            let lo = b.saturating_sub(PUSH_NEIGHBOUR_SEGMENTS);
            let hi = (b + PUSH_NEIGHBOUR_SEGMENTS).min(nseg - 1);
            for a in active_seg.iter_mut().take(hi + 1).skip(lo) {
                *a = true;
            }
        }
        // subdivide active segments; mark movable vertices
        let mut np: Vec<Point> = vec![pts[0]];
        let mut movable: Vec<bool> = vec![false];
        for (i, &act) in active_seg.iter().enumerate() {
            let (a, b) = (pts[i], pts[i + 1]);
            if act {
                let n = (a.dist(b) / PUSH_SPACING_PX).ceil().max(1.0) as usize;
                for s in 1..=n {
                    np.push(a.lerp(b, s as f64 / n as f64));
                    movable.push(true);
                }
                if let Some(m) = movable.get_mut(np.len().wrapping_sub(n + 1)) {
                    *m = true;
                }
            } else {
                np.push(b);
                movable.push(false);
            }
        }
        let last = np.len() - 1;
        movable[0] = false;
        movable[last] = false;
        // τ of every vertex, for the guide lookup
        let mut cum = vec![0.0];
        for w in np.windows(2) {
            cum.push(cum[cum.len() - 1] + w[0].dist(w[1]));
        }
        let total = cum[last].max(1e-12);
        let mut moved = vec![false; np.len()];
        for i in 1..last {
            if !movable[i] || point_free(scene, np[i], clearance) {
                continue;
            }
            let g = guide.point_at(cum[i] / total);
            if let Some(q) = first_clear_towards(scene, np[i], g, clearance)
                .or_else(|| normal_push(scene, np[i], clearance))
            {
                np[i] = q;
                moved[i] = true;
                report.pushed_vertices += 1;
            }
        }
        // local smoothing of the movable region, never into collision
        for _ in 0..SMOOTH_PASSES {
            for i in 1..last {
                if !movable[i] {
                    continue;
                }
                let mid = np[i - 1].lerp(np[i + 1], 0.5);
                let cand = np[i].lerp(mid, LAPLACE_WEIGHT);
                if point_free(scene, cand, clearance)
                    && scene.segment_free(&Segment::new(np[i - 1], cand), 0.0)
                    && scene.segment_free(&Segment::new(cand, np[i + 1]), 0.0)
                {
                    np[i] = cand;
                }
            }
        }
        cur = Path::new(np)?;
    }
    report.free = path_is_free(scene, &cur);
    Ok(cur)
}

/// The first point on the segment from `v` to `g` that keeps more than `clearance` px from
/// every obstacle (sampled, then refined by bisection), if any.
fn first_clear_towards(scene: &Scene, v: Point, g: Point, clearance: f64) -> Option<Point> {
    if v.dist(g) < 1e-9 {
        return None;
    }
    let mut prev = 0.0;
    for k in 1..=PUSH_SEARCH_STEPS {
        let t = k as f64 / PUSH_SEARCH_STEPS as f64;
        if point_free(scene, v.lerp(g, t), clearance) {
            let (mut lo, mut hi) = (prev, t);
            for _ in 0..PUSH_BISECTION_STEPS {
                let m = 0.5 * (lo + hi);
                if point_free(scene, v.lerp(g, m), clearance) {
                    hi = m;
                } else {
                    lo = m;
                }
            }
            return Some(v.lerp(g, hi));
        }
        prev = t;
    }
    None
}

/// Moves `v` out of its nearest obstacle along the obstacle's outward normal, to
/// `2·clearance` beyond its boundary; `None` if that point is not clear either.
fn normal_push(scene: &Scene, v: Point, clearance: f64) -> Option<Point> {
    let (_, idx) = scene.clearance(v);
    let poly = &scene.obstacles().get(idx)?.polygon;
    let b = poly.closest_boundary_point(v);
    let dir = if poly.contains(v) { b - v } else { v - b };
    let dir = dir.normalized()?;
    let q = b + dir * (2.0 * clearance);
    point_free(scene, q, clearance).then_some(q)
}

/// Convex hull (counter-clockwise in x-right/y-up terms; any consistent orientation) of a
/// point set, by the monotone chain.
fn convex_hull(mut pts: Vec<Point>) -> Vec<Point> {
    pts.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let mut lower: Vec<Point> = Vec::new();
    for &p in &pts {
        while lower.len() >= 2
            && (lower[lower.len() - 1] - lower[lower.len() - 2]).cross(p - lower[lower.len() - 2])
                <= 0.0
        {
            lower.pop();
        }
        lower.push(p);
    }
    let mut upper: Vec<Point> = Vec::new();
    for &p in pts.iter().rev() {
        while upper.len() >= 2
            && (upper[upper.len() - 1] - upper[upper.len() - 2]).cross(p - upper[upper.len() - 2])
                <= 0.0
        {
            upper.pop();
        }
        upper.push(p);
    }
    lower.pop();
    upper.pop();
    lower.extend(upper);
    lower
}

/// The obstacle's convex hull grown by `margin` px (Minkowski sum with a circumscribed
/// regular polygon of [`DETOUR_ROUND_SIDES`] sides).
pub fn inflated_hull(poly: &Polygon, margin: f64) -> Vec<Point> {
    let n = DETOUR_ROUND_SIDES;
    let r = margin / (std::f64::consts::PI / n as f64).cos();
    let mut pts = Vec::with_capacity(poly.vertices().len() * n);
    for &v in poly.vertices() {
        for k in 0..n {
            let a = 2.0 * std::f64::consts::PI * (k as f64 + 0.5) / n as f64;
            pts.push(v + Point::new(a.cos(), a.sin()) * r);
        }
    }
    convex_hull(pts)
}

/// Guides the portion of `path` that collides with obstacle `obstacle` around the obstacle's
/// inflated convex hull (margin [`DETOUR_MARGIN_FACTOR`]·`clearance`), going round on the side
/// where `guide` passes the obstacle, then shortcuts the detour where the straight line keeps
/// the clearance. Returns `None` when the path does not collide with that obstacle, when no
/// vertex before or after the collision lies outside the grown hull (the ends are kept), or
/// when the obstacle index is out of range.
pub fn detour_around(
    scene: &Scene,
    path: &Path,
    guide: &Path,
    obstacle: usize,
    clearance: f64,
) -> Option<Path> {
    let poly = &scene.obstacles().get(obstacle)?.polygon;
    let pts = path.points();
    let hits: Vec<usize> = path
        .segments()
        .enumerate()
        .filter(|(_, s)| poly.intersects_segment(s))
        .map(|(i, _)| i)
        .collect();
    let (&first, &last) = (hits.first()?, hits.last()?);
    let margin = DETOUR_MARGIN_FACTOR * clearance.max(1.0);
    let hull = inflated_hull(poly, margin);
    if hull.len() < 3 {
        return None;
    }
    let hull_poly = Polygon::new(hull.clone()).ok()?;
    let ia = (0..=first).rev().find(|&i| !hull_poly.contains(pts[i]))?;
    let ib = (last + 1..pts.len()).find(|&i| !hull_poly.contains(pts[i]))?;
    let (a, b) = (pts[ia], pts[ib]);
    // side of the guide relative to the chord a→b, near the obstacle
    let (ta, tb) = (path.tau_of_vertex(ia), path.tau_of_vertex(ib));
    let c = poly.centroid();
    let mut gbest = (f64::INFINITY, guide.point_at(0.5 * (ta + tb)));
    for k in 0..=SIDE_SAMPLES {
        let t = ta + (tb - ta) * k as f64 / SIDE_SAMPLES as f64;
        let g = guide.point_at(t);
        let d = poly.distance(g) + 1e-6 * g.dist(c);
        if d < gbest.0 {
            gbest = (d, g);
        }
    }
    let guide_side = (b - a).cross(gbest.1 - a);
    let na = nearest(&hull, a);
    let nb = nearest(&hull, b);
    let n = hull.len();
    let mut cands = Vec::new();
    for dir in [1isize, -1] {
        let mut chain = vec![a];
        let mut i = na;
        loop {
            chain.push(hull[i]);
            if i == nb {
                break;
            }
            i = ((i as isize + dir).rem_euclid(n as isize)) as usize;
        }
        chain.push(b);
        let mid = chain[1..chain.len() - 1]
            .iter()
            .fold(Point::ZERO, |s, &p| s + p)
            / (chain.len() - 2) as f64;
        let side = (b - a).cross(mid - a);
        let pulled = string_pull(scene, &chain, poly, 0.5 * margin);
        let len: f64 = pulled.windows(2).map(|w| w[0].dist(w[1])).sum();
        cands.push((side, len, pulled));
    }
    let pick = if guide_side.abs() > 1e-9 {
        cands
            .iter()
            .find(|c| c.0.signum() == guide_side.signum())
            .or_else(|| cands.first())?
    } else {
        cands.iter().min_by(|x, y| x.1.total_cmp(&y.1))?
    };
    let mut out: Vec<Point> = pts[..ia].to_vec();
    out.extend_from_slice(&pick.2);
    out.extend_from_slice(&pts[ib + 1..]);
    Path::new(out).ok()
}

fn nearest(pts: &[Point], p: Point) -> usize {
    let mut best = (f64::INFINITY, 0);
    for (i, q) in pts.iter().enumerate() {
        let d = q.dist_sq(p);
        if d < best.0 {
            best = (d, i);
        }
    }
    best.1
}

/// Greedy shortcutting of a chain: from each kept point jump to the farthest later point
/// whose straight segment keeps `keep` px from `poly` and is free in the scene.
fn string_pull(scene: &Scene, chain: &[Point], poly: &Polygon, keep: f64) -> Vec<Point> {
    let mut out = vec![chain[0]];
    let mut i = 0;
    while i + 1 < chain.len() {
        let mut j = chain.len() - 1;
        while j > i + 1 {
            let s = Segment::new(chain[i], chain[j]);
            if poly.dist_to_segment(&s) >= keep && scene.segment_free(&s, 0.0) {
                break;
            }
            j -= 1;
        }
        out.push(chain[j]);
        i = j;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use dom_proto::Obstacle;

    fn block_scene() -> Scene {
        Scene::new(
            640.0,
            480.0,
            vec![Obstacle {
                name: "foam".into(),
                polygon: Polygon::rect(Point::new(230.0, 170.0), Point::new(70.0, 60.0)),
            }],
        )
    }

    #[test]
    fn push_out_moves_path_towards_guide() {
        let scene = block_scene();
        let guide = Path::straight(Point::new(100.0, 150.0), Point::new(450.0, 150.0)).unwrap();
        let path = Path::straight(Point::new(100.0, 180.0), Point::new(450.0, 180.0)).unwrap();
        let mut rep = ResolveReport::default();
        let out = push_out(&scene, &path, &guide, 5.0, &mut rep).unwrap();
        assert!(rep.free, "{rep:?}");
        assert!(path_is_free(&scene, &out));
        assert_eq!(out.start(), path.start());
        assert_eq!(out.end(), path.end());
        // it went over the block (the guide's side), not under it
        assert!(out.points().iter().all(|p| p.y <= 180.0 + 1e-9));
    }

    #[test]
    fn detour_goes_round_on_guide_side() {
        let scene = block_scene();
        let guide = Path::straight(Point::new(100.0, 250.0), Point::new(450.0, 250.0)).unwrap();
        let path = Path::straight(Point::new(100.0, 190.0), Point::new(450.0, 190.0)).unwrap();
        let out = detour_around(&scene, &path, &guide, 0, 5.0).unwrap();
        assert!(path_is_free(&scene, &out), "{:?}", out.points());
        assert!(out.points().iter().any(|p| p.y > 230.0));
        assert!(out.points().iter().all(|p| p.y >= 190.0 - 1e-9));
        assert_eq!(out.end(), path.end());
    }
}
