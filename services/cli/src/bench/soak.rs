//! `dom bench soak`: the whole embedded stack run for a long time in one process.
//!
//! * **soak_lockstep**: `--runs` lockstep runs of one scenario back to back in this process
//!   (each as `dom run` does it: a fresh in-process Zenoh session, every service and the
//!   plant as tasks, one shared tokio runtime), with the process's memory read from
//!   `/proc/self/status` after every run: `VmRSS` (resident now) and `VmHWM` (peak resident so
//!   far), and its thread and open-descriptor counts. Reported at run [`RSS_BASELINE_RUN`] and
//!   at the last run. Memory is *stable* when the resident set grows by less than
//!   [`RSS_STABLE_FRACTION`] over the second half of the runs: the first runs fill allocator
//!   pools, lazy statics and caches, while a leak of even 10 KiB a run shows as 1 MB, several
//!   percent, over a hundred runs.
//! * **soak_realtime**: realtime runs of one scenario back to back for `--minutes` of wall
//!   time (the last one is stopped when the time is up), with a probe on the run's session
//!   counting missed control deadlines: a camera frame whose regulation command
//!   (`regulation/command` with that `source_seq`) is not out within one control period
//!   (1 / `control.rate_hz`) of the frame's observation — late, or never because regulation
//!   was still busy with an earlier frame and went on with a newer one. Misses are counted
//!   by the regulation phase they happened in; regulation plans inside its control loop, so
//!   frames that wait for a plan (one is published between the frame and its answer) are
//!   missed by design and counted as `planning`. The watchdog trips of actuation and the late
//!   commands the arms refused are reported alongside.
//!
//! The figures are printed, never asserted: this is a benchmark, not a test.

use crate::run::{run_embedded, run_embedded_with, RunAttach, RunConfig};
use dom_proto::bench::{percentile, BenchFigure};
use dom_proto::keys::Keys;
use dom_proto::msg::VelocityCommand;
use dom_proto::msg::{ActuationReport, ArmState, Observation, Phase, RegulationStatus, TaskPlan};
use dom_proto::scenario::ClockKind;
use dom_proto::wire::decode;
use dom_proto::Scenario;
use dom_runtime::{embedded_config, Shutdown};
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::sample::Sample;

/// Scenario of both soaks unless `--scenario` says otherwise: one arm, one feedback point,
/// a task that succeeds in about 20 s of sim time (a few seconds of wall time in lockstep).
pub const SOAK_SCENARIO: &str = "sim/scenarios/box-insertion.toml";
/// Runs of the lockstep soak unless `--runs` says otherwise.
pub const DEFAULT_RUNS: usize = 200;
/// Wall minutes of the realtime soak unless `--minutes` says otherwise.
pub const DEFAULT_MINUTES: f64 = 10.0;
/// The run whose resident set is the baseline of the stability check.
pub const RSS_BASELINE_RUN: usize = 10;
/// Largest growth of the resident set over the second half of the runs that still counts as
/// stable, as a fraction of the resident set at the half-way run.
pub const RSS_STABLE_FRACTION: f64 = 0.01;

/// What `/proc/self` says about this process.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct ProcMemory {
    /// Resident set now, KiB.
    pub rss_kib: u64,
    /// Peak resident set so far, KiB.
    pub hwm_kib: u64,
    pub threads: u64,
    /// Open file descriptors.
    pub fds: u64,
}

impl ProcMemory {
    /// Reads `/proc/self/status` and `/proc/self/fd` (zeros where they cannot be read, e.g.
    /// on a system without procfs).
    pub fn now() -> ProcMemory {
        let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
        let field = |name: &str| -> u64 {
            status
                .lines()
                .find_map(|l| l.strip_prefix(name))
                .and_then(|v| v.split_whitespace().next())
                .and_then(|v| v.parse().ok())
                .unwrap_or(0)
        };
        let fds = std::fs::read_dir("/proc/self/fd").map_or(0, |d| d.count() as u64);
        ProcMemory {
            rss_kib: field("VmRSS:"),
            hwm_kib: field("VmHWM:"),
            threads: field("Threads:"),
            fds,
        }
    }
}

/// One sample of the lockstep soak: the process after run `run` (1-based).
#[derive(Clone, Debug, Serialize)]
pub struct SoakSample {
    pub run: usize,
    #[serde(flatten)]
    pub mem: ProcMemory,
}

