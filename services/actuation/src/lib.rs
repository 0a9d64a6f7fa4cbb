//! # dom-actuation — image-space velocity commands to arm commands
//!
//! [`Actuator`] is a pure state machine between regulation and the arms (docs/design.md, step 6).
//! It takes the image-space end-effector velocities of a [`VelocityCommand`] (px/s), and on
//! every [`Actuator::tick`] produces one [`ArmCommand`] per arm in the arm's base frame (m/s,
//! via the [`ArmSpec`] calibration and `workspace.px_per_m`), enforcing, in this order:
//!
//! 1. **stops** — zero velocity, immediately (no deceleration ramp: the arm's own controller
//!    brings it to rest at its stop deceleration; the simulated arm's is
//!    `dom_sim::arm::STOP_DECEL_M_S2`), when the last accepted command asked to `hold`, when
//!    the watchdog tripped (no fresh accepted command for [`WATCHDOG_PERIODS`] control
//!    periods, or the command source is known to be gone: [`Actuator::source_lost`]), when any
//!    arm reports a fault or an e-stop (a *pause*: all arms hold and
//!    [`ActuationStatus::pause_requested`] asks regulation to pause), or when this arm is
//!    not operational or its state is unknown or older than [`ARM_STATE_MAX_AGE_PERIODS`]
//!    control periods. An arm in e-stop gets *no* command at all: actuation never commands
//!    during an e-stop.
//! 2. **the c₂ guard** — a hard version of the robot–obstacle constraint (eq. 3): no command
//!    takes an end-effector closer to an obstacle (or an image-border wall) than
//!    `constraints.ee_obstacle_px` within a look-ahead of one control period
//!    ([`GUARD_LOOKAHEAD_PERIODS`]). See [`Actuator::guard`].
//! 3. **the speed limit** `max_speed_m_s` and **the acceleration limit**
//!    `max_accel_m_s2 × dt` (dt since the last tick), per arm in the base frame;
//! 4. **the c₂ guard again** on the limited velocity (the acceleration limit can keep part of a
//!    previous approach); the guard wins over the acceleration limit.
//!
//! A command that is stale or repeated (seq), stamped in the future or older than
//! [`MAX_COMMAND_AGE_PERIODS`] control periods, non-finite, absurd
//! ([`ABSURD_SPEED_PX_S`]), or names an unknown or repeated arm is refused with a typed
//! [`Reject`], counted, and changes nothing: the previous command still runs and still
//! expires under the watchdog.
//!
//! No I/O, no async: a service wraps it.

#[cfg(feature = "service")]
pub mod service;

use dom_proto::msg::{ArmCommand, VelocityCommand, ABSURD_SPEED_PX_S};
use dom_proto::scenario::{ArmName, ArmSpec};
use dom_proto::wire::SeqGuard;
use dom_proto::{Point, Scenario, Scene};
use serde::{Deserialize, Serialize};

/// The watchdog trips when the last accepted command is older than this many control
/// periods (1 / `control.rate_hz`) at a tick: two periods, so one lost command is tolerated.
/// A service must tick at [`Actuator::watchdog_deadline_ns`], not only on its control
/// period, or the stop comes up to a period late.
pub const WATCHDOG_PERIODS: f64 = 2.0;
/// A command whose stamp is older than this many control periods when it arrives is refused
/// as too old ([`Reject::TooOld`]): it would describe a state the watchdog already gave up on.
pub const MAX_COMMAND_AGE_PERIODS: f64 = 2.0;
/// A command stamped later than `now` by more than this is refused as coming from the future
/// ([`Reject::FromFuture`]), ns. Clocks are shared (sim time, or time since the run started),
/// so only rounding and scheduling jitter are tolerated: 1 ms.
pub const MAX_FUTURE_SKEW_NS: u64 = 1_000_000;
/// The c₂ guard looks this many control periods ahead.
pub const GUARD_LOOKAHEAD_PERIODS: f64 = 1.0;
/// An arm state older than this many control periods at a tick is unknown: that arm holds.
pub const ARM_STATE_MAX_AGE_PERIODS: f64 = 4.0;
/// Obstacle edges farther than `threshold + |v| · look-ahead + this` from an end-effector
/// cannot be reached within the look-ahead and are not considered by the guard, px.
pub const GUARD_REACH_MARGIN_PX: f64 = 1.0;
/// Below this distance to an obstacle edge, px, the end-effector is *on* it and the guard uses
/// the edge's inward normal as the direction towards the obstacle.
pub const GUARD_CONTACT_PX: f64 = 1e-9;
/// Passes of cyclic projection onto the guard's half-planes; if the velocity still violates
/// one after these, the guard commands zero (which satisfies every half-plane).
pub const GUARD_MAX_PASSES: usize = 32;
/// Approach speed tolerated beyond a guard half-plane after projection (rounding), px/s.
pub const GUARD_TOLERANCE_PX_S: f64 = 1e-9;

