//! The runs of one comparison, checked against each other, with their distributions.

pub mod figures;
pub mod json;
pub mod markdown;
pub mod verdict;

use std::collections::BTreeMap;

use anyhow::{Result, anyhow, bail};
use common::{LawFamily, LawKind};
use hdrhistogram::Histogram;
use runfiles::hist::Summary;

use crate::cyclictest::Cyclictest;
use crate::hlog;
use crate::run::Run;

/// The measured facts of one law's run, as compared (all times ns, CLOCK_MONOTONIC; see the
/// crate's doc for each metric).
#[derive(Debug, Clone)]
pub struct LawRow {
    /// The run.
    pub run: Run,
    /// compute_ns of the run (summary of report.json): time inside the law's `step`.
    pub compute: Summary,
    /// compute_net_ns of the run: compute − the timer overhead (compute when absent).
    pub compute_net: Summary,
    /// compute_ns rebuilt from the interval log (the whole distribution).
    pub compute_hist: Histogram<u64>,
    /// round_trip_ns: plant's receive of torque k − its publish of state k.
    pub round_trip: Option<Summary>,
    /// state_latency_ns: controller's receive − plant's publish stamp.
    pub state_latency: Option<Summary>,
    /// wake_lateness_ns: the plant's actual − scheduled wake-up (the system).
    pub wake: Option<Summary>,
    /// probe_wake_lateness_ns: the same for an idle probe thread (the machine's floor).
    pub probe: Option<Summary>,
}

impl LawRow {
    /// Whether the run's pendulum fell (max |e| > 1 rad, or not finite, as `pairs` counts
    /// it): its figures are no result.
    pub fn fell(&self) -> bool {
        self.run.fell()
    }
}

/// All runs of one comparison.
#[derive(Debug, Clone)]
pub struct Comparison {
    /// One row per law, in [`LawKind::ALL`] order.
    pub rows: Vec<LawRow>,
    /// The probe's wake lateness over all runs (the machine's floor during the comparison),
    /// ns: its summary and its whole distribution.
    pub probe_all: Option<(Summary, Histogram<u64>)>,
    /// The plant's wake lateness over all runs, ns.
    pub wake_all: Option<Summary>,
    /// Parsed cyclictest output, if given.
    pub cyclictest: Option<Cyclictest>,
    /// Inconsistencies between the runs (different model, scenario, period, cycles).
    pub warnings: Vec<String>,
}

impl Comparison {
    /// Checks the runs (at least one; one per law) and reads their distributions.
    pub fn new(runs: Vec<Run>, cyclictest: Option<Cyclictest>) -> Result<Self> {
        let mut by_law: BTreeMap<u32, Run> = BTreeMap::new();
        for r in runs {
            if let Some(prev) = by_law.get(&r.law().code()) {
                bail!(
                    "two runs of law {}: {} and {} (give one run per law)",
                    r.law(),
                    prev.dir().display(),
                    r.dir().display()
                );
            }
            by_law.insert(r.law().code(), r);
        }
        let Some(first) = by_law.values().next().cloned() else {
            bail!("no run to compare");
        };
        let mut warnings = Vec::new();
        for r in by_law.values() {
            for (what, a, b) in [
                ("model", r.model(), first.model()),
                ("scenario", r.scenario(), first.scenario()),
            ] {
                if a != b {
                    warnings.push(format!(
                        "{} ran {what} {a}, {} ran {b}",
                        r.law(),
                        first.law()
                    ));
                }
            }
            if r.period_ns() != first.period_ns() {
                warnings.push(format!(
                    "{} ran at a period of {} ns, {} at {} ns",
                    r.law(),
                    r.period_ns(),
                    first.law(),
                    first.period_ns()
                ));
            }
            if r.report().cycles != first.report().cycles {
                warnings.push(format!(
                    "{} ran {} cycles, {} ran {}",
                    r.law(),
                    r.report().cycles,
                    first.law(),
                    first.report().cycles
                ));
            }
            if r.interrupted() {
                warnings.push(format!("the {} run was interrupted", r.law()));
            }
        }
        let mut rows = Vec::new();
        let mut probe_hist = hlog::empty();
        let mut wake_hist = hlog::empty();
        let (mut have_probe, mut have_wake) = (true, true);
        for run in by_law.into_values() {
            let compute = run
                .summary("compute_ns")
                .ok_or_else(|| anyhow!("{}: report.json has no compute_ns", run.dir().display()))?;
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
    pub fn first(&self) -> &Run {
        &self.rows[0].run
    }

    /// The row of `law`, if it was run.
    pub fn row(&self, law: LawKind) -> Option<&LawRow> {
        self.rows.iter().find(|r| r.run.law() == law)
    }

    /// The `ppid` row (the reference of every ratio), if `ppid` was run.
    pub fn ppid(&self) -> Option<&LawRow> {
        self.row(LawKind::Ppid)
    }

    /// The rows of the laws of `family`.
    pub fn family(&self, family: LawFamily) -> impl Iterator<Item = &LawRow> {
        self.rows
            .iter()
            .filter(move |r| r.run.law().family() == family)
    }

    /// The rows of the constrained laws ([`LawKind::constrained`]: they report QP sweeps).
    pub fn constrained(&self) -> impl Iterator<Item = &LawRow> {
        self.rows.iter().filter(|r| r.run.law().constrained())
    }

    /// Sample period, ns.
    pub fn period_ns(&self) -> u64 {
        self.first().period_ns()
    }

    /// `a / b` when b > 0.
    pub fn ratio(a: f64, b: f64) -> Option<f64> {
        (b > 0.0).then(|| a / b)
    }

    /// The timer overheads of the runs: (median, min, max), ns.
    pub fn overhead(&self) -> (u64, u64, u64) {
        let mut v: Vec<u64> = self
            .rows
            .iter()
            .map(|r| r.run.timer_overhead_ns())
            .collect();
        v.sort_unstable();
        (v[v.len() / 2], v[0], v[v.len() - 1])
    }
}
