//! The deformation Jacobian J_d (Ṡ = J_d ṙ, 2K × 2A): initialised from exploratory
//! end-effector motions by least squares, refined online by Broyden's method, inverted with a
//! damped pseudo-inverse.

use crate::error::RegulationError;
use nalgebra::{DMatrix, DVector};

/// Damping λ of the pseudo-inverse J⁺ = (JᵀJ + λ²I)⁻¹Jᵀ, in the units of J_d (px/px).
/// Small against the entries of a sane J_d (order 1), large enough to keep J⁺ bounded near a
/// singular J_d.
///
/// 0.1 bounds the gain of J⁺ at 5 (reached at a singular value of 0.1) while leaving directions
/// with singular values near 1 (a point carried by its grasp) nearly undamped: an estimate
/// that is briefly wrong must not turn into a command at full speed in a random direction.
pub const PINV_DAMPING: f64 = 0.1;

/// A Broyden update is made only once the end-effectors moved at least this much since the
/// last update, px (‖Δr‖, accumulated over frames): with the camera's tracking noise of a few
/// tenths of a pixel, single-frame steps of about a pixel would make J_d a random walk.
pub const BROYDEN_MIN_STEP_PX: f64 = 3.0;

/// Weight of the prior J₀ in the exploration fit, px²: the fit is
/// J = (Σ ΔS Δrᵀ + μ J₀)(Σ Δr Δrᵀ + μ I)⁻¹ (ridge regression towards J₀), i.e. the prior
/// counts like an excursion of √μ px along every end-effector axis. A held sheet is soft under
/// compression, so small exploratory pushes move its points much less than the same pulls;
/// the prior keeps that slack from making J_d nearly singular.
pub const EXPLORE_PRIOR_WEIGHT_PX2: f64 = 50.0;

/// Leakage towards the prior per Broyden update (σ-modification of adaptive control):
/// J ← J + ρ(J₀ − J) after each update, so the estimate cannot drift without bound when
/// the motion excites only some directions.
pub const BROYDEN_LEAKAGE: f64 = 0.02;

/// Exponent of the inverse-distance weights of [`rigid_carry_prior`].
pub const PRIOR_DISTANCE_EXPONENT: i32 = 2;

/// Smallest grasp distance used in [`rigid_carry_prior`], px (a point at a grasp).
pub const PRIOR_MIN_DISTANCE_PX: f64 = 1.0;

/// The prior J₀ (2K × 2A) of a held object: every feedback point moves with a weighted mean of
/// the end-effectors, the weight of arm a at point i being d(i, a)^-2 normalised over the arms,
/// with d(i, a) the rest-shape distance from the point to arm a's nearest grasp, px. One arm:
/// every point translates with it (J₀ = [I; I; …]); two arms: a point near one grasp follows
/// that arm. `grasp_distances[i][a]` is d(i, a). Returns `None` when a row is empty or a
/// distance is not finite.
pub fn rigid_carry_prior(grasp_distances: &[Vec<f64>]) -> Option<DMatrix<f64>> {
    let k = grasp_distances.len();
    let a = grasp_distances.first()?.len();
    if a == 0 {
        return None;
    }
    let mut j = DMatrix::zeros(2 * k, 2 * a);
    for (i, row) in grasp_distances.iter().enumerate() {
        if row.len() != a || row.iter().any(|d| !d.is_finite() || *d < 0.0) {
            return None;
        }
        let w: Vec<f64> = row
            .iter()
            .map(|d| d.max(PRIOR_MIN_DISTANCE_PX).powi(-PRIOR_DISTANCE_EXPONENT))
            .collect();
        let total: f64 = w.iter().sum();
        for (b, wb) in w.iter().enumerate() {
            j[(2 * i, 2 * b)] = wb / total;
            j[(2 * i + 1, 2 * b + 1)] = wb / total;
        }
    }
    Some(j)
}

/// Exploration succeeds only when the smallest eigenvalue of Σ Δr Δrᵀ reaches this, px²:
/// every direction of ṙ must have been excited by about a pixel.
pub const EXPLORE_MIN_EXCITATION_PX2: f64 = 1.0;

/// Control steps spent on each exploratory move (one half of an out-and-back excursion).
pub const EXPLORE_STEPS_PER_MOVE: usize = 3;

/// J⁺ = (JᵀJ + λ²I)⁻¹Jᵀ, the damped (Levenberg–Marquardt) pseudo-inverse, cols × rows.
///
/// With λ = 0 and a full-column-rank J it is the Moore–Penrose pseudo-inverse. Returns `None`
/// only when the regularised normal matrix cannot be inverted (λ = 0 and J rank-deficient, or
/// non-finite entries).
pub fn damped_pinv(j: &DMatrix<f64>, damping: f64) -> Option<DMatrix<f64>> {
    let n = j.ncols();
    let normal = j.transpose() * j + DMatrix::identity(n, n) * (damping * damping);
    let inv = normal.try_inverse()?;
    let out = inv * j.transpose();
    out.iter().all(|v| v.is_finite()).then_some(out)
}

