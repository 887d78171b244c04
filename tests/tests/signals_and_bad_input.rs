//! Stopping and refusing: SIGTERM mid-run and before the loop stops cleanly with the results
//! written and no iceoryx2 file left; a killed plant ends the controller with an error, its
//! results and the dead plant's resources cleaned; bad input gets a one-line error naming the value and exit
//! status 2 before any shared memory is touched.

use std::process::Command;
use std::time::{Duration, Instant};

use integration_tests::*;

fn sigterm(pid: u32) {
    // SAFETY: kill(2) with a valid signal number on a child we spawned.
    let rc = unsafe { libc::kill(pid as libc::pid_t, libc::SIGTERM) };
    assert_eq!(rc, 0, "kill");
}

#[test]
fn sigterm_mid_run_stops_both_with_results_written() {
    let (domain, out) = scratch("sigmid");
    let (p, c) = spawn_pair(
        &domain,
        &out,
        &["--cycles", "0", "--period-ms", "20"],
        &[],
        &["--law", "gpc"],
    );
    std::thread::sleep(Duration::from_millis(1500));
    sigterm(p.id());
    sigterm(c.id());
    let (po, co) = wait_pair(p, c);
    let logs = logs(&po, &co);
    assert!(po.status.success() && co.status.success(), "{logs}");
    let plant = read_json(&out.join("plant.json"));
    let ctrl = read_json(&out.join("controller.json"));
    assert_eq!(plant["interrupted"], true, "{logs}");
    let cycles = plant["counters"]["cycles"].as_u64().unwrap();
    assert!(
        cycles >= 20,
        "only {cycles} cycles in 1.5 s at 20 ms\n{logs}"
    );
    assert!(
        ctrl["counters"]["cycles"].as_u64().unwrap() >= cycles - 1,
        "{logs}"
    );
    let (_, rows) = parse_csv(&std::fs::read_to_string(out.join("trace.csv")).unwrap());
    assert_eq!(
        rows.len() as u64,
        cycles,
        "one trace row per completed cycle"
    );
    assert_eq!(
        plant["histograms"]["wake_lateness_ns"]["count"].as_u64(),
        Some(cycles)
    );
    assert!(out.join("round_trip_ns.hgrm").exists() && out.join("compute_ns.hlog").exists());
    let left = runtime::transport::leftover_files(&domain);
    assert!(left.is_empty(), "files left: {left:?}");
}

#[test]
fn a_killed_plant_ends_the_controller_with_an_error_and_its_results() {
    // SIGKILL leaves the plant's ports registered: the liveness watch sees the process end
    // (pidfd) and its dead node; the controller waits --rejoin-timeout-s for a restarted plant
    let (domain, out) = scratch("sigkill");
    let (mut p, c) = spawn_pair(
        &domain,
        &out,
        &["--cycles", "0", "--period-ms", "20"],
        &[],
        &["--law", "ppid", "--rejoin-timeout-s", "1"],
    );
    std::thread::sleep(Duration::from_millis(1500));
    p.kill().expect("SIGKILL the plant");
    let killed = Instant::now();
    let _ = p.wait();
    let co = c.wait_with_output().expect("controller output");
    let waited = killed.elapsed();
    let err = String::from_utf8_lossy(&co.stderr);
    assert_eq!(co.status.code(), Some(1), "controller status\n{err}");
    assert!(
        err.contains("the plant process died after"),
        "the controller names the cause\n{err}"
    );
    // 1 s of waiting for a restart, plus the results; allow for a noisy machine
    assert!(waited < Duration::from_secs(5), "took {waited:?}\n{err}");
    assert!(
        waited >= Duration::from_secs(1),
        "it waited for a restart: {waited:?}"
    );
    let ctrl = read_json(&out.join("controller.json"));
    assert_eq!(ctrl["info"]["plant_died"], true, "{err}");
    assert!(
        ctrl["counters"]["cycles"].as_u64().unwrap() >= 20,
        "samples answered before the kill\n{err}"
    );
    assert!(out.join("compute_ns.hgrm").exists());
    let left = runtime::transport::leftover_files(&domain);
    assert!(
        left.is_empty(),
        "the dead plant's files were not cleaned: {left:?}"
    );
}

