//! The actuation service: `regulation/command` (image-space velocities) and the arms' states
//! in; one `actuation/arm/<arm>/command` per arm (m/s, base frame) and `actuation/status` out.
//!
//! Lockstep: the actuator ticks once per accepted command, at the command's plant time, so
//! every observation frame that reaches regulation gets exactly one command per arm (the
//! *command answer*, tagged with the frame it answers). Its watchdog counts in plant time,
//! in frames: see "The lockstep watchdog" below. Realtime: it ticks on the wall clock at the
//! control rate, and also
//!
//! * **at the watchdog's deadline** ([`Actuator::watchdog_deadline_ns`]): a timer is armed to
//!   the instant the running command expires, so the zero command leaves when regulation has
//!   been silent for [`crate::WATCHDOG_PERIODS`] control periods, not up to one tick later.
//!   This also keeps the gap in the arms' command stream below the arms' own command timeout
//!   (the simulated arm faults with `CommandTimeout` after 100 ms of silence in a moving
//!   stream; a watchdog checked only on the 40 ms tick let it reach 120 ms, so the arms
//!   faulted whenever regulation stopped, and stayed faulted after it came back);
//! * **when regulation's liveliness token goes away** (`@alive/regulation` deleted): the
//!   process crashed (its connection closes and the router withdraws its token at once), was
//!   stopped (a graceful exit undeclares the token), or lost the network. There is no point
//!   in waiting out the watchdog for a source that is known to be gone, so the running
//!   command is dropped and zero is sent at once ([`Actuator::source_lost`]). A command
//!   accepted later (regulation restarted, or reconnected) runs as usual; the token is not
//!   required to accept commands (only its withdrawal acts), so a publisher without one — a
//!   test, a tool — still drives the arms under the watchdog. This covers SIGTERM as well as
//!   SIGKILL without regulation having to publish a halt before it exits; the watchdog stays
//!   the backstop for a regulation that is alive but silent.
//!
//! In lockstep a lost source only drops the running command (the plant waits for the
//! commands of each frame, so a silent regulation moves nothing).
//!
//! # The lockstep watchdog
//!
//! In lockstep there is no wall clock to expire a command on: plant time moves only when the
//! plant steps, one control period per frame. A frame can bring no command — its
//! observation was lost on the way to perception (the fault injector, or a lossy camera
//! link), or its answer was refused on the way — and the plant, which learns from its
//! publisher that it lost a frame, steps over it; the arm keeps the velocity of its last
//! command for that period, as it would in realtime while actuation repeats it. The
//! watchdog is counted in frames, on the same rule as in realtime (no fresh command for
//! [`crate::WATCHDOG_PERIODS`] = 2 control periods → zero):
//!
//! * when the arm states of a frame have come (every actuated arm's, with one stamp), and
//!   the last accepted command is at least two frames old (its stamp — regulation stamps a
//!   command with its frame's — is more than 1.5 periods before the frame's), actuation
//!   sends at once its *own answer* to the frame: a provisional tick at the frame's time,
//!   [`Actuator::preview`] with a horizon of one period (the commands hold until the next
//!   frame), stamped with the frame's stamp and tagged with the frame of the command it
//!   continues (never the frame itself). The command ran out within that period, so the
//!   answer is zero: the arm comes to rest two periods after its last command, well before
//!   its own 100 ms command timeout would fault it. Nothing is published on
//!   `actuation/status` for it (regulation's inputs stay those of the frames it answers);
//!   the trip shows in the `watchdog_trips` of the next status;
//! * the plant steps a frame whose observation went out on the command answers (tag = the
//!   frame), and a lost frame at least two frames after the last frame it stepped on
//!   command answers on actuation's own answers (stamp = the frame's): both sides apply
//!   the one rule [`dom_runtime::clock::lockstep::own_answer_due`] to the same stamps, so
//!   they agree on which frames actuation answers itself with no message between them for
//!   it. A lost frame right after an answered one is stepped over
//!   at once: one lost frame is tolerated;
//! * the provisional tick is committed ([`Actuator::commit`]: the trip counted in
//!   `watchdog_trips`, the velocities the start of the next acceleration limit) as soon as
//!   a newer frame shows that no command answered its frame — the plant used it — and
//!   dropped when a command for its frame is accepted (the plant then steps on that).
//!
//! Everything here is a function of the frames and their stamps, so a lockstep run with
//! lost frames is the same run for a seed and a fault spec. Realtime keeps the wall-clock
//! watchdog above.

