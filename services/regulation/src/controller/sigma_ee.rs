//! σ_EE episodes (§V-C): when path-set tracking is stuck, a local end-effector path per arm
//! takes the object on, and path-set tracking resumes from where the pivot then is.

use super::input::Input;
use super::{
    Regulator, EE_AHEAD_PX, EE_BEYOND_RISK_PX, EE_SHIFT_MAX_FACTOR, EE_TARGET_CLEARANCE_MARGIN_PX,
    EE_TARGET_SCAN_PX, PIVOT_ON_PATH_PX,
};
use crate::ee_path::{
    plan_ee_path_carrying, same_side, Carried, EePathTracker, EE_STALL_PX, EE_STALL_S,
};
use crate::error::RegulationError;
use crate::jacobian::{damped_pinv, PINV_DAMPING};
use crate::risk::risky_at;
use crate::tracking::PathSetTracker;
use dom_proto::msg::EePathEnd;
use dom_proto::scenario::Departure;
use dom_proto::{Path, Point, Segment};
use nalgebra::{DMatrix, DVector};

/// One σ_EE episode: the arms' paths and how far they have come.
#[derive(Clone, Debug)]
pub(super) struct EeEpisode {
    /// One tracker per grasping arm, in arm order.
    pub paths: Vec<EePathTracker>,
    /// The episode ends at this time whatever happens, s.
    pub deadline_s: f64,
    /// The last headway: (t_s when the summed progress last grew by EE_STALL_PX, that
    /// progress in px).
    pub headway: (f64, f64),
    /// τ on σ_p of the pivot's target q.
    pub tau_target: f64,
    /// Whether the episode ends when it stalls ([`Departure::EePathStallGiveUp`]).
    pub give_up_on_stall: bool,
}

impl EeEpisode {
    /// Moves the headway mark to `t_s` when the arms' summed progress has grown by
    /// EE_STALL_PX since the last mark.
    pub fn record_headway(&mut self, t_s: f64) {
        let progress: f64 = self.paths.iter().map(EePathTracker::progress_px).sum();
        if progress >= self.headway.1 + EE_STALL_PX {
            self.headway = (t_s, progress);
        }
    }

    /// Every arm's carrot-following velocity along its path, px/s, stacked in arm order.
    pub fn carrot(&mut self, input: &Input) -> DVector<f64> {
        let mut task = DVector::zeros(input.r.len());
        for (a, tr) in self.paths.iter_mut().enumerate() {
            let v = tr.velocity(input.ee_at(a));
            task[2 * a] = v.x;
            task[2 * a + 1] = v.y;
        }
        task
    }

    /// Whether the episode ends at this step, and how: every arm at its path's end, the
    /// pivot past its target on σ_p (not in the fine phase), the deadline, or no headway
    /// for EE_STALL_S.
    pub fn exit(
        &self,
        t_s: f64,
        input: &Input,
        tracker: Option<&PathSetTracker>,
    ) -> Option<EePathEnd> {
        let all_reached = self
            .paths
            .iter()
            .enumerate()
            .all(|(a, tr)| tr.reached(input.ee_at(a)));
        if all_reached {
            return Some(EePathEnd::Reached);
        }
        if let Some(tracker) = tracker.filter(|t| !t.is_fine()) {
            let sp = input.s[tracker.pivot()];
            let (tp, _, dist) =
                tracker
                    .pivot_path()
                    .project_window(sp, tracker.tau(), self.tau_target);
            if tp >= self.tau_target - 1e-9 && dist <= PIVOT_ON_PATH_PX {
                return Some(EePathEnd::PivotPassed);
            }
        }
        if t_s >= self.deadline_s {
            return Some(EePathEnd::TimedOut);
        }
        (self.give_up_on_stall && t_s - self.headway.0 >= EE_STALL_S).then_some(EePathEnd::Stalled)
    }
}

impl Regulator {
    /// Plans σ_EE for every arm: the pivot's target q on σ_p (at least [`EE_AHEAD_PX`] ahead,
    /// beyond the current risky segment, out of the collision region; S_d,p in the fine
    /// phase), the end-effector shift Δr = J_d,p⁺ (q − s_p), then a path from each r_a to
    /// r_a + Δr_a that keeps out of c₂'s activation band.
    ///
    /// Fails with [`RegulationError::EePath`] when there is no plan or an arm's path cannot
    /// be planned.
    pub(super) fn start_ee_path(
        &self,
        t_s: f64,
        input: &Input,
        jd: &DMatrix<f64>,
        fine: bool,
    ) -> Result<EeEpisode, RegulationError> {
        let tracker = self
            .tracker
            .as_ref()
            .ok_or_else(|| RegulationError::EePath("no plan".into()))?;
        let p = tracker.pivot();
        let (q, tau_target) = if fine {
            (tracker.sd()[p], 1.0)
        } else {
            self.ee_pivot_target(tracker)
        };
        let shift = ee_shift(jd, p, q - input.s[p], self.cfg.arms.len());
        let stretch = tracker.pivot_path().sub_path(tracker.tau(), tau_target);
        let mut paths = Vec::with_capacity(shift.len());
        for (a, sh) in shift.iter().enumerate() {
            let r = input.ee_at(a);
            // the object goes along: σ_EE avoids dragging its silhouette (carried rigidly
            // with the end-effector, a first-order guess) into obstacles where a detour can
            // (module docs of ee_path)
            let others: Vec<Point> = (0..shift.len())
                .filter(|&b| b != a)
                .map(|b| input.ee_at(b))
                .collect();
            let carried = Carried::new(
                &input.contour,
                r,
                &others,
                self.cfg.constraints.do_obstacle_px,
            )
            .filter(|_| self.cfg.control.on(Departure::EePathCarriedCost));
            // clear of c₂'s whole activation band: a path along its threshold would have c₂
            // pushing the arm off it all the way
            let path = plan_ee_path_carrying(
                &self.cfg.scene,
                r,
                r + *sh,
                self.c2_activation_px(),
                carried.as_ref(),
            )?;
            let path = self.homotopic_to_sigma_p(path, &stretch)?;
            paths.push(EePathTracker::new(path));
        }
        let budget = paths
            .iter()
            .map(EePathTracker::time_budget_s)
            .fold(0.0, f64::max);
        Ok(EeEpisode {
            paths,
            deadline_s: t_s + budget,
            headway: (t_s, 0.0),
            tau_target,
            give_up_on_stall: self.cfg.control.on(Departure::EePathStallGiveUp),
        })
    }

