//! The `dom` binary: parses the command line and hands it to [`dom_cli::run`].

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = dom_cli::Cli::parse();
    match dom_cli::run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("dom: {e:#}");
            ExitCode::from(2)
        }
    }
}