/// The online estimate of J_d.
#[derive(Clone, Debug, PartialEq)]
pub struct JacobianEstimate {
    j: DMatrix<f64>,
    rate: f64,
    updates: u64,
    prior: Option<DMatrix<f64>>,
}

impl JacobianEstimate {
    /// From a known matrix (2K × 2A) and the Broyden rate in (0, 1].
    pub fn new(j: DMatrix<f64>, rate: f64) -> JacobianEstimate {
        JacobianEstimate {
            j,
            rate,
            updates: 0,
            prior: None,
        }
    }

    /// With a prior J₀ (same size as J_d) that every Broyden update leaks towards
    /// ([`BROYDEN_LEAKAGE`]). A prior of the wrong size is ignored.
    pub fn with_prior(mut self, prior: Option<DMatrix<f64>>) -> JacobianEstimate {
        self.prior = prior.filter(|p| p.shape() == self.j.shape());
        self
    }

    /// Least-squares fit J = (Σ ΔS Δrᵀ)(Σ Δr Δrᵀ)⁻¹ over exploration samples (ΔS: 2K, Δr: 2A);
    /// with a `prior` J₀ (2K × 2A) the ridge fit J = (Σ ΔS Δrᵀ + μ J₀)(Σ Δr Δrᵀ + μ I)⁻¹,
    /// μ = [`EXPLORE_PRIOR_WEIGHT_PX2`], and J₀ is kept for the Broyden leakage.
    ///
    /// Fails with [`RegulationError::Exploration`] when there are no samples, the sizes differ,
    /// or some direction of Δr was not excited (smallest eigenvalue of Σ Δr Δrᵀ below
    /// [`EXPLORE_MIN_EXCITATION_PX2`]).
    pub fn from_samples(
        samples: &[(DVector<f64>, DVector<f64>)],
        rows: usize,
        cols: usize,
        rate: f64,
        prior: Option<&DMatrix<f64>>,
    ) -> Result<JacobianEstimate, RegulationError> {
        let prior = prior.filter(|p| p.shape() == (rows, cols));
        if samples.is_empty() {
            return Err(RegulationError::Exploration("no samples".into()));
        }
        let mut gram = DMatrix::<f64>::zeros(cols, cols);
        let mut cross = DMatrix::<f64>::zeros(rows, cols);
        for (dr, ds) in samples {
            if dr.len() != cols || ds.len() != rows {
                return Err(RegulationError::Exploration(
                    "sample sizes differ from J_d".into(),
                ));
            }
            gram += dr * dr.transpose();
            cross += ds * dr.transpose();
        }
        let min_eig = gram
            .clone()
            .symmetric_eigen()
            .eigenvalues
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        if min_eig.is_nan() || min_eig < EXPLORE_MIN_EXCITATION_PX2 {
            return Err(RegulationError::Exploration(format!(
                "end-effector motion too small in some direction (λ_min(ΣΔrΔrᵀ) = {min_eig:.3} px²)"
            )));
        }
        if let Some(p) = prior {
            gram += DMatrix::<f64>::identity(cols, cols) * EXPLORE_PRIOR_WEIGHT_PX2;
            cross += p * EXPLORE_PRIOR_WEIGHT_PX2;
        }
        let inv = gram
            .try_inverse()
            .ok_or_else(|| RegulationError::Exploration("singular excitation".into()))?;
        let j = cross * inv;
        if j.iter().any(|v| !v.is_finite()) {
            return Err(RegulationError::Exploration("non-finite estimate".into()));
        }
        Ok(JacobianEstimate::new(j, rate).with_prior(prior.cloned()))
    }

    /// The current J_d, 2K × 2A.
    pub fn matrix(&self) -> &DMatrix<f64> {
        &self.j
    }

    /// Number of Broyden updates applied so far.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// Broyden's rank-one update J ← J + rate·(ΔS − JΔr)Δrᵀ / (ΔrᵀΔr).
    ///
    /// Skipped (returns false) when ‖Δr‖ < [`BROYDEN_MIN_STEP_PX`], when the sizes do not fit
    /// or when the update would make J non-finite.
    pub fn broyden_update(&mut self, dr: &DVector<f64>, ds: &DVector<f64>) -> bool {
        if dr.len() != self.j.ncols() || ds.len() != self.j.nrows() {
            return false;
        }
        let n2 = dr.norm_squared();
        if n2.is_nan() || n2.sqrt() < BROYDEN_MIN_STEP_PX {
            return false;
        }
        let resid = ds - &self.j * dr;
        let upd = resid * dr.transpose() * (self.rate / n2);
        if upd.iter().any(|v| !v.is_finite()) {
            return false;
        }
        self.j += upd;
        if let Some(p) = &self.prior {
            self.j += (p - &self.j) * BROYDEN_LEAKAGE;
        }
        self.updates += 1;
        true
    }

