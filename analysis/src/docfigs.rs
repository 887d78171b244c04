//! Figures in the docs that cannot drift: a Markdown file holds blocks between markers, each
//! written by a generator of this module from named committed run directories, and
//! `pendulum-analyze docs` rewrites them (`--check`: only says which differ, exit 1).
//!
//! ```text
//! <!-- figures: runs docs/results/extra/serve-ab -->
//! (the generated table; edits here are overwritten)
//! <!-- /figures -->
//! ```
//!
//! Generators (the marker's first word; the rest are its arguments, paths from the
//! repository's root):
//!
//! - `runs DIR`: one row per run directory of DIR (every subdirectory with a `report.json`,
//!   in name order), the loop's figures from its typed report: period, cycles, deadline misses, lost
//!   samples; the plant's wake lateness and round trip (p50, p99, max) and the controller's
//!   state latency (p50, p99), in µs, and compute p50 in ns; the tracking (IAE, final e) and
//!   whether the pendulum *held* or *fell* (max |e| > 1 rad, as `pendulum-analyze pairs`
//!   counts it: a fallen run is no result, and the row says so). Under the table: the
//!   machine (from each report's `machine`; every distinct one).
//! - `logs DIR SUFFIX`: for every file of DIR whose name ends with SUFFIX (in name order), its
//!   last non-empty line, quoted: what a tool beside the runs said at its end (e.g. each
//!   live server's counts, `logs docs/results/extra/serve-ab .server.log`).
//!
//! - `claim DIR…`: the paper's claim, one row per comparison directory (`scripts/compare.sh`'s
//!   `--out`: `DIR/runs/<law>/` for every law): its period and whether the law rehearsal was
//!   on (each report's `law_rehearsal`); the compute time (`compute_ns`: inside the law's
//!   step) p50 / p99 of `ppid`, and of `gpc` and `cgpc` with their ratios to `ppid`'s same
//!   percentile; the round trip p50 range over all the laws, and over the laws that do not
//!   solve on line; the median over the runs of the plant's wake lateness p50 and of
//!   cyclictest's p50 (its runs before and after each loop, `cyclictest-{before,after}.json`:
//!   the same minutes), "—" where cyclictest did not run; and whether every pendulum held.
//!
//! - `pauses DIR`: the machine's own stalls as the committed runs saw them: over every run
//!   directory under DIR (recursively) whose report has the probe (the plant's idle thread
//!   that only sleeps to absolute deadlines, `probe_wake_lateness_ns`), how many runs, how
//!   many saw a probe wake-up more than 1 ms and more than 10 ms late, and the three largest
//!   with their run directories.
//!
//! - `roundtrip DIR…`: one row per comparison directory (as for `claim`): its period, law
//!   rehearsal, the plant's round trip (`round_trip_ns`: state k published → torque k
//!   received, the plant's clock) p50 and p99 ranges over all its laws and over the laws that
//!   do not solve on line, and the law with the highest p99; a run whose pendulum fell is
//!   named and left out of the ranges.
//!
//! - `compare-table DIR`: the per-law table of `pendulum-analyze compare` over `DIR/runs/*`
//!   (the first table of its compare.md; a law whose pendulum fell is marked in its row).
//!
//! Every column header names the statistic that fills it (`p50` is the median of the run's
//! histogram, never a mean): the headers and the cells come from one table of columns
//! ([`RUN_COLUMNS`]).

use std::path::Path;

use anyhow::{Context, Result, anyhow, bail};
use runtime::hist::Summary;

use crate::run::Run;

/// The opening marker's start; the generator and its arguments follow, then ` -->`.
pub const OPEN: &str = "<!-- figures: ";
/// The closing marker.
pub const CLOSE: &str = "<!-- /figures -->";

/// One marked block of a text: its generator's words and the byte range of its body (between
/// the end of the opening marker's line and the start of the closing marker).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Block {
    /// The generator and its arguments (`["runs", "docs/results/extra/serve-ab"]`).
    pub args: Vec<String>,
    /// The body's byte range in the text.
    pub body: std::ops::Range<usize>,
    /// 1-based line of the opening marker (for messages).
    pub line: usize,
}

/// The marked blocks of `text`, in order; an opening marker without its close, or a close
/// without an opening, is an error naming the line.
pub fn blocks(text: &str) -> Result<Vec<Block>> {
    let mut out = Vec::new();
    let mut open: Option<(Vec<String>, usize, usize)> = None;
    let mut pos = 0;
    for (i, line) in text.split_inclusive('\n').enumerate() {
        let t = line.trim();
        if let Some(rest) = t.strip_prefix(OPEN) {
            if let Some((_, _, l)) = &open {
                bail!(
                    "line {}: a figures block opens inside the block of line {l}",
                    i + 1
                );
            }
            let rest = rest.strip_suffix("-->").ok_or_else(|| {
                anyhow!("line {}: the figures marker does not end with -->", i + 1)
            })?;
            let args: Vec<String> = rest.split_whitespace().map(String::from).collect();
            if args.is_empty() {
                bail!("line {}: a figures marker without a generator", i + 1);
            }
            open = Some((args, pos + line.len(), i + 1));
        } else if t == CLOSE {
            let (args, start, l) = open
                .take()
                .ok_or_else(|| anyhow!("line {}: {CLOSE} without an opening marker", i + 1))?;
            out.push(Block {
                args,
                body: start..pos,
                line: l,
            });
        }
        pos += line.len();
    }
    if let Some((_, _, l)) = open {
        bail!("line {l}: a figures block is not closed ({CLOSE})");
    }
    Ok(out)
}