/// Why the actuator could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ActuationError {
    #[error("no arms to actuate")]
    NoArms,
    #[error("arm `{0}` is listed twice")]
    DuplicateArm(&'static str),
    #[error("`{key}` is {value}, expected {expected}")]
    Invalid {
        key: String,
        value: f64,
        expected: &'static str,
    },
}

/// Why a velocity command was refused. A refused command changes nothing.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Reject {
    #[error("seq {seq} is not newer than the last accepted {last}")]
    StaleSeq { seq: u64, last: u64 },
    #[error("stamp {stamp_ns} ns is in the future (now {now_ns} ns)")]
    FromFuture { stamp_ns: u64, now_ns: u64 },
    #[error("command is {age_ns} ns old, more than {max_ns} ns")]
    TooOld { age_ns: u64, max_ns: u64 },
    #[error("velocity of the {arm} arm is not finite")]
    NonFinite { arm: &'static str },
    #[error("velocity of the {arm} arm is {speed_px_s} px/s, beyond any sane bound")]
    Absurd { arm: &'static str, speed_px_s: f64 },
    #[error("the {arm} arm is listed twice")]
    DuplicateArm { arm: &'static str },
    #[error("the {arm} arm is not actuated here")]
    UnknownArm { arm: &'static str },
    #[error("stamp {stamp_ns} ns is not after the loss of the command source at {lost_ns} ns")]
    BeforeSourceLoss { stamp_ns: u64, lost_ns: u64 },
}

/// Refused commands, counted by reason.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RejectCounts {
    pub stale_seq: u64,
    pub from_future: u64,
    pub too_old: u64,
    pub non_finite: u64,
    pub absurd: u64,
    pub duplicate_arm: u64,
    pub unknown_arm: u64,
    pub before_source_loss: u64,
}

impl RejectCounts {
    fn count(&mut self, r: &Reject) {
        let c = match r {
            Reject::StaleSeq { .. } => &mut self.stale_seq,
            Reject::FromFuture { .. } => &mut self.from_future,
            Reject::TooOld { .. } => &mut self.too_old,
            Reject::NonFinite { .. } => &mut self.non_finite,
            Reject::Absurd { .. } => &mut self.absurd,
            Reject::DuplicateArm { .. } => &mut self.duplicate_arm,
            Reject::UnknownArm { .. } => &mut self.unknown_arm,
            Reject::BeforeSourceLoss { .. } => &mut self.before_source_loss,
        };
        *c += 1;
    }
    /// All refused commands.
    pub fn total(&self) -> u64 {
        self.stale_seq
            + self.from_future
            + self.too_old
            + self.non_finite
            + self.absurd
            + self.duplicate_arm
            + self.unknown_arm
            + self.before_source_loss
    }
}

/// Whether an arm can be commanded, as actuation needs it: the arm's mode
/// ([`dom_proto::msg::ArmMode`]) with its e-stop folded in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ArmReadiness {
    /// Accepting velocity commands.
    Operational,
    /// Powered but not accepting motion (not started, or finished): commanded zero.
    Idle,
    /// Faulted, with the arm's fault code: every arm holds and a pause is requested.
    Fault(dom_proto::msg::plant::FaultCode),
    /// Emergency stop: never commanded; every other arm holds and a pause is requested.
    Estop,
}

/// What actuation needs to know about an arm: its mode and its end-effector image position.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArmView {
    pub mode: ArmReadiness,
    /// End-effector position in the image, px.
    pub ee_px: Point,
}

