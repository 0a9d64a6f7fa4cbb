//! Registration of the complete points and the reference configuration S_d,ref
//! (Algorithm 5 lines 2–7).

use crate::error::TargetError;
use dom_proto::Point;
use nalgebra::Matrix2;

/// Below this total squared spread, px², of the centred complete points the rotation is
/// undetermined and the identity is returned (e.g. all complete points coincide).
pub const MIN_SPREAD_PX2: f64 = 1e-12;

/// The proper 2-D rotation angle θ (rad, counter-clockwise in the (x, y) coordinates, i.e.
/// clockwise on screen since image y points down) that best maps `src` onto `dst` in the
/// least-squares sense after removing both centroids (Kabsch / Umeyama in 2-D without scale).
///
/// In 2-D the optimum has the closed form θ = atan2(Σ p_i × q_i, Σ p_i · q_i) over centred
/// pairs (p_i, q_i); it is always a proper rotation (det R = +1), never a reflection. With
/// fewer than two points, or when the points do not spread, the identity (θ = 0) is returned,
/// as the paper prescribes for a single complete point.
///
/// Fails with [`TargetError::WrongLength`] when the slices differ in length and
/// [`TargetError::NonFinite`] for NaN / infinite input.
pub fn extract_rotation(src: &[Point], dst: &[Point]) -> Result<f64, TargetError> {
    if src.len() != dst.len() {
        return Err(TargetError::WrongLength {
            expected: src.len(),
            got: dst.len(),
        });
    }
    if src.iter().chain(dst).any(|p| !p.is_finite()) {
        return Err(TargetError::NonFinite {
            what: "registration point".to_string(),
        });
    }
    if src.len() < 2 {
        return Ok(0.0);
    }
    let n = src.len() as f64;
    let cs = src.iter().fold(Point::ZERO, |a, p| a + *p) / n;
    let cd = dst.iter().fold(Point::ZERO, |a, p| a + *p) / n;
    let (mut sin, mut cos, mut spread_s, mut spread_d) = (0.0, 0.0, 0.0, 0.0);
    for (s, d) in src.iter().zip(dst) {
        let (p, q) = (*s - cs, *d - cd);
        sin += p.cross(q);
        cos += p.dot(q);
        spread_s += p.norm_sq();
        spread_d += q.norm_sq();
    }
    if spread_s < MIN_SPREAD_PX2 || spread_d < MIN_SPREAD_PX2 {
        return Ok(0.0);
    }
    Ok(sin.atan2(cos))
}

/// The rotation matrix R of angle `theta` rad (det R = +1).
pub fn rotation_matrix(theta: f64) -> Matrix2<f64> {
    let (s, c) = theta.sin_cos();
    Matrix2::new(c, -s, s, c)
}

/// The reference configuration S_d,ref of Algorithm 5: complete points at their targets,
/// incomplete points at s_ref,i = R (s_0,i − s_0,p) + s_d,p, with R from
/// [`extract_rotation`] between S₀|c and S_d|c. Returns (S_d,ref, θ).
///
/// The paper writes s_ref,i = R s_0,i + v with v = s_d,p − s_0,p. Read literally, R rotates
/// about the image origin (the top-left corner), which would carry points far from the
/// object for any non-zero rotation; the registration removes centroids, so the sensible
/// reading is a rigid motion of S₀ that rotates about the pivot and then translates it by v,
/// which is what is computed here (it agrees with the paper exactly when R = I).
///
/// `targets[i]` is `Some(s_d,i)` for complete points. Fails with
/// [`TargetError::WrongLength`] for mismatched slices, [`TargetError::NonFinite`] for NaN
/// input and [`TargetError::PivotNotComplete`] when `pivot` has no target (its id is
/// reported as its index).
pub fn reference_configuration(
    s0: &[Point],
    targets: &[Option<Point>],
    pivot: usize,
) -> Result<(Vec<Point>, f64), TargetError> {
    if s0.len() != targets.len() {
        return Err(TargetError::WrongLength {
            expected: s0.len(),
            got: targets.len(),
        });
    }
    let sdp =
        targets
            .get(pivot)
            .copied()
            .flatten()
            .ok_or_else(|| TargetError::PivotNotComplete {
                id: format!("#{pivot}"),
            })?;
    let (src, dst): (Vec<Point>, Vec<Point>) = s0
        .iter()
        .zip(targets)
        .filter_map(|(s, t)| t.map(|t| (*s, t)))
        .unzip();
    let theta = extract_rotation(&src, &dst)?;
    let s0p = s0[pivot];
    let out = s0
        .iter()
        .zip(targets)
        .map(|(s, t)| t.unwrap_or_else(|| (*s - s0p).rotated(theta) + sdp))
        .collect();
    Ok((out, theta))
}

