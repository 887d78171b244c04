//! Command-line flags shared by the processes, their subcommands and the tools. The flag names are a
//! contract with users and scripts: add, never rename. Also the usage-error type (exit status 2)
//! and the one-line rendering of clap's errors.

use std::io::Write as _;

use common::DesignError;

/// An error in what the user asked for (exit status 2), as opposed to a failure (status 1).
#[derive(Debug)]
pub struct UsageError(pub String);

impl std::fmt::Display for UsageError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for UsageError {}

impl From<DesignError> for UsageError {
    fn from(e: DesignError) -> Self {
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

/// One rule for every floating-point flag of `cmd` and its subcommands (applied by
/// [`parse_or_exit`]), and one for every boolean flag: a boolean flag is given alone
/// (`--no-probe`) or with `=true`/`=false` (`--no-probe=false` leaves it off). A float's value
/// may start with a hyphen (`--torque-limit -1`, `--theta-dot0
/// -inf` reach their check instead of being read as flags), and a value that is not a finite
/// number (`inf`, `NaN`, `1e999`) is refused by clap with the flag's name, exit status 2. The
/// ranges of each flag are checked after parsing by the process that takes it.
pub fn harden(cmd: clap::Command) -> clap::Command {
    let f64_id = std::any::TypeId::of::<f64>();
    cmd.mut_args(|a| {
        if a.get_value_parser().type_id() == f64_id {
            a.allow_hyphen_values(true).value_parser(finite_f64)
        } else if matches!(a.get_action(), clap::ArgAction::SetTrue) {
            // `--no-probe` or `--no-probe=true|false`, as a config file's `no-probe = false`
            a.action(clap::ArgAction::Set)
                .num_args(0..=1)
                .require_equals(true)
                .default_missing_value("true")
                .default_value("false")
                .hide_default_value(true)
                .hide_possible_values(true)
                .value_name("true|false")
                .value_parser(clap::value_parser!(bool))
        } else {
            a
        }
    })
    .mut_subcommands(harden)
}

/// The value parser of every f64 flag ([`harden`]): a finite number, or the reason why not.
pub fn finite_f64(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err("not a finite number".into()),
        Err(_) => Err("not a number".into()),
    }
}

/// Parses the command line of binary `name`, with `--config FILE` expanded
/// ([`crate::config::expand`]); records the resolved settings ([`crate::config::resolved`]).
/// On a bad flag, key or value prints one line (naming the config file when the flag came from
/// it) and exits 2.
pub fn parse_or_exit<P: clap::Parser>(name: &str) -> P {
    let argv: Vec<std::ffi::OsString> = std::env::args_os().collect();
    let section = crate::config::section_of(name);
    let cmd = harden(P::command());
    let (args, from_file) = match crate::config::expand(&argv, section, &cmd) {
        Ok(x) => x,
        Err(e) => {
            eprintln!("{name}: error: {e}");
            std::process::exit(2);
        }
    };
    let parsed = cmd
        .clone()
        .try_get_matches_from(&args)
        .and_then(|m| P::from_arg_matches(&m).map(|p| (p, m)));
    match parsed {
        Ok((p, m)) => {
            crate::config::set_resolved(crate::config::resolved(&cmd, &m, section));
            p
        }
        Err(e) if !e.use_stderr() => e.exit(), // --help, --version
        Err(e) => {
            let line = one_line(&e.render().to_string());
            let blamed = from_file
                .iter()
                .find(|(flag, _)| line.contains(&format!("'{flag}")));
            match blamed {
                Some((_, place)) => eprintln!("{name}: {line} ({place})"),
                None => eprintln!("{name}: {line}"),
            }
            std::process::exit(2);
        }
    }
}

/// Runs `body` and maps its result to the process exit status: 0, 2 for a [`UsageError`],
/// 1 otherwise; the error is printed as one line prefixed by `name`.
pub fn exit_status(name: &str, result: anyhow::Result<()>) -> std::process::ExitCode {
    exit_status_with(name, result, |_| None)
}

/// As [`exit_status`], with a second, indented line for bug reports when `detail` finds one in
/// the error (the real-time layer's `runtime::cli::exit_status` names the iceoryx2 error there).
pub fn exit_status_with(
    name: &str,
    result: anyhow::Result<()>,
    detail: impl Fn(&anyhow::Error) -> Option<String>,
) -> std::process::ExitCode {
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // a refused parameter, whichever layer noticed it, is the user's input
            let usage = e.downcast_ref::<UsageError>().is_some()
                || e.downcast_ref::<DesignError>().is_some();
            let msg = format!("{e:#}").replace('\n', " ");
            // never panics on a stderr that cannot be written (a log file on a full disk)
            let mut err = std::io::stderr().lock();
            let _ = writeln!(err, "{name}: error: {msg}");
            if let Some(d) = detail(&e) {
                let _ = writeln!(err, "    ({d})");
            }
            std::process::ExitCode::from(if usage { 2 } else { 1 })
        }
    }
}

pub use crate::process::*;

/// Mends the bash completion script that `clap_complete` 4 writes for a program whose name has
/// a hyphen and that has subcommands: the script selects a subcommand's case by
/// `controller__proc__subcmd__run` but labels the case `controller__subcmd__proc__subcmd__run`
/// (upstream clap-rs/clap#6421), so completion stopped after the subcommand (`run --la<Tab>`
/// gave nothing). Every label is renamed to the name the selector uses; a script without the
/// defect is returned unchanged. `tests/tests/completions.rs` completes in a real bash.
pub fn mend_bash_completion(script: &str, bin: &str) -> String {
    if !bin.contains('-') {
        return script.to_string();
    }
    let wrong = format!("{}__subcmd__", bin.replace('-', "__subcmd__"));
    let right = format!("{}__subcmd__", bin.replace('-', "__"));
    script.replace(&wrong, &right)
}
