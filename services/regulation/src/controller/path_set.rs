//! One control step of the tracking phases: path-set tracking with the constraints switched
//! on and off (eq. 26–31), the fine phase, the baseline (eq. 34), and the hand-over to and
//! from σ_EE on stuck events.

use super::input::Input;
use super::sigma_ee::EeEpisode;
use super::TRACKING_STALL_S;
use super::{Event, Mode, Regulator, StepOutput, C1_REACTION_PERIODS, STUCK_CONTACT_PX};
use crate::baseline::baseline_velocity;
use crate::constraints::{c1_term, c2_term, c3_term, combine, saturate, ConstraintTerm};
use crate::jacobian::{damped_pinv, PINV_DAMPING};
use crate::risk::local_path_width;
use crate::tracking::{PathSetTracker, TrackingOutput, TAU_WINDOW_AHEAD_PX};
use dom_proto::msg::{EeClearance, PerceptionState, Phase};
use dom_proto::Point;
use nalgebra::{DMatrix, DVector};

/// What one control step works from.
pub(super) struct Step<'a> {
    /// Time of the state, s.
    pub t_s: f64,
    /// Time since the last step, s.
    pub dt: f64,
    pub state: &'a PerceptionState,
    pub input: &'a Input,
    /// J_d as it stands at this step.
    pub jd: DMatrix<f64>,
    /// c₂'s term and which arms it is active for.
    pub c2: (ConstraintTerm, Vec<bool>),
    /// The arms' top speed, px/s (`control.max_ee_speed_px_s`).
    pub max_speed: f64,
}

impl Step<'_> {
    fn frame(&self) -> u64 {
        self.state.frame
    }
    fn off(&self) -> ConstraintTerm {
        ConstraintTerm::inactive(self.input.r.len())
    }
    /// The constraints over the task velocity (eq. 31: c₂ over c₁ over c₃), with the task
    /// first limited to the top speed: the command is scaled back to that speed in the end,
    /// and a task asking for several times more would otherwise scale the constraints' own
    /// velocities down with it (c₂ backing an arm out of an obstacle's way at a fraction of
    /// what it asks).
    fn combine(
        &self,
        c1: &ConstraintTerm,
        c3: &ConstraintTerm,
        task: &DVector<f64>,
    ) -> DVector<f64> {
        combine(&self.c2.0, c1, c3, &saturate(task, self.max_speed))
    }
}

impl Regulator {
    /// One step of a tracking phase (`Tracking`, `EePath`, `Fine`, or the baseline).
    pub(super) fn control(
        &mut self,
        t_s: f64,
        dt: f64,
        state: &PerceptionState,
        input: &Input,
        mut events: Vec<Event>,
    ) -> StepOutput {
        let Some(jd) = self.jd.as_ref().map(|j| j.matrix().clone()) else {
            self.status.message = "no deformation Jacobian".into();
            return self.hold(state.frame, events, None);
        };
        let c2 = self.c2_constraint(input);
        let st = Step {
            t_s,
            dt,
            state,
            input,
            jd,
            c2,
            max_speed: self.cfg.control.max_ee_speed_px_s,
        };
        // Path-set bookkeeping (also for the baseline's status when a plan exists).
        let lead = self.lead_tau(
            &input.s,
            state.object_clearance.as_ref().map(|o| o.distance_px),
        );
        let radius = self.cfg.control.pivot_radius_px;
        let trk = self
            .tracker
            .as_mut()
            .map(|t| t.update(&input.s, lead, radius));
        if let Some(o) = &trk {
            self.update_risk_status(o, &mut events);
        }
        self.status.feature_error = self.feature_error(&input.ey);
        if self.succeeded(&input.ey, state) {
            self.mode = Mode::Ended(Phase::Succeeded);
            self.status.message = "targets reached within tolerance".into();
            events.push(Event::Succeeded);
            return self.hold(st.frame(), events, None);
        }
        if self.cfg.control.controller.is_baseline() {
            return self.baseline_step(&st, events);
        }
        let Some(mut o) = trk else {
            self.status.message = "no plan".into();
            return self.hold(st.frame(), events, None);
        };
        let fine = self.tracker.as_ref().is_some_and(PathSetTracker::is_fine);
        if o.fine_entered {
            events.push(Event::FineEntered { tau: o.tau_pivot });
            // Progress is measured differently from now on (pivot error, not arc length).
            self.stuck.reset();
            self.progress_mark = None;
            if matches!(self.mode, Mode::Tracking) {
                self.mode = Mode::Fine;
            }
        }
        if matches!(self.mode, Mode::EePath(_)) {
            if let Some(v) = self.ee_path_step(&st, fine, &mut events) {
                return self.moving(st.frame(), &v, Some(&st.c2.0), events);
            }
            // Tracking resumes from the pivot's new place on σ_p.
            if let Some(t) = self.tracker.as_mut() {
                o = t.update(&input.s, lead, radius);
            }
            self.update_risk_status(&o, &mut events);
        }
        self.path_set_step(&st, &o, fine, events)
    }

