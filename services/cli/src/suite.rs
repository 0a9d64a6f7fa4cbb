//! `dom suite`: every closed-loop scenario of sim/scenarios × N seeds × controllers, in
//! lockstep, as a table (path-set and baseline side by side) or JSON rows.
//!
//! Each seed perturbs the object's initial pose (a translation of up to
//! [`POSE_JITTER_PX`] px and a rotation of up to [`POSE_JITTER_DEG`]°, kept only when the
//! rest shape stays clear of obstacles) and seeds the camera noise and the planner.

use crate::run::{run_embedded, RunConfig};
use clap::Args;
use dom_proto::scenario::{ClockKind, ControllerKind};
use dom_proto::{Point, Polygon, Rng, Scenario};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Largest translation of the initial pose per seed, px.
pub const POSE_JITTER_PX: f64 = 6.0;
/// Largest rotation of the initial pose per seed, degrees.
pub const POSE_JITTER_DEG: f64 = 2.0;
/// RNG stream of the pose jitter.
const POSE_STREAM: u64 = 7;

#[derive(Args, Debug)]
pub struct SuiteArgs {
    /// Scenario files (default: every closed-loop scenario in sim/scenarios).
    pub files: Vec<PathBuf>,
    /// Only this controller (default: both).
    #[arg(long)]
    pub controller: Option<ControllerKind>,
    /// Seeds per scenario.
    #[arg(long, default_value_t = 3)]
    pub seeds: u64,
    /// Print {"rows": [...]} as JSON.
    #[arg(long)]
    pub json: bool,
    /// Also write every run's report.json, report.svg and scenario.toml (the seed's
    /// perturbed scenario: `dom run` on it repeats the run) into
    /// DIR/<scenario>-<controller>-seed<N>/, to look into the seeds that failed.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// One line of the table.
#[derive(Clone, Debug, Serialize)]
pub struct SuiteRow {
    pub scenario: String,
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
}

#[derive(Serialize)]
struct SuiteDoc {
    rows: Vec<SuiteRow>,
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

/// Runs the suite and returns its rows; with `out`, every run's report.json, report.svg and
/// scenario.toml go into `out/<scenario>-<controller>-seed<N>/` as they come.
pub async fn suite(
    scenarios: &[Scenario],
    controllers: &[ControllerKind],
    seeds: u64,
    out: Option<&Path>,
) -> anyhow::Result<Vec<SuiteRow>> {
    let mut rows = Vec::new();
    for s in scenarios {
        for &c in controllers {
            let mut reports = Vec::new();
            for seed in 1..=seeds {
                let cfg = RunConfig::new(jittered(s, seed), c, ClockKind::Lockstep, seed);
                let report = run_embedded(&cfg).await?;
                if let Some(out) = out {
                    let dir = crate::ensure_dir(&out.join(format!(
                        "{}-{}-seed{seed}",
                        s.name,
                        c.as_str()
                    )))?;
                    crate::report::write_report(&dir, &report, &cfg.scenario)?;
                    // the seed's jittered scenario: `dom run DIR/scenario.toml` is this run
                    crate::write_file(&dir.join("scenario.toml"), &cfg.scenario.to_toml_string())?;
                }
                reports.push(report);
            }
            let n = reports.len().max(1) as f64;
            rows.push(SuiteRow {
                scenario: s.name.clone(),
                controller: c,
                runs: reports.len(),
                success_rate: reports.iter().filter(|r| r.success).count() as f64 / n,
                mean_duration_s: reports.iter().map(|r| r.duration_s).sum::<f64>() / n,
                do_obstacle_contact_s: reports.iter().map(|r| r.do_obstacle_contact_s).sum::<f64>()
                    / n,
                ee_obstacle_contacts: reports.iter().map(|r| r.ee_obstacle_contacts).sum(),
                stuck_events: reports.iter().map(|r| r.stuck_events as f64).sum::<f64>() / n,
                min_do_obstacle_px: reports
                    .iter()
                    .map(|r| r.min_do_obstacle_px)
                    .fold(f64::INFINITY, f64::min),
                max_strain: reports.iter().map(|r| r.max_strain).fold(0.0, f64::max),
            });
        }
    }
    Ok(rows)
}

pub fn run(a: &SuiteArgs) -> anyhow::Result<ExitCode> {
    let scenarios: Vec<Scenario> = if a.files.is_empty() {
        closed_loop_scenarios(Path::new("sim/scenarios"))?
            .into_iter()
            .map(|(_, s)| s)
            .collect()
    } else {
        a.files
            .iter()
            .map(|f| crate::load_scenario(f))
            .collect::<anyhow::Result<_>>()?
    };
    let controllers: Vec<ControllerKind> = match a.controller {
        Some(c) => vec![c],
        None => vec![ControllerKind::Pathset, ControllerKind::Baseline],
    };
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    let rows = rt.block_on(suite(&scenarios, &controllers, a.seeds, a.out.as_deref()))?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&SuiteDoc { rows })?);
    } else {
        println!(
            "{:<18} {:<9} {:>4} {:>8} {:>9} {:>10} {:>8} {:>7} {:>9}",
            "scenario",
            "ctrl",
            "runs",
            "success",
            "mean_s",
            "contact_s",
            "ee_cont",
            "stuck",
            "min_dOE"
        );
        for r in &rows {
            println!(
                "{:<18} {:<9} {:>4} {:>7.0}% {:>9.1} {:>10.2} {:>8} {:>7.1} {:>9.1}",
                r.scenario,
                r.controller.as_str(),
                r.runs,
                100.0 * r.success_rate,
                r.mean_duration_s,
                r.do_obstacle_contact_s,
                r.ee_obstacle_contacts,
                r.stuck_events,
                r.min_do_obstacle_px
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}
