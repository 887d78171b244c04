//! `controller-proc`: the controller process of pendulum-rt, plus the offline tools `design`
//! and `simulate`. See `--help`.

mod args;
mod design_cmd;
mod simulate_cmd;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// The controller of pendulum-rt: designs the paper's GPC and predictive-PID laws, simulates
/// them offline, and runs them against `plant-proc` over iceoryx2 shared memory.
#[derive(Debug, Parser)]
#[command(version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Print the whole design (plant, augmented model, F, Φ, gains, observer, PID gains).
    Design(design_cmd::DesignCmd),
    /// Run the closed loop offline (spec S7) and print the trace and tracking metrics.
    Simulate(simulate_cmd::SimulateCmd),
}

/// An error in what the user asked for (exit status 2), as opposed to a failure (status 1).
#[derive(Debug)]
pub struct UsageError(pub String);

impl std::fmt::Display for UsageError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for UsageError {}

impl From<common::DesignError> for UsageError {
    fn from(e: common::DesignError) -> Self {
        UsageError(e.to_string())
    }
}

/// Folds clap's multi-line message into one line (the usage hint is dropped).
pub fn one_line(msg: &str) -> String {
    msg.lines()
        .map(str::trim)
        .filter(|l| {
            !l.is_empty() && !l.starts_with("For more information") && !l.starts_with("Usage:")
        })
        .collect::<Vec<_>>()
        .join("; ")
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) if !e.use_stderr() => e.exit(), // --help, --version
        Err(e) => {
            eprintln!("controller-proc: {}", one_line(&e.render().to_string()));
            return ExitCode::from(2);
        }
    };
    let result = match cli.command {
        Command::Design(c) => c.run(),
        Command::Simulate(c) => c.run(),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let usage = e.downcast_ref::<UsageError>().is_some();
            eprintln!("controller-proc: error: {e:#}");
            ExitCode::from(if usage { 2 } else { 1 })
        }
    }
}
