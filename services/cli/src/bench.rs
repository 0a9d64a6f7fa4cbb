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
    /// Loop latency observation → arm command (loop_embedded: every service on one
    /// in-process session, lockstep, the dual-arm narrow-passage task).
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
        Suite::Loop => loop_figures(),
    }
}

/// Scenario of the loop benchmark.
pub const LOOP_SCENARIO: &str = "sim/scenarios/narrow-passage.toml";

fn loop_figures() -> Vec<BenchFigure> {
    let run = || -> anyhow::Result<BenchFigure> {
        let s = dom_proto::Scenario::load(LOOP_SCENARIO)?;
        let cfg = crate::run::RunConfig {
            seed: s.run.seed,
            scenario: s,
            controller: dom_proto::scenario::ControllerKind::Pathset,
            clock: dom_proto::scenario::ClockKind::Lockstep,
            progress: false,
            probe_latency: true,
        };
        let rt = tokio::runtime::Builder::new_multi_thread()
            .enable_all()
            .build()?;
        let r = rt.block_on(crate::run::run_embedded(&cfg))?;
        let mut lat = r.loop_latency_ms.clone();
        lat.sort_by(f64::total_cmp);
        let mut f = BenchFigure::from_samples("loop_embedded", &lat);
        f.p50_ms = Some(dom_proto::bench::percentile(&lat, 0.5));
        f.p99_ms = Some(dom_proto::bench::percentile(&lat, 0.99));
        Ok(f)
    };
    match run() {
        Ok(f) => vec![f],
        Err(e) => {
            eprintln!("dom bench loop: {e:#}");
            Vec::new()
        }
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
