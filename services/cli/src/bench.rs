//! `dom bench plan|sim|loop`: benchmark figures, as a table or as
//! `{"benchmarks": [{"name", "median_ms", "min_ms", "runs", …}]}` with `--json`.
//!
//! `plan` and `sim` run in this process on one thread (the figures are "one core of this
//! machine"). `loop` measures the closed loop observation → arm command, per frame, over a
//! whole lockstep run of the dual-arm narrow-passage task: `loop_embedded` with every service
//! on one in-process session (`dom run`), `loop_processes` with every service a `dom serve`
//! child process talking over TCP loopback. Build with `--release` before reading them.

use anyhow::Context;
use clap::{Args, ValueEnum};
use dom_proto::bench::{BenchFigure, BenchReport};
use dom_proto::keys::{Keys, Service};
use dom_proto::msg::{ArmCommand, Observation, Phase, RegulationStatus};
use dom_proto::scenario::{ClockKind, ControllerKind};
use dom_proto::Scenario;
use dom_runtime::{wait_alive, CommonArgs, Mode, Node};
use std::collections::HashMap;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Suite {
    /// Pivot planning (rrt_composite_10k, rrt_length_10k) and path sets (pathset_k2…k128).
    Plan,
    /// The plant (sim_sheet_20x10: real-time factor of a 20×10 sheet, 10 obstacles, 1 kHz).
    Sim,
    /// Loop latency observation → arm command, lockstep, the dual-arm narrow-passage task
    /// (loop_embedded: every service on one in-process session; loop_processes: every
    /// service a `dom serve` process over TCP loopback). Run from the workspace root.
    Loop,
}

