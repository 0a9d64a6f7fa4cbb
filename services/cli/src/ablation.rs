//! `dom suite --ablation --generated N`: every departure from the paper
//! ([`Departure::ALL`], docs/choices.md) switched off in turn on the generated tasks, against
//! all of them on, path-set controller, lockstep. Each row is one variant over every task:
//! success rate, mean time and mean contact time, and the change from all on, and the
//! end-effector contacts (summed).

use crate::suite::{run_tasks, SuiteRow, SuiteTask};
use dom_proto::scenario::{ControllerKind, Departure};
use serde::Serialize;
use std::path::Path;
use std::process::ExitCode;

/// The row name of the variant with everything on.
pub const ALL_ON: &str = "all on";

/// The tasks of one variant: `tasks` with `off` switched off (none: all on), counted in one
/// row named after the variant.
pub fn variant(tasks: &[SuiteTask], off: Option<Departure>) -> Vec<SuiteTask> {
    let name = off.map_or(ALL_ON.to_string(), |d| format!("no {d}"));
    tasks
        .iter()
        .map(|t| {
            let mut t = t.clone();
            if let Some(d) = off {
                t.scenario.switch_off(d);
                // the whole scenario, switch included: `dom run` on it repeats the run
                t.file = t.scenario.to_toml_string();
            }
            t.row = name.clone();
            t.family = None;
            t.dir = format!("{}-{}", name.replace(' ', "_"), t.dir);
            t
        })
        .collect()
}

/// One line of the ablation table.
#[derive(Clone, Debug, Serialize)]
pub struct AblationRow {
    /// The departure switched off (`None`: all on).
    pub off: Option<Departure>,
    #[serde(flatten)]
    pub row: SuiteRow,
    /// Success rate off minus all on (0 for the all-on row).
    pub success_change: f64,
    /// Mean time off minus all on, s.
    pub duration_change_s: f64,
    /// Mean contact time off minus all on, s.
    pub contact_change_s: f64,
}

/// Runs every variant and returns the table's rows, all on first.
pub async fn ablation(tasks: &[SuiteTask], out: Option<&Path>) -> anyhow::Result<Vec<AblationRow>> {
    let variants: Vec<Option<Departure>> = std::iter::once(None)
        .chain(Departure::ALL.into_iter().map(Some))
        .collect();
    let all: Vec<SuiteTask> = variants.iter().flat_map(|&v| variant(tasks, v)).collect();
    let rows = run_tasks(&all, &[ControllerKind::Pathset], out, true).await?;
    let base = rows
        .first()
        .cloned()
        .ok_or_else(|| anyhow::anyhow!("no generated task to run"))?;
    Ok(variants
        .into_iter()
        .zip(rows)
        .map(|(off, row)| AblationRow {
            off,
            success_change: row.success_rate - base.success_rate,
            duration_change_s: row.mean_duration_s - base.mean_duration_s,
            contact_change_s: row.do_obstacle_contact_s - base.do_obstacle_contact_s,
            row,
        })
        .collect())
}

/// The rows as a text table.
pub fn table(rows: &[AblationRow]) -> String {
    let mut out = format!(
        "{:<28} {:>5} {:>8} {:>8} {:>7} {:>7} {:>9} {:>8} {:>7}  failures\n",
        "variant", "runs", "success", "Δ", "mean_s", "Δ", "contact_s", "Δ", "ee_cont"
    );
    for r in rows {
        let fails: Vec<String> = r
            .row
            .failures
            .iter()
            .map(|(k, n)| format!("{k}:{n}"))
            .collect();
        out += &format!(
            "{:<28} {:>5} {:>7.1}% {:>+7.1}% {:>7.1} {:>+7.1} {:>9.2} {:>+8.2} {:>7}  {}\n",
            r.row.scenario,
            r.row.runs,
            100.0 * r.row.success_rate,
            100.0 * r.success_change,
            r.row.mean_duration_s,
            r.duration_change_s,
            r.row.do_obstacle_contact_s,
            r.contact_change_s,
            r.row.ee_obstacle_contacts,
            if fails.is_empty() {
                "-".to_string()
            } else {
                fails.join(" ")
            }
        );
    }
    out
}

#[derive(Serialize)]
struct AblationDoc {
    rows: Vec<AblationRow>,
}

/// `dom suite --ablation`: runs the variants of `tasks` and prints the table (or JSON).
pub fn run(tasks: &[SuiteTask], json: bool, out: Option<&Path>) -> anyhow::Result<ExitCode> {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    let rows = rt.block_on(ablation(tasks, out))?;
    if json {
        println!("{}", serde_json::to_string_pretty(&AblationDoc { rows })?);
    } else {
        print!("{}", table(&rows));
    }
    Ok(ExitCode::SUCCESS)
}
