//! The pure deformation controller of eq. (34), the baseline every result is compared with:
//! ṙ = −(J_y J_d)⁺ K_F e_y. In this crate c₂ (end-effector–obstacle) is still enforced on
//! top of it for safety (a₂ ≡ 1); c₁ and c₃ are not, and there is no path set, stuck
//! handling or σ_EE.

use crate::jacobian::{damped_pinv, PINV_DAMPING};
use nalgebra::{DMatrix, DVector};

/// ṙ_F = −(J_y J_d)⁺ k_f e_y, 2A, px/s (J_y: m × 2K, J_d: 2K × 2A, e_y: m; angle components in
/// rad). `None` when the sizes do not fit or the pseudo-inverse fails.
pub fn baseline_velocity(
    jy: &DMatrix<f64>,
    jd: &DMatrix<f64>,
    ey: &DVector<f64>,
    k_f: f64,
) -> Option<DVector<f64>> {
    if jy.ncols() != jd.nrows() || jy.nrows() != ey.len() {
        return None;
    }
    let jf = jy * jd;
    let pinv = damped_pinv(&jf, PINV_DAMPING)?;
    Some(-(pinv * ey) * k_f)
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
        let v = baseline_velocity(&jy, &jd, &ey, 1.0).unwrap();
        // J⁺ of the identity with damping λ is I / (1 + λ²)
        let g = 1.0 / (1.0 + PINV_DAMPING * PINV_DAMPING);
        assert!((v[0] + 10.0 * g).abs() < 1e-12 && (v[1] - 4.0 * g).abs() < 1e-12);
        assert!(baseline_velocity(&jy, &DMatrix::identity(4, 2), &ey, 1.0).is_none());
    }
}