#[test]
fn sigterm_before_the_loop_stops_cleanly() {
    let (domain, out) = scratch("sigpre");
    let (pb, _) = binaries();
    let child = Command::new(pb)
        .args([
            "--domain",
            &domain,
            "--out",
            out.to_str().unwrap(),
            "--cycles",
            "10",
        ])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(500)); // waiting for a controller that never comes
    let t = Instant::now();
    sigterm(child.id());
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        t.elapsed() < Duration::from_secs(5),
        "took {:?} to stop",
        t.elapsed()
    );
    let plant = read_json(&out.join("plant.json"));
    assert_eq!(plant["interrupted"], true);
    assert_eq!(plant["counters"]["cycles"], 0);
    let left = runtime::transport::leftover_files(&domain);
    assert!(left.is_empty(), "files left: {left:?}");
}

fn refused(bin: &std::path::Path, args: &[&str], needle: &str, domain: &str) {
    let o = Command::new(bin)
        .args(args)
        .args(["--domain", domain])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{args:?}: status {:?}, stderr {err}",
        o.status.code()
    );
    assert_eq!(
        err.trim_end().lines().count(),
        1,
        "{args:?}: not one line: {err}"
    );
    assert!(
        err.contains(needle),
        "{args:?}: {err:?} does not name {needle:?}"
    );
    let left = runtime::transport::leftover_files(domain);
    assert!(
        left.is_empty(),
        "{args:?}: shared memory was touched: {left:?}"
    );
}

