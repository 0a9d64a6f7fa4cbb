//! The two arms: end-effectors in the table plane, commanded by Cartesian velocity in each
//! arm's base frame (m/s), with a state machine like the Flexiv RDK's.
//!
//! * Modes: [`ArmMode::Idle`] (enabled = false, holds still), [`ArmMode::Operational`]
//!   (follows commands), [`ArmMode::Fault`] (stopped until [`crate::Plant::clear_fault`]).
//!   Arms start Operational. The e-stop is a separate flag: engaging it stops both arms at
//!   once (velocity set to zero in the same substep) and rejects every command; releasing it
//!   leaves the arms Idle, to be enabled again with [`crate::Plant::enable`].
//! * Limits: a command faster than `max_speed_m_s` is scaled down to it; the actual velocity
//!   follows the command with at most `max_accel_m_s2`, except that a zero command (a stop)
//!   brakes at [`STOP_DECEL_M_S2`] (or `max_accel_m_s2` if that is larger).
//! * Faults: an end-effector closer than `ee_radius_px` to an obstacle (`ObstacleCollision`:
//!   the arm stops where it was before the touching substep), a step that would leave the
//!   workspace box (`WorkspaceLimit`: the arm stops on the box), a moving command stream
//!   silent for longer than `command_timeout_ms` (`CommandTimeout`: the arm **decelerates
//!   within its acceleration limit** to rest), `max_late_commands` late commands in a row
//!   (`TooManyLateCommands`: immediate stop).
//! * Rejections: NaN/inf, speeds above [`SANITY_SPEED_FACTOR`] × `max_speed_m_s`, a `seq` not
//!   above the last accepted one, a stamp older than `max_command_age_ms`, any command in
//!   e-stop or outside Operational. A rejected command changes nothing (the previous command
//!   keeps running until the watchdog ends it) and is counted by reason.
//!
//! The watchdog is armed by an accepted command with a non-zero velocity; a zero-velocity
//! command ends a stream cleanly (no timeout fault when nothing follows).

use dom_proto::geom::{Aabb, Point, Polygon};
use dom_proto::scenario::{ArmName, ArmSpec, Workspace};
use serde::{Deserialize, Serialize};

/// Commands faster than this many times the arm's speed limit are rejected as absurd.
pub const SANITY_SPEED_FACTOR: f64 = 10.0;
/// Tolerance of the workspace-box check, m.
pub const WORKSPACE_TOLERANCE_M: f64 = 1e-9;
/// Deceleration of a commanded stop (a zero-velocity command), m/s²: an arm's motion
/// generator brakes to a stop harder than the acceleration it uses to follow a velocity
/// stream (`max_accel_m_s2`, 1 m/s² by default). 5 m/s² takes the default top speed of
/// 0.1 m/s to rest in 20 ms over 1 mm, a typical speed of the tasks (0.035 m/s) in 7 ms.
/// This is what lets actuation bring both arms to rest within 100 ms of regulation
/// stopping. The arm's own `CommandTimeout` fault still brakes within `max_accel_m_s2`.
pub const STOP_DECEL_M_S2: f64 = 5.0;
/// Slack of [`ee_in_contact`], px. An arm faults (`ObstacleCollision`) on the substep that
/// would bring its end-effector's disc onto an obstacle and stays where it was, short of the
/// obstacle by up to one substep's travel (0.1 px at the default 0.1 m/s, 1 kHz substeps and
/// 1000 px/m; the scenario bounds keep it well under 1 px for any arm the tasks use).
pub const EE_CONTACT_SLACK_PX: f64 = 1.0;

/// Whether an end-effector of disc radius `ee_radius_px` whose centre is `clearance_px` from
/// the nearest obstacle counts as touching it: within the disc plus
/// [`EE_CONTACT_SLACK_PX`]. The one definition of an end-effector contact the plant's
/// collision fault and the run report share: every arm stopped by `ObstacleCollision`
/// satisfies it where it stopped (and so does a disc passing within 1 px of an obstacle).
pub fn ee_in_contact(clearance_px: f64, ee_radius_px: f64) -> bool {
    clearance_px <= ee_radius_px + EE_CONTACT_SLACK_PX
}

pub use dom_proto::msg::plant::{ArmMode, ArmState, FaultCode, RejectCounters, RejectReason};

/// Squared distance from `p` to the box (0 inside), px²: the broad phase of
/// [`Arm::collides`] without a square root.
fn aabb_dist_sq(b: &Aabb, p: Point) -> f64 {
    let dx = (b.min.x - p.x).max(0.0).max(p.x - b.max.x);
    let dy = (b.min.y - p.y).max(0.0).max(p.y - b.max.y);
    dx * dx + dy * dy
}

/// One velocity command for an arm.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArmCommand {
    /// Sequence number; must increase from one accepted command to the next.
    pub seq: u64,
    /// When the command was made (sim time), ns.
    pub stamp_ns: u64,
    /// End-effector velocity in the arm's base frame, m/s.
    pub velocity_m_s: [f64; 2],
}

