//! The run loader: one run directory of `scripts/run.sh` (its `report.json`, `trace.csv` and
//! `.hlog` interval logs), read.
//!
//! This is the only module that looks inside a `report.json`: every other module asks a
//! [`Run`] through its accessors. Values that the analysis passes through to `compare.json`
//! unchanged are returned as [`serde_json::Value`] (`*_json` accessors, `null` when absent);
//! values it computes with or prints are returned typed.

use std::path::{Path, PathBuf};

use anyhow::{Result, anyhow, bail};
use common::LawKind;
use hdrhistogram::Histogram;
use runfiles::hist::Summary;
use runfiles::report::Report;
use serde_json::{Value, json};

/// One run directory, read: the law it ran, its scenario, model and period, and its report.
#[derive(Debug, Clone)]
pub struct Run {
    /// The directory.
    dir: PathBuf,
    /// Its report.json, read.
    report: Report,
    /// The law it ran (`law`).
    law: LawKind,
}

/// The machine and real-time set-up a run recorded, as `compare.md`'s header shows it: each
/// field is the text shown (`?` for a missing name, `null` for a missing number).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Setup {
    /// Plant kind (`plant`: linear or nonlinear).
    pub plant: String,
    /// How the plant waits for its next period (`wake_mode`).
    pub wake_mode: String,
    /// CPU model name (`machine.cpu_model`).
    pub cpu_model: String,
    /// Kernel release (`machine.kernel`).
    pub kernel: String,
    /// Kernel preemption model (`machine.preemption`).
    pub preemption: String,
    /// Number of online CPUs (`machine.cpus`).
    pub cpus: String,
    /// CPU the plant's loop thread was pinned to (`rt.plant.cpu`).
    pub plant_cpu: String,
    /// CPU the controller's loop thread was pinned to (`rt.controller.cpu`).
    pub controller_cpu: String,
    /// Scheduling policy of the plant's loop thread (`rt.plant.policy`).
    pub plant_policy: String,
    /// Its real-time priority (`rt.plant.priority`).
    pub plant_priority: String,
    /// Scheduling policy of the controller's loop thread (`rt.controller.policy`).
    pub controller_policy: String,
    /// Its real-time priority (`rt.controller.priority`).
    pub controller_priority: String,
}

/// A constrained law's QP statistics over a run (`qp` of report.json) and its limits, each as
/// recorded (printed as recorded: counts as integers, the tolerance as JSON writes it).
#[derive(Debug, Clone, PartialEq)]
pub struct Qp {
    /// Hildreth sweeps per sample (a count): p50, p90, p99, max, as recorded.
    pub sweeps_p50: Value,
    /// p90 of the sweeps per sample.
    pub sweeps_p90: Value,
    /// p99 of the sweeps per sample.
    pub sweeps_p99: Value,
    /// Most sweeps on one sample (0 when the constraints never became active).
    pub sweeps_max: u64,
    /// Mean sweeps per sample (0 when absent).
    pub sweeps_mean: f64,
    /// Samples on which the sweeps stopped at the iteration limit.
    pub limit_hits: Value,
    /// The iteration limit (sweeps).
    pub max_iter: Value,
    /// The QP's stopping tolerance.
    pub tol: Value,
    /// Torque limits: lower, upper (`processes.controller.info.limits.umin`, `umax`).
    pub umin: Value,
    /// Upper torque limit.
    pub umax: Value,
    /// Lower limit of Δu per sample.
    pub dumin: Value,
    /// Upper limit of Δu per sample.
    pub dumax: Value,
    /// `compare.json`'s `qp` object: sweeps, limit_hits, max_iter, tol, limits, as recorded.
    pub json: Value,
}

impl Run {
    /// Reads `dir/report.json` through the typed report ([`runfiles::report::Report::load`]:
    /// any schema version, a missing, renamed or unknown key is an error naming the file and
    /// the key); the law must be one of [`LawKind::ALL`].
    pub fn load(dir: &Path) -> Result<Self> {
        let path = dir.join("report.json");
        if !path.exists() {
            bail!(
                "reading {}: no such file (is {} a run directory of scripts/run.sh?)",
                path.display(),
                dir.display()
            );
        }
        let report = Report::load(&path)?;
        let law = LawKind::from_name(&report.law)
            .ok_or_else(|| anyhow!("{}: unknown law {:?}", path.display(), report.law))?;
        Ok(Self {
            dir: dir.to_path_buf(),
            law,
            report,
        })
    }

    /// The typed report.
    pub fn report(&self) -> &Report {
        &self.report
    }

