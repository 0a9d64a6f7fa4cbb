//! 2-D geometry in image space.
//!
//! Units are pixels (f64), origin top-left, x right, y down, as in the paper. All queries are
//! exact floating-point computations on the value types, with no tolerance hidden inside them
//! unless the doc says so; callers that need a clearance pass it explicitly.
//!
//! Polygons may be non-convex and may be given in either orientation. They must be simple
//! (no self-intersections); [`Polygon::new`] checks the cheap conditions (at least three finite
//! vertices, non-zero area).

use serde::{Deserialize, Serialize};
use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub, SubAssign};

/// A point (or a vector) in image space, in pixels.
///
/// Serialised as a two-element array `[x, y]`, which is how scenario files and `plan.json`
/// write points.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(from = "[f64; 2]", into = "[f64; 2]")]
pub struct Point {
    pub x: f64,
    pub y: f64,
}

impl From<[f64; 2]> for Point {
    fn from(a: [f64; 2]) -> Self {
        Point { x: a[0], y: a[1] }
    }
}

impl From<Point> for [f64; 2] {
    fn from(p: Point) -> Self {
        [p.x, p.y]
    }
}

impl Point {
    pub const ZERO: Point = Point { x: 0.0, y: 0.0 };

    pub const fn new(x: f64, y: f64) -> Self {
        Point { x, y }
    }
    pub fn dot(self, o: Point) -> f64 {
        self.x * o.x + self.y * o.y
    }
    /// z-component of the 3-D cross product (positive when `o` is counter-clockwise from
    /// `self` in a right-handed frame; with image y pointing down it is clockwise on screen).
    pub fn cross(self, o: Point) -> f64 {
        self.x * o.y - self.y * o.x
    }
    pub fn norm_sq(self) -> f64 {
        self.dot(self)
    }
    pub fn norm(self) -> f64 {
        self.x.hypot(self.y)
    }
    pub fn dist(self, o: Point) -> f64 {
        (self - o).norm()
    }
    pub fn dist_sq(self, o: Point) -> f64 {
        (self - o).norm_sq()
    }
    /// `self + t (o − self)`.
    pub fn lerp(self, o: Point, t: f64) -> Point {
        self + (o - self) * t
    }
    /// The unit vector in this direction, or `None` for a (near-)zero vector.
    pub fn normalized(self) -> Option<Point> {
        let n = self.norm();
        (n > 1e-12 && n.is_finite()).then(|| self / n)
    }
    /// The vector rotated by +90° in the (x, y) coordinates: `(-y, x)`.
    pub fn perp(self) -> Point {
        Point::new(-self.y, self.x)
    }
    /// Rotated by `angle` radians in the (x, y) coordinates.
    pub fn rotated(self, angle: f64) -> Point {
        let (s, c) = angle.sin_cos();
        Point::new(c * self.x - s * self.y, s * self.x + c * self.y)
    }
    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }
    /// Finite and within ±[`MAX_COORD_PX`] on both axes: a point the geometry of dom can
    /// compute with (squares, cross products, areas and lengths of such points stay finite).
    pub fn in_range(self) -> bool {
        self.is_finite() && self.x.abs() <= MAX_COORD_PX && self.y.abs() <= MAX_COORD_PX
    }
}

/// Largest coordinate magnitude a polygon vertex, a path point or a point on the wire may
/// have, px. Images are at most [`crate::scene::MAX_IMAGE_PX`] wide; this leaves room for the
/// border walls and anything a little outside the image, and keeps every product of two
/// coordinates (areas, cross products, squared distances) far from overflowing.
pub const MAX_COORD_PX: f64 = 1e9;