#[derive(Args, Debug)]
pub struct BenchArgs {
    pub suite: Suite,
    /// Only benchmarks whose name contains this text.
    #[arg(long)]
    pub filter: Option<String>,
    /// Print the figures as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Runs one suite and returns its figures.
pub fn figures(suite: Suite, filter: Option<&str>) -> Vec<BenchFigure> {
    match suite {
        Suite::Plan => {
            let mut f = dom_planner::bench_plan(filter);
            f.extend(dom_transfer::bench_transfer(filter));
            f
        }
        Suite::Sim => dom_sim::bench::bench_sim()
            .into_iter()
            .filter(|b| filter.is_none_or(|f| b.name.contains(f)))
            .map(|b| BenchFigure {
                name: b.name,
                median_ms: b.median_ms,
                min_ms: b.min_ms,
                runs: b.runs,
                realtime_factor: b.realtime_factor,
                p50_ms: None,
                p99_ms: None,
            })
            .collect(),
        Suite::Loop => loop_figures(filter),
    }
}

/// Scenario of the loop benchmark.
pub const LOOP_SCENARIO: &str = "sim/scenarios/narrow-passage.toml";

/// The services of `loop_processes`, one `dom serve` process each, in start order (the plant
/// last, once every other service is alive, as in `dom run`).
pub const LOOP_PROCESSES: [Service; 7] = [
    Service::Perception,
    Service::Target,
    Service::Planner,
    Service::Transfer,
    Service::Regulation,
    Service::Actuation,
    Service::Plant,
];

/// How long each child process gets to come up, s.
pub const CHILD_STARTUP_S: f64 = 20.0;

/// One loop benchmark.
type LoopBench = fn() -> anyhow::Result<BenchFigure>;

fn loop_figures(filter: Option<&str>) -> Vec<BenchFigure> {
    let runs: [(&str, LoopBench); 2] = [
        ("loop_embedded", loop_embedded),
        ("loop_processes", loop_processes),
    ];
    let mut out = Vec::new();
    for (name, run) in runs {
        if filter.is_some_and(|f| !name.contains(f)) {
            continue;
        }
        match run() {
            Ok(f) => out.push(f),
            Err(e) => eprintln!("dom bench loop: {name}: {e:#}"),
        }
    }
    out
}

/// Figures of per-frame loop latencies, ms.
fn latency_figure(name: &str, samples_ms: &[f64]) -> anyhow::Result<BenchFigure> {
    anyhow::ensure!(!samples_ms.is_empty(), "{name}: no frame was measured");
    let mut lat = samples_ms.to_vec();
    lat.sort_by(f64::total_cmp);
    let mut f = BenchFigure::from_samples(name, &lat);
    f.p50_ms = Some(dom_proto::bench::percentile(&lat, 0.5));
    f.p99_ms = Some(dom_proto::bench::percentile(&lat, 0.99));
    Ok(f)
}

/// Every service on one in-process session (`dom run`), lockstep.
fn loop_embedded() -> anyhow::Result<BenchFigure> {
    let s = Scenario::load(LOOP_SCENARIO)?;
    let cfg = crate::run::RunConfig {
        seed: s.run.seed,
        scenario: s,
        controller: ControllerKind::Pathset,
        clock: ClockKind::Lockstep,
        progress: false,
        probe_latency: true,
    };
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    let r = rt.block_on(crate::run::run_embedded(&cfg))?;
    anyhow::ensure!(
        r.service_errors.is_empty(),
        "the run had service errors: {:?}",
        r.service_errors
    );
    latency_figure("loop_embedded", &r.loop_latency_ms)
}

/// Child processes, killed (and reaped) when dropped: on success, on error and on panic.
struct Children {
    procs: Vec<(Service, std::process::Child)>,
    log_dir: PathBuf,
}

impl Children {
    fn log(&self, service: Service) -> PathBuf {
        self.log_dir.join(format!("{service}.log"))
    }
    /// The last lines a child wrote to its log, for error messages.
    fn tail(&self, service: Service) -> String {
        let text = std::fs::read_to_string(self.log(service)).unwrap_or_default();
        let lines: Vec<&str> = text.lines().collect();
        let from = lines.len().saturating_sub(8);
        format!(
            "{} (log {}):\n{}",
            service,
            self.log(service).display(),
            lines[from..].join("\n")
        )
    }
    /// A child that has exited, with its status.
    fn exited(&mut self) -> Option<(Service, std::process::ExitStatus)> {
        self.procs
            .iter_mut()
            .find_map(|(s, c)| c.try_wait().ok().flatten().map(|st| (*s, st)))
    }
    fn kill_all(&mut self) {
        for (_, c) in &mut self.procs {
            // an error means the child has already exited; wait() reaps it either way
            let _ = c.kill();
            let _ = c.wait();
        }
        self.procs.clear();
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        self.kill_all();
    }
}

/// `n` distinct free TCP ports on 127.0.0.1 (held open together while they are picked).
fn free_ports(n: usize) -> anyhow::Result<Vec<u16>> {
    let listeners = (0..n)
        .map(|_| std::net::TcpListener::bind("127.0.0.1:0"))
        .collect::<Result<Vec<_>, _>>()
        .context("picking free loopback ports")?;
    listeners
        .iter()
        .map(|l| Ok(l.local_addr()?.port()))
        .collect()
}

fn tcp(port: u16) -> String {
    format!("tcp/127.0.0.1:{port}")
}

/// The services as `dom serve` child processes over TCP loopback (peer mode, multicast
/// scouting off, a full mesh of explicit connections), lockstep, on a fresh rig; the latency
/// is measured in this process, subscribed over Zenoh like any client: per observation frame,
/// the wall time from the observation's arrival to the arrival of the last grasping arm's
/// command for that frame.
fn loop_processes() -> anyhow::Result<BenchFigure> {
    let scenario_path = std::fs::canonicalize(LOOP_SCENARIO)
        .with_context(|| format!("{LOOP_SCENARIO} (run the bench from the workspace root)"))?;
    let s = Scenario::load(&scenario_path)?;
    let exe = std::env::current_exe().context("locating the dom binary")?;
    let nonce = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_micros())
        .unwrap_or(0);
    let rig = format!("bench{}x{nonce}", std::process::id());
    let log_dir = std::env::temp_dir().join(format!("dom-{rig}"));
    crate::ensure_dir(&log_dir)?;
    let ports = free_ports(LOOP_PROCESSES.len() + 1)?;
    let hub = tcp(ports[0]);
    let mut children = Children {
        procs: Vec::new(),
        log_dir,
    };
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    let result = rt.block_on(async {
        let common = CommonArgs {
            mode: Some(Mode::Peer),
            listen: vec![hub.clone()],
            no_multicast_scouting: true,
            rig: rig.clone(),
            ..CommonArgs::default()
        };
        let monitor = Node::open(common.config()?, common.keys()?, Service::Cli).await?;
        let keys = monitor.keys().clone();
        let startup = Duration::from_secs_f64(CHILD_STARTUP_S);
        let mut probe = None;
        for (i, &service) in LOOP_PROCESSES.iter().enumerate() {
            if service == Service::Plant {
                // every consumer is up: listen before the first frame
                probe = Some(LatencyProbe::start(&monitor, &keys, &s).await?);
            }
            let mut cmd = std::process::Command::new(&exe);
            cmd.arg("serve")
                .arg(service.as_str())
                .arg("--scenario")
                .arg(&scenario_path)
                .args(["--clock", "lockstep", "--controller", "pathset"])
                .args(["--seed", &s.run.seed.to_string()])
                .args(["--rig", &rig, "--mode", "peer", "--no-multicast-scouting"])
                .args(["--listen", &tcp(ports[i + 1])])
                .args(["--connect", &hub]);
            // a full mesh: each child also connects to every child started before it
            for &p in &ports[1..=i] {
                cmd.args(["--connect", &tcp(p)]);
            }
            let log = std::fs::File::create(children.log(service))
                .with_context(|| format!("creating {}", children.log(service).display()))?;
            let child = cmd
                .stdin(std::process::Stdio::null())
                .stdout(std::process::Stdio::null())
                .stderr(log)
                .spawn()
                .with_context(|| format!("starting {} serve {service}", exe.display()))?;
            children.procs.push((service, child));
            if !wait_alive(monitor.session(), &keys, service, startup).await {
                anyhow::bail!("{service} did not come up: {}", children.tail(service));
            }
        }
        let Some(mut probe) = probe else {
            anyhow::bail!("the plant is not among the services");
        };
        // run the task to its end: regulation reports a final phase
        let wall = Instant::now();
        let wall_limit = Duration::from_secs_f64((s.run.duration_s * 20.0).max(120.0));
        let mut tick = tokio::time::interval(Duration::from_millis(200));
        let outcome = loop {
            tokio::select! {
                phase = probe.next() => match phase {
                    Some(Some(p)) if p.is_final() => break Ok(p),
                    Some(_) => {}
                    None => break Err(anyhow::anyhow!("the probe's subscribers closed")),
                },
                _ = tick.tick() => {
                    if let Some((service, st)) = children.exited() {
                        break Err(anyhow::anyhow!(
                            "{service} exited ({st}) during the run: {}",
                            children.tail(service)
                        ));
                    }
                    if wall.elapsed() > wall_limit {
                        break Err(anyhow::anyhow!("the run did not end within {wall_limit:?}"));
                    }
                }
            }
        };
        let samples = probe.finish();
        outcome.map(|phase| (phase, samples))
    });
    children.kill_all();
    let misses = std::fs::read_to_string(children.log(Service::Plant))
        .map(|t| t.matches("commands missing").count())
        .unwrap_or(0);
    if misses > 0 {
        eprintln!(
            "dom bench loop: loop_processes: the plant stepped {misses} frame(s) without their \
             commands (see {})",
            children.log(Service::Plant).display()
        );
    }
    let (final_phase, samples) = result?;
    tracing::info!(?final_phase, frames = samples.len(), "loop_processes done");
    latency_figure("loop_processes", &samples)
}

