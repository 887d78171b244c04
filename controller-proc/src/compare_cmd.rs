//! `controller-proc compare`: puts the two-process runs of several laws side by side
//! (`compare.json`, `compare.md`, plots), and, with `--scaling`, turns the criterion output of
//! `common/benches/scaling.rs` into `SCALING.md` and its plot.
//!
//! # Metrics (all read from the runs' `report.json` and interval logs)
//! Every time is CLOCK_MONOTONIC, in nanoseconds in the JSON, shown in ns/µs/ms in the tables:
//! - *compute time* (`compute_ns`): controller-side time inside the law's `step` for one
//!   sample, two `now()` calls around it (so it includes one timer read);
//! - *timer overhead*: median of 100 000 back-to-back `now()` pairs measured by the controller
//!   at start-up (`timer_overhead.controller.p50_ns` of each run);
//! - *net compute time* (`compute_net_ns`): compute time − timer overhead, floored at 0;
//! - *round trip* (`round_trip_ns`): plant's receive time of torque k − plant's publish time of
//!   state k (plant's clock);
//! - *state latency* (`state_latency_ns`): controller's receive time − plant's publish stamp;
//! - *wake lateness* (`wake_lateness_ns`): plant's actual wake-up − its scheduled absolute
//!   wake-up, per cycle;
//! - *probe wake lateness* (`probe_wake_lateness_ns`): the same for a thread of the plant
//!   process that does nothing else (a cyclictest-style probe at the same period, half a period
//!   out of phase): the machine's own floor;
//! - *ratio to ppid*: a law's percentile divided by `ppid`'s same percentile (same run set);
//! - *share of the period*: a compute percentile divided by the sample period, in %;
//! - tracking metrics (docs/CONTROL.md S7.4, from the plant's trace, e = r − y, sample time Ts): IAE
//!   = Ts·Σ|e|, max|e|, final e, 2 % settling time (s), t10 (s), effort = Ts·Σu², max|u|, Σ|Δu|;
//! - QP sweeps (`cgpc`): Hildreth dual sweeps per sample (a count), and the number of samples
//!   on which the sweeps stopped at the iteration limit.
//!
//! Distributions for the percentile plot and for the run-wide probe figure are rebuilt exactly
//! from the `.hlog` interval logs (every value of the run, 3 significant digits).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use clap::Args;
use common::LawKind;
use hdrhistogram::Histogram;
use plotters::coord::Shift;
use plotters::prelude::*;
use runtime::cli::UsageError;
use runtime::hist::Summary;
use runtime::report::human_ns;
use serde_json::{Value, json};

/// Flags of `compare`.
#[derive(Debug, Args)]
pub struct CompareCmd {
    /// Output directory: compare.json, compare.md and the plots (SVG and PNG) go here; with
    /// --scaling, SCALING.md goes here and the plot into --img-dir.
    #[arg(long)]
    out: PathBuf,
    /// Run directories to compare (each with report.json, trace.csv and the .hlog files of one
    /// law, written by scripts/run.sh); one run per law.
    #[arg(value_name = "RUN_DIR")]
    runs: Vec<PathBuf>,
    /// Extra run directories used for the Fig. 2/Fig. 3 plots only (ppid and gpc on the
    /// scenario the compared runs did not use). Repeatable.
    #[arg(long = "figure-run", value_name = "RUN_DIR")]
    figure_runs: Vec<PathBuf>,
    /// Seconds of each trace shown in fig2_ramp and fig3_step (the paper shows 10 s).
    #[arg(long, default_value_t = 10.0)]
    figure_seconds: f64,
    /// Output of `cyclictest -q` run at the same interval, shown beside the project's probe.
    #[arg(long, value_name = "FILE")]
    cyclictest: Option<PathBuf>,
    /// Scaling mode: the criterion output directory (target/criterion) of the `scaling` bench.
    #[arg(long, value_name = "CRITERION_DIR")]
    scaling: Option<PathBuf>,
    /// Scaling mode: the JSON the bench wrote to $SCALING_META (default
    /// CRITERION_DIR/scaling_meta.json).
    #[arg(long, value_name = "FILE")]
    scaling_meta: Option<PathBuf>,
    /// Scaling mode: directory of scaling.svg/scaling.png (default OUT/img).
    #[arg(long, value_name = "DIR")]
    img_dir: Option<PathBuf>,
    /// Scaling mode: the command line shown in SCALING.md as the one that reproduces it.
    #[arg(long, default_value = "scripts/scaling.sh")]
    command: String,
}

impl CompareCmd {
    /// Runs the command.
    pub fn run(self) -> Result<()> {
        if !(self.figure_seconds.is_finite() && self.figure_seconds > 0.0) {
            return Err(UsageError(format!(
                "--figure-seconds {}: must be > 0",
                self.figure_seconds
            ))
            .into());
        }
        if let Some(dir) = &self.scaling {
            let meta = self
                .scaling_meta
                .clone()
                .unwrap_or_else(|| dir.join("scaling_meta.json"));
            let img = self.img_dir.clone().unwrap_or_else(|| self.out.join("img"));
            return scaling::run(dir, &meta, &self.out, &img, &self.command);
        }
        if self.runs.is_empty() {
            return Err(UsageError(
                "compare needs at least one RUN_DIR (or --scaling CRITERION_DIR)".into(),
            )
            .into());
        }
        runtime::report::prepare_out_dir(&self.out)?;
        let runs = self
            .runs
            .iter()
            .map(|d| Run::load(d))
            .collect::<Result<Vec<_>>>()?;
        let figure_runs = self
            .figure_runs
            .iter()
            .map(|d| Run::load(d))
            .collect::<Result<Vec<_>>>()?;
        let cyclictest = match &self.cyclictest {
            Some(p) => Some(cyclictest::parse(
                &std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?,
            )),
            None => None,
        };
        let cmp = Comparison::new(runs, cyclictest)?;
        let doc = cmp.json();
        runtime::report::write_json(&self.out.join("compare.json"), &doc)?;
        let mut md = cmp.markdown();
        let font = plot::register_font();
        match &font {
            Ok(path) => {
                let mut figs = Vec::new();
                plot::percentiles(&cmp, &self.out)?;
                figs.push("compute_percentiles");
                for (scenario, stem, fig) in [
                    ("ramp", "fig2_ramp", "Fig. 2"),
                    ("step", "fig3_step", "Fig. 3"),
                ] {
                    let traces =
                        figures::traces(&cmp, &figure_runs, scenario, self.figure_seconds)?;
                    plot::figure(&traces, scenario, fig, &self.out.join(stem))?;
                    figs.push(stem);
                }
                let _ = writeln!(
                    md,
                    "\nPlots (SVG and PNG, text in {}): {}.",
                    path.display(),
                    figs.iter()
                        .map(|f| format!("[`{f}.svg`]({f}.svg)"))
                        .collect::<Vec<_>>()
                        .join(", ")
                );
            }
            Err(e) => {
                eprintln!("controller-proc compare: warning: no plots: {e:#}");
                let _ = writeln!(md, "\nNo plots: {e:#}.");
            }
        }
        std::fs::write(self.out.join("compare.md"), &md)
            .with_context(|| format!("writing {}/compare.md", self.out.display()))?;
        print!("{md}");
        eprintln!(
            "controller-proc compare: wrote compare.json, compare.md{} to {}",
            if font.is_ok() { " and the plots" } else { "" },
            self.out.display()
        );
        Ok(())
    }
}

/// One run directory, read.
#[derive(Debug, Clone)]
struct Run {
    /// The directory.
    dir: PathBuf,
    /// Its report.json.
    report: Value,
    /// The law it ran.
    law: LawKind,
    /// The scenario name.
    scenario: String,
    /// The model name.
    model: String,
    /// Sample period, ns.
    period_ns: u64,
}

impl Run {
    /// Reads `dir/report.json`.
    fn load(dir: &Path) -> Result<Self> {
        let path = dir.join("report.json");
        let text = std::fs::read_to_string(&path).with_context(|| {
            format!(
                "reading {} (is {} a run directory of scripts/run.sh?)",
                path.display(),
                dir.display()
            )
        })?;
        let report: Value =
            serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
        let name = report["law"].as_str().unwrap_or("?");
        let law = LawKind::from_name(name)
            .ok_or_else(|| anyhow!("{}: unknown law {name:?}", path.display()))?;
        Ok(Self {
            dir: dir.to_path_buf(),
            law,
            scenario: report["scenario"].as_str().unwrap_or("?").to_string(),
            model: report["model"].as_str().unwrap_or("?").to_string(),
            period_ns: report["period_ns"].as_u64().unwrap_or(0),
            report,
        })
    }

    /// A histogram summary of report.json (`histograms.<name>`), if present.
    fn summary(&self, name: &str) -> Option<Summary> {
        serde_json::from_value(self.report["histograms"][name].clone()).ok()
    }

    /// `compute_net_ns` of report.json.
    fn compute_net(&self) -> Option<Summary> {
        serde_json::from_value(self.report["compute_net_ns"].clone()).ok()
    }

    /// A counter of report.json (0 when absent).
    fn count(&self, key: &str) -> u64 {
        self.report[key].as_u64().unwrap_or(0)
    }

    /// The controller's timer overhead (median of a now() pair), ns.
    fn timer_overhead_ns(&self) -> u64 {
        self.report["timer_overhead"]["controller"]["p50_ns"]
            .as_u64()
            .unwrap_or(0)
    }

    /// The whole distribution of `name` from `name.hlog`.
    fn histogram(&self, name: &str) -> Result<Histogram<u64>> {
        hlog::read(&self.dir.join(format!("{name}.hlog")), name)
    }
}

/// Reading the `.hlog` interval logs the runtime writes.
mod hlog {
    use super::*;

    /// An empty histogram with the runtime's range (1 ns .. 60 s, 3 digits).
    pub fn empty() -> Histogram<u64> {
        Histogram::new_with_bounds(
            runtime::hist::LOWEST_NS,
            runtime::hist::HIGHEST_NS,
            runtime::hist::SIGFIG,
        )
        .expect("valid bounds")
    }

    /// Adds every interval tagged `tag` (or untagged) of the interval log at `path`
    /// ([`runtime::hist::read_hlog_total`]).
    pub fn read(path: &Path, tag: &str) -> Result<Histogram<u64>> {
        runtime::hist::read_hlog_total(path, tag)
    }

    /// The summary of `h`, as the runtime computes it.
    pub fn summary(h: &Histogram<u64>) -> Summary {
        Summary::of(h)
    }
}

/// Parsing `cyclictest -q` output.
mod cyclictest {
    use super::*;

