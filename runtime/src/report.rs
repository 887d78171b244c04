//! Results of a run: what each process writes at the end (`plant.json`, `controller.json`,
//! per-histogram `.hgrm` and `.hlog`), and the merge into `report.json` and `report.txt`.
//!
//! All durations are CLOCK_MONOTONIC nanoseconds; see the crate docs for each metric.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};

use crate::clock::TimerOverhead;
use crate::hist::{Hist, Summary};
use crate::rt::{MachineInfo, RtGranted};

/// What one process measured, written by it as `plant.json` or `controller.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ProcessReport {
    /// `"plant"` or `"controller"`.
    pub process: String,
    /// Real-time set-up as granted (read back from the kernel).
    pub rt: RtGranted,
    /// Cost of one timestamp, measured at start-up.
    pub timer_overhead: TimerOverhead,
    /// Dead nodes of the domain cleaned at start-up.
    pub stale_nodes_cleaned: u64,
    /// Event counters (cycles, lost/rejected samples, misses, ...).
    pub counters: BTreeMap<String, u64>,
    /// Histogram summaries keyed by metric name (ns).
    pub histograms: BTreeMap<String, Summary>,
    /// Wall time of the loop, s.
    pub loop_wall_s: f64,
    /// CPU time of the loop thread over the loop, s.
    pub loop_cpu_s: f64,
    /// 100·loop_cpu_s/loop_wall_s.
    pub loop_cpu_percent: f64,
    /// What the kernel counted for the loop thread over the loop: read/write system calls and
    /// bytes, page faults, context switches (see [`crate::activity::ThreadActivity`]); `None`
    /// where `/proc/thread-self/io` is unavailable or the loop did not run.
    #[serde(default)]
    pub loop_thread: Option<crate::activity::ThreadActivity>,
    /// Whether the loop ended on SIGINT/SIGTERM.
    pub interrupted: bool,
    /// Process-specific facts (model, law, wake mode, tracking metrics, QP statistics, ...).
    pub info: serde_json::Value,
}

impl ProcessReport {
    /// Counter value, 0 when absent.
    pub fn counter(&self, name: &str) -> u64 {
        self.counters.get(name).copied().unwrap_or(0)
    }
}

/// Writes `name.hgrm` and `name.hlog` for each histogram into `dir`.
pub fn write_histograms(dir: &Path, hists: &[&Hist]) -> Result<()> {
    for h in hists {
        h.write_hgrm(&dir.join(format!("{}.hgrm", h.name())))?;
        h.write_hlog(&dir.join(format!("{}.hlog", h.name())))?;
    }
    Ok(())
}

/// Writes `value` as pretty JSON to `path`.
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let text = serde_json::to_string_pretty(value)?;
    std::fs::write(path, text + "\n").with_context(|| format!("writing {}", path.display()))
}

/// Reads a [`ProcessReport`].
pub fn read_process(path: &Path) -> Result<ProcessReport> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))
}

/// Checks, before anything else happens, that `dir` exists or can be created and is writable.
pub fn prepare_out_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("--out {}: cannot create the directory", dir.display()))?;
    let probe = dir.join(".write-test");
    std::fs::write(&probe, b"")
        .with_context(|| format!("--out {}: directory is not writable", dir.display()))?;
    let _ = std::fs::remove_file(probe);
    Ok(())
}

/// The six required histogram names of `report.json` and who measures each.
pub const REPORT_HISTOGRAMS: [(&str, &str); 6] = [
    ("wake_lateness_ns", "plant"),
    ("period_jitter_ns", "plant"),
    ("state_latency_ns", "controller"),
    ("compute_ns", "controller"),
    ("torque_latency_ns", "plant"),
    ("round_trip_ns", "plant"),
];

