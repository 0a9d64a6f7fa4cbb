//! The optimisation (12) of Appendix A, solved by a trust-region Sℓ1QP method.
//!
//! Variables: the coordinates of the incomplete points (complete points are fixed at their
//! targets). Problem:
//!
//! ```text
//! min  J(S) = (1 − λ) D(S₀, S) − λ d(S, E)
//! s.t. F(S) = y_d                                  (equality)
//!      d(s_i, E) ≥ δ for every incomplete point    (c₁, δ = do_obstacle_px or override)
//!      h̲ ≤ H(S) ≤ h̄                                (c₃)
//! ```
//!
//! with D the mean over incomplete points of ‖s_i − s_ref,i‖ and d the mean of their
//! obstacle clearances. In the optimisation the norm in D is replaced by the smooth surrogate
//! √(‖s_i − s_ref,i‖² + ε²) − ε (ε = [`crate::TargetParams::norm_eps_px`]), which is
//! differentiable at s_ref,i; the reported objective uses the exact norm. The clearance is
//! used as a *signed* distance (negative depth inside an obstacle), so a start inside an
//! obstacle still has a gradient that leads out; its gradient is the unit vector from the
//! closest obstacle point to s_i (away from the obstacle).
//!
//! Method (Fletcher's Sℓ1QP): at each iterate a QP with the linearised constraints, elastic
//! slacks penalised by μ (so the QP is always feasible) and a box trust region ‖p‖∞ ≤ Δ is
//! solved with clarabel. Its Hessian is the Lagrangian Hessian by central differences of
//! the analytic Lagrangian gradient, symmetrised and made positive definite by clamping its
//! eigenvalues to [[`HESS_MIN_EIG`], [`HESS_MAX_EIG`]]. Steps are accepted on the ℓ1 merit
//! φ = J + μ (‖F − y_d‖₁ + Σ max(0, −c)) by the usual actual/predicted reduction ratio,
//! with a second-order correction against the Maratos effect; μ is raised (steering) while
//! it is too small for the linearised constraints to be met.

use crate::error::TargetError;
use crate::features::{FeatureMap, ShapeMap};
use crate::qp::{self, Qp, QpFailure};
use dom_proto::{Point, Scene};
use nalgebra::{DMatrix, DVector, SymmetricEigen};
use serde::{Deserialize, Serialize};

/// Initial trust-region radius, px (∞-norm of the step on the point coordinates).
pub const TR_INIT_PX: f64 = 20.0;
/// Largest trust-region radius, px.
pub const TR_MAX_PX: f64 = 200.0;
/// Smallest trust-region radius, px: below it no further progress is possible and the
/// solver stops.
pub const TR_MIN_PX: f64 = 1e-9;
/// Accept a step when actual / predicted merit reduction is at least this.
pub const ETA_ACCEPT: f64 = 0.1;
/// Enlarge the trust region when the ratio exceeds this and the step reached the boundary.
pub const ETA_EXPAND: f64 = 0.75;
/// Factor applied to the step length when a step is rejected.
pub const TR_SHRINK: f64 = 0.25;
/// Initial ℓ1 penalty μ on constraint violation (objective units per constraint unit).
pub const MU_INIT: f64 = 1e3;
/// Largest penalty reached by steering.
pub const MU_MAX: f64 = 1e9;
/// Factor by which steering raises μ.
pub const MU_GROWTH: f64 = 10.0;
/// Steering keeps a larger μ only if it cuts the linearised violation below this fraction.
pub const MU_STEER_GAIN: f64 = 0.9;
/// Step, px, for the central differences of the Lagrangian gradient (Hessian model).
pub const HESS_FD_STEP_PX: f64 = 1e-4;
/// Smallest eigenvalue of the Hessian model (keeps the QP strictly convex), 1/px.
pub const HESS_MIN_EIG: f64 = 1e-3;
/// Largest eigenvalue of the Hessian model, 1/px (caps curvature spikes from kinks of the
/// clearance function).
pub const HESS_MAX_EIG: f64 = 1e3;
/// An accepted step shorter than this (px, ∞-norm) at a feasible point ends the solve.
pub const STEP_TOL_PX: f64 = 1e-7;
/// A predicted merit reduction below this (relative to 1 + |φ|) means stationarity.
pub const PRED_TOL: f64 = 1e-12;