impl Add for Point {
    type Output = Point;
    fn add(self, o: Point) -> Point {
        Point::new(self.x + o.x, self.y + o.y)
    }
}
impl AddAssign for Point {
    fn add_assign(&mut self, o: Point) {
        self.x += o.x;
        self.y += o.y;
    }
}
impl Sub for Point {
    type Output = Point;
    fn sub(self, o: Point) -> Point {
        Point::new(self.x - o.x, self.y - o.y)
    }
}
impl SubAssign for Point {
    fn sub_assign(&mut self, o: Point) {
        self.x -= o.x;
        self.y -= o.y;
    }
}
impl Mul<f64> for Point {
    type Output = Point;
    fn mul(self, k: f64) -> Point {
        Point::new(self.x * k, self.y * k)
    }
}
impl Div<f64> for Point {
    type Output = Point;
    fn div(self, k: f64) -> Point {
        Point::new(self.x / k, self.y / k)
    }
}
impl Neg for Point {
    type Output = Point;
    fn neg(self) -> Point {
        Point::new(-self.x, -self.y)
    }
}

/// A closed line segment from `a` to `b`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Segment {
    pub a: Point,
    pub b: Point,
}

impl Segment {
    pub const fn new(a: Point, b: Point) -> Self {
        Segment { a, b }
    }
    pub fn length(&self) -> f64 {
        self.a.dist(self.b)
    }
    pub fn midpoint(&self) -> Point {
        self.a.lerp(self.b, 0.5)
    }
    pub fn aabb(&self) -> Aabb {
        Aabb::from_points([self.a, self.b])
    }
    /// The parameter t ∈ [0, 1] of the point of the segment closest to `p`.
    pub fn closest_param(&self, p: Point) -> f64 {
        let d = self.b - self.a;
        let l2 = d.norm_sq();
        if l2 <= 0.0 {
            return 0.0;
        }
        ((p - self.a).dot(d) / l2).clamp(0.0, 1.0)
    }
    /// The point of the segment closest to `p`.
    pub fn closest_point(&self, p: Point) -> Point {
        self.a.lerp(self.b, self.closest_param(p))
    }
    pub fn dist_sq_to_point(&self, p: Point) -> f64 {
        self.closest_point(p).dist_sq(p)
    }
    pub fn dist_to_point(&self, p: Point) -> f64 {
        self.dist_sq_to_point(p).sqrt()
    }
    /// Whether the two closed segments share at least one point (touching counts).
    pub fn intersects(&self, o: &Segment) -> bool {
        let d1 = orient(o.a, o.b, self.a);
        let d2 = orient(o.a, o.b, self.b);
        let d3 = orient(self.a, self.b, o.a);
        let d4 = orient(self.a, self.b, o.b);
        if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
            && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
        {
            return true;
        }
        (d1 == 0.0 && on_segment(o.a, o.b, self.a))
            || (d2 == 0.0 && on_segment(o.a, o.b, self.b))
            || (d3 == 0.0 && on_segment(self.a, self.b, o.a))
            || (d4 == 0.0 && on_segment(self.a, self.b, o.b))
    }
    /// Parameters `(t, u)` of the proper crossing point `self.a + t (b−a) = o.a + u (o.b−o.a)`,
    /// both in [0, 1], or `None` if the segments do not cross or are parallel.
    pub fn intersection_params(&self, o: &Segment) -> Option<(f64, f64)> {
        let r = self.b - self.a;
        let s = o.b - o.a;
        let den = r.cross(s);
        if den.abs() < 1e-12 * (r.norm() * s.norm()).max(1e-300) {
            return None;
        }
        let qp = o.a - self.a;
        let t = qp.cross(s) / den;
        let u = qp.cross(r) / den;
        ((0.0..=1.0).contains(&t) && (0.0..=1.0).contains(&u)).then_some((t, u))
    }
    /// Parameter t along `self` where it meets the infinite line through `o`, if not parallel.
    pub fn line_intersection_param(&self, line: &Segment) -> Option<f64> {
        let r = self.b - self.a;
        let s = line.b - line.a;
        let den = r.cross(s);
        if den.abs() < 1e-12 * (r.norm() * s.norm()).max(1e-300) {
            return None;
        }
        Some((line.a - self.a).cross(s) / den)
    }
    /// Closest points between two segments: `(on_self, on_other, distance)`.
    pub fn closest_points(&self, o: &Segment) -> (Point, Point, f64) {
        if self.intersects(o) {
            if let Some((t, _)) = self.intersection_params(o) {
                let p = self.a.lerp(self.b, t);
                return (p, p, 0.0);
            }
        }
        let cands = [
            (self.a, o.closest_point(self.a)),
            (self.b, o.closest_point(self.b)),
            (self.closest_point(o.a), o.a),
            (self.closest_point(o.b), o.b),
        ];
        let mut best = cands[0];
        let mut bd = best.0.dist_sq(best.1);
        for c in &cands[1..] {
            let d = c.0.dist_sq(c.1);
            if d < bd {
                bd = d;
                best = *c;
            }
        }
        (best.0, best.1, bd.sqrt())
    }
    pub fn dist_to_segment(&self, o: &Segment) -> f64 {
        self.closest_points(o).2
    }
}

