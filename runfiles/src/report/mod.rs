//! Results of a run: what each process writes at the end (`plant.json`, `controller.json`,
//! per-histogram `.hgrm` and `.hlog`), and the merge into `report.json` and `report.txt`.
//!
//! # Schema
//! The three JSON files are written and read through the same serde types ([`PlantReport`],
//! [`ControllerReport`], [`Report`]), with `deny_unknown_fields` everywhere: a key that is
//! missing, renamed or unknown is an error at read time, naming the file and the key's path.
//! Every file starts with five keys of provenance: `schema_version` ([`SCHEMA_VERSION`]),
//! `tool_version`, `cmdline` (the writing process's argv), `start_time` and `end_time`
//! (UTC, RFC 3339). The JSON Schema of `report.json` is committed as
//! `docs/report.schema.json` (generated from these types with the `schema` feature; a test
//! checks it is current and validates a real run's report against it).
//!
//! Files of schema 1 (written before provenance existed; no `schema_version` key) are read
//! through [`upgrade`]: an explicit, tested list of what changed, and every key that such a
//! file did not have is named in [`Report::not_recorded`].
//!
//! All durations are CLOCK_MONOTONIC nanoseconds unless a key says otherwise (`_ms`, `_s`);
//! see the crate docs for each metric.

pub mod link;
mod schema;
pub mod text;
pub mod upgrade;

use std::path::Path;

use anyhow::{Context, Result};
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::facts::{LoopTime, ProcessFacts};
use crate::facts::{MachineInfo, RtGranted};
use crate::hist::{Hist, Summary};

pub use link::{LinkHop, LinkReport};
pub use schema::*;
pub use text::{human_ns, text_report};

/// The version of the results files' layout written by this build. 1: before provenance
/// (read through [`upgrade`]); 2: typed, with provenance.
pub const SCHEMA_VERSION: u32 = 2;

/// `tool_version` of the files this build writes.
pub const TOOL_VERSION: &str = concat!("pendulum-rt ", env!("CARGO_PKG_VERSION"));

pub use crate::utc_now;

impl Report {
    /// Merges the two process reports (`cmdline` is the merging command's).
    pub fn merge(plant: PlantReport, ctrl: ControllerReport, machine: MachineInfo) -> Self {
        let (p, c) = (&plant, &ctrl);
        let ph = p.histograms;
        let ch = c.histograms;
        Report {
            schema_version: p.schema_version.min(c.schema_version),
            tool_version: TOOL_VERSION.into(),
            cmdline: std::env::args().collect(),
            start_time: p.start_time.clone().min(c.start_time.clone()),
            end_time: p.end_time.clone().max(c.end_time.clone()),
            not_recorded: Vec::new(),
            two_clock_metrics: {
                let mut v = Vec::new();
                if !c.info.plant_on_this_host || !p.info.controller_on_this_host {
                    v.push("state_latency_ns".to_string());
                    v.push("torque_latency_ns".to_string());
                }
                v
            },
            cycles: p.counters.cycles,
            controller_cycles: c.counters.cycles,
            lost_samples: p.counters.lost_samples + c.counters.lost_samples,
            rejected_samples: p.counters.rejected_samples + c.counters.rejected_samples,
            deadline_misses: p.counters.deadline_misses,
            safe_torque_cycles: p.counters.safe_torque_cycles,
            overruns: p.counters.overruns,
            skipped_periods: p.counters.skipped_periods,
            plant_stalls: c.counters.plant_stalls,
            plant_replaced: c.counters.plant_replaced,
            late_torques: p.counters.late_torques,
            supervisor: p.info.supervisor.clone(),
            sessions: c.counters.sessions,
            stale_skipped: c.counters.stale_skipped,
            loss_resumes: c.counters.loss_resumes,
            nonfinite_torques: c.counters.nonfinite_torques,
            rejected: PerProcess {
                plant: p.counters.rejected,
                controller: c.counters.rejected,
            },
            law: c.info.law.clone(),
            model: p.info.model.clone(),
            plant: p.info.plant.clone(),
            scenario: c.info.scenario.clone(),
            period_ns: p.info.period_ns,
            torque_deadline_ns: p.info.torque_deadline_ns,
            wake_mode: c.info.wake_mode.clone(),
            rt: PerProcess {
                plant: p.rt.clone(),
                controller: c.rt.clone(),
            },
            timer_overhead: PerProcess {
                plant: p.timer_overhead,
                controller: c.timer_overhead,
            },
            histograms: Histograms {
                wake_lateness_ns: ph.wake_lateness_ns,
                period_jitter_ns: ph.period_jitter_ns,
                state_latency_ns: ch.state_latency_ns,
                compute_ns: ch.compute_ns,
                torque_latency_ns: ph.torque_latency_ns,
                round_trip_ns: ph.round_trip_ns,
                probe_wake_lateness_ns: ph.probe_wake_lateness_ns,
            },
            compute_net_ns: net_of(&ch.compute_ns, c.timer_overhead.p50_ns),
            cpu_percent: PerProcess {
                plant: p.loop_cpu_percent,
                controller: c.loop_cpu_percent,
            },
            rt_thread: PerProcess {
                plant: p.loop_thread,
                controller: c.loop_thread,
            },
            metrics: p.info.metrics,
            qp: c.info.qp,
            interrupted: p.interrupted || c.interrupted,
            links: Vec::new(),
            machine,
            processes: Processes {
                plant,
                controller: ctrl,
            },
        }
    }

