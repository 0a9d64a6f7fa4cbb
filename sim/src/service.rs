//! The plant on the key space: what the hardware (two arms and a camera) would publish and
//! accept.
//!
//! Out: `plant/observation` (camera frames), `plant/camera` (the rendered image of each frame,
//! when [`PlantOptions::pixels`] is set), `plant/arm/<arm>/state` (with every frame),
//! `plant/truth` (ground truth, for evaluation only). In: `actuation/arm/<arm>/command`, and
//! the queryables `plant/rpc/estop` and `plant/rpc/clear_fault`.
//!
//! Two clocks (docs/design.md, "Time"):
//! * **lockstep**: the camera runs at the control rate, so each frame gets one command per
//!   arm. After publishing frame k the plant waits until every grasping arm actuation
//!   commands — every grasping arm unless the e-stop is engaged (actuation never commands an
//!   arm in e-stop) — has a command answering frame k (its `frame` = k), or
//!   [`PlantOptions::lockstep_timeout`] of wall time passes: a *miss*, logged and counted,
//!   and the plant steps with what it has. Waiting on faulted and idle arms too (actuation
//!   answers each frame with zero for them) keeps the plant in lock with regulation when no
//!   arm is operational: actuation answers a frame only once regulation has answered it, so
//!   the plant never runs ahead of regulation, and a run with an arm fault is the same run
//!   for a seed. Only during an e-stop, a wall-clock event by nature, does the plant wait
//!   for nobody. Then it applies the commands and steps one control period. Deterministic
//!   for a seed.
//!   A frame whose observation the fault injector lost (the publisher says so) cannot be
//!   answered by regulation. Right after a frame stepped on its commands, the plant steps
//!   over it at once (the arms keep their last commands for that period); from the second
//!   frame after the last one stepped on commands (its stamp more than 1.5 control periods
//!   later) it waits instead for actuation's *own answer* (its lockstep watchdog's zeros,
//!   stamped with the frame's stamp), provided every grasping arm's state of the frame went
//!   out (actuation answers only a frame whose arm states it has). Actuation applies the same
//!   rule to the same stamps (dom-actuation, "The lockstep watchdog"), so an arm stops two
//!   periods after its last command instead of faulting on its own command timeout, and the
//!   run stays the same for a seed and a fault spec.
//!   With [`PlantOptions::idle_pacing`] (the distributed `dom serve plant`), when nobody
//!   drives it — every needed command of a frame is zero and the grasping arms are at rest
//!   (a finished task that regulation answers with holds, or no operational arm at all) —
//!   for longer than [`LOCKSTEP_IDLE_PACING_S`] of plant time, it paces itself to
//!   the wall clock (one control period of wall time per frame) instead of spinning the
//!   whole stack at full speed; it steps at full speed again as soon as a frame's commands
//!   move an arm. Pacing only delays steps, so a run stays the same for a seed.
//! * **realtime**: the plant steps on the wall clock every [`REALTIME_TICK_MS`] and publishes
//!   each camera frame (30 Hz by default) as it is captured, and the arms' states also in
//!   between, at [`REALTIME_ARM_STATE_HZ`]; commands apply when they arrive.
//!   One step covers at most [`REALTIME_MAX_STEP_MS`]: when the plant's own process is held
//!   up for longer (a loaded machine), plant time slips behind the wall clock instead of
//!   jumping ahead. A jump would be a stretch of simulated time in which no command could
//!   arrive — the arms would see their command stream fall silent for the length of the
//!   stall and fault (`CommandTimeout`), although every command was sent on time.

