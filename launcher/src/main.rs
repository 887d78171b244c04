//! `pendulum`: the launcher of pendulum-rt. See `pendulum run --help` and the [`launcher`]
//! crate.
//!
//! Exit status of `run`: the plant's (0: the run ended under control, 3: with the controller
//! lost), else the controller's; 128 + N when signal N stopped it (130: Ctrl-C); 2 for a bad
//! flag, key or value (one line, before anything starts); 1 for any other failure.

use std::ffi::OsString;
use std::process::ExitCode;

use clap::{Args, Command, FromArgMatches};
use launcher::flags::{Routes, run_command};
use launcher::offline::{design::DesignCmd, report::ReportCmd, simulate::SimulateCmd};
use launcher::replay::ReplayCmd;
use launcher::tools::{CompareArgs, PairsArgs, SoakArgs};

/// What `pendulum replay` does, in `--help`.
const REPLAY_ABOUT: &str = "Feed a run's recorded measurements (run.mcap) into a law open-loop: recorded and replayed torque and the step cost per cycle";

/// The controller's offline commands (`design`, `simulate`, `report`), with the float and
/// boolean rules of every program's flags (`runtime::cli::harden`).
fn offline_commands() -> [Command; 3] {
    [
        runtime::cli::harden(DesignCmd::augment_args(Command::new("design")).about(
            "Print the whole design (plant, augmented model, F, Φ, gains, observer, PID gains)",
        )),
        runtime::cli::harden(SimulateCmd::augment_args(Command::new("simulate")).about(
            "Run the closed loop offline (docs/CONTROL.md S7) and print the trace and tracking metrics",
        )),
        runtime::cli::harden(ReportCmd::augment_args(Command::new("report")).about(
            "Merge plant.json and controller.json of a run into report.json and report.txt",
        )),
    ]
}

/// `pendulum`'s own command, for its completion script.
fn cmd_for_completion(routes: &Routes) -> Command {
    Command::new("pendulum")
        .subcommand(run_command(routes))
        .subcommand(CompareArgs::augment_args(Command::new("compare")))
        .subcommand(SoakArgs::augment_args(Command::new("soak")))
        .subcommand(PairsArgs::augment_args(Command::new("pairs")))
        .subcommand(ReplayCmd::augment_args(Command::new("replay")).about(REPLAY_ABOUT))
        .subcommands(offline_commands())
        .subcommand(Command::new("completions"))
        .subcommand(Command::new("route"))
}