    /// Whether the run's pendulum fell: max |e| over 1 rad, or not finite (as `pairs` counts
    /// it). Its figures are no result.
    pub fn fell(&self) -> bool {
        let e = self.report.metrics.max_abs_e;
        !e.is_finite() || e > 1.0
    }

    /// The run directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The law the run ran.
    pub fn law(&self) -> LawKind {
        self.law
    }

    /// The scenario (reference) name: step, ramp, square or sine.
    pub fn scenario(&self) -> &str {
        &self.report.scenario
    }

    /// The model name: paper, hanging or inverted.
    pub fn model(&self) -> &str {
        &self.report.model
    }

    /// Sample period, ns.
    pub fn period_ns(&self) -> u64 {
        self.report.period_ns
    }

    /// A histogram summary of report.json (`histograms.<name>`, ns); `None` for a histogram
    /// the run did not have (the probe's with `--no-probe`).
    pub fn summary(&self, name: &str) -> Option<Summary> {
        self.report.histograms.get(name).copied()
    }

    /// `histograms.<name>` as recorded (`null` when absent), for compare.json.
    pub fn summary_json(&self, name: &str) -> Value {
        json!(self.summary(name))
    }

    /// `compute_net_ns` of report.json: compute time − the timer overhead, floored at 0, ns.
    pub fn compute_net(&self) -> Option<Summary> {
        Some(self.report.compute_net_ns)
    }

    /// The controller's timer overhead: median of 100 000 back-to-back `now()` pairs at
    /// start-up (`timer_overhead.controller.p50_ns`), ns.
    pub fn timer_overhead_ns(&self) -> u64 {
        self.report.timer_overhead.controller.p50_ns
    }

    /// The run was interrupted (SIGINT/SIGTERM) before its last cycle.
    pub fn interrupted(&self) -> bool {
        self.report.interrupted
    }

    /// The plant's torque deadline after publishing a state (`torque_deadline_ns`), ns.
    pub fn torque_deadline_ns(&self) -> Option<f64> {
        Some(self.report.torque_deadline_ns as f64)
    }

    /// A tracking metric of the plant's trace (`metrics.<name>`, see the crate's doc): `iae`,
    /// `max_abs_e`, `final_e`, `effort`, `max_abs_u`, `sum_abs_du`, `settling_time_2pct` and
    /// `t10` (s; `None`: never reached). Panics on another name (a programming error).
    pub fn metric(&self, name: &str) -> Option<f64> {
        let m = &self.report.metrics;
        match name {
            "iae" => Some(m.iae),
            "max_abs_e" => Some(m.max_abs_e),
            "final_e" => Some(m.final_e),
            "effort" => Some(m.effort),
            "max_abs_u" => Some(m.max_abs_u),
            "sum_abs_du" => Some(m.sum_abs_du),
            "settling_time_2pct" => m.settling_time_2pct,
            "t10" => m.t10,
            _ => panic!("no tracking metric {name:?}"),
        }
    }

    /// All tracking metrics as recorded, for compare.json.
    pub fn metrics_json(&self) -> Value {
        json!(self.report.metrics)
    }

    /// Whether the controller rehearsed each step on the plant's rehearsal sample
    /// (`processes.controller.info.law_rehearsal`).
    pub fn law_rehearsal(&self) -> Option<bool> {
        Some(self.report.processes.controller.info.law_rehearsal)
    }

    /// The initial state [θ, θ̇] of the plant (`processes.plant.info.x0`), rad and rad/s.
    pub fn x0(&self) -> Option<[f64; 2]> {
        Some(self.report.processes.plant.info.x0)
    }

    /// The per-law facts compare.json passes through as recorded: `torque_latency_ns`,
    /// `period_jitter_ns` (histogram summaries, ns), `controller_cpu_percent` (CPU time of the
    /// controller process over wall time, %), `metrics`, `x0`, `law_rehearsal`,
    /// `law_rehearsals`/`law_rehearsals_skipped` (counts) and `rt_thread`.
    pub fn law_facts_json(&self) -> Vec<(&'static str, Value)> {
        let r = &self.report;
        let ctl = &r.processes.controller;
        vec![
            ("torque_latency_ns", self.summary_json("torque_latency_ns")),
            ("period_jitter_ns", self.summary_json("period_jitter_ns")),
            ("controller_cpu_percent", json!(r.cpu_percent.controller)),
            ("metrics", self.metrics_json()),
            ("x0", json!(r.processes.plant.info.x0)),
            ("law_rehearsal", json!(ctl.info.law_rehearsal)),
            ("law_rehearsals", json!(ctl.counters.law_rehearsals)),
            (
                "law_rehearsals_skipped",
                json!(ctl.counters.law_rehearsals_skipped),
            ),
            ("rt_thread", json!(r.rt_thread)),
        ]
    }

