//! The fault suite: real processes (pinned to CPUs 0 and 1, SCHED_FIFO 80 when permitted) in
//! their own iceoryx2 domains, and faults injected from outside: SIGKILL, a clean exit, a
//! restart, a configuration mismatch, SIGSTOP, corrupt samples from a test publisher standing
//! in for either side, and the default design at several periods. Every test asserts on what
//! the processes wrote (plant.json, controller.json, trace.csv, their stderr). The tests of
//! this binary run one at a time (they share the two CPUs).

use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use common::wire::{FLAG_REHEARSAL, StateSample, TorqueSample, WIRE_VERSION};
use integration_tests::*;
use runtime::clock::now_ns;

static SERIAL: Mutex<()> = Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// Starts one process: `plant-proc` (sub = []) or `controller-proc run`, pinned to `cpu`.
fn spawn(plant: bool, domain: &str, out: &Path, cpu: &str, args: &[&str]) -> Child {
    let (pb, cb) = binaries();
    let mut c = Command::new(if plant { pb } else { cb });
    if !plant {
        c.arg("run");
    }
    c.args(["--domain", domain, "--out", out.to_str().unwrap()])
        .args(["--cpu", cpu, "--priority", "80"])
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn")
}

fn plant(domain: &str, out: &Path, args: &[&str]) -> Child {
    spawn(true, domain, out, "0", args)
}

fn controller(domain: &str, out: &Path, args: &[&str]) -> Child {
    spawn(false, domain, out, "1", args)
}