/// Merges `DIR/plant.json` and `DIR/controller.json` into `DIR/report.json` and
/// `DIR/report.txt`; returns the text report.
pub fn merge(dir: &Path, machine: &MachineInfo) -> Result<String> {
    let plant = read_process(&dir.join("plant.json"))?;
    let ctrl = read_process(&dir.join("controller.json"))?;
    let mut histograms = serde_json::Map::new();
    for p in [&plant, &ctrl] {
        for (k, v) in &p.histograms {
            histograms.insert(k.clone(), serde_json::to_value(v)?);
        }
    }
    let overhead = ctrl.timer_overhead.p50_ns;
    let compute_net = ctrl
        .histograms
        .get("compute_ns")
        .map(|s| net_of(s, overhead));
    let info =
        |p: &ProcessReport, k: &str| p.info.get(k).cloned().unwrap_or(serde_json::Value::Null);
    let report = serde_json::json!({
        "cycles": plant.counter("cycles"),
        "controller_cycles": ctrl.counter("cycles"),
        "lost_samples": plant.counter("lost_samples") + ctrl.counter("lost_samples"),
        "rejected_samples": plant.counter("rejected_samples") + ctrl.counter("rejected_samples"),
        "deadline_misses": plant.counter("deadline_misses"),
        "safe_torque_cycles": plant.counter("safe_torque_cycles"),
        "overruns": plant.counter("overruns"),
        "late_torques": plant.counter("late_torques"),
        "supervisor": info(&plant, "supervisor"),
        "sessions": ctrl.counter("sessions"),
        "stale_skipped": ctrl.counter("stale_skipped"),
        "rejected": { "plant": info(&plant, "rejected"), "controller": info(&ctrl, "rejected") },
        "law": info(&ctrl, "law"),
        "model": info(&plant, "model"),
        "plant": info(&plant, "plant"),
        "scenario": info(&ctrl, "scenario"),
        "period_ns": info(&plant, "period_ns"),
        "torque_deadline_ns": info(&plant, "torque_deadline_ns"),
        "wake_mode": info(&ctrl, "wake_mode"),
        "rt": { "plant": plant.rt, "controller": ctrl.rt },
        "timer_overhead": { "plant": plant.timer_overhead, "controller": ctrl.timer_overhead },
        "histograms": histograms,
        "compute_net_ns": compute_net,
        "cpu_percent": { "plant": plant.loop_cpu_percent, "controller": ctrl.loop_cpu_percent },
        "rt_thread": { "plant": plant.loop_thread, "controller": ctrl.loop_thread },
        "metrics": info(&plant, "metrics"),
        "qp": info(&ctrl, "qp"),
        "interrupted": plant.interrupted || ctrl.interrupted,
        "machine": machine,
        "processes": { "plant": plant, "controller": ctrl },
    });
    write_json(&dir.join("report.json"), &report)?;
    let text = text_report(&report);
    std::fs::write(dir.join("report.txt"), &text)
        .with_context(|| format!("writing {}/report.txt", dir.display()))?;
    Ok(text)
}

/// A summary with the timer overhead (ns) subtracted from every value (floored at 0).
pub fn net_of(s: &Summary, overhead_ns: u64) -> Summary {
    let sub = |v: u64| v.saturating_sub(overhead_ns);
    Summary {
        count: s.count,
        min: sub(s.min),
        mean: (s.mean - overhead_ns as f64).max(0.0),
        p50: sub(s.p50),
        p90: sub(s.p90),
        p99: sub(s.p99),
        p999: sub(s.p999),
        max: sub(s.max),
    }
}

/// Formats ns for humans: "812 ns", "3.41 µs", "1.205 ms".
pub fn human_ns(v: f64) -> String {
    if v < 1e3 {
        format!("{v:.0} ns")
    } else if v < 1e6 {
        format!("{:.2} µs", v / 1e3)
    } else if v < 1e9 {
        format!("{:.3} ms", v / 1e6)
    } else {
        format!("{:.3} s", v / 1e9)
    }
}

