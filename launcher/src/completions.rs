//! `pendulum completions SHELL --bin NAME`: the completion script of each of pendulum-rt's
//! programs, from its own clap command, with the bash defect of hyphenated names mended
//! ([`runtime::cli::mend_bash_completion`]).

use clap::{Command, CommandFactory};

/// The programs that have a completion script here.
pub const PROGRAMS: [&str; 5] = [
    "pendulum",
    "plant-proc",
    "controller-proc",
    "pendulum-observe",
    "pendulum-analyze",
];

/// The command of program `bin` (`pendulum` is `own`), with the flag rules the program
/// applies ([`runtime::cli::harden`]).
pub fn command_of(bin: &'static str, own: Command) -> Command {
    let cmd = match bin {
        "plant-proc" => plant_proc::app::Cli::command(),
        // its `replay` runs `pendulum replay`: complete that one's flags
        "controller-proc" => controller_proc::cli::Cli::command().mut_subcommand("replay", |_| {
            <crate::replay::ReplayCmd as clap::Args>::augment_args(Command::new("replay"))
        }),
        "pendulum-observe" => observer::Cli::command(),
        "pendulum-analyze" => analysis::cli::Cli::command(),
        _ => own,
    };
    runtime::cli::harden(cmd).name(bin).bin_name(bin)
}

/// The completion script of `cmd` (named `bin`) for `shell`.
pub fn script(shell: clap_complete::Shell, mut cmd: Command, bin: &str) -> String {
    let mut buf = Vec::new();
    clap_complete::generate(shell, &mut cmd, bin.to_string(), &mut buf);
    let text = String::from_utf8_lossy(&buf).into_owned();
    match shell {
        clap_complete::Shell::Bash => runtime::cli::mend_bash_completion(&text, bin),
        _ => text,
    }
}
