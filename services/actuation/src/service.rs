//! The actuation service: `regulation/command` (image-space velocities) and the arms' states
//! in; one `actuation/arm/<arm>/command` per arm (m/s, base frame) and `actuation/status` out.
//!
//! Lockstep: the actuator ticks once per accepted command, at the command's plant time, so
//! every observation frame gets exactly one command per arm. Realtime: it ticks on the wall
//! clock at the control rate, and also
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
//! In lockstep neither acts on the plant: the plant waits for the commands of each frame, so
//! a silent regulation moves nothing; a lost source only drops the running command.

use crate::{ActuationStatus, Actuator, ArmMode, ArmState as ActArmState};
use dom_proto::keys::Service;
use dom_proto::msg::{ActuationReport, ArmActuation, ArmCommand, ArmState, VelocityCommand};
use dom_proto::scenario::{ArmName, ClockKind};
use dom_proto::Scenario;
use dom_runtime::{Node, PlantClock, Publisher, Qos, RuntimeError, ServeError, Shutdown};
use std::time::Duration;
use zenoh::sample::SampleKind;

/// The actuator's view of a reported arm state.
pub fn arm_state_of(s: &ArmState) -> ActArmState {
    let mode = if s.estop {
        ArmMode::Estop
    } else {
        match s.mode {
            dom_proto::msg::ArmMode::Operational => ArmMode::Operational,
            dom_proto::msg::ArmMode::Idle => ArmMode::Idle,
            dom_proto::msg::ArmMode::Fault(code) => ArmMode::Fault(format!("{code:?}")),
        }
    };
    ActArmState {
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
    async fn send(&self, act: &mut Actuator, now_ns: u64) -> Result<(), ServeError> {
        let out = act.tick(now_ns);
        // the status first: in lockstep the commands let the plant step and the next
        // state reach regulation, which must have this tick's pause request queued by then
        self.status.put(now_ns, &report_of(&out.status)).await?;
        for c in &out.commands {
            if let Some((_, p)) = self.arms.iter().find(|(a, _)| *a == c.arm) {
                p.put(now_ns, c).await?;
            }
        }
        Ok(())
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
                        let was_running = act.source_lost();
                        tracing::warn!(was_running, "regulation's liveliness token is gone: arms stopped");
                        if clock == ClockKind::Realtime {
                            outputs.send(&mut act, plant_time.now_ns()).await?;
                        }
                    }
                    Ok(_) => tracing::info!("regulation is alive"),
                    Err(_) => alive_open = false,
                }
            }
            _ = tokio::time::sleep_until(watchdog_at.unwrap_or_else(tokio::time::Instant::now)), if watchdog_at.is_some() => {
                // at (or just past) the deadline: this tick trips the watchdog and sends zero
                outputs.send(&mut act, plant_time.now_ns()).await?;
            }
            r = states.recv() => {
                let Some(r) = r else { return Ok(()) };
                plant_time.observe(r.msg.stamp_ns);
                let s = &r.msg.body;
                if arms.contains(&s.arm) {
                    if let Err(e) = act.on_arm_state(plant_time.now_ns(), s.arm, &arm_state_of(s)) {
                        node.stats().reject(&r.key, "arm_state");
                        tracing::warn!(key = %r.key, error = %e, "arm state refused");
                    }
                }
            }
            r = cmds.recv() => {
                let Some(r) = r else { return Ok(()) };
                // "now" is the plant's time from its own messages only: a command's stamp is
                // what is being checked, so it must never move the clock (a command stamped
                // in the future would otherwise pass, and push every later one out as old)
                let now = plant_time.now_ns();
                match act.on_command(now, r.msg.seq, r.msg.stamp_ns, &r.msg.body) {
                    Ok(()) => {
                        if clock == ClockKind::Lockstep {
                            outputs.send(&mut act, now).await?;
                        }
                    }
                    Err(e) => {
                        node.stats().reject(&r.key, "command");
                        tracing::warn!(key = %r.key, seq = r.msg.seq, error = %e, "command refused");
                    }
                }
            }
            _ = ticker.tick(), if clock == ClockKind::Realtime => {
                outputs.send(&mut act, plant_time.now_ns()).await?;
            }
        }
    }
}
