//! Contact between the object and obstacle polygons (the scene's obstacles and its four
//! border walls), with Coulomb friction.
//!
//! Two projections run after the constraint solve of every substep:
//! * **edges**: an obstacle vertex that crossed a boundary edge of the mesh (a corner poking
//!   between two particles, or a thin obstacle's end straddled by an edge) is put back on the
//!   side it came from by moving the edge's two particles (point–edge constraint);
//! * **particles**: a particle inside an obstacle (or closer than a chain's radius) is moved
//!   out along the nearest boundary normal; the tangential part of its motion in this substep
//!   is reduced by friction (static when below μ × depth).
//!
//! Particles run last, so after every substep no particle is inside an obstacle.

use crate::object::Mesh;
use dom_proto::geom::{Aabb, Point, Polygon, Segment};

/// Particles are put this far outside an obstacle boundary, px.
pub const CONTACT_SKIN_PX: f64 = 0.01;
/// Largest normal depth per substep that friction acts on, px: it bounds the normal force
/// a contact can press with (0.05 px in 1 ms is 5·10⁴ px/s² on a unit-mass particle), as the
/// arms' pull limit bounds the tension that presses the object on an obstacle. Without it a
/// stiff edge wrapped round a corner wedges itself by friction.
pub const MAX_FRICTION_DEPTH_PX: f64 = 0.05;
/// The object counts as touching an obstacle when closer than this (plus its radius), px.
pub const CONTACT_TOLERANCE_PX: f64 = 0.1;

/// Obstacle polygons with their bounding boxes.
#[derive(Clone, Debug)]
pub(crate) struct Obstacles {
    pub polys: Vec<Polygon>,
    /// Orientation sign of each polygon: +1 when its signed area is positive.
    orient: Vec<f64>,
    /// Convex vertices of each polygon with their inward bisectors (unit).
    corners: Vec<Vec<(Point, Point)>>,
}

impl Obstacles {
    pub fn new(polys: Vec<Polygon>) -> Obstacles {
        let orient: Vec<f64> = polys.iter().map(|p| p.signed_area().signum()).collect();
        let corners = polys
            .iter()
            .zip(&orient)
            .map(|(p, &o)| {
                let v = p.vertices();
                let n = v.len();
                (0..n)
                    .filter_map(|i| {
                        let (a, b, c) = (v[(i + n - 1) % n], v[i], v[(i + 1) % n]);
                        let (u, w) = ((b - a).normalized()?, (c - b).normalized()?);
                        // Convex when the turn has the polygon's orientation.
                        if u.cross(w) * o <= 1e-12 {
                            return None;
                        }
                        let bis = (w - u).normalized()?;
                        Some((b, bis))
                    })
                    .collect()
            })
            .collect();
        Obstacles {
            polys,
            orient,
            corners,
        }
    }

    /// The obstacles whose bounding box overlaps `bb`, into `out` (cleared first).
    pub fn near(&self, bb: &Aabb, out: &mut Vec<usize>) {
        out.clear();
        out.extend((0..self.polys.len()).filter(|&k| self.polys[k].aabb().overlaps(bb)));
    }

    /// Whether the segment from `a` to `b` passes through one of the obstacles `near`
    /// (indices): it touches the obstacle, and the obstacle reaches farther than `margin`
    /// (px) from the segment's line on both sides of it (a segment that only clips a corner
    /// by up to `margin` does not count).
    pub fn blocks(&self, near: &[usize], a: Point, b: Point, margin: f64) -> bool {
        if near.is_empty() {
            return false;
        }
        let sb = Aabb::from_points([a, b]);
        let s = Segment::new(a, b);
        near.iter().any(|&k| {
            let poly = &self.polys[k];
            if !(poly.aabb().overlaps(&sb) && poly.intersects_segment(&s)) {
                return false;
            }
            let Some(u) = (b - a).normalized() else {
                return false;
            };
            let (mut left, mut right) = (0.0f64, 0.0f64);
            for &v in poly.vertices() {
                let side = u.cross(v - a);
                left = left.max(side);
                right = right.max(-side);
            }
            left.min(right) > margin
        })
    }

