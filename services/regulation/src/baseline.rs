//! The pure deformation controller of eq. (34), the baseline every result is compared with:
//! ṙ = −(J_y J_d)⁺ K_F e_y. In this crate c₂ (end-effector–obstacle) is still enforced on
//! top of it for safety (a₂ ≡ 1); c₁ and c₃ are not, and there is no path set, stuck
//! handling or σ_EE.

use crate::jacobian::{damped_pinv, PINV_DAMPING};
use dom_proto::features::FeatureTerm;
use nalgebra::{DMatrix, DVector};

/// ṙ_F = −(W J_y J_d)⁺ k_f W e_y, 2A, px/s (J_y: m × 2K, J_d: 2K × 2A, e_y: m; angle
/// components in rad; W = diag(`weights`), m). With W = I this is eq. (34); the weights of
/// [`feature_weights`] make the damped pseudo-inverse weigh every feature row by its success
/// tolerance. `None` when the sizes do not fit or the pseudo-inverse fails.
pub fn baseline_velocity(
    jy: &DMatrix<f64>,
    jd: &DMatrix<f64>,
    ey: &DVector<f64>,
    weights: &DVector<f64>,
    k_f: f64,
) -> Option<DVector<f64>> {
    if jy.ncols() != jd.nrows() || jy.nrows() != ey.len() || weights.len() != ey.len() {
        return None;
    }
    let jf = DMatrix::from_diagonal(weights) * jy * jd;
    let pinv = damped_pinv(&jf, PINV_DAMPING)?;
    Some(-(pinv * ey.component_mul(weights)) * k_f)
}

/// Row weights of the feature error for [`baseline_velocity`]: 1 for rows in px, and
/// tolerance_px / tolerance_deg (in rad) for angle rows, so that an error of one tolerance
/// weighs the same in every row (with 5 px and 5°: 57 px per radian).
///
/// Why: the pseudo-inverse is damped (PINV_DAMPING = 0.1, in the units of J_y J_d). An
/// angle row's singular value is about 1 / (arm length in px), 0.01 rad/px for a 100 px
/// strip, where the damping cuts the gain a hundredfold: in rad the bend is all but ignored,
/// and the fine phase of foam-block crawled for 30 s, 6–18 px and degrees short, on half
/// the seeds. An exact (undamped) solution would not depend on the weights; the damped one
/// does, and the task's tolerances are the scale it states itself.
pub fn feature_weights(
    terms: &[FeatureTerm],
    tolerance_px: f64,
    tolerance_deg: f64,
) -> DVector<f64> {
    let angle = tolerance_px / tolerance_deg.to_radians();
    let dim: usize = terms.iter().map(FeatureTerm::dim).sum();
    let mut w = DVector::from_element(dim, 1.0);
    let mut k = 0;
    for t in terms {
        if matches!(t, FeatureTerm::Angle { .. }) {
            for i in 0..t.dim() {
                w[k + i] = angle;
            }
        }
        k += t.dim();
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn baseline_drives_a_point_feature_down() {
        // y = s (one point), S = r: J_y = I, J_d = I.
        let jy = DMatrix::<f64>::identity(2, 2);
        let jd = DMatrix::<f64>::identity(2, 2);
        let ey = DVector::from_row_slice(&[10.0, -4.0]);
        let ones = DVector::from_element(2, 1.0);
        let v = baseline_velocity(&jy, &jd, &ey, &ones, 1.0).unwrap();
        // J⁺ of the identity with damping λ is I / (1 + λ²)
        let g = 1.0 / (1.0 + PINV_DAMPING * PINV_DAMPING);
        assert!((v[0] + 10.0 * g).abs() < 1e-12 && (v[1] - 4.0 * g).abs() < 1e-12);
        assert!(baseline_velocity(&jy, &DMatrix::identity(4, 2), &ey, &ones, 1.0).is_none());
        assert!(baseline_velocity(&jy, &jd, &ey, &DVector::from_element(3, 1.0), 1.0).is_none());
    }

    #[test]
    fn weighted_rows_let_an_angle_feature_through_the_damping() {
        // one angle row of a 100 px lever: dθ/dr = 0.01 rad/px, an error of 10° to close
        let jy = DMatrix::from_row_slice(1, 2, &[0.01, 0.0]);
        let jd = DMatrix::<f64>::identity(2, 2);
        let ey = DVector::from_row_slice(&[10f64.to_radians()]);
        let terms = [FeatureTerm::Angle {
            vertex: 0,
            a: 1,
            b: 2,
            target_rad: 1.0,
        }];
        let w = feature_weights(&terms, 5.0, 5.0);
        assert!((w[0] - 5.0 / 5f64.to_radians()).abs() < 1e-9);
        // the undamped answer: close the angle at k_f = 1 rad/s → 17.45 px/s of lever motion
        let exact = ey[0] / 0.01;
        let plain = baseline_velocity(&jy, &jd, &ey, &DVector::from_element(1, 1.0), 1.0).unwrap();
        let weighted = baseline_velocity(&jy, &jd, &ey, &w, 1.0).unwrap();
        // in rad, the damping eats all but 1 % of it; by tolerance, three quarters are left
        assert!(plain[0].abs() < 0.02 * exact, "{}", plain[0]);
        assert!(
            weighted[0].abs() > 0.7 * exact && weighted[0].abs() <= exact,
            "{}",
            weighted[0]
        );
        assert!(weighted[0] < 0.0, "against the error");
        // px rows keep weight 1
        let mixed = [
            FeatureTerm::Point {
                index: 0,
                target: dom_proto::Point::new(1.0, 2.0),
            },
            terms[0].clone(),
        ];
        assert_eq!(
            feature_weights(&mixed, 5.0, 5.0).as_slice()[..2],
            [1.0, 1.0]
        );
    }
}
