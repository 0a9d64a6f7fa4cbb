//! `dom suite`: closed-loop tasks × controllers, in lockstep, as a table (path set and
//! baseline side by side) or JSON rows.
//!
//! The tasks are either the task scenarios of sim/scenarios × N seeds (the planning-only
//! scenes fig12–fig14 only with `--stress`), or with `--generated N` the generated tasks of
//! seeds 1..=N of every family ([`dom_sim::tasks`]), one row per family.
//!
//! For a scenario file, each seed perturbs the object's initial pose (a translation of up to
//! [`POSE_JITTER_PX`] px and a rotation of up to [`POSE_JITTER_DEG`]°, kept only when the
//! rest shape stays clear of obstacles) and seeds the camera noise and the planner. A
//! generated task runs as generated (`dom run` on its file repeats it).

use crate::report::RunReport;
use crate::run::{run_embedded, RunConfig};
use clap::Args;
use dom_proto::scenario::{ClockKind, ControllerKind};
use dom_proto::{Point, Polygon, Rng, Scenario};
use dom_sim::tasks::Family;
use serde::Serialize;
use std::collections::BTreeMap;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

/// Largest translation of the initial pose per seed, px.
pub const POSE_JITTER_PX: f64 = 6.0;
/// Largest rotation of the initial pose per seed, degrees.
pub const POSE_JITTER_DEG: f64 = 2.0;
/// RNG stream of the pose jitter.
const POSE_STREAM: u64 = 7;
/// The failure kind counted for a failed run whose report names none.
pub const UNCLASSIFIED: &str = "unclassified";

#[derive(Args, Debug)]
pub struct SuiteArgs {
    /// Scenario files (default: every closed-loop task scenario in sim/scenarios).
    pub files: Vec<PathBuf>,
    /// Only this controller (default: both).
    #[arg(long)]
    pub controller: Option<ControllerKind>,
    /// Seeds per scenario.
    #[arg(long, default_value_t = 3)]
    pub seeds: u64,
    /// Instead of scenario files: N generated tasks (seeds 1..=N) of every family, or of
    /// `--family`, one row per family and controller.
    #[arg(long, value_name = "N", conflicts_with = "files")]
    pub generated: Option<u64>,
    /// Only this task family (with `--generated`).
    #[arg(long, requires = "generated")]
    pub family: Option<Family>,
    /// Also run the planning-only scenes of sim/scenarios (fig12–fig14), placed for a
    /// planning figure rather than for a feasible manipulation.
    #[arg(long)]
    pub stress: bool,
    /// Print {"rows": [...]} as JSON.
    #[arg(long)]
    pub json: bool,
    /// Perception's source: `tracked` (the plant's tracker, the oracle) or `pixels` (the
    /// rendered camera, segmented and tracked).
    #[arg(long, default_value = "tracked")]
    pub perception: dom_perception::Source,
    /// Also write every run's report.json, report.svg and scenario.toml (the run's scenario:
    /// `dom run` on it repeats the run) into DIR/<scenario>-<controller>-seed<N>/ (for a
    /// generated task DIR/<family>-s<N>-<controller>/), to look into the runs that failed.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// The ablation instead: one row per departure from the paper switched off (and one
    /// with all on) over all the tasks (generated, or scenario files × seeds), path-set
    /// controller only (docs/choices.md).
    #[arg(long, conflicts_with = "controller")]
    pub ablation: bool,
}

/// One line of the table: the runs of one scenario (or task family) with one controller.
#[derive(Clone, Debug, Serialize)]
pub struct SuiteRow {
    /// The scenario's name, or the family's for generated tasks.
    pub scenario: String,
    /// The task family of a row of generated tasks.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub family: Option<String>,
    pub controller: ControllerKind,
    pub runs: usize,
    pub success_rate: f64,
    pub mean_duration_s: f64,
    /// Mean object–obstacle contact time per run, s.
    pub do_obstacle_contact_s: f64,
    /// End-effector contacts, summed over runs.
    pub ee_obstacle_contacts: u32,
    /// Mean stuck events per run.
    pub stuck_events: f64,
    pub min_do_obstacle_px: f64,
    pub max_strain: f64,
    /// Failed runs by the failure kind of their report (`failure.kind`; [`UNCLASSIFIED`]
    /// when the report names none).
    pub failures: BTreeMap<String, u32>,
}

