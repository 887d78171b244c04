//! `pendulum replay` (also `controller-proc replay`, which runs it): the recorded measurements of a run fed into a law open-loop.
//!
//! Reads the run's `controller.json` (its `cmdline`: the recorded design, law and limits),
//! builds the law as the run did (or `--law L` with the same design), and steps it once per
//! recorded cycle with the recorded measurement. Writes per cycle
//! `k,u_recorded,u_replayed,compute_ns` (`compute_ns`: the step timed with two CLOCK_MONOTONIC
//! reads, ns, offline) and prints how far the replayed torque is from the recorded one.
//!
//! The measurements come from (`--from`, default `auto`: the first that exists):
//!
//! - `run.mcap` (the recorder's file): every state the controller answered, with the torque it
//!   commanded (`u` on `/pendulum/torque`, before the plant's limit) and the reference it
//!   tracked (`r`). Every cycle is comparable; states the controller skipped as stale are not
//!   stepped (it never stepped on them either). A recording that lost samples, or whose file
//!   was cut (a killed recorder), is refused: the replay would not follow the run. Its CRCs
//!   (every chunk's, the data section's and the summary section's) are checked first: a
//!   damaged file is refused with one line naming the record and exit status 2, unless
//!   `--no-verify` (which says so on stderr).
//! - `trace.csv` (older runs, or `--no-record` ones): per cycle k, r, y, θ, θ̇ and the torque u
//!   the plant *applied*. Replaying the recorded law reproduces its torques bit for bit where
//!   the plant applied the controller's torque unchanged: not on cycles whose torque was
//!   clamped (`saturated`), missed its deadline (`miss`), was the safe state (`lost`) or was a
//!   period the plant skipped after a stall (`skipped`: the torque held); those are counted
//!   apart.
//!
//! Runs that served more than one session (a controller that resumed a running plant) are
//! refused.

use std::io::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::{Args, Parser};
use common::{LawKind, Measurement, laws};
use runtime::cli::UsageError;
use runtime::report::ControllerReport;

use controller_proc::cli::run_cmd::RunCmd;

/// Flags of `replay`.
#[derive(Debug, Args)]
pub struct ReplayCmd {
    /// The run directory (controller.json of schema 2, with its command line, and trace.csv).
    #[arg(long, value_name = "DIR")]
    run: PathBuf,
    /// Replay this law instead of the recorded one (same design, limits and QP settings).
    #[arg(long)]
    law: Option<runtime::cli::LawArg>,
    /// Write `k,u_recorded,u_replayed,compute_ns` per cycle to FILE, or to stdout with "-".
    #[arg(long, value_name = "FILE|-")]
    csv: Option<String>,
    /// Where the measurements come from: `mcap` (DIR/run.mcap), `trace` (DIR/trace.csv), or
    /// `auto` (run.mcap if the run has one, else trace.csv).
    #[arg(long, value_enum, default_value_t = Source::Auto)]
    from: Source,
    /// Read run.mcap without checking its CRCs (every chunk's, the data section's, the
    /// summary section's): a damaged file is otherwise refused with exit status 2.
    #[arg(long)]
    no_verify: bool,
}

/// The recorded file a replay reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Source {
    /// run.mcap if present, else trace.csv.
    Auto,
    /// The recorder's run.mcap.
    Mcap,
    /// trace.csv.
    Trace,
}

/// The recorded `controller-proc run` command line, parsed again.
#[derive(Debug, Parser)]
struct Recorded {
    #[command(flatten)]
    run: RunCmd,
}

/// One recorded cycle of trace.csv.
struct Row {
    k: u64,
    m: Measurement,
    u: f64,
    /// The plant did not apply the controller's torque as sent (clamped, missed, safe state).
    altered: bool,
}

fn read_trace(path: &std::path::Path) -> Result<Vec<Row>> {
    let t = runtime::trace::Table::read(path)?;
    let col = |n: &str| t.col(n).with_context(|| path.display().to_string());
    let [k, r, y, u, th, om] = ["k", "r", "y", "u", "theta", "theta_dot"].map(col);
    let (k, r, y, u, th, om) = (k?, r?, y?, u?, th?, om?);
    let flags: Vec<usize> = ["miss", "lost", "saturated", "skipped"]
        .iter()
        .filter_map(|n| t.col(n).ok())
        .collect();
    Ok(t.rows
        .iter()
        .map(|v| Row {
            k: v[k] as u64,
            m: Measurement {
                r: v[r],
                y: v[y],
                x: [v[th], v[om]],
            },
            u: v[u],
            altered: flags.iter().any(|&i| v[i] == 1.0),
        })
        .collect())
}