    /// One thread's line `T: 0 (pid) P:80 I:100000 C: 60 Min: 30 Act: 40 Avg: 45 Max: 100`
    /// (µs), as numbers.
    pub fn parse(text: &str) -> Value {
        let mut threads = Vec::new();
        for line in text.lines().filter(|l| l.trim_start().starts_with("T:")) {
            let mut o = serde_json::Map::new();
            let toks: Vec<&str> = line.split_whitespace().collect();
            for (i, t) in toks.iter().enumerate() {
                let (key, inline) = match t.split_once(':') {
                    Some((k, v)) => (k, v),
                    None => continue,
                };
                let val = if inline.is_empty() {
                    toks.get(i + 1).copied().unwrap_or("")
                } else {
                    inline
                };
                if let Ok(v) = val.parse::<f64>() {
                    let name = match key {
                        "T" => "thread",
                        "P" => "priority",
                        "I" => "interval_us",
                        "C" => "cycles",
                        "Min" => "min_us",
                        "Act" => "last_us",
                        "Avg" => "avg_us",
                        "Max" => "max_us",
                        _ => continue,
                    };
                    o.insert(name.into(), json!(v));
                }
            }
            threads.push(Value::Object(o));
        }
        json!({ "tool": "cyclictest -q (rt-tests); wake-up latency in µs", "threads": threads })
    }
}

/// The measured facts of one law's run, as compared.
#[derive(Debug, Clone)]
struct LawRow {
    /// The run.
    run: Run,
    /// compute_ns of the run (summary of report.json).
    compute: Summary,
    /// compute_net_ns of the run.
    compute_net: Summary,
    /// compute_ns rebuilt from the interval log (the whole distribution).
    compute_hist: Histogram<u64>,
    /// round_trip_ns.
    round_trip: Option<Summary>,
    /// state_latency_ns.
    state_latency: Option<Summary>,
    /// wake_lateness_ns (the plant, i.e. the system).
    wake: Option<Summary>,
    /// probe_wake_lateness_ns (the machine's floor, same run).
    probe: Option<Summary>,
}

/// All runs of one comparison.
#[derive(Debug)]
struct Comparison {
    /// One row per law, in [`LawKind::ALL`] order.
    rows: Vec<LawRow>,
    /// The probe's wake lateness over all runs (the machine's floor during the comparison).
    probe_all: Option<(Summary, Histogram<u64>)>,
    /// The plant's wake lateness over all runs.
    wake_all: Option<Summary>,
    /// Parsed cyclictest output, if given.
    cyclictest: Option<Value>,
    /// Inconsistencies between the runs (different model, scenario, period, cycles).
    warnings: Vec<String>,
}

impl Comparison {
    /// Checks the runs and reads their distributions.
    fn new(runs: Vec<Run>, cyclictest: Option<Value>) -> Result<Self> {
        let mut by_law: BTreeMap<u32, Run> = BTreeMap::new();
        for r in runs {
            if let Some(prev) = by_law.get(&r.law.code()) {
                bail!(
                    "two runs of law {}: {} and {} (give one run per law)",
                    r.law,
                    prev.dir.display(),
                    r.dir.display()
                );
            }
            by_law.insert(r.law.code(), r);
        }
        let mut warnings = Vec::new();
        let first = by_law.values().next().expect("at least one run").clone();
        for r in by_law.values() {
            for (what, a, b) in [
                ("model", &r.model, &first.model),
                ("scenario", &r.scenario, &first.scenario),
            ] {
                if a != b {
                    warnings.push(format!("{} ran {what} {a}, {} ran {b}", r.law, first.law));
                }
            }
            if r.period_ns != first.period_ns {
                warnings.push(format!(
                    "{} ran at a period of {} ns, {} at {} ns",
                    r.law, r.period_ns, first.law, first.period_ns
                ));
            }
            if r.count("cycles") != first.count("cycles") {
                warnings.push(format!(
                    "{} ran {} cycles, {} ran {}",
                    r.law,
                    r.count("cycles"),
                    first.law,
                    first.count("cycles")
                ));
            }
            if r.report["interrupted"].as_bool() == Some(true) {
                warnings.push(format!("the {} run was interrupted", r.law));
            }
        }
        let mut rows = Vec::new();
        let mut probe_hist = hlog::empty();
        let mut wake_hist = hlog::empty();
        let (mut have_probe, mut have_wake) = (true, true);
        for run in by_law.into_values() {
            let compute = run
                .summary("compute_ns")
                .ok_or_else(|| anyhow!("{}: report.json has no compute_ns", run.dir.display()))?;
            let compute_net = run.compute_net().unwrap_or(compute);
            let compute_hist = run.histogram("compute_ns")?;
            match run.histogram("probe_wake_lateness_ns") {
                Ok(h) => probe_hist.add(&h).map_err(|e| anyhow!("{e:?}"))?,
                Err(_) => have_probe = false,
            }
            match run.histogram("wake_lateness_ns") {
                Ok(h) => wake_hist.add(&h).map_err(|e| anyhow!("{e:?}"))?,
                Err(_) => have_wake = false,
            }
            let nonempty = |name: &str| run.summary(name).filter(|s| s.count > 0);
            rows.push(LawRow {
                compute,
                compute_net,
                compute_hist,
                round_trip: nonempty("round_trip_ns"),
                state_latency: nonempty("state_latency_ns"),
                wake: nonempty("wake_lateness_ns"),
                probe: nonempty("probe_wake_lateness_ns"),
                run,
            });
        }
        Ok(Self {
            rows,
            probe_all: (have_probe && !probe_hist.is_empty())
                .then(|| (hlog::summary(&probe_hist), probe_hist)),
            wake_all: (have_wake && !wake_hist.is_empty()).then(|| hlog::summary(&wake_hist)),
            cyclictest,
            warnings,
        })
    }

    /// The first run (for the run-wide facts: model, scenario, period, machine).
    fn first(&self) -> &Run {
        &self.rows[0].run
    }

    /// The `ppid` row, if `ppid` was run.
    fn ppid(&self) -> Option<&LawRow> {
        self.rows.iter().find(|r| r.run.law == LawKind::Ppid)
    }

    /// Sample period, ns.
    fn period_ns(&self) -> u64 {
        self.first().period_ns
    }

    /// `a / b` when b > 0.
    fn ratio(a: f64, b: f64) -> Option<f64> {
        (b > 0.0).then(|| a / b)
    }

    /// The timer overheads of the runs: (median, min, max), ns.
    fn overhead(&self) -> (u64, u64, u64) {
        let mut v: Vec<u64> = self
            .rows
            .iter()
            .map(|r| r.run.timer_overhead_ns())
            .collect();
        v.sort_unstable();
        (v[v.len() / 2], v[0], v[v.len() - 1])
    }

    /// compare.json.
    fn json(&self) -> Value {
        let period = self.period_ns() as f64;
        let ppid = self.ppid();
        let mut laws = serde_json::Map::new();
        for r in &self.rows {
            let rep = &r.run.report;
            let ratio = |f: fn(&Summary) -> u64, net: bool| {
                ppid.and_then(|p| {
                    let (a, b) = if net {
                        (f(&r.compute_net), f(&p.compute_net))
                    } else {
                        (f(&r.compute), f(&p.compute))
                    };
                    Self::ratio(a as f64, b as f64)
                })
            };
            let mut o = json!({
                "run_dir": r.run.dir.display().to_string(),
                "cycles": r.run.count("cycles"),
                "compute_ns": r.compute,
                "compute_net_ns": r.compute_net,
                "timer_overhead_ns": r.run.timer_overhead_ns(),
                "ratio_to_ppid": {
                    "p50": ratio(|s| s.p50, false),
                    "p99": ratio(|s| s.p99, false),
                    "p999": ratio(|s| s.p999, false),
                    "p50_net": ratio(|s| s.p50, true),
                    "p99_net": ratio(|s| s.p99, true),
                },
                "compute_percent_of_period": {
                    "p50": 100.0 * r.compute.p50 as f64 / period,
                    "p99": 100.0 * r.compute.p99 as f64 / period,
                    "max": 100.0 * r.compute.max as f64 / period,
                },
                "round_trip_ns": r.round_trip,
                "state_latency_ns": r.state_latency,
                "wake_lateness_ns": r.wake,
                "probe_wake_lateness_ns": r.probe,
                "torque_latency_ns": rep["histograms"]["torque_latency_ns"],
                "period_jitter_ns": rep["histograms"]["period_jitter_ns"],
                "deadline_misses": r.run.count("deadline_misses"),
                "lost_samples": r.run.count("lost_samples"),
                "rejected_samples": r.run.count("rejected_samples"),
                "safe_torque_cycles": r.run.count("safe_torque_cycles"),
                "controller_cpu_percent": rep["cpu_percent"]["controller"],
                "metrics": rep["metrics"],
                "x0": rep["processes"]["plant"]["info"]["x0"],
                "law_rehearsal": rep["processes"]["controller"]["info"]["law_rehearsal"],
                "law_rehearsals": rep["processes"]["controller"]["counters"]["law_rehearsals"],
                "law_rehearsals_skipped":
                    rep["processes"]["controller"]["counters"]["law_rehearsals_skipped"],
                "rt_thread": rep["rt_thread"],
            });
            if r.run.law == LawKind::Cgpc {
                o["qp"] = json!({
                    "sweeps": rep["qp"]["sweeps"],
                    "limit_hits": rep["qp"]["limit_hits"],
                    "max_iter": rep["qp"]["max_iter"],
                    "tol": rep["qp"]["tol"],
                    "limits": rep["processes"]["controller"]["info"]["limits"],
                });
            }
            laws.insert(r.run.law.name().to_string(), o);
        }
        let f = self.first();
        let (oh50, ohmin, ohmax) = self.overhead();
        json!({
            "what": "two-process runs of each law (scripts/run.sh), compared; see the doc \
                     comments of controller-proc/src/compare_cmd.rs for every metric",
            "laws": laws,
            "law_order": self.rows.iter().map(|r| r.run.law.name()).collect::<Vec<_>>(),
            "cycles": f.count("cycles"),
            "model": f.model,
            "scenario": f.scenario,
            "plant": f.report["plant"],
            "period_ns": f.period_ns,
            "wake_mode": f.report["wake_mode"],
            "law_rehearsal": f.report["processes"]["controller"]["info"]["law_rehearsal"],
            "rt": f.report["rt"],
            "machine": f.report["machine"],
            "timer_overhead": {
                "what": "controller's median now() pair at start-up, ns; median, min and max \
                         over the runs",
                "p50_ns": oh50, "min_ns": ohmin, "max_ns": ohmax,
            },
            "probe_wake_lateness_ns": self.probe_all.as_ref().map(|p| p.0),
            "wake_lateness_ns": self.wake_all,
            "cyclictest": self.cyclictest,
            "warnings": self.warnings,
            "verdict": self.verdict(),
        })
    }