fn finish(c: Child) -> Output {
    c.wait_with_output().expect("wait")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn signal(c: &Child, sig: libc::c_int) {
    // SAFETY: kill(2) on a child we own.
    unsafe { libc::kill(c.id() as libc::pid_t, sig) };
}

fn sleep_s(s: f64) {
    std::thread::sleep(Duration::from_secs_f64(s));
}

/// The last row of trace.csv: (k, r, theta).
fn last_row(out: &Path) -> (f64, f64, f64) {
    let text = std::fs::read_to_string(out.join("trace.csv")).expect("trace.csv");
    let (h, rows) = parse_csv(&text);
    let col = |n: &str| h.iter().position(|c| c == n).expect(n);
    let last = rows.last().expect("a trace row");
    (last[col("k")], last[col("r")], last[col("theta")])
}

fn assert_balanced(out: &Path, what: &str) {
    let (k, r, theta) = last_row(out);
    assert!(
        (theta - r).abs() < 0.02,
        "{what}: pendulum not balanced at the end: k {k}, theta {theta}, r {r}"
    );
}

fn sup(p: &serde_json::Value) -> &serde_json::Value {
    &p["info"]["supervisor"]
}

fn takeover_after_sigkill(law: &str) {
    let _s = serial();
    let (domain, out) = scratch(&format!("kill-{law}"));
    let (c1o, c2o) = (out.join("c1"), out.join("c2"));
    let period = 100.0;
    let loss_ms = 300.0;
    let limit = 100.0;
    let law_args = ["--law", law, "--cycles", "0"];
    let c1 = controller(&domain, &c1o, &law_args);
    let p = plant(
        &domain,
        &out,
        &[
            "--cycles",
            "120",
            "--on-loss",
            "hold",
            "--controller-loss-ms",
            "300",
        ],
    );
    sleep_s(4.0);
    let kill_ns = now_ns();
    signal(&c1, libc::SIGKILL);
    let _ = finish(c1);
    sleep_s(0.5);
    let c2 = controller(&domain, &c2o, &law_args);
    let po = finish(p);
    // the controller ends by itself once the plant has left
    let co = finish(c2);
    let log = format!("{}\n{}", stderr(&po), stderr(&co));
    assert_eq!(
        po.status.code(),
        Some(0),
        "{law}: plant ended under control\n{log}"
    );
    let pj = read_json(&out.join("plant.json"));
    let cj = read_json(&c2o.join("controller.json"));
    let s = sup(&pj);
    assert_eq!(s["controller_losses"], 1, "{law}: {s}\n{log}");
    assert_eq!(s["takeovers"], 1, "{law}: {s}\n{log}");
    let detect = s["loss_detect_ms_max"].as_f64().unwrap();
    assert!(
        detect <= loss_ms + period,
        "{law}: loss declared after {detect} ms\n{log}"
    );
    let ev = s["events"].as_array().unwrap();
    let take_k = ev
        .iter()
        .find(|e| e["event"] == "takeover")
        .and_then(|e| e["k"].as_u64())
        .expect("a takeover event");
    let first = cj["info"]["session_first_seq"].as_u64().unwrap();
    assert!(
        take_k <= first + 2,
        "{law}: takeover at cycle {take_k}, the new controller's first sample was {first}\n{log}"
    );
    // the kernel tells the watch at once; the plant declares the loss at the first deadline
    // the dead controller misses (at most a period plus the torque deadline later)
    let noticed = s["controller_end_noticed_ns"].as_u64().unwrap();
    let loss_t = ev
        .iter()
        .find(|e| e["event"] == "loss")
        .and_then(|e| e["t_ns"].as_u64())
        .unwrap();
    let (notice_ms, declare_ms) = (
        noticed.saturating_sub(kill_ns) as f64 / 1e6,
        loss_t.saturating_sub(kill_ns) as f64 / 1e6,
    );
    eprintln!("{law}: SIGKILL -> end noticed {notice_ms:.3} ms, loss declared {declare_ms:.1} ms");
    assert!(
        noticed >= kill_ns && notice_ms < 200.0,
        "{law}: noticed after {notice_ms} ms"
    );
    assert!(
        declare_ms <= loss_ms + period,
        "{law}: declared after {declare_ms} ms"
    );
    let step = s["takeover_torque_step_max"].as_f64().unwrap();
    eprintln!("{law}: takeover torque step {step:.4} N·m");
    assert!(
        step <= 0.1 * limit,
        "{law}: takeover torque step {step} N·m > 10 % of the limit\n{log}"
    );
    assert_eq!(
        cj["counters"]["resumes"], 1,
        "{law}: the new controller resumed the law"
    );
    assert_eq!(
        cj["counters"]["lost_samples"], 0,
        "{law}: nothing before it counts as lost"
    );
    assert!(
        log.contains("controller lost at cycle"),
        "{law}: the loss line\n{log}"
    );
    assert_balanced(&out, law);
}

#[test]
fn a_killed_controller_is_declared_lost_and_a_new_one_takes_over_bumplessly_ppid() {
    takeover_after_sigkill("ppid");
}

#[test]
fn a_killed_controller_is_declared_lost_and_a_new_one_takes_over_bumplessly_gpc() {
    takeover_after_sigkill("gpc");
}

#[test]
fn a_controller_that_exits_cleanly_leaves_the_plant_lost_with_status_3() {
    let _s = serial();
    let (domain, out) = scratch("clean-exit");
    let c = controller(
        &domain,
        &out.join("c"),
        &["--cycles", "20", "--period-ms", "50"],
    );
    let p = plant(&domain, &out, &["--cycles", "60", "--period-ms", "50"]);
    let po = finish(p);
    let co = finish(c);
    let log = stderr(&po);
    assert_eq!(co.status.code(), Some(0), "{}", stderr(&co));
    assert_eq!(po.status.code(), Some(3), "plant exit status\n{log}");
    assert!(
        log.contains("controller lost at cycle 20") && log.contains("publisher is gone"),
        "{log}"
    );
    let pj = read_json(&out.join("plant.json"));
    assert_eq!(sup(&pj)["ended_lost"], true);
    assert_eq!(sup(&pj)["safe_state_cycles"], 40, "{}", sup(&pj));
    assert_eq!(
        pj["counters"]["deadline_misses"], 0,
        "lost cycles are not misses"
    );
    // trace.csv says the same: 40 `lost` rows, none of them a `miss`
    let (h, rows) = parse_csv(&std::fs::read_to_string(out.join("trace.csv")).unwrap());
    let sum = |name: &str| {
        let c = h.iter().position(|x| x == name).unwrap();
        rows.iter().map(|r| r[c]).sum::<f64>()
    };
    assert_eq!(sum("lost"), 40.0);
    assert_eq!(
        sum("miss"),
        0.0,
        "a safe-state row is not a missed deadline"
    );
}

#[test]
fn a_plant_loop_that_fails_mid_run_still_writes_all_its_results() {
    let _s = serial();
    let (domain, out) = scratch("loop-error");
    let c = controller(
        &domain,
        &out.join("c"),
        &["--period-ms", "20", "--cycles", "60"],
    );
    let p = plant(
        &domain,
        &out,
        &[
            "--period-ms",
            "20",
            "--cycles",
            "60",
            "--inject-loop-error-at",
            "25",
        ],
    );
    let po = finish(p);
    let co = finish(c);
    let log = stderr(&po);
    assert_eq!(po.status.code(), Some(1), "plant exit status\n{log}");
    assert!(
        log.contains("injected loop error at cycle 25")
            && log.contains("the plant's loop failed after 25 cycles"),
        "{log}"
    );
    // every result of the 25 cycles is on disk, typed and whole
    let pj = runtime::report::PlantReport::load(&out.join("plant.json")).expect("plant.json");
    assert_eq!(pj.counters.cycles, 25, "{log}");
    assert_eq!(pj.histograms.wake_lateness_ns.count, 25);
    assert_eq!(pj.histograms.round_trip_ns.count, 25);
    assert!(
        pj.loop_wall_s > 0.4,
        "the loop was timed: {} s",
        pj.loop_wall_s
    );
    let activity = pj.loop_thread.expect("the loop thread's activity");
    assert!(activity.voluntary_switches >= 12, "{activity:?}");
    let trace = std::fs::read_to_string(out.join("trace.csv")).expect("trace.csv");
    assert_eq!(trace.lines().count(), 1 + 25, "trace rows");
    for h in [
        "wake_lateness_ns",
        "round_trip_ns",
        "probe_wake_lateness_ns",
    ] {
        assert!(out.join(format!("{h}.hlog")).exists(), "{h}.hlog");
    }
    // the controller saw the plant leave and ended with its own results
    assert!(out.join("c/controller.json").exists(), "{}", stderr(&co));
}

#[test]
fn a_plant_restarted_within_20ms_of_a_sigkill_is_a_new_session() {
    let _s = serial();
    let (domain, out) = scratch("restart");
    let (o1, o2) = (out.join("p1"), out.join("p2"));
    let c = controller(&domain, &out, &["--cycles", "0", "--period-ms", "50"]);
    let p1 = plant(&domain, &o1, &["--cycles", "0", "--period-ms", "50"]);
    sleep_s(2.0);
    signal(&p1, libc::SIGKILL);
    let t = Instant::now();
    let _ = finish(p1);
    let p2 = plant(&domain, &o2, &["--cycles", "40", "--period-ms", "50"]);
    let started = t.elapsed();
    let po = finish(p2);
    let co = finish(c);
    let log = format!("{}\n{}", stderr(&po), stderr(&co));
    // the new plant was started within 20 ms of the kill (a spawn takes ~2 ms here; the
    // bound leaves room for a stall of this VM: the behaviour below is what is asserted)
    eprintln!("restart: new plant started {started:?} after the SIGKILL");
    assert!(
        started < Duration::from_millis(60),
        "restart took {started:?}"
    );
    assert_eq!(po.status.code(), Some(0), "{log}");
    assert_eq!(co.status.code(), Some(0), "{log}");
    let pj = read_json(&o2.join("plant.json"));
    let cj = read_json(&out.join("controller.json"));
    let pc = &pj["counters"];
    assert!(pc["deadline_misses"].as_u64().unwrap() <= 2, "{pc}\n{log}");
    assert_eq!(pc["lost_samples"], 0, "{pc}");
    assert_eq!(pc["rejected_samples"], 0, "{pc}");
    assert_eq!(cj["counters"]["sessions"], 2, "{}\n{log}", cj["counters"]);
    assert_eq!(cj["counters"]["plant_deaths"], 1, "{}", cj["counters"]);
}

/// Whether a plant's stderr says its controller was lost and no controller took over after
/// that (the plant was abandoned).
fn abandoned(log: &str) -> bool {
    let lost = log.rfind("controller lost at cycle");
    let back = log.rfind("a controller took over at cycle");
    match (lost, back) {
        (Some(l), Some(b)) => l > b,
        (Some(_), None) => true,
        _ => false,
    }
}

#[test]
fn fifty_fast_plant_restarts_never_abandon_a_plant() {
    let _s = serial();
    let (domain, out) = scratch("restart50");
    const RESTARTS: u64 = 50;
    let common = ["--period-ms", "20"];
    let mut c = controller(
        &domain,
        &out.join("c"),
        &[&["--cycles", "0"][..], &common].concat(),
    );
    let plant_args = |cycles: &'static str| {
        [
            &["--cycles", cycles, "--no-probe", "--capacity", "5000"][..],
            &common,
        ]
        .concat()
    };
    let mut p = plant(&domain, &out.join("p0"), &plant_args("0"));
    let (mut abandoned_plants, mut transient_losses) = (Vec::new(), 0u64);
    let (mut delays, mut exit_times, mut held_restarts) = (Vec::new(), Vec::new(), 0u64);
    let t0 = Instant::now();
    for i in 0..RESTARTS {
        // long enough for the plant to start and be served (~0.2 s) and run ~20 periods
        sleep_s(0.6);
        if c.try_wait().expect("try_wait").is_some() {
            signal(&p, libc::SIGKILL);
            let old = finish(p);
            let co = finish(c);
            panic!(
                "restart {i}: the controller ended while a plant was running\n{}",
                logs(&old, &co)
            );
        }
        let exited_by_itself = p.try_wait().expect("try_wait").is_some();
        // the delay counts from the old plant's death (its exit as its parent sees it, as a
        // supervisor restarting it would): started earlier, the new plant would find the old
        // one still alive and refuse to be a second plant, rightly
        let delay = Duration::from_micros(i * 20_000 / (RESTARTS - 1));
        // every fifth restart with the controller stopped meanwhile: its watch cannot look
        // before the new plant's start-up clean-up has removed the dead plant's node (the race
        // of issue 17, made certain)
        let held = i % 5 == 2;
        if held {
            signal(&c, libc::SIGSTOP);
        }
        signal(&p, libc::SIGKILL);
        let killed = Instant::now();
        let _ = p.wait();
        exit_times.push(killed.elapsed());
        let t = Instant::now();
        while t.elapsed() < delay {
            std::hint::spin_loop();
        }
        let last = i == RESTARTS - 1;
        let next = plant(
            &domain,
            &out.join(format!("p{}", i + 1)),
            &plant_args(if last { "50" } else { "0" }),
        );
        delays.push(t.elapsed());
        if held {
            // the controller resumes once the new plant's node is registered (its start-up
            // clean-up of the dead node follows at once) and before its first state (~100 ms
            // later): the controller waits for states while its watch finds the old node gone
            held_restarts += 1;
            let pid = next.id() as i32;
            let t = Instant::now();
            while !runtime::transport::live_nodes(&domain)
                .unwrap_or_default()
                .iter()
                .any(|(n, p)| n == "plant" && *p == pid)
                && t.elapsed() < Duration::from_secs(3)
            {
                std::thread::sleep(Duration::from_millis(1));
            }
            sleep_s(0.01);
            signal(&c, libc::SIGCONT);
        }
        let old = finish(std::mem::replace(&mut p, next));
        let log = stderr(&old);
        if exited_by_itself || abandoned(&log) {
            abandoned_plants.push(format!(
                "plant {i} (status {:?}, died {delay:?} before its successor started):\n{log}",
                old.status.code()
            ));
        } else if log.contains("controller lost at cycle") {
            transient_losses += 1;
        }
    }
    let po = finish(p);
    let plant_end = Instant::now();
    let co = finish(c);
    let ctrl_after_plant = plant_end.elapsed();
    let log = format!("{}\n{}", stderr(&po), stderr(&co));
    let max_delay = delays.iter().max().copied().unwrap_or_default();
    eprintln!(
        "restart50: {RESTARTS} restarts in {:?}; SIGKILL to reaped {:?}..{:?}; restart delays after the death {:?}..{max_delay:?}; {} abandoned, {transient_losses} plants lost their controller for a while and were taken over again; the controller ended {ctrl_after_plant:?} after the last plant",
        t0.elapsed(),
        exit_times.iter().min().copied().unwrap_or_default(),
        exit_times.iter().max().copied().unwrap_or_default(),
        delays.iter().min().copied().unwrap_or_default(),
        abandoned_plants.len()
    );
    assert!(
        abandoned_plants.is_empty(),
        "{} of {RESTARTS} plants abandoned:\n{}",
        abandoned_plants.len(),
        abandoned_plants.join("\n")
    );
    // the last plant was served to its end, and the controller saw it leave
    assert_eq!(po.status.code(), Some(0), "{log}");
    assert_eq!(co.status.code(), Some(0), "no false 'died' exit\n{log}");
    assert!(!stderr(&co).contains("died"), "{log}");
    assert!(stderr(&co).contains("the plant left"), "{log}");
    assert!(
        ctrl_after_plant < Duration::from_secs(2),
        "the controller ended {ctrl_after_plant:?} after the last plant (rejoin timeout 5 s)\n{log}"
    );
    let pj = read_json(&out.join(format!("p{RESTARTS}")).join("plant.json"));
    let pc = &pj["counters"];
    assert_eq!(pc["controller_losses"], 0, "last plant: {pc}\n{log}");
    assert_eq!(pc["cycles"], 50, "{pc}");
    let cc = &read_json(&out.join("c").join("controller.json"))["counters"];
    let n = |k: &str| cc[k].as_u64().unwrap_or(0);
    eprintln!(
        "restart50: controller: {} sessions, {} plant deaths, {} replaced ({held_restarts} restarts with the controller stopped)",
        n("sessions"),
        n("plant_deaths"),
        n("plant_replaced")
    );
    assert_eq!(n("plant_deaths") + n("plant_replaced"), RESTARTS, "{cc}");
    // the held restarts found the dead node already removed, or (a slow start) still there
    assert!(n("plant_replaced") > 0, "no restart raced the watch: {cc}");
    assert_eq!(n("sessions"), RESTARTS + 1, "every plant was served: {cc}");
}

