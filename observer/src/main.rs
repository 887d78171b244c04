//! `pendulum-observe`: the recorder and the live monitor (see the `observer` crate).

use std::process::ExitCode;

use clap::Parser;
use observer::{Cli, PROGRAM};

fn main() -> ExitCode {
    let cli = Cli::parse();
    runtime::cli::exit_status(PROGRAM, cli.command.run())
}