    /// Closest boundary point of obstacle `k` to `p` and the outward normal there.
    fn closest(&self, k: usize, p: Point) -> (Point, Point) {
        let poly = &self.polys[k];
        let mut best = (f64::INFINITY, Point::ZERO, Point::new(0.0, -1.0));
        for e in poly.edges() {
            let q = e.closest_point(p);
            let d = q.dist_sq(p);
            if d < best.0 {
                let dir = e.b - e.a;
                // Outward normal of a positively oriented polygon is (dy, -dx).
                let n = Point::new(dir.y, -dir.x) * self.orient[k];
                best = (d, q, n.normalized().unwrap_or(Point::new(0.0, -1.0)));
            }
        }
        (best.1, best.2)
    }
}

/// Bounding box of the mesh's particles, grown by [`BROADPHASE_MARGIN_PX`] so it still
/// holds them after the small moves of one contact pass.
pub(crate) fn broadphase_box(mesh: &Mesh) -> Aabb {
    Aabb::from_points(mesh.x.iter().copied()).inflated(BROADPHASE_MARGIN_PX)
}

/// Margin of the object's broad-phase box (its particles' bounding box), px.
pub const BROADPHASE_MARGIN_PX: f64 = 1.0;

/// Edge projection (see the module doc): a convex obstacle corner must not be on the
/// obstacle's side of a boundary edge within the edge's span; when it is, the edge's two
/// particles are moved (point–edge constraint) so the edge passes outside the corner. Marks
/// the particles it moved in `wrapped` (their contact in this substep is frictionless: an
/// edge wrapped round a corner slides round it). Returns how many corrections were made.
pub(crate) fn project_edges(
    mesh: &mut Mesh,
    obs: &Obstacles,
    bb: &Aabb,
    wrapped: &mut [bool],
) -> usize {
    let r = mesh.radius + CONTACT_SKIN_PX;
    let bb = bb.inflated(r);
    let mut count = 0;
    for (k, poly) in obs.polys.iter().enumerate() {
        if !poly.aabb().overlaps(&bb) {
            continue;
        }
        for ei in 0..mesh.boundary_edges.len() {
            let [a, b] = mesh.boundary_edges[ei];
            let (wa, wb) = (mesh.w[a], mesh.w[b]);
            if wa + wb == 0.0 {
                continue;
            }
            let ebb = Aabb::from_points([mesh.x[a], mesh.x[b]]).inflated(r);
            if !poly.aabb().overlaps(&ebb) {
                continue;
            }
            for &(v, bis) in &obs.corners[k] {
                if !ebb.contains(v) {
                    continue;
                }
                let (p, q) = (mesh.x[a], mesh.x[b]);
                let e = q - p;
                let len2 = e.norm_sq();
                if len2 < 1e-12 {
                    continue;
                }
                let t = (v - p).dot(e) / len2;
                if t <= 0.0 || t >= 1.0 {
                    continue;
                }
                let n = e.perp() / len2.sqrt();
                let nb = n.dot(bis);
                if nb.abs() < 1e-6 {
                    continue;
                }
                // The edge belongs on the far side of the corner from the obstacle.
                let sigma = nb.signum();
                let c = sigma * (v - p).dot(n) - r;
                if c >= 0.0 {
                    continue;
                }
                let den = wa * (1.0 - t) * (1.0 - t) + wb * t * t;
                if den < 1e-12 {
                    continue;
                }
                let f = c / den;
                mesh.x[a] += n * (sigma * wa * (1.0 - t) * f);
                mesh.x[b] += n * (sigma * wb * t * f);
                wrapped[a] = true;
                wrapped[b] = true;
                count += 1;
            }
        }
    }
    count
}

