//! Tools that watch a running pair without being part of it: `pendulum-observe record`
//! writes the run's sample streams to MCAP ([`record`]), `pendulum-observe monitor` shows
//! them live in the terminal ([`monitor`]), `pendulum-observe serve` serves them live over
//! the Foxglove WebSocket protocol ([`serve`]).
//!
//! All three attach to the domain as a [`runtime::transport::Tap`]: one more subscriber on each
//! sample service, with no publisher, notifier or listener, so they cannot write into the loop
//! or wake it, and a slow or killed one never blocks it (safe overflow). They run SCHED_OTHER
//! on any CPU and poll.

/// One line on stderr that never panics (`eprintln!` panics when stderr cannot be written,
/// e.g. a log file on a full disk; a tool must still finish its file and exit).
macro_rules! say {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr().lock(), $($t)*);
    }};
}

pub mod monitor;
pub mod record;
pub mod serve;

use clap::{Parser, Subcommand};

/// The program's name in messages.
pub const PROGRAM: &str = "pendulum-observe";

/// `pendulum-observe`: watch a running plant/controller pair.
#[derive(Debug, Parser)]
#[command(name = PROGRAM, version, about, long_about = None, after_help = "Examples:\n  pendulum-observe monitor --domain d1\n  pendulum-observe record --domain d1 --out runs/x/run.mcap\n  pendulum-observe serve --domain d1            # then Foxglove: ws://127.0.0.1:8765\n  pendulum-observe monitor --help")]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Record a domain's state and torque streams to an MCAP file (Foxglove, PlotJuggler,
    /// ROS 2 tools) until SIGINT/SIGTERM or until the pair has left.
    Record(record::RecordCmd),
    /// Show a running domain live: θ, r and u, the counters and the latency percentiles of
    /// the last seconds (q, Esc or Ctrl-C leaves). Read-only: attaching (and leaving) costs
    /// each of the two publishers one connection update on its next send, nothing more.
    Monitor(monitor::MonitorCmd),
    /// Serve a domain's streams live over the Foxglove WebSocket protocol (Foxglove,
    /// Lichtblick: open ws://127.0.0.1:8765): the three channels of run.mcap with their
    /// schemas, on the loopback address unless --host says otherwise. Read-only: clients can
    /// only subscribe; a slow or stalled client loses its oldest messages, the loop nothing.
    Serve(serve::ServeCmd),
}

impl Command {
    /// Runs the subcommand.
    pub fn run(self) -> anyhow::Result<()> {
        match self {
            Self::Record(c) => c.run(),
            Self::Monitor(c) => c.run(),
            Self::Serve(c) => c.run(),
        }
    }
}

/// Checks a domain name before any shared memory is touched (a usage error, exit 2).
pub(crate) fn check_domain(domain: &str) -> anyhow::Result<()> {
    runtime::transport::validate_domain(domain)
        .map_err(|e| runtime::cli::UsageError(format!("--domain {domain:?}: {e}")).into())
}

/// A usage error (exit 2) unless `lo <= v <= hi`, naming the flag and the value.
pub(crate) fn check_range(flag: &str, v: u64, lo: u64, hi: u64) -> anyhow::Result<()> {
    if !(lo..=hi).contains(&v) {
        return Err(
            runtime::cli::UsageError(format!("{flag} {v}: must be between {lo} and {hi}")).into(),
        );
    }
    Ok(())
}