/// Twice the signed area of the triangle (a, b, c).
pub fn orient(a: Point, b: Point, c: Point) -> f64 {
    (b - a).cross(c - a)
}

fn on_segment(a: Point, b: Point, p: Point) -> bool {
    p.x >= a.x.min(b.x) && p.x <= a.x.max(b.x) && p.y >= a.y.min(b.y) && p.y <= a.y.max(b.y)
}

/// An axis-aligned bounding box.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Aabb {
    pub min: Point,
    pub max: Point,
}

impl Aabb {
    /// The smallest box around `points` (an empty iterator gives an inverted, empty box).
    pub fn from_points<I: IntoIterator<Item = Point>>(points: I) -> Aabb {
        let mut b = Aabb {
            min: Point::new(f64::INFINITY, f64::INFINITY),
            max: Point::new(f64::NEG_INFINITY, f64::NEG_INFINITY),
        };
        for p in points {
            b.min.x = b.min.x.min(p.x);
            b.min.y = b.min.y.min(p.y);
            b.max.x = b.max.x.max(p.x);
            b.max.y = b.max.y.max(p.y);
        }
        b
    }
    pub fn width(&self) -> f64 {
        self.max.x - self.min.x
    }
    pub fn height(&self) -> f64 {
        self.max.y - self.min.y
    }
    pub fn center(&self) -> Point {
        self.min.lerp(self.max, 0.5)
    }
    /// The box grown by `m` on every side.
    pub fn inflated(&self, m: f64) -> Aabb {
        Aabb {
            min: self.min - Point::new(m, m),
            max: self.max + Point::new(m, m),
        }
    }
    pub fn contains(&self, p: Point) -> bool {
        p.x >= self.min.x && p.x <= self.max.x && p.y >= self.min.y && p.y <= self.max.y
    }
    pub fn overlaps(&self, o: &Aabb) -> bool {
        self.min.x <= o.max.x
            && o.min.x <= self.max.x
            && self.min.y <= o.max.y
            && o.min.y <= self.max.y
    }
    /// Distance from `p` to the box (0 inside).
    pub fn dist_to_point(&self, p: Point) -> f64 {
        let dx = (self.min.x - p.x).max(0.0).max(p.x - self.max.x);
        let dy = (self.min.y - p.y).max(0.0).max(p.y - self.max.y);
        dx.hypot(dy)
    }
}

/// Why a polygon was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PolygonError {
    #[error("a polygon needs at least 3 vertices, got {0}")]
    TooFewVertices(usize),
    #[error("vertex {0} is not finite")]
    NotFinite(usize),
    #[error("vertex {0} is beyond ±{MAX_COORD_PX} px")]
    OutOfRange(usize),
    #[error("the polygon has zero area")]
    Degenerate,
}

/// A simple polygon (convex or not, either orientation), with its bounding box cached.
///
/// Serialised as the list of its vertices `[[x, y], …]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Vec<Point>", into = "Vec<Point>")]
pub struct Polygon {
    vertices: Vec<Point>,
    aabb: Aabb,
}