/// The human table of `report.json`.
pub fn text_report(r: &serde_json::Value) -> String {
    let mut s = String::new();
    let g = |k: &str| r.get(k).cloned().unwrap_or(serde_json::Value::Null);
    let m = g("machine");
    let _ = writeln!(
        s,
        "pendulum-rt report: law {} | model {} ({} plant) | scenario {} | period {} | wake {}",
        g("law").as_str().unwrap_or("?"),
        g("model").as_str().unwrap_or("?"),
        g("plant").as_str().unwrap_or("?"),
        g("scenario").as_str().unwrap_or("?"),
        human_ns(g("period_ns").as_f64().unwrap_or(0.0)),
        g("wake_mode").as_str().unwrap_or("?"),
    );
    let _ = writeln!(
        s,
        "machine: {} | kernel {} | preemption {} | {} CPUs | host {}",
        m["cpu_model"].as_str().unwrap_or("?"),
        m["kernel"].as_str().unwrap_or("?"),
        m["preemption"].as_str().unwrap_or("?"),
        m["cpus"],
        m["hostname"].as_str().unwrap_or("?"),
    );
    for p in ["plant", "controller"] {
        let rt = &r["rt"][p];
        let _ = writeln!(
            s,
            "{p:<10}: {} prio {} | cpu {} | mlock {} | timer slack {} ns | loop CPU {:.3} %{}",
            rt["policy"].as_str().unwrap_or("?"),
            rt["priority"],
            rt["cpu"],
            rt["mlock"],
            rt["timer_slack_ns"],
            r["cpu_percent"][p].as_f64().unwrap_or(0.0),
            rt["warnings"]
                .as_array()
                .filter(|w| !w.is_empty())
                .map(|w| format!(
                    " | warnings: {}",
                    w.iter()
                        .filter_map(|x| x.as_str())
                        .collect::<Vec<_>>()
                        .join("; ")
                ))
                .unwrap_or_default()
        );
    }
    let _ = writeln!(
        s,
        "cycles {} | lost {} | rejected {} | deadline misses {} | safe-torque cycles {} | overruns {} | late torques {}{}",
        g("cycles"),
        g("lost_samples"),
        g("rejected_samples"),
        g("deadline_misses"),
        g("safe_torque_cycles"),
        g("overruns"),
        g("late_torques"),
        if g("interrupted").as_bool() == Some(true) {
            " | INTERRUPTED"
        } else {
            ""
        }
    );
    let sup = &r["supervisor"];
    if sup.is_object() {
        let _ = writeln!(
            s,
            "supervisor: controller losses {} | takeovers {} (max torque step {:.4} N·m) | loss detected after {:.1} ms at most | safe-state cycles {} ({}) | saturated cycles {} (limit ±{} N·m) | sessions {} | stale skipped {}{}",
            sup["controller_losses"],
            sup["takeovers"],
            sup["takeover_torque_step_max"].as_f64().unwrap_or(0.0),
            sup["loss_detect_ms_max"].as_f64().unwrap_or(0.0),
            sup["safe_state_cycles"],
            sup["on_loss"].as_str().unwrap_or("?"),
            sup["saturated_cycles"],
            sup["torque_limit"],
            g("sessions"),
            g("stale_skipped"),
            if sup["ended_lost"].as_bool() == Some(true) {
                " | ENDED WITH THE CONTROLLER LOST"
            } else {
                ""
            }
        );
    }
    for p in ["plant", "controller"] {
        let a = &r["rt_thread"][p];
        if a.is_object() {
            let _ = writeln!(
                s,
                "{p:<10}: loop thread (kernel's counts): {} write / {} read syscalls, {} B written, {} B read | page faults {} minor, {} major | switches {} voluntary, {} involuntary",
                a["write_syscalls"],
                a["read_syscalls"],
                a["bytes_written"],
                a["bytes_read"],
                a["minor_faults"],
                a["major_faults"],
                a["voluntary_switches"],
                a["involuntary_switches"],
            );
        }
    }
    let to = &r["timer_overhead"]["controller"];
    let _ = writeln!(
        s,
        "timer overhead (one now() pair): p50 {} ns, min {} ns",
        to["p50_ns"], to["min_ns"]
    );
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "{:<24} {:>8} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10}",
        "metric", "count", "min", "mean", "p50", "p90", "p99", "p99.9", "max"
    );
    let h = &r["histograms"];
    let mut names: Vec<String> = REPORT_HISTOGRAMS
        .iter()
        .map(|(n, _)| n.to_string())
        .collect();
    if let Some(obj) = h.as_object() {
        for k in obj.keys() {
            if !names.contains(k) {
                names.push(k.clone());
            }
        }
    }
    let row = |s: &mut String, name: &str, v: &serde_json::Value| {
        let f = |k: &str| human_ns(v[k].as_f64().unwrap_or(0.0));
        let _ = writeln!(
            s,
            "{:<24} {:>8} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10}",
            name,
            v["count"].to_string(),
            f("min"),
            f("mean"),
            f("p50"),
            f("p90"),
            f("p99"),
            f("p999"),
            f("max")
        );
    };
    for n in &names {
        if !h[n.as_str()].is_null() {
            row(&mut s, n, &h[n.as_str()]);
        }
    }
    if !r["compute_net_ns"].is_null() {
        row(&mut s, "compute_ns (net)", &r["compute_net_ns"]);
    }
    let met = &r["metrics"];
    if met.is_object() {
        let _ = writeln!(s);
        let _ = writeln!(
            s,
            "tracking: IAE {:.6} | max|e| {:.6} | final e {:.3e} | settling(2%) {} | max|u| {:.4} | effort {:.4} | Σ|Δu| {:.4}",
            met["iae"].as_f64().unwrap_or(f64::NAN),
            met["max_abs_e"].as_f64().unwrap_or(f64::NAN),
            met["final_e"].as_f64().unwrap_or(f64::NAN),
            met["settling_time_2pct"]
                .as_f64()
                .map_or("never".to_string(), |t| format!("{t:.2} s")),
            met["max_abs_u"].as_f64().unwrap_or(f64::NAN),
            met["effort"].as_f64().unwrap_or(f64::NAN),
            met["sum_abs_du"].as_f64().unwrap_or(f64::NAN),
        );
    }
    let qp = &r["qp"];
    let qp_used = r["law"] == "cgpc" || qp["sweeps"]["max"].as_u64().unwrap_or(0) > 0;
    if qp.is_object() && qp["sweeps"].is_object() && qp_used {
        let _ = writeln!(
            s,
            "QP: sweeps p50 {} p99 {} max {} | iteration limit hit {} times",
            qp["sweeps"]["p50"], qp["sweeps"]["p99"], qp["sweeps"]["max"], qp["limit_hits"]
        );
    }
    s
}

