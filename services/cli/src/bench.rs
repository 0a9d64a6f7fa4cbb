//! `dom bench plan|sim|loop|soak`: benchmark figures, as a table or as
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
use dom_proto::wire::decode;
use dom_proto::Scenario;
use dom_runtime::{embedded_config, wait_alive, CommonArgs, Mode, Node, ServeError, Shutdown};
use std::collections::HashMap;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};
use zenoh::sample::Sample;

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
    /// Soak (module [`soak`]): `--runs` lockstep runs back to back in one process with the
    /// process's memory after each (soak_lockstep), and `--minutes` of realtime runs with the
    /// missed control deadlines counted (soak_realtime). Run from the workspace root.
    Soak,
    /// The camera from pixels (module [`perception`]): render, camera_encode, camera_decode,
    /// perception_pixels per frame at 640×480, and the tracking accuracy against truth over
    /// the task scenarios ("accuracy"). Run from the workspace root.
    Perception,
}

pub mod perception;
pub mod soak;

#[derive(Args, Debug)]
pub struct BenchArgs {
    pub suite: Suite,
    /// Only benchmarks whose name contains this text.
    #[arg(long)]
    pub filter: Option<String>,
    /// Print the figures as JSON.
    #[arg(long)]
    pub json: bool,
    /// soak: lockstep runs back to back.
    #[arg(long, default_value_t = soak::DEFAULT_RUNS)]
    pub runs: usize,
    /// soak: wall minutes of realtime runs.
    #[arg(long, default_value_t = soak::DEFAULT_MINUTES)]
    pub minutes: f64,
    /// soak: the scenario of both soaks.
    #[arg(long, default_value = soak::SOAK_SCENARIO)]
    pub scenario: PathBuf,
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
            .collect(),
        Suite::Loop => loop_figures(filter),
        Suite::Soak | Suite::Perception => Vec::new(),
    }
}

/// Scenario of the loop benchmark.
pub const LOOP_SCENARIO: &str = "sim/scenarios/narrow-passage.toml";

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

/// Every service as a task of this process on one in-process session, as `dom run` starts
/// them, lockstep; measured by the same probe as `loop_processes` (a monitor node on that
/// session).
fn loop_embedded() -> anyhow::Result<BenchFigure> {
    let s = Scenario::load(LOOP_SCENARIO)?;
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    let (final_phase, measured) = rt.block_on(async {
        let session = zenoh::open(embedded_config()?)
            .await
            .map_err(|e| anyhow::anyhow!("zenoh: {e}"))?;
        let keys = Keys::new(&fresh_rig("benchemb"))?;
        let monitor = Node::on_session(session.clone(), keys.clone(), Service::Cli).await?;
        let shutdown = Shutdown::new();
        let startup = Duration::from_secs_f64(CHILD_STARTUP_S);
        let mut tasks = Vec::new();
        let mut probe = None;
        for service in crate::registry::CLOSED_LOOP {
            if service == Service::Plant {
                probe = Some(LatencyProbe::start(&monitor, &keys, &s).await?);
            }
            let node = Node::on_session(session.clone(), keys.clone(), service).await?;
            let (s, stop) = (s.clone(), shutdown.clone());
            tasks.push((
                service,
                tokio::spawn(async move { serve_lockstep(&node, &s, stop).await }),
            ));
            anyhow::ensure!(
                wait_alive(&session, &keys, service, startup).await,
                "{service} did not come up"
            );
        }
        let Some(mut probe) = probe else {
            anyhow::bail!("the plant is not among the services");
        };
        let wall_limit = Duration::from_secs_f64((s.run.duration_s * 20.0).max(120.0));
        let outcome = probe
            .until_final(wall_limit, || {
                tasks
                    .iter()
                    .find(|(_, t)| t.is_finished())
                    .map(|(service, _)| anyhow::anyhow!("{service} stopped during the run"))
            })
            .await;
        let measured = probe.finish();
        shutdown.trigger();
        for (service, t) in tasks {
            match tokio::time::timeout(Duration::from_secs(10), t).await {
                Ok(Ok(Ok(()))) => {}
                Ok(Ok(Err(e))) => anyhow::bail!("{service}: {e}"),
                Ok(Err(e)) => anyhow::bail!("{service} panicked: {e}"),
                Err(_) => anyhow::bail!("{service} did not stop"),
            }
        }
        outcome.map(|phase| (phase, measured))
    })?;
    measured.figure("loop_embedded", final_phase)
}

/// A rig name no other run uses: `prefix`, this process and a timestamp.
fn fresh_rig(prefix: &str) -> String {
    let nonce = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_micros())
        .unwrap_or(0);
    format!("{prefix}{}x{nonce}", std::process::id())
}

