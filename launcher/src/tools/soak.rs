//! `pendulum soak`: one pair for `--minutes` (optionally under stress-ng), and what it lost,
//! missed and skipped, each miss checked against the wake-up probe.

use std::ffi::OsString;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use anyhow::{Context, Result, anyhow};
use clap::Args;

use super::*;
use crate::launch::Status;

/// Run one pair for --minutes (optionally under stress-ng) and print what it lost, missed and
/// skipped, each miss checked against the wake-up probe.
#[derive(Debug, Args)]
#[command(
    after_help = "Examples:\n  pendulum soak --minutes 10\n  pendulum soak --minutes 10 --load\n  \
    pendulum soak --minutes 2 --period-ms 10 -- --law gpc"
)]
pub struct SoakArgs {
    /// Minutes to run (0 < N <= 1440).
    #[arg(long, default_value = "10")]
    minutes: String,
    /// Run stress-ng on both CPUs for the whole run (2 cpu, 1 io and 1 vm worker of 512 MB);
    /// installed with apt-get when missing (as root, or through sudo).
    #[arg(long)]
    load: bool,
    /// The period, ms.
    #[arg(long, default_value = "100")]
    period_ms: String,
    /// The run directory. Default: `runs/soak-<UTC time>[-load]`.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Run nothing: print the summary of the finished run in DIR (its report.json, trace.csv
    /// and probe .hlog), e.g. of a run started with `pendulum run` or of a committed one.
    #[arg(long, value_name = "DIR")]
    summarize: Option<PathBuf>,
    /// Flags for `pendulum run`, after --.
    #[arg(last = true, allow_hyphen_values = true)]
    extra: Vec<OsString>,
}

/// stress-ng, stopped (SIGKILL to the pid) when dropped.
struct Stress(Option<std::process::Child>);

impl Drop for Stress {
    fn drop(&mut self) {
        if let Some(c) = self.0.as_mut() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// The soak's three summary lines of the run in `out`: what it lost, rejected, missed and
/// skipped, each deadline miss checked against the wake-up probe (a miss is "explained" when
/// the probe's worst wake-up in the same second of the run, or the one before, was at least
/// 1 ms late: the machine itself stalled then), the tails beside the probe's, and whether the
/// pendulum stayed up.
pub fn soak_summary(out: &Path, load: bool) -> Result<Vec<String>> {
    let r: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("report.json")).context("report.json")?,
    )
    .context("report.json")?;
    let h = &r["histograms"];
    let us = |name: &str, q: &str| {
        h[name][q]
            .as_f64()
            .map_or("-".to_string(), |v| format!("{:.1}", v / 1e3))
    };
    let period_ns = r["period_ns"].as_u64().unwrap_or(1).max(1);
    let trace = runtime::trace::Table::read(&out.join("trace.csv"))?;
    let (ik, im) = (trace.col("k")?, trace.col("miss")?);
    let miss_s: Vec<i64> = trace
        .rows
        .iter()
        .filter(|row| row[im] == 1.0)
        .map(|row| (row[ik] as u64 * period_ns / 1_000_000_000) as i64)
        .collect();
    let mut probe_max = std::collections::BTreeMap::new();
    let hlog = out.join("probe_wake_lateness_ns.hlog");
    if hlog.exists() {
        let iv = runtime::hist::read_hlog(&hlog)?;
        let start = iv.first().map_or(0.0, |i| i.start_s);
        for i in iv {
            probe_max.insert((i.start_s - start) as i64, i.histogram.max());
        }
    }
    let stall = |s: i64| {
        probe_max
            .get(&s)
            .copied()
            .unwrap_or(0)
            .max(probe_max.get(&(s - 1)).copied().unwrap_or(0))
            >= 1_000_000
    };
    let explained = miss_s.iter().filter(|s| stall(**s)).count();
    let n = |k: &str| r[k].to_string();
    let sup = &r["supervisor"];
    let m = &r["metrics"];
    let final_e = m["final_e"].as_f64();
    Ok(vec![
        format!(
            "soak: {} cycles at {} ms{}: lost {} | rejected {} | deadline misses {} ({explained} explained by a probe stall >= 1 ms in the same second) | overruns {} | stale skipped {} | controller losses {}",
            n("cycles"),
            period_ns as f64 / 1e6,
            if load { " under stress-ng" } else { "" },
            n("lost_samples"),
            n("rejected_samples"),
            n("deadline_misses"),
            n("overruns"),
            n("stale_skipped"),
            sup["controller_losses"]
        ),
        format!(
            "soak: wake lateness p99/max {}/{} µs | probe p99/max {}/{} µs | round trip p50/p99/max {}/{}/{} µs",
            us("wake_lateness_ns", "p99"),
            us("wake_lateness_ns", "max"),
            us("probe_wake_lateness_ns", "p99"),
            us("probe_wake_lateness_ns", "max"),
            us("round_trip_ns", "p50"),
            us("round_trip_ns", "p99"),
            us("round_trip_ns", "max")
        ),
        format!(
            "soak: tracking final e {} | max|e| {} (the pendulum {})",
            m["final_e"],
            m["max_abs_e"],
            if final_e.is_some_and(|e| e.abs() < 0.02) {
                "stayed up"
            } else {
                "FELL or did not settle"
            }
        ),
    ])
}