#[derive(Serialize)]
struct SuiteDoc {
    rows: Vec<SuiteRow>,
}

/// One run of a suite without its controller: the scenario as it runs, its row and where
/// its outputs go.
#[derive(Clone, Debug)]
pub struct SuiteTask {
    /// The row it is counted in (scenario or family name).
    pub row: String,
    pub family: Option<Family>,
    /// The scenario as it runs.
    pub scenario: Scenario,
    /// The run's seed (plant, camera noise).
    pub seed: u64,
    /// The scenario file written with `--out` (`dom run` on it repeats the run).
    pub file: String,
    /// Directory name of its outputs with `--out`, before `-<controller>` … .
    pub(crate) dir: String,
}

impl SuiteTask {
    fn dir_for(&self, c: ControllerKind) -> String {
        match self.family {
            Some(_) => format!("{}-{}", self.dir, c.as_str()),
            None => format!("{}-{}-seed{}", self.dir, c.as_str(), self.seed),
        }
    }
}

/// Whether a shipped scenario is one of the paper's planning-only scenes (fig12–fig14).
pub fn planning_only(s: &Scenario) -> bool {
    ["fig12", "fig13", "fig14"]
        .iter()
        .any(|p| s.name.starts_with(p))
}

/// The scenarios × seeds 1..=`seeds`, each seed's pose jittered ([`jittered`]).
pub fn scenario_tasks(scenarios: &[Scenario], seeds: u64) -> Vec<SuiteTask> {
    let mut out = Vec::new();
    for s in scenarios {
        for seed in 1..=seeds {
            let scenario = jittered(s, seed);
            out.push(SuiteTask {
                row: s.name.clone(),
                family: None,
                file: scenario.to_toml_string(),
                scenario,
                seed,
                dir: s.name.clone(),
            });
        }
    }
    out
}

/// The generated tasks of seeds 1..=`n` of each family, run as generated.
pub fn generated_tasks(families: &[Family], n: u64) -> anyhow::Result<Vec<SuiteTask>> {
    let mut out = Vec::new();
    for &f in families {
        for seed in 1..=n {
            let scenario = dom_sim::tasks::generate(f, seed)?;
            out.push(SuiteTask {
                row: f.as_str().to_string(),
                family: Some(f),
                file: dom_sim::tasks::task_file(f, seed, &scenario),
                seed: scenario.run.seed,
                dir: scenario.name.clone(),
                scenario,
            });
        }
    }
    Ok(out)
}

/// The scenario with seed `seed`'s initial-pose jitter (seed 0: unchanged).
pub fn jittered(s: &Scenario, seed: u64) -> Scenario {
    let mut out = s.clone();
    out.run.seed = seed;
    out.planner.seed = seed;
    let Some(obj) = out.object.as_mut() else {
        return out;
    };
    if seed == 0 {
        return out;
    }
    let mut rng = Rng::derive(seed, POSE_STREAM);
    let (dx, dy) = (
        rng.range(-1.0, 1.0) * POSE_JITTER_PX,
        rng.range(-1.0, 1.0) * POSE_JITTER_PX,
    );
    let rot = rng.range(-1.0, 1.0) * POSE_JITTER_DEG;
    let mut cand = obj.clone();
    cand.origin += Point::new(dx, dy);
    cand.rotation_deg += rot;
    let [w, h] = cand.size;
    let corners = [
        Point::ZERO,
        Point::new(w, 0.0),
        Point::new(w, h),
        Point::new(0.0, h),
    ];
    let pts: Vec<Point> = corners.iter().map(|&c| cand.rest_to_image(c)).collect();
    let clear = Polygon::new(pts.clone()).is_ok_and(|rest| {
        s.obstacles
            .iter()
            .all(|o| rest.dist_to_polygon(&o.polygon) > 0.0)
            && pts.iter().all(|p| s.scene().in_image(*p))
    });
    if clear {
        *obj = cand;
    }
    out
}