/// One service of the loop, lockstep, the path-set controller, the scenario's seed (what
/// `dom serve <service> --clock lockstep --controller pathset` runs).
async fn serve_lockstep(node: &Node, s: &Scenario, stop: Shutdown) -> Result<(), ServeError> {
    let opts = crate::registry::LoopOptions {
        clock: Some(ClockKind::Lockstep),
        controller: Some(ControllerKind::Pathset),
        ..crate::registry::LoopOptions::of(s.clone())
    };
    crate::registry::serve_loop(node, &opts, stop).await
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
    let rig = fresh_rig("bench");
    let log_dir = std::env::temp_dir().join(format!("dom-{rig}"));
    crate::ensure_dir(&log_dir)?;
    let ports = free_ports(crate::registry::CLOSED_LOOP.len() + 1)?;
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
        for (i, &service) in crate::registry::CLOSED_LOOP.iter().enumerate() {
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
        let wall_limit = Duration::from_secs_f64((s.run.duration_s * 20.0).max(120.0));
        let outcome = probe
            .until_final(wall_limit, || {
                children.exited().map(|(service, st)| {
                    anyhow::anyhow!(
                        "{service} exited ({st}) during the run: {}",
                        children.tail(service)
                    )
                })
            })
            .await;
        let measured = probe.finish();
        outcome.map(|phase| (phase, measured))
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
    let (final_phase, measured) = result?;
    measured.figure("loop_processes", final_phase)
}

/// What the latency probe hears, stamped on arrival.
enum Heard {
    Observation(u64, Instant),
    Command(u64, Instant),
    Status(Phase),
}

/// Per observation frame, the wall time from the observation's arrival to the arrival of the
/// last grasping arm's command for that frame: the one loop-latency probe, of both
/// `loop_embedded` and `loop_processes`.
///
/// Each sample is stamped in a Zenoh callback subscriber, i.e. in Zenoh's receiving task the
/// moment the sample reaches this session, before it is decoded: a stamp taken where an
/// async task later gets to it would include that task's scheduling delay (a late
/// observation stamp makes the loop look faster than it is).
struct LatencyProbe {
    rx: tokio::sync::mpsc::UnboundedReceiver<Heard>,
    /// Declared callback subscribers; dropping them undeclares them.
    _subs: Vec<zenoh::pubsub::Subscriber<()>>,
    arms: usize,
    /// Per frame: when its observation arrived, and when its commands arrived.
    seen: HashMap<u64, (Option<Instant>, Vec<Instant>)>,
    samples: Vec<f64>,
    /// Observations heard.
    frames: usize,
    /// Frames whose last command reached the probe before their observation did: no latency
    /// can be measured for them. Across processes the plant → probe hop was slower than the
    /// whole loop. Embedded, the observation's local subscribers (perception's and the
    /// probe's) are called in an unspecified order, one after the other, in the plant's
    /// `put`; when perception's comes first, the loop can finish before the probe's runs
    /// (seen in some runs for 10–15 % of the frames, the observation then 15–25 µs after
    /// the last command).
    overtaken: usize,
}

impl LatencyProbe {
    async fn start(monitor: &Node, keys: &Keys, s: &Scenario) -> anyhow::Result<LatencyProbe> {
        let (tx, rx) = tokio::sync::mpsc::unbounded_channel();
        let session = monitor.session();
        let mut subs = Vec::new();
        let t = tx.clone();
        subs.push(
            session
                .declare_subscriber(keys.observation())
                .callback(move |sample: Sample| {
                    let at = Instant::now();
                    if let Ok(o) = decode::<Observation>(&sample.payload().to_bytes()) {
                        let _ = t.send(Heard::Observation(o.body.seq, at));
                    }
                })
                .await
                .map_err(|e| anyhow::anyhow!("zenoh: {e}"))?,
        );
        let arms = s.object.as_ref().map(|o| o.arms()).unwrap_or_default();
        anyhow::ensure!(!arms.is_empty(), "the loop scenario has no grasping arm");
        for &a in &arms {
            let t = tx.clone();
            subs.push(
                session
                    .declare_subscriber(keys.arm_command(a))
                    .callback(move |sample: Sample| {
                        let at = Instant::now();
                        if let Ok(c) = decode::<ArmCommand>(&sample.payload().to_bytes()) {
                            let _ = t.send(Heard::Command(c.body.frame, at));
                        }
                    })
                    .await
                    .map_err(|e| anyhow::anyhow!("zenoh: {e}"))?,
            );
        }
        subs.push(
            session
                .declare_subscriber(keys.regulation_status())
                .callback(move |sample: Sample| {
                    if let Ok(st) = decode::<RegulationStatus>(&sample.payload().to_bytes()) {
                        let _ = tx.send(Heard::Status(st.body.phase));
                    }
                })
                .await
                .map_err(|e| anyhow::anyhow!("zenoh: {e}"))?,
        );
        Ok(LatencyProbe {
            rx,
            _subs: subs,
            arms: arms.len(),
            seen: HashMap::new(),
            samples: Vec::new(),
            frames: 0,
            overtaken: 0,
        })
    }

    /// Records one arrival. The callbacks of different links run concurrently, so the
    /// samples of a frame may be forwarded in any order: a frame is complete once its
    /// observation and one command per arm are in, whichever came first.
    fn take(&mut self, h: Heard) -> Option<Phase> {
        let frame = match h {
            Heard::Observation(frame, at) => {
                self.frames += 1;
                self.seen.entry(frame).or_default().0 = Some(at);
                frame
            }
            Heard::Command(frame, at) => {
                self.seen.entry(frame).or_default().1.push(at);
                frame
            }
            Heard::Status(p) => return Some(p),
        };
        if let Some((Some(obs), cmds)) = self.seen.get(&frame) {
            if cmds.len() >= self.arms {
                let last = cmds.iter().copied().max().unwrap_or(*obs);
                if last >= *obs {
                    self.samples.push((last - *obs).as_secs_f64() * 1e3);
                } else {
                    self.overtaken += 1;
                }
                self.seen.remove(&frame);
            }
        }
        None
    }

    /// Takes the next thing heard; `Some(Some(phase))` for a regulation status, `None` once
    /// every subscriber is gone.
    async fn next(&mut self) -> Option<Option<Phase>> {
        let h = self.rx.recv().await?;
        Some(self.take(h))
    }

    /// Runs until regulation reports a final phase; fails when `failed` reports a failure
    /// (checked every 200 ms) or after `wall_limit`.
    async fn until_final(
        &mut self,
        wall_limit: Duration,
        mut failed: impl FnMut() -> Option<anyhow::Error>,
    ) -> anyhow::Result<Phase> {
        let wall = Instant::now();
        let mut tick = tokio::time::interval(Duration::from_millis(200));
        loop {
            tokio::select! {
                phase = self.next() => match phase {
                    Some(Some(p)) if p.is_final() => return Ok(p),
                    Some(_) => {}
                    None => anyhow::bail!("the probe's subscribers closed"),
                },
                _ = tick.tick() => {
                    if let Some(e) = failed() {
                        return Err(e);
                    }
                    anyhow::ensure!(
                        wall.elapsed() <= wall_limit,
                        "the run did not end within {wall_limit:?}"
                    );
                }
            }
        }
    }

    /// What was measured (what already arrived still counts).
    fn finish(mut self) -> Measured {
        while let Ok(h) = self.rx.try_recv() {
            self.take(h);
        }
        Measured {
            samples: self.samples,
            frames: self.frames,
            overtaken: self.overtaken,
        }
    }
}

/// The outcome of a [`LatencyProbe`].
struct Measured {
    /// Per-frame latencies, ms.
    samples: Vec<f64>,
    frames: usize,
    overtaken: usize,
}

impl Measured {
    /// The figure, after a line on stderr saying how much of the run it covers.
    fn figure(&self, name: &str, final_phase: Phase) -> anyhow::Result<BenchFigure> {
        eprintln!(
            "dom bench loop: {name}: {} frames, {} measured ({} with the commands here before \
             the observation), the task ended {final_phase:?}",
            self.frames,
            self.samples.len(),
            self.overtaken,
        );
        latency_figure(name, &self.samples)
    }
}

pub fn run(a: &BenchArgs) -> anyhow::Result<ExitCode> {
    if cfg!(debug_assertions) {
        eprintln!("dom bench: this is a debug build; figures are only meaningful with --release");
    }
    if a.suite == Suite::Soak {
        return run_soak(a);
    }
    if a.suite == Suite::Perception {
        return run_perception(a);
    }
    let benchmarks = figures(a.suite, a.filter.as_deref());
    print_figures(&benchmarks, a.json)?;
    Ok(ExitCode::SUCCESS)
}

/// `dom bench perception`: the per-frame figures, then the accuracy table (unless
/// `--filter` leaves it out); with `--json` the document `{"benchmarks": [...],
/// "accuracy": [...]}`.
fn run_perception(a: &BenchArgs) -> anyhow::Result<ExitCode> {
    let f = a.filter.as_deref();
    let benchmarks = perception::figures(f)?;
    let accuracy = if f.is_none_or(|f| "accuracy".contains(f)) {
        perception::accuracy(std::path::Path::new(crate::SCENARIO_DIR), 1)?
    } else {
        Vec::new()
    };
    if a.json {
        let doc = serde_json::json!({"benchmarks": benchmarks, "accuracy": accuracy});
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(ExitCode::SUCCESS);
    }
    print_figures(&benchmarks, false)?;
    if !accuracy.is_empty() {
        println!(
            "\n{:<18} {:>6} {:>6} {:>7} {:>6} {:>7} {:>7} {:>7} {:>6} {:>6}",
            "scenario",
            "frames",
            "points",
            "good",
            "lost",
            "p50_px",
            "p95_px",
            "max_px",
            ">8px",
            "reacq"
        );
        for r in &accuracy {
            println!(
                "{:<18} {:>6} {:>6} {:>7} {:>6} {:>7.3} {:>7.3} {:>7.2} {:>6} {:>6}",
                r.scenario,
                r.frames,
                r.points,
                r.good,
                r.lost,
                r.p50_px,
                r.p95_px,
                r.max_px,
                r.over_8px,
                r.reacquired
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// `dom bench soak`: the soaks `--filter` selects (soak_lockstep, soak_realtime), then their
/// figures, and with `--json` the document `{"benchmarks": [...], "soak": {"lockstep": {...},
/// "realtime": {...}}}`.
fn run_soak(a: &BenchArgs) -> anyhow::Result<ExitCode> {
    let wanted = |name: &str| a.filter.as_deref().is_none_or(|f| name.contains(f));
    let lockstep = if wanted("soak_lockstep") && a.runs > 0 {
        Some(soak::lockstep(&a.scenario, a.runs)?)
    } else {
        None
    };
    let realtime = if wanted("soak_realtime") && a.minutes > 0.0 {
        Some(soak::realtime(&a.scenario, a.minutes)?)
    } else {
        None
    };
    let benchmarks = soak::figures(lockstep.as_ref(), realtime.as_ref());
    if a.json {
        let doc = serde_json::json!({
            "benchmarks": benchmarks,
            "soak": { "lockstep": lockstep, "realtime": realtime },
        });
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(ExitCode::SUCCESS);
    }
    print_figures(&benchmarks, false)?;
    if let Some(l) = &lockstep {
        let rss = |s: &Option<soak::SoakSample>| s.as_ref().map_or(0, |s| s.mem.rss_kib);
        let hwm = |s: &Option<soak::SoakSample>| s.as_ref().map_or(0, |s| s.mem.hwm_kib);
        println!(
            "soak_lockstep: {} runs of {}, {} succeeded, {} identical to the first; VmRSS {} KiB \
             after run {}, {} KiB after run {}, {} KiB after run {} (VmHWM {} / {} KiB at runs \
             {} / {}); growth {} KiB from run {}, {} KiB over the second half ({:.2} KiB/run): \
             memory {}",
            l.runs,
            l.scenario,
            l.successes,
            l.identical_to_first,
            rss(&l.after_baseline),
            soak::RSS_BASELINE_RUN.min(l.runs),
            rss(&l.after_half),
            (l.runs / 2).max(1),
            rss(&l.after_last),
            l.runs,
            hwm(&l.after_baseline),
            hwm(&l.after_last),
            soak::RSS_BASELINE_RUN.min(l.runs),
            l.runs,
            l.rss_growth_kib,
            soak::RSS_BASELINE_RUN.min(l.runs),
            l.rss_growth_second_half_kib,
            l.rss_slope_kib_per_run,
            if l.memory_stable {
                "stable"
            } else {
                "NOT stable"
            },
        );
    }
    if let Some(r) = &realtime {
        println!(
            "soak_realtime: {:.1} min, {} runs of {} ({} succeeded), {} frames, deadline {:.1} ms: \
             {} missed ({} late, {} skipped; {} outside planning), {} watchdog trips, {} late \
             commands refused by the arms",
            r.run_wall_s / 60.0,
            r.runs,
            r.scenario,
            r.successes,
            r.frames,
            r.deadline_ms,
            r.missed,
            r.late,
            r.skipped,
            r.missed_outside_planning,
            r.watchdog_trips,
            r.arm_late_refusals,
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn print_figures(benchmarks: &[BenchFigure], json: bool) -> anyhow::Result<()> {
    let benchmarks = benchmarks.to_vec();
    if json {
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
    Ok(())
}
