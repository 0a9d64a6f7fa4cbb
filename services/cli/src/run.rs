//! `dom run`: the plant and every service as tasks of one process on one in-process Zenoh
//! session (nothing to install or start), a live progress line, and a report measured from
//! the plant's ground truth.
//!
//! The services start in pipeline order and the plant last, once every other service is
//! alive, so no frame is published before its consumers listen. The run ends when regulation
//! reports a final phase, or when the plant's time passes `run.duration_s` plus
//! [`END_GRACE_S`] (regulation times out first; the grace only catches a silent regulation).

use crate::registry::{LoopOptions, CLOSED_LOOP};
use crate::report::{Recorder, RunReport};
use anyhow::Context;
use clap::Args;
use dom_proto::keys::{Keys, Service};
use dom_proto::msg::{EePathPlan, RegulationStatus, SceneSpec, TaskPlan, Truth};
use dom_proto::scenario::{ClockKind, ControllerKind};
use dom_proto::Scenario;
use dom_runtime::{embedded_config, wait_alive, Node, ServeError, Shutdown};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// Sim time allowed past `run.duration_s` before the driver ends a run itself, s.
pub const END_GRACE_S: f64 = 2.0;
/// How long services get to come up, s.
pub const STARTUP_TIMEOUT_S: f64 = 20.0;

#[derive(Args, Debug, Clone)]
pub struct RunArgs {
    #[command(flatten)]
    pub task: ScenarioArgs,
    /// Directory for report.json and report.svg (default out/run-<scenario name>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print report.json to stdout and nothing else there.
    #[arg(long)]
    pub json: bool,
    /// Do not write recording.mcap (every message of the run) into the --out directory.
    #[arg(long)]
    pub no_record: bool,
    /// Serve the live dashboard on this address (default 127.0.0.1:8090) during the run,
    /// and keep it up after the run until Ctrl-C.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "127.0.0.1:8090")]
    pub dashboard: Option<std::net::SocketAddr>,
    /// Serve the live Foxglove view (WebSocket, `foxglove.websocket.v1`, read-only) on this
    /// port of 127.0.0.1 (default 8765) during the run, and keep it up after the run until
    /// Ctrl-C; open ws://127.0.0.1:PORT in the Foxglove app.
    #[arg(long, value_name = "PORT", num_args = 0..=1, default_missing_value = "8765")]
    pub foxglove: Option<u16>,
    /// No live progress line.
    #[arg(long)]
    pub quiet: bool,
    /// Perception's source: `tracked` (the plant's tracker, the oracle) or `pixels` (the
    /// rendered camera, segmented and tracked).
    #[arg(long, default_value = "tracked")]
    pub perception: dom_perception::Source,
}

/// The scenario of a closed-loop run and its overrides, shared by `dom run` and `dom monitor`.
#[derive(clap::Args, Debug, Clone)]
pub struct ScenarioArgs {
    /// Scenario file (TOML) with an [object] and a [task].
    pub scenario: PathBuf,
    /// The controller: pathset (§V) or baseline (eq. 34); default from the scenario.
    #[arg(long)]
    pub controller: Option<ControllerKind>,
    /// lockstep (deterministic, faster than real time) or realtime; default from the scenario.
    #[arg(long)]
    pub clock: Option<ClockKind>,
    /// Seed of the plant (camera noise) and the planner; default from the scenario.
    #[arg(long)]
    pub seed: Option<u64>,
}

impl ScenarioArgs {
    /// Loads the scenario and applies the overrides (the seed goes to the plant and the
    /// planner). Fails when the file does not load or has no [object] and [task].
    pub fn load(&self) -> anyhow::Result<(Scenario, ControllerKind, ClockKind, u64)> {
        let mut s = crate::load_scenario(&self.scenario)?;
        s.closed_loop()?;
        let seed = self.seed.unwrap_or(s.run.seed);
        s.planner.seed = seed;
        s.run.seed = seed;
        let controller = self.controller.unwrap_or(s.control.controller);
        let clock = self.clock.unwrap_or(s.run.clock);
        s.control.controller = controller;
        s.run.clock = clock;
        Ok((s, controller, clock, seed))
    }
}