    /// compare.md: the tables and the generated verdict.
    fn markdown(&self) -> String {
        let f = self.first();
        let mut s = String::new();
        let m = &f.report["machine"];
        let _ = writeln!(
            s,
            "# Compute cost of the control laws in the two-process loop\n\n\
             Model `{}` ({} plant), scenario `{}`, period {}, {} cycles per law, wake mode `{}`. \
             Machine: {}, kernel {} ({}), {} CPUs. Plant on CPU {}, controller on CPU {}, \
             {} {} / {} {}.\n",
            f.model,
            f.report["plant"].as_str().unwrap_or("?"),
            f.scenario,
            human_ns(f.period_ns as f64),
            f.count("cycles"),
            f.report["wake_mode"].as_str().unwrap_or("?"),
            m["cpu_model"].as_str().unwrap_or("?"),
            m["kernel"].as_str().unwrap_or("?"),
            m["preemption"].as_str().unwrap_or("?"),
            m["cpus"],
            f.report["rt"]["plant"]["cpu"],
            f.report["rt"]["controller"]["cpu"],
            f.report["rt"]["plant"]["policy"].as_str().unwrap_or("?"),
            f.report["rt"]["plant"]["priority"],
            f.report["rt"]["controller"]["policy"]
                .as_str()
                .unwrap_or("?"),
            f.report["rt"]["controller"]["priority"],
        );
        for w in &self.warnings {
            let _ = writeln!(s, "> warning: {w}\n");
        }
        let _ = writeln!(
            s,
            "{}\n",
            match f.report["processes"]["controller"]["info"]["law_rehearsal"].as_bool() {
                Some(true) => {
                    "Law rehearsal on: the controller ran each step's computation once on the \
                     plant's rehearsal sample shortly before the real sample (the law's state left \
                     untouched), so compute is the cost of a step with warm caches."
                }
                Some(false) => {
                    "Law rehearsal off (`--no-law-rehearsal`): each step runs after the controller \
                     idled for a period, so compute is the cold-cache cost."
                }
                None => "Law rehearsal: not recorded (runs older than the option).",
            }
        );
        let ppid = self.ppid();
        let _ = writeln!(
            s,
            "Compute = time inside the law's `step` (controller, CLOCK_MONOTONIC, one timer read \
             included); net = minus the timer overhead. Ratios are to `ppid`'s same percentile. \
             IAE = Ts·Σ|r − y| and max|u| from the plant's trace; round trip = plant's receive \
             of torque k − its publish of state k.\n"
        );
        let _ = writeln!(
            s,
            "| law | compute p50 | p99 | p99.9 | max | ×ppid p50 | ×ppid p99 | net p50 | net p99 \
             | IAE | max\\|u\\| | round trip p50 | misses | lost |"
        );
        let _ = writeln!(
            s,
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
        );
        for r in &self.rows {
            let rat = |a: u64, b: Option<u64>| {
                b.and_then(|b| Self::ratio(a as f64, b as f64))
                    .map_or("–".into(), |x| format!("{x:.2}×"))
            };
            let met = &r.run.report["metrics"];
            let _ = writeln!(
                s,
                "| `{}` | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                r.run.law,
                human_ns(r.compute.p50 as f64),
                human_ns(r.compute.p99 as f64),
                human_ns(r.compute.p999 as f64),
                human_ns(r.compute.max as f64),
                rat(r.compute.p50, ppid.map(|p| p.compute.p50)),
                rat(r.compute.p99, ppid.map(|p| p.compute.p99)),
                human_ns(r.compute_net.p50 as f64),
                human_ns(r.compute_net.p99 as f64),
                met["iae"]
                    .as_f64()
                    .map_or("–".into(), |v| format!("{v:.4}")),
                met["max_abs_u"]
                    .as_f64()
                    .map_or("–".into(), |v| format!("{v:.3}")),
                r.round_trip.map_or("–".into(), |v| human_ns(v.p50 as f64)),
                r.run.count("deadline_misses"),
                r.run.count("lost_samples"),
            );
        }
        let (oh50, ohmin, ohmax) = self.overhead();
        let _ = writeln!(
            s,
            "\nTimer overhead (controller, median of 100 000 back-to-back `now()` pairs): {oh50} ns \
             (runs: {ohmin}–{ohmax} ns); it is subtracted in the net columns.\n"
        );
        // the system beside the machine
        let _ = writeln!(
            s,
            "## The machine's floor beside the system\n\n\
             Wake lateness = actual − scheduled absolute wake-up of the plant's loop (the \
             system); probe = the same for an idle thread of the plant process at the same \
             period (the machine's floor, same run).\n"
        );
        let _ = writeln!(
            s,
            "| law | wake lateness p50 | p99 | max | probe p50 | probe p99 | probe max | state \
             latency p50 | p99 |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
        let opt = |v: Option<Summary>, f: fn(&Summary) -> u64| {
            v.map_or("–".into(), |v| human_ns(f(&v) as f64))
        };
        for r in &self.rows {
            let _ = writeln!(
                s,
                "| `{}` | {} | {} | {} | {} | {} | {} | {} | {} |",
                r.run.law,
                opt(r.wake, |v| v.p50),
                opt(r.wake, |v| v.p99),
                opt(r.wake, |v| v.max),
                opt(r.probe, |v| v.p50),
                opt(r.probe, |v| v.p99),
                opt(r.probe, |v| v.max),
                opt(r.state_latency, |v| v.p50),
                opt(r.state_latency, |v| v.p99),
            );
        }
        if let (Some(w), Some((p, _))) = (self.wake_all, &self.probe_all) {
            let _ = writeln!(
                s,
                "| all runs | {} | {} | {} | {} | {} | {} | | |",
                human_ns(w.p50 as f64),
                human_ns(w.p99 as f64),
                human_ns(w.max as f64),
                human_ns(p.p50 as f64),
                human_ns(p.p99 as f64),
                human_ns(p.max as f64),
            );
        }
        if let Some(ct) = &self.cyclictest {
            for t in ct["threads"].as_array().into_iter().flatten() {
                let n = |k: &str| t[k].as_f64().map_or("?".into(), |v| format!("{v:.0}"));
                let _ = writeln!(
                    s,
                    "\ncyclictest (`-m -S -p80 -q`, thread {}, interval {} µs, {} cycles, run \
                     after the laws): min {} µs, avg {} µs, max {} µs.",
                    n("thread"),
                    n("interval_us"),
                    n("cycles"),
                    n("min_us"),
                    n("avg_us"),
                    n("max_us")
                );
            }
        }
        if let Some(c) = self.rows.iter().find(|r| r.run.law == LawKind::Cgpc) {
            let q = &c.run.report["qp"];
            let l = &c.run.report["processes"]["controller"]["info"]["limits"];
            let _ = writeln!(
                s,
                "\n## cgpc's QP\n\nHildreth sweeps per sample: p50 {}, p90 {}, p99 {}, max {}, \
                 mean {:.2}; the iteration limit ({} sweeps, tol {}) was hit on {} of {} samples. \
                 Limits: {} ≤ u ≤ {}, {} ≤ Δu ≤ {}.",
                q["sweeps"]["p50"],
                q["sweeps"]["p90"],
                q["sweeps"]["p99"],
                q["sweeps"]["max"],
                q["sweeps"]["mean"].as_f64().unwrap_or(0.0),
                q["max_iter"],
                q["tol"],
                q["limit_hits"],
                c.run.count("cycles"),
                l["umin"],
                l["umax"],
                l["dumin"],
                l["dumax"],
            );
        }
        let _ = writeln!(s, "\n## Verdict (generated from this run's numbers)\n");
        let _ = writeln!(s, "{}", self.verdict());
        s
    }

    /// The verdict paragraph, worded from the numbers of this comparison.
    fn verdict(&self) -> String {
        let period = self.period_ns() as f64;
        let mut s = String::new();
        let Some(ppid) = self.ppid() else {
            let _ = write!(
                s,
                "`ppid` was not among the runs, so no ratio to it can be given. "
            );
            return s;
        };
        let others: Vec<&LawRow> = self
            .rows
            .iter()
            .filter(|r| r.run.law != LawKind::Ppid)
            .collect();
        let Some(costliest) = others.iter().max_by_key(|r| r.compute.p50) else {
            let _ = write!(s, "Only `ppid` was run. ");
            return s;
        };
        let r50 = costliest.compute.p50 as f64 / ppid.compute.p50.max(1) as f64;
        let r99 = costliest.compute.p99 as f64 / ppid.compute.p99.max(1) as f64;
        let _ = write!(
            s,
            "The most expensive law by median is `{}`: its median step costs {:.1}× `ppid`'s \
             ({} vs {}; {:.1}× at p99: {} vs {}).",
            costliest.run.law,
            r50,
            human_ns(costliest.compute.p50 as f64),
            human_ns(ppid.compute.p50 as f64),
            r99,
            human_ns(costliest.compute.p99 as f64),
            human_ns(ppid.compute.p99 as f64),
        );
        if let Some(gpc) = self.rows.iter().find(|r| r.run.law == LawKind::Gpc) {
            let g = gpc.compute.p50 as f64 / ppid.compute.p50.max(1) as f64;
            let _ = write!(
                s,
                " The paper's GPC with observer (`gpc`) costs {:.1}× `ppid` at the median ({} vs {}).",
                g,
                human_ns(gpc.compute.p50 as f64),
                human_ns(ppid.compute.p50 as f64)
            );
        }
        let worst = self
            .rows
            .iter()
            .max_by_key(|r| r.compute.max)
            .expect("rows");
        let worst_p99 = self
            .rows
            .iter()
            .max_by_key(|r| r.compute.p99)
            .expect("rows");
        let _ = write!(
            s,
            " In absolute terms every law's p99 step is at most {} ({:.3} % of the {} period, \
             `{}`), and the slowest single step of any law was {} ({:.3} % of the period, `{}`).",
            human_ns(worst_p99.compute.p99 as f64),
            100.0 * worst_p99.compute.p99 as f64 / period,
            human_ns(period),
            worst_p99.run.law,
            human_ns(worst.compute.max as f64),
            100.0 * worst.compute.max as f64 / period,
            worst.run.law,
        );
        let mut below_floor = None;
        if let Some((p, _)) = &self.probe_all {
            let n_below = self.rows.iter().filter(|r| r.compute.p99 < p.p99).count();
            let n_below_p50 = self.rows.iter().filter(|r| r.compute.p99 < p.p50).count();
            below_floor = Some(n_below == self.rows.len());
            if n_below == self.rows.len() {
                let _ = write!(
                    s,
                    " Every law's p99 compute time is below the machine's own wake-up jitter \
                     floor (probe wake lateness over all runs: p50 {}, p99 {}, max {}){}.",
                    human_ns(p.p50 as f64),
                    human_ns(p.p99 as f64),
                    human_ns(p.max as f64),
                    if n_below_p50 == self.rows.len() {
                        ", even below its median"
                    } else {
                        ""
                    }
                );
            } else {
                let _ = write!(
                    s,
                    " {} of {} laws have a p99 compute time below the machine's wake-up jitter \
                     floor (probe p99 {}); the others are above it.",
                    n_below,
                    self.rows.len(),
                    human_ns(p.p99 as f64)
                );
            }
        }
        let rt_share: Vec<f64> = self
            .rows
            .iter()
            .filter_map(|r| {
                r.round_trip
                    .map(|rt| 100.0 * r.compute.p50 as f64 / rt.p50.max(1) as f64)
            })
            .collect();
        if !rt_share.is_empty() {
            let lo = rt_share.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = rt_share.iter().copied().fold(0.0, f64::max);
            let _ = write!(
                s,
                " The median compute is {lo:.0}–{hi:.0} % of the median round trip; the rest is \
                 transport and wake-up."
            );
        }
        let misses: u64 = self
            .rows
            .iter()
            .map(|r| r.run.count("deadline_misses"))
            .sum();
        let lost: u64 = self.rows.iter().map(|r| r.run.count("lost_samples")).sum();
        if misses == 0 && lost == 0 {
            let _ = write!(s, " No law missed a torque deadline or lost a sample.");
        } else {
            let who: Vec<String> = self
                .rows
                .iter()
                .filter(|r| r.run.count("deadline_misses") + r.run.count("lost_samples") > 0)
                .map(|r| {
                    format!(
                        "`{}` {} missed / {} lost",
                        r.run.law,
                        r.run.count("deadline_misses"),
                        r.run.count("lost_samples")
                    )
                })
                .collect();
            let _ = write!(s, " Deadline misses or lost samples: {}.", who.join(", "));
            // can the law's own compute time explain them?
            for r in self
                .rows
                .iter()
                .filter(|r| r.run.count("deadline_misses") + r.run.count("lost_samples") > 0)
            {
                let deadline = r.run.report["torque_deadline_ns"]
                    .as_f64()
                    .unwrap_or(period / 2.0);
                let share = 100.0 * r.compute.max as f64 / deadline.max(1.0);
                if share >= 50.0 {
                    let _ = write!(
                        s,
                        " `{}`'s slowest step ({}) is {share:.0} % of its torque deadline ({}): \
                         the law's own compute time can explain its misses.",
                        r.run.law,
                        human_ns(r.compute.max as f64),
                        human_ns(deadline)
                    );
                } else {
                    let _ = write!(
                        s,
                        " `{}`'s slowest step ({}) is only {share:.2} % of its torque deadline \
                         ({}): its misses are not caused by the law's compute time (see the \
                         run's logs{}).",
                        r.run.law,
                        human_ns(r.compute.max as f64),
                        human_ns(deadline),
                        if r.run.report["interrupted"].as_bool() == Some(true) {
                            "; the run was interrupted"
                        } else {
                            ""
                        }
                    );
                }
            }
        }
        if let Some(c) = self.rows.iter().find(|r| r.run.law == LawKind::Cgpc) {
            let q = &c.run.report["qp"];
            let max_sweeps = q["sweeps"]["max"].as_u64().unwrap_or(0);
            if max_sweeps == 0 {
                let _ = write!(
                    s,
                    " `cgpc`'s constraints never became active in this scenario (0 QP sweeps on \
                     every sample): its cost here is the unconstrained solve plus the feasibility \
                     check."
                );
            } else {
                let _ = write!(
                    s,
                    " `cgpc`'s QP swept up to {} times per sample (p99 {}) and hit its iteration \
                     limit {} times.",
                    max_sweeps, q["sweeps"]["p99"], q["limit_hits"]
                );
            }
        }
        // the claim
        let gpc_family: Vec<&LawRow> = self
            .rows
            .iter()
            .filter(|r| {
                matches!(
                    r.run.law,
                    LawKind::Gpc | LawKind::GpcState | LawKind::GpcOnline | LawKind::Cgpc
                )
            })
            .collect();
        let gpc_max_pct = gpc_family
            .iter()
            .map(|r| 100.0 * r.compute.p99 as f64 / period)
            .fold(0.0, f64::max);
        // misses of a GPC law whose own compute time could explain them (≥ 50 % of the deadline)
        let compute_misses: u64 = gpc_family
            .iter()
            .filter(|r| {
                let deadline = r.run.report["torque_deadline_ns"]
                    .as_f64()
                    .unwrap_or(period / 2.0);
                r.compute.max as f64 >= 0.5 * deadline
            })
            .map(|r| r.run.count("deadline_misses"))
            .sum();
        let _ = write!(
            s,
            "\n\nSo, on this run, the paper's claim that GPC \"needs a long execution time\" in real time "
        );
        if gpc_family.is_empty() {
            let _ = write!(s, "cannot be judged: no GPC law was run.");
        } else if gpc_max_pct >= 10.0 || compute_misses > 0 {
            let _ = write!(
                s,
                "holds at least in part: a GPC law's p99 step takes {gpc_max_pct:.2} % of the \
                 period, and {compute_misses} deadline misses of GPC laws came with steps of at \
                 least half the torque deadline."
            );
        } else if r50 >= 1.5 {
            let _ = write!(
                s,
                "holds only in relative terms: the GPC laws cost up to {r50:.1}× `ppid` per step \
                 at the median, but every GPC law's p99 step is at most {gpc_max_pct:.3} % of the \
                 period{}, so the difference does not matter at this period.",
                match below_floor {
                    Some(true) => " and below the machine's own wake-up jitter",
                    _ => "",
                }
            );
        } else {
            let _ = write!(
                s,
                "does not hold even in relative terms: the most expensive law costs only \
                 {r50:.1}× `ppid` per step ({gpc_max_pct:.3} % of the period at p99)."
            );
        }
        // tracking
        let iae = |r: &LawRow| r.run.report["metrics"]["iae"].as_f64();
        if let Some(best) = self
            .rows
            .iter()
            .filter(|r| iae(r).is_some())
            .min_by(|a, b| iae(a).unwrap_or(0.0).total_cmp(&iae(b).unwrap_or(0.0)))
        {
            let umax = |r: &LawRow| {
                r.run.report["metrics"]["max_abs_u"]
                    .as_f64()
                    .unwrap_or(f64::NAN)
            };
            let _ = write!(
                s,
                " Tracking (plant's trace): lowest IAE `{}` {:.4} (max|u| {:.3}); `ppid` IAE {:.4}, \
                 max|u| {:.3}",
                best.run.law,
                iae(best).unwrap_or(f64::NAN),
                umax(best),
                iae(ppid).unwrap_or(f64::NAN),
                umax(ppid)
            );
            if let Some(g) = self.rows.iter().find(|r| r.run.law == LawKind::Gpc) {
                let _ = write!(
                    s,
                    "; `gpc` IAE {:.4}, max|u| {:.3}",
                    iae(g).unwrap_or(f64::NAN),
                    umax(g)
                );
            }
            let _ = write!(s, ".");
        }
        let unsettled: Vec<String> = self
            .rows
            .iter()
            .filter(|r| r.run.report["metrics"]["settling_time_2pct"].is_null())
            .map(|r| {
                format!(
                    "`{}` (max|e| {:.3}, final e {:.3})",
                    r.run.law,
                    r.run.report["metrics"]["max_abs_e"]
                        .as_f64()
                        .unwrap_or(f64::NAN),
                    r.run.report["metrics"]["final_e"]
                        .as_f64()
                        .unwrap_or(f64::NAN)
                )
            })
            .collect();
        if !unsettled.is_empty() {
            let _ = write!(
                s,
                " Never settled to within 2 % of the reference: {}.",
                unsettled.join(", ")
            );
        }
        s
    }
}

/// The traces of Fig. 2 and Fig. 3.
mod figures {
    use super::*;
    use common::sim::simulate;
    use common::{Design, DesignParams, LawConfig, ModelKind, PlantKind, PlantParams, Scenario};