/// How a solve of (12) ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum SolveStatus {
    /// A feasible stationary point was found: the residual and the constraint violation are
    /// within the tolerance and no step improves the merit.
    Converged,
    /// The iteration limit was reached; the last iterate is returned.
    MaxIterations,
    /// The solver stopped at a point that violates the constraints beyond the tolerance and
    /// cannot reduce the violation (locally infeasible problem, or a fixed part of the task,
    /// such as complete points, violates them).
    Infeasible,
    /// A QP subproblem failed in clarabel.
    SolverFailed { qp: QpFailure },
}

/// The data of one solve of (12).
pub struct Problem<'a> {
    pub scene: &'a Scene,
    pub features: &'a FeatureMap,
    pub shape: &'a ShapeMap,
    /// S_d,ref (complete points at their targets).
    pub s_ref: &'a [Point],
    /// Target of each complete point, `None` for incomplete (free) points.
    pub fixed: &'a [Option<Point>],
    /// c₁ threshold δ, px.
    pub clearance_px: f64,
    /// λ ∈ [0, 1].
    pub lambda: f64,
    /// ε of the smooth norm surrogate, px (> 0).
    pub norm_eps_px: f64,
}

/// Settings of the SQP iteration.
#[derive(Clone, Copy, Debug)]
pub struct SolveSettings {
    pub max_iterations: usize,
    /// Feasibility tolerance (rad, px or ratio, per constraint).
    pub tolerance: f64,
}

/// The outcome of one solve.
#[derive(Clone, Debug)]
pub struct SolveReport {
    /// The full configuration S (complete points at their targets).
    pub s: Vec<Point>,
    pub status: SolveStatus,
    pub iterations: usize,
}

/// Objective, constraints and their derivatives at one iterate.
struct Eval {
    f: f64,
    g: DVector<f64>,
    ce: DVector<f64>,
    je: DMatrix<f64>,
    ci: DVector<f64>,
    ji: DMatrix<f64>,
}

impl Eval {
    fn violation(&self) -> f64 {
        self.ce.iter().map(|v| v.abs()).sum::<f64>()
            + self.ci.iter().map(|v| (-v).max(0.0)).sum::<f64>()
    }
    fn max_violation(&self) -> f64 {
        self.ce
            .iter()
            .map(|v| v.abs())
            .chain(self.ci.iter().map(|v| (-v).max(0.0)))
            .fold(0.0, f64::max)
    }
    fn merit(&self, mu: f64) -> f64 {
        self.f + mu * self.violation()
    }
}

/// A QP step and the multiplier estimates (λ for the equalities, ν for the inequalities).
type Step = (DVector<f64>, DVector<f64>, DVector<f64>);

/// Index bookkeeping: which coordinates are free and which constraint rows involve them.
struct Layout {
    free: Vec<usize>,
    /// Rows of y that depend on at least one free point.
    eq_rows: Vec<usize>,
    /// Shape terms that depend on at least one free point.
    shape_rows: Vec<usize>,
}

impl<'a> Problem<'a> {
    fn layout(&self) -> Layout {
        let free: Vec<usize> = (0..self.fixed.len())
            .filter(|&i| self.fixed[i].is_none())
            .collect();
        let touches = |pts: &[usize]| pts.iter().any(|i| self.fixed[*i].is_none());
        let eq_rows = self
            .features
            .row_points()
            .iter()
            .enumerate()
            .filter(|(_, pts)| touches(pts))
            .map(|(r, _)| r)
            .collect();
        let shape_rows = self
            .shape
            .terms()
            .iter()
            .enumerate()
            .filter(|(_, t)| touches(&t.points()))
            .map(|(k, _)| k)
            .collect();
        Layout {
            free,
            eq_rows,
            shape_rows,
        }
    }

    fn assemble(&self, lay: &Layout, x: &DVector<f64>) -> Vec<Point> {
        let mut s: Vec<Point> = self
            .fixed
            .iter()
            .zip(self.s_ref)
            .map(|(f, r)| f.unwrap_or(*r))
            .collect();
        for (k, &i) in lay.free.iter().enumerate() {
            s[i] = Point::new(x[2 * k], x[2 * k + 1]);
        }
        s
    }

