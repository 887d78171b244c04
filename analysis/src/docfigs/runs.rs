//! The generators of single runs: `runs`, `logs`, `pauses`.

use std::path::Path;

use anyhow::{Context, Result, anyhow, bail};
use runfiles::hist::Summary;

use super::{about, human};
use crate::run::Run;

/// One column of a `runs` table: its header and how a run fills it.
#[derive(Debug)]
pub struct Column {
    /// The header, naming the statistic and its unit.
    pub header: &'static str,
    /// The cell of a run.
    pub cell: fn(&Run) -> String,
}

fn us(ns: u64) -> String {
    format!("{:.2}", ns as f64 / 1000.0)
}

fn plant(r: &Run) -> &runfiles::report::Report {
    r.report()
}

fn wake(r: &Run) -> &Summary {
    &plant(r).histograms.wake_lateness_ns
}

fn rtt(r: &Run) -> &Summary {
    &plant(r).histograms.round_trip_ns
}

/// The columns of a `runs` table, in order.
pub const RUN_COLUMNS: [Column; 16] = [
    Column {
        header: "run",
        cell: |r| {
            r.dir()
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default()
        },
    },
    Column {
        header: "period",
        cell: |r| human(r.period_ns()),
    },
    Column {
        header: "cycles",
        cell: |r| r.report().cycles.to_string(),
    },
    Column {
        header: "deadline misses",
        cell: |r| r.report().deadline_misses.to_string(),
    },
    Column {
        header: "lost",
        cell: |r| r.report().lost_samples.to_string(),
    },
    Column {
        header: "wake p50 µs",
        cell: |r| us(wake(r).p50),
    },
    Column {
        header: "wake p99 µs",
        cell: |r| us(wake(r).p99),
    },
    Column {
        header: "wake max µs",
        cell: |r| us(wake(r).max),
    },
    Column {
        header: "round trip p50 µs",
        cell: |r| us(rtt(r).p50),
    },
    Column {
        header: "round trip p99 µs",
        cell: |r| us(rtt(r).p99),
    },
    Column {
        header: "round trip max µs",
        cell: |r| us(rtt(r).max),
    },
    Column {
        header: "state latency p50 µs",
        cell: |r| us(r.report().histograms.state_latency_ns.p50),
    },
    Column {
        header: "compute p50 ns",
        cell: |r| r.report().histograms.compute_ns.p50.to_string(),
    },
    Column {
        header: "IAE",
        cell: |r| format!("{:.4}", r.report().metrics.iae),
    },
    Column {
        header: "final e",
        cell: |r| format!("{:.3e}", r.report().metrics.final_e),
    },
    Column {
        header: "pendulum",
        cell: |r| {
            if r.fell() {
                format!(
                    "**fell** (max abs e {:.1} rad): no result",
                    r.report().metrics.max_abs_e
                )
            } else {
                "held".to_string()
            }
        },
    },
];

/// The `runs DIR` table (see the module docs).
pub fn runs_table(root: &Path, dir: &str) -> Result<String> {
    let path = root.join(dir);
    let mut dirs: Vec<_> = std::fs::read_dir(&path)
        .with_context(|| format!("reading {}", path.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("report.json").is_file())
        .collect();
    dirs.sort();
    if dirs.is_empty() {
        bail!(
            "{}: no run directory (a subdirectory with report.json)",
            path.display()
        );
    }
    let runs: Vec<Run> = dirs.iter().map(|d| Run::load(d)).collect::<Result<_>>()?;
    let mut s = String::new();
    s.push_str(&format!(
        "| {} |\n|{}\n",
        RUN_COLUMNS.map(|c| c.header).join(" | "),
        "---|".repeat(RUN_COLUMNS.len())
    ));
    for r in &runs {
        let cells: Vec<String> = RUN_COLUMNS.iter().map(|c| (c.cell)(r)).collect();
        s.push_str(&format!("| {} |\n", cells.join(" | ")));
    }
    s.push('\n');
    s.push_str(&about(
        &format!(
            "the {} run directories of `{dir}` (each run's `report.json`; percentiles of its \
             histograms, CLOCK_MONOTONIC)",
            runs.len()
        ),
        &runs,
    ));
    Ok(s)
}

/// The `logs DIR SUFFIX` list (see the module docs).
pub fn last_lines(root: &Path, dir: &str, suffix: &str) -> Result<String> {
    let path = root.join(dir);
    let mut files: Vec<_> = std::fs::read_dir(&path)
        .with_context(|| format!("reading {}", path.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.is_file()
                && p.file_name()
                    .is_some_and(|n| n.to_string_lossy().ends_with(suffix))
        })
        .collect();
    files.sort();
    if files.is_empty() {
        bail!("{}: no file ending with {suffix}", path.display());
    }
    let mut s = String::new();
    for f in files {
        let text =
            std::fs::read_to_string(&f).with_context(|| format!("reading {}", f.display()))?;
        let last = text
            .lines()
            .rev()
            .find(|l| !l.trim().is_empty())
            .ok_or_else(|| anyhow!("{}: empty", f.display()))?;
        let name = f.file_name().unwrap_or_default().to_string_lossy();
        s.push_str(&format!("- `{name}`: `{}`\n", last.trim()));
    }
    Ok(s)
}

/// Every directory under `dir` (itself included) that holds a `report.json`, in path order.
pub(super) fn run_dirs(dir: &Path, out: &mut Vec<std::path::PathBuf>) -> Result<()> {
    if dir.join("report.json").is_file() {
        out.push(dir.to_path_buf());
    }
    let mut subs: Vec<_> = std::fs::read_dir(dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .collect();
    subs.sort();
    for d in subs {
        run_dirs(&d, out)?;
    }
    Ok(())
}

/// The `pauses DIR` sentence (see the module docs).
pub fn pauses(root: &Path, dir: &str) -> Result<String> {
    let mut dirs = Vec::new();
    run_dirs(&root.join(dir), &mut dirs)?;
    let mut seen: Vec<(u64, String)> = Vec::new();
    for d in &dirs {
        let r = Run::load(d)?;
        if let Some(p) = r.report().histograms.probe_wake_lateness_ns {
            let rel = d.strip_prefix(root).unwrap_or(d).display().to_string();
            seen.push((p.max, rel));
        }
    }
    if seen.is_empty() {
        bail!("{dir}: no run with the probe");
    }
    seen.sort_by(|a, b| b.0.cmp(&a.0).then_with(|| a.1.cmp(&b.1)));
    let over = |ns: u64| seen.iter().filter(|(m, _)| *m > ns).count();
    let top: Vec<String> = seen
        .iter()
        .take(3)
        .map(|(m, d)| format!("{} (`{d}`)", human(*m)))
        .collect();
    Ok(format!(
        "Of the {} committed runs under `{dir}` with the probe, {} saw a probe wake-up more than \
         1 ms late and {} more than 10 ms late; the largest: {} (generated by `pendulum-analyze \
         docs` from each run's `report.json`, `probe_wake_lateness_ns` max).\n",
        seen.len(),
        over(1_000_000),
        over(10_000_000),
        top.join(", ")
    ))
}