    /// One law's trace for a figure: time (s), r, y, u, and where it came from.
    #[derive(Debug, Clone)]
    pub struct Trace {
        /// The law.
        pub law: LawKind,
        /// t, s.
        pub t: Vec<f64>,
        /// Reference.
        pub r: Vec<f64>,
        /// Output.
        pub y: Vec<f64>,
        /// Torque.
        pub u: Vec<f64>,
        /// "two-process run DIR" or "offline simulation".
        pub source: String,
        /// Short form for the title: "comparison run", "extra run" or "offline simulation".
        pub kind: &'static str,
        /// Length of the whole run, s (the figure may show less).
        pub run_s: f64,
        /// Two-process: the run's report.json.
        pub report: Option<Value>,
    }

    /// Reads t, r, y, u of `dir/trace.csv`, the first `seconds`.
    fn read_trace(run: &Run, seconds: f64, kind: &'static str) -> Result<Trace> {
        let path = run.dir.join("trace.csv");
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {}", path.display()))?;
        let mut lines = text
            .lines()
            .filter(|l| !l.starts_with('#') && !l.is_empty());
        let header: Vec<&str> = lines
            .next()
            .ok_or_else(|| anyhow!("{}: empty", path.display()))?
            .split(',')
            .collect();
        let col = |name: &str| {
            header
                .iter()
                .position(|h| *h == name)
                .ok_or_else(|| anyhow!("{}: no column {name}", path.display()))
        };
        let (ct, cr, cy, cu) = (col("t")?, col("r")?, col("y")?, col("u")?);
        let mut tr = Trace {
            law: run.law,
            t: vec![],
            r: vec![],
            y: vec![],
            u: vec![],
            source: format!("two-process run {}", run.dir.display()),
            kind,
            run_s: run.count("cycles") as f64 * run.period_ns as f64 / 1e9,
            report: Some(run.report.clone()),
        };
        for (n, l) in lines.enumerate() {
            let v: Vec<f64> = l
                .split(',')
                .map(|x| x.parse::<f64>())
                .collect::<Result<_, _>>()
                .with_context(|| format!("{}:{}", path.display(), n + 2))?;
            if v[ct] > seconds + 1e-9 {
                break;
            }
            tr.t.push(v[ct]);
            tr.r.push(v[cr]);
            tr.y.push(v[cy]);
            tr.u.push(v[cu]);
        }
        Ok(tr)
    }

    /// The offline S7 simulation of `law` on the comparison's model and period (paper design,
    /// nonlinear plant, x(0) = the runs' x0 or rest) — used only when no run was given.
    fn simulated(cmp: &Comparison, law: LawKind, scenario: &str, seconds: f64) -> Result<Trace> {
        let f = cmp.first();
        let model = ModelKind::from_name(&f.model).unwrap_or(ModelKind::Inverted);
        let ts = f.period_ns as f64 / 1e9;
        let d = Design::new(DesignParams::paper_defaults(PlantParams::new(
            model, 2.5, ts,
        )?))?;
        let sc = Scenario::from_name(scenario, None, None)
            .ok_or_else(|| anyhow!("unknown scenario {scenario}"))??;
        let x0 = f.report["processes"]["plant"]["info"]["x0"]
            .as_array()
            .map(|a| {
                [
                    a.first().and_then(Value::as_f64).unwrap_or(0.0),
                    a.get(1).and_then(Value::as_f64).unwrap_or(0.0),
                ]
            })
            .unwrap_or([0.0, 0.0]);
        let mut l = common::laws::build(law, &d, &LawConfig::default())?;
        let n = (seconds / ts).round() as u64 + 1;
        let recs = simulate(d.params.plant, PlantKind::Nonlinear, l.as_mut(), &sc, n, x0);
        Ok(Trace {
            law,
            t: recs.iter().map(|r| r.t).collect(),
            r: recs.iter().map(|r| r.r).collect(),
            y: recs.iter().map(|r| r.y).collect(),
            u: recs.iter().map(|r| r.u).collect(),
            source: "offline simulation (controller-proc simulate)".into(),
            kind: "offline simulation",
            run_s: seconds,
            report: None,
        })
    }