    fn evaluate(&self, lay: &Layout, x: &DVector<f64>) -> Result<Eval, TargetError> {
        if x.iter().any(|v| !v.is_finite()) {
            return Err(TargetError::NonFinite {
                what: "SQP iterate".to_string(),
            });
        }
        let s = self.assemble(lay, x);
        let nf = lay.free.len();
        let n = 2 * nf;
        let w = 1.0 / nf as f64;
        let eps = self.norm_eps_px;
        let mut f = 0.0;
        let mut g = DVector::zeros(n);
        let mut ci = DVector::zeros(nf + 2 * lay.shape_rows.len());
        let mut ji = DMatrix::zeros(ci.len(), n);
        for (k, &i) in lay.free.iter().enumerate() {
            let r = s[i] - self.s_ref[i];
            let smooth = (r.norm_sq() + eps * eps).sqrt();
            let (clr, cg) = self.scene.signed_clearance(s[i]);
            f += w * ((1.0 - self.lambda) * (smooth - eps) - self.lambda * clr);
            let gi = r * ((1.0 - self.lambda) * w / smooth) - cg * (self.lambda * w);
            g[2 * k] = gi.x;
            g[2 * k + 1] = gi.y;
            ci[k] = clr - self.clearance_px;
            ji[(k, 2 * k)] = cg.x;
            ji[(k, 2 * k + 1)] = cg.y;
        }
        let free_cols = |full: &DMatrix<f64>, row: usize| -> Vec<f64> {
            lay.free
                .iter()
                .flat_map(|&i| [full[(row, 2 * i)], full[(row, 2 * i + 1)]])
                .collect()
        };
        let err = self.features.error(&s)?;
        let jf = self.features.jacobian(&s)?;
        let mut ce = DVector::zeros(lay.eq_rows.len());
        let mut je = DMatrix::zeros(lay.eq_rows.len(), n);
        for (k, &r) in lay.eq_rows.iter().enumerate() {
            ce[k] = err[r];
            for (c, v) in free_cols(&jf, r).into_iter().enumerate() {
                je[(k, c)] = v;
            }
        }
        if !lay.shape_rows.is_empty() {
            let h = self.shape.eval(&s)?;
            let jh = self.shape.jacobian(&s)?;
            let (lo, hi) = (self.shape.lower(), self.shape.upper());
            for (k, &t) in lay.shape_rows.iter().enumerate() {
                let (rl, ru) = (nf + 2 * k, nf + 2 * k + 1);
                ci[rl] = h[t] - lo[t];
                ci[ru] = hi[t] - h[t];
                for (c, v) in free_cols(&jh, t).into_iter().enumerate() {
                    ji[(rl, c)] = v;
                    ji[(ru, c)] = -v;
                }
            }
        }
        Ok(Eval {
            f,
            g,
            ce,
            je,
            ci,
            ji,
        })
    }

    /// Lagrangian gradient ∇f − J_eᵀλ − J_iᵀν.
    fn lagrangian_grad(e: &Eval, lam: &DVector<f64>, nu: &DVector<f64>) -> DVector<f64> {
        &e.g - e.je.transpose() * lam - e.ji.transpose() * nu
    }

    fn hessian(
        &self,
        lay: &Layout,
        x: &DVector<f64>,
        lam: &DVector<f64>,
        nu: &DVector<f64>,
    ) -> DMatrix<f64> {
        let n = x.len();
        let mut h = DMatrix::zeros(n, n);
        for c in 0..n {
            let mut xp = x.clone();
            let mut xm = x.clone();
            xp[c] += HESS_FD_STEP_PX;
            xm[c] -= HESS_FD_STEP_PX;
            match (self.evaluate(lay, &xp), self.evaluate(lay, &xm)) {
                (Ok(ep), Ok(em)) => {
                    let d = (Self::lagrangian_grad(&ep, lam, nu)
                        - Self::lagrangian_grad(&em, lam, nu))
                        / (2.0 * HESS_FD_STEP_PX);
                    h.set_column(c, &d);
                }
                _ => return DMatrix::identity(n, n),
            }
        }
        let sym = (&h + h.transpose()) * 0.5;
        if sym.iter().any(|v| !v.is_finite()) {
            return DMatrix::identity(n, n);
        }
        let eig = SymmetricEigen::new(sym);
        let vals = eig.eigenvalues.map(|v| v.clamp(HESS_MIN_EIG, HESS_MAX_EIG));
        &eig.eigenvectors * DMatrix::from_diagonal(&vals) * eig.eigenvectors.transpose()
    }

