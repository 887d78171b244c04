//! The run loader: one run directory of `scripts/run.sh` (its `report.json`, `trace.csv` and
//! `.hlog` interval logs), read.
//!
//! This is the only module that looks inside a `report.json`: every other module asks a
//! [`Run`] through its accessors. Values that the analysis passes through to `compare.json`
//! unchanged are returned as [`serde_json::Value`] (`*_json` accessors, `null` when absent);
//! values it computes with or prints are returned typed.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow};
use common::LawKind;
use hdrhistogram::Histogram;
use runtime::hist::Summary;
use serde_json::{Value, json};

/// One run directory, read: the law it ran, its scenario, model and period, and its report.
#[derive(Debug, Clone)]
pub struct Run {
    /// The directory.
    dir: PathBuf,
    /// Its report.json, parsed.
    report: Value,
    /// The law it ran (`law`).
    law: LawKind,
    /// The scenario name (`scenario`).
    scenario: String,
    /// The model name (`model`).
    model: String,
    /// Sample period (`period_ns`), ns.
    period_ns: u64,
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

/// A required string of report.json, or an error naming the file.
fn required_str<'a>(report: &'a Value, key: &str, path: &Path) -> Result<&'a str> {
    report[key]
        .as_str()
        .ok_or_else(|| anyhow!("{}: no \"{key}\" (a string) in the report", path.display()))
}

/// The text shown for a name: the string, or `?`.
fn name_of(v: &Value) -> String {
    v.as_str().unwrap_or("?").to_string()
}

impl Run {
    /// Reads `dir/report.json`. `law` (a known law's name), `period_ns` (ns), `scenario` and
    /// `model` are required; an error names the file.
    pub fn load(dir: &Path) -> Result<Self> {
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
        let name = required_str(&report, "law", &path)?;
        let law = LawKind::from_name(name)
            .ok_or_else(|| anyhow!("{}: unknown law {name:?}", path.display()))?;
        let period_ns = report["period_ns"].as_u64().ok_or_else(|| {
            anyhow!(
                "{}: no \"period_ns\" (a whole number of ns) in the report",
                path.display()
            )
        })?;
        Ok(Self {
            dir: dir.to_path_buf(),
            law,
            scenario: required_str(&report, "scenario", &path)?.to_string(),
            model: required_str(&report, "model", &path)?.to_string(),
            period_ns,
            report,
        })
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
        &self.scenario
    }

    /// The model name: paper, hanging or inverted.
    pub fn model(&self) -> &str {
        &self.model
    }

    /// Sample period, ns.
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// A histogram summary of report.json (`histograms.<name>`, ns), if present.
    pub fn summary(&self, name: &str) -> Option<Summary> {
        serde_json::from_value(self.report["histograms"][name].clone()).ok()
    }

    /// `histograms.<name>` as recorded (`null` when absent), for compare.json.
    pub fn summary_json(&self, name: &str) -> Value {
        self.report["histograms"][name].clone()
    }

    /// `compute_net_ns` of report.json: compute time − the timer overhead, floored at 0, ns.
    pub fn compute_net(&self) -> Option<Summary> {
        serde_json::from_value(self.report["compute_net_ns"].clone()).ok()
    }

    /// A top-level counter of report.json (0 when absent): `cycles`, `deadline_misses`,
    /// `lost_samples`, `rejected_samples`, `safe_torque_cycles`.
    pub fn count(&self, key: &str) -> u64 {
        self.report[key].as_u64().unwrap_or(0)
    }

    /// The controller's timer overhead: median of 100 000 back-to-back `now()` pairs at
    /// start-up (`timer_overhead.controller.p50_ns`), ns; 0 when absent.
    pub fn timer_overhead_ns(&self) -> u64 {
        self.report["timer_overhead"]["controller"]["p50_ns"]
            .as_u64()
            .unwrap_or(0)
    }

    /// The run was interrupted (SIGINT/SIGTERM) before its last cycle.
    pub fn interrupted(&self) -> bool {
        self.report["interrupted"].as_bool() == Some(true)
    }

    /// The plant's torque deadline after publishing a state (`torque_deadline_ns`), ns.
    pub fn torque_deadline_ns(&self) -> Option<f64> {
        self.report["torque_deadline_ns"].as_f64()
    }

    /// A tracking metric of the plant's trace (`metrics.<name>`, see the crate's doc): `iae`,
    /// `max_abs_u`, `max_abs_e`, `final_e`, `settling_time_2pct` (s; absent: never settled).
    pub fn metric(&self, name: &str) -> Option<f64> {
        self.report["metrics"][name].as_f64()
    }

    /// All tracking metrics as recorded, for compare.json.
    pub fn metrics_json(&self) -> Value {
        self.report["metrics"].clone()
    }

    /// Whether the controller rehearsed each step on the plant's rehearsal sample
    /// (`processes.controller.info.law_rehearsal`; absent in runs older than the option).
    pub fn law_rehearsal(&self) -> Option<bool> {
        self.report["processes"]["controller"]["info"]["law_rehearsal"].as_bool()
    }

    /// The initial state [θ, θ̇] of the plant (`processes.plant.info.x0`), rad and rad/s.
    pub fn x0(&self) -> Option<[f64; 2]> {
        self.report["processes"]["plant"]["info"]["x0"]
            .as_array()
            .map(|a| {
                [
                    a.first().and_then(Value::as_f64).unwrap_or(0.0),
                    a.get(1).and_then(Value::as_f64).unwrap_or(0.0),
                ]
            })
    }