    /// c₂ (Table I) on every grasping arm, from [`Regulator::c2_activation_px`].
    fn c2_constraint(&self, input: &Input) -> (ConstraintTerm, Vec<bool>) {
        let ee_refs: Vec<&EeClearance> = input.ee.iter().collect();
        c2_term(&ee_refs, self.c2_activation_px(), self.cfg.control.k_c2)
    }

    /// The end-effector clearance below which c₂ acts, px: its threshold plus the distance an
    /// end-effector covers in one nominal control period at full speed.
    pub(super) fn c2_activation_px(&self) -> f64 {
        dom_proto::scenario::derive::c2_activation_px(&self.cfg.constraints, &self.cfg.control)
    }

    /// The baseline's step: eq. (34) with c₂ enforced.
    fn baseline_step(&mut self, st: &Step, events: Vec<Event>) -> StepOutput {
        let k_f = self.cfg.control.k_f;
        let i = st.input;
        let Some(v_b) = baseline_velocity(&i.jy, &st.jd, &i.ey, &self.weights, k_f) else {
            self.status.message = "baseline: J_y J_d has no pseudo-inverse".into();
            return self.hold(st.frame(), events, None);
        };
        let off = st.off();
        let v = st.combine(&off, &off, &v_b);
        tracing::debug!(
            frame = st.frame(),
            v_b = ?v_b.as_slice(),
            c2 = ?st.c2.0.velocity.as_slice(),
            v = ?v.as_slice(),
            "baseline control"
        );
        self.status.activation = [false, true, false];
        self.status.message = "baseline deformation control (eq. 34), c₂ enforced".into();
        self.moving(st.frame(), &v, Some(&st.c2.0), events)
    }

    /// One step of σ_EE: the arms' velocity along their paths (c₂ on top), or `None` when
    /// the episode ends at this step, after which the mode is `Tracking` (`Fine` when
    /// `fine`) with the tracker re-projected past the episode's target.
    fn ee_path_step(
        &mut self,
        st: &Step,
        fine: bool,
        events: &mut Vec<Event>,
    ) -> Option<DVector<f64>> {
        self.status.activation = [false, true, false];
        let Mode::EePath(ep) = &mut self.mode else {
            return None;
        };
        ep.record_headway(st.t_s);
        let Some(how) = ep.exit(st.t_s, st.input, self.tracker.as_ref()) else {
            let task = ep.carrot(st.input);
            let off = st.off();
            self.relaxed_s += st.dt;
            self.status.message = "tracking the end-effector path σ_EE".into();
            return Some(st.combine(&off, &off, &task));
        };
        events.push(Event::EePathEnded { how });
        let hi = ep.tau_target + TAU_WINDOW_AHEAD_PX / self.pivot_len();
        if let Some(t) = self.tracker.as_mut() {
            let sp = st.input.s[t.pivot()];
            t.reproject_forward(sp, hi);
        }
        self.stuck.reset();
        self.progress_mark = None;
        self.mode = if fine { Mode::Fine } else { Mode::Tracking };
        events.push(Event::TrackingStarted);
        None
    }

