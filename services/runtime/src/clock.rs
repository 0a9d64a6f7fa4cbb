//! Time as the services see it: the plant's sim time.
//!
//! Every stamp on the wire is plant time in ns (docs/design.md, "Time"). In lockstep, time moves
//! only with the plant's messages; in realtime the plant's time follows the wall clock, so a
//! service's "now" is the last plant stamp plus the wall time since it arrived.

use dom_proto::scenario::ClockKind;
use std::time::Instant;

/// The lockstep protocol's frame arithmetic, shared by the plant and actuation so that both
/// decide alike from the same stamps (dom-actuation's module docs, "The lockstep watchdog").
///
/// In lockstep the plant publishes one frame per control period and steps once every
/// grasping arm's command for it has come. A frame can bring no command (its observation
/// was lost, or its answer refused): then actuation answers it itself with the watchdog's
/// zero, and the plant waits for that answer, but only from the second frame after the last
/// one answered by a command: the rule [`own_answer_due`](lockstep::own_answer_due), which
/// each side evaluates on its own copy of the same stamps.
pub mod lockstep {
    /// A control period in whole ns, as both sides round it.
    pub fn period_ns(period_s: f64) -> u64 {
        (period_s * 1e9).round() as u64
    }

    /// Whether actuation answers the frame stamped `frame_ns` itself: a command answered a
    /// frame before (stamped `last_answered_ns`, regulation's stamp being its frame's), and
    /// that frame is at least two frames back: more than 1.5 periods, since stamps are
    /// rounded to the ns. `false` before any command (nothing is moving to stop).
    pub fn own_answer_due(frame_ns: u64, last_answered_ns: Option<u64>, period_ns: u64) -> bool {
        last_answered_ns
            .is_some_and(|c| frame_ns.saturating_sub(c).saturating_mul(2) > 3 * period_ns)
    }
}

/// A service's estimate of plant time.
#[derive(Clone, Debug)]
pub struct PlantClock {
    kind: ClockKind,
    last: Option<(u64, Instant)>,
}

impl PlantClock {
    pub fn new(kind: ClockKind) -> PlantClock {
        PlantClock { kind, last: None }
    }
    pub fn kind(&self) -> ClockKind {
        self.kind
    }
    /// Record a stamp seen on a plant message (older stamps are ignored).
    pub fn observe(&mut self, stamp_ns: u64) {
        if self.last.is_none_or(|(s, _)| stamp_ns >= s) {
            self.last = Some((stamp_ns, Instant::now()));
        }
    }
    /// Plant time now, ns (0 before any plant message).
    pub fn now_ns(&self) -> u64 {
        match (self.kind, self.last) {
            (_, None) => 0,
            (ClockKind::Lockstep, Some((s, _))) => s,
            (ClockKind::Realtime, Some((s, at))) => {
                s.saturating_add(at.elapsed().as_nanos() as u64)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn own_answers_start_at_the_second_frame_without_a_command() {
        let p = lockstep::period_ns(1.0 / 30.0);
        assert_eq!(p, 33_333_333);
        // no command yet: nothing to answer
        assert!(!lockstep::own_answer_due(10 * p, None, p));
        // the next frame after a commanded one: regulation may still answer it
        assert!(!lockstep::own_answer_due(5 * p, Some(4 * p), p));
        // the second frame after, even with stamps rounded one ns short
        assert!(lockstep::own_answer_due(6 * p - 1, Some(4 * p), p));
        assert!(lockstep::own_answer_due(9 * p, Some(4 * p), p));
        // a stamp older than the command never asks for an answer
        assert!(!lockstep::own_answer_due(3 * p, Some(4 * p), p));
    }

    #[test]
    fn lockstep_time_moves_only_with_stamps() {
        let mut c = PlantClock::new(ClockKind::Lockstep);
        assert_eq!(c.now_ns(), 0);
        c.observe(40_000_000);
        std::thread::sleep(std::time::Duration::from_millis(2));
        assert_eq!(c.now_ns(), 40_000_000);
        c.observe(10);
        assert_eq!(c.now_ns(), 40_000_000, "older stamps are ignored");
    }

    #[test]
    fn realtime_time_follows_the_wall_clock() {
        let mut c = PlantClock::new(ClockKind::Realtime);
        c.observe(1_000_000_000);
        std::thread::sleep(std::time::Duration::from_millis(5));
        let now = c.now_ns();
        assert!((1_005_000_000..1_500_000_000).contains(&now), "{now}");
    }
}