impl TryFrom<Vec<Point>> for Polygon {
    type Error = PolygonError;
    fn try_from(v: Vec<Point>) -> Result<Self, Self::Error> {
        Polygon::new(v)
    }
}

impl From<Polygon> for Vec<Point> {
    fn from(p: Polygon) -> Self {
        p.vertices
    }
}

impl Polygon {
    /// A polygon from its vertices. Repeated closing vertices (last == first) are dropped.
    ///
    /// Fails with fewer than three vertices, a non-finite vertex or one beyond
    /// ±[`MAX_COORD_PX`], or zero area.
    pub fn new(mut vertices: Vec<Point>) -> Result<Polygon, PolygonError> {
        // a closing vertex (last == first), however often repeated, is dropped, so that a
        // polygon re-encoded and decoded again is the same polygon
        while vertices.len() > 3 && vertices.first() == vertices.last() {
            vertices.pop();
        }
        if vertices.len() < 3 {
            return Err(PolygonError::TooFewVertices(vertices.len()));
        }
        if let Some(i) = vertices.iter().position(|p| !p.is_finite()) {
            return Err(PolygonError::NotFinite(i));
        }
        if let Some(i) = vertices.iter().position(|p| !p.in_range()) {
            return Err(PolygonError::OutOfRange(i));
        }
        let poly = Polygon {
            aabb: Aabb::from_points(vertices.iter().copied()),
            vertices,
        };
        if poly.signed_area().abs() < 1e-9 {
            return Err(PolygonError::Degenerate);
        }
        Ok(poly)
    }
    /// An axis-aligned rectangle from its top-left corner and size.
    pub fn rect(min: Point, size: Point) -> Polygon {
        Polygon::new(vec![
            min,
            Point::new(min.x + size.x, min.y),
            min + size,
            Point::new(min.x, min.y + size.y),
        ])
        .expect("a rectangle of non-zero size is a valid polygon")
    }
    pub fn vertices(&self) -> &[Point] {
        &self.vertices
    }
    pub fn aabb(&self) -> &Aabb {
        &self.aabb
    }
    /// The edges, as segments from vertex i to vertex i+1 (closing edge last).
    pub fn edges(&self) -> impl Iterator<Item = Segment> + '_ {
        let n = self.vertices.len();
        (0..n).map(move |i| Segment::new(self.vertices[i], self.vertices[(i + 1) % n]))
    }
    /// Signed area (shoelace); its sign depends on the orientation.
    pub fn signed_area(&self) -> f64 {
        let n = self.vertices.len();
        let mut a = 0.0;
        for i in 0..n {
            a += self.vertices[i].cross(self.vertices[(i + 1) % n]);
        }
        0.5 * a
    }
    pub fn area(&self) -> f64 {
        self.signed_area().abs()
    }
    /// Area centroid.
    pub fn centroid(&self) -> Point {
        let n = self.vertices.len();
        let mut c = Point::ZERO;
        let mut a = 0.0;
        for i in 0..n {
            let p = self.vertices[i];
            let q = self.vertices[(i + 1) % n];
            let w = p.cross(q);
            a += w;
            c += (p + q) * w;
        }
        c / (3.0 * a)
    }
    /// The same polygon moved by `v`.
    pub fn translated(&self, v: Point) -> Polygon {
        Polygon {
            vertices: self.vertices.iter().map(|&p| p + v).collect(),
            aabb: Aabb {
                min: self.aabb.min + v,
                max: self.aabb.max + v,
            },
        }
    }
    /// Whether `p` is inside or on the boundary (even–odd rule).
    pub fn contains(&self, p: Point) -> bool {
        if !self.aabb.contains(p) {
            return false;
        }
        let n = self.vertices.len();
        let mut inside = false;
        let mut j = n - 1;
        for i in 0..n {
            let a = self.vertices[i];
            let b = self.vertices[j];
            if (a.y > p.y) != (b.y > p.y) {
                let x = a.x + (p.y - a.y) * (b.x - a.x) / (b.y - a.y);
                if p.x < x {
                    inside = !inside;
                }
            }
            j = i;
        }
        inside || self.boundary_dist_sq(p) == 0.0
    }
    fn boundary_dist_sq(&self, p: Point) -> f64 {
        self.edges()
            .map(|e| e.dist_sq_to_point(p))
            .fold(f64::INFINITY, f64::min)
    }
    /// The point of the boundary closest to `p`.
    pub fn closest_boundary_point(&self, p: Point) -> Point {
        let mut best = self.vertices[0];
        let mut bd = f64::INFINITY;
        for e in self.edges() {
            let c = e.closest_point(p);
            let d = c.dist_sq(p);
            if d < bd {
                bd = d;
                best = c;
            }
        }
        best
    }
    /// Distance from `p` to the polygon as a solid: 0 inside or on the boundary.
    pub fn distance(&self, p: Point) -> f64 {
        if self.contains(p) {
            0.0
        } else {
            self.boundary_dist_sq(p).sqrt()
        }
    }
    /// Signed distance: negative inside (depth to the boundary), positive outside.
    pub fn signed_distance(&self, p: Point) -> f64 {
        let d = self.boundary_dist_sq(p).sqrt();
        if self.contains(p) {
            -d
        } else {
            d
        }
    }
    /// Closest points between `p` and the solid polygon: `(point_on_polygon, distance)`.
    /// Inside, the point is `p` itself and the distance 0.
    pub fn closest_point(&self, p: Point) -> (Point, f64) {
        if self.contains(p) {
            (p, 0.0)
        } else {
            let c = self.closest_boundary_point(p);
            (c, c.dist(p))
        }
    }
    /// Whether the closed segment touches the solid polygon (crosses an edge, or lies inside).
    pub fn intersects_segment(&self, s: &Segment) -> bool {
        if !self.aabb.overlaps(&s.aabb()) {
            return false;
        }
        self.edges().any(|e| e.intersects(s)) || self.contains(s.a)
    }
    /// Distance between the segment and the solid polygon (0 when they touch).
    pub fn dist_to_segment(&self, s: &Segment) -> f64 {
        self.closest_points_to_segment(s).2
    }
    /// Closest points between the solid polygon and a segment:
    /// `(on_polygon, on_segment, distance)`.
    pub fn closest_points_to_segment(&self, s: &Segment) -> (Point, Point, f64) {
        if self.contains(s.a) {
            return (s.a, s.a, 0.0);
        }
        let mut best = (self.vertices[0], s.a, f64::INFINITY);
        for e in self.edges() {
            let (pe, ps, d) = e.closest_points(s);
            if d < best.2 {
                best = (pe, ps, d);
                if d == 0.0 {
                    break;
                }
            }
        }
        best
    }
    /// Closest points between two solid polygons: `(on_self, on_other, distance)`.
    /// Overlapping polygons give distance 0 at a shared point.
    pub fn closest_points_to_polygon(&self, o: &Polygon) -> (Point, Point, f64) {
        if let Some(&v) = o.vertices.iter().find(|&&v| self.contains(v)) {
            return (v, v, 0.0);
        }
        if let Some(&v) = self.vertices.iter().find(|&&v| o.contains(v)) {
            return (v, v, 0.0);
        }
        let mut best = (self.vertices[0], o.vertices[0], f64::INFINITY);
        for e in self.edges() {
            for f in o.edges() {
                let (p, q, d) = e.closest_points(&f);
                if d < best.2 {
                    best = (p, q, d);
                }
            }
        }
        best
    }
    /// Distance between two solid polygons.
    pub fn dist_to_polygon(&self, o: &Polygon) -> f64 {
        self.closest_points_to_polygon(o).2
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sq() -> Polygon {
        Polygon::rect(Point::new(0.0, 0.0), Point::new(10.0, 10.0))
    }

    #[test]
    fn contains_inside_boundary_outside() {
        let p = sq();
        assert!(p.contains(Point::new(5.0, 5.0)));
        assert!(p.contains(Point::new(10.0, 5.0)));
        assert!(!p.contains(Point::new(10.5, 5.0)));
    }

    #[test]
    fn non_convex_contains() {
        // a U shape opening upwards (image coordinates)
        let u = Polygon::new(vec![
            Point::new(0.0, 0.0),
            Point::new(2.0, 0.0),
            Point::new(2.0, 8.0),
            Point::new(8.0, 8.0),
            Point::new(8.0, 0.0),
            Point::new(10.0, 0.0),
            Point::new(10.0, 10.0),
            Point::new(0.0, 10.0),
        ])
        .unwrap();
        assert!(!u.contains(Point::new(5.0, 4.0)));
        assert!(u.contains(Point::new(5.0, 9.0)));
        assert!(u.contains(Point::new(1.0, 4.0)));
        assert!((u.distance(Point::new(5.0, 4.0)) - 3.0).abs() < 1e-12);
    }

    #[test]
    fn distances() {
        let p = sq();
        assert_eq!(p.distance(Point::new(5.0, 5.0)), 0.0);
        assert!((p.distance(Point::new(13.0, 14.0)) - 5.0).abs() < 1e-12);
        assert!((p.signed_distance(Point::new(5.0, 3.0)) + 3.0).abs() < 1e-12);
        let s = Segment::new(Point::new(-5.0, 12.0), Point::new(15.0, 12.0));
        assert!((p.dist_to_segment(&s) - 2.0).abs() < 1e-12);
        assert!(!p.intersects_segment(&s));
        let s2 = Segment::new(Point::new(-5.0, 5.0), Point::new(15.0, 5.0));
        assert!(p.intersects_segment(&s2));
        let inner = Segment::new(Point::new(2.0, 2.0), Point::new(3.0, 3.0));
        assert!(p.intersects_segment(&inner));
    }

    #[test]
    fn polygon_polygon_closest_points() {
        let a = sq();
        let b = Polygon::rect(Point::new(20.0, 2.0), Point::new(5.0, 5.0));
        let (pa, pb, d) = a.closest_points_to_polygon(&b);
        assert!((d - 10.0).abs() < 1e-12);
        assert_eq!(pa.x, 10.0);
        assert_eq!(pb.x, 20.0);
    }

    #[test]
    fn segment_intersections() {
        let s = Segment::new(Point::new(0.0, 0.0), Point::new(10.0, 10.0));
        let t = Segment::new(Point::new(0.0, 10.0), Point::new(10.0, 0.0));
        assert!(s.intersects(&t));
        let (a, b) = s.intersection_params(&t).unwrap();
        assert!((a - 0.5).abs() < 1e-12 && (b - 0.5).abs() < 1e-12);
        let u = Segment::new(Point::new(11.0, 11.0), Point::new(12.0, 20.0));
        assert!(!s.intersects(&u));
        // touching at an end point counts
        let v = Segment::new(Point::new(10.0, 10.0), Point::new(20.0, 0.0));
        assert!(s.intersects(&v));
    }

    #[test]
    fn bad_polygons_are_refused() {
        assert_eq!(
            Polygon::new(vec![Point::ZERO, Point::new(1.0, 0.0)]),
            Err(PolygonError::TooFewVertices(2))
        );
        assert_eq!(
            Polygon::new(vec![
                Point::ZERO,
                Point::new(1.0, 0.0),
                Point::new(2.0, 0.0)
            ]),
            Err(PolygonError::Degenerate)
        );
        assert!(matches!(
            Polygon::new(vec![
                Point::ZERO,
                Point::new(f64::NAN, 0.0),
                Point::new(2.0, 1.0)
            ]),
            Err(PolygonError::NotFinite(1))
        ));
    }

    #[test]
    fn centroid_of_rect() {
        let c = Polygon::rect(Point::new(2.0, 4.0), Point::new(4.0, 2.0)).centroid();
        assert!((c.x - 4.0).abs() < 1e-12 && (c.y - 5.0).abs() < 1e-12);
    }
}