use crate::arm::ArmCommand as SimCommand;
use crate::{Plant, SimError};
use dom_proto::keys::Service;
use dom_proto::msg::plant::{CameraImage, ClearFaultRequest, EstopRequest, PlantReply};
use dom_proto::msg::{ArmCommand, ArmState, Observation, Truth};
use dom_proto::scenario::{ArmName, ClockKind};
use dom_proto::Scenario;
use dom_runtime::typed::{queryable, request_of, respond};
use dom_runtime::{Node, Publisher, Qos, Received, RpcFailure, ServeError, Shutdown, Subscriber};
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// Wall-clock period of the realtime stepping loop, ms (the physics substeps inside each call
/// of `step` stay at the fixed substep rate).
pub const REALTIME_TICK_MS: u64 = 2;

/// Realtime: the rate at which the arms' states are published between camera frames, Hz
/// (each frame also carries them). A real arm streams its state far faster than the camera
/// (the Flexiv RDK at 1 kHz); 100 Hz lets actuation's guard and a stop measurement see the
/// arms within 10 ms instead of a camera period (33 ms), at 200 small messages a second.
/// Lockstep keeps one state per arm and frame (the frames are the clock there).
pub const REALTIME_ARM_STATE_HZ: f64 = 100.0;

/// Realtime: the longest step the plant makes at once, ms; wall time beyond it (the plant
/// process was not scheduled) is let slip. Well below the arms' default command timeout
/// (100 ms) and the camera period (33 ms).
pub const REALTIME_MAX_STEP_MS: f64 = 20.0;

/// Lockstep: after this much plant time of idle frames in a row (every needed command zero,
/// the grasping arms at rest), s, the plant steps at most once per control period of wall
/// time, until a frame's commands move an arm again.
pub const LOCKSTEP_IDLE_PACING_S: f64 = 1.0;

/// Options of the plant service.
#[derive(Clone, Debug)]
pub struct PlantOptions {
    pub clock: ClockKind,
    pub seed: u64,
    /// Lockstep: how long to wait for the commands of a frame before stepping anyway.
    pub lockstep_timeout: Duration,
    /// Lockstep: pace an undriven plant to the wall clock (module docs). On for `dom serve
    /// plant`, where nobody ends the run; off for the embedded `dom run`, whose driver ends
    /// it at the final phase or the time limit, and where a task paused on a fault must not
    /// turn its remaining seconds into wall time.
    pub idle_pacing: bool,
    /// The rendered camera: when set, every frame is also drawn ([`crate::pixels`]) and
    /// published on `plant/camera` right after its observation.
    pub pixels: Option<crate::pixels::RenderOptions>,
}

impl PlantOptions {
    pub fn new(clock: ClockKind, seed: u64) -> PlantOptions {
        PlantOptions {
            clock,
            seed,
            lockstep_timeout: Duration::from_secs(30),
            idle_pacing: false,
            pixels: None,
        }
    }
}

/// Counters of the plant service.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PlantCounters {
    pub frames: u64,
    /// Lockstep frames stepped without every command.
    pub misses: u64,
    /// Commands the arms refused.
    pub refused: u64,
    /// Lockstep frames the fault injector (dom_runtime::faults) lost on the way out: stepped
    /// over at once, or on actuation's own answer, without waiting for commands that cannot
    /// come (also counted as misses).
    pub lost: u64,
    /// Lost lockstep frames stepped on actuation's own answer (module docs).
    pub own_answers: u64,
}

struct Outputs {
    obs: Publisher<Observation>,
    /// `plant/camera`, when the rendered camera is on.
    camera: Option<Publisher<CameraImage>>,
    truth: Publisher<Truth>,
    arms: Vec<(ArmName, Publisher<ArmState>)>,
}

impl Outputs {
    /// Publishes the frame; also says whether fault injection lost the observation.
    async fn publish(&self, plant: &Plant) -> Result<(Observation, bool), ServeError> {
        let o = plant.observe();
        let stamp = o.stamp_ns;
        for (arm, p) in &self.arms {
            p.put(stamp, &plant.arm_state(*arm)).await?;
        }
        self.truth.put(plant.time_ns(), &plant.truth()).await?;
        let sent = self.obs.put_traced(stamp, &o).await?;
        self.publish_image(plant).await?;
        Ok((o, sent.fate == dom_runtime::Fate::Lost))
    }