use crate::{ActuationStatus, Actuator, ArmReadiness, ArmView, TickEffects};
use dom_proto::keys::Service;
use dom_proto::msg::{ActuationReport, ArmActuation, ArmCommand, ArmState, VelocityCommand};
use dom_proto::scenario::{ArmName, ClockKind};
use dom_proto::Scenario;
use dom_runtime::{Node, PlantClock, Publisher, Qos, RuntimeError, ServeError, Shutdown};
use std::time::Duration;
use zenoh::sample::SampleKind;

/// The actuator's view of a reported arm state.
pub fn arm_state_of(s: &ArmState) -> ArmView {
    let mode = if s.estop {
        ArmReadiness::Estop
    } else {
        match s.mode {
            dom_proto::msg::ArmMode::Operational => ArmReadiness::Operational,
            dom_proto::msg::ArmMode::Idle => ArmReadiness::Idle,
            dom_proto::msg::ArmMode::Fault(code) => ArmReadiness::Fault(code),
        }
    };
    ArmView {
        mode,
        ee_px: s.ee_px,
    }
}

/// The wire report of an actuator status.
pub fn report_of(s: &ActuationStatus) -> ActuationReport {
    let r = &s.rejected;
    ActuationReport {
        arms: s
            .arms
            .iter()
            .map(|a| ArmActuation {
                arm: a.arm,
                sent_m_s: a.vel_m_s,
                limited: a.limited,
                guard_active: a.guard_active,
                watchdog_tripped: a.watchdog_tripped,
                ee_clearance_px: a.ee_clearance_px,
            })
            .collect(),
        accepted: s.accepted,
        rejected: r.stale_seq
            + r.from_future
            + r.too_old
            + r.non_finite
            + r.absurd
            + r.duplicate_arm
            + r.unknown_arm,
        watchdog_trips: s.watchdog_trips,
        hold: s.hold,
        pause_requested: s.pause_requested,
    }
}

struct Outputs {
    arms: Vec<(ArmName, Publisher<ArmCommand>)>,
    status: Publisher<ActuationReport>,
}

impl Outputs {
    /// Ticks at `now_ns` (commands holding for `horizon_ns`) and sends the status and the
    /// commands.
    async fn send(
        &self,
        act: &mut Actuator,
        now_ns: u64,
        horizon_ns: u64,
    ) -> Result<(), ServeError> {
        let out = act.tick_for(now_ns, horizon_ns);
        // the status first: in lockstep the commands let the plant step and the next
        // state reach regulation, which must have this tick's pause request queued by then
        self.status.put(now_ns, &report_of(&out.status)).await?;
        self.commands(&out.commands, now_ns).await
    }

    async fn commands(&self, commands: &[ArmCommand], now_ns: u64) -> Result<(), ServeError> {
        for c in commands {
            if let Some((_, p)) = self.arms.iter().find(|(a, _)| *a == c.arm) {
                p.put(now_ns, c).await?;
            }
        }
        Ok(())
    }
}

/// Lockstep: which frames actuation answers itself (module docs, "The lockstep watchdog").
struct LockstepWatchdog {
    arms: Vec<ArmName>,
    period_ns: u64,
    /// The newest frame (arm-state stamp) and the actuated arms whose state of it came.
    frame_ns: Option<u64>,
    reported: Vec<ArmName>,
    /// Whether the own answer to `frame_ns` was considered (sent, or not due).
    considered: bool,
    /// Stamp of the last accepted command.
    last_command_ns: Option<u64>,
    /// The provisional tick sent as the own answer to a frame (its stamp), until a newer
    /// frame commits it or a command for its frame drops it.
    pending: Option<(u64, TickEffects)>,
}

