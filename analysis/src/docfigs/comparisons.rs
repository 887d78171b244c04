//! The generators of comparison directories (`scripts/compare.sh --out DIR`: `DIR/runs/<law>/`):
//! `claim`, `roundtrip`, `compare-table`.

use std::path::Path;

use anyhow::{Result, bail};

use super::{about, comparison_runs, human, median, pair, range_us, rehearsal_of, ticked};
use crate::run::Run;

/// The `roundtrip DIR…` table (see the module docs).
pub fn roundtrip_table(root: &Path, dirs: &[String]) -> Result<String> {
    let mut s = String::from(
        "| comparison | period | law rehearsal | round trip p50, every law that held | p99, every law that held | p50, those that do not solve on line | p99, those that do not solve on line | highest p99 | pendulums |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut every = Vec::new();
    for dir in dirs {
        let all_runs = comparison_runs(root, dir)?;
        let fallen: Vec<&str> = all_runs
            .iter()
            .filter(|r| r.fell())
            .map(|r| r.law().name())
            .collect();
        // a fallen pendulum is no result: its run is left out of the ranges
        let runs: Vec<Run> = all_runs.iter().filter(|r| !r.fell()).cloned().collect();
        if runs.is_empty() {
            bail!("{dir}: every pendulum fell");
        }
        let rt = |r: &Run| r.report().histograms.round_trip_ns;
        let all50: Vec<u64> = runs.iter().map(|r| rt(r).p50).collect();
        let all99: Vec<u64> = runs.iter().map(|r| rt(r).p99).collect();
        let cheap: Vec<&Run> = runs.iter().filter(|r| !r.law().solves_online()).collect();
        let c50: Vec<u64> = cheap.iter().map(|r| rt(r).p50).collect();
        let c99: Vec<u64> = cheap.iter().map(|r| rt(r).p99).collect();
        let top = runs.iter().max_by_key(|r| rt(r).p99).expect("not empty");
        let held = if fallen.is_empty() {
            format!("all {} held", runs.len())
        } else {
            format!(
                "{} held; **fell: {}** (no result, left out of the ranges)",
                runs.len(),
                fallen.join(", ")
            )
        };
        s.push_str(&format!(
            "| `{dir}` | {} | {} | {} | {} | {} | {} | {} (`{}`) | {held} |\n",
            human(runs[0].period_ns()),
            rehearsal_of(&runs),
            range_us(&all50),
            range_us(&all99),
            range_us(&c50),
            range_us(&c99),
            human(rt(top).p99),
            top.law().name(),
        ));
        every.extend(all_runs);
    }
    s.push('\n');
    s.push_str(&about(
        &format!(
            "{} (each `runs/<law>/report.json`, `round_trip_ns`)",
            ticked(dirs)
        ),
        &every,
    ));
    Ok(s)
}

/// The `compare-table DIR` table (see the module docs).
pub fn compare_table(root: &Path, dir: &str) -> Result<String> {
    let runs = comparison_runs(root, dir)?;
    let foot = about(
        &format!("`{dir}/runs/*` (the table of `pendulum-analyze compare`)"),
        &runs,
    );
    let md = crate::compare::Comparison::new(runs, None)?.markdown();
    let table: Vec<&str> = md
        .lines()
        .skip_while(|l| !l.starts_with("| law |"))
        .take_while(|l| l.starts_with('|'))
        .collect();
    if table.is_empty() {
        bail!("{dir}: the comparison has no law table");
    }
    Ok(format!("{}\n\n{foot}", table.join("\n")))
}

/// The `claim DIR…` table (see the module docs).
pub fn claim_table(root: &Path, dirs: &[String]) -> Result<String> {
    let mut s = String::from(
        "| period | law rehearsal | `ppid` compute p50 / p99 | `gpc` compute p50 / p99 (× `ppid`) | `cgpc` compute p50 / p99 (× `ppid`) | round trip p50, all laws | round trip p50, laws that do not solve on line | plant wake p50 / cyclictest p50, medians of the runs (same minutes) | pendulums |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut every = Vec::new();
    for dir in dirs {
        let runs = comparison_runs(root, dir)?;
        let by = |name: &str| runs.iter().find(|r| r.law().name() == name);
        let (Some(ppid), Some(gpc), Some(cgpc)) = (by("ppid"), by("gpc"), by("cgpc")) else {
            bail!("{dir}/runs: needs the runs of ppid, gpc and cgpc");
        };
        let c = |r: &Run| r.report().histograms.compute_ns;
        let ratio = |r: &Run| with_ratio(r, ppid);
        let rts: Vec<u64> = runs
            .iter()
            .map(|r| r.report().histograms.round_trip_ns.p50)
            .collect();
        let cheap: Vec<u64> = runs
            .iter()
            .filter(|r| !r.law().solves_online())
            .map(|r| r.report().histograms.round_trip_ns.p50)
            .collect();
        let mut wake: Vec<f64> = runs
            .iter()
            .map(|r| r.report().histograms.wake_lateness_ns.p50 as f64 / 1e3)
            .collect();
        let mut cyc = Vec::new();
        for r in &runs {
            let (before, after) = (
                r.dir().join("cyclictest-before.json"),
                r.dir().join("cyclictest-after.json"),
            );
            if before.is_file() && after.is_file() {
                let mut b = crate::floor::Buckets::default();
                crate::floor::read_json(&before, &mut b)?;
                crate::floor::read_json(&after, &mut b)?;
                if let Some(p) = b.percentile_us(0.5) {
                    cyc.push(p as f64);
                }
            }
        }
        let floor = if cyc.len() == runs.len() {
            format!("{:.1} / {:.1} µs", median(&mut wake), median(&mut cyc))
        } else {
            format!("{:.1} µs / —", median(&mut wake))
        };
        let fallen: Vec<&str> = runs
            .iter()
            .filter(|r| r.fell())
            .map(|r| r.law().name())
            .collect();
        let held = if fallen.is_empty() {
            format!("all {} held", runs.len())
        } else {
            format!("**fell: {}** (no result)", fallen.join(", "))
        };
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {floor} | {held} |\n",
            human(ppid.period_ns()),
            rehearsal_of(&runs),
            pair(c(ppid).p50, c(ppid).p99),
            ratio(gpc),
            ratio(cgpc),
            range_us(&rts),
            range_us(&cheap),
        ));
        every.extend(runs);
    }
    s.push('\n');
    s.push_str(&about(
        &format!(
            "{} (each `runs/<law>/report.json` and its cyclictest JSON)",
            ticked(dirs)
        ),
        &every,
    ));
    Ok(s)
}