/// `pendulum soak`: one pair for N minutes (optionally under stress-ng), then what a long run
/// lost, rejected, missed and skipped ([`soak_summary`]).
pub fn soak(a: SoakArgs) -> Result<Status> {
    const T: &str = "soak";
    if let Some(dir) = &a.summarize {
        let load = a.load;
        for l in soak_summary(dir, load)? {
            let _ = writeln!(std::io::stdout(), "{l}");
        }
        return Ok(0);
    }
    let minutes: f64 = a
        .minutes
        .parse()
        .ok()
        .filter(|m: &f64| *m > 0.0 && *m <= 1440.0)
        .ok_or_else(|| {
            usage(format!(
                "--minutes {}: must be a number of minutes in (0, 1440]",
                a.minutes
            ))
        })?;
    let period: f64 = a
        .period_ms
        .parse()
        .ok()
        .filter(|p: &f64| p.is_finite() && *p > 0.0)
        .ok_or_else(|| usage(format!("--period-ms {}: must be a number > 0", a.period_ms)))?;
    let cycles = ((minutes * 60_000.0 / period) as u64).max(1);
    let out = a.out.clone().unwrap_or_else(|| {
        PathBuf::from(format!(
            "runs/soak-{}{}",
            stamp(),
            if a.load { "-load" } else { "" }
        ))
    });
    let mut args: Vec<OsString> = vec![
        "--period-ms".into(),
        a.period_ms.clone().into(),
        "--cycles".into(),
        cycles.to_string().into(),
        "--out".into(),
        out.clone().into_os_string(),
    ];
    args.extend(a.extra.iter().cloned());
    let mut check = args.clone();
    check.push("--check".into());
    if !run_child(&check, None)?.wait()?.success() {
        return Ok(2);
    }
    let mut stress = Stress(None);
    if a.load {
        let have = std::env::var_os("PATH")
            .is_some_and(|p| std::env::split_paths(&p).any(|d| d.join("stress-ng").is_file()));
        if !have {
            say(T, "installing stress-ng (Debian package) ...");
            // SAFETY: geteuid(2) has no preconditions.
            let root = unsafe { libc::geteuid() } == 0;
            let sh = format!(
                "{s}apt-get update -qq && DEBIAN_FRONTEND=noninteractive {s}apt-get install -y -qq --no-install-recommends stress-ng >/dev/null",
                s = if root { "" } else { "sudo " }
            );
            let ok = Command::new("sh")
                .args(["-c", &sh])
                .status()
                .is_ok_and(|s| s.success());
            if !ok {
                return Err(anyhow!(
                    "--load: stress-ng could not be installed (apt-get install stress-ng)"
                ));
            }
        }
        let secs = (minutes * 60.0) as u64 + 60;
        let c = Command::new("stress-ng")
            .args([
                "--cpu",
                "2",
                "--io",
                "1",
                "--vm",
                "1",
                "--vm-bytes",
                "512M",
                "--quiet",
            ])
            .arg("--timeout")
            .arg(format!("{secs}s"))
            .stdin(Stdio::null())
            .spawn()
            .context("starting stress-ng")?;
        say(
            T,
            format!(
                "stress-ng running (pid {}): 2 cpu, 1 io, 1 vm (512 MB) workers",
                c.id()
            ),
        );
        stress.0 = Some(c);
    }
    say(
        T,
        format!(
            "{} min = {cycles} cycles at {} ms{} -> {}",
            a.minutes,
            a.period_ms,
            if a.load { " under load" } else { "" },
            out.display()
        ),
    );
    let got = watch_signals()?;
    let s = run_child(&args, None)?.wait()?;
    drop(stress);
    if out.join("report.json").is_file() {
        for l in soak_summary(&out, a.load)? {
            let _ = writeln!(std::io::stdout(), "{l}");
        }
    }
    if let Some(st) = stopped(&got) {
        return Ok(st);
    }
    Ok(code(&s).clamp(0, 255) as u8)
}