    /// Path-set tracking (the fine phase's feature law once the pivot is near s_d,p) with
    /// c₁, c₂ and c₃ as the activation vector says; on a stuck event, σ_EE.
    fn path_set_step(
        &mut self,
        st: &Step,
        o: &TrackingOutput,
        fine: bool,
        mut events: Vec<Event>,
    ) -> StepOutput {
        let c = self.cfg.control.clone();
        let a1 = self.in_risk.is_none();
        let a3 = fine;
        if !a1 {
            self.relaxed_s += st.dt;
        }
        self.status.activation = [a1, true, a3];
        let Some(pinv) = damped_pinv(&st.jd, PINV_DAMPING) else {
            self.status.message = "J_d has no pseudo-inverse".into();
            return self.hold(st.frame(), events, None);
        };
        let i = st.input;
        // the fine phase converges the task's features y themselves (module docs, "The
        // fine phase"); before it, the path set
        let fine_v = fine
            .then(|| baseline_velocity(&i.jy, &st.jd, &i.ey, &self.weights, c.k_s))
            .flatten();
        let v_s = fine_v.unwrap_or_else(|| -(pinv * &o.error) * c.k_s);
        let (c1, c1_active) = self.c1_constraint(st, a1);
        let c3 = if a3 {
            c3_term(
                &st.jd,
                &i.jh,
                &st.state.h,
                &st.state.h_lo,
                &st.state.h_hi,
                c.k_c3,
            )
        } else {
            st.off()
        };
        let v = st.combine(&c1, &c3, &v_s);
        tracing::debug!(
            frame = st.frame(),
            error = ?o.error.as_slice(),
            jd = ?st.jd.as_slice(),
            v_s = ?v_s.as_slice(),
            v = ?v.as_slice(),
            c1_active,
            c2_active = ?st.c2.1,
            "path-set control"
        );
        let remaining = self.remaining(o, fine);
        // evaluated on every step: it moves the progress mark
        let stalled = self.stalled(st, a1, fine, remaining);
        let violation = c1_active || st.c2.1.iter().any(|&a| a) || stalled;
        self.status.message = match (fine, violation) {
            (true, _) => "fine phase: targets fixed at S_d".into(),
            (false, true) => "path-set tracking with constraint adjustment".into(),
            (false, false) => "path-set tracking".into(),
        };
        if !self
            .stuck
            .update(st.t_s, violation, remaining, c.stuck_repeats)
        {
            return self.moving(st.frame(), &v, Some(&st.c2.0), events);
        }
        self.stuck_events += 1;
        self.status.stuck_events = self.stuck_events;
        events.push(Event::Stuck {
            count: self.stuck_events,
            tau: o.tau_pivot,
        });
        match self.start_ee_path(st.t_s, i, &st.jd, fine) {
            Ok(ep) => self.enter_ee_path(st, ep, events),
            Err(e) => {
                events.push(Event::EePathFailed {
                    reason: e.to_string(),
                });
                self.moving(st.frame(), &v, Some(&st.c2.0), events)
            }
        }
    }

    /// σ_EE starts: the mode becomes `EePath` and the arms move along their paths at once.
    fn enter_ee_path(
        &mut self,
        st: &Step,
        mut ep: EeEpisode,
        mut events: Vec<Event>,
    ) -> StepOutput {
        events.push(Event::EePathPlanned {
            paths: ep.paths.iter().map(|t| t.path().clone()).collect(),
        });
        self.status.activation = [false, true, false];
        self.status.message = "stuck: tracking the end-effector path σ_EE".into();
        let task = ep.carrot(st.input);
        self.mode = Mode::EePath(ep);
        let off = st.off();
        let v = st.combine(&off, &off, &task);
        self.moving(st.frame(), &v, Some(&st.c2.0), events)
    }

    /// c₁ (Table I) on the feedback point nearest an obstacle, when a₁ is set and the
    /// object is within do_obstacle_px; whether it is active.
    fn c1_constraint(&self, st: &Step, a1: bool) -> (ConstraintTerm, bool) {
        let term = match (&st.state.object_clearance, a1) {
            (Some(oc), true) if oc.distance_px < self.cfg.constraints.do_obstacle_px => self
                .jd
                .as_ref()
                .and_then(|j| j.point_rows(oc.nearest_feedback))
                .and_then(|rows| {
                    c1_term(
                        &rows,
                        oc,
                        st.input.s[oc.nearest_feedback],
                        self.cfg.control.k_c1,
                    )
                }),
            _ => None,
        };
        match term {
            Some(t) => (t, true),
            None => (st.off(), false),
        }
    }

    /// Stuck-detection violations besides the constraints: inside a risky segment (c₁
    /// relaxed, `a1` unset) an object pressed against an obstacle (caught on a passage's
    /// edge: the arms may be stalled at its pull limit with τ frozen), and, before the fine
    /// phase, tracking without progress for [`TRACKING_STALL_S`].
    fn stalled(&mut self, st: &Step, a1: bool, fine: bool, remaining_px: f64) -> bool {
        let caught = !a1
            && st
                .state
                .object_clearance
                .as_ref()
                .is_some_and(|oc| oc.distance_px <= STUCK_CONTACT_PX);
        let stalled = !fine && self.tracking_stalled(st.t_s, remaining_px);
        caught || stalled
    }

    /// What is left to go: the pivot's error in the fine phase, the remaining arc length of
    /// σ_p before it, px.
    fn remaining(&self, o: &TrackingOutput, fine: bool) -> f64 {
        if fine {
            o.pivot_error_px
        } else {
            self.tracker
                .as_ref()
                .map_or(0.0, PathSetTracker::remaining_px)
        }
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
    pub(super) fn lead_tau(&self, s: &[Point], object_px: Option<f64>) -> f64 {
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
}