/// One simulated arm (internal state; see [`ArmState`] for what it reports).
#[derive(Clone, Debug)]
pub(crate) struct Arm {
    pub name: ArmName,
    pub spec: ArmSpec,
    px_per_m: f64,
    ws_box: [[f64; 2]; 2],
    /// End-effector, image px.
    pub ee: Point,
    /// Actual velocity, px/s.
    pub vel: Point,
    /// Commanded velocity (speed-limited), px/s.
    cmd: Point,
    pub mode: ArmMode,
    pub estop: bool,
    last_seq: Option<u64>,
    last_cmd_ns: u64,
    watchdog_armed: bool,
    late_streak: u32,
    accepted: u64,
    rejects: RejectCounters,
    last_reject: Option<RejectReason>,
    pub pull_limited: bool,
}

impl Arm {
    pub fn new(spec: ArmSpec, ws: &Workspace, ee: Point) -> Arm {
        Arm {
            name: spec.name,
            ws_box: spec.workspace_box_m(ws),
            spec,
            px_per_m: ws.px_per_m,
            ee,
            vel: Point::ZERO,
            cmd: Point::ZERO,
            mode: ArmMode::Operational,
            estop: false,
            last_seq: None,
            last_cmd_ns: 0,
            watchdog_armed: false,
            late_streak: 0,
            accepted: 0,
            rejects: RejectCounters::default(),
            last_reject: None,
            pull_limited: false,
        }
    }

    fn max_speed_px(&self) -> f64 {
        self.spec.max_speed_m_s * self.px_per_m
    }

    /// Whether an image point is inside the workspace box.
    pub fn in_workspace(&self, p: Point) -> bool {
        let b = self.spec.image_to_base(p, self.px_per_m);
        let [lo, hi] = self.ws_box;
        (0..2)
            .all(|k| b[k] >= lo[k] - WORKSPACE_TOLERANCE_M && b[k] <= hi[k] + WORKSPACE_TOLERANCE_M)
    }

    /// Whether the end-effector at `p` touches one of `obstacles` (its disc reaches one): the
    /// collision a step must not make. Where the arm stops, [`ee_in_contact`] holds.
    pub fn collides(&self, p: Point, obstacles: &[Polygon]) -> bool {
        let r = self.spec.ee_radius_px;
        obstacles
            .iter()
            .any(|o| aabb_dist_sq(o.aabb(), p) <= r * r && o.distance(p) <= r)
    }

    fn reject(&mut self, r: RejectReason) -> Result<(), RejectReason> {
        let c = &mut self.rejects;
        match r {
            RejectReason::EStop => c.estop += 1,
            RejectReason::NotOperational(_) => c.not_operational += 1,
            RejectReason::NotFinite => c.not_finite += 1,
            RejectReason::TooLarge { .. } => c.too_large += 1,
            RejectReason::Stale { .. } => c.stale += 1,
            RejectReason::Late { .. } => c.late += 1,
        }
        self.last_reject = Some(r);
        Err(r)
    }

    /// Takes a command at sim time `now_ns`.
    pub fn command(&mut self, now_ns: u64, c: ArmCommand) -> Result<(), RejectReason> {
        if self.estop {
            return self.reject(RejectReason::EStop);
        }
        if self.mode != ArmMode::Operational {
            return self.reject(RejectReason::NotOperational(self.mode));
        }
        let [vx, vy] = c.velocity_m_s;
        if !(vx.is_finite() && vy.is_finite()) {
            return self.reject(RejectReason::NotFinite);
        }
        let speed = vx.hypot(vy);
        let bound = SANITY_SPEED_FACTOR * self.spec.max_speed_m_s;
        if speed > bound {
            return self.reject(RejectReason::TooLarge {
                speed_m_s: speed,
                bound_m_s: bound,
            });
        }
        if let Some(last) = self.last_seq {
            if c.seq <= last {
                return self.reject(RejectReason::Stale { seq: c.seq, last });
            }
        }
        let age_ms = now_ns.saturating_sub(c.stamp_ns) as f64 * 1e-6;
        if age_ms > self.spec.max_command_age_ms {
            self.late_streak += 1;
            if self.late_streak >= self.spec.max_late_commands {
                self.fault(FaultCode::TooManyLateCommands);
            }
            return self.reject(RejectReason::Late {
                age_ms,
                max_ms: self.spec.max_command_age_ms,
            });
        }
        self.late_streak = 0;
        let mut v = self.spec.base_vec_to_image([vx, vy], self.px_per_m);
        let vmax = self.max_speed_px();
        if v.norm() > vmax {
            v = v * (vmax / v.norm());
        }
        self.cmd = v;
        self.last_seq = Some(c.seq);
        self.last_cmd_ns = now_ns;
        self.watchdog_armed = v.norm_sq() > 0.0;
        self.accepted += 1;
        Ok(())
    }

    fn fault(&mut self, code: FaultCode) {
        self.mode = ArmMode::Fault(code);
        self.cmd = Point::ZERO;
        self.watchdog_armed = false;
        if code != FaultCode::CommandTimeout {
            self.vel = Point::ZERO;
        }
    }