/// Particle projection with friction `mu` (see the module doc). The friction's normal
/// depth is measured from `solved` (the positions after the constraint solve, before the
/// edge projection), so an edge wrapped round a corner does not lock by friction. Returns
/// how many particles were in contact.
pub(crate) fn project_particles(
    mesh: &mut Mesh,
    obs: &Obstacles,
    mu: f64,
    bb: &Aabb,
    solved: &[Point],
    wrapped: &[bool],
) -> usize {
    let r = mesh.radius;
    let bb = bb.inflated(r + CONTACT_SKIN_PX);
    let mut count = 0;
    for (k, poly) in obs.polys.iter().enumerate() {
        if !poly.aabb().overlaps(&bb) {
            continue;
        }
        let pbb = poly.aabb().inflated(r + CONTACT_SKIN_PX);
        for i in 0..mesh.x.len() {
            if mesh.w[i] == 0.0 {
                continue;
            }
            let p = mesh.x[i];
            if !pbb.contains(p) {
                continue;
            }
            let inside = poly.contains(p);
            let (q, n_edge) = obs.closest(k, p);
            let d = q.dist_sq(p).sqrt();
            let n = if inside {
                if d > 1e-9 {
                    (q - p) / d
                } else {
                    n_edge
                }
            } else {
                if d >= r + CONTACT_SKIN_PX * 0.5 {
                    continue;
                }
                if d > 1e-9 {
                    (p - q) / d
                } else {
                    n_edge
                }
            };
            let target = q + n * (r + CONTACT_SKIN_PX);
            let depth = (target - solved[i])
                .dot(n)
                .clamp(0.0, MAX_FRICTION_DEPTH_PX);
            let prev = mesh.prev[i];
            let disp = target - prev;
            let dn = disp.dot(n);
            let mut tan = disp - n * dn;
            let tl = tan.norm_sq().sqrt();
            let mu = if wrapped[i] { 0.0 } else { mu };
            if tl <= mu * depth {
                tan = Point::ZERO;
            } else if tl > 0.0 {
                tan = tan * (1.0 - mu * depth / tl);
            }
            let moved = prev + n * dn + tan;
            // Friction must not pull the particle back inside.
            mesh.x[i] = if poly.contains(moved) { target } else { moved };
            count += 1;
        }
    }
    count
}

/// Smallest distance between the object and any obstacle (0 when touching or
/// overlapping), px, and the index of that obstacle. A chain's radius is subtracted.
pub(crate) fn object_distance(mesh: &Mesh, obs: &Obstacles) -> (f64, usize) {
    let mut best = (f64::INFINITY, 0usize);
    for (k, poly) in obs.polys.iter().enumerate() {
        let pbb = poly.aabb();
        for &[a, b] in &mesh.boundary_edges {
            let s = Segment::new(mesh.x[a], mesh.x[b]);
            if s.aabb().inflated(best.0.min(1e9)).overlaps(pbb) || best.0.is_infinite() {
                let d = poly.dist_to_segment(&s);
                if d < best.0 {
                    best = (d, k);
                }
            }
        }
        for &p in &mesh.x {
            if pbb.dist_to_point(p) < best.0 {
                let d = poly.distance(p);
                if d < best.0 {
                    best = (d, k);
                }
            }
        }
    }
    ((best.0 - mesh.radius).max(0.0), best.1)
}

/// Deepest penetration of a particle into an obstacle (its radius included), px; 0 when
/// none is inside.
pub(crate) fn max_penetration(mesh: &Mesh, obs: &Obstacles) -> f64 {
    let mut worst: f64 = 0.0;
    for poly in &obs.polys {
        let pbb = poly.aabb().inflated(mesh.radius);
        for &p in &mesh.x {
            if pbb.contains(p) {
                let sd = poly.signed_distance(p);
                worst = worst.max(mesh.radius - sd);
            }
        }
    }
    worst.max(0.0)
}

/// Samples per boundary edge of the edge-penetration measure (`Truth::max_edge_penetration_px`).
pub const EDGE_SAMPLES: usize = 9;

/// Deepest point of a boundary edge inside an obstacle (sampled at [`EDGE_SAMPLES`] points
/// per edge; a chain's radius included), px; 0 when none is inside. This is what a corner
/// poking between two particles, or an edge straddling a thin obstacle, shows as.
pub(crate) fn max_edge_penetration(mesh: &Mesh, obs: &Obstacles) -> f64 {
    let mut worst: f64 = 0.0;
    for poly in &obs.polys {
        let pbb = poly.aabb().inflated(mesh.radius);
        for &[a, b] in &mesh.boundary_edges {
            let s = Segment::new(mesh.x[a], mesh.x[b]);
            if !pbb.overlaps(&s.aabb()) {
                continue;
            }
            for k in 0..EDGE_SAMPLES {
                let p = s.a.lerp(s.b, k as f64 / (EDGE_SAMPLES - 1) as f64);
                if pbb.contains(p) {
                    worst = worst.max(mesh.radius - poly.signed_distance(p));
                }
            }
        }
    }
    worst.max(0.0)
}
