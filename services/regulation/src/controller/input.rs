//! The perception state as the regulator reads it: checked against the configuration, in
//! the regulator's orders, and the task's success test on it.

use super::Regulator;
use crate::error::RegulationError;
use dom_proto::features::FeatureTerm;
use dom_proto::msg::{EeClearance, PerceptionState};
use dom_proto::wire::Message;
use dom_proto::Point;
use nalgebra::{DMatrix, DVector};

/// A checked perception state, in the regulator's orders.
pub(super) struct Input {
    /// Feedback points S, px, in the configuration's id order.
    pub s: Vec<Point>,
    /// End-effector positions r, px, stacked in arm order.
    pub r: DVector<f64>,
    /// End-effector clearances, in arm order.
    pub ee: Vec<EeClearance>,
    /// Whether every feedback point was observed in this frame (not held over).
    pub fresh: bool,
    /// Feature error e_y = y − y_d (angles in radians).
    pub ey: DVector<f64>,
    /// ∂y/∂S.
    pub jy: DMatrix<f64>,
    /// ∂h/∂S (0 rows when the task has no shape bounds).
    pub jh: DMatrix<f64>,
    /// The object's observed silhouette, px (empty when unknown).
    pub contour: Vec<Point>,
}

impl Input {
    /// End-effector `a`'s position, px.
    pub fn ee_at(&self, a: usize) -> Point {
        Point::new(self.r[2 * a], self.r[2 * a + 1])
    }
}

/// S stacked as (x₁, y₁, x₂, y₂, …), px.
pub(super) fn stack(s: &[Point]) -> DVector<f64> {
    DVector::from_iterator(2 * s.len(), s.iter().flat_map(|p| [p.x, p.y]))
}

impl Regulator {
    /// Checks a perception state taken at `t_s` against the configuration: time not running
    /// backwards, the message valid, the feedback ids in order, e_y of the task's dimension,
    /// one clearance per grasping arm.
    pub(super) fn check_input(
        &self,
        t_s: f64,
        st: &PerceptionState,
    ) -> Result<Input, RegulationError> {
        if !t_s.is_finite() || self.t_last.is_some_and(|l| t_s < l) {
            return Err(RegulationError::Time {
                t_s,
                last_s: self.t_last.unwrap_or(f64::NAN),
            });
        }
        st.validate()
            .map_err(|e| RegulationError::state(e.field, e.reason))?;
        self.check_points(st)?;
        if st.y_error.len() != self.fmap.dim() {
            return Err(RegulationError::state(
                "y_error",
                format!(
                    "{} components, the task has {}",
                    st.y_error.len(),
                    self.fmap.dim()
                ),
            ));
        }
        let ee = self.grasping_clearances(st)?;
        let r = DVector::from_iterator(2 * ee.len(), ee.iter().flat_map(|e| [e.at.x, e.at.y]));
        let jh = if st.jh.rows == 0 {
            DMatrix::zeros(0, 2 * self.cfg.ids.len())
        } else {
            st.jh.to_dmatrix()
        };
        Ok(Input {
            s: st.points.iter().map(|p| p.at).collect(),
            r,
            ee,
            fresh: st.points.iter().all(|p| p.fresh),
            ey: DVector::from_column_slice(&st.y_error),
            jy: st.jy.to_dmatrix(),
            jh,
            contour: st.contour.clone(),
        })
    }

    /// The state's feedback points are the configuration's, in its order.
    fn check_points(&self, st: &PerceptionState) -> Result<(), RegulationError> {
        let k = self.cfg.ids.len();
        if st.points.len() != k {
            return Err(RegulationError::state(
                "points",
                format!("{} points, expected {k}", st.points.len()),
            ));
        }
        for (i, (p, id)) in st.points.iter().zip(&self.cfg.ids).enumerate() {
            if p.id != *id {
                return Err(RegulationError::state(
                    format!("points[{i}].id"),
                    format!("`{}` where `{id}` was expected", p.id),
                ));
            }
        }
        Ok(())
    }

    /// One end-effector clearance per grasping arm, in arm order.
    fn grasping_clearances(
        &self,
        st: &PerceptionState,
    ) -> Result<Vec<EeClearance>, RegulationError> {
        let mut ee = Vec::with_capacity(self.cfg.arms.len());
        for arm in &self.cfg.arms {
            let mut it = st.ee.iter().filter(|e| e.arm == *arm);
            let Some(first) = it.next() else {
                return Err(RegulationError::state(
                    "ee",
                    format!("no clearance for grasping arm {}", arm.as_str()),
                ));
            };
            if it.next().is_some() {
                return Err(RegulationError::state(
                    "ee",
                    format!("arm {} listed twice", arm.as_str()),
                ));
            }
            ee.push(first.clone());
        }
        Ok(ee)
    }

    /// ‖e_y‖ with angle components in degrees (1 px per degree).
    pub(super) fn feature_error(&self, ey: &DVector<f64>) -> f64 {
        let mut acc = 0.0;
        let mut k = 0;
        for t in self.fmap.terms() {
            for _ in 0..t.dim() {
                let e = if matches!(t, FeatureTerm::Angle { .. }) {
                    ey[k].to_degrees()
                } else {
                    ey[k]
                };
                acc += e * e;
                k += 1;
            }
        }
        acc.sqrt()
    }

    /// Every point / centroid term within tolerance_px (Euclidean), every distance term within
    /// tolerance_px, every angle term within tolerance_deg, every h within its bounds, and
    /// every feedback point fresh (tracked in this frame, not held from an earlier one).
    pub(super) fn succeeded(&self, ey: &DVector<f64>, st: &PerceptionState) -> bool {
        let tol_px = self.cfg.run.tolerance_px;
        let tol_rad = self.cfg.run.tolerance_deg.to_radians();
        let mut k = 0;
        for t in self.fmap.terms() {
            let ok = match t {
                FeatureTerm::Point { .. } | FeatureTerm::Centroid { .. } => {
                    ey[k].hypot(ey[k + 1]) <= tol_px
                }
                FeatureTerm::Distance { .. } => ey[k].abs() <= tol_px,
                FeatureTerm::Angle { .. } => ey[k].abs() <= tol_rad,
            };
            if !ok {
                return false;
            }
            k += t.dim();
        }
        // a held estimate is where a point was, not where it is: success waits for the
        // tracker to see every point again
        st.points.iter().all(|p| p.fresh)
            && st
                .h
                .iter()
                .zip(st.h_lo.iter().zip(&st.h_hi))
                .all(|(&h, (&lo, &hi))| h >= lo && h <= hi)
    }
}
