//! The strong homotopic-like check of Definition 1 (eq. 14–15).
//!
//! For a pair (i, j) the path σ'_{i,j} = σ_{j,i|0} * σ_i * σ_{i,j|d} (eq. 14) runs from s_0,j to
//! s_d,j like σ_j; the pair is strong homotopic-like when the straight-line homotopy
//! ψ(x, τ) = (1 − x) σ'_{i,j}(τ) + x σ_j(τ) (eq. 15) stays in X_free for all x, τ ∈ [0, 1].
//!
//! The check splits τ at every vertex of both paths, so that inside one cell [τ_k, τ_{k+1}] both
//! paths are straight and ψ is a bilinear patch with corners A = σ'(τ_k), B = σ'(τ_{k+1}),
//! C = σ_j(τ_k), D = σ_j(τ_{k+1}), whose image lies in the convex hull of A, B, C, D. Per cell:
//!
//! 1. obstacles whose bounding box misses the cell's box are skipped (the usual case);
//! 2. the four boundary curves of the patch — the x-segments ψ(·, τ_k), ψ(·, τ_{k+1}) and the
//!    τ-segments A→B, C→D — are tested exactly against the obstacle polygon;
//! 3. when none touches it, the obstacle can only lie wholly inside the patch. The Jacobian
//!    determinant of a 2-D bilinear map is affine, so if it has one strict sign at the four
//!    corners the patch is a convex quadrilateral and "one obstacle vertex inside the
//!    quadrilateral A B D C" decides exactly; otherwise (a folded patch) the τ-segments
//!    ψ(x_m, ·) on a grid of [`HOMOTOPY_X_SAMPLES`] values of x are tested, and the patch is
//!    also split into [`HOMOTOPY_FOLD_TAU_SPLITS`] sub-cells in τ whose x-segments are tested,
//!    so that thin obstacles between samples are not skipped.
//!
//! Appendix B shows the two orientations of a pair equivalent for homotopies in general, but
//! its homotopies are not straight lines, and for the straight-line ψ of eq. (15) they are
//! not: σ'_{i,j} → σ_j can be free while σ'_{j,i} → σ_i crosses an obstacle (the test
//! `one_orientation_is_not_enough`). So every pair is checked both ways.

use dom_proto::{Aabb, Path, Point, Polygon, Scene, Segment};
use serde::Serialize;

/// Number of x values (including 0 and 1) whose τ-segments are tested in a folded cell.
pub const HOMOTOPY_X_SAMPLES: usize = 9;

/// Number of τ sub-cells whose x-segments are tested in a folded cell.
pub const HOMOTOPY_FOLD_TAU_SPLITS: usize = 8;

/// Newton iterations used to express a collision point inside a patch as (x, τ).
const INVERSE_ITERS: usize = 12;

/// The result for one pair of paths.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PairReport {
    /// Feedback id of path i (the one made into σ'_{i,j}).
    pub a: String,
    /// Feedback id of path j.
    pub b: String,
    /// Whether ψ stays collision-free.
    pub ok: bool,
    /// The first collision found in τ order: (x, τ, point px).
    pub first_collision: Option<(f64, f64, Point)>,
}

/// σ'_{i,j} of eq. (14): from s_0,j straight to s_0,i, along σ_i, straight to s_d,j.
pub fn sigma_prime(sigma_i: &Path, s0j: Point, sdj: Point) -> Path {
    let mut pts = Vec::with_capacity(sigma_i.points().len() + 2);
    pts.push(s0j);
    pts.extend_from_slice(sigma_i.points());
    pts.push(sdj);
    Path::new(pts).expect("points of valid paths are finite")
}

/// Checks whether σ_i and σ_j are strong path homotopic-like (ψ of eq. 15 between σ'_{i,j}
/// and σ_j collision-free, touching an obstacle counts as a collision). Returns the first
/// collision (x, τ, point) found in τ order, or `None` when the homotopy is free.
pub fn strong_pair(scene: &Scene, sigma_i: &Path, sigma_j: &Path) -> Option<(f64, f64, Point)> {
    let sp = sigma_prime(sigma_i, sigma_j.start(), sigma_j.end());
    homotopy_collision(scene, &sp, sigma_j)
}