    /// §V-C's check of σ_EE against σ_p, {σ_p, σ_EE} as a path set: `path` (an arm's σ_EE)
    /// is kept when it and `stretch` (σ_p from τ_e,p to the target's τ) pass every obstacle
    /// on the same side ([`same_side`]: no obstacle between their points at equal fractions
    /// of their lengths, so the object between the arm and the pivot never straddles one).
    /// Otherwise the arm follows the stretch itself, moved to start where the arm is, when
    /// that passes the same check and keeps clear of c₂'s activation band.
    ///
    /// No judgement, and `path` is kept, when the object already straddles an obstacle (the
    /// arm and σ_p(τ_e,p) have one between them: σ_EE is what takes it off) or the stretch
    /// itself runs into one (a plan the object cannot follow).
    ///
    /// Fails with [`RegulationError::EePath`] when neither path passes.
    fn homotopic_to_sigma_p(&self, path: Path, stretch: &Path) -> Result<Path, RegulationError> {
        let scene = &self.cfg.scene;
        let free = |s: &Segment| scene.segment_free(s, 0.0);
        let straddles = !free(&Segment::new(path.start(), stretch.start()));
        let stretch_free = stretch.segments().all(|s| free(&s));
        if stretch.length() <= 0.0 || straddles || !stretch_free || same_side(scene, &path, stretch)
        {
            return Ok(path);
        }
        let guide = stretch.translated(path.start() - stretch.start());
        let band = self.c2_activation_px();
        if guide.segments().all(|s| scene.segment_free(&s, band))
            && same_side(scene, &guide, stretch)
        {
            return Ok(guide);
        }
        Err(RegulationError::EePath(
            "σ_EE passes an obstacle on the other side from σ_p, and σ_p's own stretch is \
             blocked for the arm"
                .into(),
        ))
    }

    /// The pivot's σ_EE target on σ_p and its τ: [`EE_AHEAD_PX`] ahead of τ_e,p, beyond the
    /// risky segment it is in, then moved on until it is out of the collision region.
    fn ee_pivot_target(&self, tracker: &PathSetTracker) -> (Point, f64) {
        let path = tracker.pivot_path();
        let len = path.length().max(1e-9);
        let tau = tracker.tau();
        let mut tt = (tau + EE_AHEAD_PX / len).min(1.0);
        if let Some(w) = risky_at(&self.risky, tau) {
            tt = tt.max((w.tau_hi + EE_BEYOND_RISK_PX / len).min(1.0));
        }
        let need = self.cfg.constraints.do_obstacle_px + EE_TARGET_CLEARANCE_MARGIN_PX;
        while tt < 1.0 && self.cfg.scene.clearance(path.point_at(tt)).0 < need {
            tt = (tt + EE_TARGET_SCAN_PX / len).min(1.0);
        }
        (path.point_at(tt), tt)
    }
}

/// Every arm's end-effector shift for a pivot displacement `d`, px: Δr = J_d,p⁺ d from the
/// pivot's rows of J_d, or `d` itself for every arm when that is not finite or some arm's
/// shift exceeds [`EE_SHIFT_MAX_FACTOR`] ‖d‖ (a poor J_d,p).
fn ee_shift(jd: &DMatrix<f64>, pivot: usize, d: Point, n_arms: usize) -> Vec<Point> {
    let rows = jd.rows(2 * pivot, 2).into_owned();
    let shift: Vec<Point> = match damped_pinv(&rows, PINV_DAMPING) {
        Some(pinv) => {
            let dr = pinv * DVector::from_row_slice(&[d.x, d.y]);
            (0..n_arms)
                .map(|a| Point::new(dr[2 * a], dr[2 * a + 1]))
                .collect()
        }
        None => vec![d; n_arms],
    };
    if shift
        .iter()
        .any(|s| !s.is_finite() || s.norm() > EE_SHIFT_MAX_FACTOR * d.norm())
    {
        return vec![d; n_arms];
    }
    shift
}
