//! Polyline paths with the arc-length parameter of the paper.
//!
//! A path σ : [0, 1] → ℝ² is stored as its vertices and the cumulative arc length at each
//! vertex; τ is the fraction of the total length (path-length parameterisation, §III-B), so
//! `point_at(0)` is the start, `point_at(1)` the end, and equal steps of τ are equal distances.

use crate::geom::{Point, Segment};
use serde::{Deserialize, Serialize};

/// Why a path could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PathError {
    #[error("a path needs at least one point")]
    Empty,
    #[error("path point {0} is not finite")]
    NotFinite(usize),
    #[error("path point {0} is beyond ±{max} px", max = crate::geom::MAX_COORD_PX)]
    OutOfRange(usize),
    #[error("paths do not join: the first ends {gap} px away from where the second starts")]
    Disconnected { gap: f64 },
}

/// Largest gap (px) accepted between the end of one path and the start of the next in
/// [`Path::concat`]. Paths built by dom join exactly; this absorbs float round-off only.
pub const JOIN_TOLERANCE_PX: f64 = 1e-6;

/// A polyline path parameterised by normalised arc length τ ∈ [0, 1].
///
/// Serialised as the list of its vertices `[[x, y], …]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Vec<Point>", into = "Vec<Point>")]
pub struct Path {
    points: Vec<Point>,
    /// cumulative arc length at each vertex, `cum[0] = 0`
    cum: Vec<f64>,
}

impl TryFrom<Vec<Point>> for Path {
    type Error = PathError;
    fn try_from(v: Vec<Point>) -> Result<Self, Self::Error> {
        Path::new(v)
    }
}

impl From<Path> for Vec<Point> {
    fn from(p: Path) -> Self {
        p.points
    }
}