/// The first collision of the straight-line homotopy ψ(x, τ) = (1 − x) p(τ) + x q(τ) between
/// two paths (any two paths; they need not share end points).
pub fn homotopy_collision(scene: &Scene, p: &Path, q: &Path) -> Option<(f64, f64, Point)> {
    let bb = {
        let a = Aabb::from_points(p.points().iter().chain(q.points()).copied());
        a
    };
    let cands: Vec<&Polygon> = scene
        .obstacles()
        .iter()
        .map(|o| &o.polygon)
        .filter(|poly| poly.aabb().overlaps(&bb))
        .collect();
    if cands.is_empty() {
        return None;
    }
    let ts = breakpoints(p, q);
    let mut a = p.point_at(0.0);
    let mut c = q.point_at(0.0);
    for w in ts.windows(2) {
        let (t0, t1) = (w[0], w[1]);
        let b = p.point_at(t1);
        let d = q.point_at(t1);
        let cell = Aabb::from_points([a, b, c, d]);
        for poly in &cands {
            if !poly.aabb().overlaps(&cell) {
                continue;
            }
            if let Some(hit) = cell_collision(poly, [a, b, c, d], t0, t1) {
                return Some(hit);
            }
        }
        a = b;
        c = d;
    }
    None
}

/// Sorted union of the vertex τ's of both paths (with 0 and 1).
fn breakpoints(p: &Path, q: &Path) -> Vec<f64> {
    let tp: Vec<f64> = (0..p.points().len()).map(|i| p.tau_of_vertex(i)).collect();
    let tq: Vec<f64> = (0..q.points().len()).map(|i| q.tau_of_vertex(i)).collect();
    let mut out = Vec::with_capacity(tp.len() + tq.len() + 2);
    out.push(0.0);
    let (mut i, mut j) = (0, 0);
    while i < tp.len() || j < tq.len() {
        let t = if j >= tq.len() || (i < tp.len() && tp[i] <= tq[j]) {
            i += 1;
            tp[i - 1]
        } else {
            j += 1;
            tq[j - 1]
        };
        if t - out[out.len() - 1] > 1e-12 {
            out.push(t);
        }
    }
    if out[out.len() - 1] < 1.0 {
        out.push(1.0);
    }
    out
}

/// Bilinear patch corners: A = p(t0), B = p(t1), C = q(t0), D = q(t1).
fn psi(c: &[Point; 4], x: f64, s: f64) -> Point {
    let [a, b, cc, d] = *c;
    (a.lerp(b, s)) * (1.0 - x) + (cc.lerp(d, s)) * x
}

