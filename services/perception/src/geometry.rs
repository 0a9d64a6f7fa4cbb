//! The geometric queries of perception: the silhouette–obstacle distance d(O, E) of eq. (1)
//! with bounding-box culling, the end-effector clearance d(r, E), and the inner distance
//! inside the silhouette (§V-B) used to pick the feedback point nearest to p_o.
//!
//! Everything is in image space (px). Obstacles are those of a [`Scene`]: the scenario's
//! polygons *and* the four image-border walls, because the image border bounds X_free
//! (§VI-C) — an object or end-effector near the border is near an obstacle.

use dom_proto::geom::orient;
use dom_proto::{Aabb, Point, Polygon, Scene, Segment};
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Distances below this are "on" a boundary in the inner-distance visibility test, px.
///
/// Points handed to the test (p_o on the silhouette boundary, silhouette vertices) lie on the
/// boundary up to floating-point rounding; coordinates are at most a few thousand px, so
/// rounding is ~1e-12 px and this tolerance is many orders above it while far below a pixel.
pub const BOUNDARY_TOLERANCE_PX: f64 = 1e-6;

/// The closest approach of a silhouette to the obstacles of a scene: d(O, E) of eq. (1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContourClearance {
    /// d(O, E), px; 0 when the silhouette touches or overlaps an obstacle.
    pub distance_px: f64,
    /// p_o, the closest point of the silhouette, px (a shared point on overlap).
    pub on_object: Point,
    /// The closest point of the obstacle, px (equal to `on_object` on overlap).
    pub on_obstacle: Point,
    /// Index of the obstacle in [`Scene::obstacles`] (walls included).
    pub obstacle: usize,
}

/// Distance between two axis-aligned boxes (0 when they overlap), px: a lower bound on the
/// distance between anything inside them.
pub fn aabb_distance(a: &Aabb, b: &Aabb) -> f64 {
    let dx = (a.min.x - b.max.x).max(b.min.x - a.max.x).max(0.0);
    let dy = (a.min.y - b.max.y).max(b.min.y - a.max.y).max(0.0);
    dx.hypot(dy)
}

/// d(O, E) between the solid `silhouette` and every obstacle of `scene` (scenario obstacles
/// *and* the four border walls), with both closest points.
///
/// Exact (the minimum over all edge pairs, plus a containment test for nested polygons),
/// made fast by culling: obstacles are visited in order of their bounding-box distance to the
/// silhouette and skipped once that lower bound reaches the best distance so far, and so are
/// single edges and edge pairs whose boxes are farther apart than the best distance. With
/// ~100 silhouette vertices and ~10 obstacles only the few edge pairs near the closest
/// approach are evaluated exactly.
///
/// A scene always has its four walls, so the answer always exists.
pub fn closest_obstacle(scene: &Scene, silhouette: &Polygon) -> ContourClearance {
    let sil_box = *silhouette.aabb();
    let edges: Vec<(Segment, Aabb)> = silhouette.edges().map(|e| (e, e.aabb())).collect();
    let mut order: Vec<(f64, usize)> = scene
        .obstacles()
        .iter()
        .enumerate()
        .map(|(i, o)| (aabb_distance(&sil_box, o.polygon.aabb()), i))
        .collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0));
    let first = silhouette.vertices()[0];
    let mut best = ContourClearance {
        distance_px: f64::INFINITY,
        on_object: first,
        on_obstacle: first,
        obstacle: order.first().map_or(0, |o| o.1),
    };
    for (lb, i) in order {
        if lb >= best.distance_px {
            break;
        }
        let obstacle = &scene.obstacles()[i].polygon;
        if lb == 0.0 {
            // Nested polygons have no crossing edges: test one vertex of each for containment.
            // (When the boundaries cross, the vertex found is also a shared point.)
            let v = silhouette.vertices()[0];
            if obstacle.contains(v) {
                return overlap(v, i);
            }
            let w = obstacle.vertices()[0];
            if silhouette.contains(w) {
                return overlap(w, i);
            }
        }
        for f in obstacle.edges() {
            let fb = f.aabb();
            if aabb_distance(&fb, &sil_box) >= best.distance_px {
                continue;
            }
            for (e, eb) in &edges {
                if aabb_distance(eb, &fb) >= best.distance_px {
                    continue;
                }
                let (p, q, d) = e.closest_points(&f);
                if d < best.distance_px {
                    best = ContourClearance {
                        distance_px: d,
                        on_object: p,
                        on_obstacle: q,
                        obstacle: i,
                    };
                    if d == 0.0 {
                        return best;
                    }
                }
            }
        }
    }
    best
}

