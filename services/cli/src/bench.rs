//! `dom bench plan|sim`: benchmark figures, as a table or as
//! `{"benchmarks": [{"name", "median_ms", "min_ms", "runs", …}]}` with `--json`.
//!
//! Benchmarks run in this process on one thread (the figures are "one core of this machine");
//! build with `--release` before reading them.

use clap::{Args, ValueEnum};
use dom_proto::bench::{BenchFigure, BenchReport};
use std::process::ExitCode;

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Suite {
    /// Pivot planning (rrt_composite_10k, rrt_length_10k) and path sets (pathset_k2…k128).
    Plan,
    /// The plant (sim_sheet_20x10: real-time factor of a 20×10 sheet, 10 obstacles, 1 kHz).
    Sim,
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
        Suite::Sim => Vec::new(),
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
        println!(
            "{:<24} {:>12} {:>12} {:>6} {:>10}",
            "name", "median_ms", "min_ms", "runs", "rt_factor"
        );
        for b in &benchmarks {
            println!(
                "{:<24} {:>12.3} {:>12.3} {:>6} {:>10}",
                b.name,
                b.median_ms,
                b.min_ms,
                b.runs,
                b.realtime_factor.map_or("-".into(), |r| format!("{r:.1}"))
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}