/// Why an arm state was refused (it is then ignored).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ArmStateError {
    #[error("the {0} arm is not actuated here")]
    UnknownArm(&'static str),
    #[error("end-effector position of the {0} arm is not finite")]
    NonFinite(&'static str),
}

/// One arm at one tick.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArmStatus {
    pub arm: ArmName,
    /// The last reported mode (`None`: no state yet).
    pub mode: Option<ArmReadiness>,
    /// Whether the arm state is missing or older than [`ARM_STATE_MAX_AGE_PERIODS`].
    pub state_stale: bool,
    /// The command sent, m/s in the base frame (`None`: nothing sent, e-stop).
    pub vel_m_s: Option<[f64; 2]>,
    /// Whether the speed or acceleration limit changed the velocity.
    pub limited: bool,
    /// Whether the c₂ guard removed an approach component.
    pub guard_active: bool,
    /// Whether the watchdog holds the arm.
    pub watchdog_tripped: bool,
    /// d(r, E) at the last reported end-effector position, px.
    pub ee_clearance_px: Option<f64>,
}

/// The actuator's status at a tick.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ActuationStatus {
    pub arms: Vec<ArmStatus>,
    /// Commands accepted so far.
    pub accepted: u64,
    /// Commands refused so far, by reason.
    pub rejected: RejectCounts,
    /// Arm states refused so far.
    pub bad_arm_states: u64,
    /// Times the watchdog tripped (transitions, not ticks), including trips on a lost
    /// command source.
    pub watchdog_trips: u64,
    /// Times the command source was reported gone while a command ran
    /// ([`Actuator::source_lost`]).
    pub source_losses: u64,
    /// Whether the last accepted command asked to hold.
    pub hold: bool,
    /// Whether an arm is faulted or in e-stop: regulation should pause.
    pub pause_requested: bool,
}

/// What a tick changes in the actuator, from [`Actuator::preview`], for
/// [`Actuator::commit`].
#[derive(Clone, Debug, PartialEq)]
pub struct TickEffects {
    at_ns: u64,
    /// The watchdog tripped: the `received_ns` of the command it expired.
    trip: Option<u64>,
    /// Per actuated arm (the actuator's order), the velocity sent, m/s (zero for an arm in
    /// e-stop, which gets none).
    sent_m_s: Vec<[f64; 2]>,
}

impl TickEffects {
    /// Whether the tick trips the watchdog.
    pub fn trips(&self) -> bool {
        self.trip.is_some()
    }
}

/// The output of one tick.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TickOutput {
    /// One command per actuated arm not in e-stop, m/s in the base frame.
    pub commands: Vec<ArmCommand>,
    pub status: ActuationStatus,
}

#[derive(Clone, Debug)]
struct Active {
    /// Per actuated arm (same order as `arms`), px/s; arms absent from the command get zero.
    vel_px_s: Vec<Point>,
    hold: bool,
    received_ns: u64,
    /// The perception frame the command was computed from (forwarded to the arm so a
    /// lockstep plant knows which observation it answers).
    frame: u64,
}

#[derive(Clone, Debug)]
struct ArmSlot {
    spec: ArmSpec,
    state: Option<(ArmView, u64)>,
    /// Last velocity sent, m/s (zero after a stop or when nothing was sent).
    prev_m_s: [f64; 2],
}

/// The actuation state machine of one rig.
#[derive(Clone, Debug)]
pub struct Actuator {
    arms: Vec<ArmSlot>,
    scene: Scene,
    px_per_m: f64,
    period_s: f64,
    ee_threshold_px: f64,
    seq: SeqGuard,
    active: Option<Active>,
    watchdog_tripped: bool,
    paused: bool,
    last_tick_ns: Option<u64>,
    accepted: u64,
    rejected: RejectCounts,
    bad_arm_states: u64,
    watchdog_trips: u64,
    source_losses: u64,
    /// Plant time of the last [`Actuator::source_lost_at`], ns: commands stamped at or
    /// before it were made by the source that is gone.
    source_lost_ns: Option<u64>,
}

