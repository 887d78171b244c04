//! report.json has one schema: written and read through the same types
//! (`runtime::report`), described by the JSON Schema committed as `docs/report.schema.json`;
//! older committed runs are read through the explicit upgrade path.

use std::path::{Path, PathBuf};

use integration_tests::{
    controller, logs, read_json, scratch, spawn_pair, wait_pair, workspace_root,
};
use runtime::report::{Report, SCHEMA_VERSION};

fn schema_path() -> PathBuf {
    workspace_root().join("docs/report.schema.json")
}

/// The schema the types generate, as committed text.
fn generated_schema() -> String {
    let schema = schemars::schema_for!(Report);
    serde_json::to_string_pretty(&schema).expect("schema as JSON") + "\n"
}

#[test]
fn the_committed_schema_is_the_one_the_report_types_generate() {
    let generated = generated_schema();
    if std::env::var_os("UPDATE_SCHEMA").is_some() {
        std::fs::write(schema_path(), &generated).expect("writing docs/report.schema.json");
    }
    let committed = std::fs::read_to_string(schema_path()).unwrap_or_default();
    assert!(
        committed == generated,
        "docs/report.schema.json is not the schema of runtime::report::Report; regenerate it with \
         `UPDATE_SCHEMA=1 cargo test --release -p integration-tests --test report_schema`"
    );
}

/// A fresh two-process run (20 cycles at 10 ms) merged by `controller-proc report`, made
/// once for the tests of this file.
fn fresh_run() -> PathBuf {
    static RUN: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    RUN.get_or_init(make_run).clone()
}

fn make_run() -> PathBuf {
    let (domain, out) = scratch("schema");
    let (p, c) = spawn_pair(
        &domain,
        &out,
        &["--cycles", "20", "--period-ms", "10"],
        &[],
        &["--law", "gpc"],
    );
    let (po, co) = wait_pair(p, c);
    let logs = logs(&po, &co);
    assert!(po.status.success() && co.status.success(), "{logs}");
    let rep = controller(&["report", "--out", out.to_str().unwrap()]);
    assert!(
        rep.status.success(),
        "{}",
        String::from_utf8_lossy(&rep.stderr)
    );
    out
}

#[test]
fn a_real_runs_report_validates_against_the_committed_schema_and_reads_back_typed() {
    let out = fresh_run();
    let schema: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(schema_path()).expect("committed schema"))
            .expect("schema is JSON");
    let validator = jsonschema::validator_for(&schema).expect("a valid JSON Schema");
    let report = read_json(&out.join("report.json"));
    let errors: Vec<String> = validator
        .iter_errors(&report)
        .map(|e| format!("{}: {e}", e.instance_path()))
        .collect();
    assert!(
        errors.is_empty(),
        "report.json against the schema: {errors:#?}"
    );
    // and the schema can fail: an unknown key and a string for a count are refused
    let mut bad = report.clone();
    bad["machine"]["colour"] = "red".into();
    assert!(
        !validator.is_valid(&bad),
        "an unknown key passed the schema"
    );
    let mut bad = report.clone();
    bad["cycles"] = "twenty".into();
    assert!(
        !validator.is_valid(&bad),
        "a string for a count passed the schema"
    );

    let r = Report::load(&out.join("report.json")).expect("typed read");
    assert_eq!(r.schema_version, SCHEMA_VERSION);
    assert_eq!(r.cycles, 20);
    assert_eq!(r.law, "gpc");
    assert!(r.not_recorded.is_empty());
    assert!(
        r.tool_version.starts_with("pendulum-rt "),
        "{}",
        r.tool_version
    );
    assert!(r.cmdline.iter().any(|a| a == "report"), "{:?}", r.cmdline);
    for p in [&r.processes.plant.cmdline, &r.processes.controller.cmdline] {
        assert!(p.iter().any(|a| a == "--cycles"), "{p:?}");
    }
    // RFC 3339, UTC, and in order
    for t in [&r.start_time, &r.end_time] {
        assert!(
            t.len() == 20 && t.ends_with('Z') && t.as_bytes()[10] == b'T',
            "{t}"
        );
    }
    assert!(r.start_time <= r.end_time);
    // the other schema 2 files alone
    runtime::report::PlantReport::load(&out.join("plant.json")).expect("plant.json");
    runtime::report::ControllerReport::load(&out.join("controller.json")).expect("controller.json");
}