/// Wall and thread-CPU time of a loop, and what the kernel counted for the loop thread
/// ([`crate::activity`]), for [`ProcessReport`]'s `loop_*` fields.
#[derive(Debug, Default)]
pub struct LoopTime {
    wall0: u64,
    cpu0: u64,
    window: Option<crate::activity::Window>,
    /// Wall time of the loop, ns (CLOCK_MONOTONIC).
    pub wall_ns: u64,
    /// CPU time of the loop thread, ns (CLOCK_THREAD_CPUTIME_ID).
    pub cpu_ns: u64,
    /// The kernel's counters for the loop thread over the loop (`None` where unavailable).
    pub activity: Option<crate::activity::ThreadActivity>,
}

impl LoopTime {
    /// Starts timing (call on the loop thread, just before the loop); the thread is named
    /// [`crate::activity::rt_thread_name`] of `process` until [`LoopTime::stop`].
    pub fn start(process: &str) -> Self {
        let cpu0 = crate::clock::thread_cpu_ns();
        let wall0 = crate::clock::now_ns();
        let window = Some(crate::activity::Window::start(
            crate::activity::rt_thread_name(process),
        ));
        Self {
            wall0,
            cpu0,
            window,
            ..Self::default()
        }
    }

    /// Stops timing (on the same thread, just after the loop).
    pub fn stop(&mut self) {
        self.activity = self.window.take().and_then(crate::activity::Window::stop);
        self.wall_ns = crate::clock::now_ns().saturating_sub(self.wall0);
        self.cpu_ns = crate::clock::thread_cpu_ns().saturating_sub(self.cpu0);
    }
}