fn norm2(v: [f64; 2]) -> f64 {
    v[0].hypot(v[1])
}

fn secs_to_ns(s: f64) -> u64 {
    // s is finite and positive (checked in `new`); `as` saturates.
    (s * 1e9).round() as u64
}

impl Actuator {
    /// An actuator for `arms`, with their calibration and limits from the scenario
    /// ([`Scenario::arm`]), `workspace.px_per_m`, `control.rate_hz`,
    /// `constraints.ee_obstacle_px` and the scene (obstacles and border walls) for the c₂
    /// guard.
    ///
    /// Fails with [`ActuationError::NoArms`], [`ActuationError::DuplicateArm`], or
    /// [`ActuationError::Invalid`] for a non-positive or non-finite rate, scale, limit or
    /// threshold (a validated scenario has none).
    pub fn new(scenario: &Scenario, arms: &[ArmName]) -> Result<Actuator, ActuationError> {
        if arms.is_empty() {
            return Err(ActuationError::NoArms);
        }
        let positive = |key: String, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(ActuationError::Invalid {
                    key,
                    value: v,
                    expected: "a positive number",
                })
            }
        };
        positive("control.rate_hz".into(), scenario.control.rate_hz)?;
        positive("workspace.px_per_m".into(), scenario.workspace.px_per_m)?;
        let thr = scenario.constraints.ee_obstacle_px;
        if !(thr.is_finite() && thr >= 0.0) {
            return Err(ActuationError::Invalid {
                key: "constraints.ee_obstacle_px".into(),
                value: thr,
                expected: "a number ≥ 0",
            });
        }
        let mut slots = Vec::with_capacity(arms.len());
        for (i, &a) in arms.iter().enumerate() {
            if arms[..i].contains(&a) {
                return Err(ActuationError::DuplicateArm(a.as_str()));
            }
            let spec = scenario.arm(a);
            positive(
                format!("arms.{}.max_speed_m_s", a.as_str()),
                spec.max_speed_m_s,
            )?;
            positive(
                format!("arms.{}.max_accel_m_s2", a.as_str()),
                spec.max_accel_m_s2,
            )?;
            if !(spec.yaw_deg.is_finite() && spec.base_px.is_finite()) {
                return Err(ActuationError::Invalid {
                    key: format!("arms.{}.yaw_deg", a.as_str()),
                    value: spec.yaw_deg,
                    expected: "a finite calibration",
                });
            }
            slots.push(ArmSlot {
                spec,
                state: None,
                prev_m_s: [0.0; 2],
            });
        }
        Ok(Actuator {
            arms: slots,
            scene: scenario.scene(),
            px_per_m: scenario.workspace.px_per_m,
            period_s: 1.0 / scenario.control.rate_hz,
            ee_threshold_px: thr,
            seq: SeqGuard::default(),
            active: None,
            watchdog_tripped: false,
            paused: false,
            last_tick_ns: None,
            accepted: 0,
            rejected: RejectCounts::default(),
            bad_arm_states: 0,
            watchdog_trips: 0,
            source_losses: 0,
            source_lost_ns: None,
        })
    }

    /// The control period, s.
    pub fn period_s(&self) -> f64 {
        self.period_s
    }

    fn index(&self, arm: ArmName) -> Option<usize> {
        self.arms.iter().position(|s| s.spec.name == arm)
    }

    /// Takes a velocity command from regulation, received at `now_ns` with the sender's `seq`
    /// and `stamp_ns`. Arms of the actuator that the command does not list get zero.
    ///
    /// Refuses (counted, nothing changes) with [`Reject::StaleSeq`] for a seq not newer than
    /// the last accepted one, [`Reject::FromFuture`] for a stamp more than
    /// [`MAX_FUTURE_SKEW_NS`] after `now_ns`, [`Reject::TooOld`] for a stamp older than
    /// [`MAX_COMMAND_AGE_PERIODS`] control periods, and [`Reject::UnknownArm`],
    /// [`Reject::DuplicateArm`], [`Reject::NonFinite`], [`Reject::Absurd`] for a bad arm
    /// entry.
    pub fn on_command(
        &mut self,
        now_ns: u64,
        seq: u64,
        stamp_ns: u64,
        cmd: &VelocityCommand,
    ) -> Result<(), Reject> {
        match self.check_command(now_ns, seq, stamp_ns, cmd) {
            Ok(vel_px_s) => {
                self.seq.accept(seq);
                self.active = Some(Active {
                    vel_px_s,
                    hold: cmd.hold,
                    received_ns: now_ns,
                    frame: cmd.source_seq,
                });
                self.watchdog_tripped = false;
                self.accepted += 1;
                Ok(())
            }
            Err(r) => {
                self.rejected.count(&r);
                Err(r)
            }
        }
    }

    fn check_command(
        &self,
        now_ns: u64,
        seq: u64,
        stamp_ns: u64,
        cmd: &VelocityCommand,
    ) -> Result<Vec<Point>, Reject> {
        if let Some(last) = self.seq.last() {
            if seq <= last {
                return Err(Reject::StaleSeq { seq, last });
            }
        }
        if stamp_ns > now_ns.saturating_add(MAX_FUTURE_SKEW_NS) {
            return Err(Reject::FromFuture { stamp_ns, now_ns });
        }
        if let Some(lost_ns) = self.source_lost_ns.filter(|t| stamp_ns <= *t) {
            return Err(Reject::BeforeSourceLoss { stamp_ns, lost_ns });
        }
        let max_ns = secs_to_ns(MAX_COMMAND_AGE_PERIODS * self.period_s);
        let age_ns = now_ns.saturating_sub(stamp_ns);
        if age_ns > max_ns {
            return Err(Reject::TooOld { age_ns, max_ns });
        }
        let mut vel = vec![Point::ZERO; self.arms.len()];
        let mut seen = vec![false; self.arms.len()];
        for a in &cmd.arms {
            let arm = a.arm.as_str();
            let i = self.index(a.arm).ok_or(Reject::UnknownArm { arm })?;
            if seen[i] {
                return Err(Reject::DuplicateArm { arm });
            }
            seen[i] = true;
            if !a.vel_px_s.is_finite() {
                return Err(Reject::NonFinite { arm });
            }
            let speed_px_s = a.vel_px_s.norm();
            if speed_px_s > ABSURD_SPEED_PX_S {
                return Err(Reject::Absurd { arm, speed_px_s });
            }
            vel[i] = a.vel_px_s;
        }
        Ok(vel)
    }

    /// Takes an arm's state, received at `now_ns`. A fault or an e-stop of any arm pauses
    /// every arm (zero commands, `pause_requested`); when the last one clears, the command
    /// that was running is dropped, so the arms move again only on a command accepted after
    /// the pause.
    ///
    /// Refuses (counted, ignored) a state of an arm not actuated here or with a non-finite
    /// end-effector position.
    pub fn on_arm_state(
        &mut self,
        now_ns: u64,
        arm: ArmName,
        state: &ArmView,
    ) -> Result<(), ArmStateError> {
        let Some(i) = self.index(arm) else {
            self.bad_arm_states += 1;
            return Err(ArmStateError::UnknownArm(arm.as_str()));
        };
        if !state.ee_px.is_finite() {
            self.bad_arm_states += 1;
            return Err(ArmStateError::NonFinite(arm.as_str()));
        }
        self.arms[i].state = Some((state.clone(), now_ns));
        let paused = self.arms.iter().any(|s| {
            matches!(
                s.state.as_ref().map(|(st, _)| &st.mode),
                Some(ArmReadiness::Fault(_) | ArmReadiness::Estop)
            )
        });
        if paused != self.paused {
            self.active = None;
            self.paused = paused;
        }
        Ok(())
    }

    /// Whether an arm is faulted or in e-stop.
    pub fn pause_requested(&self) -> bool {
        self.paused
    }

    fn watchdog_ns(&self) -> u64 {
        secs_to_ns(WATCHDOG_PERIODS * self.period_s)
    }

    /// The earliest time (same clock as `now_ns`, ns) at which a [`Actuator::tick`] trips the
    /// watchdog if no fresh command is accepted before: one nanosecond past
    /// [`WATCHDOG_PERIODS`] control periods after the running command was received. `None`
    /// when no command runs (nothing to expire). A realtime service arms a timer to this
    /// deadline so the stop is sent when the command expires, not at the next control tick.
    pub fn watchdog_deadline_ns(&self) -> Option<u64> {
        self.active.as_ref().map(|a| {
            a.received_ns
                .saturating_add(self.watchdog_ns())
                .saturating_add(1)
        })
    }

    /// The command source (regulation) is known to be gone — its liveliness token was
    /// withdrawn: it crashed, was stopped, or lost its connection. The running command is
    /// dropped as if the watchdog had tripped (counted as a trip and in
    /// [`ActuationStatus::source_losses`]), so the next tick commands zero at once instead of
    /// waiting out the watchdog; a command accepted afterwards runs again as usual. Returns
    /// whether a command was running. No-op (`false`) when none was.
    /// [`Actuator::source_lost`] at plant time `now_ns` (realtime), and from then on refuses
    /// every command stamped at or before `now_ns` ([`Reject::BeforeSourceLoss`]): a command
    /// the gone source sent just before it went, still queued behind the token's withdrawal,
    /// would otherwise start the arms again until the watchdog. A restarted source answers
    /// later frames, whose stamps are after the loss. Not for lockstep, where plant time
    /// stands still while the plant waits, so a restarted regulation answers the very frame
    /// of the loss.
    pub fn source_lost_at(&mut self, now_ns: u64) -> bool {
        self.source_lost_ns = Some(now_ns);
        self.source_lost()
    }

    pub fn source_lost(&mut self) -> bool {
        if self.active.take().is_none() {
            return false;
        }
        self.watchdog_tripped = true;
        self.watchdog_trips += 1;
        self.source_losses += 1;
        true
    }

    /// One control step at `now_ns`: the commands to send and the status (see the crate
    /// documentation for the order of stops, guard and limits). Time going backwards counts
    /// as dt = 0 (the acceleration limit then keeps the previous velocity).
    pub fn tick(&mut self, now_ns: u64) -> TickOutput {
        self.tick_for(now_ns, 0)
    }

    /// [`Actuator::tick`] for commands that hold for `horizon_ns` after `now_ns`: the
    /// watchdog trips already when the running command runs out before `now_ns +
    /// horizon_ns`. A lockstep service ticks with a horizon of one control period, since
    /// the plant applies a tick's commands for the whole period that follows (plant time
    /// jumps by one period), so a command that expires within it must not be sent for it.
    /// A realtime service ticks at the instant itself (horizon 0).
    pub fn tick_for(&mut self, now_ns: u64, horizon_ns: u64) -> TickOutput {
        let (out, effects) = self.preview(now_ns, horizon_ns);
        self.commit(&effects);
        out
    }

    /// What [`Actuator::tick_for`] would send and report, without changing the actuator:
    /// the output and the tick's effects on the state (the time of the last tick, the
    /// velocities sent — the start of the next acceleration limit — and a watchdog trip),
    /// to be applied with [`Actuator::commit`] once the commands are known to have been
    /// used. A lockstep service sends such a *provisional* tick for a frame that may bring
    /// no command (module docs of the `service` module) and commits it only when none came.
    pub fn preview(&self, now_ns: u64, horizon_ns: u64) -> (TickOutput, TickEffects) {
        let dt_s = match self.last_tick_ns {
            Some(t) => now_ns.saturating_sub(t) as f64 * 1e-9,
            None => self.period_s,
        };
        let watchdog_ns = self.watchdog_ns();
        let until_ns = now_ns.saturating_add(horizon_ns);
        let trip = self
            .active
            .as_ref()
            .filter(|a| until_ns.saturating_sub(a.received_ns) > watchdog_ns)
            .map(|a| a.received_ns);
        let active = if trip.is_some() {
            None
        } else {
            self.active.as_ref()
        };
        let watchdog_tripped = self.watchdog_tripped || trip.is_some();
        let state_max_ns = secs_to_ns(ARM_STATE_MAX_AGE_PERIODS * self.period_s);
        let hold = active.is_some_and(|a| a.hold);
        let mut commands = Vec::with_capacity(self.arms.len());
        let mut statuses = Vec::with_capacity(self.arms.len());
        let mut sent = Vec::with_capacity(self.arms.len());
        for i in 0..self.arms.len() {
            let slot = &self.arms[i];
            let name = slot.spec.name;
            let (mode, ee, stale) = match &slot.state {
                Some((st, at)) => (
                    Some(st.mode),
                    Some(st.ee_px),
                    now_ns.saturating_sub(*at) > state_max_ns,
                ),
                None => (None, None, true),
            };
            let mut status = ArmStatus {
                arm: name,
                mode,
                state_stale: stale,
                vel_m_s: None,
                limited: false,
                guard_active: false,
                watchdog_tripped,
                ee_clearance_px: ee.map(|p| self.scene.clearance(p).0),
            };
            if mode == Some(ArmReadiness::Estop) {
                // never command an arm in e-stop
                sent.push([0.0; 2]);
                statuses.push(status);
                continue;
            }
            let run = match (active, ee) {
                (Some(a), Some(p))
                    if !self.paused
                        && !a.hold
                        && !stale
                        && mode == Some(ArmReadiness::Operational) =>
                {
                    Some((a.vel_px_s[i], p))
                }
                _ => None,
            };
            let v = match run {
                None => [0.0; 2],
                Some((v_px, p)) => {
                    let (v, limited, guarded) = self.shape_velocity(i, p, v_px, dt_s);
                    status.limited = limited;
                    status.guard_active = guarded;
                    v
                }
            };
            let v = if v[0].is_finite() && v[1].is_finite() {
                v
            } else {
                [0.0; 2]
            };
            sent.push(v);
            status.vel_m_s = Some(v);
            commands.push(ArmCommand {
                arm: name,
                vel_m_s: v,
                frame: active.map_or(0, |a| a.frame),
            });
            statuses.push(status);
        }
        let out = TickOutput {
            commands,
            status: ActuationStatus {
                arms: statuses,
                accepted: self.accepted,
                rejected: self.rejected.clone(),
                bad_arm_states: self.bad_arm_states,
                watchdog_trips: self.watchdog_trips + u64::from(trip.is_some()),
                source_losses: self.source_losses,
                hold,
                pause_requested: self.paused,
            },
        };
        let effects = TickEffects {
            at_ns: now_ns,
            trip,
            sent_m_s: sent,
        };
        (out, effects)
    }

    /// Applies the effects of a [`Actuator::preview`]: the tick becomes the last one, its
    /// velocities the start of the next acceleration limit, and its watchdog trip (if any)
    /// is counted and ends the command it expired — unless that command is no longer the
    /// running one (a fresh command was accepted, or it was dropped since).
    pub fn commit(&mut self, effects: &TickEffects) {
        self.last_tick_ns = Some(
            self.last_tick_ns
                .map_or(effects.at_ns, |t| t.max(effects.at_ns)),
        );
        if let Some(received_ns) = effects.trip {
            if self
                .active
                .as_ref()
                .is_some_and(|a| a.received_ns == received_ns)
            {
                self.active = None;
                self.watchdog_tripped = true;
                self.watchdog_trips += 1;
            }
        }
        for (slot, v) in self.arms.iter_mut().zip(&effects.sent_m_s) {
            slot.prev_m_s = *v;
        }
    }

    /// Guard, limits, guard: the base-frame velocity (m/s) for arm `i` at `p` asked to move
    /// at `v_px` (px/s), with whether a limit and whether the guard acted.
    fn shape_velocity(&self, i: usize, p: Point, v_px: Point, dt_s: f64) -> ([f64; 2], bool, bool) {
        let slot = &self.arms[i];
        let spec = &slot.spec;
        let (v_px, g1) = self.guard(p, v_px);
        let mut v = spec.image_vec_to_base(v_px, self.px_per_m);
        let mut limited = false;
        let speed = norm2(v);
        if speed > spec.max_speed_m_s {
            let k = spec.max_speed_m_s / speed;
            v = [v[0] * k, v[1] * k];
            limited = true;
        }
        let dv_max = spec.max_accel_m_s2 * dt_s.max(0.0);
        let prev = slot.prev_m_s;
        let dv = [v[0] - prev[0], v[1] - prev[1]];
        let dvn = norm2(dv);
        if dvn > dv_max {
            let k = dv_max / dvn;
            v = [prev[0] + dv[0] * k, prev[1] + dv[1] * k];
            limited = true;
        }
        let (g_px, g2) = self.guard(p, spec.base_vec_to_image(v, self.px_per_m));
        if g2 {
            v = spec.image_vec_to_base(g_px, self.px_per_m);
        }
        (v, limited, g1 || g2)
    }

    /// The hard c₂ guard: `v` (px/s) at end-effector position `p` (px) with every approach
    /// that would bring `p` closer than `constraints.ee_obstacle_px` to an obstacle within
    /// the look-ahead T removed, and whether anything was removed.
    ///
    /// Every obstacle edge (scenario obstacles and border walls) within reach gives a
    /// half-plane: with d_e the distance to the edge and n_e the unit direction to its closest
    /// point (its inward normal when `p` is on it), the approach speed v·n_e may not exceed
    /// max(0, (d_e − threshold) / T). Each edge is convex, so the whole straight motion over
    /// T then keeps at least min(d_e, threshold) from it: approach stops at the threshold,
    /// while moving away or sliding along the obstacle stays allowed. Using edges rather than
    /// only the single closest point also covers corners and concave obstacles. Inside an
    /// obstacle (a collision already) only moving deeper is removed. The half-planes are met
    /// by cyclic projection (each projection only shortens v); if [`GUARD_MAX_PASSES`] do
    /// not suffice, zero is returned.
    pub fn guard(&self, p: Point, v: Point) -> (Point, bool) {
        let t = GUARD_LOOKAHEAD_PERIODS * self.period_s;
        let thr = self.ee_threshold_px;
        let reach = thr + v.norm() * t + GUARD_REACH_MARGIN_PX;
        let mut planes: Vec<(Point, f64)> = Vec::new();
        for o in self.scene.obstacles() {
            let poly = &o.polygon;
            if poly.aabb().dist_to_point(p) > reach {
                continue;
            }
            if poly.contains(p) {
                let q = poly.closest_boundary_point(p);
                if let Some(n) = (p - q).normalized() {
                    planes.push((n, 0.0));
                    continue;
                }
                // on the boundary: the edges below give the inward normals
            }
            let orient = poly.signed_area().signum();
            for e in poly.edges() {
                let q = e.closest_point(p);
                let d = q.dist(p);
                if d > reach {
                    continue;
                }
                let n = if d > GUARD_CONTACT_PX {
                    (q - p) / d
                } else {
                    match ((e.b - e.a).perp() * orient).normalized() {
                        Some(n) => n,
                        None => continue, // a zero-length edge
                    }
                };
                planes.push((n, ((d - thr) / t).max(0.0)));
            }
        }
        let violated = |v: Point| {
            planes
                .iter()
                .any(|&(n, allowed)| v.dot(n) > allowed + GUARD_TOLERANCE_PX_S)
        };
        if !violated(v) {
            return (v, false);
        }
        let mut w = v;
        for _ in 0..GUARD_MAX_PASSES {
            for &(n, allowed) in &planes {
                let excess = w.dot(n) - allowed;
                if excess > 0.0 {
                    w -= n * excess;
                }
            }
            if !violated(w) {
                return (w, true);
            }
        }
        (Point::ZERO, true)
    }
}

#[cfg(test)]
mod tests;
