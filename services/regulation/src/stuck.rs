//! Stuck detection (§V-C, §VI-C): constraint violations repeating without task progress.
//!
//! A *violation* is counted each time c₁ or c₂ becomes active (a rising edge), and once more
//! for every [`STUCK_DWELL_S`] a violation lasts: chattering against an obstacle and resting on
//! it both count. The count restarts whenever the task progressed by [`STUCK_PROGRESS_PX`]
//! since the count began. `stuck_repeats` consecutive violations without that progress are a
//! stuck event (the paper: "only after the violation takes place consecutively over five times").

/// Progress that clears the violation count, px: decrease of the remaining arc length of σ_p
/// (or of the pivot error in the fine phase).
pub const STUCK_PROGRESS_PX: f64 = 5.0;

/// A violation lasting this long counts as one more repetition, s.
pub const STUCK_DWELL_S: f64 = 0.4;

/// The detector's state.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StuckDetector {
    count: u32,
    reference_px: f64,
    was_active: bool,
    since_s: f64,
}

impl StuckDetector {
    /// A fresh detector.
    pub fn new() -> StuckDetector {
        StuckDetector::default()
    }

    /// Violations counted so far.
    pub fn count(&self) -> u32 {
        self.count
    }

    /// Forgets everything (after an end-effector path, a pause, a phase change).
    pub fn reset(&mut self) {
        *self = StuckDetector::default();
    }

    /// One control step at time `t_s`: `violation` is whether c₁ or c₂ is active,
    /// `remaining_px` the distance still to go (must decrease with progress). Returns true when
    /// `repeats` violations have accumulated without progress; the detector then resets.
    pub fn update(&mut self, t_s: f64, violation: bool, remaining_px: f64, repeats: u32) -> bool {
        if self.count > 0 && self.reference_px - remaining_px >= STUCK_PROGRESS_PX {
            self.count = 0;
        }
        if violation {
            // A new violation, or one more dwell period of the current one.
            if !self.was_active || t_s - self.since_s >= STUCK_DWELL_S {
                if self.count == 0 {
                    self.reference_px = remaining_px;
                }
                self.count += 1;
                self.since_s = t_s;
            }
        }
        self.was_active = violation;
        if self.count >= repeats {
            self.reset();
            return true;
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chattering_without_progress_is_stuck() {
        let mut d = StuckDetector::new();
        let mut stuck_at = None;
        for k in 0..40 {
            let t = k as f64 * 0.04;
            if d.update(t, k % 4 == 0, 100.0, 5) {
                stuck_at = Some(k);
                break;
            }
        }
        assert_eq!(stuck_at, Some(16));
    }

    #[test]
    fn resting_on_an_obstacle_is_stuck_after_dwell() {
        let mut d = StuckDetector::new();
        let mut t = 0.0;
        let mut stuck = false;
        while t < 1.5 {
            stuck |= d.update(t, true, 100.0, 5);
            t += 0.04;
        }
        assert!(!stuck);
        while t < 2.0 {
            stuck |= d.update(t, true, 100.0, 5);
            t += 0.04;
        }
        assert!(stuck);
    }

    #[test]
    fn progress_clears_the_count() {
        let mut d = StuckDetector::new();
        for k in 0..200 {
            let t = k as f64 * 0.04;
            let remaining = 200.0 - k as f64; // 1 px per step
            assert!(!d.update(t, k % 4 == 0, remaining, 5), "step {k}");
        }
    }
}
