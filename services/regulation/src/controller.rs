//! The regulator's lifecycle: one [`Regulator::step`] per perception state.
//!
//! ```text
//! Idle ─first state─▶ Exploring ─J_d identified─▶ Planning (no plan yet: hold)
//!                                    │                 │ set_plan
//!                                    ▼                 ▼
//!                                 Tracking ◀────────▶ EePath   (stuck → σ_EE → resume)
//!                                    │ ‖s_p − s_d,p‖ < pivot_radius_px
//!                                    ▼
//!                                  Fine ──y within tolerance, c₃ met──▶ Succeeded
//! any active phase ─run.duration_s─▶ TimedOut;  pause() ⇄ resume();  stop() ─▶ Stopped
//! ```
//!
//! The baseline controller (eq. 34) goes from exploration straight to `Tracking` (it needs
//! no plan) and stays there until success or timeout.
//!
//! # The fine phase
//!
//! Once the pivot is within `pivot_radius_px` of s_d,p the path set has done its work: the
//! object is in the target's neighbourhood, and c₃ is now imposed. The paper keeps tracking
//! S toward S_d there. But S has 2K rows and the arms 2A degrees of freedom (6 against 4 in
//! foam-block): the least-squares step on S stalls at a residual whenever S_d is not exactly
//! reachable from where the object came in, and success is judged on y, not on S. So the
//! fine phase drives y itself: ṙ = −K_S (W J_y J_d)⁺ W e_y, the law of the baseline with the
//! tolerance weights W of [`crate::baseline::feature_weights`] (the baseline gets the same
//! W), with c₁, c₂ and c₃ combined on top as before. Measured (`dom suite --seeds 8`):
//! foam-block 50 % → 100 %, bending-move 21.1 → 18.4 s, every other scenario unchanged.

use crate::baseline::{baseline_velocity, feature_weights};
use crate::config::RegulatorConfig;
use crate::constraints::{
    c1_term, c2_term, c3_term, combine, saturate, stretch_guard, ConstraintTerm,
};
use crate::ee_path::{plan_ee_path_carrying, Carried, EePathTracker, EE_STALL_PX, EE_STALL_S};
use crate::error::RegulationError;
use crate::jacobian::{
    damped_pinv, Exploration, JacobianEstimate, BROYDEN_MIN_STEP_PX, PINV_DAMPING,
};
use crate::risk::{
    c1_infeasible_segments, local_path_width, risky_at, risky_segments, RiskySegment,
};
use crate::stuck::StuckDetector;
use crate::tracking::{PathSetTracker, TrackingOutput, TAU_WINDOW_AHEAD_PX};
use dom_proto::features::{FeatureMap, FeatureTerm};
use dom_proto::msg::{
    ArmVelocity, EeClearance, PerceptionState, Phase, RegulationStatus, TaskPlan, VelocityCommand,
};
use dom_proto::scenario::ControllerKind;
use dom_proto::wire::Message;
use dom_proto::{Path, Point};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// Exploration is retried this many times in all before the task fails.
pub const EXPLORE_MAX_ATTEMPTS: u32 = 2;

/// σ_EE's pivot target lies at least this far ahead of τ_e,p along σ_p, px.
pub const EE_AHEAD_PX: f64 = 60.0;

/// When stuck inside a risky segment, σ_EE's pivot target lies this far beyond its end, px.
pub const EE_BEYOND_RISK_PX: f64 = 10.0;

/// σ_EE's pivot target is moved along σ_p (in steps of [`EE_TARGET_SCAN_PX`]) until its
/// clearance reaches do_obstacle_px plus this margin, px: the target is out of the collision
/// region.
pub const EE_TARGET_CLEARANCE_MARGIN_PX: f64 = 5.0;

/// Step of the scan along σ_p for σ_EE's pivot target, px.
pub const EE_TARGET_SCAN_PX: f64 = 2.0;

/// The end-effector shift of σ_EE is Δr = J_d,p⁺ (target − s_p); when an arm's shift exceeds
/// this multiple of ‖target − s_p‖ (poor J_d,p) every arm is shifted by target − s_p instead.
pub const EE_SHIFT_MAX_FACTOR: f64 = 2.0;

/// An object closer than this to an obstacle while c₁ is relaxed counts as a violation for
/// stuck detection (§V-C), px.
pub const STUCK_CONTACT_PX: f64 = 1.0;

/// Path-set tracking that has not shortened the remaining arc length of σ_p by
/// [`crate::stuck::STUCK_PROGRESS_PX`] for this long counts as a violation for stuck
/// detection, whether or not a constraint is active: inside a risky segment c₁ is relaxed,
/// and an object held back there (at the arms' pull limit, caught on a fold) violates nothing
/// while τ stands still, s.
pub const TRACKING_STALL_S: f64 = 3.0;

/// The object approaches c₁'s threshold no faster than it would take this many control
/// periods to close the room beyond it, so that c₁ acts before it is violated.
pub const C1_REACTION_PERIODS: f64 = 6.0;

/// The pivot has passed σ_EE's target when its projection on σ_p reaches the target τ and
/// it lies within this distance of σ_p, px.
pub const PIVOT_ON_PATH_PX: f64 = 10.0;

