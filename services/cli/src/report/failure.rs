//! Why a run failed: `failure: {kind, at_s, detail}` in report.json, from what regulation
//! reported during the run and from the truth error over time.

use dom_proto::msg::{EePathEnd, Phase, RegulationStatus};
use serde::Serialize;

/// Without a truth error this much below its best so far for this long, a run makes no
/// progress, s.
pub const NO_PROGRESS_S: f64 = 10.0;

/// The truth error has to fall by this fraction of the tolerance to count as progress.
pub const PROGRESS_FRACTION: f64 = 0.5;

/// A stall this long anywhere in a run that timed out is its failure, even if the run
/// moved again later, s.
pub const LONG_STALL_S: f64 = 20.0;

/// What kind of failure.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FailureKind {
    /// Refused before anything moved: the task cannot work (see the `feasible` module).
    Infeasible,
    /// No plan: target determination, the pivot plan or the path set failed.
    Planning,
    /// The deformation Jacobian could not be identified.
    Exploration,
    /// Stuck events and local end-effector paths, with no progress toward the target.
    StuckWithoutProgress,
    /// Most σ_EE episodes were given up because the arms could not follow them.
    EePathStalled,
    /// The fine phase ran until the time limit without reaching the tolerance.
    FineNotConverging,
    /// No progress toward the target and no stuck event either.
    NoProgress,
    /// Still making progress when the time limit came.
    TimeLimit,
    /// An arm faulted or was in e-stop, and the task was paused until the end.
    ArmFault,
    /// Stopped on request.
    Stopped,
    /// A service failed or went silent.
    ServiceError,
    /// Regulation declared success, but the true error is outside the tolerance.
    OutsideTolerance,
}

/// report.json's `failure`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Failure {
    pub kind: FailureKind,
    /// Sim time the failure is dated at (when it began, where that is known), s.
    pub at_s: f64,
    pub detail: String,
}

/// What a run did, as far as its failure is concerned.
#[derive(Clone, Debug, Default)]
pub struct FailureLog {
    /// The last phase other than `Paused` and the final ones, and when it began, s.
    active: Option<(Phase, f64)>,
    /// The last status's phase and message, and when it arrived.
    last: Option<(Phase, String, f64)>,
    /// When the last pause began, and why.
    paused: Option<(f64, String)>,
    ee_ends: Vec<EePathEnd>,
    /// (best truth error so far, when the error last fell by PROGRESS_FRACTION · tolerance).
    progress: Option<(f64, f64)>,
    /// The longest stretch without progress: (start, length), s.
    longest_stall: (f64, f64),
    stuck_events: u32,
    /// When the fine phase began, s: the first `Fine` status since the last `Tracking` one
    /// (σ_EE episodes from the fine phase return to it, so they do not end it).
    fine_since: Option<f64>,
    /// σ_EE episodes that ended since the fine phase began.
    ee_ends_in_fine: u32,
}

impl FailureLog {
    /// A regulation status at sim time `t_s`.
    pub fn on_status(&mut self, s: &RegulationStatus, t_s: f64) {
        match s.phase {
            Phase::Paused => {
                if self.paused.is_none() {
                    self.paused = Some((t_s, s.message.clone()));
                }
            }
            p if p.is_final() => {}
            p => {
                self.paused = None;
                match p {
                    Phase::Fine if self.fine_since.is_none() => self.fine_since = Some(t_s),
                    Phase::Tracking => {
                        self.fine_since = None;
                        self.ee_ends_in_fine = 0;
                    }
                    _ => {}
                }
                if self.active.is_none_or(|(a, _)| a != p) {
                    self.active = Some((p, t_s));
                }
            }
        }
        self.stuck_events = s.stuck_events;
        self.last = Some((s.phase, s.message.clone(), t_s));
    }

    /// A σ_EE episode ended.
    pub fn on_ee_end(&mut self, how: EePathEnd) {
        self.ee_ends.push(how);
        if self.fine_since.is_some() {
            self.ee_ends_in_fine += 1;
        }
    }

    /// The truth error at sim time `t_s`, with the point tolerance it is judged against.
    pub fn on_error(&mut self, err: f64, tol: f64, t_s: f64) {
        match &mut self.progress {
            None => self.progress = Some((err, t_s)),
            Some((best, since)) => {
                if t_s - *since > self.longest_stall.1 {
                    self.longest_stall = (*since, t_s - *since);
                }
                if err < *best - PROGRESS_FRACTION * tol {
                    *best = err;
                    *since = t_s;
                }
            }
        }
    }