/// The closed-loop scenarios of a directory, sorted by file name.
pub fn closed_loop_scenarios(dir: &Path) -> anyhow::Result<Vec<(PathBuf, Scenario)>> {
    let mut out = Vec::new();
    for e in
        std::fs::read_dir(dir).map_err(|e| anyhow::anyhow!("cannot read {}: {e}", dir.display()))?
    {
        let p = e?.path();
        if p.extension().is_some_and(|x| x == "toml") {
            if let Ok(s) = Scenario::load(&p) {
                if s.closed_loop().is_ok() {
                    out.push((p, s));
                }
            }
        }
    }
    out.sort_by(|a, b| a.0.cmp(&b.0));
    Ok(out)
}

/// Runs the scenarios × seeds and returns their rows; with `out`, every run's report.json,
/// report.svg and scenario.toml go into `out/<scenario>-<controller>-seed<N>/` as they come.
pub async fn suite(
    scenarios: &[Scenario],
    controllers: &[ControllerKind],
    seeds: u64,
    out: Option<&Path>,
) -> anyhow::Result<Vec<SuiteRow>> {
    run_tasks(&scenario_tasks(scenarios, seeds), controllers, out, false).await
}

/// Runs every task with every controller, one after the other, and returns one row per
/// task row and controller (in the order the rows first appear). With `out`, each run's
/// outputs are written as it ends; with `progress`, a progress line (done/total, successes
/// so far, estimated time left) goes to stderr.
pub async fn run_tasks(
    tasks: &[SuiteTask],
    controllers: &[ControllerKind],
    out: Option<&Path>,
    progress: bool,
) -> anyhow::Result<Vec<SuiteRow>> {
    run_tasks_with(
        tasks,
        controllers,
        out,
        progress,
        dom_perception::Source::Tracked,
    )
    .await
}

/// [`run_tasks`] with perception from `perception`.
pub async fn run_tasks_with(
    tasks: &[SuiteTask],
    controllers: &[ControllerKind],
    out: Option<&Path>,
    progress: bool,
    perception: dom_perception::Source,
) -> anyhow::Result<Vec<SuiteRow>> {
    let mut groups: Vec<(String, Option<Family>, ControllerKind, Vec<RunReport>)> = Vec::new();
    let mut meter = Progress::new(tasks.len() * controllers.len(), progress);
    for t in tasks {
        for &c in controllers {
            let mut cfg = RunConfig::new(t.scenario.clone(), c, ClockKind::Lockstep, t.seed);
            cfg.perception = perception;
            let report = run_embedded(&cfg).await?;
            if let Some(out) = out {
                let dir = crate::ensure_dir(&out.join(t.dir_for(c)))?;
                crate::report::write_report(&dir, &report, &cfg.scenario)?;
                crate::write_file(&dir.join("scenario.toml"), &t.file)?;
            }
            meter.tick(report.success);
            match groups.iter_mut().find(|g| g.0 == t.row && g.2 == c) {
                Some(g) => g.3.push(report),
                None => groups.push((t.row.clone(), t.family, c, vec![report])),
            }
        }
    }
    meter.finish();
    // rows grouped by task row, the controllers in the order asked for
    let mut order: Vec<String> = Vec::new();
    for g in &groups {
        if !order.contains(&g.0) {
            order.push(g.0.clone());
        }
    }
    let mut rows = Vec::new();
    for name in &order {
        for &c in controllers {
            if let Some(g) = groups.iter().find(|g| &g.0 == name && g.2 == c) {
                rows.push(row(&g.0, g.1, c, &g.3));
            }
        }
    }
    Ok(rows)
}

/// The failure kind a report names (`failure.kind`), if any.
pub fn failure_kind(r: &RunReport) -> Option<String> {
    let v = serde_json::to_value(r).ok()?;
    v.get("failure")?.get("kind")?.as_str().map(str::to_string)
}

