//! `pendulum-analyze floor RUN_DIR`: the machine's wake-up floor measured by the outside
//! anchor, cyclictest (Debian rt-tests), on the plant's CPU at the run's period and priority
//! immediately before and after the loop (`scripts/run.sh --cyclictest`), beside the plant's
//! own wake lateness and the project's probe of the same run.
//!
//! # Metrics
//! - *cyclictest latency*: cyclictest's `clock_nanosleep(TIMER_ABSTIME)` wake-up − its
//!   programmed time (CLOCK_MONOTONIC), in whole µs buckets (`-h`, `--json`): a value in bucket
//!   b µs lies in [b, b+1) µs. Percentile q: the smallest bucket b whose cumulative count is at
//!   least q·N (N = all cycles, overflows above the histogram's range included: a percentile
//!   that falls there is reported as `null`, "above the range"). The before and after runs are
//!   added into one distribution.
//! - *plant wake lateness* and *probe wake lateness*: `wake_lateness_ns` and
//!   `probe_wake_lateness_ns` of report.json (HdrHistogram, 3 significant digits, ns).
//! - *ratio*: our percentile / cyclictest's same percentile (both in µs); ≤ 1.2 is the goal.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::run::Run;

/// The part of cyclictest's `--json` output the floor uses (rt-tests 2.x: `file_version` 1).
#[derive(Debug, Clone, Deserialize)]
pub struct CyclictestJson {
    /// Layout version of the file.
    pub file_version: u32,
    /// The command line (rt-tests writes the key with a trailing colon).
    #[serde(rename = "cmdline:")]
    pub cmdline: String,
    /// rt-tests version (key with a trailing colon).
    #[serde(rename = "rt_test_version:")]
    pub rt_test_version: String,
    /// When it started (local time, as cyclictest writes it).
    pub start_time: String,
    /// 0 when cyclictest ended normally.
    pub return_code: i32,
    /// The measuring threads by number.
    pub thread: BTreeMap<String, CyclictestThread>,
}

/// One measuring thread of cyclictest's JSON.
#[derive(Debug, Clone, Deserialize)]
pub struct CyclictestThread {
    /// Count per latency bucket (key: whole µs).
    pub histogram: BTreeMap<String, u64>,
    /// Cycles measured.
    pub cycles: u64,
    /// Smallest latency, µs.
    pub min: u64,
    /// Largest latency, µs.
    pub max: u64,
    /// Mean latency, µs.
    pub avg: f64,
    /// The CPU it ran on.
    pub cpu: i64,
}

/// A latency distribution in whole-µs buckets.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Buckets {
    /// Count per bucket (µs).
    pub counts: BTreeMap<u64, u64>,
    /// All cycles, overflows included.
    pub total: u64,
    /// Largest latency seen, µs.
    pub max_us: u64,
}

impl Buckets {
    /// Adds a cyclictest thread's histogram.
    pub fn add(&mut self, t: &CyclictestThread) -> Result<()> {
        for (k, n) in &t.histogram {
            let b: u64 = k
                .parse()
                .with_context(|| format!("histogram bucket {k:?} is not a whole number"))?;
            *self.counts.entry(b).or_default() += n;
        }
        self.total += t.cycles;
        self.max_us = self.max_us.max(t.max);
        Ok(())
    }

    /// Percentile `q` (0 < q ≤ 1), µs; `None` above the histogram's range or when empty.
    pub fn percentile_us(&self, q: f64) -> Option<u64> {
        let need = (q * self.total as f64).ceil().max(1.0) as u64;
        let mut seen = 0;
        for (b, n) in &self.counts {
            seen += n;
            if seen >= need {
                return Some(*b);
            }
        }
        None
    }
}

/// Reads one cyclictest `--json` file into `into`; returns its command line.
pub fn read_json(path: &Path, into: &mut Buckets) -> Result<String> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let j: CyclictestJson =
        serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    if j.return_code != 0 {
        bail!("{}: cyclictest returned {}", path.display(), j.return_code);
    }
    for t in j.thread.values() {
        into.add(t).with_context(|| path.display().to_string())?;
    }
    Ok(format!("{} (rt-tests {})", j.cmdline, j.rt_test_version))
}

/// One line of the floor table: percentiles in µs.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// What was measured.
    pub what: String,
    /// Values.
    pub count: u64,
    /// p50, µs.
    pub p50_us: Option<f64>,
    /// p99, µs.
    pub p99_us: Option<f64>,
    /// max, µs.
    pub max_us: Option<f64>,
}

/// The floor of one run: cyclictest before + after, the plant and the probe, with ratios.
#[derive(Debug, Clone, Serialize)]
pub struct Floor {
    /// cyclictest's command lines.
    pub cyclictest_cmdlines: Vec<String>,
    /// cyclictest (before and after, added), the plant's wake lateness, the probe's.
    pub rows: Vec<Row>,
    /// Plant p50 / cyclictest p50, plant p99 / cyclictest p99, probe p50 / cyclictest p50,
    /// probe p99 / cyclictest p99.
    pub ratios: BTreeMap<String, Option<f64>>,
}