    /// Linearised ℓ1 violation of the step `p`.
    fn lin_violation(e: &Eval, p: &DVector<f64>) -> f64 {
        let le = &e.ce + &e.je * p;
        let li = &e.ci + &e.ji * p;
        le.iter().map(|v| v.abs()).sum::<f64>() + li.iter().map(|v| (-v).max(0.0)).sum::<f64>()
    }

    /// The elastic QP: variables [p (n), t⁺ (m_e), t⁻ (m_e), r (m_i)].
    fn qp_step(e: &Eval, b: &DMatrix<f64>, mu: f64, delta: f64) -> Result<Step, QpFailure> {
        let n = e.g.len();
        let (me, mi) = (e.ce.len(), e.ci.len());
        let nv = n + 2 * me + mi;
        let mut p = DMatrix::zeros(nv, nv);
        p.view_mut((0, 0), (n, n)).copy_from(b);
        let mut q = DVector::from_element(nv, mu);
        q.rows_mut(0, n).copy_from(&e.g);
        // J_e p − t⁺ + t⁻ = −c_e
        let mut a_eq = DMatrix::zeros(me, nv);
        a_eq.view_mut((0, 0), (me, n)).copy_from(&e.je);
        for k in 0..me {
            a_eq[(k, n + k)] = -1.0;
            a_eq[(k, n + me + k)] = 1.0;
        }
        let b_eq = -&e.ce;
        // −J_i p − r ≤ c_i ; −slacks ≤ 0 ; ±p ≤ Δ
        let rows = mi + (2 * me + mi) + 2 * n;
        let mut a_in = DMatrix::zeros(rows, nv);
        let mut b_in = DVector::zeros(rows);
        a_in.view_mut((0, 0), (mi, n)).copy_from(&(-&e.ji));
        for k in 0..mi {
            a_in[(k, n + 2 * me + k)] = -1.0;
            b_in[k] = e.ci[k];
        }
        for k in 0..(2 * me + mi) {
            a_in[(mi + k, n + k)] = -1.0;
        }
        let base = mi + 2 * me + mi;
        for k in 0..n {
            a_in[(base + 2 * k, k)] = 1.0;
            b_in[base + 2 * k] = delta;
            a_in[(base + 2 * k + 1, k)] = -1.0;
            b_in[base + 2 * k + 1] = delta;
        }
        let sol = qp::solve(&Qp {
            p,
            q,
            a_eq,
            b_eq,
            a_in,
            b_in,
        })?;
        let step = sol.x.rows(0, n).into_owned();
        // NLP multipliers for L = f − λᵀc_e − νᵀc_i: λ = −z_eq, ν = z_in (constraint rows).
        let lam = -sol.z_eq;
        let nu = sol.z_in.rows(0, mi).into_owned();
        Ok((step, lam, nu))
    }

    /// Minimum-norm correction −J_eᵀ(J_e J_eᵀ)⁻¹ c_e(x + p) of the equality rows.
    fn second_order_correction(e: &Eval, trial: &Eval) -> Option<DVector<f64>> {
        if e.ce.is_empty() {
            return None;
        }
        let jjt = &e.je * e.je.transpose();
        let y = jjt.cholesky()?.solve(&trial.ce);
        Some(-(e.je.transpose() * y))
    }