pub use dom_proto::msg::EePathEnd;

/// Something that happened at a step, in order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum Event {
    /// The first perception state arrived; exploration starts.
    Started,
    /// J_d was identified from `samples` exploratory motions.
    ExplorationDone { samples: usize },
    /// Exploration could not identify J_d (retried, or the task failed).
    ExplorationFailed { reason: String },
    /// Exploration is over and no plan is set: the service should request one.
    PlanNeeded,
    /// A plan was accepted by [`Regulator::set_plan`].
    PlanAccepted { risky_segments: usize },
    /// Path-set (or baseline) tracking started.
    TrackingStarted,
    /// τ_e,p entered a risky segment (c₁ relaxed); `passage` indexes the plan's passages.
    RiskySegmentEntered { passage: usize, tau: f64 },
    /// τ_e,p left a risky segment (c₁ re-imposed); `passage` indexes the plan's passages.
    RiskySegmentLeft { passage: usize, tau: f64 },
    /// The pivot is within pivot_radius_px of s_d,p: targets fixed at S_d.
    FineEntered { tau: f64 },
    /// Constraint violations repeated without progress (§V-C); `count` is the number of
    /// stuck events so far.
    Stuck { count: u32, tau: f64 },
    /// σ_EE was planned: one path per grasping arm, in arm order.
    EePathPlanned { paths: Vec<Path> },
    /// σ_EE could not be planned; tracking goes on.
    EePathFailed { reason: String },
    /// σ_EE tracking ended; path-set tracking resumes.
    EePathEnded { how: EePathEnd },
    /// Held on request.
    Paused { reason: String },
    /// Released after a pause.
    Resumed,
    /// The targets were reached within tolerance.
    Succeeded,
    /// run.duration_s passed.
    TimedOut,
    /// Stopped on request.
    Stopped,
    /// The task cannot go on.
    Failed { reason: String },
    /// The perception state was refused; the command is a hold.
    InputRejected { reason: String },
}

/// The answer to one perception state.
#[derive(Clone, Debug, PartialEq)]
pub struct StepOutput {
    /// Image-space end-effector velocities, px/s, one per grasping arm (`hold` set and zero
    /// velocities whenever regulation is not actively moving the arms).
    pub command: VelocityCommand,
    /// The status after this step.
    pub status: RegulationStatus,
    /// What happened, in order (including events of `set_plan` / `pause` / `resume` /
    /// `stop` calls since the last step).
    pub events: Vec<Event>,
    /// Why the input was refused, when it was (the command is then a hold).
    pub error: Option<RegulationError>,
}

/// A checked perception state, in the regulator's orders.
struct Input {
    s: Vec<Point>,
    r: DVector<f64>,
    ee: Vec<EeClearance>,
    fresh: bool,
    ey: DVector<f64>,
    jy: DMatrix<f64>,
    jh: DMatrix<f64>,
    /// The object's observed silhouette, px (empty when unknown).
    contour: Vec<Point>,
}

/// The §V controller as a state machine. See the module docs for the phases.
#[derive(Clone, Debug)]
pub struct Regulator {
    cfg: RegulatorConfig,
    fmap: FeatureMap,
    /// Row weights of e_y for the feature laws (baseline and fine phase), by tolerance.
    weights: DVector<f64>,
    phase: Phase,
    paused_from: Option<Phase>,
    plan: Option<TaskPlan>,
    tracker: Option<PathSetTracker>,
    risky: Vec<RiskySegment>,
    in_risk: Option<usize>,
    jd: Option<JacobianEstimate>,
    exploration: Option<Exploration>,
    explore_attempts: u32,
    last: Option<(Vec<Point>, DVector<f64>)>,
    /// (S, r) at the last Broyden update: updates use the motion accumulated since then.
    broyden_anchor: Option<(Vec<Point>, DVector<f64>)>,
    /// End-effector positions of the current step (for the stretch guard).
    r_now: Option<DVector<f64>>,
    t_start: Option<f64>,
    t_last: Option<f64>,
    stuck: StuckDetector,
    /// (t_s, remaining arc length of σ_p) when tracking last made progress.
    progress_mark: Option<(f64, f64)>,
    stuck_events: u32,
    relaxed_s: f64,
    ee_paths: Vec<EePathTracker>,
    ee_deadline_s: f64,
    /// σ_EE's last headway: (t_s when the progress last grew by EE_STALL_PX, that progress).
    ee_progress: (f64, f64),
    ee_tau_target: f64,
    pending: Vec<Event>,
    status: RegulationStatus,
}

