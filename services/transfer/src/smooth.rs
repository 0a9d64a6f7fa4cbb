//! Quadratic B-spline smoothing and densification of paths for tracking (§VI-A: "Raw sampled
//! paths are smoothed and densified in quadratic B-spline format for tracking").
//!
//! The spline is the uniform quadratic B-spline of the control polygon (the raw path's
//! vertices) with clamped ends, so it starts at the first vertex and ends at the last one
//! (s_0,i and s_d,i) with the end tangents of the control polygon. Segment k is the quadratic
//! Bézier (M_k, P_{k+1}, M_{k+1}) with M the midpoints of the control edges, except that the
//! first starts at P_0 and the last ends at P_n.

use crate::collide::path_is_free;
use crate::TransferError;
use dom_proto::{Path, Point, Scene};

/// When the spline of the raw vertices collides, the control polygon is subdivided to this
/// spacing (px) and smoothed again (the spline then hugs the raw path more closely).
pub const FALLBACK_CONTROL_SPACING_PX: [f64; 2] = [12.0, 5.0];

/// The clamped uniform quadratic B-spline of `control`, sampled so that successive points are at
/// most `spacing` px apart. A control polygon of one or two points gives the (densified)
/// straight path. Fails when `spacing` is not positive and finite or a point is not finite.
pub fn quadratic_bspline(control: &[Point], spacing: f64) -> Result<Path, TransferError> {
    if !(spacing > 0.0 && spacing.is_finite()) {
        return Err(TransferError::InvalidParam {
            name: "densify_px",
            value: spacing,
            expected: "a positive number of px",
        });
    }
    let n = control.len();
    if n <= 2 {
        return Ok(Path::new(control.to_vec())?.densified(spacing));
    }
    let mut out = vec![control[0]];
    for k in 0..n - 2 {
        let p0 = if k == 0 {
            control[0]
        } else {
            control[k].lerp(control[k + 1], 0.5)
        };
        let p1 = control[k + 1];
        let p2 = if k == n - 3 {
            control[n - 1]
        } else {
            control[k + 1].lerp(control[k + 2], 0.5)
        };
        // the Bézier speed is at most 2·max(|p1 − p0|, |p2 − p1|): this many steps keep every
        // chord within `spacing`
        let bound = 2.0 * p0.dist(p1).max(p1.dist(p2));
        let m = (bound / spacing).ceil().max(1.0) as usize;
        for s in 1..=m {
            let t = s as f64 / m as f64;
            let u = 1.0 - t;
            out.push(p0 * (u * u) + p1 * (2.0 * u * t) + p2 * (t * t));
        }
    }
    Ok(Path::new(out)?)
}

/// The path handed to tracking: the quadratic B-spline of `raw` densified to `spacing` px,
/// **accepted only if it is collision-free**; otherwise the spline of the control polygon
/// subdivided to each of [`FALLBACK_CONTROL_SPACING_PX`] in turn; if all collide, the raw path
/// densified to `spacing` (which is exactly as free as `raw`). Returns the path and whether a
/// spline was accepted. The result starts and ends where `raw` does.
pub fn smooth_for_tracking(
    scene: &Scene,
    raw: &Path,
    spacing: f64,
) -> Result<(Path, bool), TransferError> {
    let s = quadratic_bspline(raw.points(), spacing)?;
    if path_is_free(scene, &s) {
        return Ok((s, true));
    }
    for &ctrl in &FALLBACK_CONTROL_SPACING_PX {
        let c = raw.densified(ctrl);
        let s = quadratic_bspline(c.points(), spacing)?;
        if path_is_free(scene, &s) {
            return Ok((s, true));
        }
    }
    Ok((raw.densified(spacing), false))
}

/// Largest turning angle (radians) between successive segments of a path (0 for a straight
/// or one-segment path).
pub fn max_turning_angle(path: &Path) -> f64 {
    let pts = path.points();
    let mut best = 0.0f64;
    for w in pts.windows(3) {
        let (Some(u), Some(v)) = ((w[1] - w[0]).normalized(), (w[2] - w[1]).normalized()) else {
            continue;
        };
        best = best.max(u.cross(v).atan2(u.dot(v)).abs());
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use dom_proto::{Obstacle, Polygon};

    fn l_path() -> Path {
        Path::new(vec![
            Point::new(100.0, 100.0),
            Point::new(300.0, 100.0),
            Point::new(300.0, 300.0),
            Point::new(500.0, 300.0),
        ])
        .unwrap()
    }

    #[test]
    fn bspline_keeps_ends_and_reduces_turning() {
        let raw = l_path();
        let s = quadratic_bspline(raw.points(), 2.0).unwrap();
        assert_eq!(s.start(), raw.start());
        assert_eq!(s.end(), raw.end());
        let raw_turn = max_turning_angle(&raw);
        let sm_turn = max_turning_angle(&s);
        assert!((raw_turn - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
        assert!(sm_turn < 0.1 * raw_turn, "{sm_turn} vs {raw_turn}");
        // densified: no gap longer than ~ the spacing
        assert!(s.segments().all(|g| g.length() <= 2.0 + 1e-9));
    }

    #[test]
    fn colliding_spline_is_refused() {
        // an obstacle tucked into the inner corner of the first bend: the spline of the raw
        // vertices would cut through it
        let scene = Scene::new(
            640.0,
            480.0,
            vec![Obstacle {
                name: "corner".into(),
                polygon: Polygon::rect(Point::new(240.0, 105.0), Point::new(55.0, 50.0)),
            }],
        );
        let raw = l_path();
        assert!(path_is_free(&scene, &raw));
        let direct = quadratic_bspline(raw.points(), 2.0).unwrap();
        assert!(!path_is_free(&scene, &direct));
        let (s, smoothed) = smooth_for_tracking(&scene, &raw, 2.0).unwrap();
        assert!(path_is_free(&scene, &s));
        assert_eq!(s.start(), raw.start());
        assert_eq!(s.end(), raw.end());
        let _ = smoothed;
        assert!(quadratic_bspline(raw.points(), 0.0).is_err());
    }
}