fn overlap(p: Point, obstacle: usize) -> ContourClearance {
    ContourClearance {
        distance_px: 0.0,
        on_object: p,
        on_obstacle: p,
        obstacle,
    }
}

/// d(r, E) of a point (an end-effector), with the closest obstacle point and the obstacle's
/// index in [`Scene::obstacles`] (walls included). Inside an obstacle the distance is 0 and the
/// closest point is `p` itself.
pub fn point_clearance(scene: &Scene, p: Point) -> (f64, Point, usize) {
    let (d, i) = scene.clearance(p);
    let q = scene
        .obstacles()
        .get(i)
        .map_or(p, |o| o.polygon.closest_point(p).0);
    (d, q, i)
}

/// Whether `p` is inside the solid polygon or within [`BOUNDARY_TOLERANCE_PX`] of it.
fn inside(poly: &Polygon, p: Point) -> bool {
    poly.contains(p) || poly.closest_boundary_point(p).dist(p) <= BOUNDARY_TOLERANCE_PX
}

/// Whether the straight segment `a`–`b` stays inside the closed polygon (touching the boundary
/// is allowed), so that the inner distance between its ends is their Euclidean distance.
///
/// The segment is cut at every point where it meets the boundary (crossings and polygon
/// vertices on it); it is inside when no cut is a transversal crossing through the interior of
/// an edge and the midpoint of every piece is inside.
pub fn segment_inside(poly: &Polygon, a: Point, b: Point) -> bool {
    let s = Segment::new(a, b);
    let len = s.length();
    if len <= BOUNDARY_TOLERANCE_PX {
        return inside(poly, a);
    }
    let sb = s.aabb().inflated(BOUNDARY_TOLERANCE_PX);
    let tol_t = BOUNDARY_TOLERANCE_PX / len;
    let mut cuts = vec![0.0, 1.0];
    for e in poly.edges() {
        if !e.aabb().overlaps(&sb) {
            continue;
        }
        let d1 = orient(e.a, e.b, a);
        let d2 = orient(e.a, e.b, b);
        let d3 = orient(a, b, e.a);
        let d4 = orient(a, b, e.b);
        if d1 * d2 < 0.0 && d3 * d4 < 0.0 {
            if let Some((t, u)) = s.intersection_params(&e) {
                let el = e.length().max(BOUNDARY_TOLERANCE_PX);
                let near_edge_end =
                    u * el <= BOUNDARY_TOLERANCE_PX || (1.0 - u) * el <= BOUNDARY_TOLERANCE_PX;
                let near_seg_end = t <= tol_t || t >= 1.0 - tol_t;
                if !near_edge_end && !near_seg_end {
                    return false; // crosses the boundary through an edge's interior
                }
                cuts.push(t);
            }
        }
        if s.dist_to_point(e.a) <= BOUNDARY_TOLERANCE_PX {
            cuts.push(s.closest_param(e.a));
        }
    }
    cuts.sort_by(f64::total_cmp);
    cuts.windows(2)
        .filter(|w| w[1] - w[0] > tol_t)
        .all(|w| inside(poly, a.lerp(b, 0.5 * (w[0] + w[1]))))
}