    /// Reads `report.json` (any schema version: older ones through [`upgrade`]).
    pub fn load(path: &Path) -> Result<Self> {
        let v = read_value(path)?;
        upgrade::report(v).with_context(|| format!("reading {}", path.display()))
    }
}

impl<C, H, I> ProcessReport<C, H, I> {
    /// Assembles a report from the facts, the counters, the histogram summaries and the
    /// loop's timing; `end_time` is now.
    pub fn new(
        facts: ProcessFacts,
        counters: C,
        histograms: H,
        time: LoopTime,
        interrupted: bool,
        info: I,
    ) -> Self {
        let (wall, cpu) = (time.wall_ns, time.cpu_ns);
        Self {
            schema_version: SCHEMA_VERSION,
            tool_version: TOOL_VERSION.into(),
            cmdline: facts.cmdline,
            start_time: facts.start_time,
            end_time: utc_now(),
            process: facts.process.to_string(),
            rt: RtGranted {
                seccomp: time.seccomp,
                ..facts.rt
            },
            timer_overhead: facts.timer_overhead,
            stale_nodes_cleaned: facts.stale_nodes_cleaned,
            counters,
            histograms,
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

impl PlantReport {
    /// Reads `plant.json` (any schema version).
    pub fn load(path: &Path) -> Result<Self> {
        let v = read_value(path)?;
        upgrade::plant(v).with_context(|| format!("reading {}", path.display()))
    }
}

impl ControllerReport {
    /// Reads `controller.json` (any schema version).
    pub fn load(path: &Path) -> Result<Self> {
        let v = read_value(path)?;
        upgrade::controller(v).with_context(|| format!("reading {}", path.display()))
    }
}

/// Reads a JSON file as a value.
fn read_value(path: &Path) -> Result<serde_json::Value> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))
}

/// Deserializes `v` as `T`; an error names the path of the offending key
/// (`processes.plant.info.supervisor: missing field `events``).
pub fn from_value<T: DeserializeOwned>(v: serde_json::Value) -> Result<T> {
    serde_path_to_error::deserialize(v).map_err(|e| {
        let path = e.path().to_string();
        anyhow::anyhow!("at {path}: {}", e.into_inner())
    })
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

/// Merges `DIR/config.plant.toml` and `DIR/config.controller.toml` into `DIR/config.toml`
/// (whatever of the two exists).
pub fn merge_resolved(dir: &Path) -> anyhow::Result<()> {
    let mut text = String::from(
        "# the resolved settings of this run (every flag, defaults included), written by the\n# processes. Rerun it exactly with both processes reading it (--out for a new directory):\n#   plant-proc --config THIS_FILE --out NEW & controller-proc run --config THIS_FILE --out NEW\n",
    );
    let mut any = false;
    for s in ["plant", "controller"] {
        if let Ok(t) = std::fs::read_to_string(dir.join(format!("config.{s}.toml"))) {
            text.push('\n');
            text.push_str(&t);
            any = true;
        }
    }
    if any {
        std::fs::write(dir.join("config.toml"), text)
            .map_err(|e| anyhow::anyhow!("writing {}/config.toml: {e}", dir.display()))?;
    }
    Ok(())
}

/// Merges `DIR/plant.json` and `DIR/controller.json` (and the network link's
/// `link-plant.json` and `link-controller.json`, where they exist: [`LinkReport::load_all`])
/// into `DIR/report.json` and `DIR/report.txt`; returns the text report.
pub fn merge(dir: &Path, machine: &MachineInfo) -> Result<String> {
    let plant = PlantReport::load(&dir.join("plant.json"))?;
    let ctrl = ControllerReport::load(&dir.join("controller.json"))?;
    let mut report = Report::merge(plant, ctrl, machine.clone());
    report.links = LinkReport::load_all(dir)?;
    write_json(&dir.join("report.json"), &report)?;
    merge_resolved(dir)?;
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