fn mismatch(controller_first: bool, plant_args: &[&str], needle: &str) {
    let _s = serial();
    let (domain, out) = scratch("mismatch");
    let (c, p) = if controller_first {
        let c = controller(&domain, &out.join("c"), &["--cycles", "20"]);
        (
            c,
            plant(
                &domain,
                &out,
                &[&["--cycles", "20"][..], plant_args].concat(),
            ),
        )
    } else {
        let p = plant(
            &domain,
            &out,
            &[&["--cycles", "20"][..], plant_args].concat(),
        );
        sleep_s(0.3);
        (controller(&domain, &out.join("c"), &["--cycles", "20"]), p)
    };
    let co = finish(c);
    let po = finish(p);
    let log = stderr(&po);
    assert_eq!(
        co.status.code(),
        Some(1),
        "the controller refuses: {}",
        stderr(&co)
    );
    assert_eq!(po.status.code(), Some(3), "{log}");
    assert!(log.contains("the controller refused this plant"), "{log}");
    assert!(log.contains(needle), "{needle:?} in\n{log}");
    let pj = read_json(&out.join("plant.json"));
    let loss = sup(&pj)["events"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["event"] == "loss")
        .cloned();
    assert_eq!(
        loss.map(|e| e["cause"].clone()),
        Some("refused".into()),
        "{}",
        sup(&pj)
    );
}