    /// `ppid` and `gpc` on `scenario`: from the compared runs, else from `extra`, else
    /// simulated offline (with a warning).
    pub fn traces(
        cmp: &Comparison,
        extra: &[Run],
        scenario: &str,
        seconds: f64,
    ) -> Result<Vec<Trace>> {
        let mut out = Vec::new();
        for law in [LawKind::Ppid, LawKind::Gpc] {
            let main = cmp
                .rows
                .iter()
                .map(|r| &r.run)
                .find(|r| r.law == law && r.scenario == scenario);
            let found = main.map(|r| (r, "the comparison's run")).or_else(|| {
                extra
                    .iter()
                    .find(|r| r.law == law && r.scenario == scenario)
                    .map(|r| (r, "a short extra run"))
            });
            out.push(match found {
                Some((run, kind)) => read_trace(run, seconds, kind)?,
                None => {
                    eprintln!(
                        "controller-proc compare: warning: no two-process run of {law} on \
                         {scenario}: its curve in the figure is an offline simulation"
                    );
                    simulated(cmp, law, scenario, seconds)?
                }
            });
        }
        Ok(out)
    }
}

/// The plots (plotters; SVG and PNG of each).
mod plot {
    use super::*;
    use std::sync::OnceLock;

    /// Font files tried, in order, after $PENDULUM_FONT (Debian: fonts-dejavu-core).
    const FONT_CANDIDATES: [&str; 4] = [
        "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
        "/usr/share/fonts/TTF/DejaVuSans.ttf",
        "/usr/share/fonts/dejavu/DejaVuSans.ttf",
        "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    ];

    /// Colours of the laws, in [`LawKind::ALL`] order.
    const COLORS: [RGBColor; 7] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
    ];

    /// The colour of a law.
    pub fn color(law: LawKind) -> RGBColor {
        COLORS[(law.code() as usize - 1) % COLORS.len()]
    }

    /// Registers a TrueType font as plotters' "sans-serif" (once); returns its path.
    pub fn register_font() -> Result<PathBuf> {
        static FONT: OnceLock<Result<PathBuf, String>> = OnceLock::new();
        FONT.get_or_init(|| {
            let mut tried = Vec::new();
            let env = std::env::var_os("PENDULUM_FONT").map(PathBuf::from);
            for p in env
                .into_iter()
                .chain(FONT_CANDIDATES.iter().map(PathBuf::from))
            {
                if let Ok(bytes) = std::fs::read(&p) {
                    let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                    if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
                        .is_ok()
                    {
                        return Ok(p);
                    }
                }
                tried.push(p.display().to_string());
            }
            Err(format!(
                "no usable TrueType font (tried $PENDULUM_FONT and {}): install Debian's \
                 fonts-dejavu-core or set PENDULUM_FONT to a .ttf file",
                tried.join(", ")
            ))
        })
        .clone()
        .map_err(|e| anyhow!(e))
    }

    /// Converts a plotters error.
    pub fn pe<T, E: std::fmt::Debug>(r: Result<T, E>) -> Result<T> {
        r.map_err(|e| anyhow!("drawing: {e:?}"))
    }

    /// The legend box every plot uses: at `pos`, on a translucent white ground, framed.
    pub fn legend<'a, DB: DrawingBackend + 'a, CT: plotters::coord::CoordTranslate>(
        chart: &mut ChartContext<'a, DB, CT>,
        pos: SeriesLabelPosition,
        font_size: u32,
    ) -> Result<()> {
        pe(chart
            .configure_series_labels()
            .position(pos)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", font_size))
            .draw())
    }

    /// Draws with `$f(&root, $data)` into `$stem.svg` and `$stem.png` of size `$size`.
    macro_rules! both {
        ($stem:expr, $size:expr, $f:path, $data:expr) => {{
            let stem: &Path = $stem;
            let svg = stem.with_extension("svg");
            let png = stem.with_extension("png");
            {
                let root = SVGBackend::new(&svg, $size).into_drawing_area();
                $f(&root, $data)?;
                crate::compare_cmd::plot::pe(root.present())
                    .with_context(|| format!("writing {}", svg.display()))?;
            }
            {
                let root = BitMapBackend::new(&png, $size).into_drawing_area();
                $f(&root, $data)?;
                crate::compare_cmd::plot::pe(root.present())
                    .with_context(|| format!("writing {}", png.display()))?;
            }
            Ok::<(), anyhow::Error>(())
        }};
    }
    pub(crate) use both;

    /// A linear f64 axis whose ticks are exactly the given values (a log axis drawn on
    /// log10-transformed data: the ticks sit at the log10 of round numbers).
    #[derive(Debug, Clone)]
    pub struct Keyed {
        /// Start of the axis.
        lo: f64,
        /// End of the axis.
        hi: f64,
        /// Tick positions.
        keys: Vec<f64>,
    }

    /// An axis from `range` with ticks at `keys`.
    pub fn keyed(range: std::ops::Range<f64>, keys: Vec<f64>) -> Keyed {
        Keyed {
            lo: range.start,
            hi: range.end,
            keys,
        }
    }

    impl Ranged for Keyed {
        type FormatOption = plotters::coord::ranged1d::DefaultFormatting;
        type ValueType = f64;

        /// Linear map of `v` onto the pixel range.
        fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
            if self.hi == self.lo {
                return (limit.1 - limit.0) / 2;
            }
            let t = (v - self.lo) / (self.hi - self.lo);
            limit.0 + (t * f64::from(limit.1 - limit.0)).round() as i32
        }

        /// The given ticks (bold), no light lines.
        fn key_points<H: plotters::coord::ranged1d::KeyPointHint>(&self, hint: H) -> Vec<f64> {
            if hint.weight().allow_light_points() {
                // no light mesh lines between the ticks
                return Vec::new();
            }
            self.keys.clone()
        }

        /// The axis range.
        fn range(&self) -> std::ops::Range<f64> {
            self.lo..self.hi
        }
    }

