//! `compare.md`: the tables of the comparison and the generated verdict.

use std::fmt::Write as _;

use runfiles::hist::Summary;
use runfiles::report::human_ns;

use crate::compare::Comparison;

impl Comparison {
    /// compare.md: the set-up, the compute table (one row per law), the machine's floor beside
    /// the system, cyclictest, each constrained law's QP, and the verdict.
    pub fn markdown(&self) -> String {
        let f = self.first();
        let setup = f.setup();
        let mut s = String::new();
        let _ = writeln!(
            s,
            "# Compute cost of the control laws in the two-process loop\n\n\
             Model `{}` ({} plant), scenario `{}`, period {}, {} cycles per law, wake mode `{}`. \
             Machine: {}, kernel {} ({}), {} CPUs. Plant on CPU {}, controller on CPU {}, \
             {} {} / {} {}.\n",
            f.model(),
            setup.plant,
            f.scenario(),
            human_ns(f.period_ns() as f64),
            f.report().cycles,
            setup.wake_mode,
            setup.cpu_model,
            setup.kernel,
            setup.preemption,
            setup.cpus,
            setup.plant_cpu,
            setup.controller_cpu,
            setup.plant_policy,
            setup.plant_priority,
            setup.controller_policy,
            setup.controller_priority,
        );
        for w in &self.warnings {
            let _ = writeln!(s, "> warning: {w}\n");
        }
        let _ = writeln!(
            s,
            "{}\n",
            match f.law_rehearsal() {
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
        self.compute_table(&mut s);
        self.floor_table(&mut s);
        if let Some(ct) = &self.cyclictest {
            for t in &ct.threads {
                let n = |v: Option<f64>| v.map_or("?".into(), |v| format!("{v:.0}"));
                let _ = writeln!(
                    s,
                    "\ncyclictest (`-m -S -p80 -q`, thread {}, interval {} µs, {} cycles, run \
                     after the laws): min {} µs, avg {} µs, max {} µs.",
                    n(t.thread),
                    n(t.interval_us),
                    n(t.cycles),
                    n(t.min_us),
                    n(t.avg_us),
                    n(t.max_us)
                );
            }
        }
        for c in self.constrained() {
            let Some(q) = c.run.qp() else { continue };
            let _ = writeln!(
                s,
                "\n## {}'s QP\n\nHildreth sweeps per sample: p50 {}, p90 {}, p99 {}, max {}, \
                 mean {:.2}; the iteration limit ({} sweeps, tol {}) was hit on {} of {} samples. \
                 Limits: {} ≤ u ≤ {}, {} ≤ Δu ≤ {}.",
                c.run.law(),
                q.sweeps_p50,
                q.sweeps_p90,
                q.sweeps_p99,
                q.sweeps_max,
                q.sweeps_mean,
                q.max_iter,
                q.tol,
                q.limit_hits,
                c.run.report().cycles,
                q.umin,
                q.umax,
                q.dumin,
                q.dumax,
            );
        }
        let _ = writeln!(s, "\n## Verdict (generated from this run's numbers)\n");
        let _ = writeln!(s, "{}", self.verdict());
        s
    }

    /// The compute table: percentiles, ratios to `ppid`, net values, tracking, round trip,
    /// misses; then the timer overhead.
    fn compute_table(&self, s: &mut String) {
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
            let _ = writeln!(
                s,
                "| `{}`{} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                r.run.law(),
                if r.fell() {
                    " (**the pendulum fell**: no result)"
                } else {
                    ""
                },
                human_ns(r.compute.p50 as f64),
                human_ns(r.compute.p99 as f64),
                human_ns(r.compute.p999 as f64),
                human_ns(r.compute.max as f64),
                rat(r.compute.p50, ppid.map(|p| p.compute.p50)),
                rat(r.compute.p99, ppid.map(|p| p.compute.p99)),
                human_ns(r.compute_net.p50 as f64),
                human_ns(r.compute_net.p99 as f64),
                r.run
                    .metric("iae")
                    .map_or("–".into(), |v| format!("{v:.4}")),
                r.run
                    .metric("max_abs_u")
                    .map_or("–".into(), |v| format!("{v:.3}")),
                r.round_trip.map_or("–".into(), |v| human_ns(v.p50 as f64)),
                r.run.report().deadline_misses,
                r.run.report().lost_samples,
            );
        }
        let (oh50, ohmin, ohmax) = self.overhead();
        let _ = writeln!(
            s,
            "\nTimer overhead (controller, median of 100 000 back-to-back `now()` pairs): {oh50} ns \
             (runs: {ohmin}–{ohmax} ns); it is subtracted in the net columns.\n"
        );
    }

    /// The system (the plant's wake lateness) beside the machine's floor (the probe), per law
    /// and over all runs.
    fn floor_table(&self, s: &mut String) {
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
                r.run.law(),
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
        self.cyclictest_table(s);
    }

    /// Per run with `--cyclictest` (compare.sh does it where rt-tests is installed): the
    /// outside anchor, cyclictest before and after the loop on the plant's CPU, beside the
    /// plant and the probe, with the ratios ([`crate::floor`]).
    fn cyclictest_table(&self, s: &mut String) {
        let floors: Vec<_> = self
            .rows
            .iter()
            .filter(|r| r.run.dir().join("cyclictest-before.json").exists())
            .map(|r| (r.run.law(), crate::floor::floor(r.run.dir())))
            .collect();
        if floors.is_empty() {
            return;
        }
        let _ = writeln!(
            s,
            "\nThe outside anchor, per run: cyclictest (rt-tests) on the plant's CPU at the same \
             period and priority, immediately before and after the loop (1 µs buckets); ratio = \
             ours / cyclictest's (goal ≤ 1.2).\n"
        );
        let _ = writeln!(
            s,
            "| law | cyclictest p50 | p99 | max | plant p50 (ratio) | plant p99 (ratio) | probe p50 (ratio) | probe p99 (ratio) |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
        let us = |v: Option<f64>| v.map_or("above range".into(), |x| format!("{x:.1} µs"));
        for (law, f) in floors {
            let Ok(f) = f else {
                let _ = writeln!(
                    s,
                    "| `{law}` | unreadable: {:#} | | | | | | |",
                    f.unwrap_err()
                );
                continue;
            };
            let ct = &f.rows[0];
            let cell = |i: usize, p50: bool, key: &str| {
                f.rows.get(i).map_or("–".to_string(), |r| {
                    let v = if p50 { r.p50_us } else { r.p99_us };
                    let q = f.ratios.get(key).copied().flatten();
                    format!(
                        "{} ({})",
                        us(v),
                        q.map_or("n/a".into(), |q| format!("{q:.2}"))
                    )
                })
            };
            let _ = writeln!(
                s,
                "| `{law}` | {} | {} | {} | {} | {} | {} | {} |",
                us(ct.p50_us),
                us(ct.p99_us),
                us(ct.max_us),
                cell(1, true, "plant_p50"),
                cell(1, false, "plant_p99"),
                cell(2, true, "probe_p50"),
                cell(2, false, "probe_p99"),
            );
        }
        // all runs: cyclictest's histograms added, beside the plant and the probe over all runs
        let mut pooled = crate::floor::Buckets::default();
        for r in &self.rows {
            for when in ["before", "after"] {
                let p = r.run.dir().join(format!("cyclictest-{when}.json"));
                if p.exists()
                    && let Err(e) = crate::floor::read_json(&p, &mut pooled)
                {
                    // said, not dropped: the pooled row would leave this file out
                    let _ = writeln!(s, "| all runs | not pooled: {e:#} | | | | | | |\n");
                    return;
                }
            }
        }
        let ct50 = pooled.percentile_us(0.5).map(|v| v as f64);
        let ct99 = pooled.percentile_us(0.99).map(|v| v as f64);
        let with = |v: Option<u64>, c: Option<f64>| match (v, c) {
            (Some(v), Some(c)) if c > 0.0 => {
                format!("{} ({:.2})", us(Some(v as f64 / 1e3)), v as f64 / 1e3 / c)
            }
            (v, _) => us(v.map(|v| v as f64 / 1e3)),
        };
        let probe = self.probe_all.as_ref().map(|(p, _)| *p);
        let _ = writeln!(
            s,
            "| all runs | {} | {} | {} µs | {} | {} | {} | {} |",
            us(ct50),
            us(ct99),
            pooled.max_us,
            with(self.wake_all.map(|w| w.p50), ct50),
            with(self.wake_all.map(|w| w.p99), ct99),
            with(probe.map(|p| p.p50), ct50),
            with(probe.map(|p| p.p99), ct99),
        );
        let _ = writeln!(s);
    }
}