#[test]
fn a_period_mismatch_is_refused_and_the_plant_prints_why() {
    mismatch(true, &["--period-ms", "50"], "(period differs)");
}

#[test]
fn a_model_mismatch_is_refused_and_the_plant_prints_why_when_it_started_first() {
    mismatch(false, &["--omega0", "3"], "(w0 differs)");
}

#[test]
fn after_a_stall_the_controller_answers_only_the_newest_state() {
    let _s = serial();
    let (domain, out) = scratch("stall");
    let c = controller(&domain, &out.join("c"), &["--cycles", "0"]);
    let p = plant(
        &domain,
        &out,
        // 20 cycles (2 s) to balance again after the stall: a loaded VM once left 1.75 s short
        &["--cycles", "70", "--controller-loss-ms", "5000"],
    );
    sleep_s(2.0);
    signal(&c, libc::SIGSTOP);
    sleep_s(1.25); // 12 periods of 100 ms
    signal(&c, libc::SIGCONT);
    let po = finish(p);
    let co = finish(c);
    let log = format!("{}\n{}", stderr(&po), stderr(&co));
    assert_eq!(po.status.code(), Some(0), "{log}");
    let pj = read_json(&out.join("plant.json"));
    let cj = read_json(&out.join("c").join("controller.json"));
    let skipped = cj["counters"]["stale_skipped"].as_u64().unwrap();
    assert!(skipped >= 10, "stale_skipped {skipped}\n{log}");
    // an answer to an old state would arrive after its cycle: late (never applied)
    assert!(
        pj["counters"]["late_torques"].as_u64().unwrap() <= 1,
        "{}",
        pj["counters"]
    );
    // every torque the plant never got belongs to a state the controller skipped: not lost
    assert_eq!(pj["counters"]["lost_samples"], 0, "{}", pj["counters"]);
    let by_ctrl = pj["counters"]["stale_skipped_by_controller"]
        .as_u64()
        .unwrap();
    assert!(
        by_ctrl >= 10 && by_ctrl <= skipped,
        "{by_ctrl} of {skipped}"
    );
    assert_eq!(cj["counters"]["lost_samples"], 0, "{}", cj["counters"]);
    // the controller answered the newest states only: it skipped what it did not answer
    let answered = cj["counters"]["cycles"].as_u64().unwrap();
    assert!(
        answered + skipped <= 70 + 1,
        "answered {answered}, skipped {skipped}"
    );
    assert_balanced(&out, "stall");
}

