//! The command line of `controller-proc`: its subcommands and their flags (the launcher and
//! the completions read them from here), and [`run`], which carries one out.

pub mod clean_cmd;
pub mod design_cmd;
pub mod replay_cmd;
pub mod report_cmd;
pub mod run_cmd;
pub mod simulate_cmd;

use clap::{CommandFactory, Parser, Subcommand};

/// The controller of pendulum-rt: designs the paper's GPC and predictive-PID laws, simulates
/// them offline, and runs them against `plant-proc` over iceoryx2 shared memory.
#[derive(Debug, Parser)]
#[command(version, about, long_about = None, after_help = "Examples:\n  controller-proc design --model paper\n  controller-proc simulate --law ppid --scenario ramp --csv -\n  controller-proc run --law gpc --domain d1 --out runs/x   (beside plant-proc --domain d1 --out runs/x)")]
pub struct Cli {
    #[command(subcommand)]
    /// The subcommand.
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Print the whole design (plant, augmented model, F, Φ, gains, observer, PID gains).
    Design(design_cmd::DesignCmd),
    /// Run the closed loop offline (docs/CONTROL.md S7) and print the trace and tracking metrics.
    Simulate(simulate_cmd::SimulateCmd),
    /// Run the controller against a running plant-proc over iceoryx2 (the real-time loop).
    #[command(
        args_override_self = true,
        after_help = "Examples:\n  controller-proc run --law gpc --domain d1 --out runs/x   (with plant-proc --domain d1 --out runs/x)\n  controller-proc run --law cgpc --u-min -20 --u-max 20 --check --out runs/x\n  controller-proc run --config runs/x/config.toml --out runs/again"
    )]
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

/// Carries out the subcommand of `cli`.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Design(c) => c.run(),
        Command::Simulate(c) => c.run(),
        Command::Run(c) => c.run(),
        Command::Report(c) => c.run(),
        Command::Replay(c) => c.run(),
        Command::Clean(c) => c.run(),
        Command::Completions { shell } => {
            let mut buf = Vec::new();
            let mut cmd = runtime::cli::harden(Cli::command());
            clap_complete::generate(shell, &mut cmd, "controller-proc", &mut buf);
            let text = String::from_utf8_lossy(&buf);
            let text = match shell {
                clap_complete::Shell::Bash => {
                    runtime::cli::mend_bash_completion(&text, "controller-proc")
                }
                _ => text.into_owned(),
            };
            use std::io::Write as _;
            std::io::stdout().write_all(text.as_bytes())?;
            Ok(())
        }
    }
}