#[test]
fn a_renamed_missing_or_unknown_key_is_an_error_naming_its_path() {
    let out = fresh_run();
    let good = read_json(&out.join("report.json"));
    type Edit = fn(&mut serde_json::Value);
    let cases: [(&str, Edit); 3] = [
        ("renamed", |v| {
            let c = v["processes"]["plant"]["counters"].as_object_mut().unwrap();
            let x = c.remove("takeovers").unwrap();
            c.insert("take_overs".into(), x);
        }),
        ("missing", |v| {
            v["histograms"]
                .as_object_mut()
                .unwrap()
                .remove("round_trip_ns");
        }),
        ("unknown", |v| {
            v["rt"]["plant"]
                .as_object_mut()
                .unwrap()
                .insert("colour".into(), "red".into());
        }),
    ];
    for (what, edit) in cases {
        let mut v = good.clone();
        edit(&mut v);
        let path = out.join(format!("{what}.json"));
        std::fs::write(&path, serde_json::to_string(&v).unwrap()).unwrap();
        let e = format!("{:#}", Report::load(&path).expect_err(what));
        assert!(e.contains(&path.display().to_string()), "{what}: {e}");
        let (at, key) = match what {
            "renamed" => ("processes.plant.counters", "take_overs"),
            "missing" => ("histograms", "round_trip_ns"),
            _ => ("rt.plant", "colour"),
        };
        assert!(e.contains(at) && e.contains(key), "{what}: {e}");
    }
}

fn committed_reports(dir: &Path, found: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let p = e.path();
        if p.is_dir() {
            committed_reports(&p, found);
        } else if p.file_name().is_some_and(|n| n == "report.json") {
            found.push(p);
        }
    }
}

#[test]
fn every_committed_run_reads_through_the_upgrade_with_its_measurements_unchanged() {
    let mut found = Vec::new();
    for d in ["docs/results", "tests/runs"] {
        committed_reports(&workspace_root().join(d), &mut found);
    }
    assert!(found.len() >= 20, "committed runs: {found:?}");
    let mut upgraded = 0;
    for path in &found {
        let raw = read_json(path);
        let r = Report::load(path).unwrap_or_else(|e| panic!("{e:#}"));
        if raw.get("schema_version").is_none() {
            upgraded += 1;
            assert_eq!(r.schema_version, 1, "{}", path.display());
            // what was not in the file is named, starting with the provenance
            assert!(
                r.not_recorded.iter().any(|k| k == "plant.cmdline"),
                "{}: {:?}",
                path.display(),
                r.not_recorded
            );
        }
        // the measurements are the file's own, re-merged
        let same = |k: &str, typed: u64| {
            assert_eq!(raw[k].as_u64(), Some(typed), "{}: {k}", path.display());
        };
        same("cycles", r.cycles);
        same("lost_samples", r.lost_samples);
        same("deadline_misses", r.deadline_misses);
        for name in runtime::report::Histograms::NAMES {
            let typed = r
                .histograms
                .get(name)
                .map(|s| serde_json::to_value(s).unwrap());
            let raw_h = raw["histograms"].get(name).cloned();
            assert_eq!(typed, raw_h, "{}: {name}", path.display());
        }
        assert_eq!(
            serde_json::to_value(r.compute_net_ns).unwrap(),
            raw["compute_net_ns"],
            "{}",
            path.display()
        );
        assert_eq!(r.law, raw["law"].as_str().unwrap());
    }
    assert!(upgraded > 0, "no schema-1 run among {found:?}");
}