    /// Log10 axis ticks: 1, 2, 5 per decade from `lo` to `hi` (both log10 values).
    pub fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
        let mut v = Vec::new();
        let mut d = lo.floor() as i32;
        while f64::from(d) <= hi.ceil() {
            for m in [1.0f64, 2.0, 5.0] {
                let t = f64::from(d) + m.log10();
                if t >= lo - 1e-9 && t <= hi + 1e-9 {
                    v.push(t);
                }
            }
            d += 1;
        }
        v
    }

    /// A value in µs for a log10(µs) axis label.
    pub fn us_label(y: &f64) -> String {
        let v = 10f64.powf(*y);
        if v >= 100.0 {
            format!("{v:.0}")
        } else {
            format!("{v:.3}")
                .trim_end_matches('0')
                .trim_end_matches('.')
                .to_string()
        }
    }

    /// The percentile curve of `h`: (log10(1/(1 − q)), log10(value in µs)) for q < 1, and the
    /// maximum placed at 1/(1 − q) = count (the "1 in N" position of the largest of N values).
    pub fn curve(h: &Histogram<u64>) -> Curve {
        let mut pts = Vec::new();
        for it in h.iter_quantiles(5) {
            let q = it.quantile_iterated_to();
            if q >= 1.0 {
                break;
            }
            let x = (1.0 / (1.0 - q)).log10();
            let y = (h.highest_equivalent(it.value_iterated_to()) as f64 / 1e3).log10();
            pts.push((x, y));
        }
        let xmax = (h.len().max(1) as f64).log10();
        let ymax = (h.max() as f64 / 1e3).log10();
        pts.push((xmax, ymax));
        (pts, (xmax, ymax))
    }

    /// A percentile curve (log10 x, log10 µs) and its maximum point.
    pub type Curve = (Vec<(f64, f64)>, (f64, f64));

    /// compute_percentiles.svg/.png: every law's compute time by percentile, with the
    /// machine's floor (the probe) for scale.
    pub fn percentiles(cmp: &Comparison, out: &Path) -> Result<()> {
        let curves: Vec<(LawKind, Curve)> = cmp
            .rows
            .iter()
            .filter(|r| !r.compute_hist.is_empty())
            .map(|r| (r.run.law, curve(&r.compute_hist)))
            .collect();
        let probe = cmp.probe_all.as_ref().map(|(_, h)| curve(h));
        let all_pts = curves
            .iter()
            .flat_map(|c| c.1.0.iter())
            .chain(probe.iter().flat_map(|p| p.0.iter()));
        let (mut ylo, mut yhi, mut xhi) = (f64::INFINITY, f64::NEG_INFINITY, 2.0f64);
        for &(x, y) in all_pts {
            ylo = ylo.min(y);
            yhi = yhi.max(y);
            xhi = xhi.max(x);
        }
        if !ylo.is_finite() {
            bail!("no compute values to plot");
        }
        let (ylo, yhi) = ((ylo - 0.05).floor(), (yhi + 0.05).ceil());
        let xhi = xhi.ceil().max(2.0);
        let f = cmp.first();
        let title = format!(
            "compute time per step by percentile: two-process runs, {} model, {}, period {}, {} cycles",
            f.model,
            f.scenario,
            human_ns(f.period_ns as f64),
            f.count("cycles")
        );
        let p = PercentilePlot {
            title,
            curves,
            probe,
            xhi,
            ylo,
            yhi,
        };
        both!(
            &out.join("compute_percentiles"),
            (1000, 600),
            draw_percentiles,
            &p
        )
    }

    /// What compute_percentiles shows.
    #[derive(Debug)]
    pub struct PercentilePlot {
        /// Caption.
        title: String,
        /// Per law: its curve and its maximum (see [`curve`]).
        curves: Vec<(LawKind, Curve)>,
        /// The probe's curve and maximum.
        probe: Option<Curve>,
        /// Right end of the x axis, log10(1/(1 − q)).
        xhi: f64,
        /// Bottom of the y axis, log10(µs).
        ylo: f64,
        /// Top of the y axis, log10(µs).
        yhi: f64,
    }

    /// Draws [`PercentilePlot`] on any backend.
    fn draw_percentiles<DB: DrawingBackend>(
        root: &DrawingArea<DB, Shift>,
        p: &PercentilePlot,
    ) -> Result<()> {
        pe(root.fill(&WHITE))?;
        let mut chart = pe(ChartBuilder::on(root)
            .caption(&p.title, ("sans-serif", 18))
            .margin(15)
            .margin_right(35)
            .x_label_area_size(45)
            .y_label_area_size(65)
            .build_cartesian_2d(
                keyed(0f64..p.xhi, (0..=p.xhi as i32).map(f64::from).collect()),
                keyed(p.ylo..p.yhi, log_ticks(p.ylo, p.yhi)),
            ))?;
        pe(chart
            .configure_mesh()
            .light_line_style(RGBColor(235, 235, 235))
            .x_desc(
                "percentile (axis: log 1/(1 − percentile)); dot = maximum, drawn at 1/(1 − p) = number of values",
            )
            .y_desc("µs (log scale)")
            .x_label_formatter(&|x: &f64| {
                let p = 100.0 * (1.0 - 10f64.powf(-*x));
                match x.round() as i32 {
                    0 => "0%".into(),
                    n => format!("{p:.prec$}%", prec = (n - 2).max(0) as usize),
                }
            })
            .y_label_formatter(&us_label)
            .label_style(("sans-serif", 14))
            .draw())?;
        for (law, (pts, max)) in &p.curves {
            let c = color(*law);
            pe(chart.draw_series(LineSeries::new(pts.clone(), c.stroke_width(2))))?
                .label(law.name())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                });
            pe(chart.draw_series(std::iter::once(Circle::new(*max, 4, c.filled()))))?;
        }
        if let Some((pts, max)) = &p.probe {
            let g = RGBColor(120, 120, 120);
            pe(chart.draw_series(DashedLineSeries::new(pts.clone(), 6, 4, g.stroke_width(2))))?
                .label("machine floor: probe wake lateness (all runs)")
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], g.stroke_width(2))
                });
            pe(chart.draw_series(std::iter::once(Circle::new(*max, 4, g.filled()))))?;
        }
        legend(&mut chart, SeriesLabelPosition::UpperLeft, 14)?;
        Ok(())
    }

    /// A figure like the paper's Fig. 2/3: reference and output (top), torque (bottom) of
    /// `ppid` and `gpc`.
    pub fn figure(traces: &[figures::Trace], scenario: &str, fig: &str, stem: &Path) -> Result<()> {
        let sources: Vec<String> = traces
            .iter()
            .map(|t| format!("{}: {}", t.law, t.source))
            .collect();
        let all_two_process = traces.iter().all(|t| t.report.is_some());
        let first = &traces[0];
        let (model, period) = first.report.as_ref().map_or(("?".to_string(), 0.0), |r| {
            (
                r["model"].as_str().unwrap_or("?").to_string(),
                r["period_ns"].as_f64().unwrap_or(0.0),
            )
        });
        let mut kinds: Vec<&str> = traces.iter().map(|t| t.kind).collect();
        kinds.dedup();
        let shown = traces
            .iter()
            .flat_map(|t| t.t.last().copied())
            .fold(0.0, f64::max);
        let run_s = traces.iter().map(|t| t.run_s).fold(0.0, f64::max);
        let title = format!(
            "{fig} ({scenario}), ppid vs gpc: {}{}{}",
            if all_two_process {
                format!("two-process, {}", kinds.join(" / "))
            } else {
                kinds.join(" / ")
            },
            if period > 0.0 {
                format!(", {model}, Ts = {}", human_ns(period))
            } else {
                String::new()
            },
            if run_s > shown + 1.5 * period / 1e9 + 1e-9 {
                format!(", first {shown:.0} s of {run_s:.0} s")
            } else {
                String::new()
            }
        );
        let tmax = traces
            .iter()
            .flat_map(|t| t.t.last().copied())
            .fold(0.0, f64::max)
            .max(1e-3);
        let range = |f: &dyn Fn(&figures::Trace) -> Vec<f64>| {
            let (lo, hi) = traces
                .iter()
                .flat_map(f)
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                    (a.min(v), b.max(v))
                });
            let pad = ((hi - lo) * 0.08).max(1e-3);
            (lo - pad, hi + pad)
        };
        let (ylo, yhi) = range(&|t| t.r.iter().chain(t.y.iter()).copied().collect());
        let (ulo, uhi) = range(&|t| t.u.clone());
        let f = FigurePlot {
            title,
            traces: traces.to_vec(),
            sources,
            tmax,
            ylo,
            yhi,
            ulo,
            uhi,
        };
        both!(stem, (900, 720), draw_figure, &f)
    }

    /// What a Fig. 2/3 plot shows.
    #[derive(Debug)]
    pub struct FigurePlot {
        /// Caption.
        title: String,
        /// ppid and gpc.
        traces: Vec<figures::Trace>,
        /// One line per trace: where it came from.
        sources: Vec<String>,
        /// Right end of the time axis, s.
        tmax: f64,
        /// y axis of the top panel.
        ylo: f64,
        /// y axis of the top panel.
        yhi: f64,
        /// y axis of the torque panel.
        ulo: f64,
        /// y axis of the torque panel.
        uhi: f64,
    }

    /// Draws a [`FigurePlot`] on any backend.
    fn draw_figure<DB: DrawingBackend>(
        root: &DrawingArea<DB, Shift>,
        f: &FigurePlot,
    ) -> Result<()> {
        pe(root.fill(&WHITE))?;
        let (top, rest) = root.split_vertically(380);
        let (bottom, foot) = rest.split_vertically(300);
        let mut c1 = pe(ChartBuilder::on(&top)
            .caption(&f.title, ("sans-serif", 17))
            .margin(12)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(0f64..f.tmax, f.ylo..f.yhi))?;
        pe(c1
            .configure_mesh()
            .light_line_style(RGBColor(235, 235, 235))
            .y_desc("θ, r (rad)")
            .label_style(("sans-serif", 13))
            .draw())?;
        let r = &f.traces[0];
        pe(c1.draw_series(DashedLineSeries::new(
            r.t.iter().copied().zip(r.r.iter().copied()),
            6,
            4,
            BLACK.stroke_width(2),
        )))?
        .label("reference r")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
        for t in &f.traces {
            let c = color(t.law);
            pe(c1.draw_series(LineSeries::new(
                t.t.iter().copied().zip(t.y.iter().copied()),
                c.stroke_width(2),
            )))?
            .label(format!("y, {}", t.law))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        }
        legend(&mut c1, SeriesLabelPosition::LowerRight, 13)?;
        let mut c2 = pe(ChartBuilder::on(&bottom)
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0f64..f.tmax, f.ulo..f.uhi))?;
        pe(c2
            .configure_mesh()
            .light_line_style(RGBColor(235, 235, 235))
            .x_desc("t (s)")
            .y_desc("torque u")
            .label_style(("sans-serif", 13))
            .draw())?;
        for t in &f.traces {
            let c = color(t.law);
            pe(c2.draw_series(LineSeries::new(
                t.t.iter().copied().zip(t.u.iter().copied()),
                c.stroke_width(2),
            )))?
            .label(format!("u, {}", t.law))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        }
        legend(&mut c2, SeriesLabelPosition::UpperRight, 13)?;
        for (i, s) in f.sources.iter().enumerate() {
            pe(foot.draw(&Text::new(
                s.clone(),
                (15, 2 + 16 * i as i32),
                ("sans-serif", 12),
            )))?;
        }
        Ok(())
    }
}

/// `--scaling`: SCALING.md and its plot from the criterion output of the `scaling` bench.
mod scaling {
    use super::plot::{legend, pe};
    use super::*;

    /// One benchmark: its meta data from the bench and criterion's estimate.
    #[derive(Debug, Clone)]
    pub struct Point {
        /// Model name.
        pub model: String,
        /// Law variant (`cgpc-active`, `cgpc-inactive` or a law's name).
        pub law: String,
        /// Np.
        pub np: usize,
        /// Nc.
        pub nc: usize,
        /// QP constraints m (4·Nc for cgpc, else 0).
        pub m: usize,
        /// Mean Hildreth sweeps per step over the stepped run.
        pub sweeps: f64,
        /// Steps of the run (of 200) that hit the iteration limit.
        pub hits: u64,
        /// Criterion's median time per step, ns.
        pub median_ns: f64,
    }

    /// Least-squares line through (x, y): (slope, intercept, R²).
    pub fn fit(pts: &[(f64, f64)]) -> Option<(f64, f64, f64)> {
        let n = pts.len() as f64;
        if pts.len() < 2 {
            return None;
        }
        let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
        let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
        let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
        let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
        let syy: f64 = pts.iter().map(|p| (p.1 - my).powi(2)).sum();
        if sxx <= 0.0 {
            return None;
        }
        let b = sxy / sxx;
        let r2 = if syy > 0.0 {
            (sxy * sxy) / (sxx * syy)
        } else {
            1.0
        };
        Some((b, my - b * mx, r2))
    }

    /// Reads the bench's meta file and every point's `new/estimates.json`.
    fn load(dir: &Path, meta_path: &Path) -> Result<(Value, Vec<Point>)> {
        let meta: Value =
            serde_json::from_str(&std::fs::read_to_string(meta_path).with_context(|| {
                format!(
                    "reading {} (run the bench with SCALING_META set: scripts/scaling.sh)",
                    meta_path.display()
                )
            })?)
            .with_context(|| format!("parsing {}", meta_path.display()))?;
        let mut pts = Vec::new();
        let mut missing = Vec::new();
        for p in meta["points"].as_array().into_iter().flatten() {
            let group = p["group"].as_str().unwrap_or("");
            let id = p["id"].as_str().unwrap_or("");
            let est = dir.join(group).join(id).join("new").join("estimates.json");
            let Ok(text) = std::fs::read_to_string(&est) else {
                missing.push(format!("{group}/{id}"));
                continue;
            };
            let e: Value = serde_json::from_str(&text)
                .with_context(|| format!("parsing {}", est.display()))?;
            pts.push(Point {
                model: p["model"].as_str().unwrap_or("?").into(),
                law: p["law"].as_str().unwrap_or("?").into(),
                np: p["np"].as_u64().unwrap_or(0) as usize,
                nc: p["nc"].as_u64().unwrap_or(0) as usize,
                m: p["constraints"].as_u64().unwrap_or(0) as usize,
                sweeps: p["mean_sweeps"].as_f64().unwrap_or(0.0),
                hits: p["limit_hits"].as_u64().unwrap_or(0),
                median_ns: e["median"]["point_estimate"].as_f64().unwrap_or(f64::NAN),
            });
        }
        if !missing.is_empty() {
            eprintln!(
                "controller-proc compare --scaling: warning: {} of {} benchmarks have no \
                 estimates under {} (not run, e.g. filtered out): {}{}",
                missing.len(),
                missing.len() + pts.len(),
                dir.display(),
                missing[..missing.len().min(3)].join(", "),
                if missing.len() > 3 { ", ..." } else { "" }
            );
        }
        if pts.is_empty() {
            bail!(
                "no benchmark estimates found under {} for the points of {}",
                dir.display(),
                meta_path.display()
            );
        }
        Ok((meta, pts))
    }

    /// The variants in report order.
    pub const VARIANTS: [&str; 8] = [
        "ppid",
        "ppid-eq",
        "ppid-bank",
        "gpc",
        "gpc-state",
        "gpc-online",
        "cgpc-inactive",
        "cgpc-active",
    ];

