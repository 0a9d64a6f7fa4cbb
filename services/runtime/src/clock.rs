//! Time as the services see it: the plant's sim time.
//!
//! Every stamp on the wire is plant time in ns (DESIGN.md "Time"). In lockstep, time moves
//! only with the plant's messages; in realtime the plant's time follows the wall clock, so a
//! service's "now" is the last plant stamp plus the wall time since it arrived.

use dom_proto::scenario::ClockKind;
use std::time::Instant;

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
