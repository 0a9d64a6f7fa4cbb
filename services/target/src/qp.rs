//! A small dense front end to clarabel for the QP subproblems of the SQP solver.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// Interior-point iteration limit of one QP solve.
pub const QP_MAX_ITER: u32 = 200;

/// Why a QP subproblem was not solved: clarabel's [`SolverStatus`] mapped into our own enum.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum QpFailure {
    /// The QP was set up with inconsistent data (clarabel refused it).
    Setup,
    /// Clarabel certified primal infeasibility.
    PrimalInfeasible,
    /// Clarabel certified dual infeasibility (unbounded QP).
    DualInfeasible,
    /// Clarabel hit its iteration limit.
    MaxIterations,
    /// Clarabel hit its time limit.
    MaxTime,
    /// Clarabel stopped on a numerical error.
    NumericalError,
    /// Clarabel stopped for lack of progress.
    InsufficientProgress,
    /// Any other non-solved outcome.
    Other,
}

impl QpFailure {
    fn from_status(s: SolverStatus) -> Option<QpFailure> {
        match s {
            SolverStatus::Solved | SolverStatus::AlmostSolved => None,
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                Some(QpFailure::PrimalInfeasible)
            }
            SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible => {
                Some(QpFailure::DualInfeasible)
            }
            SolverStatus::MaxIterations => Some(QpFailure::MaxIterations),
            SolverStatus::MaxTime => Some(QpFailure::MaxTime),
            SolverStatus::NumericalError => Some(QpFailure::NumericalError),
            SolverStatus::InsufficientProgress => Some(QpFailure::InsufficientProgress),
            _ => Some(QpFailure::Other),
        }
    }
}

/// min ½ xᵀPx + qᵀx  s.t.  A_eq x = b_eq,  A_in x ≤ b_in. `p` must be symmetric (only its
/// upper triangle is read).
pub(crate) struct Qp {
    pub p: DMatrix<f64>,
    pub q: DVector<f64>,
    pub a_eq: DMatrix<f64>,
    pub b_eq: DVector<f64>,
    pub a_in: DMatrix<f64>,
    pub b_in: DVector<f64>,
}

/// Primal solution and the clarabel duals (z_eq free, z_in ≥ 0), with the KKT condition
/// P x + q + A_eqᵀ z_eq + A_inᵀ z_in = 0.
pub(crate) struct QpSolution {
    pub x: DVector<f64>,
    pub z_eq: DVector<f64>,
    pub z_in: DVector<f64>,
}

fn csc(m: &DMatrix<f64>, upper_only: bool) -> CscMatrix<f64> {
    let (nr, nc) = m.shape();
    let mut colptr = Vec::with_capacity(nc + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    colptr.push(0);
    for c in 0..nc {
        let last = if upper_only { (c + 1).min(nr) } else { nr };
        for r in 0..last {
            let v = m[(r, c)];
            if v != 0.0 {
                rowval.push(r);
                nzval.push(v);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(nr, nc, colptr, rowval, nzval)
}

pub(crate) fn solve(qp: &Qp) -> Result<QpSolution, QpFailure> {
    let n = qp.q.len();
    let (me, mi) = (qp.b_eq.len(), qp.b_in.len());
    let mut a = DMatrix::zeros(me + mi, n);
    a.rows_mut(0, me).copy_from(&qp.a_eq);
    a.rows_mut(me, mi).copy_from(&qp.a_in);
    let b: Vec<f64> = qp.b_eq.iter().chain(qp.b_in.iter()).copied().collect();
    let mut cones = Vec::new();
    if me > 0 {
        cones.push(SupportedConeT::ZeroConeT(me));
    }
    if mi > 0 {
        cones.push(SupportedConeT::NonnegativeConeT(mi));
    }
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(QP_MAX_ITER)
        .build()
        .map_err(|_| QpFailure::Setup)?;
    let q: Vec<f64> = qp.q.iter().copied().collect();
    let mut solver =
        DefaultSolver::new(&csc(&qp.p, true), &q, &csc(&a, false), &b, &cones, settings)
            .map_err(|_| QpFailure::Setup)?;
    solver.solve();
    if let Some(f) = QpFailure::from_status(solver.solution.status) {
        return Err(f);
    }
    let x = DVector::from_column_slice(&solver.solution.x);
    let z = &solver.solution.z;
    if x.iter().chain(z.iter()).any(|v| !v.is_finite()) {
        return Err(QpFailure::NumericalError);
    }
    Ok(QpSolution {
        x,
        z_eq: DVector::from_column_slice(&z[..me]),
        z_in: DVector::from_column_slice(&z[me..]),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_small_constrained_qp() {
        // min ½(x² + y²) − x − y  s.t. x + y = 1, x ≤ 0.2  →  x = 0.2, y = 0.8.
        let qp = Qp {
            p: DMatrix::identity(2, 2),
            q: DVector::from_vec(vec![-1.0, -1.0]),
            a_eq: DMatrix::from_row_slice(1, 2, &[1.0, 1.0]),
            b_eq: DVector::from_vec(vec![1.0]),
            a_in: DMatrix::from_row_slice(1, 2, &[1.0, 0.0]),
            b_in: DVector::from_vec(vec![0.2]),
        };
        let s = solve(&qp).unwrap();
        assert!((s.x[0] - 0.2).abs() < 1e-6 && (s.x[1] - 0.8).abs() < 1e-6);
        // KKT: P x + q + A_eqᵀ z_eq + A_inᵀ z_in = 0.
        let r =
            &qp.p * &s.x + &qp.q + qp.a_eq.transpose() * &s.z_eq + qp.a_in.transpose() * &s.z_in;
        assert!(r.norm() < 1e-6);
        assert!(s.z_in[0] > 0.0);
    }

    #[test]
    fn infeasible_qp_is_reported() {
        let qp = Qp {
            p: DMatrix::identity(1, 1),
            q: DVector::zeros(1),
            a_eq: DMatrix::zeros(0, 1),
            b_eq: DVector::zeros(0),
            a_in: DMatrix::from_row_slice(2, 1, &[1.0, -1.0]),
            b_in: DVector::from_vec(vec![-1.0, -1.0]),
        };
        assert_eq!(solve(&qp).err(), Some(QpFailure::PrimalInfeasible));
    }
}
