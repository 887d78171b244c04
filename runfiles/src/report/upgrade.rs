//! Reading results files of older schema versions: an explicit list of what changed, applied
//! to the JSON before it is read through the current types.
//!
//! Schema 1 (every file written before `schema_version` existed) differs from schema 2 by:
//! - no provenance keys (`schema_version`, `tool_version`, `cmdline`, `start_time`,
//!   `end_time`): filled with 1 and empty values;
//! - counters and process facts added during schema 1's life (supervision, sessions,
//!   incarnations, timer slack, ...) are absent in the older files: filled with 0, `false`,
//!   -1 (timer slack: "could not be read"), empty or `null` (the CPU latency target: none
//!   was held before the option existed);
//! - each process's rejections by reason were in `info.rejected`; they are in
//!   `counters.rejected` now, and the controller's `info.sessions` and `info.stale_skipped`
//!   (copies of its counters) are gone;
//! - `report.json` is re-merged from its two upgraded process reports (its run-wide keys are
//!   derived from them, as [`super::Report::merge`] does).
//!
//! Every key filled is listed in [`super::Report::not_recorded`] (`plant.counters.takeovers`,
//! ...), so a reader can tell a measured 0 from a value the file did not have.

use anyhow::{Result, bail};
use serde::Serialize;
use serde_json::{Map, Value, json};

use super::{
    ControllerCounters, ControllerReport, PlantCounters, PlantReport, Report, SupervisorReport,
    from_value,
};

/// Reads a `report.json` value of any schema version.
pub fn report(v: Value) -> Result<Report> {
    match version(&v)? {
        None => {
            let mut not_recorded = Vec::new();
            let mut v = v;
            let processes = take(&mut v, "processes")?;
            let mut processes = processes;
            let p = plant_v1(take(&mut processes, "plant")?, &mut not_recorded)?;
            let c = controller_v1(take(&mut processes, "controller")?, &mut not_recorded)?;
            let machine = from_value(take(&mut v, "machine")?)?;
            let mut r = Report::merge(p, c, machine);
            r.schema_version = 1;
            r.tool_version.clear();
            r.cmdline.clear();
            r.not_recorded = not_recorded;
            Ok(r)
        }
        Some(_) => from_value(v),
    }
}

/// Reads a `plant.json` value of any schema version.
pub fn plant(v: Value) -> Result<PlantReport> {
    match version(&v)? {
        None => plant_v1(v, &mut Vec::new()),
        Some(_) => from_value(v),
    }
}

/// Reads a `controller.json` value of any schema version.
pub fn controller(v: Value) -> Result<ControllerReport> {
    match version(&v)? {
        None => controller_v1(v, &mut Vec::new()),
        Some(_) => from_value(v),
    }
}

/// `None` for schema 1 (no key); an error for a version newer than this build reads.
fn version(v: &Value) -> Result<Option<u64>> {
    match v.get("schema_version") {
        None => Ok(None),
        Some(n) => match n.as_u64() {
            // 1 with the key present: a schema-1 file upgraded by this build and written again
            // (the current layout)
            Some(n) if n == 1 || n == u64::from(super::SCHEMA_VERSION) => Ok(Some(n)),
            Some(n) => bail!(
                "schema_version {n}: this build reads 1 to {} (a newer pendulum-rt wrote it?)",
                super::SCHEMA_VERSION
            ),
            None => bail!("schema_version {n}: not a number"),
        },
    }
}

fn take(v: &mut Value, key: &str) -> Result<Value> {
    match v.as_object_mut().and_then(|o| o.remove(key)) {
        Some(x) => Ok(x),
        None => bail!("missing field `{key}`"),
    }
}

fn obj<'a>(v: &'a mut Value, key: &str) -> Result<&'a mut Map<String, Value>> {
    match v.get_mut(key).and_then(Value::as_object_mut) {
        Some(o) => Ok(o),
        None => bail!("missing object `{key}`"),
    }
}