/// Indices of the reflex (concave) vertices of a polygon: the only places where a shortest
/// path inside the polygon can bend.
pub fn reflex_vertices(poly: &Polygon) -> Vec<usize> {
    let v = poly.vertices();
    let n = v.len();
    let sign = poly.signed_area().signum();
    (0..n)
        .filter(|&i| {
            let prev = v[(i + n - 1) % n];
            let next = v[(i + 1) % n];
            (v[i] - prev).cross(next - v[i]) * sign < 0.0
        })
        .collect()
}

#[derive(PartialEq)]
struct Item(f64, usize);
impl Eq for Item {}
impl PartialOrd for Item {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Item {
    fn cmp(&self, o: &Self) -> Ordering {
        // min-heap on the distance
        o.0.total_cmp(&self.0).then(o.1.cmp(&self.1))
    }
}

/// The target nearest to `from` by inner distance (the length of the shortest path inside
/// the silhouette, §V-B and the paper's ref. \[65\]), with that distance, px; `None` when
/// `targets` is empty.
///
/// What is computed:
/// * Points outside the silhouette (a feedback point displaced by tracking noise, a p_o that
///   is a vertex of an obstacle) are first moved to their closest boundary point, and the
///   length of that move is added to their distance.
/// * Euclidean distance is a lower bound of inner distance, so when the Euclidean-nearest
///   target sees `from` along a segment inside the silhouette ([`segment_inside`]) it is the
///   answer, with no graph search (the common, convex-enough case).
/// * Otherwise a Dijkstra search runs on the visibility graph of `from`, the reflex vertices
///   of the silhouette (shortest paths in a simple polygon bend only there) and the targets
///   (sinks), with edges evaluated lazily; it stops at the first target settled. This is the
///   exact inner distance for a simple polygon; a self-intersecting silhouette gives an
///   approximation.
/// * If no target is reachable (a degenerate silhouette), the Euclidean-nearest is returned
///   with its Euclidean distance.
pub fn nearest_by_inner_distance(
    poly: &Polygon,
    from: Point,
    targets: &[Point],
) -> Option<(usize, f64)> {
    let snap = |p: Point| -> (Point, f64) {
        if inside(poly, p) {
            (p, 0.0)
        } else {
            let q = poly.closest_boundary_point(p);
            (q, q.dist(p))
        }
    };
    let (src, src_extra) = snap(from);
    let snapped: Vec<(Point, f64)> = targets.iter().map(|&t| snap(t)).collect();
    // Euclidean lower bound: if the best by the bound is visible, it is the answer.
    let euclid = snapped
        .iter()
        .enumerate()
        .map(|(i, (p, x))| (i, src.dist(*p) + x + src_extra))
        .min_by(|a, b| a.1.total_cmp(&b.1))?;
    if segment_inside(poly, src, snapped[euclid.0].0) {
        return Some(euclid);
    }
    let reflex: Vec<Point> = reflex_vertices(poly)
        .into_iter()
        .map(|i| poly.vertices()[i])
        .collect();
    // Nodes: 0 = source, 1..=R reflex vertices, then the targets.
    let r = reflex.len();
    let node = |k: usize| -> Point {
        if k == 0 {
            src
        } else if k <= r {
            reflex[k - 1]
        } else {
            snapped[k - 1 - r].0
        }
    };
    let n = 1 + r + snapped.len();
    let mut dist = vec![f64::INFINITY; n];
    let mut done = vec![false; n];
    let mut heap = BinaryHeap::new();
    dist[0] = src_extra;
    heap.push(Item(src_extra, 0));
    while let Some(Item(d, u)) = heap.pop() {
        if done[u] {
            continue;
        }
        done[u] = true;
        if u > r {
            return Some((u - 1 - r, d));
        }
        let pu = node(u);
        for v in 1..n {
            if done[v] {
                continue;
            }
            let pv = node(v);
            let extra = if v > r { snapped[v - 1 - r].1 } else { 0.0 };
            let cand = d + pu.dist(pv) + extra;
            if cand < dist[v] && segment_inside(poly, pu, pv) {
                dist[v] = cand;
                heap.push(Item(cand, v));
            }
        }
    }
    Some(euclid)
}