fn cell_collision(poly: &Polygon, c: [Point; 4], t0: f64, t1: f64) -> Option<(f64, f64, Point)> {
    let [a, b, cc, d] = c;
    let tau = |s: f64| t0 + (t1 - t0) * s;
    // x-segment at τ_k (at τ_{k+1} it is the next cell's first one, but the last cell needs it)
    let edges: [(Segment, bool, f64); 4] = [
        (Segment::new(a, cc), true, 0.0),
        (Segment::new(a, b), false, 0.0),
        (Segment::new(cc, d), false, 1.0),
        (Segment::new(b, d), true, 1.0),
    ];
    let mut best: Option<(f64, f64, Point)> = None;
    for (seg, is_x, fixed) in edges {
        if poly.intersects_segment(&seg) {
            let (_, on_seg, _) = poly.closest_points_to_segment(&seg);
            let u = seg.closest_param(on_seg);
            let (x, s) = if is_x { (u, fixed) } else { (fixed, u) };
            let hit = (x, tau(s), on_seg);
            if best.is_none_or(|h| hit.1 < h.1) {
                best = Some(hit);
            }
        }
    }
    if best.is_some() {
        return best;
    }
    // no boundary contact: the obstacle is wholly inside the patch or wholly outside it
    let jac = |x: f64, s: f64| -> f64 {
        let dx = (cc - a) + ((d - cc) - (b - a)) * s;
        let ds = (b - a) * (1.0 - x) + (d - cc) * x;
        dx.cross(ds)
    };
    let js = [jac(0.0, 0.0), jac(0.0, 1.0), jac(1.0, 0.0), jac(1.0, 1.0)];
    let v0 = poly.vertices()[0];
    if js.iter().all(|&j| j > 0.0) || js.iter().all(|&j| j < 0.0) {
        let quad = Polygon::new(vec![a, b, d, cc]).ok()?;
        if quad.contains(v0) {
            let (x, s) = invert(&c, v0);
            return Some((x, tau(s), v0));
        }
        return None;
    }
    // folded or degenerate patch: grid of τ-segments and x-segments
    for m in 0..HOMOTOPY_X_SAMPLES {
        let x = m as f64 / (HOMOTOPY_X_SAMPLES - 1) as f64;
        let seg = Segment::new(psi(&c, x, 0.0), psi(&c, x, 1.0));
        if poly.intersects_segment(&seg) {
            let (_, on_seg, _) = poly.closest_points_to_segment(&seg);
            return Some((x, tau(seg.closest_param(on_seg)), on_seg));
        }
    }
    for k in 1..HOMOTOPY_FOLD_TAU_SPLITS {
        let s = k as f64 / HOMOTOPY_FOLD_TAU_SPLITS as f64;
        let seg = Segment::new(psi(&c, 0.0, s), psi(&c, 1.0, s));
        if poly.intersects_segment(&seg) {
            let (_, on_seg, _) = poly.closest_points_to_segment(&seg);
            return Some((seg.closest_param(on_seg), tau(s), on_seg));
        }
    }
    None
}

/// (x, s) with ψ(x, s) ≈ p, by Newton's method clamped to the unit square.
fn invert(c: &[Point; 4], p: Point) -> (f64, f64) {
    let [a, b, cc, d] = *c;
    let (mut x, mut s) = (0.5, 0.5);
    for _ in 0..INVERSE_ITERS {
        let r = psi(c, x, s) - p;
        let dx = (cc - a) + ((d - cc) - (b - a)) * s;
        let ds = (b - a) * (1.0 - x) + (d - cc) * x;
        let det = dx.cross(ds);
        if det.abs() < 1e-12 {
            break;
        }
        // solve [dx ds] [δx δs]^T = r
        let ddx = r.cross(ds) / det;
        let dds = dx.cross(r) / det;
        x = (x - ddx).clamp(0.0, 1.0);
        s = (s - dds).clamp(0.0, 1.0);
    }
    (x, s)
}

/// Checks every unordered pair of `paths` (parallel to `ids`) in both orientations (σ'_{i,j}
/// against σ_j, then σ'_{j,i} against σ_i): one report per pair (i < j; `a` is the path made
/// into σ' of the orientation that failed), and whether the whole set is strong
/// homotopic-like (vacuously true for zero or one path).
pub fn check_set(scene: &Scene, ids: &[String], paths: &[Path]) -> (Vec<PairReport>, bool) {
    let id = |k: usize| ids.get(k).cloned().unwrap_or_default();
    let mut out = Vec::new();
    for i in 0..paths.len() {
        for j in i + 1..paths.len() {
            let (a, b, hit) = match strong_pair(scene, &paths[i], &paths[j]) {
                Some(hit) => (i, j, Some(hit)),
                None => (j, i, strong_pair(scene, &paths[j], &paths[i])),
            };
            let (a, b) = if hit.is_some() { (a, b) } else { (i, j) };
            out.push(PairReport {
                a: id(a),
                b: id(b),
                ok: hit.is_none(),
                first_collision: hit,
            });
        }
    }
    let all = out.iter().all(|r| r.ok);
    (out, all)
}