/// The outcome of the lockstep soak.
#[derive(Clone, Debug, Serialize)]
pub struct LockstepSoak {
    pub scenario: String,
    pub runs: usize,
    pub successes: usize,
    /// Runs whose report.json equals the first run's in everything but `wall_s` (lockstep
    /// runs are deterministic for a seed; every run here has the same seed).
    pub identical_to_first: usize,
    /// Runs that ended with a service error (listed in `errors`, the first few).
    pub failed_runs: usize,
    pub errors: Vec<String>,
    /// The process after run 1 (what one run costs from a cold start).
    pub after_run_1: Option<SoakSample>,
    /// After run [`RSS_BASELINE_RUN`] (the baseline).
    pub after_baseline: Option<SoakSample>,
    /// After the half-way run (`runs / 2`, at least 1).
    pub after_half: Option<SoakSample>,
    /// After the last run.
    pub after_last: Option<SoakSample>,
    /// VmRSS after the last run minus after the baseline run, KiB.
    pub rss_growth_kib: i64,
    /// VmRSS after the last run minus after the half-way run, KiB.
    pub rss_growth_second_half_kib: i64,
    /// Least-squares slope of VmRSS over the second half of the runs, KiB per run.
    pub rss_slope_kib_per_run: f64,
    /// The second half's growth is within [`RSS_STABLE_FRACTION`].
    pub memory_stable: bool,
    /// Every tenth run (and the first and last).
    pub samples: Vec<SoakSample>,
    /// Wall time of one run, ms: median and extremes.
    pub run_wall_ms_median: f64,
    pub run_wall_ms_min: f64,
    pub run_wall_ms_max: f64,
    #[serde(skip)]
    run_wall_ms: Vec<f64>,
}

/// The outcome of the realtime soak.
#[derive(Clone, Debug, Default, Serialize)]
pub struct RealtimeSoak {
    pub scenario: String,
    pub minutes: f64,
    /// Wall time spent in realtime runs (service start-up excluded), s.
    pub run_wall_s: f64,
    pub runs: usize,
    pub successes: usize,
    /// The control deadline, ms (one control period).
    pub deadline_ms: f64,
    /// Camera frames observed.
    pub frames: u64,
    /// Frames with a regulation command within the deadline.
    pub on_time: u64,
    /// Frames whose command came after the deadline.
    pub late: u64,
    /// Frames that got no command at all (regulation went on with a newer frame).
    pub skipped: u64,
    /// `late + skipped`.
    pub missed: u64,
    /// Misses by the regulation phase when the frame was observed (`planning` also for
    /// frames that waited for a plan, see the module doc).
    pub missed_by_phase: BTreeMap<String, u64>,
    /// Misses outside planning (the phases in which regulation only tracks).
    pub missed_outside_planning: u64,
    /// Observation → regulation command, ms, over the frames that got one.
    pub latency_p50_ms: f64,
    pub latency_p99_ms: f64,
    pub latency_max_ms: f64,
    /// Actuation watchdog trips, summed over runs.
    pub watchdog_trips: u64,
    /// Commands the arms refused as too old, summed over runs.
    pub arm_late_refusals: u64,
    pub errors: Vec<String>,
    #[serde(skip)]
    latencies_ms: Vec<f64>,
}

fn load(scenario: &Path, clock: ClockKind) -> anyhow::Result<RunConfig> {
    let mut s = Scenario::load(scenario)?;
    s.closed_loop()?;
    s.run.clock = clock;
    let (controller, seed) = (s.control.controller, s.run.seed);
    Ok(RunConfig::new(s, controller, clock, seed))
}

fn runtime() -> anyhow::Result<tokio::runtime::Runtime> {
    Ok(tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?)
}

/// Least-squares slope of `y` over `x`.
fn slope(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    if points.len() < 2 {
        return 0.0;
    }
    let (mx, my) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), &(x, y)| (a + x / n, b + y / n));
    let (num, den) = points.iter().fold((0.0, 0.0), |(a, b), &(x, y)| {
        (a + (x - mx) * (y - my), b + (x - mx) * (x - mx))
    });
    if den > 0.0 {
        num / den
    } else {
        0.0
    }
}