    /// The failure of a run that ended at `end_s` with `success` (truth) and the given
    /// service errors; `None` when it succeeded.
    pub fn classify(
        &self,
        success: bool,
        end_s: f64,
        service_errors: &[String],
    ) -> Option<Failure> {
        if success {
            return None;
        }
        let f = |kind, at_s, detail: String| Some(Failure { kind, at_s, detail });
        if let Some(e) = service_errors.first() {
            return f(FailureKind::ServiceError, end_s, e.clone());
        }
        let Some((phase, message, t_last)) = self.last.clone() else {
            return f(
                FailureKind::ServiceError,
                end_s,
                "regulation reported nothing".into(),
            );
        };
        match phase {
            Phase::Succeeded => f(
                FailureKind::OutsideTolerance,
                t_last,
                "regulation reached its (tighter) perceived tolerance, but the true error is outside the scenario's".into(),
            ),
            Phase::Stopped => f(FailureKind::Stopped, t_last, message),
            Phase::Failed if message.contains("xploration") || message.contains("Jacobian") => {
                f(FailureKind::Exploration, t_last, message)
            }
            Phase::Failed => f(FailureKind::Planning, t_last, message),
            _ => self.classify_timeout(end_s),
        }
    }

    /// The failure of a run that timed out (or was ended by the driver at its time limit).
    fn classify_timeout(&self, end_s: f64) -> Option<Failure> {
        let f = |kind, at_s, detail: String| Some(Failure { kind, at_s, detail });
        if let Some((t, why)) = &self.paused {
            return f(
                FailureKind::ArmFault,
                *t,
                format!("paused until the end: {why}"),
            );
        }
        let stalled = self
            .ee_ends
            .iter()
            .filter(|e| **e == EePathEnd::Stalled)
            .count();
        let (best, since) = self.progress.unwrap_or((f64::INFINITY, 0.0));
        let (stall_at, stall_s) = self.longest_stall;
        let (stale, since) = if end_s - since >= NO_PROGRESS_S {
            (true, since)
        } else if stall_s >= LONG_STALL_S {
            (true, stall_at)
        } else {
            (false, since)
        };
        if let Some(t) = self.fine_since {
            let interrupted = match self.ee_ends_in_fine {
                0 => String::new(),
                n => format!(", interrupted by {n} stuck events and their σ_EE episodes"),
            };
            return f(
                FailureKind::FineNotConverging,
                t,
                format!("in the fine phase from {t:.1} s{interrupted}; best true error {best:.1}"),
            );
        }
        match self.active {
            _ if stale && stalled > 0 && 2 * stalled >= self.ee_ends.len() => f(
                FailureKind::EePathStalled,
                since,
                format!(
                    "{stalled} of {} σ_EE episodes stalled; no progress from {since:.1} s for {:.1} s (best error {best:.1})",
                    self.ee_ends.len(),
                    stall_s.max(end_s - since)
                ),
            ),
            _ if stale && self.stuck_events > 0 => f(
                FailureKind::StuckWithoutProgress,
                since,
                format!(
                    "{} stuck events; no progress from {since:.1} s for {:.1} s (best error {best:.1})",
                    self.stuck_events,
                    stall_s.max(end_s - since)
                ),
            ),
            _ if stale => f(
                FailureKind::NoProgress,
                since,
                format!(
                    "no stuck event, but no progress from {since:.1} s for {:.1} s (best error {best:.1})",
                    stall_s.max(end_s - since)
                ),
            ),
            Some((p, _)) => f(
                FailureKind::TimeLimit,
                end_s,
                format!("time limit in phase {p:?}, best error {best:.1}, still progressing at {since:.1} s"),
            ),
            None => f(FailureKind::TimeLimit, end_s, "time limit before tracking began".into()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn status(phase: Phase, msg: &str, stuck: u32) -> RegulationStatus {
        RegulationStatus {
            phase,
            controller: dom_proto::scenario::ControllerKind::Pathset,
            frame: 0,
            activation: [true, true, false],
            feature_error: 0.0,
            pivot_error_px: 0.0,
            tracking_error_px: 0.0,
            tau_pivot: 0.0,
            in_risky_segment: false,
            local_path_width_px: 0.0,
            stuck_events: stuck,
            relaxed_s: 0.0,
            message: msg.into(),
        }
    }

    #[test]
    fn success_has_no_failure() {
        let mut log = FailureLog::default();
        log.on_status(&status(Phase::Succeeded, "", 0), 3.0);
        assert_eq!(log.classify(true, 3.0, &[]), None);
    }

    #[test]
    fn a_fine_phase_that_times_out_is_fine_not_converging_dated_at_its_start() {
        let mut log = FailureLog::default();
        log.on_status(&status(Phase::Tracking, "", 0), 1.0);
        log.on_status(&status(Phase::Fine, "", 0), 12.0);
        log.on_status(&status(Phase::TimedOut, "", 0), 60.0);
        let f = log.classify(false, 60.0, &[]).unwrap();
        assert_eq!(f.kind, FailureKind::FineNotConverging);
        assert_eq!(f.at_s, 12.0);
    }

    /// A fine phase that chatters with σ_EE episodes (stuck, σ_EE, back to fine) until the
    /// time limit is the fine phase not converging, dated at its first entry, whichever of
    /// the two phases the run ended in; a return to tracking (a new plan) ends the fine phase.
    #[test]
    fn a_fine_phase_interrupted_by_ee_paths_is_dated_at_its_first_entry() {
        let mut log = FailureLog::default();
        log.on_status(&status(Phase::Tracking, "", 0), 1.0);
        log.on_status(&status(Phase::Fine, "", 0), 11.5);
        for k in 0..3 {
            let t = 14.0 + 2.0 * k as f64;
            log.on_status(&status(Phase::EePath, "", k + 1), t);
            log.on_ee_end(EePathEnd::Reached);
            log.on_status(&status(Phase::Fine, "", k + 1), t + 0.04);
        }
        log.on_status(&status(Phase::EePath, "", 4), 58.4);
        log.on_status(&status(Phase::TimedOut, "", 4), 60.0);
        let f = log.classify(false, 60.0, &[]).unwrap();
        assert_eq!((f.kind, f.at_s), (FailureKind::FineNotConverging, 11.5));
        assert!(
            f.detail.contains("interrupted by 3 stuck events"),
            "{}",
            f.detail
        );
        log.on_status(&status(Phase::Tracking, "", 4), 59.0);
        log.on_status(&status(Phase::TimedOut, "", 4), 60.0);
        assert_ne!(
            log.classify(false, 60.0, &[]).unwrap().kind,
            FailureKind::FineNotConverging
        );
    }

    #[test]
    fn stuck_without_progress_and_stalled_ee_paths_are_told_apart() {
        let mut log = FailureLog::default();
        log.on_status(&status(Phase::Tracking, "", 0), 1.0);
        log.on_error(100.0, 5.0, 1.0);
        log.on_error(50.0, 5.0, 20.0);
        log.on_error(49.0, 5.0, 40.0); // less than 2.5 px better: no progress
        log.on_status(&status(Phase::Tracking, "", 3), 59.0);
        log.on_status(&status(Phase::TimedOut, "", 3), 60.0);
        let f = log.classify(false, 60.0, &[]).unwrap();
        assert_eq!(f.kind, FailureKind::StuckWithoutProgress);
        assert_eq!(f.at_s, 20.0);
        log.on_ee_end(EePathEnd::Stalled);
        log.on_ee_end(EePathEnd::Reached);
        assert_eq!(
            log.classify(false, 60.0, &[]).unwrap().kind,
            FailureKind::EePathStalled
        );
        // moving again late, after a 35 s stall: still the stall
        log.on_error(10.0, 5.0, 55.0);
        let f = log.classify(false, 60.0, &[]).unwrap();
        assert_eq!((f.kind, f.at_s), (FailureKind::EePathStalled, 20.0));
        // steady progress to the end: the time limit
        let mut log = FailureLog::default();
        log.on_status(&status(Phase::Tracking, "", 2), 1.0);
        for k in 0..60 {
            log.on_error(300.0 - 4.0 * k as f64, 5.0, k as f64);
        }
        log.on_status(&status(Phase::TimedOut, "", 2), 60.0);
        assert_eq!(
            log.classify(false, 60.0, &[]).unwrap().kind,
            FailureKind::TimeLimit
        );
    }

    #[test]
    fn pauses_planning_and_service_errors() {
        let mut log = FailureLog::default();
        log.on_status(&status(Phase::Tracking, "", 0), 1.0);
        log.on_status(
            &status(Phase::Paused, "paused: an arm is faulted or in e-stop", 0),
            5.0,
        );
        log.on_status(&status(Phase::TimedOut, "", 0), 60.0);
        let f = log.classify(false, 60.0, &[]).unwrap();
        assert_eq!((f.kind, f.at_s), (FailureKind::ArmFault, 5.0));
        let mut log = FailureLog::default();
        log.on_status(
            &status(Phase::Failed, "failed: planning failed: no path", 0),
            1.0,
        );
        assert_eq!(
            log.classify(false, 1.0, &[]).unwrap().kind,
            FailureKind::Planning
        );
        let e = vec!["plant: boom".to_string()];
        assert_eq!(
            log.classify(false, 1.0, &e).unwrap().kind,
            FailureKind::ServiceError
        );
    }
}