#[cfg(test)]
mod tests {
    use super::*;
    use dom_proto::Obstacle;

    fn scene_with(poly: Polygon) -> Scene {
        Scene::new(
            640.0,
            480.0,
            vec![Obstacle {
                name: "E".into(),
                polygon: poly,
            }],
        )
    }

    #[test]
    fn opposite_sides_of_an_obstacle_are_not_strong() {
        let scene = scene_with(Polygon::rect(
            Point::new(280.0, 200.0),
            Point::new(80.0, 80.0),
        ));
        let above = Path::new(vec![
            Point::new(100.0, 230.0),
            Point::new(320.0, 150.0),
            Point::new(540.0, 230.0),
        ])
        .unwrap();
        let below = Path::new(vec![
            Point::new(100.0, 250.0),
            Point::new(320.0, 330.0),
            Point::new(540.0, 250.0),
        ])
        .unwrap();
        let hit = strong_pair(&scene, &above, &below).expect("must collide");
        assert!(scene.obstacles()[0].polygon.distance(hit.2) < 1e-6);
        assert!((0.0..=1.0).contains(&hit.0) && (0.0..=1.0).contains(&hit.1));
        // same side: fine
        let above2 = above.translated(Point::new(0.0, 20.0));
        assert!(strong_pair(&scene, &above, &above2).is_none());
        let ids = vec!["s1".to_string(), "s2".to_string()];
        let (rep, all) = check_set(&scene, &ids, &[above, below]);
        assert!(!all);
        assert_eq!(rep.len(), 1);
        assert!(!rep[0].ok);
    }

    #[test]
    fn small_obstacle_inside_a_patch_is_found() {
        // a tiny obstacle strictly between two long straight paths, far from every sample
        let scene = scene_with(Polygon::rect(
            Point::new(318.0, 238.0),
            Point::new(4.0, 4.0),
        ));
        let p = Path::straight(Point::new(100.0, 200.0), Point::new(540.0, 200.0)).unwrap();
        let q = Path::straight(Point::new(100.0, 280.0), Point::new(540.0, 280.0)).unwrap();
        let hit = homotopy_collision(&scene, &p, &q).expect("inside the swept quad");
        assert!((hit.0 - 0.475).abs() < 0.05, "{hit:?}");
        assert!((hit.1 - 0.495).abs() < 0.05, "{hit:?}");
    }

    #[test]
    fn empty_and_singleton_sets_are_strong() {
        let scene = scene_with(Polygon::rect(
            Point::new(280.0, 200.0),
            Point::new(80.0, 80.0),
        ));
        assert!(check_set(&scene, &[], &[]).1);
        let p = Path::straight(Point::new(10.0, 10.0), Point::new(50.0, 10.0)).unwrap();
        assert!(check_set(&scene, &["s1".into()], &[p]).1);
    }

    #[test]
    fn one_orientation_is_not_enough() {
        // two straight paths and a square between them: σ'_{i,j} → σ_j passes beside it,
        // σ'_{j,i} → σ_i sweeps across it
        let scene = scene_with(Polygon::rect(
            Point::new(219.0, 209.0),
            Point::new(17.0, 17.0),
        ));
        let i = Path::straight(Point::new(588.0, 325.0), Point::new(130.0, 403.0)).unwrap();
        let j = Path::straight(Point::new(104.0, 155.0), Point::new(434.0, 243.0)).unwrap();
        assert!(strong_pair(&scene, &i, &j).is_none());
        assert!(strong_pair(&scene, &j, &i).is_some());
        let ids = vec!["i".to_string(), "j".to_string()];
        let (rep, all) = check_set(&scene, &ids, &[i, j]);
        assert!(!all, "the set is not strong homotopic-like");
        assert_eq!(
            (rep[0].a.as_str(), rep[0].b.as_str(), rep[0].ok),
            ("j", "i", false)
        );
    }
}