/// The body a block's generator writes (ends with a newline), from the repository `root`.
pub fn generate(args: &[String], root: &Path) -> Result<String> {
    match args.first().map(String::as_str) {
        Some("runs") => {
            let [_, dir] = args else {
                bail!("`runs` takes one directory, not {:?}", &args[1..]);
            };
            runs_table(root, dir)
        }
        Some("logs") => {
            let [_, dir, suffix] = args else {
                bail!(
                    "`logs` takes a directory and a file-name suffix, not {:?}",
                    &args[1..]
                );
            };
            last_lines(root, dir, suffix)
        }
        Some("claim") => {
            if args.len() < 2 {
                bail!("`claim` takes one or more comparison directories");
            }
            claim_table(root, &args[1..])
        }
        Some("pauses") => {
            let [_, dir] = args else {
                bail!("`pauses` takes one directory, not {:?}", &args[1..]);
            };
            pauses(root, dir)
        }
        Some("roundtrip") => {
            if args.len() < 2 {
                bail!("`roundtrip` takes one or more comparison directories");
            }
            roundtrip_table(root, &args[1..])
        }
        Some("compare-table") => {
            let [_, dir] = args else {
                bail!(
                    "`compare-table` takes one comparison directory, not {:?}",
                    &args[1..]
                );
            };
            compare_table(root, dir)
        }
        Some(other) => bail!(
            "unknown figures generator {other:?} (known: runs, logs, claim, pauses, roundtrip, compare-table)"
        ),
        None => bail!("a figures marker without a generator"),
    }
}

/// `text` with every block's body regenerated.
pub fn regenerate(text: &str, root: &Path) -> Result<String> {
    let mut out = String::with_capacity(text.len());
    let mut at = 0;
    for b in blocks(text)? {
        out.push_str(&text[at..b.body.start]);
        let body = generate(&b.args, root).with_context(|| {
            format!(
                "the figures block of line {} ({})",
                b.line,
                b.args.join(" ")
            )
        })?;
        out.push_str(&body);
        at = b.body.end;
    }
    out.push_str(&text[at..]);
    Ok(out)
}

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

