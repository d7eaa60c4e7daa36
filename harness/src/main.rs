//! The `ptbench` command (see `ptbench --help`).

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    // A closed stdout or stderr (`ptbench render … | head -1`) drops what is printed and the
    // work goes on to write its files (harness::out), where `println!` panicked.
    harness::out::set_direct();
    let cli = harness::cli::Cli::parse();
    match harness::cli::run(cli) {
        Ok(code) => code,
        Err(e) => {
            harness::errln!("ptbench: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