    /// The per-law facts compare.json passes through as recorded: `torque_latency_ns`,
    /// `period_jitter_ns` (histogram summaries, ns), `controller_cpu_percent` (CPU time of the
    /// controller process over wall time, %), `metrics`, `x0`, `law_rehearsal`,
    /// `law_rehearsals`/`law_rehearsals_skipped` (counts) and `rt_thread`.
    pub fn law_facts_json(&self) -> Vec<(&'static str, Value)> {
        let r = &self.report;
        let ctl = &r["processes"]["controller"];
        vec![
            ("torque_latency_ns", self.summary_json("torque_latency_ns")),
            ("period_jitter_ns", self.summary_json("period_jitter_ns")),
            (
                "controller_cpu_percent",
                r["cpu_percent"]["controller"].clone(),
            ),
            ("metrics", self.metrics_json()),
            ("x0", r["processes"]["plant"]["info"]["x0"].clone()),
            ("law_rehearsal", ctl["info"]["law_rehearsal"].clone()),
            ("law_rehearsals", ctl["counters"]["law_rehearsals"].clone()),
            (
                "law_rehearsals_skipped",
                ctl["counters"]["law_rehearsals_skipped"].clone(),
            ),
            ("rt_thread", r["rt_thread"].clone()),
        ]
    }

    /// The run-wide facts compare.json passes through as recorded: `plant`, `wake_mode`,
    /// `law_rehearsal`, `rt` (CPU, policy, priority of each loop thread) and `machine`.
    pub fn setup_json(&self) -> Vec<(&'static str, Value)> {
        let r = &self.report;
        vec![
            ("plant", r["plant"].clone()),
            ("wake_mode", r["wake_mode"].clone()),
            (
                "law_rehearsal",
                r["processes"]["controller"]["info"]["law_rehearsal"].clone(),
            ),
            ("rt", r["rt"].clone()),
            ("machine", r["machine"].clone()),
        ]
    }

    /// The machine and real-time set-up, as shown.
    pub fn setup(&self) -> Setup {
        let r = &self.report;
        let (m, rt) = (&r["machine"], &r["rt"]);
        Setup {
            plant: name_of(&r["plant"]),
            wake_mode: name_of(&r["wake_mode"]),
            cpu_model: name_of(&m["cpu_model"]),
            kernel: name_of(&m["kernel"]),
            preemption: name_of(&m["preemption"]),
            cpus: m["cpus"].to_string(),
            plant_cpu: rt["plant"]["cpu"].to_string(),
            controller_cpu: rt["controller"]["cpu"].to_string(),
            plant_policy: name_of(&rt["plant"]["policy"]),
            plant_priority: rt["plant"]["priority"].to_string(),
            controller_policy: name_of(&rt["controller"]["policy"]),
            controller_priority: rt["controller"]["priority"].to_string(),
        }
    }

    /// The QP statistics and limits of a constrained law's run ([`LawKind::constrained`]),
    /// `None` for the other laws.
    pub fn qp(&self) -> Option<Qp> {
        if !self.law.constrained() {
            return None;
        }
        let q = &self.report["qp"];
        let l = &self.report["processes"]["controller"]["info"]["limits"];
        Some(Qp {
            sweeps_p50: q["sweeps"]["p50"].clone(),
            sweeps_p90: q["sweeps"]["p90"].clone(),
            sweeps_p99: q["sweeps"]["p99"].clone(),
            sweeps_max: q["sweeps"]["max"].as_u64().unwrap_or(0),
            sweeps_mean: q["sweeps"]["mean"].as_f64().unwrap_or(0.0),
            limit_hits: q["limit_hits"].clone(),
            max_iter: q["max_iter"].clone(),
            tol: q["tol"].clone(),
            umin: l["umin"].clone(),
            umax: l["umax"].clone(),
            dumin: l["dumin"].clone(),
            dumax: l["dumax"].clone(),
            json: json!({
                "sweeps": q["sweeps"],
                "limit_hits": q["limit_hits"],
                "max_iter": q["max_iter"],
                "tol": q["tol"],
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

    /// A scratch run directory holding `report`.
    fn run_dir(tag: &str, report: &Value) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("analysis-run-{tag}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("report.json"), report.to_string()).unwrap();
        dir
    }

    #[test]
    fn a_report_without_law_or_period_is_refused_naming_the_file() {
        let full = json!({"law": "ppid", "period_ns": 100_000_000u64, "scenario": "step",
                          "model": "inverted"});
        for key in ["law", "period_ns", "scenario", "model"] {
            let mut r = full.clone();
            r.as_object_mut().unwrap().remove(key);
            let dir = run_dir(key, &r);
            let e = format!("{:#}", Run::load(&dir).unwrap_err());
            let file = dir.join("report.json").display().to_string();
            assert!(e.contains(&file) && e.contains(key), "{key}: {e}");
            let _ = std::fs::remove_dir_all(&dir);
        }
        let dir = run_dir("ok", &full);
        let run = Run::load(&dir).unwrap();
        assert_eq!((run.law(), run.period_ns()), (LawKind::Ppid, 100_000_000));
        assert_eq!(run.count("cycles"), 0);
        assert!(run.qp().is_none() && !run.interrupted());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn an_unknown_law_is_refused_naming_the_file() {
        let dir = run_dir(
            "unknown",
            &json!({"law": "nope", "period_ns": 1, "scenario": "step", "model": "inverted"}),
        );
        let e = format!("{:#}", Run::load(&dir).unwrap_err());
        assert!(
            e.contains("report.json") && e.contains("unknown law \"nope\""),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