fn row(name: &str, family: Option<Family>, c: ControllerKind, reports: &[RunReport]) -> SuiteRow {
    let n = reports.len().max(1) as f64;
    let mut failures = BTreeMap::new();
    for r in reports.iter().filter(|r| !r.success) {
        let kind = failure_kind(r).unwrap_or_else(|| UNCLASSIFIED.to_string());
        *failures.entry(kind).or_insert(0) += 1;
    }
    SuiteRow {
        scenario: name.to_string(),
        family: family.map(|f| f.as_str().to_string()),
        controller: c,
        runs: reports.len(),
        success_rate: reports.iter().filter(|r| r.success).count() as f64 / n,
        mean_duration_s: reports.iter().map(|r| r.duration_s).sum::<f64>() / n,
        do_obstacle_contact_s: reports.iter().map(|r| r.do_obstacle_contact_s).sum::<f64>() / n,
        ee_obstacle_contacts: reports.iter().map(|r| r.ee_obstacle_contacts).sum(),
        stuck_events: reports.iter().map(|r| r.stuck_events as f64).sum::<f64>() / n,
        min_do_obstacle_px: reports
            .iter()
            .map(|r| r.min_do_obstacle_px)
            .fold(f64::INFINITY, f64::min),
        max_strain: reports.iter().map(|r| r.max_strain).fold(0.0, f64::max),
        failures,
    }
}

/// The progress line of a suite on stderr.
struct Progress {
    total: usize,
    done: usize,
    ok: usize,
    t0: Instant,
    on: bool,
    tty: bool,
}

impl Progress {
    fn new(total: usize, on: bool) -> Progress {
        Progress {
            total,
            done: 0,
            ok: 0,
            t0: Instant::now(),
            on,
            tty: std::io::stderr().is_terminal(),
        }
    }
    fn tick(&mut self, success: bool) {
        self.done += 1;
        self.ok += usize::from(success);
        if !self.on {
            return;
        }
        let elapsed = self.t0.elapsed().as_secs_f64();
        let left = elapsed / self.done as f64 * (self.total - self.done) as f64;
        let line = format!(
            "suite: {}/{} runs, {} succeeded ({:.0} %), {} elapsed, about {} left",
            self.done,
            self.total,
            self.ok,
            100.0 * self.ok as f64 / self.done as f64,
            mmss(elapsed),
            mmss(left)
        );
        let mut e = std::io::stderr();
        let _ = if self.tty {
            write!(e, "\r{line}\x1b[K")
        } else {
            writeln!(e, "{line}")
        };
        let _ = e.flush();
    }
    fn finish(&self) {
        if self.on && self.tty && self.done > 0 {
            eprintln!();
        }
    }
}

fn mmss(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    format!("{}:{:02}", s / 60, s % 60)
}

pub fn run(a: &SuiteArgs) -> anyhow::Result<ExitCode> {
    let tasks = match a.generated {
        Some(n) => {
            let families: Vec<Family> = match a.family {
                Some(f) => vec![f],
                None => Family::ALL.to_vec(),
            };
            generated_tasks(&families, n)?
        }
        None => {
            let scenarios: Vec<Scenario> = if a.files.is_empty() {
                closed_loop_scenarios(Path::new("sim/scenarios"))?
                    .into_iter()
                    .map(|(_, s)| s)
                    .filter(|s| a.stress || !planning_only(s))
                    .collect()
            } else {
                a.files
                    .iter()
                    .map(|f| crate::load_scenario(f))
                    .collect::<anyhow::Result<_>>()?
            };
            scenario_tasks(&scenarios, a.seeds)
        }
    };
    if a.ablation {
        return crate::ablation::run(&tasks, a.json, a.out.as_deref());
    }
    let controllers: Vec<ControllerKind> = match a.controller {
        Some(c) => vec![c],
        None => vec![ControllerKind::Pathset, ControllerKind::Baseline],
    };
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    let rows = rt.block_on(run_tasks_with(
        &tasks,
        &controllers,
        a.out.as_deref(),
        true,
        a.perception,
    ))?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&SuiteDoc { rows })?);
    } else {
        print!("{}", table(&rows, &controllers));
    }
    Ok(ExitCode::SUCCESS)
}