    /// Runs the SQP from the configuration `start` (only its free points are read).
    ///
    /// Fails with [`TargetError::Degenerate`] when a feature or shape term cannot be
    /// evaluated at the start; a degenerate trial point later on only rejects that step.
    pub fn solve_from(
        &self,
        start: &[Point],
        settings: &SolveSettings,
    ) -> Result<SolveReport, TargetError> {
        if start.len() != self.fixed.len() || self.s_ref.len() != self.fixed.len() {
            return Err(TargetError::WrongLength {
                expected: self.fixed.len(),
                got: start.len().min(self.s_ref.len()),
            });
        }
        let lay = self.layout();
        if lay.free.is_empty() {
            return Ok(SolveReport {
                s: self.assemble(&lay, &DVector::zeros(0)),
                status: SolveStatus::Converged,
                iterations: 0,
            });
        }
        let mut x = DVector::zeros(2 * lay.free.len());
        for (k, &i) in lay.free.iter().enumerate() {
            x[2 * k] = start[i].x;
            x[2 * k + 1] = start[i].y;
        }
        let mut ev = self.evaluate(&lay, &x)?;
        let mut lam = DVector::zeros(ev.ce.len());
        let mut nu = DVector::zeros(ev.ci.len());
        let mut delta = TR_INIT_PX;
        let mut mu = MU_INIT;
        let mut status = SolveStatus::MaxIterations;
        let mut iterations = 0;
        let feasible = |e: &Eval| e.max_violation() <= settings.tolerance;
        for it in 0..settings.max_iterations {
            iterations = it + 1;
            let b = self.hessian(&lay, &x, &lam, &nu);
            let (mut p, mut lam_qp, mut nu_qp) = match Self::qp_step(&ev, &b, mu, delta) {
                Ok(r) => r,
                Err(f) => {
                    status = SolveStatus::SolverFailed { qp: f };
                    break;
                }
            };
            // Steering: raise μ while that makes the linearised constraints better met.
            let mut lin = Self::lin_violation(&ev, &p);
            while lin > settings.tolerance && mu < MU_MAX {
                let mu2 = mu * MU_GROWTH;
                match Self::qp_step(&ev, &b, mu2, delta) {
                    Ok((p2, l2, n2)) => {
                        let lin2 = Self::lin_violation(&ev, &p2);
                        if lin2 < MU_STEER_GAIN * lin {
                            mu = mu2;
                            (p, lam_qp, nu_qp, lin) = (p2, l2, n2, lin2);
                        } else {
                            break;
                        }
                    }
                    Err(_) => break,
                }
            }
            let phi = ev.merit(mu);
            let pred = -(ev.g.dot(&p) + 0.5 * p.dot(&(&b * &p))) + mu * (ev.violation() - lin);
            let pnorm = p.amax();
            if pred <= PRED_TOL * (1.0 + phi.abs()) || pnorm < STEP_TOL_PX {
                status = if feasible(&ev) {
                    SolveStatus::Converged
                } else {
                    SolveStatus::Infeasible
                };
                break;
            }
            let xt = &x + &p;
            let mut accepted: Option<(DVector<f64>, Eval)> = None;
            // A trial point where a term is degenerate counts as a rejected step.
            if let Ok(et) = self.evaluate(&lay, &xt) {
                if (phi - et.merit(mu)) / pred >= ETA_ACCEPT {
                    accepted = Some((xt, et));
                } else if let Some(corr) = Self::second_order_correction(&ev, &et) {
                    let xs = &xt + corr;
                    if (&xs - &x).amax() <= 2.0 * delta {
                        if let Ok(es) = self.evaluate(&lay, &xs) {
                            if (phi - es.merit(mu)) / pred >= ETA_ACCEPT {
                                accepted = Some((xs, es));
                            }
                        }
                    }
                }
            }
            match accepted {
                Some((xn, en)) => {
                    let ratio = (phi - en.merit(mu)) / pred;
                    let step = (&xn - &x).amax();
                    x = xn;
                    ev = en;
                    lam = lam_qp;
                    nu = nu_qp;
                    if ratio > ETA_EXPAND && pnorm >= 0.8 * delta {
                        delta = (2.0 * delta).min(TR_MAX_PX);
                    }
                    if step < STEP_TOL_PX && feasible(&ev) {
                        status = SolveStatus::Converged;
                        break;
                    }
                }
                None => {
                    delta = TR_SHRINK * pnorm;
                    if delta < TR_MIN_PX {
                        status = if feasible(&ev) {
                            SolveStatus::Converged
                        } else {
                            SolveStatus::Infeasible
                        };
                        break;
                    }
                }
            }
        }
        Ok(SolveReport {
            s: self.assemble(&lay, &x),
            status,
            iterations,
        })
    }
}