    /// Advances the arm by one substep of `h` s ending at `now_ns`. `pull` is the direction
    /// (unit, image) of the taut object's pull on the grasp, when it is beyond the pull
    /// limit: the arm cannot move against it. Returns a new fault, if any.
    pub fn substep(
        &mut self,
        now_ns: u64,
        h: f64,
        pull: Option<Point>,
        obstacles: &[Polygon],
    ) -> Option<FaultCode> {
        self.pull_limited = false;
        let start_mode = self.mode;
        if self.estop {
            self.vel = Point::ZERO;
            return None;
        }
        match self.mode {
            ArmMode::Operational => {
                let silent_ns = now_ns.saturating_sub(self.last_cmd_ns) as f64;
                if self.watchdog_armed && silent_ns > self.spec.command_timeout_ms * 1e6 {
                    self.fault(FaultCode::CommandTimeout);
                }
            }
            ArmMode::Fault(FaultCode::CommandTimeout) => {}
            _ => {
                self.vel = Point::ZERO;
                return None;
            }
        }
        let timed_out = self.mode == ArmMode::Fault(FaultCode::CommandTimeout);
        let target = if timed_out { Point::ZERO } else { self.cmd };
        let dv = target - self.vel;
        let accel_m_s2 = if !timed_out && target == Point::ZERO {
            STOP_DECEL_M_S2.max(self.spec.max_accel_m_s2)
        } else {
            self.spec.max_accel_m_s2
        };
        let dv_max = accel_m_s2 * self.px_per_m * h;
        let dvn = dv.norm_sq().sqrt();
        self.vel = if dvn > dv_max {
            self.vel + dv * (dv_max / dvn)
        } else {
            target
        };
        if let Some(d) = pull {
            let against = -self.vel.dot(d);
            if against > 0.0 {
                self.vel += d * against;
                self.pull_limited = true;
            }
        }
        let new = self.ee + self.vel * h;
        if self.vel.norm_sq() == 0.0 {
            // At rest: nothing to check.
        } else if !self.in_workspace(new) {
            // Stop on the box: the furthest point of this step inside it.
            let (mut lo, mut hi) = (0.0, 1.0);
            for _ in 0..40 {
                let mid = 0.5 * (lo + hi);
                if self.in_workspace(self.ee + self.vel * (h * mid)) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            self.ee += self.vel * (h * lo);
            self.fault(FaultCode::WorkspaceLimit);
        } else if self.collides(new, obstacles) {
            self.fault(FaultCode::ObstacleCollision);
        } else {
            self.ee = new;
        }
        match self.mode {
            ArmMode::Fault(c) if self.mode != start_mode => Some(c),
            _ => None,
        }
    }

    /// Clears a fault: the arm becomes Operational and at rest. No-op when not faulted.
    pub fn clear_fault(&mut self, now_ns: u64) {
        if let ArmMode::Fault(_) = self.mode {
            self.mode = ArmMode::Operational;
            self.vel = Point::ZERO;
            self.cmd = Point::ZERO;
            self.watchdog_armed = false;
            self.late_streak = 0;
            self.last_cmd_ns = now_ns;
        }
    }

    /// Idle → Operational (no-op when Operational; faults must be cleared first).
    pub fn enable(&mut self, now_ns: u64) {
        if self.mode == ArmMode::Idle {
            self.mode = ArmMode::Operational;
            self.cmd = Point::ZERO;
            self.watchdog_armed = false;
            self.last_cmd_ns = now_ns;
        }
    }

    /// Operational → Idle: the arm stops at once.
    pub fn disable(&mut self) {
        if self.mode == ArmMode::Operational {
            self.mode = ArmMode::Idle;
            self.vel = Point::ZERO;
            self.cmd = Point::ZERO;
            self.watchdog_armed = false;
        }
    }

    /// Engages or releases the e-stop. Engaging stops the arm at once; releasing leaves it
    /// Idle (a fault stays until cleared).
    pub fn set_estop(&mut self, on: bool) {
        if on {
            self.estop = true;
            self.vel = Point::ZERO;
            self.cmd = Point::ZERO;
            self.watchdog_armed = false;
        } else if self.estop {
            self.estop = false;
            if self.mode == ArmMode::Operational {
                self.mode = ArmMode::Idle;
            }
        }
    }

    pub fn state(&self) -> ArmState {
        let b = |v: Point| self.spec.image_vec_to_base(v, self.px_per_m);
        ArmState {
            arm: self.name,
            mode: self.mode,
            estop: self.estop,
            ee_px: self.ee,
            ee_base_m: self.spec.image_to_base(self.ee, self.px_per_m),
            velocity_m_s: b(self.vel),
            commanded_m_s: b(self.cmd),
            pull_limited: self.pull_limited,
            last_seq: self.last_seq,
            accepted: self.accepted,
            rejects: self.rejects,
            last_reject: self.last_reject,
        }
    }
}