fn main() -> ExitCode {
    let argv: Vec<OsString> = std::env::args_os().collect();
    // `controller-proc design|simulate|report|replay` replaces itself by this binary with
    // argv[0] = controller-proc: the messages (and clap's usage lines) then name the program
    // the user ran
    let program = match argv
        .first()
        .and_then(|a| std::path::Path::new(a).file_name())
    {
        Some(n) if n == "controller-proc" => "controller-proc",
        _ => "pendulum",
    };
    let routes = match Routes::new() {
        Ok(r) => r,
        Err(e) => {
            eprintln!("pendulum: error: {e}");
            return ExitCode::from(1);
        }
    };
    let cmd = Command::new("pendulum")
        .version(env!("CARGO_PKG_VERSION"))
        .about("The launcher of pendulum-rt: runs the plant and the controller as one run")
        .subcommand_required(true)
        .arg_required_else_help(true)
        .after_help("Examples:\n  pendulum run\n  pendulum run --law gpc --period-ms 20\n  pendulum run --help\n  pendulum design --model paper\n  pendulum simulate --law ppid --scenario ramp --csv -\n  pendulum report --out runs/last")
        .subcommand(run_command(&routes))
        .subcommand(CompareArgs::augment_args(Command::new("compare")))
        .subcommand(SoakArgs::augment_args(Command::new("soak")))
        .subcommand(PairsArgs::augment_args(Command::new("pairs")))
        .subcommand(ReplayCmd::augment_args(Command::new("replay")).about(REPLAY_ABOUT))
        .subcommands(offline_commands())
        .subcommand(
            Command::new("completions")
                .about("Print the shell completion script of one of pendulum-rt's programs")
                .after_help(
                    "Examples:\n  pendulum completions bash > ~/.local/share/bash-completion/completions/pendulum\n  \
                     pendulum completions bash --bin controller-proc > ~/.local/share/bash-completion/completions/controller-proc\n  \
                     pendulum completions zsh --bin plant-proc > ~/.zfunc/_plant-proc",
                )
                .arg(
                    clap::Arg::new("shell")
                        .required(true)
                        .value_parser(clap::value_parser!(clap_complete::Shell))
                        .help("bash, zsh, fish, elvish or powershell"),
                )
                .arg(
                    clap::Arg::new("bin")
                        .long("bin")
                        .default_value("pendulum")
                        .value_parser(launcher::completions::PROGRAMS)
                        .help("The program"),
                ),
        )
        .subcommand(
            Command::new("route")
                .about(
                    "Print the flags of ARGS that one process takes, NUL-separated (for scripts \
                     that start the processes themselves, as scripts/run_two_hosts.sh does)",
                )
                .arg(
                    clap::Arg::new("to")
                        .long("to")
                        .required(true)
                        .value_parser(["plant", "controller"])
                        .help("The process"),
                )
                .arg(
                    clap::Arg::new("args")
                        .num_args(0..)
                        .last(true)
                        .allow_hyphen_values(true)
                        .value_parser(clap::value_parser!(OsString))
                        .help("Flags of pendulum run, after --"),
                ),
        );
    let m = match cmd.try_get_matches_from(&argv) {
        Ok(m) => m,
        Err(e) if !e.use_stderr() => e.exit(),
        Err(e) => {
            eprintln!(
                "{program}: {}",
                runtime::cli::one_line(&e.render().to_string())
            );
            return ExitCode::from(2);
        }
    };
    if let Some(("completions", cm)) = m.subcommand() {
        let shell = *cm
            .get_one::<clap_complete::Shell>("shell")
            .expect("required");
        let given = cm.get_one::<String>("bin").expect("defaulted");
        let bin = launcher::completions::PROGRAMS
            .into_iter()
            .find(|p| p == given)
            .unwrap_or("pendulum");
        let cmd = launcher::completions::command_of(bin, cmd_for_completion(&routes));
        use std::io::Write;
        let _ = write!(
            std::io::stdout(),
            "{}",
            launcher::completions::script(shell, cmd, bin)
        );
        return ExitCode::SUCCESS;
    }
    if let Some(("route", rm)) = m.subcommand() {
        let to = rm.get_one::<String>("to").map(String::as_str);
        let args: Vec<OsString> = rm
            .get_many::<OsString>("args")
            .map(|v| v.cloned().collect())
            .unwrap_or_default();
        return match launcher::flags::route(&routes, to == Some("plant"), &args) {
            Ok(words) => {
                use std::io::Write;
                let mut out = std::io::stdout().lock();
                for w in words {
                    let _ = out.write_all(w.as_encoded_bytes());
                    let _ = out.write_all(b"\0");
                }
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("pendulum: error: {e}");
                ExitCode::from(2)
            }
        };
    }
    let tool = match m.subcommand() {
        Some(("compare", sm)) => {
            Some(CompareArgs::from_arg_matches(sm).map(launcher::tools::compare))
        }
        Some(("soak", sm)) => Some(SoakArgs::from_arg_matches(sm).map(launcher::tools::soak)),
        Some(("pairs", sm)) => Some(PairsArgs::from_arg_matches(sm).map(launcher::tools::pairs)),
        Some(("replay", sm)) => Some(ReplayCmd::from_arg_matches(sm).map(|c| c.run().map(|()| 0))),
        Some(("design", sm)) => Some(DesignCmd::from_arg_matches(sm).map(|c| c.run().map(|()| 0))),
        Some(("simulate", sm)) => {
            Some(SimulateCmd::from_arg_matches(sm).map(|c| c.run().map(|()| 0)))
        }
        Some(("report", sm)) => Some(ReportCmd::from_arg_matches(sm).map(|c| c.run().map(|()| 0))),
        _ => None,
    };
    if let Some(t) = tool {
        return match t {
            Ok(Ok(code)) => ExitCode::from(code),
            Ok(Err(e)) => runtime::cli::exit_status(program, Err(e)),
            Err(e) => {
                eprintln!(
                    "{program}: {}",
                    runtime::cli::one_line(&e.render().to_string())
                );
                ExitCode::from(2)
            }
        };
    }
    let Some(("run", rm)) = m.subcommand() else {
        return ExitCode::from(2);
    };
    let result = launcher::launch::plan(&routes, rm).and_then(|p| launcher::launch::run(p, &argv));
    match result {
        Ok(code) => ExitCode::from(code),
        Err(e) => runtime::cli::exit_status("pendulum", Err(e)),
    }
}
