//! `dom monitor`: the report of a distributed run, measured from the plant's truth over the
//! network — what `dom run` measures in-process, for a stack of `dom serve` processes or
//! containers (deploy/docker-compose.yml).
//!
//! ```text
//! dom monitor sim/scenarios/narrow-passage.toml --out /data/run --zenoh deploy/zenoh/client.json5
//! ```
//!
//! It announces itself as `@alive/cli` once subscribed (start the plant after it, as the
//! compose file does), follows `plant/truth`, `regulation/status` and `regulation/plan` until
//! regulation reports a final phase or the plant's time passes `run.duration_s` +
//! [`crate::run::END_GRACE_S`], then writes report.json and report.svg into --out. It also
//! appends one JSON line per arm state and per regulation status to events.jsonl, stamped with
//! the wall clock on arrival (`wall_ns`, Unix ns), so a fault test can tell when the arms came
//! to rest after a service stopped. Exit code 0 on success, 1 when the task did not succeed.

use crate::report::Recorder;
use clap::Args;
use dom_proto::keys::Service;
use dom_proto::msg::{ArmState, RegulationStatus, TaskPlan, Truth};
use dom_proto::scenario::ClockKind;
use dom_runtime::{CommonArgs, Node, Shutdown};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

#[derive(Args, Debug)]
pub struct MonitorArgs {
    /// The run the stack makes (the controller and seed label the report; the clock sets
    /// the wall-clock guard).
    #[command(flatten)]
    pub task: crate::run::ScenarioArgs,
    /// Directory for report.json, report.svg and events.jsonl.
    #[arg(long, default_value = "out/monitor")]
    pub out: PathBuf,
    /// Give up (and report what was seen) after this much wall time, s; default: 20× the
    /// scenario's duration for lockstep, 3× for realtime, at least 120 s.
    #[arg(long)]
    pub wall_limit_s: Option<f64>,
    #[command(flatten)]
    pub common: CommonArgs,
}

fn wall_ns() -> u128 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0)
}

async fn monitor(a: &MonitorArgs) -> anyhow::Result<bool> {
    let (s, controller, clock, seed) = a.task.load()?;
    let dir = crate::ensure_dir(&a.out)?;
    let mut events = std::io::BufWriter::new(std::fs::File::create(dir.join("events.jsonl"))?);

    let keys = a.common.keys()?;
    let node = Node::open(a.common.config()?, keys.clone(), Service::Cli).await?;
    let mut truth = node.subscriber::<Truth>(keys.truth()).await?;
    let mut status = node
        .subscriber::<RegulationStatus>(keys.regulation_status())
        .await?;
    let mut plans = node.subscriber::<TaskPlan>(keys.regulation_plan()).await?;
    let mut ee_paths = node
        .subscriber::<dom_proto::msg::EePathPlan>(keys.regulation_ee_path())
        .await?;
    let mut arms = node.subscriber::<ArmState>(keys.arm_state_all()).await?;
    node.announce().await?;
    eprintln!("monitor: following rig {} ({clock:?} clock)", keys.rig());
    let stop = Shutdown::new();
    stop.on_signals();

    let mut rec = Recorder::new(&s, controller, seed)?;
    let end_s = s.run.duration_s + crate::run::END_GRACE_S;
    let factor = if clock == ClockKind::Lockstep {
        20.0
    } else {
        3.0
    };
    let wall_limit = Duration::from_secs_f64(
        a.wall_limit_s
            .unwrap_or((s.run.duration_s * factor).max(120.0)),
    );
    let same_frame_ns = (0.5e9 / s.control.rate_hz) as u64;
    let mut wall: Option<Instant> = None;
    let mut last_status: Option<RegulationStatus> = None;
    let mut end_stamp: Option<u64> = None;
    let mut last_phase = None;
    let started = Instant::now();
    loop {
        tokio::select! {
            biased;
            r = status.recv() => {
                let Some(r) = r else { break };
                let st = r.msg.body;
                writeln!(events, "{}", serde_json::json!({
                    "wall_ns": wall_ns() as u64, "kind": "status", "stamp_ns": r.msg.stamp_ns,
                    "phase": st.phase, "feature_error": st.feature_error,
                }))?;
                events.flush()?;
                if last_phase != Some(st.phase) {
                    eprintln!("monitor: t={:.2}s phase {:?}", r.msg.stamp_ns as f64 * 1e-9, st.phase);
                    last_phase = Some(st.phase);
                }
                rec.on_status(&st, r.msg.stamp_ns);
                let done = st.phase.is_final();
                last_status = Some(st);
                if done && end_stamp.is_none() {
                    end_stamp = Some(r.msg.stamp_ns);
                    if rec.last_stamp_ns().is_some_and(|l| l + same_frame_ns >= r.msg.stamp_ns) {
                        break;
                    }
                }
            }
            r = arms.recv() => {
                let Some(r) = r else { break };
                let st = r.msg.body;
                writeln!(events, "{}", serde_json::json!({
                    "wall_ns": wall_ns() as u64, "kind": "arm", "stamp_ns": r.msg.stamp_ns,
                    "arm": st.arm, "mode": st.mode, "velocity_m_s": st.velocity_m_s,
                    "commanded_m_s": st.commanded_m_s, "ee_px": st.ee_px,
                }))?;
                events.flush()?;
            }
            r = truth.recv() => {
                let Some(r) = r else { break };
                wall.get_or_insert_with(Instant::now);
                let stamp = r.msg.body.stamp_ns;
                if end_stamp.is_none_or(|e| stamp <= e + same_frame_ns) {
                    rec.on_truth(&r.msg.body);
                }
                if end_stamp.is_some_and(|e| stamp + same_frame_ns >= e) {
                    break;
                }
                if stamp as f64 * 1e-9 > end_s {
                    eprintln!("monitor: regulation did not end the run by its time limit");
                    break;
                }
            }
            r = plans.recv() => {
                let Some(r) = r else { break };
                rec.on_plan(r.msg.body);
            }
            r = ee_paths.recv() => {
                let Some(r) = r else { break };
                rec.on_ee_path(&r.msg.body);
            }
            _ = stop.wait() => {
                eprintln!("monitor: stopped on request");
                break;
            }
            _ = tokio::time::sleep(Duration::from_millis(200)) => {
                if started.elapsed() > wall_limit {
                    eprintln!("monitor: wall-clock limit passed");
                    break;
                }
            }
        }
    }
    while let Some(r) = truth.try_recv() {
        if end_stamp.is_none_or(|e| r.msg.body.stamp_ns <= e + same_frame_ns) {
            rec.on_truth(&r.msg.body);
        }
    }
    events.flush()?;
    let mut report = rec.finish(last_status.as_ref(), &[]);
    report.wall_s = wall.map(|w| w.elapsed().as_secs_f64()).unwrap_or(0.0);
    crate::report::write_report(&dir, &report, &s)?;
    println!("{}", report.summary());
    println!("wrote {}", dir.display());
    drop(node);
    Ok(report.success)
}

/// The `dom monitor` command.
pub fn run(a: &MonitorArgs) -> anyhow::Result<ExitCode> {
    crate::init_logging();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    let ok = rt.block_on(monitor(a))?;
    Ok(if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