/// What a run is asked to do, after command-line overrides.
#[derive(Clone, Debug)]
pub struct RunConfig {
    pub scenario: Scenario,
    pub controller: ControllerKind,
    pub clock: ClockKind,
    pub seed: u64,
    /// Print a live progress line on stderr.
    pub progress: bool,
    /// Perception's source (`pixels` also renders the camera).
    pub perception: dom_perception::Source,
}

impl RunConfig {
    /// A quiet run (no progress line) of `scenario` as it is.
    pub fn new(
        scenario: Scenario,
        controller: ControllerKind,
        clock: ClockKind,
        seed: u64,
    ) -> RunConfig {
        RunConfig {
            scenario,
            controller,
            clock,
            seed,
            progress: false,
            perception: dom_perception::Source::Tracked,
        }
    }

    /// The scenario with the overrides of `a` applied.
    pub fn from_args(a: &RunArgs) -> anyhow::Result<RunConfig> {
        let (s, controller, clock, seed) = a.task.load()?;
        Ok(RunConfig {
            scenario: s,
            controller,
            clock,
            seed,
            progress: !a.quiet && !a.json,
            perception: a.perception,
        })
    }
}

fn fresh_rig() -> Keys {
    static N: AtomicU64 = AtomicU64::new(0);
    Keys::new(&format!("run{}", N.fetch_add(1, Ordering::Relaxed)))
        .expect("run rig names are valid")
}

type Task = tokio::task::JoinHandle<Result<(), ServeError>>;

/// What an embedded run carries besides its services (all off by default).
#[derive(Default)]
pub struct RunAttach {
    /// Run on this session instead of a fresh embedded one (e.g. to watch it from a test).
    pub session: Option<zenoh::Session>,
    /// Use this rig instead of a fresh `run<N>` one.
    pub keys: Option<Keys>,
    /// Record every message of the run into this MCAP file.
    pub record: Option<PathBuf>,
    /// Serve the dashboard of the run on this (bound) listener.
    pub dashboard: Option<std::net::TcpListener>,
    /// Serve the live Foxglove bridge of the run on this (bound) listener.
    pub foxglove: Option<std::net::TcpListener>,
    /// End the run early when this fires (e.g. on SIGINT / SIGTERM).
    pub stop: Option<Shutdown>,
    /// After the run, keep the dashboard and the Foxglove bridge up until this fires.
    pub keep_dashboard: Option<Shutdown>,
}

/// An embedded run's report and, when recorded, what the recording holds.
#[derive(Debug)]
pub struct RunOutcome {
    pub report: RunReport,
    pub recording: Option<dom_recorder::RecordSummary>,
}