    /// Publishes the frame's rendered image, when the rendered camera is on.
    async fn publish_image(&self, plant: &Plant) -> Result<(), ServeError> {
        if let (Some(p), Some(img)) = (&self.camera, plant.image()) {
            p.put(img.stamp_ns, img).await?;
        }
        Ok(())
    }

    /// Realtime: publishes the arms' states alone, stamped now (between frames).
    async fn publish_arm_states(&self, plant: &Plant) -> Result<(), ServeError> {
        for (arm, p) in &self.arms {
            p.put(plant.time_ns(), &plant.arm_state(*arm)).await?;
        }
        Ok(())
    }

    /// Lockstep: publishes the frame; what the plant waits for (module docs).
    async fn publish_lockstep(
        &self,
        plant: &Plant,
        grasping: &[ArmName],
        timeout: Duration,
        counters: &mut PlantCounters,
    ) -> Result<Waiting, ServeError> {
        let o = plant.observe();
        let stamp = o.stamp_ns;
        let mut states_out = true;
        for (arm, p) in &self.arms {
            let sent = p.put_traced(stamp, &plant.arm_state(*arm)).await?;
            if grasping.contains(arm) && sent.fate == dom_runtime::Fate::Lost {
                states_out = false;
            }
        }
        self.truth.put(plant.time_ns(), &plant.truth()).await?;
        let lost = self.obs.put_traced(stamp, &o).await?.fate == dom_runtime::Fate::Lost;
        self.publish_image(plant).await?;
        counters.frames += 1;
        counters.lost += u64::from(lost);
        Ok(Waiting {
            frame: o.seq,
            stamp_ns: stamp,
            lost,
            states_out,
            // a lost frame nobody answers is stepped over now (set by the caller otherwise)
            deadline: Instant::now() + timeout,
            own_answer: false,
        })
    }
}

/// Lockstep: the frame being answered.
#[derive(Clone, Copy, Debug)]
struct Waiting {
    frame: u64,
    stamp_ns: u64,
    /// The fault injector lost its observation.
    lost: bool,
    /// Every grasping arm's state of the frame went out.
    states_out: bool,
    deadline: Instant,
    /// Lost, and actuation answers it itself: the plant waits for that answer.
    own_answer: bool,
}

/// Lockstep: whether actuation answers the frame stamped `stamp_ns` itself when no command
/// does (dom-actuation, "The lockstep watchdog"): at least the second frame after the last
/// one stepped on commands, stamped `last_answered_ns` (1.5 periods: stamps are rounded to
/// the ns), and actuation has the frame's arm states.
fn own_answer_due(w: &Waiting, last_answered_ns: Option<u64>, period_ns: u64) -> bool {
    w.states_out
        && dom_runtime::clock::lockstep::own_answer_due(w.stamp_ns, last_answered_ns, period_ns)
}

/// The scenario as the plant runs it under `clock`: in lockstep the camera runs at the
/// control rate (one frame per control period).
pub fn plant_scenario(s: &Scenario, clock: ClockKind) -> Scenario {
    let mut s = s.clone();
    if clock == ClockKind::Lockstep {
        s.camera.rate_hz = s.control.rate_hz;
    }
    s
}

fn apply(plant: &mut Plant, r: &Received<ArmCommand>, counters: &mut PlantCounters) {
    let c = &r.msg.body;
    let cmd = SimCommand {
        seq: r.msg.seq,
        stamp_ns: r.msg.stamp_ns,
        velocity_m_s: c.vel_m_s,
    };
    if let Err(e) = plant.command(c.arm, cmd) {
        counters.refused += 1;
        tracing::debug!(arm = c.arm.as_str(), error = %e, "command refused by the arm");
    }
}

fn reply(plant: &Plant) -> PlantReply {
    PlantReply {
        arms: plant.arm_states(),
    }
}

