//! The main job as a user runs it: `scripts/run.sh` builds, runs both processes, prints the
//! report and the results path, and refuses bad input with one line and status 2 before
//! anything starts.

use std::process::{Command, Output};

use integration_tests::*;

fn run_sh(args: &[&str]) -> Output {
    // the binaries first, so that run.sh's own `cargo build` finds nothing to do
    let _ = (binaries(), observer_binary());
    Command::new(workspace_root().join("scripts/run.sh"))
        .args(args)
        .output()
        .expect("running scripts/run.sh")
}

#[test]
fn run_sh_runs_both_processes_and_prints_the_report() {
    let (domain, out) = scratch("runsh");
    let o = run_sh(&[
        "--cycles",
        "20",
        "--period-ms",
        "20",
        "--law",
        "gpc",
        "--out",
        out.to_str().unwrap(),
        "--domain",
        &domain,
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "run.sh failed\n{stdout}\n{stderr}");
    assert!(
        stdout.contains("pendulum-rt report: law gpc")
            && stdout.contains("round_trip_ns")
            && stdout.contains(&format!("results: {}", out.display())),
        "run.sh prints report.txt and the results path\n{stdout}"
    );
    let r = read_json(&out.join("report.json"));
    assert_eq!(r["cycles"], 20, "{stdout}");
    // (misses are not asserted here: this tests the script; a hypervisor pause longer than
    // the 10 ms deadline is possible on this VM, and two_process_loop.rs asserts zero misses)
    assert!(r["deadline_misses"].is_u64(), "{stdout}");
    assert_eq!(r["law"], "gpc");
    let cmdline = std::fs::read_to_string(out.join("cmdline")).expect("cmdline");
    assert!(cmdline.contains("--law\ngpc\n"), "{cmdline}");
    for f in [
        "trace.csv",
        "report.txt",
        "plant.log",
        "controller.log",
        "recorder.log",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    // the recorder ran by default, subscribed before the loop: every cycle is in run.mcap,
    // with the run's settings as metadata, and its summary line is in run.sh's output
    let rec = recording::read(&out.join("run.mcap")).expect("run.mcap");
    assert!(rec.cut.is_none(), "{:?}", rec.cut);
    assert_eq!(rec.states.len(), 20);
    let c = rec.counters().unwrap().unwrap();
    assert_eq!((c.states_lost, c.states_missed_at_start), (0, 0), "{c:?}");
    assert!(
        rec.metadata["pendulum.config"]["cmdline"].contains("--law\ngpc\n"),
        "{:?}",
        rec.metadata
    );
    assert!(
        stderr.contains("pendulum: pendulum-observe record: 20 states"),
        "{stderr}"
    );
    let left = runtime::transport::leftover_files(&domain);
    assert!(left.is_empty(), "iceoryx2 files left: {left:?}");
    let _ = std::fs::remove_dir_all(&out);

    // --no-record: no recorder, no run.mcap
    let (domain, out) = scratch("runsh-norec");
    let o = run_sh(&[
        "--cycles",
        "5",
        "--period-ms",
        "20",
        "--no-record",
        "--out",
        out.to_str().unwrap(),
        "--domain",
        &domain,
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.join("report.json").exists());
    assert!(!out.join("run.mcap").exists() && !out.join("recorder.log").exists());
    let _ = std::fs::remove_dir_all(&out);
}

/// A config file alone sets the run: top-level keys go to each process that has the flag
/// (`law` to the controller, `period-ms` and `cycles` to both), a `[plant]` table to the plant,
/// and nothing the launcher defaults overrides them; the command line overrides the file.
#[test]
fn run_sh_runs_a_pair_from_a_config_file_alone() {
    let (domain, out) = scratch("runsh-config");
    std::fs::create_dir_all(&out).unwrap();
    let cfg = out.join("pair.toml");
    std::fs::write(
        &cfg,
        format!(
            "period-ms = 20\ncycles = 30\nlaw = \"gpc\"\ndomain = \"{domain}\"\nno-record = true\n\n[plant]\ntheta0 = 0.05\n"
        ),
    )
    .unwrap();
    let run = out.join("run");
    let o = run_sh(&[
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        run.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    let r = read_json(&run.join("report.json"));
    assert_eq!(r["law"], "gpc", "{stderr}");
    assert_eq!(r["cycles"], 30, "{stderr}");
    assert_eq!(r["period_ns"], 20_000_000, "{stderr}");
    assert!(
        !run.join("run.mcap").exists(),
        "no-record = true was ignored"
    );
    let cfg_out = std::fs::read_to_string(run.join("config.toml")).unwrap();
    assert!(
        cfg_out.contains("theta0 = 0.05\n") && cfg_out.contains("period-ms = 20.0\n"),
        "{cfg_out}"
    );
    // the command line overrides the file
    let run2 = out.join("run2");
    let o = run_sh(&[
        "--config",
        cfg.to_str().unwrap(),
        "--cycles",
        "12",
        "--out",
        run2.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(read_json(&run2.join("report.json"))["cycles"], 12);
    // a key no process has: one line with the file, line and column, status 2, nothing run
    std::fs::write(&cfg, "period-ms = 20\nlwa = \"gpc\"\n").unwrap();
    let o = run_sh(&[
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        run.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    let lines: Vec<&str> = err
        .lines()
        .filter(|l| !l.starts_with("run.sh: building"))
        .collect();
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(lines.len(), 1, "{err}");
    assert!(
        lines[0].contains("pair.toml:2:1") && lines[0].contains("lwa"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn run_sh_refuses_bad_input_with_one_line_and_status_2() {
    let (domain, out) = scratch("runsh-bad");
    let o = out.to_str().unwrap();
    for (args, needle) in [
        (vec!["--law", "nope"], "nope"),
        (vec!["--theta0", "abc"], "abc"),
        (vec!["--np", "2", "--nc", "5"], "Np = 2"),
        (vec!["--period-ms", "-5"], "-5"),
        (vec!["--cycles"], "a value is required for '--cycles"),
        (vec!["stray"], "stray"),
        // --cpu would not say which process: refused, not handed to one of them
        (vec!["--cpu", "0"], "--plant-cpu N and --controller-cpu N"),
    ] {
        let mut full = vec!["--out", o, "--domain", &domain];
        full.extend(&args);
        let r = run_sh(&full);
        let err = String::from_utf8_lossy(&r.stderr);
        let errors: Vec<&str> = err.lines().filter(|l| l.contains("error")).collect();
        assert_eq!(r.status.code(), Some(2), "{args:?}: status\n{err}");
        assert_eq!(errors.len(), 1, "{args:?}: one error line\n{err}");
        assert!(
            errors[0].contains(needle),
            "{args:?}: names the value\n{err}"
        );
        assert!(
            !out.join("plant.log").exists() && !out.join("controller.log").exists(),
            "{args:?}: a process was started"
        );
    }
    assert!(
        runtime::transport::leftover_files(&domain).is_empty(),
        "shared memory was touched"
    );
    let _ = std::fs::remove_dir_all(&out);
}

/// Restores SIGINT's default disposition in the child before exec.
trait DefaultSigint {
    fn pre_exec_default_sigint(&mut self) -> &mut Self;
}

impl DefaultSigint for Command {
    fn pre_exec_default_sigint(&mut self) -> &mut Self {
        use std::os::unix::process::CommandExt;
        // SAFETY: signal(2) is async-signal-safe, as pre_exec requires.
        unsafe {
            self.pre_exec(|| {
                libc::signal(libc::SIGINT, libc::SIG_DFL);
                Ok(())
            })
        }
    }
}

/// Ctrl-C as a terminal sends it: SIGINT to the whole process group of run.sh (run.sh, both
/// processes and the log copies). run.sh waits for both to write their results, merges and
/// prints the report, exits 130, and the logs are complete.
#[test]
fn ctrl_c_to_the_process_group_of_run_sh_still_writes_the_merged_report() {
    let (child, domain, out) = run_sh_endless("runsh-ctrl-c");
    let pgid = child.id() as libc::pid_t;
    // SAFETY: kill(2) on the process group we created.
    unsafe { libc::kill(-pgid, libc::SIGINT) };
    let o = child.wait_with_output().expect("run.sh output");
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{stdout}\n{stderr}");
    assert!(
        out.join("report.json").exists(),
        "no report.json\n{stdout}\n{stderr}"
    );
    assert!(
        stdout.contains("pendulum-rt report") && stdout.contains("results: "),
        "{stdout}"
    );
    let r = read_json(&out.join("report.json"));
    assert_eq!(r["interrupted"], true);
    for log in ["plant.log", "controller.log"] {
        let text = std::fs::read_to_string(out.join(log)).unwrap();
        assert!(text.contains("results in"), "{log} cut short:\n{text}");
    }
    let left = runtime::transport::leftover_files(&domain);
    assert!(left.is_empty(), "iceoryx2 files left: {left:?}");
}

/// A bad --out is one line and status 2, like every other bad value.
#[test]
fn run_sh_refuses_a_bad_out_with_one_line_and_status_2() {
    let file = std::env::temp_dir().join(format!("pendulum-rt-file-{}", std::process::id()));
    std::fs::write(&file, b"x").unwrap();
    for out in ["/proc/nope", file.to_str().unwrap()] {
        let o = run_sh(&["--cycles", "5", "--out", out]);
        let e = String::from_utf8_lossy(&o.stderr);
        let lines: Vec<&str> = e
            .lines()
            .filter(|l| !l.starts_with("run.sh: building"))
            .collect();
        assert_eq!(o.status.code(), Some(2), "{out}: {e}");
        assert_eq!(lines.len(), 1, "{out}: one line: {e}");
        assert!(lines[0].contains(out), "{out}: names it: {e}");
    }
    let _ = std::fs::remove_file(file);
}

#[test]
#[ignore = "needs cyclictest (the test installs Debian's rt-tests as root or through sudo -n)"]
fn run_sh_with_cyclictest_puts_the_plant_and_the_probe_beside_cyclictest_of_the_same_minutes() {
    // cyclictest (Debian rt-tests): installed here if missing, as .ci/run does
    integration_tests::ensure_installed("cyclictest", "rt-tests").unwrap_or_else(|e| panic!("{e}"));
    let (domain, out) = scratch("runsh-ct");
    let o = run_sh(&[
        "--cycles",
        "60",
        "--period-ms",
        "10",
        "--cyclictest",
        "--out",
        out.to_str().unwrap(),
        "--domain",
        &domain,
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "run.sh failed\n{stdout}\n{stderr}");
    for f in [
        "cyclictest-before.json",
        "cyclictest-after.json",
        "floor.md",
        "floor.json",
    ] {
        assert!(out.join(f).exists(), "{f} missing\n{stderr}");
    }
    let f = read_json(&out.join("floor.json"));
    let rows = f["floor"]["rows"].as_array().expect("rows");
    assert_eq!(rows.len(), 3, "{f}");
    // cyclictest ran 60 loops before and 60 after, at the run's period on the plant's CPU
    assert_eq!(rows[0]["count"], 120, "{f}");
    let cmd = f["floor"]["cyclictest_cmdlines"][0].as_str().unwrap();
    assert!(cmd.contains("-a 0") && cmd.contains("-i 10000"), "{cmd}");
    // the plant's wake lateness: one per wake-up (plant-proc's cycle.rs). A stall of this VM
    // (an overrun: a wake-up a period or more late) is recorded, then its cycle and every one
    // whose instant passed are skipped (counted in plant.json, never woken for) and the plant
    // wakes again for the next: cycles - skipped + overruns (a CI rehearsal: 60 - 2 + 1 = 59)
    let pc = &read_json(&out.join("plant.json"))["counters"];
    let (skipped, overruns) = (
        pc["skipped_periods"].as_u64().unwrap(),
        pc["overruns"].as_u64().unwrap(),
    );
    assert_eq!(rows[1]["count"], 60 - skipped + overruns, "{pc}\n{f}");
    for k in ["plant_p50", "plant_p99", "probe_p50", "probe_p99"] {
        let v = f["floor"]["ratios"][k].as_f64().unwrap_or(0.0);
        assert!(v > 0.0, "{k}: {f}");
    }
    assert!(stdout.contains("Ratios to cyclictest"), "{stdout}");
    // the latency target was held by both processes
    let r = read_json(&out.join("report.json"));
    assert_eq!(r["rt"]["plant"]["cpu_dma_latency_us"], 0, "{}", r["rt"]);
    assert_eq!(r["rt"]["controller"]["cpu_dma_latency_us"], 0);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn scale_pairs_runs_k_pairs_at_once_and_tabulates_each_k() {
    let _ = binaries();
    let out = std::env::temp_dir().join(format!("pendulum-rt-pairs-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let o = Command::new(workspace_root().join("scripts/scale_pairs.sh"))
        .args([
            "--ks",
            "1 2",
            "--cycles",
            "50",
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .expect("running scripts/scale_pairs.sh");
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        o.status.success(),
        "scale_pairs.sh failed\n{stdout}\n{stderr}"
    );
    let levels = read_json(&out.join("pairs.json"));
    let levels = levels.as_array().expect("levels");
    assert_eq!(levels.len(), 2, "{levels:?}");
    for (l, k) in levels.iter().zip([1u64, 2]) {
        assert_eq!(l["k"], k);
        assert_eq!(l["reported"], k, "every pair reported: {l}");
        assert_eq!(l["cycles"], 50 * k, "{l}");
        assert!(l["wake_p99_us"].as_f64().unwrap() > 0.0);
    }
    assert!(stdout.contains("First K with a deadline miss"), "{stdout}");
    for k in ["k1/p0", "k2/p0", "k2/p1"] {
        let d = out.join(k).join("report.json");
        assert!(d.exists(), "{}", d.display());
    }
    let _ = std::fs::remove_dir_all(&out);
}

/// The pids of the processes whose command line holds `needle` (a run's unique domain).
fn pids_with(needle: &str) -> Vec<(i32, String)> {
    let mut found = Vec::new();
    for e in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<i32>() else {
            continue;
        };
        let Ok(raw) = std::fs::read(e.path().join("cmdline")) else {
            continue;
        };
        let argv: Vec<String> = raw
            .split(|b| *b == 0)
            .map(|a| String::from_utf8_lossy(a).into_owned())
            .collect();
        if argv.iter().any(|a| a == needle) && !argv[0].ends_with("run.sh") {
            let name = argv[0].rsplit('/').next().unwrap_or("").to_string();
            if name != "bash" && name != "tee" {
                found.push((pid, name));
            }
        }
    }
    found
}

/// Starts run.sh in a process group of its own on an endless 50 ms loop and waits until the
/// plant runs its loop.
fn run_sh_endless(tag: &str) -> (std::process::Child, String, std::path::PathBuf) {
    use std::os::unix::process::CommandExt;
    let _ = (binaries(), observer_binary());
    let (domain, out) = scratch(tag);
    let child = Command::new(workspace_root().join("scripts/run.sh"))
        .args(["--cycles", "0", "--period-ms", "50", "--domain", &domain])
        .args(["--out", out.to_str().unwrap()])
        .process_group(0)
        .pre_exec_default_sigint()
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("run.sh");
    // run.sh's own cargo build may wait for another test's build lock: up to 3 minutes
    let t = std::time::Instant::now();
    let running =
        || std::fs::read_to_string(out.join("plant.log")).is_ok_and(|l| l.contains("cycle "));
    while t.elapsed() < std::time::Duration::from_secs(180) && !running() {
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    assert!(running(), "run.sh's loop did not start within 180 s");
    std::thread::sleep(std::time::Duration::from_secs(1));
    (child, domain, out)
}

/// A closed terminal: SIGHUP to run.sh's process group. run.sh takes it as SIGTERM: both
/// processes stop and write their results, the report is merged, and run.sh exits 129; its own
/// lines after the hang-up go to launcher.log.
#[test]
fn sighup_to_run_sh_stops_both_and_still_merges_the_report() {
    let (child, domain, out) = run_sh_endless("runsh-hup");
    let pgid = child.id() as libc::pid_t;
    // SAFETY: kill(2) on the process group we created.
    unsafe { libc::kill(-pgid, libc::SIGHUP) };
    let o = child.wait_with_output().expect("run.sh output");
    let stderr = String::from_utf8_lossy(&o.stderr);
    let launcher_log = std::fs::read_to_string(out.join("launcher.log")).unwrap_or_default();
    assert_eq!(o.status.code(), Some(129), "{stderr}\n{launcher_log}");
    assert!(
        out.join("report.json").exists(),
        "no report.json\n{stderr}\n{launcher_log}"
    );
    assert!(launcher_log.contains("results: "), "{launcher_log}");
    let r = read_json(&out.join("report.json"));
    assert_eq!(r["interrupted"], true);
    assert!(pids_with(&domain).is_empty(), "{:?}", pids_with(&domain));
    let left = runtime::transport::leftover_files(&domain);
    assert!(left.is_empty(), "iceoryx2 files left: {left:?}");
    let _ = std::fs::remove_dir_all(&out);
}

/// run.sh SIGKILLed (only run.sh, not its group): its children cannot be left running as
/// SCHED_FIFO loops without a supervisor. The kernel sends each a SIGTERM (PR_SET_PDEATHSIG):
/// plant, controller and recorder stop within seconds and write their results, and
/// `controller-proc report` merges them afterwards.
#[test]
fn sigkill_to_run_sh_stops_its_children_with_their_results() {
    let (mut child, domain, out) = run_sh_endless("runsh-kill");
    let before = pids_with(&domain);
    let names: Vec<&str> = before.iter().map(|(_, n)| n.as_str()).collect();
    assert!(
        names.contains(&"plant-proc") && names.contains(&"controller-proc"),
        "{before:?}"
    );
    let killed = std::time::Instant::now();
    // SAFETY: kill(2) on our own child.
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGKILL) };
    let _ = child.wait();
    while !pids_with(&domain).is_empty() && killed.elapsed() < std::time::Duration::from_secs(20) {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let after = pids_with(&domain);
    assert!(
        after.is_empty(),
        "still running {:?} after run.sh's SIGKILL",
        after
    );
    eprintln!(
        "all {} children of run.sh stopped {:.0} ms after its SIGKILL",
        before.len(),
        killed.elapsed().as_secs_f64() * 1e3
    );
    for f in ["plant.json", "controller.json", "trace.csv", "run.mcap"] {
        assert!(out.join(f).exists(), "{f} missing after run.sh's SIGKILL");
    }
    let merged = Command::new(&binaries().1)
        .args(["report", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(merged.status.success(), "{merged:?}");
    let r = read_json(&out.join("report.json"));
    assert_eq!(r["interrupted"], true);
    let left = runtime::transport::leftover_files(&domain);
    assert!(left.is_empty(), "iceoryx2 files left: {left:?}");
    let _ = std::fs::remove_dir_all(&out);
}

/// The CPUs are run.sh's to choose per process, and --priority 0 means SCHED_OTHER in run.sh
/// and in both binaries alike (the binaries accept 0).
#[test]
fn run_sh_places_each_process_on_its_cpu_and_priority_0_is_sched_other_everywhere() {
    let (domain, out) = scratch("runsh-cpus");
    let o = run_sh(&[
        "--cycles",
        "10",
        "--period-ms",
        "20",
        "--no-record",
        "--priority",
        "0",
        "--plant-cpu",
        "1",
        "--controller-cpu",
        "0",
        "--out",
        out.to_str().unwrap(),
        "--domain",
        &domain,
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let r = read_json(&out.join("report.json"));
    assert_eq!(
        r["rt"]["plant"]["cpu"],
        serde_json::json!([1]),
        "{}",
        r["rt"]
    );
    assert_eq!(
        r["rt"]["controller"]["cpu"],
        serde_json::json!([0]),
        "{}",
        r["rt"]
    );
    for p in ["plant", "controller"] {
        assert_eq!(r["rt"][p]["policy"], "SCHED_OTHER", "{}", r["rt"]);
    }
    assert!(
        !err.contains("SCHED_FIFO"),
        "no warning about a priority not asked for: {err}"
    );
    let (pb, cb) = binaries();
    for (bin, sub) in [(pb, &[][..]), (cb, &["run"][..])] {
        let c = Command::new(bin)
            .args(sub)
            .args(["--priority", "0", "--check", "--out", out.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(c.status.success(), "{bin:?} refuses --priority 0: {c:?}");
    }
    let _ = std::fs::remove_dir_all(&out);
}

/// `scripts/compare.sh` (`pendulum compare`): every run a `pendulum run`, then the comparison.
#[test]
fn compare_sh_runs_each_law_through_the_launcher_and_compares_them() {
    let _ = (binaries(), observer_binary());
    let out = std::env::temp_dir().join(format!("pendulum-rt-compare-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let o = Command::new(workspace_root().join("scripts/compare.sh"))
        .args(["--laws", "ppid gpc", "--cycles", "20", "--period-ms", "20"])
        .args([
            "--no-figure-runs",
            "--no-cyclictest",
            "--out",
            out.to_str().unwrap(),
        ])
        .args(["--", "--no-record"])
        .output()
        .expect("running scripts/compare.sh");
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "compare.sh failed\n{stdout}\n{stderr}");
    for law in ["ppid", "gpc"] {
        let r = read_json(&out.join("runs").join(law).join("report.json"));
        assert_eq!(r["law"], law);
        assert_eq!(r["cycles"], 20);
        assert_eq!(r["period_ns"], 20_000_000);
    }
    assert!(out.join("compare.json").exists() && out.join("compare.md").exists());
    assert!(stderr.contains("[2/2] gpc"), "{stderr}");
    // a bad flag for the runs: one line, exit 2, nothing run
    let bad = out.join("bad");
    let o = Command::new(workspace_root().join("scripts/compare.sh"))
        .args([
            "--laws",
            "ppid",
            "--out",
            bad.to_str().unwrap(),
            "--",
            "--theta0",
            "abc",
        ])
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(!bad.join("runs").join("ppid").join("plant.log").exists());
    let _ = std::fs::remove_dir_all(&out);
}

/// `scripts/soak.sh` (`pendulum soak`): a short soak through the launcher, its summary equal to
/// its own report.json.
#[test]
fn soak_sh_runs_a_pair_and_summarizes_it_from_its_files() {
    let _ = (binaries(), observer_binary());
    let out = std::env::temp_dir().join(format!("pendulum-rt-soak-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let o = Command::new(workspace_root().join("scripts/soak.sh"))
        .args([
            "--minutes",
            "0.1",
            "--period-ms",
            "20",
            "--out",
            out.to_str().unwrap(),
        ])
        .args(["--", "--no-record", "--law", "gpc"])
        .output()
        .expect("running scripts/soak.sh");
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "soak.sh failed\n{stdout}\n{stderr}");
    let r = read_json(&out.join("report.json"));
    assert_eq!(r["cycles"], 300);
    let first = stdout
        .lines()
        .find(|l| l.starts_with("soak: 300 cycles at 20 ms"))
        .unwrap_or_else(|| panic!("{stdout}"));
    assert!(
        first.contains(&format!("lost {} |", r["lost_samples"]))
            && first.contains(&format!("deadline misses {} (", r["deadline_misses"])),
        "{first}\n{r}"
    );
    assert!(stdout.contains("soak: tracking final e"), "{stdout}");
    let _ = std::fs::remove_dir_all(&out);
}