    /// The point of `model`, `law`, (np, nc).
    fn get<'a>(
        pts: &'a [Point],
        model: &str,
        law: &str,
        np: usize,
        nc: usize,
    ) -> Option<&'a Point> {
        pts.iter()
            .find(|p| p.model == model && p.law == law && p.np == np && p.nc == nc)
    }

    /// Formats ns compactly.
    fn ns(v: f64) -> String {
        if v.is_nan() {
            "–".into()
        } else {
            human_ns(v)
        }
    }

    /// Words for a log-log slope.
    fn growth(b: f64) -> &'static str {
        if b.abs() < 0.1 {
            "constant"
        } else if b < 0.7 {
            "sub-linear"
        } else if b <= 1.3 {
            "about linear"
        } else {
            "super-linear"
        }
    }

    /// Writes OUT/SCALING.md and IMG/scaling.svg/.png.
    pub fn run(dir: &Path, meta_path: &Path, out: &Path, img: &Path, command: &str) -> Result<()> {
        let (meta, pts) = load(dir, meta_path)?;
        runtime::report::prepare_out_dir(out)?;
        runtime::report::prepare_out_dir(img)?;
        let machine = runtime::rt::machine_info();
        let mut s = String::new();
        let _ = writeln!(
            s,
            "# How the cost of one control step grows with the horizons\n\n\
             Generated by `{command}` from criterion's output of `common/benches/scaling.rs` \
             (`target/criterion/scaling-<model>-<law>/np<Np>_nc<Nc>/new/estimates.json`) and \
             the bench's side file; do not edit by hand. Machine: {}, kernel {}, {} CPUs \
             (a noisy 2-vCPU VM: the numbers are medians of criterion's samples).\n\n\
             **Step cost** = criterion's median wall time (CLOCK_MONOTONIC via `Instant`) of one \
             `ControlLaw::step`, in ns, hot caches, one thread, the law stepped through the \
             measurements of its own 200-sample closed loop (nonlinear plant from rest, square \
             wave ±0.1 rad, period 10 s, Ts = 0.1 s, w0 = 2.5 rad/s, r = 0.9), then reset. \
             `cgpc-active`: |u| ≤ 1, |Δu| ≤ 0.05 (the rate limit binds at every edge of the \
             square wave); `cgpc-inactive`: limits ±1e6 (the unconstrained optimum is always \
             feasible: 0 sweeps). QP: at most {} sweeps, tol {}. **sweeps** = mean Hildreth \
             sweeps per step over the run; **m** = 4·Nc constraints.\n",
            machine.cpu_model,
            machine.kernel,
            machine.cpus,
            meta["qp"]["max_iter"],
            meta["qp"]["tol"],
        );
        let _ = writeln!(
            s,
            "**Model.** The sweep uses the *hanging* model: on the *inverted* model F's entries \
             grow like cosh(w0·Ts·Np) and `Design::new` refuses H = ΦᵀΦ + r·I as numerically \
             singular for Np ≥ 100 (skipped: {}). The arithmetic of a step depends only on the \
             sizes (and, for `cgpc`, on the number of sweeps), not on the model; the inverted \
             model is measured where it builds, as a cross-check.\n",
            meta["skipped"]
                .as_array()
                .map(|a| a
                    .iter()
                    .map(|k| format!(
                        "{} Np={} Nc={}",
                        k["model"].as_str().unwrap_or("?"),
                        k["np"],
                        k["nc"]
                    ))
                    .collect::<Vec<_>>()
                    .join(", "))
                .unwrap_or_default()
        );
        // expected growth
        let _ = writeln!(
            s,
            "## What each law computes per step (the expectation)\n\n\
             | law | work per step | expected growth |\n|---|---|---|\n\
             | `ppid` | 3 multiply-adds on the error history | constant |\n\
             | `ppid-eq` | 4 multiply-adds | constant |\n\
             | `ppid-bank` | the bank collapsed to 3 + 1 + 3 coefficients | constant |\n\
             | `gpc-state` | Ky·r − Kmpc·X (a 3-vector dot product) on the measured state | constant |\n\
             | `gpc` | the same on the observer state + the 2-state observer update | constant |\n\
             | `gpc-online` | E = r·1 − F·X̂ (Np×3), Φᵀ·E (Np×Nc), Cholesky solve (Nc²) | ∝ Np·Nc |\n\
             | `cgpc-inactive` | as `gpc-online` + E⁻¹f (Nc²) + the feasibility check Mc·x (4Nc×Nc) | ∝ Np·Nc + Nc² |\n\
             | `cgpc-active` | the same + sweeps × m² (m = 4·Nc) for the Hildreth sweeps | ∝ sweeps·m² once the QP is active |\n"
        );
        // the table
        let _ = writeln!(
            s,
            "## Measured step cost, hanging model\n\n| Np | Nc | Np·Nc | {} | sweeps (active) | limit hits |",
            VARIANTS.map(|v| format!("`{v}`")).join(" | ")
        );
        let _ = writeln!(s, "|---|---|---|{}---|---|", "---|".repeat(VARIANTS.len()));
        let mut combos: Vec<(usize, usize)> = pts
            .iter()
            .filter(|p| p.model == "hanging")
            .map(|p| (p.np, p.nc))
            .collect();
        combos.sort_unstable();
        combos.dedup();
        for &(np, nc) in &combos {
            let cells: Vec<String> = VARIANTS
                .iter()
                .map(|v| get(&pts, "hanging", v, np, nc).map_or("–".into(), |p| ns(p.median_ns)))
                .collect();
            let act = get(&pts, "hanging", "cgpc-active", np, nc);
            let _ = writeln!(
                s,
                "| {np} | {nc} | {} | {} | {} | {} |",
                np * nc,
                cells.join(" | "),
                act.map_or("–".into(), |p| format!("{:.1}", p.sweeps)),
                act.map_or("–".into(), |p| p.hits.to_string()),
            );
        }
        // fits
        let _ = writeln!(
            s,
            "\n## Growth, checked: log-log least-squares slopes\n\n\
             Slope b of log10(cost) against log10(size) over the hanging sweep (cost ∝ size^b; \
             b ≈ 0: constant, b ≈ 1: linear). R² = the fit's coefficient of determination.\n\n\
             | law | size | slope b | R² | cost range over the sweep | reading |\n|---|---|---|---|---|---|"
        );
        let mut slopes = BTreeMap::new();
        for v in VARIANTS {
            let h: Vec<&Point> = pts
                .iter()
                .filter(|p| p.model == "hanging" && p.law == v && p.median_ns.is_finite())
                .collect();
            if h.is_empty() {
                continue;
            }
            let xy: Vec<(f64, f64)> = h
                .iter()
                .map(|p| (((p.np * p.nc) as f64).log10(), p.median_ns.log10()))
                .collect();
            let lo = h.iter().map(|p| p.median_ns).fold(f64::INFINITY, f64::min);
            let hi = h.iter().map(|p| p.median_ns).fold(0.0, f64::max);
            if let Some((b, _, r2)) = fit(&xy) {
                slopes.insert(v, b);
                let _ = writeln!(
                    s,
                    "| `{v}` | Np·Nc | {b:.2} | {r2:.2} | {} – {} | {} |",
                    ns(lo),
                    ns(hi),
                    growth(b)
                );
            }
        }
        // online solve on the larger sizes (where the fixed overhead no longer dominates)
        for v in ["gpc-online", "cgpc-inactive"] {
            let xy: Vec<(f64, f64)> = pts
                .iter()
                .filter(|p| p.model == "hanging" && p.law == v && p.np * p.nc >= 1000)
                .map(|p| (((p.np * p.nc) as f64).log10(), p.median_ns.log10()))
                .collect();
            if let Some((b, _, r2)) = fit(&xy) {
                let _ = writeln!(
                    s,
                    "| `{v}` (Np·Nc ≥ 1000 only) | Np·Nc | {b:.2} | {r2:.2} | | {} |",
                    growth(b)
                );
            }
        }
        // the sweeps: extra cost of the active QP over the inactive one against sweeps·m²
        let mut sweep_xy = Vec::new();
        let mut per_op = Vec::new();
        for p in pts
            .iter()
            .filter(|p| p.model == "hanging" && p.law == "cgpc-active" && p.sweeps > 0.0)
        {
            if let Some(q) = get(&pts, "hanging", "cgpc-inactive", p.np, p.nc) {
                let extra = p.median_ns - q.median_ns;
                let work = p.sweeps * (p.m * p.m) as f64;
                if extra > 0.0 {
                    sweep_xy.push((work.log10(), extra.log10()));
                    per_op.push(extra / work);
                }
            }
        }
        if let Some((b, _, r2)) = fit(&sweep_xy) {
            per_op.sort_by(f64::total_cmp);
            let med = per_op[per_op.len() / 2];
            let _ = writeln!(
                s,
                "| `cgpc-active` − `cgpc-inactive` | sweeps·m² | {b:.2} | {r2:.2} | | {}; median {:.2} ns per sweep·m² unit |",
                growth(b),
                med
            );
            slopes.insert("qp-sweeps", b);
        }
        let _ = writeln!(s);
        let get_s = |k: &str| slopes.get(k).copied().unwrap_or(f64::NAN);
        let constant = ["ppid", "ppid-eq", "ppid-bank", "gpc-state", "gpc"];
        let flat: Vec<&str> = constant
            .iter()
            .copied()
            .filter(|k| get_s(k).abs() < 0.1)
            .collect();
        let _ = write!(
            s,
            "Reading: of the laws expected to cost a constant, {} of {} have |slope| < 0.1 \
             (slopes {}){}. `gpc-online` grows with slope {:.2} in Np·Nc over the whole sweep \
             ({}).",
            flat.len(),
            constant.len(),
            constant
                .iter()
                .map(|k| format!("`{k}` {:.2}", get_s(k)))
                .collect::<Vec<_>>()
                .join(", "),
            if flat.len() == constant.len() {
                ": their cost does not grow with the horizons (all gains are precomputed)"
            } else {
                ": the others grow, against the expectation"
            },
            get_s("gpc-online"),
            growth(get_s("gpc-online")),
        );
        let qs = get_s("qp-sweeps");
        if qs.is_finite() {
            let _ = write!(
                s,
                " `cgpc-active`'s extra cost over `cgpc-inactive` grows with slope {qs:.2} in \
                 sweeps·m² ({}): the QP's cost is the number of sweeps times the square of the \
                 number of constraints, and the number of sweeps depends on the problem, not \
                 only on its size (see the sweeps column).",
                growth(qs)
            );
        }
        let _ = writeln!(s, "\n");
        // the paper's design, inverted model: the parts
        if let (Some(pp), Some(gs), Some(g), Some(go), Some(ci), Some(ca)) = (
            get(&pts, "inverted", "ppid", 10, 3),
            get(&pts, "inverted", "gpc-state", 10, 3),
            get(&pts, "inverted", "gpc", 10, 3),
            get(&pts, "inverted", "gpc-online", 10, 3),
            get(&pts, "inverted", "cgpc-inactive", 10, 3),
            get(&pts, "inverted", "cgpc-active", 10, 3),
        ) {
            let _ = writeln!(
                s,
                "## Which part costs what, at the paper's design (inverted, Np = 10, Nc = 3)\n\n\
                 Differences of medians of the same bench (each part = one law minus the law \
                 without that part; a difference within a few ns is noise).\n\n\
                 | part | how | ns per step |\n|---|---|---|\n\
                 | PID gain product (whole `ppid` step) | `ppid` | {} |\n\
                 | state-gain product (whole `gpc-state` step) | `gpc-state` | {} |\n\
                 | observer update | `gpc` − `gpc-state` | {} |\n\
                 | online solve (F·X̂, Φᵀ·E, Cholesky solve) instead of the precomputed gain | `gpc-online` − `gpc` | {} |\n\
                 | QP set-up and feasibility check, no sweep | `cgpc-inactive` − `gpc-online` | {} |\n\
                 | Hildreth sweeps ({:.1} per step on average, m = {}) | `cgpc-active` − `cgpc-inactive` | {} |\n\
                 | whole `cgpc-active` step | `cgpc-active` | {} ({:.0}× `ppid`) |\n",
                ns(pp.median_ns),
                ns(gs.median_ns),
                ns(g.median_ns - gs.median_ns),
                ns(go.median_ns - g.median_ns),
                ns(ci.median_ns - go.median_ns),
                ca.sweeps,
                ca.m,
                ns(ca.median_ns - ci.median_ns),
                ns(ca.median_ns),
                ca.median_ns / pp.median_ns,
            );
        }
        // inverted cross-check
        let inv: Vec<&Point> = pts.iter().filter(|p| p.model == "inverted").collect();
        if !inv.is_empty() {
            let _ = writeln!(
                s,
                "## Cross-check on the inverted model (where it builds)\n\n\
                 | law | Np | Nc | inverted | hanging | sweeps inverted | sweeps hanging | limit hits inverted |\n\
                 |---|---|---|---|---|---|---|---|"
            );
            for p in inv {
                let h = get(&pts, "hanging", &p.law, p.np, p.nc);
                let _ = writeln!(
                    s,
                    "| `{}` | {} | {} | {} | {} | {:.1} | {} | {} |",
                    p.law,
                    p.np,
                    p.nc,
                    ns(p.median_ns),
                    h.map_or("–".into(), |h| ns(h.median_ns)),
                    p.sweeps,
                    h.map_or("–".into(), |h| format!("{:.1}", h.sweeps)),
                    p.hits
                );
            }
            let ratios: Vec<f64> = pts
                .iter()
                .filter(|p| p.model == "inverted" && !p.law.starts_with("cgpc-active"))
                .filter_map(|p| {
                    get(&pts, "hanging", &p.law, p.np, p.nc).map(|h| p.median_ns / h.median_ns)
                })
                .collect();
            if !ratios.is_empty() {
                let lo = ratios.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = ratios.iter().copied().fold(0.0, f64::max);
                let _ = writeln!(
                    s,
                    "\nWithout QP sweeps, inverted/hanging cost ratios at the same sizes are \
                     {lo:.2}–{hi:.2}; `cgpc-active` differs through its number of sweeps (the \
                     sweeps columns), which depends on the model's conditioning.\n"
                );
            }
        }
        let plotted = match plot::register_font() {
            Ok(_) => {
                plot_scaling(&pts, &img.join("scaling"))?;
                true
            }
            Err(e) => {
                eprintln!("controller-proc compare --scaling: warning: no plot: {e:#}");
                false
            }
        };
        if plotted {
            let rel = relative(img, out);
            let _ = writeln!(
                s,
                "## Plot\n\n![step cost vs Np·Nc, log-log]({rel}scaling.svg)\n\n\
                 Step cost against Np·Nc per law (hanging model, log-log; lines: the fits above). \
                 PNG: [`{rel}scaling.png`]({rel}scaling.png).\n"
            );
        }
        std::fs::write(out.join("SCALING.md"), &s)
            .with_context(|| format!("writing {}/SCALING.md", out.display()))?;
        eprintln!(
            "controller-proc compare --scaling: wrote {}{}",
            out.join("SCALING.md").display(),
            if plotted {
                format!(" and {}/scaling.{{svg,png}}", img.display())
            } else {
                String::new()
            }
        );
        Ok(())
    }

    /// `img` relative to `out` as a link prefix ("img/"), or its full path.
    fn relative(img: &Path, out: &Path) -> String {
        match img.strip_prefix(out) {
            Ok(r) if r.as_os_str().is_empty() => String::new(),
            Ok(r) => format!("{}/", r.display()),
            Err(_) => format!("{}/", img.display()),
        }
    }

    /// scaling.svg/.png: cost vs Np·Nc, log-log, one colour per law.
    fn plot_scaling(pts: &[Point], stem: &Path) -> Result<()> {
        let colors: [RGBColor; 8] = [
            RGBColor(31, 119, 180),
            RGBColor(255, 127, 14),
            RGBColor(44, 160, 44),
            RGBColor(214, 39, 40),
            RGBColor(148, 103, 189),
            RGBColor(140, 86, 75),
            RGBColor(23, 190, 207),
            RGBColor(227, 119, 194),
        ];
        let series: Vec<Series<'_>> = VARIANTS
            .iter()
            .zip(colors)
            .map(|(v, c)| {
                let mut xy: Vec<(f64, f64)> = pts
                    .iter()
                    .filter(|p| p.model == "hanging" && p.law == *v && p.median_ns.is_finite())
                    .map(|p| (((p.np * p.nc) as f64).log10(), (p.median_ns / 1e3).log10()))
                    .collect();
                xy.sort_by(|a, b| a.0.total_cmp(&b.0));
                (*v, c, xy)
            })
            .filter(|s| !s.2.is_empty())
            .collect();
        let (mut xlo, mut xhi, mut ylo, mut yhi) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for (_, _, xy) in &series {
            for &(x, y) in xy {
                xlo = xlo.min(x);
                xhi = xhi.max(x);
                ylo = ylo.min(y);
                yhi = yhi.max(y);
            }
        }
        if !xlo.is_finite() {
            bail!("nothing to plot");
        }
        let (xlo, xhi) = ((xlo - 0.05).floor(), xhi + 0.15);
        let (ylo, yhi) = ((ylo - 0.05).floor(), (yhi + 0.05).ceil());
        let p = ScalingPlot {
            series,
            xlo,
            xhi,
            ylo,
            yhi,
        };
        plot::both!(stem, (1000, 650), draw_scaling, &p)
    }

    /// One law's points in scaling.svg: name, colour, (log10 Np·Nc, log10 µs) sorted by x.
    type Series<'a> = (&'a str, RGBColor, Vec<(f64, f64)>);

    /// What scaling.svg shows.
    #[derive(Debug)]
    struct ScalingPlot<'a> {
        /// Per variant: name, colour, (log10 Np·Nc, log10 µs) points sorted by x.
        series: Vec<Series<'a>>,
        /// x axis, log10.
        xlo: f64,
        /// x axis, log10.
        xhi: f64,
        /// y axis, log10 µs.
        ylo: f64,
        /// y axis, log10 µs.
        yhi: f64,
    }

    /// Draws a [`ScalingPlot`] on any backend.
    fn draw_scaling<DB: DrawingBackend>(
        root: &DrawingArea<DB, Shift>,
        p: &ScalingPlot<'_>,
    ) -> Result<()> {
        pe(root.fill(&WHITE))?;
        let mut chart = pe(ChartBuilder::on(root)
            .caption(
                "one control step vs horizon size (criterion, hanging model)",
                ("sans-serif", 18),
            )
            .margin(15)
            .margin_right(40)
            .x_label_area_size(45)
            .y_label_area_size(65)
            .build_cartesian_2d(
                plot::keyed(p.xlo..p.xhi, plot::log_ticks(p.xlo, p.xhi)),
                plot::keyed(p.ylo..p.yhi, plot::log_ticks(p.ylo, p.yhi)),
            ))?;
        pe(chart
            .configure_mesh()
            .light_line_style(RGBColor(235, 235, 235))
            .x_desc("Np·Nc (log scale)")
            .y_desc("µs per step (log scale)")
            .x_label_formatter(&|x: &f64| format!("{:.0}", 10f64.powf(*x)))
            .y_label_formatter(&plot::us_label)
            .label_style(("sans-serif", 14))
            .draw())?;
        for (name, c, xy) in &p.series {
            let c = *c;
            pe(chart.draw_series(xy.iter().map(|&p| Circle::new(p, 3, c.filled()))))?
                .label(*name)
                .legend(move |(x, y)| Circle::new((x + 10, y), 4, c.filled()));
            if *name != "cgpc-active"
                && let Some((b, a, _)) = fit(xy)
            {
                let (x0, x1) = (xy[0].0, xy[xy.len() - 1].0);
                pe(chart.draw_series(LineSeries::new(
                    vec![(x0, a + b * x0), (x1, a + b * x1)],
                    c.stroke_width(1),
                )))?;
            }
        }
        legend(&mut chart, SeriesLabelPosition::UpperLeft, 14)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_interval_log_written_by_the_runtime_reads_back_exactly() {
        let dir = std::env::temp_dir().join(format!("compare-hlog-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut h = runtime::hist::Hist::new("compute_ns", 1000).unwrap();
        for v in [1200u64, 1300, 5000, 7, 250_000] {
            h.record(v);
        }
        h.close_interval(runtime::clock::now_ns());
        h.record(900);
        let path = dir.join("compute_ns.hlog");
        h.write_hlog(&path).unwrap();
        let back = hlog::read(&path, "compute_ns").unwrap();
        assert_eq!(hlog::summary(&back), h.summary());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_fit_recovers_the_exponent_of_a_power_law() {
        let pts: Vec<(f64, f64)> = [10.0f64, 100.0, 1000.0, 10_000.0]
            .iter()
            .map(|&x| (x.log10(), (3.0 * x.powf(0.8)).log10()))
            .collect();
        let (b, a, r2) = scaling::fit(&pts).unwrap();
        assert!((b - 0.8).abs() < 1e-12 && (a - 3f64.log10()).abs() < 1e-12);
        assert!((r2 - 1.0).abs() < 1e-12);
        assert!(scaling::fit(&pts[..1]).is_none());
    }

    #[test]
    fn cyclictest_quiet_output_is_parsed_per_thread() {
        let text = "# /dev/cpu_dma_latency set to 0us\n\
            T: 0 (15075) P:80 I:100000 C:     20 Min:     38 Act:   44 Avg:   48 Max:      86\n\
            T: 1 (15076) P:80 I:100500 C:     20 Min:     25 Act:   29 Avg:   35 Max:      48\n";
        let v = cyclictest::parse(text);
        let t = v["threads"].as_array().unwrap();
        assert_eq!(t.len(), 2);
        assert_eq!(t[0]["max_us"], json!(86.0));
        assert_eq!(t[1]["interval_us"], json!(100500.0));
        assert_eq!(t[1]["cycles"], json!(20.0));
    }

    #[test]
    fn log_ticks_are_1_2_5_per_decade_inside_the_range() {
        let t = plot::log_ticks(-1.0, 1.0);
        let v: Vec<f64> = t
            .iter()
            .map(|x| (10f64.powf(*x) * 1e6).round() / 1e6)
            .collect();
        assert_eq!(v, vec![0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0]);
    }
}