impl Path {
    /// A path through `points`. Consecutive duplicate points are merged so that τ is
    /// well defined. Fails on an empty list, a non-finite point or one beyond
    /// ±[`crate::geom::MAX_COORD_PX`] (so that lengths and τ stay finite).
    pub fn new(points: Vec<Point>) -> Result<Path, PathError> {
        if points.is_empty() {
            return Err(PathError::Empty);
        }
        if let Some(i) = points.iter().position(|p| !p.is_finite()) {
            return Err(PathError::NotFinite(i));
        }
        if let Some(i) = points.iter().position(|p| !p.in_range()) {
            return Err(PathError::OutOfRange(i));
        }
        let mut pts: Vec<Point> = Vec::with_capacity(points.len());
        for p in points {
            if pts.last() != Some(&p) {
                pts.push(p);
            }
        }
        let mut cum = Vec::with_capacity(pts.len());
        let mut acc = 0.0;
        cum.push(0.0);
        for w in pts.windows(2) {
            acc += w[0].dist(w[1]);
            cum.push(acc);
        }
        Ok(Path { points: pts, cum })
    }
    /// The straight-line path l(a, b).
    pub fn straight(a: Point, b: Point) -> Result<Path, PathError> {
        Path::new(vec![a, b])
    }
    pub fn points(&self) -> &[Point] {
        &self.points
    }
    pub fn start(&self) -> Point {
        self.points[0]
    }
    pub fn end(&self) -> Point {
        *self.points.last().expect("a path has at least one point")
    }
    /// Total arc length in pixels.
    pub fn length(&self) -> f64 {
        *self.cum.last().expect("a path has at least one point")
    }
    /// The edges of the polyline.
    pub fn segments(&self) -> impl Iterator<Item = Segment> + '_ {
        self.points.windows(2).map(|w| Segment::new(w[0], w[1]))
    }
    /// τ of vertex `i`.
    pub fn tau_of_vertex(&self, i: usize) -> f64 {
        let l = self.length();
        if l <= 0.0 {
            0.0
        } else {
            self.cum[i] / l
        }
    }
    /// Arc length (px) from the start at parameter τ (clamped to [0, 1]).
    pub fn length_at(&self, tau: f64) -> f64 {
        tau.clamp(0.0, 1.0) * self.length()
    }
    /// σ(τ), with τ clamped to [0, 1].
    pub fn point_at(&self, tau: f64) -> Point {
        let (i, t) = self.locate(self.length_at(tau));
        if t == 0.0 {
            self.points[i]
        } else {
            self.points[i].lerp(self.points[i + 1], t)
        }
    }
    /// The unit tangent at τ (direction of travel); `None` for a one-point path.
    pub fn tangent_at(&self, tau: f64) -> Option<Point> {
        if self.points.len() < 2 {
            return None;
        }
        let (i, _) = self.locate(self.length_at(tau));
        let i = i.min(self.points.len() - 2);
        (self.points[i + 1] - self.points[i]).normalized()
    }
    /// (segment index, fraction along it) of the point at arc length `s`.
    fn locate(&self, s: f64) -> (usize, f64) {
        let n = self.points.len();
        if n == 1 || s <= 0.0 {
            return (0, 0.0);
        }
        if s >= self.length() {
            return (n - 2, 1.0);
        }
        // first vertex whose cumulative length exceeds s
        let j = self.cum.partition_point(|&c| c <= s);
        let i = j - 1;
        let seg = self.cum[j] - self.cum[i];
        (
            i,
            if seg > 0.0 {
                (s - self.cum[i]) / seg
            } else {
                0.0
            },
        )
    }
    /// The parameter τ of the point of the path closest to `p` (the first one on ties).
    pub fn project(&self, p: Point) -> f64 {
        self.project_full(p).0
    }
    /// `(τ, closest point, distance)` of the projection of `p` onto the path.
    pub fn project_full(&self, p: Point) -> (f64, Point, f64) {
        self.project_window(p, 0.0, 1.0)
    }
    /// Projection restricted to the part of the path with τ in `[tau_lo, tau_hi]`; used by
    /// trackers that must not jump to a far part of a path that folds back near itself.
    pub fn project_window(&self, p: Point, tau_lo: f64, tau_hi: f64) -> (f64, Point, f64) {
        let l = self.length();
        if self.points.len() == 1 || l <= 0.0 {
            return (0.0, self.points[0], self.points[0].dist(p));
        }
        let (s_lo, s_hi) = (self.length_at(tau_lo), self.length_at(tau_hi.max(tau_lo)));
        let mut best = (f64::INFINITY, 0.0, self.points[0]);
        for (i, seg) in self.segments().enumerate() {
            let (c0, c1) = (self.cum[i], self.cum[i + 1]);
            if c1 < s_lo || c0 > s_hi {
                continue;
            }
            let len = c1 - c0;
            let t_lo = if len > 0.0 {
                ((s_lo - c0) / len).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let t_hi = if len > 0.0 {
                ((s_hi - c0) / len).clamp(0.0, 1.0)
            } else {
                1.0
            };
            let t = seg.closest_param(p).clamp(t_lo, t_hi);
            let q = seg.a.lerp(seg.b, t);
            let d = q.dist_sq(p);
            if d < best.0 {
                best = (d, c0 + t * len, q);
            }
        }
        (best.1 / l, best.2, best.0.sqrt())
    }
    /// Concatenation σ₁ * σ₂ of eq. (13): `self` then `other`, which must start where `self`
    /// ends (within [`JOIN_TOLERANCE_PX`]). With arc-length parameterisation the ratio r of
    /// eq. (13) is `len(σ₁) / len(σ₁ * σ₂)` by construction.
    pub fn concat(&self, other: &Path) -> Result<Path, PathError> {
        let gap = self.end().dist(other.start());
        if gap > JOIN_TOLERANCE_PX {
            return Err(PathError::Disconnected { gap });
        }
        let mut pts = self.points.clone();
        pts.extend_from_slice(&other.points[1..]);
        Path::new(pts)
    }
    /// The translated path σ(τ) + v of eq. (17).
    pub fn translated(&self, v: Point) -> Path {
        Path {
            points: self.points.iter().map(|&p| p + v).collect(),
            cum: self.cum.clone(),
        }
    }
    /// The same path travelled backwards.
    pub fn reversed(&self) -> Path {
        let mut pts = self.points.clone();
        pts.reverse();
        Path::new(pts).expect("reversing a valid path gives a valid path")
    }
    /// The part of the path between τ₀ and τ₁ (τ₀ ≤ τ₁, both clamped to [0, 1]).
    pub fn sub_path(&self, tau0: f64, tau1: f64) -> Path {
        let (t0, t1) = (
            tau0.clamp(0.0, 1.0),
            tau1.clamp(0.0, 1.0).max(tau0.clamp(0.0, 1.0)),
        );
        let (s0, s1) = (self.length_at(t0), self.length_at(t1));
        let mut pts = vec![self.point_at(t0)];
        for (i, &c) in self.cum.iter().enumerate() {
            if c > s0 && c < s1 {
                pts.push(self.points[i]);
            }
        }
        pts.push(self.point_at(t1));
        Path::new(pts).expect("a sub-path of a valid path is valid")
    }
    /// The path resampled at (at most) `step` px spacing along its length, keeping its
    /// vertices so that corners are preserved. `step` must be positive.
    pub fn densified(&self, step: f64) -> Path {
        assert!(step > 0.0, "densify step must be positive");
        let mut pts = vec![self.points[0]];
        for seg in self.segments() {
            let n = (seg.length() / step).ceil().max(1.0) as usize;
            for k in 1..=n {
                pts.push(seg.a.lerp(seg.b, k as f64 / n as f64));
            }
        }
        Path::new(pts).expect("densifying a valid path gives a valid path")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn l_path() -> Path {
        Path::new(vec![
            Point::new(0.0, 0.0),
            Point::new(10.0, 0.0),
            Point::new(10.0, 10.0),
        ])
        .unwrap()
    }

    #[test]
    fn point_at_uses_arc_length() {
        let p = l_path();
        assert_eq!(p.length(), 20.0);
        assert_eq!(p.point_at(0.0), Point::new(0.0, 0.0));
        assert_eq!(p.point_at(0.25), Point::new(5.0, 0.0));
        assert_eq!(p.point_at(0.5), Point::new(10.0, 0.0));
        assert_eq!(p.point_at(0.75), Point::new(10.0, 5.0));
        assert_eq!(p.point_at(1.0), Point::new(10.0, 10.0));
        assert_eq!(p.point_at(7.0), Point::new(10.0, 10.0));
    }

    #[test]
    fn project_inverts_point_at() {
        let p = l_path();
        for k in 0..=20 {
            let tau = k as f64 / 20.0;
            assert!(
                (p.project(p.point_at(tau)) - tau).abs() < 1e-12,
                "tau {tau}"
            );
        }
        assert!((p.project(Point::new(13.0, 5.0)) - 0.75).abs() < 1e-12);
        // restricted window
        let (t, _, _) = p.project_window(Point::new(0.0, 0.0), 0.5, 1.0);
        assert!((t - 0.5).abs() < 1e-12);
    }

    #[test]
    fn concat_is_eq13() {
        let a = Path::straight(Point::new(0.0, 0.0), Point::new(10.0, 0.0)).unwrap();
        let b = Path::straight(Point::new(10.0, 0.0), Point::new(10.0, 30.0)).unwrap();
        let c = a.concat(&b).unwrap();
        // r = 10/40: for τ ≤ r, σ1(τ/r)
        let r = 0.25;
        assert_eq!(c.point_at(0.1), a.point_at(0.1 / r));
        assert_eq!(c.point_at(0.7), b.point_at((0.7 - r) / (1.0 - r)));
        let far = Path::straight(Point::new(11.0, 0.0), Point::new(12.0, 0.0)).unwrap();
        assert!(matches!(
            a.concat(&far),
            Err(PathError::Disconnected { .. })
        ));
    }

    #[test]
    fn translation_is_eq17() {
        let p = l_path();
        let v = Point::new(3.0, -2.0);
        let t = p.translated(v);
        for k in 0..=10 {
            let tau = k as f64 / 10.0;
            assert_eq!(t.point_at(tau), p.point_at(tau) + v);
        }
    }

    #[test]
    fn sub_path_and_densify() {
        let p = l_path();
        let s = p.sub_path(0.25, 0.75);
        assert_eq!(s.start(), Point::new(5.0, 0.0));
        assert_eq!(s.end(), Point::new(10.0, 5.0));
        assert!((s.length() - 10.0).abs() < 1e-12);
        let d = p.densified(1.0);
        assert_eq!(d.points().len(), 21);
        assert!((d.length() - 20.0).abs() < 1e-9);
    }

    #[test]
    fn degenerate_paths() {
        assert_eq!(Path::new(vec![]), Err(PathError::Empty));
        let one = Path::new(vec![Point::new(1.0, 2.0), Point::new(1.0, 2.0)]).unwrap();
        assert_eq!(one.points().len(), 1);
        assert_eq!(one.length(), 0.0);
        assert_eq!(one.point_at(0.5), Point::new(1.0, 2.0));
        assert_eq!(one.project(Point::new(9.0, 9.0)), 0.0);
        assert!(matches!(
            Path::new(vec![Point::new(f64::INFINITY, 0.0)]),
            Err(PathError::NotFinite(0))
        ));
    }

    #[test]
    fn serde_round_trip() {
        let p = l_path();
        let s = serde_json::to_string(&p).unwrap();
        assert_eq!(s, "[[0.0,0.0],[10.0,0.0],[10.0,10.0]]");
        let q: Path = serde_json::from_str(&s).unwrap();
        assert_eq!(p, q);
    }
}