impl Regulator {
    /// A regulator in `Idle`. Fails when the configuration does not validate
    /// ([`RegulatorConfig::validate`]).
    pub fn new(cfg: RegulatorConfig) -> Result<Regulator, RegulationError> {
        let fmap = cfg.validate()?;
        let weights = match cfg.control.controller {
            // eq. (34) as written: every row of e_y as it comes
            ControllerKind::BaselinePaper => DVector::from_element(fmap.dim(), 1.0),
            _ => feature_weights(fmap.terms(), cfg.run.tolerance_px, cfg.run.tolerance_deg),
        };
        let status = RegulationStatus {
            phase: Phase::Idle,
            controller: cfg.control.controller,
            frame: 0,
            activation: [false, true, false],
            feature_error: 0.0,
            pivot_error_px: 0.0,
            tracking_error_px: 0.0,
            tau_pivot: 0.0,
            in_risky_segment: false,
            local_path_width_px: 0.0,
            stuck_events: 0,
            relaxed_s: 0.0,
            message: "waiting for the first perception state".into(),
        };
        Ok(Regulator {
            cfg,
            weights,
            fmap,
            phase: Phase::Idle,
            paused_from: None,
            plan: None,
            tracker: None,
            risky: Vec::new(),
            in_risk: None,
            jd: None,
            exploration: None,
            explore_attempts: 0,
            last: None,
            broyden_anchor: None,
            r_now: None,
            t_start: None,
            t_last: None,
            stuck: StuckDetector::new(),
            progress_mark: None,
            stuck_events: 0,
            relaxed_s: 0.0,
            ee_paths: Vec::new(),
            ee_deadline_s: 0.0,
            ee_progress: (0.0, 0.0),
            ee_tau_target: 1.0,
            pending: Vec::new(),
            status,
        })
    }

    /// The current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }
    /// The status of the last step.
    pub fn status(&self) -> &RegulationStatus {
        &self.status
    }
    /// The configuration.
    pub fn config(&self) -> &RegulatorConfig {
        &self.cfg
    }
    /// The plan being tracked, if any.
    pub fn plan(&self) -> Option<&TaskPlan> {
        self.plan.as_ref()
    }
    /// The current J_d estimate (2K × 2A), once exploration is done.
    pub fn jacobian(&self) -> Option<&DMatrix<f64>> {
        self.jd.as_ref().map(JacobianEstimate::matrix)
    }
    /// The risky segments W of the current plan.
    pub fn risky_segments(&self) -> &[RiskySegment] {
        &self.risky
    }
    /// σ_EE of each arm while in `EePath`.
    pub fn ee_paths(&self) -> Vec<&Path> {
        self.ee_paths.iter().map(EePathTracker::path).collect()
    }
    /// Stuck events so far.
    pub fn stuck_events(&self) -> u32 {
        self.stuck_events
    }

    /// Sets (or replaces) the plan to track. From `Planning` (or a tracking phase) the phase
    /// becomes `Tracking`; before exploration ends the plan is kept for later.
    ///
    /// Fails with [`RegulationError::Plan`] when the plan does not validate, its ids differ
    /// from the configuration's, or a path is missing, and with
    /// [`RegulationError::WrongPhase`] once the task has ended.
    pub fn set_plan(&mut self, plan: TaskPlan) -> Result<(), RegulationError> {
        if self.phase.is_final() {
            return Err(RegulationError::WrongPhase {
                phase: self.phase,
                what: "set_plan".into(),
            });
        }
        plan.validate()
            .map_err(|e| RegulationError::Plan(e.to_string()))?;
        if plan.ids != self.cfg.ids {
            return Err(RegulationError::Plan(format!(
                "plan ids {:?} differ from the feedback ids {:?}",
                plan.ids, self.cfg.ids
            )));
        }
        let tracker = PathSetTracker::new(&plan)
            .ok_or_else(|| RegulationError::Plan("a feedback point has no path".into()))?;
        self.risky = risky_segments(&plan, plan.exit_run_px);
        self.risky.extend(c1_infeasible_segments(
            &plan,
            &self.cfg.scene,
            self.cfg.constraints.do_obstacle_px,
        ));
        self.pending.push(Event::PlanAccepted {
            risky_segments: self.risky.len(),
        });
        self.plan = Some(plan);
        self.tracker = Some(tracker);
        self.in_risk = None;
        self.stuck.reset();
        self.progress_mark = None;
        self.ee_paths.clear();
        let to_tracking = |p: Phase| {
            matches!(
                p,
                Phase::Planning | Phase::Tracking | Phase::EePath | Phase::Fine
            )
        };
        if to_tracking(self.phase) {
            self.phase = Phase::Tracking;
            self.pending.push(Event::TrackingStarted);
        } else if self.phase == Phase::Paused && self.paused_from.is_some_and(to_tracking) {
            self.paused_from = Some(Phase::Tracking);
        }
        if self.phase == Phase::Tracking {
            self.status.message = "path set accepted: tracking".into();
        }
        self.sync_status();
        Ok(())
    }

    /// Holds the arms (zero velocity, `hold`) until [`Regulator::resume`]. Ignored once the
    /// task has ended.
    pub fn pause(&mut self, reason: &str) {
        if self.phase.is_final() {
            return;
        }
        if self.phase != Phase::Paused {
            self.paused_from = Some(self.phase);
            self.phase = Phase::Paused;
        }
        self.status.message = format!("paused: {reason}");
        self.pending.push(Event::Paused {
            reason: reason.to_string(),
        });
        self.sync_status();
    }

