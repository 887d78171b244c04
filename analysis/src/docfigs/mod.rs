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
//! - `compute DIR…`: one row per comparison directory: the compute time p50 / p99 of `ppid`,
//!   of `gpc` and `cgpc` with their ratios to `ppid`'s, every other law's p50, and `ppid`'s
//!   round trip p50; a law whose pendulum fell is marked where its figures appear.
//!
//! - `floor DIR…`: one row per comparison directory: the plant's wake lateness and the
//!   probe's, p50 / p99 / max over every run (their interval logs added), beside cyclictest's
//!   (its `cyclictest-{before,after}.json` of every run added, 1 µs buckets; "—" where it did
//!   not run) with the ratios ours / cyclictest's.
//!
//! - `wake-modes DIR…`: `scripts/bench_wake.sh`'s runs (`DIR/{hybrid,event,spin}/` and
//!   `DIR/bare_event_pingpong.json`): the round trip p50 / p90 / p99 / max, the controller's
//!   loop CPU, the misses, the plant's and the probe's wake p99.
//!
//! - `pairs DIR`: `pendulum-analyze pairs`' table of `scripts/scale_pairs.sh`'s runs
//!   (`DIR/k<K>/p<i>/`).
//!
//! - `tunnels DIR`: one row per two-host run directory of DIR (`scripts/run_two_hosts.sh`'s,
//!   with `tunnel-A.cpu`): the loop's round trip p50 / p99 / max and min, the CPU share of
//!   each host's tunnel over its lifetime, the tracking.
//!
//! - `link DIR`: the loop across `pendulum-link` beside zenoh alone: one row per
//!   `scripts/zenoh_pingpong.sh` run of DIR (`ping.json`: round trip p50 / p99 / max), one row
//!   per two-host run across the link (`report.json` with `links`: misses, lost, rejected,
//!   round trip, its p50 over the p50 of the ping-pong run of the same round and zenoh
//!   setting, each link end's CPU share, the plant's wake-probe maximum), the range of those
//!   ratios and every missed cycle by name.
//!
//! - `sim PREFIX LAW…`: offline simulations (`controller-proc simulate … --json >
//!   PREFIX-LAW.json`): per law its IAE, max |u|, 2 % settling time and final error.
//!
//! - `include FILE`: a committed text file whose lines are already the figures (the stdout of
//!   a manual experiment kept beside the runs, e.g. `docs/results/warm/cold_step.txt`),
//!   quoted whole, with the sentence that names it; `quote FILE` the same in a code fence
//!   (a run's `report.txt`).
//!
//! Every table closes with the sentence of `about`: which run directories, which machine
//! (each report's `machine`, every distinct one) and which flags (each process's command line
//! in its report, `--domain` and `--out` left out: the flags every run passed alike, then the
//! names of those that differ between the runs).
//!
//! Every column header names the statistic that fills it (`p50` is the median of the run's
//! histogram, never a mean): the headers and the cells come from one table of columns
//! ([`RUN_COLUMNS`]).

use std::path::Path;

use anyhow::{Context, Result, anyhow, bail};

use crate::run::Run;

mod comparisons;
mod link;
mod machine;
mod runs;
mod sim;

