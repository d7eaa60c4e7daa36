//! The `ptbench` command (see `ptbench --help`).

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = harness::cli::Cli::parse();
    match harness::cli::run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("ptbench: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