/// `runs` lockstep runs of `scenario` back to back in this process.
pub fn lockstep(scenario: &Path, runs: usize) -> anyhow::Result<LockstepSoak> {
    let cfg = load(scenario, ClockKind::Lockstep)?;
    let rt = runtime()?;
    let mut out = LockstepSoak {
        scenario: cfg.scenario.name.clone(),
        runs: 0,
        successes: 0,
        identical_to_first: 0,
        failed_runs: 0,
        errors: Vec::new(),
        after_run_1: None,
        after_baseline: None,
        after_half: None,
        after_last: None,
        rss_growth_kib: 0,
        rss_growth_second_half_kib: 0,
        rss_slope_kib_per_run: 0.0,
        memory_stable: false,
        samples: Vec::new(),
        run_wall_ms_median: 0.0,
        run_wall_ms_min: 0.0,
        run_wall_ms_max: 0.0,
        run_wall_ms: Vec::new(),
    };
    let mut first: Option<String> = None;
    let mut walls = Vec::with_capacity(runs);
    let mut trend = Vec::new();
    for run in 1..=runs {
        let t = Instant::now();
        let report = rt.block_on(run_embedded(&cfg))?;
        walls.push(t.elapsed().as_secs_f64() * 1e3);
        let mem = ProcMemory::now();
        let sample = SoakSample { run, mem };
        out.runs = run;
        out.successes += usize::from(report.success);
        // the whole report but its wall-clock time: a lockstep run repeats exactly
        let fingerprint = serde_json::to_string(&crate::report::RunReport {
            wall_s: 0.0,
            ..report.clone()
        })?;
        match &first {
            None => {
                first = Some(fingerprint);
                out.identical_to_first += 1;
            }
            Some(f) => out.identical_to_first += usize::from(*f == fingerprint),
        }
        if !report.service_errors.is_empty() {
            out.failed_runs += 1;
            if out.errors.len() < 5 {
                out.errors
                    .push(format!("run {run}: {}", report.service_errors.join("; ")));
            }
        }
        if run == 1 {
            out.after_run_1 = Some(sample.clone());
        }
        if run == RSS_BASELINE_RUN.min(runs) {
            out.after_baseline = Some(sample.clone());
        }
        let half = (runs / 2).max(1);
        if run == half {
            out.after_half = Some(sample.clone());
        }
        if run >= half {
            trend.push((run as f64, mem.rss_kib as f64));
        }
        if run == 1 || run % 10 == 0 || run == runs {
            eprintln!(
                "dom bench soak: lockstep run {run}/{runs}: {:?} in {:.0} ms; VmRSS {} KiB, \
                 VmHWM {} KiB, {} threads, {} fds",
                report.final_phase,
                walls[walls.len() - 1],
                mem.rss_kib,
                mem.hwm_kib,
                mem.threads,
                mem.fds
            );
            out.samples.push(sample.clone());
        }
        out.after_last = Some(sample);
    }
    if let (Some(b), Some(l)) = (&out.after_baseline, &out.after_last) {
        out.rss_growth_kib = l.mem.rss_kib as i64 - b.mem.rss_kib as i64;
    }
    if let (Some(h), Some(l)) = (&out.after_half, &out.after_last) {
        out.rss_growth_second_half_kib = l.mem.rss_kib as i64 - h.mem.rss_kib as i64;
        out.memory_stable =
            (out.rss_growth_second_half_kib as f64) <= RSS_STABLE_FRACTION * h.mem.rss_kib as f64;
    }
    out.rss_slope_kib_per_run = slope(&trend);
    walls.sort_by(f64::total_cmp);
    out.run_wall_ms_median = percentile(&walls, 0.5);
    out.run_wall_ms_min = walls.first().copied().unwrap_or(0.0);
    out.run_wall_ms_max = walls.last().copied().unwrap_or(0.0);
    out.run_wall_ms = walls;
    Ok(out)
}

/// What the deadline probe hears, stamped on arrival (in Zenoh's callback, before decoding
/// the next sample, as `dom bench loop`'s probe does).
enum Heard {
    Observation(u64, Instant),
    Command(u64, Instant),
    Status(Phase),
    /// A task plan was published (regulation planned or replanned).
    Plan(Instant),
    Watchdog(u64),
    ArmLate(String, u64),
}

/// Per run: the frames, their commands and the phase each frame was observed in.
#[derive(Default)]
struct DeadlineTally {
    /// frame → (observed at, phase then)
    observed: HashMap<u64, (Instant, Phase)>,
    /// frame → first command for it
    commanded: HashMap<u64, Instant>,
    phase: Option<Phase>,
    /// When task plans were published.
    plans: Vec<Instant>,
    watchdog_trips: u64,
    arm_late: BTreeMap<String, u64>,
}

impl DeadlineTally {
    fn take(&mut self, h: Heard) {
        match h {
            Heard::Observation(f, at) => {
                let phase = self.phase.unwrap_or(Phase::Idle);
                self.observed.entry(f).or_insert((at, phase));
            }
            Heard::Command(f, at) => {
                self.commanded.entry(f).or_insert(at);
            }
            Heard::Status(p) => self.phase = Some(p),
            Heard::Plan(at) => self.plans.push(at),
            Heard::Watchdog(n) => self.watchdog_trips = self.watchdog_trips.max(n),
            Heard::ArmLate(arm, n) => {
                let e = self.arm_late.entry(arm).or_default();
                *e = (*e).max(n);
            }
        }
    }