/// Builds the floor of the run in `dir` (report.json, cyclictest-before.json,
/// cyclictest-after.json; at least one of the two).
pub fn floor(dir: &Path) -> Result<Floor> {
    let run = Run::load(dir)?;
    let mut ct = Buckets::default();
    let mut cmdlines = Vec::new();
    for when in ["before", "after"] {
        let p = dir.join(format!("cyclictest-{when}.json"));
        if p.exists() {
            cmdlines.push(format!("{when}: {}", read_json(&p, &mut ct)?));
        }
    }
    if cmdlines.is_empty() {
        bail!(
            "{}: no cyclictest-before.json or cyclictest-after.json (run scripts/run.sh --cyclictest)",
            dir.display()
        );
    }
    let ns = |v: u64| Some(v as f64 / 1e3);
    let us = |v: Option<u64>| v.map(|x| x as f64);
    let mut rows = vec![Row {
        what: "cyclictest (before + after)".into(),
        count: ct.total,
        p50_us: us(ct.percentile_us(0.50)),
        p99_us: us(ct.percentile_us(0.99)),
        max_us: Some(ct.max_us as f64),
    }];
    for (what, name) in [
        ("plant wake lateness", "wake_lateness_ns"),
        ("probe wake lateness", "probe_wake_lateness_ns"),
    ] {
        if let Some(s) = run.summary(name) {
            rows.push(Row {
                what: what.into(),
                count: s.count,
                p50_us: ns(s.p50),
                p99_us: ns(s.p99),
                max_us: ns(s.max),
            });
        }
    }
    let ratio = |a: Option<f64>, b: Option<f64>| match (a, b) {
        (Some(a), Some(b)) if b > 0.0 => Some(a / b),
        _ => None,
    };
    let mut ratios = BTreeMap::new();
    for (i, key) in [(1, "plant"), (2, "probe")] {
        if let Some(r) = rows.get(i) {
            ratios.insert(format!("{key}_p50"), ratio(r.p50_us, rows[0].p50_us));
            ratios.insert(format!("{key}_p99"), ratio(r.p99_us, rows[0].p99_us));
        }
    }
    Ok(Floor {
        cyclictest_cmdlines: cmdlines,
        rows,
        ratios,
    })
}

impl Floor {
    /// floor.md: the table and the ratios.
    pub fn markdown(&self) -> String {
        let f = |v: Option<f64>| v.map_or("above range".to_string(), |x| format!("{x:.1} µs"));
        let mut s = String::new();
        let _ = writeln!(s, "| wake-up latency | count | p50 | p99 | max |");
        let _ = writeln!(s, "|---|---|---|---|---|");
        for r in &self.rows {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} |",
                r.what,
                r.count,
                f(r.p50_us),
                f(r.p99_us),
                f(r.max_us)
            );
        }
        let _ = writeln!(s);
        let _ = writeln!(
            s,
            "Ratios to cyclictest (goal ≤ 1.2): {}.",
            self.ratios
                .iter()
                .map(|(k, v)| format!("{k} {}", v.map_or("n/a".into(), |x| format!("{x:.2}"))))
                .collect::<Vec<_>>()
                .join(", ")
        );
        for c in &self.cyclictest_cmdlines {
            let _ = writeln!(s, "\ncyclictest {c}");
        }
        s
    }

    /// floor.json.
    pub fn json(&self) -> serde_json::Value {
        json!({
            "what": "wake-up latency: cyclictest (rt-tests, 1 µs buckets) on the plant's CPU before and after the loop, beside the plant's wake lateness and the probe of the same run (HdrHistogram); see analysis/src/floor.rs",
            "floor": self,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn thread(h: &[(u64, u64)], cycles: u64, max: u64) -> CyclictestThread {
        CyclictestThread {
            histogram: h.iter().map(|(b, n)| (b.to_string(), *n)).collect(),
            cycles,
            min: h[0].0,
            max,
            avg: 0.0,
            cpu: 0,
        }
    }

    #[test]
    fn percentiles_of_added_histograms_count_overflows() {
        let mut b = Buckets::default();
        b.add(&thread(&[(20, 50), (30, 45), (90, 4)], 100, 5000))
            .unwrap();
        // one overflow: 100 cycles, 99 in the histogram
        assert_eq!(b.percentile_us(0.5), Some(20));
        assert_eq!(b.percentile_us(0.95), Some(30));
        assert_eq!(b.percentile_us(0.99), Some(90));
        assert_eq!(
            b.percentile_us(1.0),
            None,
            "the overflow is above the range"
        );
        b.add(&thread(&[(10, 100)], 100, 10)).unwrap();
        assert_eq!(b.total, 200);
        assert_eq!(b.percentile_us(0.5), Some(10));
        assert_eq!(b.max_us, 5000);
    }

    #[test]
    fn cyclictest_json_is_read_with_its_odd_keys() {
        let text = r#"{"file_version": 1, "cmdline:": "cyclictest -m", "rt_test_version:": "2.40",
            "start_time": "x", "end_time": "y", "return_code": 0, "sysinfo": {}, "num_threads": 1,
            "resolution_in_ns": 0, "thread": {"0": {"histogram": {"13": 1, "20": 3}, "cycles": 4,
            "min": 13, "max": 20, "avg": 18.25, "cpu": 0, "node": 0}}}"#;
        let p = std::env::temp_dir().join(format!("ct-{}.json", std::process::id()));
        std::fs::write(&p, text).unwrap();
        let mut b = Buckets::default();
        let cmd = read_json(&p, &mut b).unwrap();
        assert!(
            cmd.contains("cyclictest -m") && cmd.contains("2.40"),
            "{cmd}"
        );
        assert_eq!((b.total, b.percentile_us(0.5)), (4, Some(20)));
        let _ = std::fs::remove_file(p);
    }
}
