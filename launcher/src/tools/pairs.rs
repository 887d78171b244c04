//! `pendulum pairs`: K pairs at once for each K of `--ks`, then `pendulum-analyze pairs`.

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, Result};
use clap::Args;

use super::*;
use crate::launch::Status;

/// Run K pairs at once for each K of --ks and tabulate the cost per K (pendulum-analyze
/// pairs).
#[derive(Debug, Args)]
#[command(
    after_help = "Examples:\n  pendulum pairs\n  pendulum pairs --ks \"1 2 4\" --cycles 500\n  \
    pendulum pairs --out docs/results/warm/pairs --into docs/SCALING.md"
)]
pub struct PairsArgs {
    /// The numbers of pairs, separated by spaces (each 1..=64).
    #[arg(long, default_value = "1 2 4 8 16 32")]
    ks: String,
    /// The period, ms.
    #[arg(long, default_value = "10")]
    period_ms: String,
    /// Cycles of every pair.
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u64).range(1..))]
    cycles: u64,
    /// The law of every pair.
    #[arg(long, default_value = "ppid")]
    law: String,
    /// The output directory (`DIR/k<K>/p<i>/` per pair; pairs.md, pairs.json and the plot).
    /// Default: `runs/pairs-<UTC time>`; it must not exist yet.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Also put the table into this Markdown file (its section is replaced on the next --into).
    #[arg(long)]
    into: Option<PathBuf>,
    /// Flags for every pair's `pendulum run`, after --.
    #[arg(last = true, allow_hyphen_values = true)]
    extra: Vec<OsString>,
}

/// `pendulum pairs`: how the cost of the loop grows with the number of loops on the machine.
/// For each K, K independent pairs at once, each a `pendulum run` in its own domain, pinned
/// round-robin to the two CPUs (pair i: plant on CPU i mod 2, controller on the other),
/// SCHED_FIFO 80, no recorder; then `pendulum-analyze pairs DIR` writes DIR/pairs.md,
/// DIR/pairs.json and DIR/pairs.svg/.png.
pub fn pairs(a: PairsArgs) -> Result<Status> {
    const T: &str = "pairs";
    let bin = bin_dir();
    let mut ks = Vec::new();
    for k in a.ks.split_whitespace() {
        match k.parse::<usize>() {
            Ok(k) if (1..=64).contains(&k) => ks.push(k),
            _ => {
                return Err(usage(format!(
                    "--ks: '{k}' is not a whole number from 1 to 64"
                )));
            }
        }
    }
    if ks.is_empty() {
        return Err(usage("--ks: give at least one K"));
    }
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("runs/pairs-{}", stamp())));
    if out.exists() {
        return Err(usage(format!(
            "--out {}: already exists (choose a new directory)",
            out.display()
        )));
    }
    let tag = format!("sp{}", std::process::id());
    let pair_args = |k: usize, i: usize, dir: &Path, check: bool| -> Vec<OsString> {
        let mut v: Vec<OsString> = [
            "--law",
            &a.law,
            "--period-ms",
            &a.period_ms,
            "--cycles",
            &a.cycles.to_string(),
            "--priority",
            "80",
            "--no-record",
            "--progress-s",
            "0",
            "--peer-timeout-s",
            "60",
            "--plant-cpu",
            &(i % 2).to_string(),
            "--controller-cpu",
            &((i + 1) % 2).to_string(),
            "--domain",
            &format!("{tag}-k{k}-p{i}"),
        ]
        .iter()
        .map(OsString::from)
        .collect();
        v.push("--out".into());
        v.push(dir.as_os_str().to_owned());
        v.extend(a.extra.iter().cloned());
        if check {
            v.push("--check".into());
        }
        v
    };
    let probe = std::env::temp_dir().join(format!("pendulum-pairs-check-{}", std::process::id()));
    let s = run_child(&pair_args(1, 0, &probe, true), None)?.wait()?;
    let _ = std::fs::remove_dir_all(&probe);
    if !s.success() {
        return Ok(2);
    }
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let got = watch_signals()?;
    for &k in &ks {
        say(
            T,
            format!(
                "K = {k} pairs, {} cycles at {} ms ...",
                a.cycles, a.period_ms
            ),
        );
        let mut kids = Vec::new();
        for i in 0..k {
            let d = out.join(format!("k{k}")).join(format!("p{i}"));
            std::fs::create_dir_all(&d)?;
            let c = run_child(&pair_args(k, i, &d, false), Some(&d.join("launcher.log")))?;
            kids.push((d, c));
        }
        // held by pidfd; a signal (poll returns EINTR) is passed on to every pair's launcher,
        // which stops both processes and merges the pair's report
        let mut held = Vec::new();
        for (d, c) in kids {
            let fd = crate::launch::pidfd(&c)?;
            held.push((d, c, fd, None::<ExitStatus>));
        }
        let mut failed = 0;
        let mut passed_on = false;
        loop {
            for (d, c, _, st) in held.iter_mut().filter(|h| h.3.is_none()) {
                if let Some(s) = c.try_wait()? {
                    if !s.success() {
                        failed += 1;
                        say(
                            T,
                            format!("warning: {}: exit {} (see its logs)", d.display(), code(&s)),
                        );
                    }
                    *st = Some(s);
                }
            }
            let live: Vec<&(
                PathBuf,
                std::process::Child,
                std::os::fd::OwnedFd,
                Option<ExitStatus>,
            )> = held.iter().filter(|h| h.3.is_none()).collect();
            if live.is_empty() {
                break;
            }
            if stopped(&got).is_some() && !passed_on {
                for (_, c, _, _) in &live {
                    // SAFETY: kill(2) on our own child, not yet reaped.
                    unsafe { libc::kill(c.id() as libc::pid_t, libc::SIGTERM) };
                }
                passed_on = true;
            }
            use std::os::fd::AsRawFd;
            let fds: Vec<i32> = live.iter().map(|h| h.2.as_raw_fd()).collect();
            crate::launch::wait_any(&fds, None);
        }
        if failed > 0 {
            say(
                T,
                format!(
                    "warning: K = {k}: {failed} pair(s) exited non-zero (see {}/k{k}/p*/*.log)",
                    out.display()
                ),
            );
        }
        if let Some(s) = stopped(&got) {
            say(T, "interrupted");
            return Ok(s);
        }
    }
    let mut c = Command::new(bin.join("pendulum-analyze"));
    c.arg("pairs").arg(&out);
    if let Some(f) = &a.into {
        c.arg("--into").arg(f);
    }
    let s = c.status().context("pendulum-analyze pairs")?;
    Ok(if s.success() { 0 } else { 1 })
}

// ---------------------------------------------------------------------------------------------