fn sim_failure(e: SimError) -> RpcFailure {
    RpcFailure {
        kind: dom_proto::msg::RpcFailureKind::BadRequest,
        message: e.to_string(),
    }
}

/// Serves the plant until `shutdown` fires; returns its counters.
pub async fn serve(
    node: &Node,
    scenario: &Scenario,
    opts: PlantOptions,
    shutdown: Shutdown,
) -> Result<PlantCounters, ServeError> {
    let s = plant_scenario(scenario, opts.clock);
    let mut plant = Plant::new(&s, opts.seed).map_err(|e| ServeError::setup(Service::Plant, e))?;
    if let Some(look) = &opts.pixels {
        let r = crate::pixels::Renderer::new(&s, opts.seed, look.clone());
        plant = plant.with_pixels(r);
    }
    let keys = node.keys().clone();
    let grasping: Vec<ArmName> = s.object.as_ref().map(|o| o.arms()).unwrap_or_default();
    let mut arms = Vec::new();
    for a in ArmName::ALL {
        arms.push((
            a,
            node.publisher::<ArmState>(keys.arm_state(a), Qos::Command)
                .await?,
        ));
    }
    let out = Outputs {
        obs: node
            .publisher::<Observation>(keys.observation(), Qos::Command)
            .await?,
        truth: node.publisher::<Truth>(keys.truth(), Qos::Command).await?,
        camera: match opts.pixels {
            // lockstep: a frame must arrive (the loop waits on it); realtime: a late one
            // may be dropped
            Some(_) => Some(
                node.publisher::<CameraImage>(
                    keys.camera(),
                    match opts.clock {
                        ClockKind::Lockstep => Qos::Command,
                        ClockKind::Realtime => Qos::Telemetry,
                    },
                )
                .await?,
            ),
            None => None,
        },
        arms,
    };
    let mut left: Subscriber<ArmCommand> = node.subscriber(keys.arm_command(ArmName::Left)).await?;
    let mut right: Subscriber<ArmCommand> =
        node.subscriber(keys.arm_command(ArmName::Right)).await?;
    let estop_q = queryable(node.session(), keys.estop_rpc()).await?;
    let clear_q = queryable(node.session(), keys.clear_fault_rpc()).await?;
    node.announce().await?;

    let mut counters = PlantCounters::default();
    let dt = 1.0 / s.control.rate_hz;
    let start = Instant::now();
    // realtime: wall time the plant let slip (module docs), s
    let mut slipped_s = 0.0;
    let mut tick = tokio::time::interval(Duration::from_millis(REALTIME_TICK_MS));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut last_frame = None;
    // realtime: plant time of the last arm states sent, and their period, ns
    let mut last_arm_states_ns = 0u64;
    let arm_state_period_ns = (1e9 / REALTIME_ARM_STATE_HZ).round() as u64;
    // lockstep bookkeeping: the frame being answered, who answered it
    let mut ls = Lockstep {
        waiting: None,
        answered: BTreeMap::new(),
        own: BTreeMap::new(),
        last_answered_ns: None,
        period_ns: dom_runtime::clock::lockstep::period_ns(dt),
    };
    // lockstep idle pacing: idle frames in a row, when the last step was made, and while
    // pacing the wall instant the next step is due
    let idle_frames_before_pacing = (LOCKSTEP_IDLE_PACING_S / dt).ceil() as u64;
    let mut idle_frames = 0u64;
    let mut last_step = Instant::now();
    let mut pace_at: Option<Instant> = None;
    if opts.clock == ClockKind::Lockstep {
        ls.next_frame(&out, &plant, &grasping, &opts, &mut counters)
            .await?;
    }
    loop {
        let lockstep_deadline = ls
            .waiting
            .map(|w| tokio::time::Instant::from_std(w.deadline));
        let pace_deadline = pace_at.map(tokio::time::Instant::from_std);
        tokio::select! {
            biased;
            _ = shutdown.wait() => return Ok(counters),
            r = left.recv() => {
                let Some(r) = r else { return Ok(counters) };
                on_command(&mut plant, opts.clock, &mut ls, r, &mut counters);
            }
            r = right.recv() => {
                let Some(r) = r else { return Ok(counters) };
                on_command(&mut plant, opts.clock, &mut ls, r, &mut counters);
            }
            q = estop_q.recv_async() => {
                let Ok(q) = q else { return Ok(counters) };
                let result = request_of::<EstopRequest>(&q, node.stats()).map(|req| {
                    plant.set_estop(req.body.engage);
                    reply(&plant)
                });
                let _ = respond(&q, plant.time_ns(), result).await;
            }
            q = clear_q.recv_async() => {
                let Ok(q) = q else { return Ok(counters) };
                let result = request_of::<ClearFaultRequest>(&q, node.stats()).and_then(|req| {
                    plant.clear_fault(req.body.arm).map_err(sim_failure)?;
                    plant.enable(req.body.arm).map_err(sim_failure)?;
                    Ok(reply(&plant))
                });
                let _ = respond(&q, plant.time_ns(), result).await;
            }
            _ = async { tokio::time::sleep_until(lockstep_deadline.unwrap_or_else(tokio::time::Instant::now)).await }, if lockstep_deadline.is_some() => {
                counters.misses += 1;
                match ls.waiting {
                    Some(w) if w.lost && !w.own_answer => {
                        tracing::debug!(frame = w.frame, "lockstep: frame lost, stepped over");
                    }
                    w => {
                        tracing::warn!(frame = w.map(|w| w.frame), "lockstep: commands missing, stepping without them");
                    }
                }
                // actuation's own answer, if it gave one: it counts the frame as answered
                // by it when no command came
                for r in std::mem::take(&mut ls.own).values() {
                    apply(&mut plant, r, &mut counters);
                }
                ls.answered.clear();
                pace_at = None;
                step(&mut plant, dt)?;
                last_step = Instant::now();
                ls.next_frame(&out, &plant, &grasping, &opts, &mut counters).await?;
            }
            // lockstep, idle: the paced step is due (it is made below)
            _ = async { tokio::time::sleep_until(pace_deadline.unwrap_or_else(tokio::time::Instant::now)).await }, if pace_deadline.is_some() => {}
            _ = tick.tick(), if opts.clock == ClockKind::Realtime => {
                let target = start.elapsed().as_secs_f64() - slipped_s;
                let mut lag = target - plant.time_s();
                let max_step_s = REALTIME_MAX_STEP_MS * 1e-3;
                if lag > max_step_s {
                    slipped_s += lag - max_step_s;
                    tracing::debug!(lag_ms = lag * 1e3, slipped_s, "realtime: the plant was held up; plant time slips");
                    lag = max_step_s;
                }
                if lag > 0.0 {
                    step(&mut plant, lag)?;
                }
                let o = plant.observe();
                if last_frame != Some(o.seq) {
                    last_frame = Some(o.seq);
                    let (_, lost) = out.publish(&plant).await?;
                    counters.frames += 1;
                    counters.lost += u64::from(lost);
                    last_arm_states_ns = plant.time_ns();
                } else if plant.time_ns().saturating_sub(last_arm_states_ns) >= arm_state_period_ns {
                    out.publish_arm_states(&plant).await?;
                    last_arm_states_ns = plant.time_ns();
                }
            }
        }
        let Some(w) = ls.waiting else { continue };
        // the arms actuation commands: all grasping arms, but none in e-stop
        let needed: &[ArmName] = if plant.estop() { &[] } else { &grasping };
        if w.lost {
            if w.own_answer && needed.iter().all(|a| ls.own.contains_key(a)) {
                counters.misses += 1;
                counters.own_answers += 1;
                for r in std::mem::take(&mut ls.own).values() {
                    apply(&mut plant, r, &mut counters);
                }
                ls.answered.clear();
                pace_at = None;
                step(&mut plant, dt)?;
                last_step = Instant::now();
                ls.next_frame(&out, &plant, &grasping, &opts, &mut counters)
                    .await?;
            }
            continue;
        }
        if !needed.iter().all(|a| ls.answered.contains_key(a)) {
            continue;
        }
        let idle = needed.iter().all(|a| {
            ls.answered
                .get(a)
                .is_some_and(|r| r.msg.body.vel_m_s == [0.0; 2])
        }) && grasping
            .iter()
            .all(|&a| plant.arm_state(a).velocity_m_s == [0.0; 2]);
        let due = last_step + Duration::from_secs_f64(dt);
        if opts.idle_pacing
            && idle
            && idle_frames >= idle_frames_before_pacing
            && Instant::now() < due
        {
            // nobody drives the plant: the step waits for the wall clock (above)
            pace_at = Some(due);
            continue;
        }
        pace_at = None;
        idle_frames = if idle { idle_frames + 1 } else { 0 };
        for r in std::mem::take(&mut ls.answered).values() {
            apply(&mut plant, r, &mut counters);
        }
        ls.own.clear();
        ls.last_answered_ns = Some(w.stamp_ns);
        step(&mut plant, dt)?;
        last_step = Instant::now();
        ls.next_frame(&out, &plant, &grasping, &opts, &mut counters)
            .await?;
        debug_assert!(ls.waiting.is_some_and(|n| n.frame > w.frame));
    }
}