fn plant(r: &Run) -> &runtime::report::Report {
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
    let mut machines: Vec<String> = runs
        .iter()
        .map(|r| {
            let m = &r.report().machine;
            format!(
                "{} ({} CPUs), kernel {} {}",
                m.cpu_model, m.cpus, m.kernel, m.preemption
            )
        })
        .collect();
    machines.dedup();
    machines.sort();
    machines.dedup();
    s.push_str(&format!(
        "\nGenerated by `pendulum-analyze docs` from the {} run directories of `{dir}` \
         (each run's `report.json`; percentiles of its histograms, CLOCK_MONOTONIC). Machine: {}.\n",
        runs.len(),
        machines.join("; ")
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
fn run_dirs(dir: &Path, out: &mut Vec<std::path::PathBuf>) -> Result<()> {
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

fn human(ns: u64) -> String {
    runtime::report::human_ns(ns as f64)
}

/// `a / b` of two ns figures, with one unit when both are in ns (`87 / 460 ns`).
fn pair(a: u64, b: u64) -> String {
    if a < 1000 && b < 1000 {
        format!("{a} / {b} ns")
    } else {
        format!("{} / {}", human(a), human(b))
    }
}

fn range_us(v: &[u64]) -> String {
    let lo = v.iter().min().copied().unwrap_or(0);
    let hi = v.iter().max().copied().unwrap_or(0);
    format!("{:.2}–{:.2} µs", lo as f64 / 1e3, hi as f64 / 1e3)
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

/// The runs of a comparison directory (`DIR/runs/<law>/`), in [`common::LawKind::ALL`] order.
fn comparison_runs(root: &Path, dir: &str) -> Result<Vec<Run>> {
    let runs_dir = root.join(dir).join("runs");
    let mut runs = Vec::new();
    for law in common::LawKind::ALL {
        let d = runs_dir.join(law.name());
        if d.join("report.json").is_file() {
            runs.push(Run::load(&d)?);
        }
    }
    if runs.is_empty() {
        bail!("{}: no runs/<law>/report.json", runs_dir.display());
    }
    Ok(runs)
}

fn rehearsal_of(runs: &[Run]) -> &'static str {
    let on: Vec<bool> = runs
        .iter()
        .map(|r| r.report().processes.controller.info.law_rehearsal)
        .collect();
    if on.iter().all(|&x| x) {
        "on"
    } else if on.iter().all(|&x| !x) {
        "off"
    } else {
        "mixed"
    }
}

/// The `roundtrip DIR…` table (see the module docs).
pub fn roundtrip_table(root: &Path, dirs: &[String]) -> Result<String> {
    let mut s = String::from(
        "| comparison | period | law rehearsal | round trip p50, every law that held | p99, every law that held | p50, those that do not solve on line | p99, those that do not solve on line | highest p99 | pendulums |\n|---|---|---|---|---|---|---|---|---|\n",
    );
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
    }
    s.push_str(
        "\nGenerated by `pendulum-analyze docs` from each run's `report.json` (`round_trip_ns`).\n",
    );
    Ok(s)
}

/// The `compare-table DIR` table (see the module docs).
pub fn compare_table(root: &Path, dir: &str) -> Result<String> {
    let runs = comparison_runs(root, dir)?;
    let md = crate::comparison::Comparison::new(runs, None)?.markdown();
    let table: Vec<&str> = md
        .lines()
        .skip_while(|l| !l.starts_with("| law |"))
        .take_while(|l| l.starts_with('|'))
        .collect();
    if table.is_empty() {
        bail!("{dir}: the comparison has no law table");
    }
    Ok(format!(
        "{}\n\nGenerated by `pendulum-analyze docs` from `{dir}/runs/*` (the table of `pendulum-analyze compare`).\n",
        table.join("\n")
    ))
}

/// The `claim DIR…` table (see the module docs).
pub fn claim_table(root: &Path, dirs: &[String]) -> Result<String> {
    let mut s = String::from(
        "| period | law rehearsal | `ppid` compute p50 / p99 | `gpc` compute p50 / p99 (× `ppid`) | `cgpc` compute p50 / p99 (× `ppid`) | round trip p50, all laws | round trip p50, laws that do not solve on line | plant wake p50 / cyclictest p50, medians of the runs (same minutes) | pendulums |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut machines = Vec::new();
    for dir in dirs {
        let runs = comparison_runs(root, dir)?;
        let by = |name: &str| runs.iter().find(|r| r.law().name() == name);
        let (Some(ppid), Some(gpc), Some(cgpc)) = (by("ppid"), by("gpc"), by("cgpc")) else {
            bail!("{dir}/runs: needs the runs of ppid, gpc and cgpc");
        };
        let c = |r: &Run| r.report().histograms.compute_ns;
        let ratio = |r: &Run| {
            format!(
                "{} ({:.2} / {:.2})",
                pair(c(r).p50, c(r).p99),
                c(r).p50 as f64 / c(ppid).p50 as f64,
                c(r).p99 as f64 / c(ppid).p99 as f64
            )
        };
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
        for r in &runs {
            let m = &r.report().machine;
            machines.push(format!(
                "{} ({} CPUs), kernel {} {}",
                m.cpu_model, m.cpus, m.kernel, m.preemption
            ));
        }
    }
    machines.sort();
    machines.dedup();
    s.push_str(&format!(
        "\nGenerated by `pendulum-analyze docs` from {} (each `runs/<law>/report.json` and its cyclictest JSON). Machine: {}.\n",
        dirs.iter().map(|d| format!("`{d}`")).collect::<Vec<_>>().join(", "),
        machines.join("; ")
    ));
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_are_found_with_their_arguments_and_bodies() {
        let t = "a\n<!-- figures: runs x/y -->\nold\nbody\n<!-- /figures -->\nb\n";
        let b = blocks(t).unwrap();
        assert_eq!(b.len(), 1);
        assert_eq!(b[0].args, ["runs", "x/y"]);
        assert_eq!(&t[b[0].body.clone()], "old\nbody\n");
        assert_eq!(b[0].line, 2);
    }

    #[test]
    fn broken_markers_name_their_line() {
        let e = blocks("x\n<!-- figures: runs d -->\nbody\n").unwrap_err();
        assert!(e.to_string().contains("line 2"), "{e}");
        let e = blocks("<!-- /figures -->\n").unwrap_err();
        assert!(e.to_string().contains("line 1"), "{e}");
        let e = blocks("<!-- figures: -->\n<!-- /figures -->\n").unwrap_err();
        assert!(e.to_string().contains("without a generator"), "{e}");
    }

    #[test]
    fn an_unknown_generator_is_an_error() {
        let e = generate(&["plot".into()], Path::new(".")).unwrap_err();
        assert!(e.to_string().contains("unknown figures generator"), "{e}");
    }

    #[test]
    fn every_header_names_its_statistic() {
        // a latency column says which percentile (or max) and its unit; none says "mean"
        for c in &RUN_COLUMNS {
            let h = c.header;
            if h.ends_with("µs") || h.ends_with("ns") {
                assert!(
                    h.contains("p50") || h.contains("p99") || h.contains("max"),
                    "{h}"
                );
            }
            assert!(!h.contains("mean"), "{h}");
        }
    }
}