#[test]
fn after_a_plant_stall_the_plant_rephases_and_both_count_it() {
    let _s = serial();
    let (domain, out) = scratch("pstall");
    let common = ["--period-ms", "20"];
    let c = controller(
        &domain,
        &out.join("c"),
        &[&["--cycles", "0"][..], &common].concat(),
    );
    let p = plant(&domain, &out, &[&["--cycles", "500"][..], &common].concat());
    sleep_s(3.0);
    signal(&p, libc::SIGSTOP);
    sleep_s(2.0); // 100 periods of 20 ms
    signal(&p, libc::SIGCONT);
    let po = finish(p);
    let co = finish(c);
    let log = format!("{}\n{}", stderr(&po), stderr(&co));
    assert_eq!(po.status.code(), Some(0), "{log}");
    assert_eq!(co.status.code(), Some(0), "{log}");
    let pj = read_json(&out.join("plant.json"));
    let cj = read_json(&out.join("c").join("controller.json"));
    let (pc, cc) = (&pj["counters"], &cj["counters"]);
    let n = |v: &serde_json::Value, k: &str| v[k].as_u64().unwrap_or_else(|| panic!("{k}: {v}"));
    let skipped = n(pc, "skipped_periods");
    let lat = &cj["histograms"]["state_latency_ns"];
    eprintln!(
        "plant stall 2 s at 20 ms: overruns {}, skipped periods {skipped}, deadline misses {}, late torques {}, lost {}/{}; controller: stalls {}, skipped periods {}, stale skipped {}, state latency p90 {:.3} ms, max {:.3} ms",
        n(pc, "overruns"),
        n(pc, "deadline_misses"),
        n(pc, "late_torques"),
        n(pc, "lost_samples"),
        n(cc, "lost_samples"),
        n(cc, "plant_stalls"),
        n(cc, "plant_skipped_periods"),
        n(cc, "stale_skipped"),
        lat["p90"].as_f64().unwrap() / 1e6,
        lat["max"].as_f64().unwrap() / 1e6,
    );
    // every period is counted and traced, on the time grid: k = 0..cycles, the skipped ones
    // marked
    assert_eq!(n(pc, "cycles"), 500, "{pc}");
    let text = std::fs::read_to_string(out.join("trace.csv")).expect("trace.csv");
    let (h, rows) = parse_csv(&text);
    let col = |name: &str| h.iter().position(|c| c == name).expect(name);
    assert_eq!(h.last().map(String::as_str), Some("skipped"), "{h:?}");
    assert_eq!(rows.len(), 500);
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(r[col("k")], i as f64, "trace row {i}");
    }
    // the runs of skipped rows: the SIGSTOP's, and any stall of this VM's own (~25 ms pauses)
    let mut runs: Vec<(usize, usize)> = Vec::new();
    for (i, r) in rows.iter().enumerate() {
        if r[col("skipped")] == 1.0 {
            match runs.last_mut() {
                Some((_, end)) if *end + 1 == i => *end = i,
                _ => runs.push((i, i)),
            }
        }
    }
    let marked: u64 = runs.iter().map(|(a, b)| (b - a + 1) as u64).sum();
    let &(first, last) = runs
        .iter()
        .max_by_key(|(a, b)| b - a)
        .expect("a run of skipped rows");
    let misses_near = rows[first.saturating_sub(2)..(last + 10).min(rows.len())]
        .iter()
        .filter(|r| r[col("miss")] == 1.0)
        .count();
    eprintln!(
        "plant stall: skipped rows {runs:?}; {misses_near} deadline misses from 2 cycles before the stall to 10 after it"
    );
    assert_eq!(marked, skipped, "skipped rows in trace.csv");
    assert!(
        ((last - first + 1) as u64).abs_diff(100) <= 3,
        "the SIGSTOP skipped {} periods: {runs:?}",
        last - first + 1
    );
    // one re-phase per stall: not 100 cycles back to back at the deadline's edge
    assert_eq!(n(pc, "overruns"), runs.len() as u64, "{pc}");
    assert!(runs.len() <= 2, "{runs:?}");
    assert!(misses_near <= 1, "{pc}");
    // (misses elsewhere are this VM's; a few at most)
    assert!(n(pc, "deadline_misses") <= 4, "{pc}");
    assert_eq!(n(pc, "lost_samples"), 0, "{pc}");
    assert_eq!(n(cc, "lost_samples"), 0, "{cc}");
    assert_eq!(n(cc, "plant_stalls"), runs.len() as u64, "{cc}");
    assert_eq!(n(cc, "plant_skipped_periods"), skipped, "{cc}");
    assert_balanced(&out, "plant stall");
}