/// What the latency probe hears, stamped on arrival.
enum Heard {
    Observation(u64, Instant),
    Command(u64, Instant),
    Status(Phase),
}

/// Per observation frame, the wall time from the observation's arrival to the arrival of the
/// last grasping arm's command for that frame (as `dom run`'s probe measures it embedded).
/// One task per subscriber stamps each sample as it arrives and forwards it.
struct LatencyProbe {
    rx: tokio::sync::mpsc::UnboundedReceiver<Heard>,
    tasks: Vec<tokio::task::JoinHandle<()>>,
    arms: usize,
    seen: HashMap<u64, (Instant, usize)>,
    samples: Vec<f64>,
}

impl LatencyProbe {
    async fn start(monitor: &Node, keys: &Keys, s: &Scenario) -> anyhow::Result<LatencyProbe> {
        let (tx, rx) = tokio::sync::mpsc::unbounded_channel();
        let mut tasks = Vec::new();
        let mut obs = monitor
            .subscriber::<Observation>(keys.observation())
            .await?;
        let t = tx.clone();
        tasks.push(tokio::spawn(async move {
            while let Some(r) = obs.recv().await {
                if t.send(Heard::Observation(r.msg.body.seq, Instant::now()))
                    .is_err()
                {
                    return;
                }
            }
        }));
        let arms = s.object.as_ref().map(|o| o.arms()).unwrap_or_default();
        anyhow::ensure!(!arms.is_empty(), "the loop scenario has no grasping arm");
        for &a in &arms {
            let mut cmds = monitor
                .subscriber::<ArmCommand>(keys.arm_command(a))
                .await?;
            let t = tx.clone();
            tasks.push(tokio::spawn(async move {
                while let Some(r) = cmds.recv().await {
                    if t.send(Heard::Command(r.msg.body.frame, Instant::now()))
                        .is_err()
                    {
                        return;
                    }
                }
            }));
        }
        let mut status = monitor
            .subscriber::<RegulationStatus>(keys.regulation_status())
            .await?;
        tasks.push(tokio::spawn(async move {
            while let Some(r) = status.recv().await {
                if tx.send(Heard::Status(r.msg.body.phase)).is_err() {
                    return;
                }
            }
        }));
        Ok(LatencyProbe {
            rx,
            tasks,
            arms: arms.len(),
            seen: HashMap::new(),
            samples: Vec::new(),
        })
    }

