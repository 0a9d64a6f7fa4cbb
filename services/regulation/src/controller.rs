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
//! W), with c₁, c₂ and c₃ combined on top as before.

mod input;
mod path_set;
mod sigma_ee;

use crate::baseline::feature_weights;
use crate::config::RegulatorConfig;
use crate::error::RegulationError;
use crate::jacobian::{Exploration, JacobianEstimate, BROYDEN_MIN_STEP_PX};
use crate::risk::{c1_infeasible_segments, risky_segments, RiskySegment};
use crate::stuck::StuckDetector;
use crate::tracking::PathSetTracker;
use dom_proto::features::FeatureMap;
use dom_proto::msg::{
    ArmVelocity, PerceptionState, Phase, RegulationStatus, TaskPlan, VelocityCommand,
};
use dom_proto::scenario::{ControllerKind, Departure};
use dom_proto::wire::Message;
use dom_proto::{Path, Point};
use input::{stack, Input};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use sigma_ee::EeEpisode;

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

/// A motion between two states: (Δr, ΔS), px.
type Motion = (DVector<f64>, DVector<f64>);

/// The regulator's phase with the state that only it has.
#[derive(Clone, Debug)]
enum Mode {
    /// Waiting for the first perception state.
    Idle,
    /// Exploratory motions identifying J_d.
    Exploring(Exploration),
    /// J_d identified, no plan yet: holding.
    Planning,
    /// Path-set (or baseline) tracking.
    Tracking,
    /// The pivot is near s_d,p: driving y itself, c₃ imposed.
    Fine,
    /// Tracking σ_EE after a stuck event.
    EePath(EeEpisode),
    /// Held on request; resumes into the mode it interrupted.
    Paused(Box<Mode>),
    /// The task has ended (`Succeeded`, `Failed`, `TimedOut` or `Stopped`).
    Ended(Phase),
}

impl Mode {
    fn phase(&self) -> Phase {
        match self {
            Mode::Idle => Phase::Idle,
            Mode::Exploring(_) => Phase::Exploring,
            Mode::Planning => Phase::Planning,
            Mode::Tracking => Phase::Tracking,
            Mode::Fine => Phase::Fine,
            Mode::EePath(_) => Phase::EePath,
            Mode::Paused(_) => Phase::Paused,
            Mode::Ended(p) => *p,
        }
    }

    /// Whether a new plan puts this mode back into `Tracking`.
    fn takes_plan(&self) -> bool {
        matches!(
            self,
            Mode::Planning | Mode::Tracking | Mode::EePath(_) | Mode::Fine
        )
    }
}

/// The §V controller as a state machine. See the module docs for the phases.
#[derive(Clone, Debug)]
pub struct Regulator {
    cfg: RegulatorConfig,
    fmap: FeatureMap,
    /// Row weights of e_y for the feature laws (baseline and fine phase), by tolerance.
    weights: DVector<f64>,
    mode: Mode,
    plan: Option<TaskPlan>,
    tracker: Option<PathSetTracker>,
    risky: Vec<RiskySegment>,
    /// The risky segment τ_e,p is in, as an index into `risky`.
    in_risk: Option<usize>,
    jd: Option<JacobianEstimate>,
    explore_attempts: u32,
    /// (S, r) of the last fresh state.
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
    /// Time spent with c₁ relaxed (risky segments and σ_EE), s.
    relaxed_s: f64,
    /// Events of calls between steps, reported with the next step.
    pending: Vec<Event>,
    status: RegulationStatus,
}