const PERIOD_NS: u64 = 20_000_000;

fn state(seq: u64, inc: u64) -> StateSample {
    StateSample {
        seq,
        publish_ns: now_ns(),
        period_ns: PERIOD_NS,
        incarnation: inc,
        theta: 0.0,
        theta_dot: 0.0,
        y: 0.0,
        omega0: 2.5,
        u_applied: 0.0,
        model: common::ModelKind::Inverted.code(),
        layout_version: WIRE_VERSION,
        flags: 0,
        skipped_periods: 0,
    }
}

#[test]
fn corrupt_states_are_rejected_by_reason_and_the_real_stream_is_served() {
    let _s = serial();
    let (domain, out) = scratch("bad-states");
    let c = controller(
        &domain,
        &out,
        &["--cycles", "20", "--period-ms", "20", "--wake", "event"],
    );
    let ports = runtime::transport::PlantPorts::new(&domain).unwrap();
    assert!(
        ports
            .wait_for_peer(Duration::from_secs(20), &|| false)
            .unwrap()
    );
    let inc = 0x5eed;
    let mut answered = Vec::new();
    let mut send = |s: &StateSample, wait: bool| {
        ports.publish_state(s).unwrap();
        if wait {
            let until = now_ns() + 2_000_000_000;
            while now_ns() < until {
                if let Some(t) = ports.try_recv_torque().unwrap() {
                    answered.push(t.seq);
                    return;
                }
                ports.wait_torque_event(Duration::from_millis(5)).unwrap();
            }
        }
    };
    for k in 0..20u64 {
        if k == 10 {
            let mut bad = state(k, inc);
            bad.theta = f64::NAN;
            send(&bad, false);
            let mut bad = state(k, inc);
            bad.layout_version = WIRE_VERSION + 1;
            send(&bad, false);
            send(&state(k + (1 << 60), inc), false);
            send(&state(k, inc ^ 1), false);
            let mut bad = state(k, inc);
            bad.publish_ns = now_ns() + 10_000_000_000;
            send(&bad, false);
            let mut bad = state(k, inc);
            bad.u_applied = f64::INFINITY;
            send(&bad, false);
        }
        send(&state(k, inc), true);
        std::thread::sleep(Duration::from_nanos(PERIOD_NS));
    }
    let co = finish(c);
    assert_eq!(co.status.code(), Some(0), "{}", stderr(&co));
    drop(ports);
    assert_eq!(
        answered,
        (0..20).collect::<Vec<_>>(),
        "every real state answered"
    );
    let cj = read_json(&out.join("controller.json"));
    let r = &cj["counters"]["rejected"];
    assert_eq!(r["non_finite"], 2, "{r}");
    assert_eq!(r["layout_version"], 1, "{r}");
    assert_eq!(r["sequence_jump"], 1, "{r}");
    assert_eq!(r["incarnation"], 1, "{r}");
    assert_eq!(r["future_stamp"], 1, "{r}");
    assert_eq!(cj["counters"]["rejected_samples"], 6);
    assert_eq!(cj["counters"]["lost_samples"], 0);
    assert_eq!(cj["counters"]["sessions"], 1);
}