#[cfg(test)]
mod tests {
    use super::*;
    use dom_proto::Rng;

    fn p(x: f64, y: f64) -> Point {
        Point::new(x, y)
    }

    #[test]
    fn recovers_a_known_rotation() {
        let mut rng = Rng::new(5);
        for _ in 0..20 {
            let theta = rng.range(-3.0, 3.0);
            let t = p(rng.range(-100.0, 100.0), rng.range(-100.0, 100.0));
            let src: Vec<Point> = (0..5)
                .map(|_| p(rng.range(0.0, 300.0), rng.range(0.0, 300.0)))
                .collect();
            let dst: Vec<Point> = src.iter().map(|s| s.rotated(theta) + t).collect();
            let got = extract_rotation(&src, &dst).unwrap();
            assert!((got - theta).abs() < 1e-9, "{got} vs {theta}");
        }
    }

    #[test]
    fn noisy_rotation_is_close_and_reflections_are_not_returned() {
        let src = [p(0.0, 0.0), p(100.0, 0.0), p(0.0, 50.0)];
        // A mirror image (y flipped): the best proper rotation, not a reflection.
        let dst: Vec<Point> = src.iter().map(|s| p(s.x, -s.y)).collect();
        let th = extract_rotation(&src, &dst).unwrap();
        let r = rotation_matrix(th);
        assert!((r.determinant() - 1.0).abs() < 1e-12);
        let noisy = [p(0.3, -0.2), p(100.1, 0.2), p(-0.1, 50.2)];
        assert!(extract_rotation(&src, &noisy).unwrap().abs() < 0.01);
    }

    #[test]
    fn one_point_gives_identity() {
        assert_eq!(
            extract_rotation(&[p(1.0, 2.0)], &[p(50.0, 7.0)]).unwrap(),
            0.0
        );
        let s0 = [p(10.0, 10.0), p(20.0, 10.0), p(10.0, 30.0)];
        let targets = [Some(p(110.0, 60.0)), None, None];
        let (r, th) = reference_configuration(&s0, &targets, 0).unwrap();
        assert_eq!(th, 0.0);
        assert_eq!(r, vec![p(110.0, 60.0), p(120.0, 60.0), p(110.0, 80.0)]);
    }

    #[test]
    fn reference_rotates_about_the_pivot() {
        // Two complete points rotated by 90° about s1 and moved: the incomplete point follows.
        let s0 = [p(100.0, 100.0), p(200.0, 100.0), p(100.0, 150.0)];
        let theta = std::f64::consts::FRAC_PI_2;
        let v = p(300.0, 50.0);
        let moved = |s: Point| (s - s0[0]).rotated(theta) + s0[0] + v;
        let targets = [Some(moved(s0[0])), Some(moved(s0[1])), None];
        let (r, th) = reference_configuration(&s0, &targets, 0).unwrap();
        assert!((th - theta).abs() < 1e-12);
        assert!(r[2].dist(moved(s0[2])) < 1e-9);
    }

    #[test]
    fn bad_input_is_typed() {
        assert!(matches!(
            extract_rotation(
                &[p(f64::NAN, 0.0), p(1.0, 1.0)],
                &[p(0.0, 0.0), p(1.0, 1.0)]
            ),
            Err(TargetError::NonFinite { .. })
        ));
        assert!(matches!(
            reference_configuration(&[p(0.0, 0.0)], &[None], 0),
            Err(TargetError::PivotNotComplete { .. })
        ));
    }
}