    /// Returns to the phase the pause interrupted. Ignored unless paused.
    pub fn resume(&mut self) {
        if self.phase != Phase::Paused {
            return;
        }
        self.phase = self.paused_from.take().unwrap_or(Phase::Idle);
        self.stuck.reset();
        self.progress_mark = None;
        self.last = None;
        self.broyden_anchor = None;
        self.status.message = "resumed".into();
        self.pending.push(Event::Resumed);
        self.sync_status();
    }

    /// Ends the task as `Failed` with `reason` (e.g. planning failed). Ignored once the task
    /// has ended.
    pub fn fail(&mut self, reason: &str) {
        if self.phase.is_final() {
            return;
        }
        self.phase = Phase::Failed;
        self.status.message = format!("failed: {reason}");
        self.pending.push(Event::Failed {
            reason: reason.to_string(),
        });
        self.sync_status();
    }

    /// Ends the task (`Stopped`). Ignored once the task has ended.
    pub fn stop(&mut self) {
        if self.phase.is_final() {
            return;
        }
        self.phase = Phase::Stopped;
        self.status.message = "stopped on request".into();
        self.pending.push(Event::Stopped);
        self.sync_status();
    }

    fn hold(
        &mut self,
        frame: u64,
        events: Vec<Event>,
        error: Option<RegulationError>,
    ) -> StepOutput {
        let mut command = VelocityCommand::zero(&self.cfg.arms);
        command.source_seq = frame;
        self.sync_status();
        StepOutput {
            command,
            status: self.status.clone(),
            events,
            error,
        }
    }

    fn moving(&mut self, frame: u64, v: &DVector<f64>, events: Vec<Event>) -> StepOutput {
        let v = match (&self.r_now, self.cfg.grasp_rest_px) {
            (Some(r), Some(rest)) => stretch_guard(v, r, rest),
            _ => v.clone(),
        };
        let v = saturate(&v, self.cfg.control.max_ee_speed_px_s);
        let command = VelocityCommand {
            arms: self
                .cfg
                .arms
                .iter()
                .enumerate()
                .map(|(a, &arm)| ArmVelocity {
                    arm,
                    vel_px_s: Point::new(v[2 * a], v[2 * a + 1]),
                })
                .collect(),
            hold: false,
            source_seq: frame,
        };
        self.sync_status();
        StepOutput {
            command,
            status: self.status.clone(),
            events,
            error: None,
        }
    }

    fn sync_status(&mut self) {
        self.status.phase = self.phase;
        self.status.relaxed_s = self.relaxed_s;
        self.status.stuck_events = self.stuck_events;
    }