    /// Takes the next thing heard; `Some(Some(phase))` for a regulation status, `None` once
    /// every subscriber closed.
    async fn next(&mut self) -> Option<Option<Phase>> {
        match self.rx.recv().await? {
            Heard::Observation(frame, at) => {
                self.seen.insert(frame, (at, 0));
            }
            Heard::Command(frame, at) => {
                if let Some((t, n)) = self.seen.get_mut(&frame) {
                    *n += 1;
                    if *n == self.arms {
                        self.samples
                            .push(at.saturating_duration_since(*t).as_secs_f64() * 1e3);
                        self.seen.remove(&frame);
                    }
                }
            }
            Heard::Status(p) => return Some(Some(p)),
        }
        Some(None)
    }

    /// The latencies measured so far, ms; stops the subscribers.
    fn finish(mut self) -> Vec<f64> {
        for t in &self.tasks {
            t.abort();
        }
        // what already arrived still counts
        while let Ok(h) = self.rx.try_recv() {
            if let Heard::Command(frame, at) = h {
                if let Some((t, n)) = self.seen.get_mut(&frame) {
                    *n += 1;
                    if *n == self.arms {
                        self.samples
                            .push(at.saturating_duration_since(*t).as_secs_f64() * 1e3);
                    }
                }
            }
        }
        self.samples
    }
}
pub fn run(a: &BenchArgs) -> anyhow::Result<ExitCode> {
    if cfg!(debug_assertions) {
        eprintln!("dom bench: this is a debug build; figures are only meaningful with --release");
    }
    let benchmarks = figures(a.suite, a.filter.as_deref());
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&BenchReport { benchmarks })?
        );
    } else {
        let opt = |v: Option<f64>, digits: usize| v.map_or("-".into(), |v| format!("{v:.digits$}"));
        println!(
            "{:<24} {:>12} {:>12} {:>6} {:>10} {:>10} {:>10}",
            "name", "median_ms", "min_ms", "runs", "rt_factor", "p50_ms", "p99_ms"
        );
        for b in &benchmarks {
            println!(
                "{:<24} {:>12.3} {:>12.3} {:>6} {:>10} {:>10} {:>10}",
                b.name,
                b.median_ms,
                b.min_ms,
                b.runs,
                opt(b.realtime_factor, 1),
                opt(b.p50_ms, 3),
                opt(b.p99_ms, 3),
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}