/// Lockstep bookkeeping: the frame being answered and who answered it.
struct Lockstep {
    waiting: Option<Waiting>,
    /// Command answers (`frame` = the frame), per arm.
    answered: BTreeMap<ArmName, Received<ArmCommand>>,
    /// Actuation's own answers (stamped with the frame's stamp, another `frame`), per arm.
    own: BTreeMap<ArmName, Received<ArmCommand>>,
    /// Stamp of the last frame stepped on its command answers.
    last_answered_ns: Option<u64>,
    period_ns: u64,
}

impl Lockstep {
    /// Publishes the next frame and sets what it waits for (module docs).
    async fn next_frame(
        &mut self,
        out: &Outputs,
        plant: &Plant,
        grasping: &[ArmName],
        opts: &PlantOptions,
        counters: &mut PlantCounters,
    ) -> Result<(), ServeError> {
        let mut w = out
            .publish_lockstep(plant, grasping, opts.lockstep_timeout, counters)
            .await?;
        if w.lost {
            w.own_answer =
                !plant.estop() && own_answer_due(&w, self.last_answered_ns, self.period_ns);
            if !w.own_answer {
                // nobody can answer it: stepped over at once
                w.deadline = Instant::now();
            }
        }
        self.answered.clear();
        self.own.clear();
        self.waiting = Some(w);
        Ok(())
    }
}

fn on_command(
    plant: &mut Plant,
    clock: ClockKind,
    ls: &mut Lockstep,
    r: Received<ArmCommand>,
    counters: &mut PlantCounters,
) {
    match (clock, ls.waiting) {
        (ClockKind::Realtime, _) => apply(plant, &r, counters),
        (ClockKind::Lockstep, Some(w)) if !w.lost && r.msg.body.frame == w.frame => {
            ls.answered.insert(r.msg.body.arm, r);
        }
        (ClockKind::Lockstep, Some(w)) if r.msg.stamp_ns == w.stamp_ns => {
            ls.own.insert(r.msg.body.arm, r);
        }
        (ClockKind::Lockstep, _) => {
            tracing::debug!(
                frame = r.msg.body.frame,
                "command for another frame ignored"
            );
        }
    }
}

fn step(plant: &mut Plant, dt: f64) -> Result<(), ServeError> {
    plant
        .step(dt)
        .map_err(|e| ServeError::failed(Service::Plant, e))
}
