//! `pendulum-observe record`: a domain's sample streams into an MCAP file, incrementally.
//!
//! Polls its [`Tap`] every `--poll-ms` (draining torques, then states, then writing states
//! before torques, so that every torque finds its state; see
//! [`recording::Pairer`]) and closes the open chunk every `--flush-ms`, so the
//! file on disk is never more than that behind and a SIGKILL loses at most that much. Memory
//! is one chunk (`--chunk-kib`) plus one index entry per chunk written, whatever the run's
//! length. A recorder that falls more than [`runtime::transport::BUFFER`] samples behind
//! (stopped, swapped out) loses the oldest samples, never the loop's time: the gaps are
//! counted (`states_lost`, `torques_lost`) and reported, never hidden.
//!
//! Ends on SIGINT/SIGTERM (what `scripts/run.sh` sends once both processes have exited), or
//! by itself `--linger-s` after the plant and the controller have both left the domain. At its
//! end it writes the metadata (the run directory's resolved settings and command line, with
//! `--run-dir`; its own counters) and the summary, and prints one line of counts.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Result, bail};
use clap::Args;
use recording::{Options, RecorderCounters, Writer};
use runtime::cli::UsageError;
use runtime::transport::{Tap, termination_requested};

use crate::{PROGRAM, check_range};

/// Flags of `record`.
#[derive(Debug, Args)]
pub struct RecordCmd {
    /// The domain of the pair to record (as given to both processes).
    #[arg(long)]
    pub domain: String,
    /// The MCAP file to write (created or truncated).
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// A run directory: its config.plant.toml, config.controller.toml and cmdline go into the
    /// file's `pendulum.config` metadata when the recorder finishes.
    #[arg(long, value_name = "DIR")]
    pub run_dir: Option<PathBuf>,
    /// Poll interval (ms, 1–1000). The subscriber buffer holds 128 samples per service: at a
    /// 1 ms period with rehearsals (two samples per cycle) that is 64 ms of slack.
    #[arg(long, default_value_t = 10)]
    pub poll_ms: u64,
    /// Close the open chunk and flush it to disk at least this often (ms, 10–60000).
    #[arg(long, default_value_t = 1000)]
    pub flush_ms: u64,
    /// Target chunk size (KiB, 4–65536): the writer's memory for messages.
    #[arg(long, default_value_t = 256)]
    pub chunk_kib: u64,
    /// Give up with an error if no plant has appeared in the domain after this long
    /// (s; 0 waits forever).
    #[arg(long, default_value_t = 30)]
    pub wait_s: u64,
    /// Finish this long after the plant and the controller have both left (s).
    #[arg(long, default_value_t = 5)]
    pub linger_s: u64,
    /// Print the counts every N s (0: only at the end).
    #[arg(long, default_value_t = 0)]
    pub progress_s: u64,
    /// Cycles the run will last (scripts/run.sh passes its --cycles): the disk space of a
    /// recording that long (1.5 KiB per cycle + 1 MiB + one chunk) is reserved when the file
    /// is created, before the recorder subscribes, so that it cannot fill the disk the run's
    /// other results need; a file system without that much free space is refused with one
    /// line (exit 2). 0: only the fixed part is reserved.
    #[arg(long, default_value_t = 0)]
    pub expect_cycles: u64,
    /// Store the chunks uncompressed (by default each chunk is zstd-compressed as it is
    /// closed, in the recorder's own process, never in the loop's).
    #[arg(long)]
    pub no_compress: bool,
}

/// The `pendulum.config` metadata: the run directory's settings files, as text.
fn config_metadata(dir: &Path) -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    for (key, file) in [
        ("plant", "config.plant.toml"),
        ("controller", "config.controller.toml"),
        ("cmdline", "cmdline"),
    ] {
        if let Ok(t) = std::fs::read_to_string(dir.join(file)) {
            m.insert(key.to_string(), t);
        }
    }
    m
}

fn summary(c: &RecorderCounters) -> String {
    format!(
        "{} states, {} torques, {} timings written; {} rehearsals not recorded; lost {} states and {} torques; {} states missed at a session's start; {} torques without their state; {} plant incarnation{}",
        c.states,
        c.torques,
        c.timings,
        c.rehearsals,
        c.states_lost,
        c.torques_lost,
        c.states_missed_at_start,
        c.torques_unpaired,
        c.plant_incarnations,
        if c.plant_incarnations == 1 { "" } else { "s" }
    )
}

