//! `report.txt`: the human table of a [`Report`].

use std::fmt::Write as _;

use super::Report;
use crate::hist::Summary;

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
pub fn text_report(r: &Report) -> String {
    let mut s = String::new();
    let m = &r.machine;
    let _ = writeln!(
        s,
        "pendulum-rt report: law {} | model {} ({} plant) | scenario {} | period {} | wake {}",
        r.law,
        r.model,
        r.plant,
        r.scenario,
        human_ns(r.period_ns as f64),
        r.wake_mode,
    );
    let _ = writeln!(
        s,
        "machine: {} | kernel {} | preemption {} | {} CPUs | host {}",
        m.cpu_model, m.kernel, m.preemption, m.cpus, m.hostname,
    );
    if !r.start_time.is_empty() {
        let _ = writeln!(
            s,
            "run: {} .. {} | {} (schema {})",
            r.start_time, r.end_time, r.tool_version, r.schema_version
        );
    }
    for (p, rt, cpu) in [
        ("plant", &r.rt.plant, r.cpu_percent.plant),
        ("controller", &r.rt.controller, r.cpu_percent.controller),
    ] {
        let _ = writeln!(
            s,
            "{p:<10}: {} prio {} | cpu {} | mlock {} | seccomp {} | timer slack {} ns | CPU latency target {} | loop CPU {cpu:.3} %{}",
            rt.policy,
            rt.priority,
            rt.cpu
                .as_ref()
                .map_or("null".to_string(), |c| format!("{c:?}").replace(' ', "")),
            rt.mlock,
            if rt.seccomp { "on" } else { "off" },
            rt.timer_slack_ns,
            rt.cpu_dma_latency_us
                .map_or("not held".to_string(), |us| format!("{us} µs held")),
            if rt.warnings.is_empty() {
                String::new()
            } else {
                format!(" | warnings: {}", rt.warnings.join("; "))
            }
        );
    }
    let _ = writeln!(
        s,
        "cycles {} | lost {} | rejected {} | deadline misses {} | safe-torque cycles {} | overruns {} | skipped periods {} (stalls seen by the controller {}) | late torques {} | plant restarts replaced {}{}",
        r.cycles,
        r.lost_samples,
        r.rejected_samples,
        r.deadline_misses,
        r.safe_torque_cycles,
        r.overruns,
        r.skipped_periods,
        r.plant_stalls,
        r.late_torques,
        r.plant_replaced,
        if r.interrupted { " | INTERRUPTED" } else { "" }
    );
    let sup = &r.supervisor;
    let _ = writeln!(
        s,
        "supervisor: controller losses {} | takeovers {} (max torque step {:.4} N·m) | loss detected after {:.1} ms at most | safe-state cycles {} ({}) | saturated cycles {} (limit ±{} N·m) | sessions {} | stale skipped {} | law resumed on return {}{}{}",
        sup.controller_losses,
        sup.takeovers,
        sup.takeover_torque_step_max,
        sup.loss_detect_ms_max,
        sup.safe_state_cycles,
        sup.on_loss,
        sup.saturated_cycles,
        sup.torque_limit,
        r.sessions,
        r.stale_skipped,
        r.loss_resumes,
        if r.nonfinite_torques > 0 {
            format!(" | NON-FINITE TORQUES NOT SENT {}", r.nonfinite_torques)
        } else {
            String::new()
        },
        if sup.ended_lost {
            " | ENDED WITH THE CONTROLLER LOST"
        } else {
            ""
        }
    );
    for (p, a) in [
        ("plant", &r.rt_thread.plant),
        ("controller", &r.rt_thread.controller),
    ] {
        if let Some(a) = a {
            let _ = writeln!(
                s,
                "{p:<10}: loop thread (kernel's counts): {} write / {} read syscalls, {} B written, {} B read | page faults {} minor, {} major | switches {} voluntary, {} involuntary",
                a.write_syscalls,
                a.read_syscalls,
                a.bytes_written,
                a.bytes_read,
                a.minor_faults,
                a.major_faults,
                a.voluntary_switches,
                a.involuntary_switches,
            );
        }
    }
    for l in &r.links {
        let _ = writeln!(s, "{}", l.summary());
    }
    let to = &r.timer_overhead.controller;
    let _ = writeln!(
        s,
        "timer overhead (one now() pair): p50 {} ns, min {} ns",
        to.p50_ns, to.min_ns
    );
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "{:<24} {:>8} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10}",
        "metric", "count", "min", "mean", "p50", "p90", "p99", "p99.9", "max"
    );
    let row = |s: &mut String, name: &str, v: &Summary| {
        let f = |x: f64| human_ns(x);
        let _ = writeln!(
            s,
            "{:<24} {:>8} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10}",
            name,
            v.count,
            f(v.min as f64),
            f(v.mean),
            f(v.p50 as f64),
            f(v.p90 as f64),
            f(v.p99 as f64),
            f(v.p999 as f64),
            f(v.max as f64)
        );
    };
    for n in super::Histograms::NAMES {
        if let Some(h) = r.histograms.get(n) {
            if r.two_clock_metrics.iter().any(|m| m == n) {
                row(&mut s, &format!("{n} *"), h);
            } else {
                row(&mut s, n, h);
            }
        }
    }
    row(&mut s, "compute_ns (net)", &r.compute_net_ns);
    if !r.two_clock_metrics.is_empty() {
        let _ = writeln!(
            s,
            "* plant and controller on two hosts: these subtract one host's CLOCK_MONOTONIC from the other's (one-host-only figures; round_trip_ns is the plant's own and exact)"
        );
    }
    let met = &r.metrics;
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "tracking: IAE {:.6} | max|e| {:.6} | final e {:.3e} | settling(2%) {} | max|u| {:.4} | effort {:.4} | Σ|Δu| {:.4}",
        met.iae,
        met.max_abs_e,
        met.final_e,
        met.settling_time_2pct
            .map_or("never".to_string(), |t| format!("{t:.2} s")),
        met.max_abs_u,
        met.effort,
        met.sum_abs_du,
    );
    let qp = &r.qp;
    if r.law == "cgpc" || qp.sweeps.max > 0 {
        let _ = writeln!(
            s,
            "QP: sweeps p50 {} p99 {} max {} | iteration limit hit {} times",
            qp.sweeps.p50, qp.sweeps.p99, qp.sweeps.max, qp.limit_hits
        );
    }
    s
}