pub use comparisons::{claim_table, compare_table, compute_table, roundtrip_table};
pub use link::link_table;
pub use machine::{floor_table, pairs_table, tunnels_table, wake_modes_table};
pub use runs::{Column, RUN_COLUMNS, last_lines, pauses, runs_table};
pub use sim::sim_table;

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
        Some("compute") => {
            if args.len() < 2 {
                bail!("`compute` takes one or more comparison directories");
            }
            compute_table(root, &args[1..])
        }
        Some("floor") => {
            if args.len() < 2 {
                bail!("`floor` takes one or more comparison directories");
            }
            floor_table(root, &args[1..])
        }
        Some("wake-modes") => {
            if args.len() < 2 {
                bail!("`wake-modes` takes one or more directories of scripts/bench_wake.sh");
            }
            wake_modes_table(root, &args[1..])
        }
        Some("pairs") => {
            let [_, dir] = args else {
                bail!("`pairs` takes one directory, not {:?}", &args[1..]);
            };
            pairs_table(root, dir)
        }
        Some("tunnels") => {
            let [_, dir] = args else {
                bail!("`tunnels` takes one directory, not {:?}", &args[1..]);
            };
            tunnels_table(root, dir)
        }
        Some("link") => {
            let [_, dir] = args else {
                bail!("`link` takes one directory, not {:?}", &args[1..]);
            };
            link_table(root, dir)
        }
        Some("sim") => {
            let Some((prefix, laws)) = args[1..].split_first() else {
                bail!("`sim` takes a file prefix and one or more laws");
            };
            sim_table(root, prefix, laws)
        }
        Some(g @ ("include" | "quote")) => {
            let [_, file] = args else {
                bail!("`{g}` takes one file, not {:?}", &args[1..]);
            };
            include(root, file, g == "quote")
        }
        Some(other) => bail!(
            "unknown figures generator {other:?} (known: runs, logs, claim, pauses, roundtrip, \
             compare-table, compute, floor, wake-modes, pairs, tunnels, link, sim, include, quote)"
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

fn human(ns: u64) -> String {
    runfiles::report::human_ns(ns as f64)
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

/// The `include FILE` and `quote FILE` blocks (see the module docs).
fn include(root: &Path, file: &str, fenced: bool) -> Result<String> {
    let path = root.join(file);
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    if text.trim().is_empty() {
        bail!("{file}: empty");
    }
    if fenced {
        return Ok(format!(
            "```\n{}\n```\n\n(`{file}`, quoted whole by `pendulum-analyze docs`.)\n",
            text.trim_end()
        ));
    }
    Ok(format!(
        "{}\n\nQuoted whole by `pendulum-analyze docs` from the committed `{file}` (a manual \
         experiment's output, not a run directory: no generator recomputes it, the file is the \
         raw data).\n",
        text.trim_end()
    ))
}

/// `a`, `b`: the directories as the footers name them.
fn ticked(dirs: &[String]) -> String {
    dirs.iter()
        .map(|d| format!("`{d}`"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The machines of `runs`, each distinct one once: `CPU (N CPUs), kernel K PREEMPT`; when
/// they are several, each names its runs (the run directories' names).
fn machines<'a>(runs: impl IntoIterator<Item = &'a Run>) -> String {
    let mut m: Vec<(String, String)> = runs
        .into_iter()
        .map(|r| {
            let m = &r.report().machine;
            let name = r
                .dir()
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            (
                format!(
                    "{} ({} CPUs), kernel {} {}",
                    m.cpu_model, m.cpus, m.kernel, m.preemption
                ),
                name,
            )
        })
        .collect();
    m.sort();
    let mut distinct: Vec<&str> = m.iter().map(|(k, _)| k.as_str()).collect();
    distinct.dedup();
    if distinct.len() == 1 {
        return distinct[0].to_string();
    }
    distinct
        .iter()
        .map(|k| {
            let names: Vec<String> = m
                .iter()
                .filter(|(x, _)| x == k)
                .map(|(_, n)| format!("`{n}`"))
                .collect();
            format!("{k} ({})", names.join(", "))
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// A process's command line as (flag, value) pairs: the program and a subcommand before the
/// first flag dropped, and the flags that only name where a run went (`--domain`, `--out`).
fn flag_pairs(cmdline: &[String]) -> Vec<(String, Option<String>)> {
    let mut out = Vec::new();
    let mut it = cmdline
        .iter()
        .skip(1)
        .skip_while(|t| !t.starts_with("--"))
        .peekable();
    while let Some(t) = it.next() {
        let (flag, value) = match t.split_once('=') {
            Some((f, v)) if t.starts_with("--") => (f.to_string(), Some(v.to_string())),
            _ => {
                let v = it.next_if(|n| !n.starts_with("--")).cloned();
                (t.clone(), v)
            }
        };
        if flag != "--domain" && flag != "--out" {
            out.push((flag, value));
        }
    }
    out
}

/// The flags of one process over `runs`: those every run passed with the same value, in the
/// first run's order, then the names of those that differ between the runs.
fn flags_of(cmdlines: &[&[String]]) -> String {
    let parsed: Vec<_> = cmdlines.iter().map(|c| flag_pairs(c)).collect();
    let Some(first) = parsed.first() else {
        return String::new();
    };
    let common: Vec<&(String, Option<String>)> = first
        .iter()
        .filter(|p| parsed.iter().all(|q| q.contains(p)))
        .collect();
    let mut varying: Vec<&str> = parsed
        .iter()
        .flatten()
        .filter(|p| !common.contains(p))
        .map(|p| p.0.as_str())
        .collect();
    varying.sort_unstable();
    varying.dedup();
    let words: Vec<String> = common
        .iter()
        .map(|(f, v)| v.as_ref().map_or(f.clone(), |v| format!("{f} {v}")))
        .collect();
    let mut s = format!("`{}`", words.join(" "));
    if !varying.is_empty() {
        s.push_str(&format!(
            " (per run: {})",
            varying
                .iter()
                .map(|f| format!("`{f}`"))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    s
}

/// The closing sentence of a generated table: which runs (`what`), which machine (each
/// report's `machine`) and which flags (each process's command line in its report).
fn about<'a>(what: &str, runs: impl IntoIterator<Item = &'a Run> + Clone) -> String {
    let all: Vec<&Run> = runs.clone().into_iter().collect();
    let plant: Vec<&[String]> = all
        .iter()
        .map(|r| r.report().processes.plant.cmdline.as_slice())
        .collect();
    let controller: Vec<&[String]> = all
        .iter()
        .map(|r| r.report().processes.controller.cmdline.as_slice())
        .collect();
    let flags = if plant.iter().chain(&controller).any(|c| c.is_empty()) {
        "not recorded (reports older than the processes' command lines)".to_string()
    } else {
        format!(
            "plant {}, controller {}",
            flags_of(&plant),
            flags_of(&controller)
        )
    };
    format!(
        "Generated by `pendulum-analyze docs` from {what}. Machine: {}. Flags: {flags}.\n",
        machines(runs)
    )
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
    fn flags_are_the_common_ones_then_the_names_of_those_that_differ() {
        let c = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<String>>();
        let a = c(&[
            "/x/controller-proc",
            "run",
            "--law",
            "ppid",
            "--period-ms",
            "10",
            "--domain",
            "d1",
            "--out",
            "o1",
            "--no-law-rehearsal",
        ]);
        let b = c(&[
            "/x/controller-proc",
            "run",
            "--law=gpc",
            "--period-ms",
            "10",
            "--domain",
            "d2",
            "--theta0",
            "-0.2",
        ]);
        assert_eq!(
            flag_pairs(&b),
            [
                ("--law".to_string(), Some("gpc".to_string())),
                ("--period-ms".to_string(), Some("10".to_string())),
                ("--theta0".to_string(), Some("-0.2".to_string())),
            ]
        );
        assert_eq!(
            flags_of(&[&a, &b]),
            "`--period-ms 10` (per run: `--law`, `--no-law-rehearsal`, `--theta0`)"
        );
        assert_eq!(
            flags_of(&[&a]),
            "`--law ppid --period-ms 10 --no-law-rehearsal`"
        );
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
