//! The commands of `dom`. `main` only parses and calls [`run`]; each command is a module
//! whose entry point is a plain function, so tests call them without a process.

pub mod ablation;
pub mod bench;
pub mod camera;
pub mod feasible;
pub mod gen;
pub mod health;
pub mod monitor;
pub mod plan;
pub mod registry;
pub mod replay;
pub mod report;
pub mod router;
pub mod run;
pub mod serve;
pub mod simcmd;
pub mod suite;
pub mod watch;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

/// dom — deformable object manipulation among obstacles by path-set planning and tracking.
#[derive(Parser, Debug)]
#[command(name = "dom", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Plan a scenario: target determination → pivot path → path set. Writes plan.json and
    /// plan.svg into --out.
    Plan(plan::PlanArgs),
    /// Drive the simulated plant along scripted arm moves, with no controller, and write
    /// frames.svg and truth.csv.
    Sim(simcmd::SimArgs),
    /// Benchmarks: `dom bench plan`, `dom bench sim`.
    Bench(bench::BenchArgs),
    /// Generate scenario files (random polygon scenes, closed-loop tasks of a family).
    Gen(gen::GenArgs),
    /// Run a scenario closed-loop: the plant and every service in this process on one
    /// in-process Zenoh session; writes report.json, report.svg and recording.mcap.
    Run(run::RunArgs),
    /// Run one service on a Zenoh network (the distributed deployment).
    Serve(serve::ServeArgs),
    /// Every closed-loop scenario × seeds, path-set and baseline side by side.
    Suite(suite::SuiteArgs),
    /// Publish a recording (MCAP) back onto Zenoh, optionally with a dashboard watching it.
    Replay(replay::ReplayArgs),
    /// A terminal view of a rig: the live services and one line per control update.
    Watch(watch::WatchArgs),
    /// Probes of a deployed stack: liveliness (container health checks), raw put / listen.
    Health(health::HealthArgs),
    /// The report of a distributed run, measured from the plant's truth over the network.
    Monitor(monitor::MonitorArgs),
}

/// Runs one command; the exit code is 0 on success, 1 when the command ran but its result is
/// a failure (e.g. an infeasible plan), and errors are reported by `main` with code 2.
pub fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::Plan(a) => plan::run(&a),
        Command::Sim(a) => simcmd::run(&a),
        Command::Bench(a) => bench::run(&a),
        Command::Gen(a) => gen::run(&a),
        Command::Run(a) => run::run(&a),
        Command::Serve(a) => serve::run(&a),
        Command::Suite(a) => suite::run(&a),
        Command::Replay(a) => replay::run(&a),
        Command::Watch(a) => watch::run(&a),
        Command::Health(a) => health::run(&a),
        Command::Monitor(a) => monitor::run(&a),
    }
}

/// Creates `dir` (and parents) and returns it.
pub fn ensure_dir(dir: &std::path::Path) -> anyhow::Result<PathBuf> {
    std::fs::create_dir_all(dir)
        .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", dir.display()))?;
    Ok(dir.to_path_buf())
}

/// Writes `text` to `path`, naming the path on failure.
pub fn write_file(path: &std::path::Path, text: &str) -> anyhow::Result<()> {
    std::fs::write(path, text).map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))
}

/// Logs to stderr, filtered by `RUST_LOG` (default: warnings, and info from dom).
pub fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .try_init();
}

/// The directory of the bundled scenarios, relative to the repository root.
pub const SCENARIO_DIR: &str = "sim/scenarios";

/// Loads the scenario file at `path`. When there is no such file but a bundled scenario of
/// that name exists (`dom run single-point` for `sim/scenarios/single-point.toml`), the
/// error says so; the file is never guessed silently.
pub fn load_scenario(path: &std::path::Path) -> anyhow::Result<dom_proto::Scenario> {
    load_scenario_in(path, std::path::Path::new(SCENARIO_DIR))
}

/// [`load_scenario`] with the bundled scenarios looked up in `dir`.
fn load_scenario_in(
    path: &std::path::Path,
    dir: &std::path::Path,
) -> anyhow::Result<dom_proto::Scenario> {
    match dom_proto::Scenario::load(path) {
        Ok(s) => Ok(s),
        Err(e @ dom_proto::scenario::ScenarioError::Io { .. }) => {
            let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned());
            let bundled = stem
                .map(|s| dir.join(format!("{s}.toml")))
                .filter(|b| b.as_path() != path && b.is_file());
            match bundled {
                Some(b) => Err(anyhow::Error::new(e).context(format!(
                    "no scenario file {}; did you mean {}?",
                    path.display(),
                    b.display()
                ))),
                None => Err(e.into()),
            }
        }
        Err(e) => Err(e.into()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn a_missing_scenario_file_names_the_bundled_one_of_that_name() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../sim/scenarios");
        let e = load_scenario_in(Path::new("single-point"), &dir).unwrap_err();
        let text = format!("{e:#}");
        assert!(text.contains("did you mean"), "{text}");
        assert!(text.contains("single-point.toml"), "{text}");
        assert!(text.contains("No such file"), "the cause is kept: {text}");
        // no bundled scenario of that name: the plain error, once
        let e = load_scenario_in(Path::new("no-such-scenario"), &dir).unwrap_err();
        let text = format!("{e:#}");
        assert!(!text.contains("did you mean"), "{text}");
        assert_eq!(text.matches("No such file").count(), 1, "{text}");
        // the bundled file itself loads
        assert!(load_scenario_in(&dir.join("single-point.toml"), &dir).is_ok());
    }
}