/// The recorder task, and the other viewers' tasks by name.
type Viewers = (
    Option<tokio::task::JoinHandle<Result<dom_recorder::RecordSummary, ServeError>>>,
    Vec<(&'static str, Task)>,
);

/// Starts the recorder, the dashboard and the Foxglove bridge of `attach` on the run's
/// session, before any service, so that they see every message; they stop on `viewers`.
async fn spawn_viewers(
    session: &zenoh::Session,
    keys: &Keys,
    cfg: &RunConfig,
    attach: &mut RunAttach,
    viewers: &Shutdown,
) -> anyhow::Result<Viewers> {
    let startup = Duration::from_secs_f64(STARTUP_TIMEOUT_S);
    let mut recorder = None;
    if let Some(path) = attach.record.clone() {
        let node = Node::on_session(session.clone(), keys.clone(), Service::Recorder).await?;
        let stop = viewers.clone();
        recorder = Some(tokio::spawn(async move {
            dom_recorder::serve(&node, &dom_recorder::RecorderOptions { path }, stop).await
        }));
        anyhow::ensure!(
            wait_alive(session, keys, Service::Recorder, startup).await,
            "the recorder did not come up"
        );
    }
    let mut others = Vec::new();
    if let Some(l) = attach.foxglove.take() {
        let node = Node::on_session(session.clone(), keys.clone(), Service::Foxglove).await?;
        let stop = viewers.clone();
        others.push((
            "foxglove",
            tokio::spawn(async move { dom_recorder::bridge::serve(&node, l, stop).await }),
        ));
        anyhow::ensure!(
            wait_alive(session, keys, Service::Foxglove, startup).await,
            "the Foxglove bridge did not come up"
        );
    }
    if let Some(l) = attach.dashboard.take() {
        l.set_nonblocking(true)?;
        let listener = tokio::net::TcpListener::from_std(l)?;
        let node = Node::on_session(session.clone(), keys.clone(), Service::Dashboard).await?;
        let stop = viewers.clone();
        let opts = dom_dashboard::DashboardOptions {
            scene: Some(SceneSpec::of(&cfg.scenario)),
        };
        others.push((
            "dashboard",
            tokio::spawn(async move { dom_dashboard::serve(&node, listener, opts, stop).await }),
        ));
        anyhow::ensure!(
            wait_alive(session, keys, Service::Dashboard, startup).await,
            "the dashboard did not come up"
        );
    }
    Ok((recorder, others))
}

async fn spawn_service(
    session: &zenoh::Session,
    keys: &Keys,
    service: Service,
    cfg: &RunConfig,
    shutdown: &Shutdown,
) -> anyhow::Result<Task> {
    let node = Node::on_session(session.clone(), keys.clone(), service).await?;
    let opts = LoopOptions {
        controller: Some(cfg.controller),
        clock: Some(cfg.clock),
        seed: Some(cfg.seed),
        perception: cfg.perception,
        ..LoopOptions::of(cfg.scenario.clone())
    };
    let stop = shutdown.clone();
    Ok(tokio::spawn(async move {
        crate::registry::serve_loop(&node, &opts, stop).await
    }))
}

/// Runs one scenario embedded and returns its report.
pub async fn run_embedded(cfg: &RunConfig) -> anyhow::Result<RunReport> {
    Ok(run_embedded_with(cfg, RunAttach::default()).await?.report)
}

/// Runs one scenario embedded with a recorder and/or dashboard attached.
pub async fn run_embedded_with(
    cfg: &RunConfig,
    mut attach: RunAttach,
) -> anyhow::Result<RunOutcome> {
    if let Err(why) = crate::feasible::preflight(&cfg.scenario) {
        return Ok(RunOutcome {
            report: RunReport::refused(&cfg.scenario, cfg.controller, cfg.seed, &why)?,
            recording: None,
        });
    }
    let session = match attach.session.take() {
        Some(s) => s,
        None => zenoh::open(embedded_config()?)
            .await
            .map_err(|e| anyhow::anyhow!("zenoh: {e}"))?,
    };
    let keys = attach.keys.take().unwrap_or_else(fresh_rig);
    let shutdown = Shutdown::new();
    let viewers = Shutdown::new();
    let (recorder, others) = spawn_viewers(&session, &keys, cfg, &mut attach, &viewers).await?;
    let stop = attach.stop.clone().unwrap_or_default();
    let mut tasks = Vec::new();
    let startup = Duration::from_secs_f64(STARTUP_TIMEOUT_S);
    // every service of the loop but the plant, each alive before the next
    let (plant, consumers) = CLOSED_LOOP.split_last().expect("the loop is not empty");
    for &service in consumers {
        tasks.push((
            service,
            spawn_service(&session, &keys, service, cfg, &shutdown).await?,
        ));
        anyhow::ensure!(
            wait_alive(&session, &keys, service, startup).await,
            "{service} did not come up"
        );
    }
    let monitor = Node::on_session(session.clone(), keys.clone(), Service::Cli).await?;
    let mut truth = monitor.subscriber::<Truth>(keys.truth()).await?;
    let mut status = monitor
        .subscriber::<RegulationStatus>(keys.regulation_status())
        .await?;
    let mut plans = monitor
        .subscriber::<TaskPlan>(keys.regulation_plan())
        .await?;
    let mut ee_paths = monitor
        .subscriber::<EePathPlan>(keys.regulation_ee_path())
        .await?;
    // the scene, for the viewers (the plant service itself does not publish it)
    monitor
        .publisher::<SceneSpec>(keys.scene(), dom_runtime::Qos::Command)
        .await?
        .put(0, &SceneSpec::of(&cfg.scenario))
        .await?;
    tasks.push((
        *plant,
        spawn_service(&session, &keys, *plant, cfg, &shutdown).await?,
    ));

    let s = &cfg.scenario;
    let mut rec = Recorder::new(s, cfg.controller, cfg.seed)?;
    let wall = Instant::now();
    let end_s = s.run.duration_s + END_GRACE_S;
    // a wall-clock guard so a wedged run cannot hang a test suite: generous for lockstep
    let wall_limit = Duration::from_secs_f64((s.run.duration_s * 20.0).max(120.0));
    let mut last_status: Option<RegulationStatus> = None;
    let mut end_stamp: Option<u64> = None;
    // The truth of a frame is stamped with the plant's clock when it is published, the
    // status with the camera frame's stamp; they can differ by a substep. Stamps within half
    // a control period are the same frame.
    let same_frame_ns = (0.5e9 / s.control.rate_hz) as u64;
    let mut last_print = Instant::now();
    loop {
        // biased, status first: regulation publishes a frame's status before the command
        // that lets the plant step to the next frame, so when a newer truth is queued the
        // status that ended the run (if any) is queued too
        tokio::select! {
            biased;
            r = status.recv() => {
                let Some(r) = r else { break };
                let st = r.msg.body;
                rec.on_status(&st, r.msg.stamp_ns);
                let done = st.phase.is_final();
                if cfg.progress && (done || last_print.elapsed() > Duration::from_millis(100)) {
                    last_print = Instant::now();
                    progress_line(&st, r.msg.stamp_ns, rec.min_do_obstacle_px());
                }
                last_status = Some(st);
                if done && end_stamp.is_none() {
                    end_stamp = Some(r.msg.stamp_ns);
                    if rec.last_stamp_ns().is_some_and(|l| l + same_frame_ns >= r.msg.stamp_ns) {
                        break;
                    }
                }
            }
            r = truth.recv() => {
                let Some(r) = r else { break };
                let stamp = r.msg.body.stamp_ns;
                // the report ends at the frame regulation ended the task on: frames the
                // plant steps after it (with hold commands) are not part of the run
                if end_stamp.is_none_or(|e| stamp <= e + same_frame_ns) {
                    rec.on_truth(&r.msg.body);
                }
                if end_stamp.is_some_and(|e| stamp + same_frame_ns >= e) {
                    break;
                }
                if stamp as f64 * 1e-9 > end_s {
                    tracing::warn!("regulation did not end the run by its time limit; ending it");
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
                tracing::warn!("run stopped on request");
                break;
            }
            _ = tokio::time::sleep(Duration::from_millis(200)) => {
                if wall.elapsed() > wall_limit {
                    tracing::error!("the run exceeded its wall-clock limit");
                    break;
                }
                if let Some((service, _)) = tasks.iter().find(|(_, t)| t.is_finished()) {
                    tracing::error!(service = service.as_str(), "a service stopped during the run");
                    break;
                }
            }
        }
    }
    // drain what is already queued so the report sees the last frames
    while let Some(r) = truth.try_recv() {
        if end_stamp.is_none_or(|e| r.msg.body.stamp_ns <= e + same_frame_ns) {
            rec.on_truth(&r.msg.body);
        }
    }
    if cfg.progress {
        eprintln!();
    }
    shutdown.trigger();
    let mut failures = Vec::new();
    for (service, t) in tasks {
        match tokio::time::timeout(Duration::from_secs(10), t).await {
            Ok(Ok(Ok(()))) => {}
            Ok(Ok(Err(e))) => failures.push(format!("{service}: {e}")),
            Ok(Err(e)) => failures.push(format!("{service} panicked: {e}")),
            Err(_) => failures.push(format!("{service} did not stop")),
        }
    }
    let mut report = rec.finish(last_status.as_ref(), &failures);
    report.wall_s = wall.elapsed().as_secs_f64();
    // the viewers stop last, so the recording holds everything the services published
    if let (false, Some(keep)) = (others.is_empty(), &attach.keep_dashboard) {
        if !keep.is_triggered() {
            eprintln!("{}", report.summary());
            eprintln!("the run has ended; the live views stay up until Ctrl-C");
        }
        keep.wait().await;
    }
    viewers.trigger();
    let mut recording = None;
    if let Some(t) = recorder {
        match tokio::time::timeout(Duration::from_secs(30), t).await {
            Ok(Ok(Ok(s))) => recording = Some(s),
            Ok(Ok(Err(e))) => failures.push(format!("recorder: {e}")),
            Ok(Err(e)) => failures.push(format!("recorder panicked: {e}")),
            Err(_) => failures.push("recorder did not finish its file".to_string()),
        }
    }
    for (name, t) in others {
        match tokio::time::timeout(Duration::from_secs(10), t).await {
            Ok(Ok(Ok(()))) => {}
            Ok(Ok(Err(e))) => failures.push(format!("{name}: {e}")),
            Ok(Err(e)) => failures.push(format!("{name} panicked: {e}")),
            Err(_) => failures.push(format!("{name} did not stop")),
        }
    }
    report.service_errors = failures;
    Ok(RunOutcome { report, recording })
}

fn progress_line(st: &RegulationStatus, stamp_ns: u64, min_do: f64) {
    let a = |b: bool| if b { '1' } else { '0' };
    let line = format!(
        "\r t={:6.2}s  {:<10} feature err {:7.1}  pivot {:6.1}px  a=[{}{}{}]  min d(O,E) {:5.1}px  stuck {}",
        stamp_ns as f64 * 1e-9,
        format!("{:?}", st.phase).to_lowercase(),
        st.feature_error,
        st.pivot_error_px,
        a(st.activation[0]),
        a(st.activation[1]),
        a(st.activation[2]),
        min_do,
        st.stuck_events
    );
    let mut err = std::io::stderr();
    let _ = err.write_all(line.as_bytes());
    let _ = err.flush();
}

/// The `dom run` command.
pub fn run(a: &RunArgs) -> anyhow::Result<ExitCode> {
    crate::init_logging();
    let cfg = RunConfig::from_args(a)?;
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    let dir = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(format!("run-{}", cfg.scenario.name)));
    crate::ensure_dir(&dir)?;
    let record = (!a.no_record).then(|| dir.join("recording.mcap"));
    let outcome = rt.block_on(async {
        let stop = Shutdown::new();
        stop.on_signals();
        let mut attach = RunAttach {
            record: record.clone(),
            stop: Some(stop.clone()),
            ..RunAttach::default()
        };
        if let Some(addr) = a.dashboard {
            let l = std::net::TcpListener::bind(addr)
                .with_context(|| format!("cannot listen on {addr} for the dashboard"))?;
            eprintln!("dashboard: http://{}/", l.local_addr()?);
            attach.dashboard = Some(l);
            attach.keep_dashboard = Some(stop.clone());
        }
        if let Some(port) = a.foxglove {
            let addr = std::net::SocketAddr::from(([127, 0, 0, 1], port));
            let l = dom_recorder::bridge::bind(addr)
                .with_context(|| format!("cannot listen on {addr} for the Foxglove bridge"))?;
            eprintln!(
                "foxglove: ws://{}/ (open it in the Foxglove app)",
                l.local_addr()?
            );
            attach.foxglove = Some(l);
            attach.keep_dashboard = Some(stop);
        }
        run_embedded_with(&cfg, attach).await
    })?;
    let report = outcome.report;
    let json = crate::report::write_report(&dir, &report, &cfg.scenario)?;
    if a.json {
        println!("{json}");
    } else {
        println!("{}", report.summary());
        if let (Some(p), Some(s)) = (&record, &outcome.recording) {
            println!(
                "recorded {} messages on {} keys into {}",
                s.messages,
                s.per_key.len(),
                p.display()
            );
        }
        println!("wrote {}", dir.display());
    }
    Ok(if report.success {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