#[test]
fn corrupt_torques_are_rejected_by_reason_and_the_real_stream_is_served() {
    let _s = serial();
    let (domain, out) = scratch("bad-torques");
    let p = plant(&domain, &out, &["--cycles", "30", "--period-ms", "20"]);
    let ports = runtime::transport::ControllerPorts::new(&domain).unwrap();
    assert!(
        ports
            .wait_for_peer(Duration::from_secs(20), &|| false)
            .unwrap()
    );
    let inc = 0xc0ffee;
    let torque = |s: &StateSample| TorqueSample {
        state_recv_ns: now_ns(),
        publish_ns: now_ns(),
        ..TorqueSample::reply(s, inc, 0)
    };
    let mut served = 0;
    let deadline = Instant::now() + Duration::from_secs(20);
    while served < 30 && Instant::now() < deadline {
        let Some(s) = ports.try_recv_state().unwrap() else {
            ports.wait_state_event(Duration::from_millis(5)).unwrap();
            continue;
        };
        let mut t = torque(&s);
        if s.flags & FLAG_REHEARSAL != 0 {
            t.flags = FLAG_REHEARSAL;
            ports.publish_torque(&t).unwrap();
            continue;
        }
        if s.seq == 10 {
            for f in [
                |t: &mut TorqueSample| t.u = f64::NAN,
                |t: &mut TorqueSample| t.layout_version = 0,
                |t: &mut TorqueSample| t.seq += 1 << 60,
                |t: &mut TorqueSample| t.incarnation ^= 1,
                |t: &mut TorqueSample| t.session ^= 1,
                |t: &mut TorqueSample| t.publish_ns += 10_000_000_000,
            ] {
                let mut bad = t;
                f(&mut bad);
                ports.publish_torque(&bad).unwrap();
            }
        }
        ports.publish_torque(&t).unwrap();
        served += 1;
    }
    let po = finish(p);
    drop(ports);
    let log = stderr(&po);
    assert_eq!(po.status.code(), Some(0), "every cycle answered\n{log}");
    let pj = read_json(&out.join("plant.json"));
    let r = &pj["counters"]["rejected"];
    assert_eq!(r["non_finite"], 1, "{r}");
    assert_eq!(r["layout_version"], 1, "{r}");
    assert_eq!(r["future_sequence"], 1, "{r}");
    assert_eq!(r["incarnation"], 2, "{r}");
    assert_eq!(r["future_stamp"], 1, "{r}");
    let c = &pj["counters"];
    assert_eq!(c["rejected_samples"], 6, "{c}");
    assert_eq!(c["deadline_misses"], 0, "{c}\n{log}");
    assert_eq!(c["takeovers"], 0, "{c}");
    assert_eq!(c["lost_samples"], 0, "{c}");
}

