//! `compare.json`: every number of the comparison, per law and run-wide.

use runfiles::hist::Summary;
use serde_json::{Value, json};

use crate::compare::Comparison;

impl Comparison {
    /// compare.json: per law (in [`common::LawKind::ALL`] order) its compute distribution,
    /// ratios to `ppid`, share of the period, latencies, counters, tracking metrics and, for a
    /// constrained law, its QP; run-wide the set-up, the timer overhead, the machine's floor,
    /// cyclictest, the warnings and the verdict.
    pub fn json(&self) -> Value {
        let period = self.period_ns() as f64;
        let ppid = self.ppid();
        let mut laws = serde_json::Map::new();
        for r in &self.rows {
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
                "run_dir": r.run.dir().display().to_string(),
                "cycles": r.run.report().cycles,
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
                "deadline_misses": r.run.report().deadline_misses,
                "lost_samples": r.run.report().lost_samples,
                "rejected_samples": r.run.report().rejected_samples,
                "safe_torque_cycles": r.run.report().safe_torque_cycles,
            });
            for (k, v) in r.run.law_facts_json() {
                o[k] = v;
            }
            if let Some(qp) = r.run.qp() {
                o["qp"] = qp.json;
            }
            laws.insert(r.run.law().name().to_string(), o);
        }
        let f = self.first();
        let (oh50, ohmin, ohmax) = self.overhead();
        let mut doc = json!({
            "what": "two-process runs of each law (scripts/run.sh), compared; see the doc \
                     comments of analysis/src/lib.rs for every metric",
            "laws": laws,
            "law_order": self.rows.iter().map(|r| r.run.law().name()).collect::<Vec<_>>(),
            "cycles": f.report().cycles,
            "model": f.model(),
            "scenario": f.scenario(),
            "period_ns": f.period_ns(),
            "timer_overhead": {
                "what": "controller's median now() pair at start-up, ns; median, min and max \
                         over the runs",
                "p50_ns": oh50, "min_ns": ohmin, "max_ns": ohmax,
            },
            "probe_wake_lateness_ns": self.probe_all.as_ref().map(|p| p.0),
            "wake_lateness_ns": self.wake_all,
            "cyclictest": self.cyclictest.as_ref().map(|c| c.json()),
            "warnings": self.warnings,
            "verdict": self.verdict(),
        });
        for (k, v) in f.setup_json() {
            doc[k] = v;
        }
        doc
    }
}