/// Inserts `key: default` into `o` when absent, noting `prefix.key`.
fn fill(
    o: &mut Map<String, Value>,
    key: &str,
    default: Value,
    prefix: &str,
    notes: &mut Vec<String>,
) {
    if !o.contains_key(key) {
        o.insert(key.into(), default);
        notes.push(format!("{prefix}.{key}"));
    }
}

/// Fills every key of `T::default()` that `o` lacks.
fn fill_all<T: Default + Serialize>(
    o: &mut Map<String, Value>,
    prefix: &str,
    notes: &mut Vec<String>,
) {
    if let Value::Object(template) = json!(T::default()) {
        for (k, d) in template {
            fill(o, &k, d, prefix, notes);
        }
    }
}

/// The process-independent part of a schema-1 process report.
fn process_v1(v: &mut Value, who: &str, notes: &mut Vec<String>) -> Result<()> {
    let o = v
        .as_object_mut()
        .ok_or_else(|| anyhow::anyhow!("not an object"))?;
    o.insert("schema_version".into(), json!(1));
    for k in ["tool_version", "start_time", "end_time"] {
        fill(o, k, json!(""), who, notes);
    }
    fill(o, "cmdline", json!([]), who, notes);
    let rt = obj(v, "rt")?;
    fill(rt, "timer_slack_ns", json!(-1), &format!("{who}.rt"), notes);
    fill(
        rt,
        "cpu_dma_latency_us",
        Value::Null,
        &format!("{who}.rt"),
        notes,
    );
    // rejections by reason: from info to counters
    let rejected = obj(v, "info")?.remove("rejected");
    let counters = obj(v, "counters")?;
    match rejected {
        Some(r) => {
            counters.insert("rejected".into(), r);
        }
        None => fill(
            counters,
            "rejected",
            json!(common::wire::RejectionCounts::default()),
            &format!("{who}.counters"),
            notes,
        ),
    }
    Ok(())
}

fn plant_v1(mut v: Value, notes: &mut Vec<String>) -> Result<PlantReport> {
    process_v1(&mut v, "plant", notes)?;
    fill_all::<PlantCounters>(obj(&mut v, "counters")?, "plant.counters", notes);
    fill(
        obj(&mut v, "histograms")?,
        "probe_wake_lateness_ns",
        Value::Null,
        "plant.histograms",
        notes,
    );
    let info = obj(&mut v, "info")?;
    fill(info, "controller_died", json!(false), "plant.info", notes);
    fill(info, "incarnation", json!(""), "plant.info", notes);
    if let Some(Value::Object(probe)) = info.get_mut("probe_rt") {
        let at = "plant.info.probe_rt";
        fill(probe, "timer_slack_ns", json!(-1), at, notes);
        fill(probe, "cpu_dma_latency_us", Value::Null, at, notes);
    }
    match info.get_mut("supervisor") {
        Some(Value::Object(sup)) => {
            fill_all::<SupervisorReport>(sup, "plant.info.supervisor", notes);
        }
        _ => fill(
            info,
            "supervisor",
            json!(SupervisorReport::default()),
            "plant.info",
            notes,
        ),
    }
    from_value(v)
}

fn controller_v1(mut v: Value, notes: &mut Vec<String>) -> Result<ControllerReport> {
    process_v1(&mut v, "controller", notes)?;
    fill_all::<ControllerCounters>(obj(&mut v, "counters")?, "controller.counters", notes);
    let info = obj(&mut v, "info")?;
    // copies of counters
    info.remove("sessions");
    info.remove("stale_skipped");
    let p = "controller.info";
    fill(info, "incarnation", json!(""), p, notes);
    fill(info, "closed_loop_spectral_radius", Value::Null, p, notes);
    fill(info, "allow_unstable", json!(false), p, notes);
    fill(info, "session_first_seq", json!(0), p, notes);
    fill(info, "plant_died", json!(false), p, notes);
    from_value(v)
}
