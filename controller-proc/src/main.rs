//! `controller-proc`: the controller process of pendulum-rt, plus the offline tools `design`
//! and `simulate`. See `--help`. Comparing runs is `pendulum-analyze compare` (the `analysis`
//! crate), kept out of this binary.

mod clean_cmd;
mod design_cmd;
mod replay_cmd;
mod report_cmd;
mod run_cmd;
mod simulate_cmd;

use std::process::ExitCode;

use clap::{CommandFactory, Parser, Subcommand};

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
    /// Run the closed loop offline (docs/CONTROL.md S7) and print the trace and tracking metrics.
    Simulate(simulate_cmd::SimulateCmd),
    /// Run the controller against a running plant-proc over iceoryx2 (the real-time loop).
    #[command(args_override_self = true)]
    Run(run_cmd::RunCmd),
    /// Merge plant.json and controller.json of a run into report.json and report.txt.
    Report(report_cmd::ReportCmd),
    /// Feed a run's recorded measurements into a law open-loop: recorded and replayed torque
    /// and the step cost per cycle.
    Replay(replay_cmd::ReplayCmd),
    /// Remove the files a domain's runs left behind (refused while a process of it is alive);
    /// --dead: every domain whose processes are all dead.
    Clean(clean_cmd::CleanCmd),
    /// Print the shell completion script of controller-proc (e.g. `controller-proc completions
    /// bash > ~/.local/share/bash-completion/completions/controller-proc`).
    Completions {
        /// The shell: bash, zsh, fish, elvish or powershell.
        shell: clap_complete::Shell,
    },
}

#[global_allocator]
static ALLOC: runtime::rtalloc::RtAlloc = runtime::rtalloc::RtAlloc;

fn main() -> ExitCode {
    // iceoryx2's log messages as one line each, counted on the loop thread
    runtime::iox2log::install("controller-proc");
    let cli: Cli = runtime::cli::parse_or_exit("controller-proc");
    let result = match cli.command {
        Command::Design(c) => c.run(),
        Command::Simulate(c) => c.run(),
        Command::Run(c) => c.run(),
        Command::Report(c) => c.run(),
        Command::Replay(c) => c.run(),
        Command::Clean(c) => c.run(),
        Command::Completions { shell } => {
            clap_complete::generate(
                shell,
                &mut Cli::command(),
                "controller-proc",
                &mut std::io::stdout(),
            );
            Ok(())
        }
    };
    runtime::cli::exit_status("controller-proc", result)
}