/// The answered cycles of a recording: each torque with the state it answers. A damaged
/// file (a CRC that does not match) is a [`UsageError`] unless `verify` is off.
fn read_mcap(path: &std::path::Path, verify: bool) -> Result<Vec<Row>> {
    if !verify {
        eprintln!(
            "controller-proc replay: --no-verify: {} is read without checking its CRCs",
            path.display()
        );
    }
    let rec = recording::read_with(path, recording::ReadOptions { verify }).map_err(|e| {
        match e.downcast::<recording::Damaged>() {
            Ok(d) => UsageError(format!("{d} (--no-verify replays it unchecked)")).into(),
            Err(e) => e,
        }
    })?;
    if let Some(why) = &rec.cut {
        bail!(
            "{}: {why}; a replay needs the whole recording (--from trace reads trace.csv)",
            path.display()
        );
    }
    if let Some(c) = rec.counters() {
        let c = c?;
        if c.states_lost > 0
            || c.torques_lost > 0
            || c.torques_unpaired > 0
            || c.states_missed_at_start > 0
        {
            bail!(
                "{}: the recorder lost {} states and {} torques, missed {} at the start ({} torques without their state): a replay from it would not follow the run (--from trace reads trace.csv)",
                path.display(),
                c.states_lost,
                c.torques_lost,
                c.states_missed_at_start,
                c.torques_unpaired
            );
        }
    }
    let states: std::collections::HashMap<(u64, u64), &recording::StateMsg> = rec
        .states
        .iter()
        .map(|s| ((s.incarnation, s.seq), s))
        .collect();
    rec.torques
        .iter()
        .map(|t| {
            let s = states.get(&(t.session, t.seq)).with_context(|| {
                format!(
                    "{}: torque {} answers a state that is not recorded",
                    path.display(),
                    t.seq
                )
            })?;
            Ok(Row {
                k: t.seq,
                m: Measurement {
                    r: t.r,
                    y: s.y,
                    x: [s.theta, s.theta_dot],
                },
                u: t.u,
                altered: false,
            })
        })
        .collect()
}

impl ReplayCmd {
    /// Runs the replay.
    pub fn run(self) -> Result<()> {
        let cj = ControllerReport::load(&self.run.join("controller.json"))?;
        if cj.cmdline.len() < 2 || cj.cmdline[1] != "run" {
            bail!(
                "{}/controller.json has no recorded `controller-proc run` command line (schema {}; runs before schema 2 cannot be replayed)",
                self.run.display(),
                cj.schema_version
            );
        }
        if cj.counters.sessions > 1 || cj.counters.resumes > 0 || cj.counters.loss_resumes > 0 {
            bail!(
                "{}: the controller served {} sessions ({} resumed) and resumed its law {} times on return after a loss: a replay from the start does not reproduce it",
                self.run.display(),
                cj.counters.sessions,
                cj.counters.resumes,
                cj.counters.loss_resumes
            );
        }
        let args =
            std::iter::once("controller-proc".to_string()).chain(cj.cmdline[2..].iter().cloned());
        let rec = Recorded::try_parse_from(args)
            .map_err(|e| UsageError(format!("the recorded command line does not parse: {e}")))?;
        let d = rec.run.design.design()?;
        let (recorded_kind, cfg) = rec.run.law.config()?;
        let kind = self.law.map_or(recorded_kind, LawKind::from);
        let mut law = laws::build(kind, &d, &cfg).map_err(UsageError::from)?;
        // as the controller does before its loop: one warm step, then a clean state
        let _ = law.step(&Measurement {
            r: 0.0,
            y: 0.0,
            x: [0.0, 0.0],
        });
        law.reset();
        let mcap = self.run.join(recording::FILE_NAME);
        let use_mcap = match self.from {
            Source::Mcap => true,
            Source::Trace => false,
            Source::Auto => mcap.exists(),
        };
        let (rows, source) = if use_mcap {
            (read_mcap(&mcap, !self.no_verify)?, recording::FILE_NAME)
        } else {
            (read_trace(&self.run.join("trace.csv"))?, "trace.csv")
        };
        let mut out: Box<dyn std::io::Write> = match self.csv.as_deref() {
            None => Box::new(std::io::sink()),
            Some("-") => Box::new(std::io::stdout().lock()),
            Some(p) => Box::new(std::io::BufWriter::new(
                std::fs::File::create(p).with_context(|| format!("creating {p}"))?,
            )),
        };
        writeln!(out, "k,u_recorded,u_replayed,compute_ns")?;
        let (mut same, mut differ, mut altered, mut max_diff) = (0u64, 0u64, 0u64, 0.0f64);
        for row in &rows {
            let t0 = runtime::clock::now_ns();
            let a = law.step(&row.m);
            let dt = runtime::clock::now_ns() - t0;
            writeln!(out, "{},{},{},{dt}", row.k, row.u, a.u)?;
            if row.altered {
                altered += 1;
            } else if a.u.to_bits() == row.u.to_bits() {
                same += 1;
            } else {
                differ += 1;
                max_diff = max_diff.max((a.u - row.u).abs());
            }
        }
        out.flush()?;
        eprintln!(
            "controller-proc replay: {} cycles of {}/{source} replayed with {kind} (recorded: {recorded_kind}): {same} torques bit for bit equal, {differ} different (max |Δu| {max_diff:.3e} N·m), {altered} not comparable (clamped, missed, safe state or skipped)",
            rows.len(),
            self.run.display(),
        );
        Ok(())
    }
}
