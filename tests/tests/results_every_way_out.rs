//! The one process shell (`runtime::shell::run_process`) writes every results file it can,
//! whatever fails: a results write that fails mid-way (injected with
//! `PENDULUM_RT_FAIL_WRITE=FILE`, as a failing disk would fail it) costs that one file, named
//! on one line of stderr, and the exit status; every other file of the process is on disk,
//! whole.

use integration_tests::*;

/// Every file a process writes, in the shell's order: its JSON report, its resolved settings,
/// its histograms (`.hgrm` and `.hlog`), the plant's trace.
fn files(process: &str) -> Vec<String> {
    let hists: &[&str] = if process == "plant" {
        &[
            "wake_lateness_ns",
            "period_jitter_ns",
            "torque_latency_ns",
            "round_trip_ns",
        ]
    } else {
        &["state_latency_ns", "compute_ns", "qp_sweeps"]
    };
    let mut f = vec![format!("{process}.json"), format!("config.{process}.toml")];
    for h in hists {
        f.push(format!("{h}.hgrm"));
        f.push(format!("{h}.hlog"));
    }
    if process == "plant" {
        f.push("trace.csv".into());
    }
    f
}

#[test]
fn a_results_write_that_fails_mid_way_costs_that_file_alone_and_is_named() {
    let (domain, out) = scratch("failwrite");
    // the plant's last file fails, the controller's first: both ends of the shell's order
    let plant_env = "PENDULUM_RT_FAIL_WRITE=trace.csv";
    let ctrl_env = "PENDULUM_RT_FAIL_WRITE=controller.json";
    let (p, c) = spawn_pair_wrapped(
        &["env", plant_env],
        &["env", ctrl_env],
        &domain,
        &out,
        &["--cycles", "30", "--period-ms", "10"],
        &["--no-probe"],
        &["--law", "ppid"],
    );
    let (po, co) = wait_pair(p, c);
    let logs = logs(&po, &co);
    for (process, o, failed) in [
        ("plant", &po, "trace.csv"),
        ("controller", &co, "controller.json"),
    ] {
        assert_eq!(o.status.code(), Some(1), "{process}: {logs}");
        let err = String::from_utf8_lossy(&o.stderr);
        let line = err
            .lines()
            .find(|l| l.starts_with(&format!("{process}-proc: error: writing")))
            .unwrap_or_else(|| panic!("{process}: no line for the failed write\n{logs}"));
        assert!(
            line.contains(failed) && line.contains("PENDULUM_RT_FAIL_WRITE"),
            "{line}"
        );
        assert!(
            err.contains(&format!(
                "1 of the {process}'s results files could not be written"
            )),
            "{process}: {logs}"
        );
        for f in files(process) {
            let path = out.join(&f);
            if f == failed {
                assert!(!path.exists(), "{process}: the failed {f} was left behind");
                continue;
            }
            let len = std::fs::metadata(&path)
                .unwrap_or_else(|e| panic!("{process}: {f} missing ({e})\n{logs}"))
                .len();
            assert!(len > 0, "{process}: {f} is empty\n{logs}");
        }
    }
    // the files that were written are whole: the plant's report parses and counts the run
    let plant = read_json(&out.join("plant.json"));
    assert_eq!(plant["counters"]["cycles"].as_u64(), Some(30), "{logs}");
    let h = runtime::hist::read_hlog_total(&out.join("compute_ns.hlog"), "compute_ns")
        .unwrap_or_else(|e| panic!("{e:#}"));
    assert!((1..=30).contains(&h.len()), "{} values\n{logs}", h.len());
    let _ = std::fs::remove_dir_all(&out);
}