    fn check_input(&self, t_s: f64, st: &PerceptionState) -> Result<Input, RegulationError> {
        if !t_s.is_finite() || self.t_last.is_some_and(|l| t_s < l) {
            return Err(RegulationError::Time {
                t_s,
                last_s: self.t_last.unwrap_or(f64::NAN),
            });
        }
        st.validate()
            .map_err(|e| RegulationError::state(e.field, e.reason))?;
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
        let r = DVector::from_iterator(2 * ee.len(), ee.iter().flat_map(|e| [e.at.x, e.at.y]));
        let jh = if st.jh.rows == 0 {
            DMatrix::zeros(0, 2 * k)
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

    fn stack(s: &[Point]) -> DVector<f64> {
        DVector::from_iterator(2 * s.len(), s.iter().flat_map(|p| [p.x, p.y]))
    }

    /// ‖e_y‖ with angle components in degrees (1 px per degree).
    fn feature_error(&self, ey: &DVector<f64>) -> f64 {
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
    /// tolerance_px, every angle term within tolerance_deg, and every h within its bounds.
    fn succeeded(&self, ey: &DVector<f64>, st: &PerceptionState) -> bool {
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
        st.h.iter()
            .zip(st.h_lo.iter().zip(&st.h_hi))
            .all(|(&h, (&lo, &hi))| h >= lo && h <= hi)
    }

    fn start_exploration(&mut self) {
        self.explore_attempts += 1;
        self.exploration = Some(Exploration::new(
            self.cfg.arms.len(),
            self.cfg.control.explore_px,
            self.cfg.nominal_dt(),
            self.cfg.control.max_ee_speed_px_s,
        ));
        self.phase = Phase::Exploring;
        self.status.message = "exploring to initialise the deformation Jacobian".into();
    }

    /// Processes one perception state taken at time `t_s` (s, any origin, non-decreasing).
    ///
    /// Never panics on input: a state with wrong sizes, unknown ids, a missing arm or
    /// non-finite numbers, or a time running backwards, is refused with a hold command and
    /// `error` set (the phase does not change). Once the task has ended every step holds.
    pub fn step(&mut self, t_s: f64, state: &PerceptionState) -> StepOutput {
        let mut events = std::mem::take(&mut self.pending);
        let frame = state.frame;
        if self.phase.is_final() {
            return self.hold(frame, events, None);
        }
        let input = match self.check_input(t_s, state) {
            Ok(i) => i,
            Err(e) => {
                events.push(Event::InputRejected {
                    reason: e.to_string(),
                });
                self.status.message = format!("input refused: {e}");
                return self.hold(frame, events, Some(e));
            }
        };
        let dt = self
            .t_last
            .map(|l| t_s - l)
            .filter(|d| *d > 0.0)
            .unwrap_or_else(|| self.cfg.nominal_dt());
        self.t_last = Some(t_s);
        self.r_now = Some(input.r.clone());
        let t0 = *self.t_start.get_or_insert(t_s);
        self.status.frame = frame;
        let prev = if input.fresh {
            self.last.replace((input.s.clone(), input.r.clone()))
        } else {
            self.last = None;
            None
        };
        let delta = prev.map(|(s, r)| (&input.r - r, Self::stack(&input.s) - Self::stack(&s)));

        if t_s - t0 >= self.cfg.run.duration_s {
            self.phase = Phase::TimedOut;
            self.status.message = format!("time limit of {} s reached", self.cfg.run.duration_s);
            events.push(Event::TimedOut);
            return self.hold(frame, events, None);
        }
        match self.phase {
            Phase::Paused => return self.hold(frame, events, None),
            Phase::Idle => {
                events.push(Event::Started);
                self.start_exploration();
            }
            _ => {}
        }
        if self.phase == Phase::Exploring {
            if let (Some(ex), Some((dr, ds))) = (self.exploration.as_mut(), delta.clone()) {
                ex.record(dr, ds);
            }
            if let Some(v) = self
                .exploration
                .as_mut()
                .and_then(Exploration::next_velocity)
            {
                return self.moving(frame, &v, events);
            }
            let samples = self
                .exploration
                .take()
                .map(|e| e.samples().to_vec())
                .unwrap_or_default();
            let k2 = 2 * self.cfg.ids.len();
            let a2 = 2 * self.cfg.arms.len();
            match JacobianEstimate::from_samples(
                &samples,
                k2,
                a2,
                self.cfg.control.broyden_rate,
                self.cfg.jd_prior.as_ref(),
            ) {
                Ok(j) => {
                    self.jd = Some(j);
                    events.push(Event::ExplorationDone {
                        samples: samples.len(),
                    });
                    if self.cfg.control.controller.is_baseline() || self.tracker.is_some() {
                        self.phase = Phase::Tracking;
                        events.push(Event::TrackingStarted);
                    } else {
                        self.phase = Phase::Planning;
                        self.status.message = "waiting for the plan".into();
                        events.push(Event::PlanNeeded);
                        return self.hold(frame, events, None);
                    }
                }
                Err(e) => {
                    events.push(Event::ExplorationFailed {
                        reason: e.to_string(),
                    });
                    if self.explore_attempts < EXPLORE_MAX_ATTEMPTS {
                        self.start_exploration();
                        let v = self
                            .exploration
                            .as_mut()
                            .and_then(Exploration::next_velocity)
                            .unwrap_or_else(|| DVector::zeros(a2));
                        return self.moving(frame, &v, events);
                    }
                    self.phase = Phase::Failed;
                    self.status.message = e.to_string();
                    events.push(Event::Failed {
                        reason: e.to_string(),
                    });
                    return self.hold(frame, events, None);
                }
            }
        } else if let Some(j) = self.jd.as_mut() {
            // Broyden on the motion accumulated since the last update (a dropped frame
            // restarts the accumulation: its S is a held, stale value)
            match (&self.broyden_anchor, input.fresh) {
                (_, false) => self.broyden_anchor = None,
                (None, true) => self.broyden_anchor = Some((input.s.clone(), input.r.clone())),
                (Some((s_a, r_a)), true) => {
                    let dr = &input.r - r_a;
                    if dr.norm() >= BROYDEN_MIN_STEP_PX {
                        let ds = Self::stack(&input.s) - Self::stack(s_a);
                        j.broyden_update(&dr, &ds);
                        self.broyden_anchor = Some((input.s.clone(), input.r.clone()));
                    }
                }
            }
        }
        if self.phase == Phase::Planning {
            self.status.message = "waiting for the plan".into();
            return self.hold(frame, events, None);
        }
        self.control(t_s, dt, state, &input, events)
    }

    fn control(
        &mut self,
        t_s: f64,
        dt: f64,
        state: &PerceptionState,
        input: &Input,
        mut events: Vec<Event>,
    ) -> StepOutput {
        let frame = state.frame;
        let baseline = self.cfg.control.controller.is_baseline();
        let Some(jd) = self.jd.as_ref().map(|j| j.matrix().clone()) else {
            self.status.message = "no deformation Jacobian".into();
            return self.hold(frame, events, None);
        };
        let c = self.cfg.control.clone();
        let ee_refs: Vec<&EeClearance> = input.ee.iter().collect();
        // c₂ looks one step ahead: it acts from the threshold plus the distance an end-effector
        // covers in one nominal control period at full speed.
        let c2_activate =
            self.cfg.constraints.ee_obstacle_px + c.max_ee_speed_px_s * self.cfg.nominal_dt();
        let (c2, c2_active) = c2_term(&ee_refs, c2_activate, c.k_c2);
        let off = ConstraintTerm::inactive(input.r.len());

        // Path-set bookkeeping (also for the baseline's status when a plan exists).
        let lead = self.lead_tau(
            &input.s,
            state.object_clearance.as_ref().map(|o| o.distance_px),
        );
        let trk = self
            .tracker
            .as_mut()
            .map(|t| t.update(&input.s, lead, c.pivot_radius_px));
        if let Some(o) = &trk {
            self.update_risk_status(o, &mut events);
        }

        self.status.feature_error = self.feature_error(&input.ey);
        if self.succeeded(&input.ey, state) {
            self.phase = Phase::Succeeded;
            self.status.message = "targets reached within tolerance".into();
            events.push(Event::Succeeded);
            return self.hold(frame, events, None);
        }

        if baseline {
            let Some(v_b) = baseline_velocity(&input.jy, &jd, &input.ey, &self.weights, c.k_f)
            else {
                self.status.message = "baseline: J_y J_d has no pseudo-inverse".into();
                return self.hold(frame, events, None);
            };
            let v = combine(&c2, &off, &off, &v_b);
            self.status.activation = [false, true, false];
            self.status.message = "baseline deformation control (eq. 34), c₂ enforced".into();
            return self.moving(frame, &v, events);
        }

        let Some(mut o) = trk else {
            self.status.message = "no plan".into();
            return self.hold(frame, events, None);
        };
        let fine = self.tracker.as_ref().is_some_and(PathSetTracker::is_fine);
        if o.fine_entered {
            events.push(Event::FineEntered { tau: o.tau_pivot });
            // Progress is measured differently from now on (pivot error, not arc length).
            self.stuck.reset();
            self.progress_mark = None;
            if self.phase == Phase::Tracking {
                self.phase = Phase::Fine;
            }
        }
        if self.phase == Phase::EePath {
            self.status.activation = [false, true, false];
            let progress: f64 = self.ee_paths.iter().map(EePathTracker::progress_px).sum();
            if progress >= self.ee_progress.1 + EE_STALL_PX {
                self.ee_progress = (t_s, progress);
            }
            match self.ee_path_exit(t_s, input) {
                None => {
                    let mut task = DVector::zeros(input.r.len());
                    for (a, tr) in self.ee_paths.iter_mut().enumerate() {
                        let v = tr.velocity(Point::new(input.r[2 * a], input.r[2 * a + 1]));
                        task[2 * a] = v.x;
                        task[2 * a + 1] = v.y;
                    }
                    let v = combine(&c2, &off, &off, &task);
                    self.relaxed_s += dt;
                    self.status.message = "tracking the end-effector path σ_EE".into();
                    return self.moving(frame, &v, events);
                }
                Some(how) => {
                    events.push(Event::EePathEnded { how });
                    let sp = input.s[self.tracker.as_ref().map_or(0, PathSetTracker::pivot)];
                    let hi = self.ee_tau_target + TAU_WINDOW_AHEAD_PX / self.pivot_len();
                    if let Some(t) = self.tracker.as_mut() {
                        t.reproject_forward(sp, hi);
                    }
                    self.ee_paths.clear();
                    self.stuck.reset();
                    self.progress_mark = None;
                    self.phase = if fine { Phase::Fine } else { Phase::Tracking };
                    events.push(Event::TrackingStarted);
                    // Tracking resumes from the pivot's new place on σ_p.
                    if let Some(t) = self.tracker.as_mut() {
                        o = t.update(&input.s, lead, c.pivot_radius_px);
                    }
                    self.update_risk_status(&o, &mut events);
                }
            }
        }

        let a1 = self.in_risk.is_none();
        let a3 = fine;
        if !a1 {
            self.relaxed_s += dt;
        }
        self.status.activation = [a1, true, a3];
        let Some(pinv) = damped_pinv(&jd, PINV_DAMPING) else {
            self.status.message = "J_d has no pseudo-inverse".into();
            return self.hold(frame, events, None);
        };
        // the fine phase converges the task's features y themselves (module docs, "The
        // fine phase"); before it, the path set
        let fine_v = fine
            .then(|| baseline_velocity(&input.jy, &jd, &input.ey, &self.weights, c.k_s))
            .flatten();
        let v_s = fine_v.unwrap_or_else(|| -(pinv * &o.error) * c.k_s);
        let mut c1_active = false;
        let c1 = match (&state.object_clearance, a1) {
            (Some(oc), true) if oc.distance_px < self.cfg.constraints.do_obstacle_px => {
                let rows = self
                    .jd
                    .as_ref()
                    .and_then(|j| j.point_rows(oc.nearest_feedback));
                match rows.and_then(|rows| c1_term(&rows, oc, input.s[oc.nearest_feedback], c.k_c1))
                {
                    Some(t) => {
                        c1_active = true;
                        t
                    }
                    None => off.clone(),
                }
            }
            _ => off.clone(),
        };
        let c3 = if a3 {
            c3_term(&jd, &input.jh, &state.h, &state.h_lo, &state.h_hi, c.k_c3)
        } else {
            off.clone()
        };
        let v = combine(&c2, &c1, &c3, &v_s);
        tracing::debug!(
            frame,
            error = ?o.error.as_slice(),
            jd = ?jd.as_slice(),
            v_s = ?v_s.as_slice(),
            v = ?v.as_slice(),
            c1_active,
            c2_active = ?c2_active,
            "path-set control"
        );
        // Inside a risky segment c₁ is relaxed, but an object pressed against an obstacle
        // there (caught on a passage's edge) is still a violation for stuck detection: the
        // arms may be stalled at the object's pull limit with τ frozen, which without this
        // would go on until the time limit.
        let caught = !a1
            && state
                .object_clearance
                .as_ref()
                .is_some_and(|oc| oc.distance_px <= STUCK_CONTACT_PX);
        let remaining = if fine {
            o.pivot_error_px
        } else {
            self.tracker
                .as_ref()
                .map_or(0.0, PathSetTracker::remaining_px)
        };
        let stalled = !fine && self.tracking_stalled(t_s, remaining);
        let violation = c1_active || c2_active.iter().any(|&a| a) || caught || stalled;
        self.status.message = match (fine, violation) {
            (true, _) => "fine phase: targets fixed at S_d".into(),
            (false, true) => "path-set tracking with constraint adjustment".into(),
            (false, false) => "path-set tracking".into(),
        };
        if self
            .stuck
            .update(t_s, violation, remaining, c.stuck_repeats)
        {
            self.stuck_events += 1;
            self.status.stuck_events = self.stuck_events;
            events.push(Event::Stuck {
                count: self.stuck_events,
                tau: o.tau_pivot,
            });
            match self.start_ee_path(t_s, input, &jd, fine) {
                Ok(paths) => {
                    events.push(Event::EePathPlanned { paths });
                    self.phase = Phase::EePath;
                    self.status.activation = [false, true, false];
                    self.status.message = "stuck: tracking the end-effector path σ_EE".into();
                    let mut task = DVector::zeros(input.r.len());
                    for (a, tr) in self.ee_paths.iter_mut().enumerate() {
                        let v = tr.velocity(Point::new(input.r[2 * a], input.r[2 * a + 1]));
                        task[2 * a] = v.x;
                        task[2 * a + 1] = v.y;
                    }
                    let v = combine(&c2, &off, &off, &task);
                    return self.moving(frame, &v, events);
                }
                Err(e) => {
                    events.push(Event::EePathFailed {
                        reason: e.to_string(),
                    });
                }
            }
        }
        self.moving(frame, &v, events)
    }

    /// How far the tracking targets lead τ_e,p, in τ ([`PathSetTracker::lead_tau`]): the
    /// paper's ξ inside a risky segment; elsewhere as far as the bends of the path set
    /// allow, up to the lead at which K_S · lead reaches `max_ee_speed_px_s`, and no
    /// farther than lets the object (its observed clearance d(O,E), `object_px`) take
    /// [`C1_REACTION_PERIODS`] control periods to close its room beyond c₁.
    ///
    /// The bends' room is the feedback paths' clearance beyond c₁, less how much closer to
    /// the obstacles the object's body is than its nearest feedback point (`s`, now): a body
    /// the feedback points do not follow (a sheet hanging below a single point) cuts a bend
    /// as the points' chord does, and it does so nearer the obstacle.
    fn lead_tau(&self, s: &[Point], object_px: Option<f64>) -> f64 {
        let c = &self.cfg.control;
        let c1 = self.cfg.constraints.do_obstacle_px;
        let reaction_s = C1_REACTION_PERIODS * self.cfg.nominal_dt();
        let object_room = object_px.map_or(f64::INFINITY, |d| (d - c1) / (c.k_s * reaction_s));
        let points_px = s
            .iter()
            .map(|&p| self.cfg.scene.clearance(p).0)
            .fold(f64::INFINITY, f64::min);
        let body_px = object_px.map_or(0.0, |d| (points_px - d).max(0.0));
        match &self.tracker {
            Some(t) if self.in_risk.is_none() => t.lead_tau(
                &self.cfg.scene,
                c.xi,
                c1 + body_px,
                (c.max_ee_speed_px_s / c.k_s).min(object_room),
            ),
            _ => c.xi,
        }
    }

    /// Whether path-set tracking has made no progress for [`TRACKING_STALL_S`]: the
    /// remaining arc length `remaining_px` has not fallen by STUCK_PROGRESS_PX since the
    /// mark, which every such fall (and every reset of the stuck detector) moves to now.
    fn tracking_stalled(&mut self, t_s: f64, remaining_px: f64) -> bool {
        match self.progress_mark {
            Some((t0, r0)) if r0 - remaining_px < crate::stuck::STUCK_PROGRESS_PX => {
                t_s - t0 >= TRACKING_STALL_S
            }
            _ => {
                self.progress_mark = Some((t_s, remaining_px));
                false
            }
        }
    }

    fn pivot_len(&self) -> f64 {
        self.tracker
            .as_ref()
            .map_or(1.0, |t| t.pivot_path().length())
            .max(1e-9)
    }

    /// Status fields of the path-set tracker and W; risky-segment entry/exit events.
    fn update_risk_status(&mut self, o: &TrackingOutput, events: &mut Vec<Event>) {
        self.status.tau_pivot = o.tau_pivot;
        self.status.pivot_error_px = o.pivot_error_px;
        self.status.tracking_error_px = o.tracking_error_px;
        let now = self.risky.iter().position(|w| w.contains(o.tau_pivot));
        if now != self.in_risk {
            if let Some(k) = self.in_risk {
                events.push(Event::RiskySegmentLeft {
                    passage: self.risky[k].passage,
                    tau: o.tau_pivot,
                });
            }
            if let Some(k) = now {
                events.push(Event::RiskySegmentEntered {
                    passage: self.risky[k].passage,
                    tau: o.tau_pivot,
                });
            }
            self.in_risk = now;
        }
        self.status.in_risky_segment = now.is_some();
        if let Some(t) = &self.tracker {
            self.status.local_path_width_px =
                local_path_width(&self.cfg.scene, t.pivot_path(), o.tau_pivot);
        }
    }

    /// Plans σ_EE for every arm: the pivot's target q on σ_p (at least [`EE_AHEAD_PX`] ahead,
    /// beyond the current risky segment, out of the collision region; S_d,p in the fine
    /// phase), the end-effector shift Δr = J_d,p⁺ (q − s_p), then a clearance-keeping path from
    /// each r_a to r_a + Δr_a.
    fn start_ee_path(
        &mut self,
        t_s: f64,
        input: &Input,
        jd: &DMatrix<f64>,
        fine: bool,
    ) -> Result<Vec<Path>, RegulationError> {
        let tracker = self
            .tracker
            .as_ref()
            .ok_or_else(|| RegulationError::EePath("no plan".into()))?;
        let p = tracker.pivot();
        let sp = input.s[p];
        let path = tracker.pivot_path();
        let len = path.length().max(1e-9);
        let tau = tracker.tau();
        let (q, tt) = if fine {
            (tracker.sd()[p], 1.0)
        } else {
            let mut tt = (tau + EE_AHEAD_PX / len).min(1.0);
            if let Some(w) = risky_at(&self.risky, tau) {
                tt = tt.max((w.tau_hi + EE_BEYOND_RISK_PX / len).min(1.0));
            }
            let need = self.cfg.constraints.do_obstacle_px + EE_TARGET_CLEARANCE_MARGIN_PX;
            while tt < 1.0 && self.cfg.scene.clearance(path.point_at(tt)).0 < need {
                tt = (tt + EE_TARGET_SCAN_PX / len).min(1.0);
            }
            (path.point_at(tt), tt)
        };
        self.ee_tau_target = tt;
        let d = q - sp;
        let n_arms = self.cfg.arms.len();
        let rows = jd.rows(2 * p, 2).into_owned();
        let mut shift: Vec<Point> = match damped_pinv(&rows, PINV_DAMPING) {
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
            shift = vec![d; n_arms];
        }
        let mut trackers = Vec::with_capacity(n_arms);
        for (a, sh) in shift.iter().enumerate() {
            let r = Point::new(input.r[2 * a], input.r[2 * a + 1]);
            // the object goes along: σ_EE avoids dragging its silhouette (carried rigidly
            // with the end-effector, a first-order guess) into obstacles where a detour can
            // (module docs of ee_path)
            let others: Vec<Point> = (0..n_arms)
                .filter(|&b| b != a)
                .map(|b| Point::new(input.r[2 * b], input.r[2 * b + 1]))
                .collect();
            let carried = Carried::new(
                &input.contour,
                r,
                &others,
                self.cfg.constraints.do_obstacle_px,
            );
            let path = plan_ee_path_carrying(
                &self.cfg.scene,
                r,
                r + *sh,
                self.cfg.constraints.ee_obstacle_px,
                carried.as_ref(),
            )?;
            trackers.push(EePathTracker::new(path));
        }
        let budget = trackers
            .iter()
            .map(EePathTracker::time_budget_s)
            .fold(0.0, f64::max);
        self.ee_deadline_s = t_s + budget;
        self.ee_progress = (t_s, 0.0);
        let paths = trackers.iter().map(|t| t.path().clone()).collect();
        self.ee_paths = trackers;
        Ok(paths)
    }

    /// Whether σ_EE tracking ends at this step, and how.
    fn ee_path_exit(&self, t_s: f64, input: &Input) -> Option<EePathEnd> {
        let all_reached = self
            .ee_paths
            .iter()
            .enumerate()
            .all(|(a, tr)| tr.reached(Point::new(input.r[2 * a], input.r[2 * a + 1])));
        if all_reached {
            return Some(EePathEnd::Reached);
        }
        if let Some(t) = &self.tracker {
            if !t.is_fine() {
                let sp = input.s[t.pivot()];
                let (tp, _, dist) = t
                    .pivot_path()
                    .project_window(sp, t.tau(), self.ee_tau_target);
                if tp >= self.ee_tau_target - 1e-9 && dist <= PIVOT_ON_PATH_PX {
                    return Some(EePathEnd::PivotPassed);
                }
            }
        }
        if t_s >= self.ee_deadline_s {
            return Some(EePathEnd::TimedOut);
        }
        (t_s - self.ee_progress.0 >= EE_STALL_S).then_some(EePathEnd::Stalled)
    }
}
