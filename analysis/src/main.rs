//! `pendulum-analyze`: the offline analysis of pendulum-rt's runs (see the `analysis` crate).

use std::process::ExitCode;

use analysis::PROGRAM;
use analysis::cli::Cli;

fn main() -> ExitCode {
    let cli: Cli = flags::cli::parse_or_exit(PROGRAM);
    flags::cli::exit_status(PROGRAM, cli.command.run())
}