#[test]
fn bad_input_is_refused_with_one_line_and_status_2_before_shared_memory() {
    let (domain, out) = scratch("bad");
    let (pb, cb) = binaries();
    let o = out.to_str().unwrap();
    refused(pb, &["--out", o, "--period-ms", "-5"], "-5", &domain);
    refused(pb, &["--out", o, "--omega0", "0"], "omega0 = 0", &domain);
    refused(
        pb,
        &["--out", o, "--torque-deadline-ms", "150"],
        "150",
        &domain,
    );
    refused(pb, &["--out", o, "--theta0", "nan"], "theta0", &domain);
    refused(
        pb,
        &["--out", o, "--stall-watch-us", "50"],
        "--stall-watch-us 50",
        &domain,
    );
    refused(
        pb,
        &[
            "--out",
            o,
            "--stall-watch-us",
            "1000",
            "--stall-priority",
            "0",
        ],
        "--stall-priority 0",
        &domain,
    );
    refused(
        pb,
        &["--out", o, "--stall-threshold-us", "-1"],
        "--stall-threshold-us -1",
        &domain,
    );
    // every float flag: finite, within its range, and a negative value is a value
    refused(pb, &["--out", o, "--theta0", "1e308"], "theta0 = ", &domain);
    refused(pb, &["--out", o, "--theta0", "inf"], "--theta0", &domain);
    refused(
        pb,
        &["--out", o, "--theta-dot0", "-inf"],
        "--theta-dot0",
        &domain,
    );
    refused(
        pb,
        &["--out", o, "--theta-dot0", "-2000"],
        "theta-dot0 = -2000",
        &domain,
    );
    refused(
        pb,
        &["--out", o, "--torque-limit", "-1"],
        "--torque-limit -1",
        &domain,
    );
    refused(
        pb,
        &["--out", o, "--period-ms=1e999"],
        "--period-ms",
        &domain,
    );
    refused(
        cb,
        &["run", "--out", o, "--u-min", "-inf"],
        "--u-min",
        &domain,
    );
    refused(
        pb,
        &["--out", o, "--model", "upside-down"],
        "upside-down",
        &domain,
    );
    refused(pb, &["--out", o, "--cpu", "4096"], "4096", &domain);
    refused(
        pb,
        &["--out", "/proc/no-such-dir"],
        "/proc/no-such-dir",
        &domain,
    );
    refused(
        cb,
        &["run", "--out", o, "--np", "2", "--nc", "3"],
        "Np = 2",
        &domain,
    );
    refused(cb, &["run", "--out", o, "--r", "-1"], "-1", &domain);
    refused(
        cb,
        &["run", "--out", o, "--u-min", "5", "--u-max", "1"],
        "u-min = 5",
        &domain,
    );
    refused(
        cb,
        &["run", "--out", o, "--observer-poles", "naive10"],
        "outside the unit circle",
        &domain,
    );
    refused(
        cb,
        &["run", "--out", o, "--wake", "sometimes"],
        "sometimes",
        &domain,
    );
    refused(
        cb,
        &["run", "--out", o, "--priority", "120"],
        "120",
        &domain,
    );
    let o = Command::new(pb)
        .args([
            "--domain",
            "no spaces allowed",
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(String::from_utf8_lossy(&o.stderr).contains("no spaces allowed"));
}

#[test]
fn a_controller_designed_for_another_model_refuses_the_plant() {
    let (domain, out) = scratch("mismatch");
    let (p, c) = spawn_pair(
        &domain,
        &out,
        &["--cycles", "20", "--period-ms", "20"],
        &["--model", "hanging"],
        &[],
    );
    let co = c.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&co.stderr).to_string();
    // the controller stops at the first sample with an error naming both models
    assert_eq!(co.status.code(), Some(1), "{err}");
    assert!(err.contains("hanging") && err.contains("inverted"), "{err}");
    let ctrl = read_json(&out.join("controller.json"));
    assert_eq!(ctrl["counters"]["cycles"], 0);
    assert!(
        ctrl["info"]["error"]
            .as_str()
            .unwrap_or("")
            .contains("hanging")
    );
    // the plant is told why, declares the controller lost at once, runs its 20 cycles on the
    // safe state and exits 3 (ended with the controller lost)
    let po = p.wait_with_output().unwrap();
    let perr = String::from_utf8_lossy(&po.stderr);
    assert_eq!(po.status.code(), Some(3), "{perr}");
    assert!(
        perr.contains("the controller refused this plant (model differs)"),
        "{perr}"
    );
    let plant = read_json(&out.join("plant.json"));
    assert_eq!(plant["counters"]["deadline_misses"], 0);
    assert_eq!(plant["counters"]["safe_state_cycles"], 20);
    assert_eq!(plant["counters"]["controller_losses"], 1);
    let left = runtime::transport::leftover_files(&domain);
    assert!(left.is_empty(), "files left: {left:?}");
}

/// A law whose torque is not a finite number (injected, for the tests only, through
/// `controller_proc::FAULT_NONFINITE_TORQUE_ENV`) never reaches the plant: the controller
/// counts it, resets its law and goes on; the plant misses that one deadline and applies its
/// safe torque; the controller exits 1 with one line, and its report counts it.
#[test]
fn a_non_finite_torque_is_never_sent_and_is_counted_and_reported() {
    let (domain, out) = scratch("nonfinite");
    let (pb, cb) = binaries();
    let o = out.to_str().unwrap();
    let common = ["--domain", &domain, "--out", o, "--priority", "80"];
    let spawn = |bin: &std::path::Path, sub: &[&str], cpu: &str, own: &[&str], fault: bool| {
        let mut c = Command::new(bin);
        c.args(sub)
            .args(common)
            .args(["--cpu", cpu, "--cycles", "60", "--period-ms", "20"])
            .args(own)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped());
        if fault {
            c.env(controller_proc::FAULT_NONFINITE_TORQUE_ENV, "30");
        }
        c.spawn().expect("spawn")
    };
    let c = spawn(cb, &["run"], "1", &["--law", "ppid"], true);
    let p = spawn(pb, &[], "0", &[], false);
    let (po, co) = wait_pair(p, c);
    let logs = logs(&po, &co);
    let cerr = String::from_utf8_lossy(&co.stderr);
    assert_eq!(co.status.code(), Some(1), "{logs}");
    let last = cerr.trim_end().lines().last().unwrap_or("");
    assert!(
        last.starts_with("controller-proc: error: the law computed 1 torques that were not finite"),
        "{last}"
    );
    let cj = read_json(&out.join("controller.json"));
    assert_eq!(cj["counters"]["nonfinite_torques"], 1, "{logs}");
    let pj = read_json(&out.join("plant.json"));
    // the plant rejected nothing: the NaN never left the controller; it missed one deadline
    assert_eq!(pj["counters"]["rejected_samples"], 0, "{logs}");
    // the state of seq 30 is row k = 30: its torque never came, the plant held the last one
    let (head, rows) = parse_csv(&std::fs::read_to_string(out.join("trace.csv")).unwrap());
    let col = |name: &str| head.iter().position(|h| h == name).unwrap();
    assert_eq!(rows[30][col("miss")], 1.0, "{logs}");
    assert_eq!(rows[30][col("u")], rows[29][col("u")], "held torque");
    assert!(rows[30][col("u")].is_finite());
    // misses elsewhere would be this VM's stalls; at least the injected one
    assert!(pj["counters"]["deadline_misses"].as_u64().unwrap() >= 1);
    assert_eq!(pj["counters"]["cycles"], 60, "{logs}");
    let report = Command::new(cb)
        .args(["report", "--out", o])
        .output()
        .expect("report");
    let text = String::from_utf8_lossy(&report.stdout);
    assert!(text.contains("NON-FINITE TORQUES NOT SENT 1"), "{text}");
    let _ = std::fs::remove_dir_all(&out);
}
