//! The verdict of `compare`: a paragraph worded from the numbers of the comparison (which law
//! costs most, against `ppid`, the period and the machine's floor; misses; the QP; whether the
//! paper's claim on GPC's execution time holds; tracking).

use std::fmt::Write as _;

use common::{LawFamily, LawKind};
use runfiles::report::human_ns;

use crate::compare::{Comparison, LawRow};

impl Comparison {
    /// The verdict paragraph, worded from the numbers of this comparison. A law whose
    /// pendulum fell is named first and left out of the rest: its figures are no result.
    pub fn verdict(&self) -> String {
        let fallen: Vec<String> = self
            .rows
            .iter()
            .filter(|r| r.fell())
            .map(|r| {
                format!(
                    "`{}` (max |e| {:.1} rad)",
                    r.run.law(),
                    r.run.report().metrics.max_abs_e
                )
            })
            .collect();
        if fallen.is_empty() {
            return self.verdict_of_results();
        }
        let mut held = self.clone();
        held.rows.retain(|r| !r.fell());
        if held.rows.is_empty() {
            return format!(
                "Every pendulum fell ({}): no law's figures here are a result.",
                fallen.join(", ")
            );
        }
        format!(
            "The pendulum fell with {}: {} no result and left out of this verdict. {}",
            fallen.join(", "),
            if fallen.len() == 1 {
                "its figures are"
            } else {
                "their figures are"
            },
            held.verdict_of_results()
        )
    }

    /// The verdict over rows that are all results.
    fn verdict_of_results(&self) -> String {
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
            .filter(|r| r.run.law() != LawKind::Ppid)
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
            costliest.run.law(),
            r50,
            human_ns(costliest.compute.p50 as f64),
            human_ns(ppid.compute.p50 as f64),
            r99,
            human_ns(costliest.compute.p99 as f64),
            human_ns(ppid.compute.p99 as f64),
        );
        if let Some(gpc) = self.row(LawKind::Gpc) {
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
            worst_p99.run.law(),
            human_ns(worst.compute.max as f64),
            100.0 * worst.compute.max as f64 / period,
            worst.run.law(),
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
            .map(|r| r.run.report().deadline_misses)
            .sum();
        let lost: u64 = self.rows.iter().map(|r| r.run.report().lost_samples).sum();
        if misses == 0 && lost == 0 {
            let _ = write!(s, " No law missed a torque deadline or lost a sample.");
        } else {
            let who: Vec<String> = self
                .rows
                .iter()
                .filter(|r| r.run.report().deadline_misses + r.run.report().lost_samples > 0)
                .map(|r| {
                    format!(
                        "`{}` {} missed / {} lost",
                        r.run.law(),
                        r.run.report().deadline_misses,
                        r.run.report().lost_samples
                    )
                })
                .collect();
            let _ = write!(s, " Deadline misses or lost samples: {}.", who.join(", "));
            // can the law's own compute time explain them?
            for r in self
                .rows
                .iter()
                .filter(|r| r.run.report().deadline_misses + r.run.report().lost_samples > 0)
            {
                let deadline = r.run.torque_deadline_ns().unwrap_or(period / 2.0);
                let share = 100.0 * r.compute.max as f64 / deadline.max(1.0);
                if share >= 50.0 {
                    let _ = write!(
                        s,
                        " `{}`'s slowest step ({}) is {share:.0} % of its torque deadline ({}): \
                         the law's own compute time can explain its misses.",
                        r.run.law(),
                        human_ns(r.compute.max as f64),
                        human_ns(deadline)
                    );
                } else {
                    let _ = write!(
                        s,
                        " `{}`'s slowest step ({}) is only {share:.2} % of its torque deadline \
                         ({}): its misses are not caused by the law's compute time (see the \
                         run's logs{}).",
                        r.run.law(),
                        human_ns(r.compute.max as f64),
                        human_ns(deadline),
                        if r.run.interrupted() {
                            "; the run was interrupted"
                        } else {
                            ""
                        }
                    );
                }
            }
        }
        for c in self.constrained() {
            let Some(q) = c.run.qp() else { continue };
            if q.sweeps_max == 0 {
                let _ = write!(
                    s,
                    " `{}`'s constraints never became active in this scenario (0 QP sweeps on \
                     every sample): its cost here is the unconstrained solve plus the feasibility \
                     check.",
                    c.run.law()
                );
            } else {
                let _ = write!(
                    s,
                    " `{}`'s QP swept up to {} times per sample (p99 {}) and hit its iteration \
                     limit {} times.",
                    c.run.law(),
                    q.sweeps_max,
                    q.sweeps_p99,
                    q.limit_hits
                );
            }
        }
        // the claim
        let gpc_family: Vec<&LawRow> = self.family(LawFamily::Gpc).collect();
        let gpc_max_pct = gpc_family
            .iter()
            .map(|r| 100.0 * r.compute.p99 as f64 / period)
            .fold(0.0, f64::max);
        // misses of a GPC law whose own compute time could explain them (≥ 50 % of the deadline)
        let compute_misses: u64 = gpc_family
            .iter()
            .filter(|r| {
                let deadline = r.run.torque_deadline_ns().unwrap_or(period / 2.0);
                r.compute.max as f64 >= 0.5 * deadline
            })
            .map(|r| r.run.report().deadline_misses)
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
        let iae = |r: &LawRow| r.run.metric("iae");
        if let Some(best) = self
            .rows
            .iter()
            .filter(|r| iae(r).is_some())
            .min_by(|a, b| iae(a).unwrap_or(0.0).total_cmp(&iae(b).unwrap_or(0.0)))
        {
            let umax = |r: &LawRow| r.run.metric("max_abs_u").unwrap_or(f64::NAN);
            let _ = write!(
                s,
                " Tracking (plant's trace): lowest IAE `{}` {:.4} (max|u| {:.3}); `ppid` IAE {:.4}, \
                 max|u| {:.3}",
                best.run.law(),
                iae(best).unwrap_or(f64::NAN),
                umax(best),
                iae(ppid).unwrap_or(f64::NAN),
                umax(ppid)
            );
            if let Some(g) = self.row(LawKind::Gpc) {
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
            .filter(|r| r.run.metric("settling_time_2pct").is_none())
            .map(|r| {
                format!(
                    "`{}` (max|e| {:.3}, final e {:.3})",
                    r.run.law(),
                    r.run.metric("max_abs_e").unwrap_or(f64::NAN),
                    r.run.metric("final_e").unwrap_or(f64::NAN)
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
