//! `pendulum compare`, `pendulum soak` and `pendulum pairs`: many runs, each one a
//! `pendulum run` of this same binary (the same launch code, its report and its clean-up), then
//! the analysis.
//!
//! A signal (Ctrl-C, SIGTERM, SIGHUP) reaches the runs in progress (a terminal sends it to the
//! whole process group; `pairs` also passes it on), which stop and write their results; the
//! tool then stops without starting another run and exits 128 + the signal.

use std::ffi::OsString;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::{Context, Result};

use crate::launch::Status;

/// Prints one line of the tool `tool` to stderr.
fn say(tool: &str, msg: impl std::fmt::Display) {
    let _ = writeln!(std::io::stderr(), "pendulum {tool}: {msg}");
}

fn usage(msg: impl std::fmt::Display) -> anyhow::Error {
    anyhow::Error::new(runtime::cli::UsageError(msg.to_string()))
}

/// The directory of the binaries (the launcher's own).
fn bin_dir() -> PathBuf {
    crate::launch::bin_dir()
}

/// The signal that stopped the tool, if any (0: none), set by the handlers [`watch_signals`]
/// installs.
fn watch_signals() -> Result<Arc<AtomicUsize>> {
    let got = Arc::new(AtomicUsize::new(0));
    for sig in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
        signal_hook::flag::register_usize(sig, Arc::clone(&got), sig as usize)
            .context("a signal handler")?;
    }
    Ok(got)
}

/// `pendulum run ARGS`, its stdout and stderr into `log` (or the terminal's).
fn run_child(args: &[OsString], log: Option<&Path>) -> Result<std::process::Child> {
    let me = std::env::current_exe().context("the launcher's own path")?;
    let mut c = Command::new(me);
    c.arg("run").args(args).stdin(Stdio::null());
    if let Some(l) = log {
        let f = std::fs::File::create(l).with_context(|| format!("creating {}", l.display()))?;
        c.stdout(f.try_clone()?).stderr(f);
    }
    c.spawn().context("starting pendulum run")
}

/// UTC time as `YYYYMMDDTHHMMSSZ`.
fn stamp() -> String {
    crate::launch::utc_stamp()
}

/// 128 + the signal, if one arrived.
fn stopped(got: &AtomicUsize) -> Option<Status> {
    match got.load(Ordering::SeqCst) {
        0 => None,
        s => Some((128 + s) as u8),
    }
}

/// The status of a run as a shell shows it.
fn code(s: &ExitStatus) -> i32 {
    use std::os::unix::process::ExitStatusExt;
    s.code().unwrap_or_else(|| 128 + s.signal().unwrap_or(0))
}

// ---------------------------------------------------------------------------------------------

mod compare;
mod pairs;
mod soak;

pub use compare::{CompareArgs, compare};
pub use pairs::{PairsArgs, pairs};
pub use soak::{SoakArgs, soak, soak_summary};