impl RecordCmd {
    /// Checks every flag (before any shared memory is touched).
    pub fn check(&self) -> Result<()> {
        crate::check_domain(&self.domain)?;
        check_range("--poll-ms", self.poll_ms, 1, 1000)?;
        check_range("--flush-ms", self.flush_ms, 10, 60_000)?;
        check_range("--chunk-kib", self.chunk_kib, 4, 65_536)?;
        let parent = match self.out.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        if !parent.is_dir() {
            return Err(UsageError(format!(
                "--out {}: the directory {} does not exist",
                self.out.display(),
                parent.display()
            ))
            .into());
        }
        if let Some(d) = &self.run_dir
            && !d.is_dir()
        {
            return Err(UsageError(format!("--run-dir {}: not a directory", d.display())).into());
        }
        Ok(())
    }

    /// Records until a signal or until the pair has left.
    pub fn run(self) -> Result<()> {
        self.check()?;
        runtime::transport::install_termination_handler()?;
        let tap = Tap::new(&self.domain, "recorder")?;
        // the file exists once the tap is subscribed: scripts/run.sh waits for it before
        // starting the loop, so the loop's set-up connects the recorder, not its first cycle
        let mut w = Writer::create(
            &self.out,
            Options {
                chunk_bytes: self.chunk_kib * 1024,
                reserve_bytes: recording::reserve_for_cycles(
                    self.expect_cycles,
                    self.chunk_kib * 1024,
                ),
                compress: !self.no_compress,
            },
        )?;
        w.flush()?;
        let poll = Duration::from_millis(self.poll_ms);
        let start = Instant::now();
        let (mut last_flush, mut last_progress, mut last_cleanup) = (start, start, start);
        let mut seen = false;
        let mut left_at: Option<Instant> = None;
        let mut torques = Vec::with_capacity(2 * runtime::transport::BUFFER);
        let failure = loop {
            let stop = termination_requested();
            // torques first, then states, then write states before torques (see Pairer)
            torques.clear();
            while let Some(t) = tap.try_recv_torque()? {
                torques.push(t);
            }
            // a failed write (a full disk) ends the recording, never the recorder's exit path:
            // the file is finished as far as it can be, the tap unsubscribed, the error told
            let mut wrote = Ok(());
            while let Some(s) = tap.try_recv_state()? {
                wrote = wrote.and_then(|()| w.state(&s));
            }
            for t in &torques {
                wrote = wrote.and_then(|()| w.torque(t));
            }
            if let Err(e) = wrote {
                break Some(format!("{e:#}"));
            }
            if stop {
                break None;
            }
            let now = Instant::now();
            let present = tap.plant_publishing() || tap.controller_publishing();
            if present {
                seen = true;
                left_at = None;
            } else if seen {
                let t = *left_at.get_or_insert(now);
                if now.duration_since(t) >= Duration::from_secs(self.linger_s) {
                    break None;
                }
            } else if self.wait_s > 0
                && now.duration_since(start) >= Duration::from_secs(self.wait_s)
            {
                break Some(format!(
                    "no plant or controller appeared in domain {} within --wait-s {} s",
                    self.domain, self.wait_s
                ));
            }
            if now.duration_since(last_flush) >= Duration::from_millis(self.flush_ms) {
                if let Err(e) = w.flush() {
                    break Some(format!("{e:#}"));
                }
                last_flush = now;
            }
            // a SIGKILLed process's ports stay listed until its node is cleaned up
            if now.duration_since(last_cleanup) >= Duration::from_secs(1) {
                tap.cleanup_dead_nodes();
                last_cleanup = now;
            }
            if self.progress_s > 0
                && now.duration_since(last_progress) >= Duration::from_secs(self.progress_s)
            {
                say!("{PROGRAM} record: {}", summary(&w.counters()));
                last_progress = now;
            }
            std::thread::sleep(poll);
        };
        let config = self.run_dir.as_deref().map(config_metadata);
        let counted = w.counters();
        let finished = w.finish(config);
        drop(tap);
        say!(
            "{PROGRAM} record: {}; in {}",
            summary(finished.as_ref().unwrap_or(&counted)),
            self.out.display()
        );
        match (failure, finished) {
            (None, Ok(_)) => Ok(()),
            (None, Err(e)) => Err(e),
            (Some(f), Ok(_)) => bail!("{f} (the recording stopped there; the file is finished)"),
            (Some(f), Err(e)) => bail!("{f}; then {e:#}"),
        }
    }
}
