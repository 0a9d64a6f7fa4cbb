//! Runs a scripted scenario and writes `frames.svg` and `truth.csv`.
//!
//! `cargo run -p dom-sim --release --example script -- SCENARIO.toml MOVES.toml OUT_DIR [SEED]`
use dom_proto::Scenario;
use dom_sim::{render, run_script, MovesFile};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 3 {
        eprintln!("usage: script SCENARIO.toml MOVES.toml OUT_DIR [SEED]");
        std::process::exit(2);
    }
    let seed = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(1);
    let run = (|| -> Result<_, Box<dyn std::error::Error>> {
        let s = Scenario::load(&args[0])?;
        let m = MovesFile::load(&args[1])?;
        let run = run_script(&s, &m, seed)?;
        render::write_run(&run, &args[2])?;
        Ok(run)
    })();
    match run {
        Ok(run) => {
            let last = run.frames.last().expect("a run has frames");
            println!(
                "{}: {} frames, {:.2} s, max strain {:.2} %, faults {}, rejected {}, wrote {}/frames.svg and truth.csv",
                run.scenario,
                run.frames.len(),
                last.t_s,
                run.frames.iter().map(|f| f.truth.max_strain).fold(0.0, f64::max) * 100.0,
                run.faults.len(),
                run.rejected,
                args[2]
            );
        }
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    }
}