    /// Rows `2i`, `2i + 1` of J_d: J_d,i of feedback point `i` (eq. 30), 2 × 2A.
    pub fn point_rows(&self, i: usize) -> Option<DMatrix<f64>> {
        (2 * i + 2 <= self.j.nrows()).then(|| self.j.rows(2 * i, 2).into_owned())
    }
}

/// The schedule of exploratory end-effector moves: for every arm and axis an out-and-back
/// excursion of ±explore_px in both directions (+, −, −, +), each move lasting
/// [`EXPLORE_STEPS_PER_MOVE`] control steps, one arm and one axis at a time.
#[derive(Clone, Debug, PartialEq)]
pub struct Exploration {
    n_arms: usize,
    step: usize,
    speed: f64,
    samples: Vec<(DVector<f64>, DVector<f64>)>,
}

/// Signs of the four moves of one axis' excursion: out, back, out the other way, back.
const EXPLORE_SIGNS: [f64; 4] = [1.0, -1.0, -1.0, 1.0];

impl Exploration {
    /// A schedule for `n_arms` arms moving `explore_px` per move at control period `dt` s,
    /// never faster than `max_speed` px/s.
    pub fn new(n_arms: usize, explore_px: f64, dt: f64, max_speed: f64) -> Exploration {
        let speed = (explore_px / (EXPLORE_STEPS_PER_MOVE as f64 * dt)).min(max_speed);
        Exploration {
            n_arms,
            step: 0,
            speed,
            samples: Vec::new(),
        }
    }

    /// Total number of commanded exploration steps.
    pub fn total_steps(&self) -> usize {
        self.n_arms * 2 * EXPLORE_SIGNS.len() * EXPLORE_STEPS_PER_MOVE
    }

    /// Records one measured (Δr, ΔS) sample.
    pub fn record(&mut self, dr: DVector<f64>, ds: DVector<f64>) {
        self.samples.push((dr, ds));
    }

    /// The samples recorded so far.
    pub fn samples(&self) -> &[(DVector<f64>, DVector<f64>)] {
        &self.samples
    }

