//! The command line of `controller-proc`: its subcommands and their flags (the launcher and
//! the completions read them from here), and [`run`], which carries one out.

pub mod clean_cmd;
pub mod run_cmd;

use clap::{Parser, Subcommand};

/// The controller of pendulum-rt: runs the paper's GPC and predictive-PID laws against
/// `plant-proc` over iceoryx2 shared memory. Its offline commands (design, simulate, report,
/// replay, completions) run `pendulum`, the launcher beside it, which carries their code.
#[derive(Debug, Parser)]
#[command(version, about, long_about = None, after_help = "Examples:\n  controller-proc run --law gpc --domain d1 --out runs/x   (beside plant-proc --domain d1 --out runs/x)")]
pub struct Cli {
    #[command(subcommand)]
    /// The subcommand.
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Print the whole design (plant, augmented model, F, Φ, gains, observer, PID gains).
    /// Runs `pendulum design` (the launcher, beside this binary) with the same flags: see
    /// `pendulum design --help`.
    #[command(disable_help_flag = true)]
    Design {
        /// The flags of `pendulum design`.
        #[arg(num_args = 0.., trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<std::ffi::OsString>,
    },
    /// Run the closed loop offline (docs/CONTROL.md S7) and print the trace and tracking
    /// metrics. Runs `pendulum simulate` with the same flags: see `pendulum simulate --help`.
    #[command(disable_help_flag = true)]
    Simulate {
        /// The flags of `pendulum simulate`.
        #[arg(num_args = 0.., trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<std::ffi::OsString>,
    },
    /// Run the controller against a running plant-proc over iceoryx2 (the real-time loop).
    #[command(
        args_override_self = true,
        after_help = "Examples:\n  controller-proc run --law gpc --domain d1 --out runs/x   (with plant-proc --domain d1 --out runs/x)\n  controller-proc run --law cgpc --u-min -20 --u-max 20 --check --out runs/x\n  controller-proc run --config runs/x/config.toml --out runs/again"
    )]
    Run(Box<run_cmd::RunCmd>),
    /// Merge plant.json and controller.json of a run into report.json and report.txt. Runs
    /// `pendulum report` with the same flags: see `pendulum report --help`.
    #[command(disable_help_flag = true)]
    Report {
        /// The flags of `pendulum report`.
        #[arg(num_args = 0.., trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<std::ffi::OsString>,
    },
    /// Feed a run's recorded measurements into a law open-loop: recorded and replayed torque
    /// and the step cost per cycle. Runs `pendulum replay` (the launcher, beside this binary)
    /// with the same flags: see `pendulum replay --help`. The MCAP reader lives there, not in
    /// this real-time binary.
    #[command(disable_help_flag = true)]
    Replay {
        /// The flags of `pendulum replay`.
        #[arg(num_args = 0.., trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<std::ffi::OsString>,
    },
    /// Remove the files a domain's runs left behind (refused while a process of it is alive);
    /// --dead: every domain whose processes are all dead.
    Clean(clean_cmd::CleanCmd),
    /// Print the shell completion script of controller-proc (e.g. `controller-proc completions
    /// bash > ~/.local/share/bash-completion/completions/controller-proc`). Runs `pendulum
    /// completions SHELL --bin controller-proc` (the launcher, beside this binary).
    Completions {
        /// The shell.
        #[arg(value_parser = ["bash", "zsh", "fish", "elvish", "powershell"])]
        shell: String,
    },
}

/// Replaces this process by `pendulum SUB ARGS` (the launcher, in this binary's directory):
/// the offline tools live there, so that the real-time binary carries neither their crates
/// (the MCAP reader, clap_complete) nor their code. Returns only on failure.
fn exec_launcher(sub: &[std::ffi::OsString], args: &[std::ffi::OsString]) -> anyhow::Result<()> {
    use std::os::unix::process::CommandExt as _;
    let dir = std::env::current_exe()?
        .parent()
        .map(std::path::Path::to_path_buf)
        .unwrap_or_default();
    let launcher = dir.join("pendulum");
    let err = std::process::Command::new(&launcher)
        .arg0("controller-proc")
        .args(sub)
        .args(args)
        .exec();
    anyhow::bail!(
        "running {} failed ({err}): this subcommand is the launcher's (build it: cargo build \
         --release -p launcher)",
        launcher.display()
    )
}

/// Carries out the subcommand of `cli`.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Design { args } => exec_launcher(&["design".into()], &args),
        Command::Simulate { args } => exec_launcher(&["simulate".into()], &args),
        Command::Run(c) => (*c).run(),
        Command::Report { args } => exec_launcher(&["report".into()], &args),
        Command::Replay { args } => exec_launcher(&["replay".into()], &args),
        Command::Clean(c) => c.run(),
        Command::Completions { shell } => exec_launcher(
            &[
                "completions".into(),
                shell.into(),
                "--bin".into(),
                "controller-proc".into(),
            ],
            &[],
        ),
    }
}