impl LockstepWatchdog {
    fn new(arms: &[ArmName], period_s: f64) -> LockstepWatchdog {
        LockstepWatchdog {
            arms: arms.to_vec(),
            period_ns: dom_runtime::clock::lockstep::period_ns(period_s),
            frame_ns: None,
            reported: Vec::new(),
            considered: false,
            last_command_ns: None,
            pending: None,
        }
    }

    /// A plant message or an accepted command stamped `stamp_ns`: a provisional tick of an
    /// older frame that no command answered was used by the plant, so it is committed.
    fn newer(&mut self, act: &mut Actuator, stamp_ns: u64) {
        if let Some((at, effects)) = &self.pending {
            if stamp_ns > *at {
                if effects.trips() {
                    tracing::debug!(
                        frame_ns = at,
                        "lockstep watchdog: two frames without a command, the arms got zero"
                    );
                }
                act.commit(effects);
                self.pending = None;
            }
        }
    }

    /// The state of `arm` stamped `stamp_ns` was taken; true when this completes a frame
    /// that actuation must answer itself (module docs).
    fn arm_state(&mut self, arm: ArmName, stamp_ns: u64) -> bool {
        if self.frame_ns.is_none_or(|f| stamp_ns > f) {
            self.frame_ns = Some(stamp_ns);
            self.reported.clear();
            self.considered = false;
        }
        if self.frame_ns != Some(stamp_ns) || self.considered {
            return false;
        }
        if !self.reported.contains(&arm) {
            self.reported.push(arm);
        }
        if !self.arms.iter().all(|a| self.reported.contains(a)) {
            return false;
        }
        self.considered = true;
        dom_runtime::clock::lockstep::own_answer_due(stamp_ns, self.last_command_ns, self.period_ns)
    }

    /// A command stamped `stamp_ns` was accepted: it answers its frame, so an own answer to
    /// that frame is dropped (the plant steps on the command's).
    fn command(&mut self, stamp_ns: u64) {
        self.last_command_ns = Some(stamp_ns);
        self.considered = true;
        if self.pending.as_ref().is_some_and(|(at, _)| *at == stamp_ns) {
            self.pending = None;
        }
    }
}

