//! The proof of the product: both processes, pinned to cores 0 and 1 (SCHED_FIFO when
//! permitted), run 100 cycles at 100 ms over iceoryx2 in their own domain, with `ppid` and with
//! `cgpc`; the run loses, rejects and misses nothing, every histogram counts every cycle, the
//! trace equals the offline simulation, every result file parses, no iceoryx2 file is left, and
//! the kernel counted no read, write or page fault on either loop thread.

use std::path::Path;

use integration_tests::*;

const CYCLES: usize = 100;

/// Sums the counts of every interval of an `.hlog` file (the runtime's reader, on
/// hdrhistogram's `IntervalLogIterator`).
fn hlog_total(path: &Path) -> u64 {
    runtime::hist::read_hlog(path)
        .unwrap_or_else(|e| panic!("{e:#}"))
        .iter()
        .map(|i| i.histogram.len())
        .sum()
}

/// The last line of the percentile table of an `.hgrm`: its TotalCount column.
fn hgrm_total(path: &Path) -> u64 {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut last = None;
    for l in text.lines() {
        let cols: Vec<&str> = l.split_whitespace().collect();
        if cols.len() >= 3 && cols[0].parse::<f64>().is_ok() && cols[1].parse::<f64>().is_ok() {
            last = Some(cols[2].parse::<u64>().expect("TotalCount"));
        }
    }
    last.unwrap_or_else(|| panic!("{}: no percentile lines", path.display()))
}