/// The rows as a text table: one line per scenario (or family), the controllers side by
/// side.
pub fn table(rows: &[SuiteRow], controllers: &[ControllerKind]) -> String {
    let mut out = format!("{:<18}", "scenario");
    for c in controllers {
        out += &format!(
            " | {:<8} {:>4} {:>7} {:>6} {:>9} {:>7} {:>5} {:<24}",
            c.as_str(),
            "runs",
            "success",
            "mean_s",
            "contact_s",
            "ee_cont",
            "stuck",
            "failures"
        );
    }
    out.push('\n');
    let mut names: Vec<&str> = Vec::new();
    for r in rows {
        if !names.contains(&r.scenario.as_str()) {
            names.push(&r.scenario);
        }
    }
    for name in names {
        out += &format!("{name:<18}");
        for &c in controllers {
            match rows
                .iter()
                .find(|r| r.scenario == name && r.controller == c)
            {
                Some(r) => {
                    let fails: Vec<String> =
                        r.failures.iter().map(|(k, n)| format!("{k}:{n}")).collect();
                    out += &format!(
                        " | {:<8} {:>4} {:>6.0}% {:>6.1} {:>9.2} {:>7} {:>5.1} {:<24}",
                        "",
                        r.runs,
                        100.0 * r.success_rate,
                        r.mean_duration_s,
                        r.do_obstacle_contact_s,
                        r.ee_obstacle_contacts,
                        r.stuck_events,
                        if fails.is_empty() {
                            "-".to_string()
                        } else {
                            fails.join(" ")
                        }
                    );
                }
                None => out += &format!(" | {:<8} {:>4}", "", 0),
            }
        }
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::{Failure, FailureKind, Recorder};

    /// A finished report of single-point with the counters the suite sums and averages.
    fn report(ok: bool, duration_s: f64, contact_s: f64, ee: u32, stuck: u32) -> RunReport {
        let s = Scenario::from_toml_str(include_str!("../../../sim/scenarios/single-point.toml"))
            .expect("single-point parses");
        let mut r = Recorder::new(&s, ControllerKind::Pathset, 1)
            .expect("a recorder")
            .finish(None, &[]);
        r.success = ok;
        r.failure = (!ok).then(|| Failure {
            kind: FailureKind::EePathStalled,
            at_s: 1.0,
            detail: String::new(),
        });
        r.duration_s = duration_s;
        r.do_obstacle_contact_s = contact_s;
        r.ee_obstacle_contacts = ee;
        r.stuck_events = stuck;
        r.min_do_obstacle_px = duration_s;
        r.max_strain = contact_s / 100.0;
        r
    }

    #[test]
    fn a_row_sums_contacts_averages_times_and_counts_failure_kinds() {
        let runs = [
            report(true, 10.0, 1.0, 0, 1),
            report(false, 60.0, 5.0, 2, 4),
            report(false, 20.0, 0.0, 1, 1),
            report(true, 30.0, 2.0, 0, 0),
        ];
        let r = row("single-point", None, ControllerKind::Pathset, &runs);
        assert_eq!(r.runs, 4);
        assert_eq!(r.success_rate, 0.5);
        assert_eq!(r.mean_duration_s, 30.0);
        assert_eq!(r.do_obstacle_contact_s, 2.0);
        assert_eq!(
            r.ee_obstacle_contacts, 3,
            "contacts are summed, not averaged"
        );
        assert_eq!(r.stuck_events, 1.5);
        assert_eq!(r.min_do_obstacle_px, 10.0);
        assert_eq!(r.max_strain, 0.05);
        assert_eq!(r.failures.get("ee_path_stalled"), Some(&2));
        assert_eq!(r.failures.len(), 1);
    }
}