/// `p50 / p99 (x / y)` of `r`'s compute time, with its ratios to `ppid`'s same percentile.
fn with_ratio(r: &Run, ppid: &Run) -> String {
    let c = |r: &Run| r.report().histograms.compute_ns;
    format!(
        "{} ({:.2} / {:.2})",
        pair(c(r).p50, c(r).p99),
        c(r).p50 as f64 / c(ppid).p50 as f64,
        c(r).p99 as f64 / c(ppid).p99 as f64
    )
}

/// The law's name, marked when its pendulum fell.
fn law_cell(r: &Run) -> String {
    if r.fell() {
        format!("`{}` (**fell**: no result)", r.law().name())
    } else {
        format!("`{}`", r.law().name())
    }
}

/// The `compute DIR…` table (see the module docs).
pub fn compute_table(root: &Path, dirs: &[String]) -> Result<String> {
    let mut s = String::from(
        "| comparison | period | law rehearsal | `ppid` compute p50 / p99 | `gpc` compute p50 / p99 (× `ppid`) | `cgpc` compute p50 / p99 (× `ppid`) | the other laws' compute p50 | `ppid` round trip p50 | pendulums |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut every = Vec::new();
    for dir in dirs {
        let runs = comparison_runs(root, dir)?;
        let by = |name: &str| runs.iter().find(|r| r.law().name() == name);
        let (Some(ppid), Some(gpc), Some(cgpc)) = (by("ppid"), by("gpc"), by("cgpc")) else {
            bail!("{dir}/runs: needs the runs of ppid, gpc and cgpc");
        };
        let mark = |r: &Run, cell: String| {
            if r.fell() {
                format!("{cell} (**fell**: no result)")
            } else {
                cell
            }
        };
        let others: Vec<String> = runs
            .iter()
            .filter(|r| !["ppid", "gpc", "cgpc"].contains(&r.law().name()))
            .map(|r| {
                format!(
                    "{} {}",
                    law_cell(r),
                    human(r.report().histograms.compute_ns.p50)
                )
            })
            .collect();
        let fallen: Vec<&str> = runs
            .iter()
            .filter(|r| r.fell())
            .map(|r| r.law().name())
            .collect();
        let held = if fallen.is_empty() {
            format!("all {} held", runs.len())
        } else {
            format!("**fell: {}** (no result)", fallen.join(", "))
        };
        s.push_str(&format!(
            "| `{dir}` | {} | {} | {} | {} | {} | {} | {} | {held} |\n",
            human(ppid.period_ns()),
            rehearsal_of(&runs),
            mark(
                ppid,
                pair(
                    ppid.report().histograms.compute_ns.p50,
                    ppid.report().histograms.compute_ns.p99
                )
            ),
            mark(gpc, with_ratio(gpc, ppid)),
            mark(cgpc, with_ratio(cgpc, ppid)),
            others.join(", "),
            human(ppid.report().histograms.round_trip_ns.p50),
        ));
        every.extend(runs);
    }
    s.push('\n');
    s.push_str(&about(
        &format!(
            "{} (each `runs/<law>/report.json`, `compute_ns`: inside the law's `step`, the \
             controller's CLOCK_MONOTONIC, one timer read included)",
            ticked(dirs)
        ),
        &every,
    ));
    Ok(s)
}