/// `plant_extra` goes to the plant and to the offline simulation (e.g. the initial state).
fn run_law(law: &str, plant_extra: &[&str]) {
    let extra = plant_extra;
    let (domain, out) = scratch(law);
    let common = ["--cycles", "100", "--period-ms", "100"];
    // a torque deadline of 90 ms: this VM's hypervisor has paused a vCPU for 60 ms (a run of
    // docs/RESULTS.md), longer than the default half period; the assertion of zero misses must
    // hold on the noisy 2-core machine
    let plant_flags = [extra, &["--torque-deadline-ms", "90"][..]].concat();
    let (p, c) = spawn_pair(&domain, &out, &common, &plant_flags, &["--law", law]);
    let (po, co) = wait_pair(p, c);
    let logs = logs(&po, &co);
    assert!(
        po.status.success() && co.status.success(),
        "{law}: a process failed\n{logs}"
    );

    let rep = controller(&["report", "--out", out.to_str().unwrap()]);
    assert!(
        rep.status.success(),
        "{law}: report failed: {}\n{logs}",
        String::from_utf8_lossy(&rep.stderr)
    );
    let r = read_json(&out.join("report.json"));
    let n = |k: &str| {
        r[k].as_u64()
            .unwrap_or_else(|| panic!("{law}: report.json {k} missing\n{logs}"))
    };
    assert_eq!(n("cycles"), CYCLES as u64, "{law}\n{logs}");
    assert_eq!(n("lost_samples"), 0, "{law}\n{logs}");
    assert_eq!(n("rejected_samples"), 0, "{law}\n{logs}");
    assert_eq!(n("deadline_misses"), 0, "{law}\n{logs}");
    assert_eq!(r["law"], law);
    assert_eq!(r["model"], "inverted");
    assert_eq!(n("period_ns"), 100_000_000);
    assert!(
        r["wake_mode"].is_string()
            && r["rt"]["plant"]["policy"].is_string()
            && r["rt"]["controller"]["policy"].is_string()
    );
    for (name, count) in [
        ("wake_lateness_ns", CYCLES),
        ("period_jitter_ns", CYCLES - 1), // intervals between consecutive wake-ups
        ("state_latency_ns", CYCLES),
        ("compute_ns", CYCLES),
        ("torque_latency_ns", CYCLES),
        ("round_trip_ns", CYCLES),
        ("probe_wake_lateness_ns", CYCLES),
    ] {
        let h = &r["histograms"][name];
        assert_eq!(
            h["count"].as_u64(),
            Some(count as u64),
            "{law}: {name} count\n{logs}"
        );
        for k in ["min", "mean", "p50", "p90", "p99", "p999", "max"] {
            assert!(h[k].is_number(), "{law}: {name}.{k} missing");
        }
        assert!(
            h["min"].as_f64() <= h["p50"].as_f64() && h["p50"].as_f64() <= h["max"].as_f64(),
            "{law}: {name} order"
        );
        assert_eq!(
            hgrm_total(&out.join(format!("{name}.hgrm"))),
            count as u64,
            "{law}: {name}.hgrm"
        );
        assert_eq!(
            hlog_total(&out.join(format!("{name}.hlog"))),
            count as u64,
            "{law}: {name}.hlog"
        );
    }
    // the kernel's own counts for each loop thread: nothing printed, no file I/O, and with
    // mlockall granted no page fault (runtime::activity)
    for p in ["plant", "controller"] {
        let a = &r["rt_thread"][p];
        assert_loop_thread_did_no_io(&format!("{law}: {p}"), a);
        assert_eq!(a["major_faults"].as_u64(), Some(0), "{law}: {p}: {a}");
        if r["rt"][p]["mlock"] == true {
            assert_eq!(a["minor_faults"].as_u64(), Some(0), "{law}: {p}: {a}");
        }
        // it did block once per cycle at least (the counters are live, not zeros by default)
        assert!(
            a["voluntary_switches"].as_u64().unwrap_or(0) >= CYCLES as u64 / 2,
            "{law}: {p}: {a}"
        );
    }
    for f in ["plant.json", "controller.json"] {
        assert!(read_json(&out.join(f)).is_object());
    }
    let txt = std::fs::read_to_string(out.join("report.txt")).unwrap();
    assert!(
        txt.contains("round_trip_ns") && txt.contains("kernel"),
        "{law}: report.txt\n{txt}"
    );

    // the real loop equals the offline simulation (nothing lost, duplicated or reordered)
    let (th, trace) = parse_csv(&std::fs::read_to_string(out.join("trace.csv")).unwrap());
    let sim = controller(
        &[
            &["simulate", "--law", law, "--csv", "-"][..],
            &common[..],
            extra,
        ]
        .concat(),
    );
    assert!(
        sim.status.success(),
        "{law}: simulate failed: {}",
        String::from_utf8_lossy(&sim.stderr)
    );
    let (sh, sim) = parse_csv(&String::from_utf8(sim.stdout).unwrap());
    assert_eq!(trace.len(), CYCLES, "{law}: trace rows");
    assert_eq!(sim.len(), CYCLES);
    let miss = th.iter().position(|h| h == "miss").expect("miss column");
    for col in [
        "k",
        "t",
        "r",
        "y",
        "u",
        "du",
        "theta",
        "theta_dot",
        "qp_sweeps",
        "qp_limit_hit",
    ] {
        let ti = th
            .iter()
            .position(|h| h == col)
            .unwrap_or_else(|| panic!("trace has no {col}"));
        let si = sh
            .iter()
            .position(|h| h == col)
            .unwrap_or_else(|| panic!("simulate has no {col}"));
        for (k, (a, b)) in trace.iter().zip(&sim).enumerate() {
            assert!(
                (a[ti] - b[si]).abs() <= 1e-12 * b[si].abs().max(1.0),
                "{law}: {col} differs at k = {k}: {} vs {}",
                a[ti],
                b[si]
            );
            assert_eq!(a[miss], 0.0);
        }
    }
    if law == "cgpc" {
        let sweeps: f64 = trace
            .iter()
            .map(|r| r[th.iter().position(|h| h == "qp_sweeps").unwrap()])
            .sum();
        assert!(
            sweeps > 0.0,
            "cgpc: the QP was never active; the test would not cover it"
        );
    }

    let left = runtime::transport::leftover_files(&domain);
    assert!(
        left.is_empty(),
        "{law}: iceoryx2 files left behind: {left:?}"
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn ppid_two_processes_100_cycles_at_100ms_equal_the_simulation() {
    run_law("ppid", &[]);
}

#[test]
fn cgpc_two_processes_100_cycles_at_100ms_equal_the_simulation() {
    // start away from the observer's estimate so that the QP's constraints bind
    run_law("cgpc", &["--theta0", "0.2"]);
}

/// `--stall-watch-us`: one watch thread per CPU of the plant's affinity set, on the loop's time
/// base. With a threshold of 0 every wake-up is a stall, so the log holds every wake-up of
/// every CPU: the count per CPU equals its `wakes`, the times start before cycle 0 (the watch
/// starts with the start delay still to run) and reach the last cycle.
#[test]
fn the_stall_watch_logs_every_cpus_wake_ups_on_the_loops_time_base() {
    let (domain, out) = scratch("stalls");
    let cycles = 30u64;
    let period_ns = 10_000_000i64;
    let common = ["--cycles", "30", "--period-ms", "10"];
    let plant = [
        "--torque-deadline-ms",
        "9",
        "--stall-watch-us",
        "1000",
        "--stall-threshold-us",
        "0",
    ];
    let (p, c) = spawn_pair(&domain, &out, &common, &plant, &["--law", "ppid"]);
    let (po, co) = wait_pair(p, c);
    let logs = logs(&po, &co);
    assert!(po.status.success() && co.status.success(), "{logs}");
    assert!(
        String::from_utf8_lossy(&po.stderr).contains("stall watch: "),
        "the plant does not summarise its watch\n{logs}"
    );
    let log = read_json(&out.join("stalls.json"));
    assert_eq!(log["interval_ns"], 1_000_000);
    assert_eq!(log["threshold_ns"], 0);
    let cpus: Vec<u64> = log["cpus"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["cpu"].as_u64().unwrap())
        .collect();
    let mine: Vec<u64> = runtime::rt::get_affinity()
        .unwrap()
        .into_iter()
        .map(|c| c as u64)
        .collect();
    assert_eq!(
        cpus, mine,
        "one watch thread per CPU of the plant's affinity set"
    );
    let stalls = log["stalls"].as_array().unwrap();
    for c in log["cpus"].as_array().unwrap() {
        let cpu = c["cpu"].as_u64().unwrap();
        let wakes = c["wakes"].as_u64().unwrap();
        // the loop runs 30 × 10 ms after a 100 ms start delay: 400 wake-ups at 1 ms, fewer when
        // the machine paused the thread (a pause covers the wake-ups it swallowed)
        assert!(wakes >= 100, "CPU {cpu}: {wakes} wake-ups\n{logs}");
        assert_eq!(c["dropped"], 0);
        let n = stalls.iter().filter(|s| s["cpu"] == cpu).count() as u64;
        assert_eq!(n, wakes, "CPU {cpu}: threshold 0 keeps every wake-up");
        assert_eq!(
            c["rt"]["cpu"],
            serde_json::json!([cpu]),
            "pinned to its CPU"
        );
    }
    let at: Vec<i64> = stalls
        .iter()
        .map(|s| s["at_ns"].as_i64().unwrap())
        .collect();
    assert!(at.windows(2).all(|w| w[0] <= w[1]), "in time order");
    assert!(at[0] < 0, "the watch starts before cycle 0: {}", at[0]);
    // stopped once the loop has ended: its last wake-up comes after the last cycle's start
    let last_cycle = (cycles as i64 - 1) * period_ns;
    assert!(
        *at.last().unwrap() >= last_cycle,
        "the watch runs into the last cycle ({last_cycle} ns): {}",
        at.last().unwrap()
    );
    let _ = std::fs::remove_dir_all(&out);
}