/// Serves until `shutdown` fires.
pub async fn serve(
    node: &Node,
    scenario: &Scenario,
    clock: ClockKind,
    shutdown: Shutdown,
) -> Result<(), ServeError> {
    let arms = scenario
        .object
        .as_ref()
        .map(|o| o.arms())
        .unwrap_or_default();
    let mut act =
        Actuator::new(scenario, &arms).map_err(|e| ServeError::setup(Service::Actuation, e))?;
    let keys = node.keys();
    let mut cmds = node
        .subscriber::<VelocityCommand>(keys.velocity_command())
        .await?;
    let mut states = node.subscriber::<ArmState>(keys.arm_state_all()).await?;
    let mut pubs = Vec::new();
    for &a in &arms {
        pubs.push((
            a,
            node.publisher::<ArmCommand>(keys.arm_command(a), Qos::Command)
                .await?,
        ));
    }
    let outputs = Outputs {
        arms: pubs,
        status: node
            .publisher::<ActuationReport>(keys.actuation_status(), Qos::Command)
            .await?,
    };
    // regulation's liveliness token: its withdrawal stops the arms at once (module docs)
    let regulation_alive = node
        .session()
        .liveliness()
        .declare_subscriber(keys.alive(Service::Regulation))
        .history(true)
        .await
        .map_err(RuntimeError::Zenoh)?;
    let mut alive_open = true;
    let mut plant_time = PlantClock::new(clock);
    let period = Duration::from_secs_f64(act.period_s());
    // lockstep: a tick's commands hold for the period until the next frame
    let horizon_ns = match clock {
        ClockKind::Lockstep => period.as_nanos() as u64,
        ClockKind::Realtime => 0,
    };
    let mut lockstep = LockstepWatchdog::new(&arms, act.period_s());
    let mut ticker = tokio::time::interval(period);
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    node.announce().await?;
    loop {
        // realtime: the wall instant at which the running command expires (the plant clock
        // runs at wall speed between plant messages)
        let watchdog_at = match (clock, act.watchdog_deadline_ns()) {
            (ClockKind::Realtime, Some(d)) => Some(
                tokio::time::Instant::now()
                    + Duration::from_nanos(d.saturating_sub(plant_time.now_ns())),
            ),
            _ => None,
        };
        // biased: the arm states of a frame are queued before its command (the plant
        // publishes them first), so handling them first makes lockstep runs deterministic.
        tokio::select! {
            biased;
            _ = shutdown.wait() => return Ok(()),
            s = regulation_alive.recv_async(), if alive_open => {
                match s {
                    Ok(s) if s.kind() == SampleKind::Delete => {
                        let was_running = if clock == ClockKind::Realtime {
                            act.source_lost_at(plant_time.now_ns())
                        } else {
                            act.source_lost()
                        };
                        tracing::warn!(was_running, "regulation's liveliness token is gone: arms stopped");
                        if clock == ClockKind::Realtime {
                            outputs.send(&mut act, plant_time.now_ns(), 0).await?;
                        }
                    }
                    Ok(_) => tracing::info!("regulation is alive"),
                    Err(_) => alive_open = false,
                }
            }
            _ = tokio::time::sleep_until(watchdog_at.unwrap_or_else(tokio::time::Instant::now)), if watchdog_at.is_some() => {
                // at (or just past) the deadline: this tick trips the watchdog and sends zero
                outputs.send(&mut act, plant_time.now_ns(), 0).await?;
            }
            r = states.recv() => {
                let Some(r) = r else { return Ok(()) };
                let stamp = r.msg.stamp_ns;
                if clock == ClockKind::Lockstep {
                    lockstep.newer(&mut act, stamp);
                }
                plant_time.observe(stamp);
                let s = &r.msg.body;
                if arms.contains(&s.arm) {
                    match act.on_arm_state(plant_time.now_ns(), s.arm, &arm_state_of(s)) {
                        Err(e) => {
                            node.stats().reject(&r.key, "arm_state");
                            tracing::warn!(key = %r.key, error = %e, "arm state refused");
                        }
                        Ok(()) if clock == ClockKind::Lockstep && lockstep.arm_state(s.arm, stamp) => {
                            // the frame may bring no command: actuation's own answer
                            let (out, effects) = act.preview(stamp, horizon_ns);
                            outputs.commands(&out.commands, stamp).await?;
                            lockstep.pending = Some((stamp, effects));
                        }
                        Ok(()) => {}
                    }
                }
            }
            r = cmds.recv() => {
                let Some(r) = r else { return Ok(()) };
                // "now" is the plant's time from its own messages only: a command's stamp is
                // what is being checked, so it must never move the clock (a command stamped
                // in the future would otherwise pass, and push every later one out as old)
                let now = plant_time.now_ns();
                if clock == ClockKind::Lockstep && r.msg.stamp_ns <= now {
                    // (the arm states of its frame came first and did this already, unless
                    // every one of them was lost)
                    lockstep.newer(&mut act, r.msg.stamp_ns);
                }
                match act.on_command(now, r.msg.seq, r.msg.stamp_ns, &r.msg.body) {
                    Ok(()) => {
                        if clock == ClockKind::Lockstep {
                            lockstep.command(r.msg.stamp_ns);
                            outputs.send(&mut act, now, horizon_ns).await?;
                        }
                    }
                    Err(e) => {
                        node.stats().reject(&r.key, "command");
                        tracing::warn!(key = %r.key, seq = r.msg.seq, error = %e, "command refused");
                    }
                }
            }
            _ = ticker.tick(), if clock == ClockKind::Realtime => {
                outputs.send(&mut act, plant_time.now_ns(), 0).await?;
            }
        }
    }
}