    /// The next commanded ṙ (2A, px/s), or `None` when the schedule is over.
    pub fn next_velocity(&mut self) -> Option<DVector<f64>> {
        if self.step >= self.total_steps() {
            return None;
        }
        let per_axis = EXPLORE_SIGNS.len() * EXPLORE_STEPS_PER_MOVE;
        let coord = self.step / per_axis; // = 2·arm + axis
        let mv = (self.step % per_axis) / EXPLORE_STEPS_PER_MOVE;
        let mut v = DVector::zeros(2 * self.n_arms);
        v[coord] = EXPLORE_SIGNS[mv] * self.speed;
        self.step += 1;
        Some(v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pinv_of_full_rank_is_left_inverse() {
        let j = DMatrix::from_row_slice(4, 2, &[1.0, 0.0, 0.0, 2.0, 1.0, 1.0, 0.5, -1.0]);
        let p = damped_pinv(&j, 0.0).unwrap();
        let id = &p * &j;
        assert!((id - DMatrix::<f64>::identity(2, 2)).norm() < 1e-12);
        // damping shrinks each singular direction by σ² / (σ² + λ²)
        let pd = damped_pinv(&j, PINV_DAMPING).unwrap();
        let sigma_min = j.clone().svd(false, false).singular_values.min();
        let bound = 2.0 * PINV_DAMPING.powi(2) / (sigma_min.powi(2) + PINV_DAMPING.powi(2));
        assert!((pd * &j - DMatrix::<f64>::identity(2, 2)).norm() < bound);
    }

    #[test]
    fn pinv_of_zero_is_zero_with_damping() {
        let j = DMatrix::<f64>::zeros(4, 2);
        assert_eq!(damped_pinv(&j, PINV_DAMPING).unwrap().norm(), 0.0);
        assert!(damped_pinv(&j, 0.0).is_none());
    }

    #[test]
    fn exploration_returns_to_start_and_excites_all_axes() {
        let mut e = Exploration::new(2, 4.0, 0.04, 60.0);
        let mut pos = DVector::<f64>::zeros(4);
        let mut max_abs = [0.0f64; 4];
        while let Some(v) = e.next_velocity() {
            pos += v * 0.04;
            for k in 0..4 {
                max_abs[k] = max_abs[k].max(pos[k].abs());
            }
        }
        assert!(pos.norm() < 1e-9, "exploration must return: {pos}");
        for m in max_abs {
            assert!((m - 4.0).abs() < 1e-9);
        }
    }

    #[test]
    fn least_squares_and_broyden_recover_a() {
        let a = DMatrix::from_row_slice(4, 2, &[1.0, 0.2, -0.1, 0.9, 0.6, 0.0, 0.3, 0.7]);
        let samples: Vec<_> = [[1.0, 0.0], [0.0, 1.0], [-1.0, 0.5]]
            .iter()
            .map(|d| {
                let dr = DVector::from_row_slice(d);
                (dr.clone(), &a * dr)
            })
            .collect();
        let est = JacobianEstimate::from_samples(&samples, 4, 2, 0.5, None).unwrap();
        assert!((est.matrix() - &a).norm() < 1e-9);
        let only_x = vec![samples[0].clone()];
        assert!(matches!(
            JacobianEstimate::from_samples(&only_x, 4, 2, 0.5, None),
            Err(RegulationError::Exploration(_))
        ));
        let mut b = JacobianEstimate::new(DMatrix::identity(4, 2), 1.0);
        for k in 0..200 {
            let ang = k as f64 * 0.7;
            let dr = DVector::from_row_slice(&[ang.cos(), ang.sin()]) * (2.0 * BROYDEN_MIN_STEP_PX);
            assert!(b.broyden_update(&dr, &(&a * &dr)));
        }
        assert!((b.matrix() - &a).norm() < 1e-6);
        assert!(!b.broyden_update(&DVector::zeros(2), &DVector::zeros(4)));
    }

    #[test]
    fn rigid_carry_prior_follows_the_nearest_grasp() {
        // one arm: every point translates with it
        let one = rigid_carry_prior(&[vec![40.0], vec![130.0]]).unwrap();
        assert_eq!(
            one,
            DMatrix::from_row_slice(4, 2, &[1., 0., 0., 1., 1., 0., 0., 1.])
        );
        // two arms: s1 40 px from the left grasp and 130 px from the right one
        let two = rigid_carry_prior(&[vec![40.0, 130.0], vec![130.0, 40.0]]).unwrap();
        let w = 40f64.powi(-2) / (40f64.powi(-2) + 130f64.powi(-2));
        assert!((two[(0, 0)] - w).abs() < 1e-12 && (two[(1, 1)] - w).abs() < 1e-12);
        assert!((two[(0, 2)] - (1.0 - w)).abs() < 1e-12 && two[(0, 1)] == 0.0);
        assert!((two[(2, 2)] - w).abs() < 1e-12);
        assert!(rigid_carry_prior(&[vec![1.0, f64::NAN]]).is_none());
        assert!(rigid_carry_prior(&[vec![1.0], vec![1.0, 2.0]]).is_none());
    }

    #[test]
    fn the_prior_regularises_a_slack_exploration() {
        // a slack object: pushes move the point by a tenth of the end-effector motion
        let prior = DMatrix::<f64>::identity(2, 2);
        let samples: Vec<_> = [[4.0, 0.0], [-4.0, 0.0], [0.0, 4.0], [0.0, -4.0]]
            .iter()
            .map(|d| {
                let dr = DVector::from_row_slice(d);
                (dr.clone(), &dr * 0.1)
            })
            .collect();
        let bare = JacobianEstimate::from_samples(&samples, 2, 2, 0.3, None).unwrap();
        let ridge = JacobianEstimate::from_samples(&samples, 2, 2, 0.3, Some(&prior)).unwrap();
        assert!((bare.matrix()[(0, 0)] - 0.1).abs() < 1e-12);
        // Σ Δr Δrᵀ = 32 I: J = (3.2 + 50)/(32 + 50)
        let expect = (3.2 + EXPLORE_PRIOR_WEIGHT_PX2) / (32.0 + EXPLORE_PRIOR_WEIGHT_PX2);
        assert!((ridge.matrix()[(0, 0)] - expect).abs() < 1e-12);
        // Broyden updates leak towards the prior
        let mut b = JacobianEstimate::new(DMatrix::zeros(2, 2), 0.5).with_prior(Some(prior));
        let dr = DVector::from_row_slice(&[BROYDEN_MIN_STEP_PX, 0.0]);
        assert!(b.broyden_update(&dr, &DVector::zeros(2)));
        assert!((b.matrix()[(1, 1)] - BROYDEN_LEAKAGE).abs() < 1e-12);
    }
}