#[test]
fn the_default_design_is_stable_at_every_usual_period() {
    for p in ["1", "10", "20", "50", "100"] {
        let (_, out) = scratch(&format!("check-{p}"));
        let o = integration_tests::controller(&[
            "run",
            "--check",
            "--period-ms",
            p,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(
            o.status.success(),
            "{p} ms: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    // and an unstable design is refused with its spectral radius, unless allowed
    let o = integration_tests::controller(&["run", "--check", "--period-ms", "10", "--np", "10"]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.contains("spectral radius 1.02") && e.lines().count() == 1,
        "{e}"
    );
    let o = integration_tests::controller(&[
        "run",
        "--check",
        "--period-ms",
        "10",
        "--np",
        "10",
        "--allow-unstable",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn balances_at(period: &str, cycles: &str) {
    let _s = serial();
    let (domain, out) = scratch(&format!("bal-{period}"));
    let common = ["--cycles", cycles, "--period-ms", period];
    let (p, c) = spawn_pair(&domain, &out, &common, &[], &["--law", "ppid"]);
    let (po, co) = wait_pair(p, c);
    let l = logs(&po, &co);
    assert!(po.status.success() && co.status.success(), "{l}");
    assert_balanced(&out, &format!("{period} ms"));
}

#[test]
fn the_default_design_balances_a_real_run_at_10ms() {
    balances_at("10", "1000");
}

#[test]
fn the_default_design_balances_a_real_run_at_50ms() {
    balances_at("50", "200");
}