    /// The run-wide facts compare.json passes through as recorded: `plant`, `wake_mode`,
    /// `law_rehearsal`, `rt` (CPU, policy, priority of each loop thread) and `machine`.
    pub fn setup_json(&self) -> Vec<(&'static str, Value)> {
        let r = &self.report;
        vec![
            ("plant", json!(r.plant)),
            ("wake_mode", json!(r.wake_mode)),
            (
                "law_rehearsal",
                json!(r.processes.controller.info.law_rehearsal),
            ),
            ("rt", json!(r.rt)),
            ("machine", json!(r.machine)),
        ]
    }

    /// The machine and real-time set-up, as shown.
    pub fn setup(&self) -> Setup {
        let r = &self.report;
        let (m, rt) = (&r.machine, &r.rt);
        let cpu = |c: &Option<Vec<usize>>| json!(c).to_string();
        Setup {
            plant: r.plant.clone(),
            wake_mode: r.wake_mode.clone(),
            cpu_model: m.cpu_model.clone(),
            kernel: m.kernel.clone(),
            preemption: m.preemption.clone(),
            cpus: m.cpus.to_string(),
            plant_cpu: cpu(&rt.plant.cpu),
            controller_cpu: cpu(&rt.controller.cpu),
            plant_policy: rt.plant.policy.clone(),
            plant_priority: rt.plant.priority.to_string(),
            controller_policy: rt.controller.policy.clone(),
            controller_priority: rt.controller.priority.to_string(),
        }
    }

    /// The QP statistics and limits of a constrained law's run ([`LawKind::constrained`]),
    /// `None` for the other laws.
    pub fn qp(&self) -> Option<Qp> {
        if !self.law.constrained() {
            return None;
        }
        let q = &self.report.qp;
        let l = &self.report.processes.controller.info.limits;
        Some(Qp {
            sweeps_p50: json!(q.sweeps.p50),
            sweeps_p90: json!(q.sweeps.p90),
            sweeps_p99: json!(q.sweeps.p99),
            sweeps_max: q.sweeps.max,
            sweeps_mean: q.sweeps.mean,
            limit_hits: json!(q.limit_hits),
            max_iter: json!(q.max_iter),
            tol: json!(q.tol),
            umin: json!(l.umin),
            umax: json!(l.umax),
            dumin: json!(l.dumin),
            dumax: json!(l.dumax),
            json: json!({
                "sweeps": q.sweeps,
                "limit_hits": q.limit_hits,
                "max_iter": q.max_iter,
                "tol": q.tol,
                "limits": l,
            }),
        })
    }

    /// The whole distribution of `name` (ns) from `dir/name.hlog`.
    pub fn histogram(&self, name: &str) -> Result<Histogram<u64>> {
        crate::hlog::read(&self.dir.join(format!("{name}.hlog")), name)
    }

    /// `dir/trace.csv`, the plant's per-sample trace.
    pub fn trace_path(&self) -> PathBuf {
        self.dir.join("trace.csv")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The newest committed run of docs/results/runs (a law's report.json).
    fn committed(law: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../docs/results/runs")
            .join(law)
    }

    /// A scratch run directory holding `report`.
    fn run_dir(tag: &str, report: &Value) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("analysis-run-{tag}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("report.json"), report.to_string()).unwrap();
        dir
    }

    #[test]
    fn a_report_without_a_required_key_is_refused_naming_the_file_and_the_key() {
        // a schema-2 report: a committed run, read through the upgrade and written again
        let run = Run::load(&committed("ppid")).unwrap();
        assert_eq!(run.law(), LawKind::Ppid);
        let mut full = json!(run.report());
        full["schema_version"] = json!(runfiles::report::SCHEMA_VERSION);
        for key in ["law", "period_ns", "scenario", "model", "cycles"] {
            let mut r = full.clone();
            r.as_object_mut().unwrap().remove(key);
            let dir = run_dir(key, &r);
            let e = format!("{:#}", Run::load(&dir).unwrap_err());
            let file = dir.join("report.json").display().to_string();
            assert!(e.contains(&file) && e.contains(key), "{key}: {e}");
            let _ = std::fs::remove_dir_all(&dir);
        }
    }

    #[test]
    fn an_unknown_law_is_refused_naming_the_file() {
        let mut r = json!(Run::load(&committed("gpc")).unwrap().report());
        r["law"] = "nope".into();
        let dir = run_dir("unknown", &r);
        let e = format!("{:#}", Run::load(&dir).unwrap_err());
        assert!(
            e.contains("report.json") && e.contains("unknown law \"nope\""),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
