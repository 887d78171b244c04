//! `pendulum-observe`: the recorder and the live monitor (see the `observer` crate).

use std::process::ExitCode;

use clap::{CommandFactory, FromArgMatches};
use observer::{Cli, PROGRAM};

fn main() -> ExitCode {
    // iceoryx2's log messages as one line each
    runtime::iox2log::install(PROGRAM);
    // every f64 flag finite, hyphen values accepted (runtime::cli::harden)
    let matches = runtime::cli::harden(Cli::command()).get_matches();
    let cli = Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    runtime::cli::exit_status(PROGRAM, cli.command.run())
}