    /// Adds this run's counts to `out`. Frames after the last commanded one are not judged
    /// (the run ended before regulation could answer them).
    ///
    /// A missed frame counts as missed while planning when a task plan was published between
    /// its observation and the command that answered it or, for a frame never answered, the
    /// next command: regulation plans inside its loop and publishes the status saying so only
    /// afterwards, so the last status seen still names the phase before planning.
    fn add_to(self, out: &mut RealtimeSoak, deadline: Duration) {
        let Some(&last) = self.commanded.keys().max() else {
            return;
        };
        let mut answers: Vec<(u64, Instant)> =
            self.commanded.iter().map(|(&f, &t)| (f, t)).collect();
        answers.sort_unstable_by_key(|&(f, _)| f);
        let next_answer = |frame: u64| -> Option<Instant> {
            let i = answers.partition_point(|&(f, _)| f <= frame);
            answers[i..].iter().map(|&(_, t)| t).min()
        };
        for (frame, (at, phase)) in &self.observed {
            if *frame > last {
                continue;
            }
            out.frames += 1;
            let miss = match self.commanded.get(frame) {
                Some(c) => {
                    let lat = c.saturating_duration_since(*at);
                    out.latencies_ms.push(lat.as_secs_f64() * 1e3);
                    if lat > deadline {
                        out.late += 1;
                        true
                    } else {
                        out.on_time += 1;
                        false
                    }
                }
                None => {
                    out.skipped += 1;
                    true
                }
            };
            if miss {
                let answered = self
                    .commanded
                    .get(frame)
                    .copied()
                    .or_else(|| next_answer(*frame));
                let planning = *phase == Phase::Planning
                    || answered.is_some_and(|a| self.plans.iter().any(|p| p >= at && *p <= a));
                let name = if planning {
                    "planning".to_string()
                } else {
                    format!("{phase:?}").to_lowercase()
                };
                *out.missed_by_phase.entry(name).or_default() += 1;
                if !planning {
                    out.missed_outside_planning += 1;
                }
            }
        }
        out.missed = out.late + out.skipped;
        out.watchdog_trips += self.watchdog_trips;
        out.arm_late_refusals += self.arm_late.values().sum::<u64>();
    }
}

async fn subscribe<F>(
    session: &zenoh::Session,
    key: String,
    f: F,
) -> anyhow::Result<zenoh::pubsub::Subscriber<()>>
where
    F: Fn(Sample) + Send + Sync + 'static,
{
    session
        .declare_subscriber(key)
        .callback(f)
        .await
        .map_err(|e| anyhow::anyhow!("zenoh: {e}"))
}

/// Declares the probe's subscribers on `keys`; they feed `tally` until dropped.
async fn deadline_probe(
    session: &zenoh::Session,
    keys: &Keys,
    tally: &Arc<Mutex<DeadlineTally>>,
) -> anyhow::Result<Vec<zenoh::pubsub::Subscriber<()>>> {
    let feed = |t: &Arc<Mutex<DeadlineTally>>| {
        let t = t.clone();
        move |h: Heard| {
            if let Ok(mut t) = t.lock() {
                t.take(h);
            }
        }
    };
    let mut subs = Vec::new();
    let f = feed(tally);
    subs.push(
        subscribe(session, keys.observation(), move |s: Sample| {
            let at = Instant::now();
            if let Ok(o) = decode::<Observation>(&s.payload().to_bytes()) {
                f(Heard::Observation(o.body.seq, at));
            }
        })
        .await?,
    );
    let f = feed(tally);
    subs.push(
        subscribe(session, keys.velocity_command(), move |s: Sample| {
            let at = Instant::now();
            if let Ok(c) = decode::<VelocityCommand>(&s.payload().to_bytes()) {
                f(Heard::Command(c.body.source_seq, at));
            }
        })
        .await?,
    );
    let f = feed(tally);
    subs.push(
        subscribe(session, keys.regulation_status(), move |s: Sample| {
            if let Ok(st) = decode::<RegulationStatus>(&s.payload().to_bytes()) {
                f(Heard::Status(st.body.phase));
            }
        })
        .await?,
    );
    let f = feed(tally);
    subs.push(
        subscribe(session, keys.regulation_plan(), move |s: Sample| {
            let at = Instant::now();
            if decode::<TaskPlan>(&s.payload().to_bytes()).is_ok() {
                f(Heard::Plan(at));
            }
        })
        .await?,
    );
    let f = feed(tally);
    subs.push(
        subscribe(session, keys.actuation_status(), move |s: Sample| {
            if let Ok(r) = decode::<ActuationReport>(&s.payload().to_bytes()) {
                f(Heard::Watchdog(r.body.watchdog_trips));
            }
        })
        .await?,
    );
    let f = feed(tally);
    subs.push(
        subscribe(session, keys.arm_state_all(), move |s: Sample| {
            if let Ok(a) = decode::<ArmState>(&s.payload().to_bytes()) {
                f(Heard::ArmLate(
                    a.body.arm.as_str().to_string(),
                    a.body.rejects.late,
                ));
            }
        })
        .await?,
    );
    Ok(subs)
}