impl Regulator {
    /// A regulator in `Idle`. Fails when the configuration does not validate
    /// ([`RegulatorConfig::validate`]).
    pub fn new(cfg: RegulatorConfig) -> Result<Regulator, RegulationError> {
        let fmap = cfg.validate()?;
        let unweighted = match cfg.control.controller {
            // eq. (34) as written: every row of e_y as it comes
            ControllerKind::BaselinePaper => true,
            ControllerKind::Pathset => !cfg.control.on(Departure::WeightedFine),
            ControllerKind::Baseline => false,
        };
        let weights = if unweighted {
            DVector::from_element(fmap.dim(), 1.0)
        } else {
            feature_weights(fmap.terms(), cfg.run.tolerance_px, cfg.run.tolerance_deg)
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
            mode: Mode::Idle,
            plan: None,
            tracker: None,
            risky: Vec::new(),
            in_risk: None,
            jd: None,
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
            pending: Vec::new(),
            status,
        })
    }

    /// The current phase.
    pub fn phase(&self) -> Phase {
        self.mode.phase()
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
    /// σ_EE of each arm while in `EePath` (or paused from it); empty otherwise.
    pub fn ee_paths(&self) -> Vec<&Path> {
        let episode = match &self.mode {
            Mode::EePath(ep) => Some(ep),
            Mode::Paused(from) => match from.as_ref() {
                Mode::EePath(ep) => Some(ep),
                _ => None,
            },
            _ => None,
        };
        episode.map_or_else(Vec::new, |ep| ep.paths.iter().map(|t| t.path()).collect())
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
        if self.phase().is_final() {
            return Err(RegulationError::WrongPhase {
                phase: self.phase(),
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
        if self.cfg.control.on(Departure::C1InfeasibleRisk) {
            self.risky.extend(c1_infeasible_segments(
                &plan,
                &self.cfg.scene,
                self.cfg.constraints.do_obstacle_px,
            ));
        }
        self.pending.push(Event::PlanAccepted {
            risky_segments: self.risky.len(),
        });
        self.plan = Some(plan);
        self.tracker = Some(tracker);
        self.in_risk = None;
        self.stuck.reset();
        self.progress_mark = None;
        match &mut self.mode {
            m if m.takes_plan() => {
                *m = Mode::Tracking;
                self.pending.push(Event::TrackingStarted);
                self.status.message = "path set accepted: tracking".into();
            }
            Mode::Paused(from) if from.takes_plan() => **from = Mode::Tracking,
            _ => {}
        }
        self.sync_status();
        Ok(())
    }

    /// Holds the arms (zero velocity, `hold`) until [`Regulator::resume`]. Ignored once the
    /// task has ended.
    pub fn pause(&mut self, reason: &str) {
        if self.phase().is_final() {
            return;
        }
        if !matches!(self.mode, Mode::Paused(_)) {
            let from = std::mem::replace(&mut self.mode, Mode::Idle);
            self.mode = Mode::Paused(Box::new(from));
        }
        self.status.message = format!("paused: {reason}");
        self.pending.push(Event::Paused {
            reason: reason.to_string(),
        });
        self.sync_status();
    }

    /// Returns to the phase the pause interrupted. Ignored unless paused.
    pub fn resume(&mut self) {
        if !matches!(self.mode, Mode::Paused(_)) {
            return;
        }
        if let Mode::Paused(from) = std::mem::replace(&mut self.mode, Mode::Idle) {
            self.mode = *from;
        }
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
        if self.phase().is_final() {
            return;
        }
        self.mode = Mode::Ended(Phase::Failed);
        self.status.message = format!("failed: {reason}");
        self.pending.push(Event::Failed {
            reason: reason.to_string(),
        });
        self.sync_status();
    }

    /// Ends the task (`Stopped`). Ignored once the task has ended.
    pub fn stop(&mut self) {
        if self.phase().is_final() {
            return;
        }
        self.mode = Mode::Ended(Phase::Stopped);
        self.status.message = "stopped on request".into();
        self.pending.push(Event::Stopped);
        self.sync_status();
    }

    /// Processes one perception state taken at time `t_s` (s, any origin, non-decreasing).
    ///
    /// Never panics on input: a state with wrong sizes, unknown ids, a missing arm or
    /// non-finite numbers, or a time running backwards, is refused with a hold command and
    /// `error` set (the phase does not change). Once the task has ended every step holds.
    pub fn step(&mut self, t_s: f64, state: &PerceptionState) -> StepOutput {
        let mut events = std::mem::take(&mut self.pending);
        let frame = state.frame;
        if self.phase().is_final() {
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
        let (dt, delta) = self.advance_clock(t_s, frame, &input);
        let t0 = self.t_start.unwrap_or(t_s);
        if t_s - t0 >= self.cfg.run.duration_s {
            self.mode = Mode::Ended(Phase::TimedOut);
            self.status.message = format!("time limit of {} s reached", self.cfg.run.duration_s);
            events.push(Event::TimedOut);
            return self.hold(frame, events, None);
        }
        match self.mode {
            Mode::Paused(_) => return self.hold(frame, events, None),
            Mode::Idle => {
                events.push(Event::Started);
                self.start_exploration();
            }
            _ => {}
        }
        if matches!(self.mode, Mode::Exploring(_)) {
            if let Some(out) = self.explore(frame, delta, &mut events) {
                return out;
            }
        } else {
            self.broyden(&input);
        }
        if matches!(self.mode, Mode::Planning) {
            self.status.message = "waiting for the plan".into();
            return self.hold(frame, events, None);
        }
        self.control(t_s, dt, state, &input, events)
    }

    /// Takes the step's time and end-effector positions: returns the time since the last
    /// step (the nominal period on the first) and, when this state and the last are fresh,
    /// the motion (Δr, ΔS) between them.
    fn advance_clock(&mut self, t_s: f64, frame: u64, input: &Input) -> (f64, Option<Motion>) {
        let dt = self
            .t_last
            .map(|l| t_s - l)
            .filter(|d| *d > 0.0)
            .unwrap_or_else(|| self.cfg.nominal_dt());
        self.t_last = Some(t_s);
        self.r_now = Some(input.r.clone());
        self.t_start.get_or_insert(t_s);
        self.status.frame = frame;
        let prev = if input.fresh {
            self.last.replace((input.s.clone(), input.r.clone()))
        } else {
            self.last = None;
            None
        };
        let delta = prev.map(|(s, r)| (&input.r - r, stack(&input.s) - stack(&s)));
        (dt, delta)
    }

    fn start_exploration(&mut self) {
        self.explore_attempts += 1;
        self.mode = Mode::Exploring(Exploration::new(
            self.cfg.arms.len(),
            self.cfg.control.explore_px,
            self.cfg.nominal_dt(),
            self.cfg.control.max_ee_speed_px_s,
        ));
        self.status.message = "exploring to initialise the deformation Jacobian".into();
    }

    /// One step of exploration: the next exploratory motion, or, once they are done, J_d
    /// from their samples and the next phase (`Tracking` when a plan is there or none is
    /// needed, else `Planning`). A failed identification is retried up to
    /// [`EXPLORE_MAX_ATTEMPTS`] times in all, then the task fails. Returns the step's
    /// output unless control goes on in this step.
    fn explore(
        &mut self,
        frame: u64,
        delta: Option<Motion>,
        events: &mut Vec<Event>,
    ) -> Option<StepOutput> {
        let Mode::Exploring(ex) = &mut self.mode else {
            return None;
        };
        if let Some((dr, ds)) = delta {
            ex.record(dr, ds);
        }
        if let Some(v) = ex.next_velocity() {
            return Some(self.moving(frame, &v, None, std::mem::take(events)));
        }
        let samples = ex.samples().to_vec();
        let k2 = 2 * self.cfg.ids.len();
        let a2 = 2 * self.cfg.arms.len();
        let c = &self.cfg.control;
        match JacobianEstimate::from_samples(
            &samples,
            k2,
            a2,
            c.broyden_rate,
            self.cfg.jd_prior.as_ref(),
        ) {
            Ok(j) => {
                self.jd = Some(j);
                events.push(Event::ExplorationDone {
                    samples: samples.len(),
                });
                if self.cfg.control.controller.is_baseline() || self.tracker.is_some() {
                    self.mode = Mode::Tracking;
                    events.push(Event::TrackingStarted);
                    return None;
                }
                self.mode = Mode::Planning;
                self.status.message = "waiting for the plan".into();
                events.push(Event::PlanNeeded);
                Some(self.hold(frame, std::mem::take(events), None))
            }
            Err(e) => {
                events.push(Event::ExplorationFailed {
                    reason: e.to_string(),
                });
                if self.explore_attempts < EXPLORE_MAX_ATTEMPTS {
                    self.start_exploration();
                    let v = match &mut self.mode {
                        Mode::Exploring(ex) => ex.next_velocity(),
                        _ => None,
                    }
                    .unwrap_or_else(|| DVector::zeros(a2));
                    return Some(self.moving(frame, &v, None, std::mem::take(events)));
                }
                self.mode = Mode::Ended(Phase::Failed);
                self.status.message = e.to_string();
                events.push(Event::Failed {
                    reason: e.to_string(),
                });
                Some(self.hold(frame, std::mem::take(events), None))
            }
        }
    }

    /// Broyden's update of J_d on the motion accumulated since the last update (a stale
    /// state restarts the accumulation: its S is a held value).
    fn broyden(&mut self, input: &Input) {
        let Some(j) = self.jd.as_mut() else {
            return;
        };
        match (&self.broyden_anchor, input.fresh) {
            (_, false) => self.broyden_anchor = None,
            (None, true) => self.broyden_anchor = Some((input.s.clone(), input.r.clone())),
            (Some((s_a, r_a)), true) => {
                let dr = &input.r - r_a;
                if dr.norm() >= BROYDEN_MIN_STEP_PX {
                    let ds = stack(&input.s) - stack(s_a);
                    j.broyden_update(&dr, &ds);
                    self.broyden_anchor = Some((input.s.clone(), input.r.clone()));
                }
            }
        }
    }

    /// A hold command (zero velocities, `hold` set) for `frame`.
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

    /// A velocity command for `frame` from the stacked velocity `v`, px/s, after the stretch
    /// guard, c₂'s guards again (`c2`: what the stretch guard adds must not take an arm
    /// towards an obstacle either) and the speed limit (a uniform scaling, which keeps both).
    fn moving(
        &mut self,
        frame: u64,
        v: &DVector<f64>,
        c2: Option<&crate::constraints::ConstraintTerm>,
        events: Vec<Event>,
    ) -> StepOutput {
        let guard = self.cfg.control.on(Departure::StretchGuard);
        let v = match (&self.r_now, self.cfg.grasp_rest_px) {
            (Some(r), Some(rest)) if guard => crate::constraints::stretch_guard(v, r, rest),
            _ => v.clone(),
        };
        let v = match c2 {
            Some(t) => t.project(&v),
            None => v,
        };
        let v = crate::constraints::saturate(&v, self.cfg.control.max_ee_speed_px_s);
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
        self.status.phase = self.mode.phase();
        self.status.relaxed_s = self.relaxed_s;
        self.status.stuck_events = self.stuck_events;
    }
}