/// What a process knows about itself at the end of a run, besides its measurements.
#[derive(Debug, Clone)]
pub struct ProcessFacts {
    /// `"plant"` or `"controller"`.
    pub process: &'static str,
    /// RT set-up as granted.
    pub rt: RtGranted,
    /// Timer overhead measured at start-up.
    pub timer_overhead: TimerOverhead,
    /// Dead nodes cleaned at start-up.
    pub stale_nodes_cleaned: u64,
}

impl ProcessReport {
    /// Assembles a report from the facts, the counters, the histograms and the loop's timing.
    pub fn new(
        facts: ProcessFacts,
        counters: &[(&str, u64)],
        hists: &[&Hist],
        time: LoopTime,
        interrupted: bool,
        info: serde_json::Value,
    ) -> Self {
        let (wall, cpu) = (time.wall_ns, time.cpu_ns);
        Self {
            process: facts.process.to_string(),
            rt: facts.rt,
            timer_overhead: facts.timer_overhead,
            stale_nodes_cleaned: facts.stale_nodes_cleaned,
            counters: counters.iter().map(|(k, v)| (k.to_string(), *v)).collect(),
            histograms: hists
                .iter()
                .map(|h| (h.name().to_string(), h.summary()))
                .collect(),
            loop_wall_s: wall as f64 / 1e9,
            loop_cpu_s: cpu as f64 / 1e9,
            loop_cpu_percent: if wall > 0 {
                100.0 * cpu as f64 / wall as f64
            } else {
                0.0
            },
            loop_thread: time.activity,
            interrupted,
            info,
        }
    }
}

/// The start-up both processes share, before their ports exist: applies the RT request,
/// prints each refused privilege as a warning, pre-faults the stack and the allocator pool,
/// and measures the timer overhead.
pub fn rt_startup(process: &'static str, req: &crate::rt::RtRequest) -> ProcessFacts {
    let rt = crate::rt::apply(req);
    for w in &rt.warnings {
        eprintln!("{process}-proc: warning: {w}");
    }
    if rt.mlock {
        crate::rt::prefault_stack();
    }
    crate::rtalloc::prefault_pool();
    let timer_overhead = crate::clock::timer_overhead(100_000);
    ProcessFacts {
        process,
        rt,
        timer_overhead,
        stale_nodes_cleaned: 0,
    }
}

/// Reports the start-up clean-up and waits for the peer with `wait` (the ports'
/// `wait_for_peer`). Returns `Ok(true)` if a termination request came first, `Ok(false)` once
/// the peer is there, and an error naming the domain when `timeout_s` passes.
pub fn await_peer(
    facts: &mut ProcessFacts,
    cleaned: crate::transport::CleanupReport,
    peer: &str,
    domain: &str,
    timeout_s: f64,
    wait: impl FnOnce(std::time::Duration, &dyn Fn() -> bool) -> Result<bool>,
) -> Result<bool> {
    let process = facts.process;
    facts.stale_nodes_cleaned = cleaned.cleaned;
    if cleaned.cleaned > 0 {
        eprintln!(
            "{process}-proc: removed {} dead node(s) of domain {domain:?}",
            cleaned.cleaned
        );
    }
    eprintln!("{process}-proc: waiting for the {peer} in domain {domain:?} ...");
    let stop = || crate::transport::termination_requested();
    let connected = wait(std::time::Duration::from_secs_f64(timeout_s), &stop)?;
    let interrupted = crate::transport::termination_requested();
    if !connected && !interrupted {
        anyhow::bail!("no {peer} connected to domain {domain:?} within {timeout_s} s");
    }
    Ok(interrupted)
}