/// Realtime runs of `scenario` back to back for `minutes` of wall time.
pub fn realtime(scenario: &Path, minutes: f64) -> anyhow::Result<RealtimeSoak> {
    anyhow::ensure!(
        minutes.is_finite() && minutes > 0.0,
        "--minutes must be a positive number, got {minutes}"
    );
    let cfg = load(scenario, ClockKind::Realtime)?;
    let deadline = Duration::from_secs_f64(1.0 / cfg.scenario.control.rate_hz);
    let mut out = RealtimeSoak {
        scenario: cfg.scenario.name.clone(),
        minutes,
        deadline_ms: deadline.as_secs_f64() * 1e3,
        ..RealtimeSoak::default()
    };
    let rt = runtime()?;
    let budget = Duration::from_secs_f64(minutes * 60.0);
    let start = Instant::now();
    rt.block_on(async {
        while start.elapsed() < budget {
            let session = zenoh::open(embedded_config()?)
                .await
                .map_err(|e| anyhow::anyhow!("zenoh: {e}"))?;
            let keys = Keys::new(&super::fresh_rig("soakrt"))?;
            let tally = Arc::new(Mutex::new(DeadlineTally::default()));
            let subs = deadline_probe(&session, &keys, &tally).await?;
            let stop = Shutdown::new();
            let timer = {
                let (stop, left) = (stop.clone(), budget.saturating_sub(start.elapsed()));
                tokio::spawn(async move {
                    tokio::time::sleep(left).await;
                    stop.trigger();
                })
            };
            let attach = RunAttach {
                session: Some(session.clone()),
                keys: Some(keys),
                stop: Some(stop),
                ..RunAttach::default()
            };
            let outcome = run_embedded_with(&cfg, attach).await?;
            timer.abort();
            drop(subs);
            let report = outcome.report;
            out.runs += 1;
            out.successes += usize::from(report.success);
            out.run_wall_s += report.wall_s;
            if !report.service_errors.is_empty() && out.errors.len() < 5 {
                out.errors.push(format!(
                    "run {}: {}",
                    out.runs,
                    report.service_errors.join("; ")
                ));
            }
            let tally = std::mem::take(
                &mut *tally
                    .lock()
                    .map_err(|_| anyhow::anyhow!("the deadline probe panicked"))?,
            );
            tally.add_to(&mut out, deadline);
            eprintln!(
                "dom bench soak: realtime run {} ({:?}, {:.1} s): so far {} frames, {} missed \
                 ({} outside planning), {:.1} of {minutes} min",
                out.runs,
                report.final_phase,
                report.wall_s,
                out.frames,
                out.missed,
                out.missed_outside_planning,
                start.elapsed().as_secs_f64() / 60.0,
            );
            let _ = session.close().await;
        }
        anyhow::Ok(())
    })?;
    let mut lat = std::mem::take(&mut out.latencies_ms);
    lat.sort_by(f64::total_cmp);
    out.latency_p50_ms = percentile(&lat, 0.5);
    out.latency_p99_ms = percentile(&lat, 0.99);
    out.latency_max_ms = lat.last().copied().unwrap_or(0.0);
    out.latencies_ms = lat;
    Ok(out)
}

/// The benchmark figures of the soaks (wall time per lockstep run; observation → command
/// latency in the realtime soak).
pub fn figures(
    lockstep: Option<&LockstepSoak>,
    realtime: Option<&RealtimeSoak>,
) -> Vec<BenchFigure> {
    let mut out = Vec::new();
    if let Some(l) = lockstep {
        out.push(BenchFigure::from_samples("soak_lockstep", &l.run_wall_ms));
    }
    if let Some(r) = realtime {
        let mut f = BenchFigure::from_samples("soak_realtime", &r.latencies_ms);
        f.p50_ms = Some(r.latency_p50_ms);
        f.p99_ms = Some(r.latency_p99_ms);
        out.push(f);
    }
    out
}
