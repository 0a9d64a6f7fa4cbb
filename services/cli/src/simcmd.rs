//! `dom sim SCENARIO --script MOVES.toml --out DIR`: scripted arm moves, no controller;
//! writes frames.svg (a strip of frames) and truth.csv — how a person checks the physics.

use anyhow::Context;
use clap::Args;
use dom_sim::script::{run_script, MovesFile};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args, Debug)]
pub struct SimArgs {
    /// Scenario file (TOML) with an [object].
    pub scenario: PathBuf,
    /// Scripted arm waypoints (TOML).
    #[arg(long)]
    pub script: PathBuf,
    /// Output directory for frames.svg and truth.csv.
    #[arg(long, default_value = "out/sim")]
    pub out: PathBuf,
    /// Seed of the camera noise and the plant.
    #[arg(long)]
    pub seed: Option<u64>,
}

pub fn run(a: &SimArgs) -> anyhow::Result<ExitCode> {
    let s = crate::load_scenario(&a.scenario)?;
    let moves =
        MovesFile::load(&a.script).with_context(|| format!("reading {}", a.script.display()))?;
    let seed = a.seed.unwrap_or(s.run.seed);
    let run = run_script(&s, &moves, seed).context("running the script")?;
    crate::ensure_dir(&a.out)?;
    crate::write_file(
        &a.out.join("frames.svg"),
        &dom_sim::render::frames_svg(&run),
    )?;
    crate::write_file(&a.out.join("truth.csv"), &dom_sim::render::truth_csv(&run))?;
    println!("{}: scripted run written to {}", s.name, a.out.display());
    Ok(ExitCode::SUCCESS)
}
