//! The plant and the controller on two simulated hosts (`scripts/run_two_hosts.sh`): each in
//! its own mount namespace (private /dev/shm and /tmp: no shared memory between them), both in
//! one private network namespace, joined over that namespace's loopback by the project's link
//! (`pendulum-link`, link/: one process per host on iceoryx2 and zenoh) (docs/TWO_HOSTS.md).
//! `PENDULUM_RT_TWO_HOSTS_BRIDGE=tunnel` runs the same tests across iceoryx2's zenoh tunnel
//! instead (`iox2-link-tunnel-zenoh` 0.10.0: `$IOX2_LINK_TUNNEL_ZENOH`, else
//! `<target>/tools/zenoh-tunnel/bin/`, else PATH; not installed by `.ci/run`).
//!
//! Needs root (network and mount namespaces) and the link, built from link/ into
//! `<target>/tools/zenoh-tunnel-build` (by `.ci/run` first, or here once when missing). The tests that need them are `#[ignore]`d, so a plain `cargo test` lists them as
//! ignored; with `--include-ignored` (the README's and CI's test command: `.ci/run` runs as
//! root) a machine without them fails each with the reason, never passes it silently.

use std::path::PathBuf;
use std::process::{Command, Output};

use integration_tests::{
    binaries, logs, read_json, spawn_pair, target_dir, wait_pair, workspace_root,
};

/// One two-host run at a time: two of them at once on two CPUs (four processes and four
/// bridge ends, unpinned) stall each other past the deadline.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// The bridge the tests run across: the script's flags for it and the program name of one
/// host's end, or why the two-host tests cannot run here.
fn bridge() -> Result<Bridge, String> {
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        return Err("not root (network and mount namespaces need it)".into());
    }
    for tool in ["ip", "unshare", "mount"] {
        let found = Command::new("sh")
            .args(["-c", &format!("command -v {tool}")])
            .output()
            .is_ok_and(|o| o.status.success());
        if !found {
            return Err(format!(
                "{tool} is not installed (Debian: iproute2, util-linux)"
            ));
        }
    }
    // namespaces may be refused even to root (e.g. a container without CAP_SYS_ADMIN)
    let probe = Command::new("unshare")
        .args(["--net", "--mount", "--propagation", "private", "true"])
        .output();
    match probe {
        Ok(o) if o.status.success() => {}
        Ok(o) => {
            return Err(format!(
                "this machine refuses network and mount namespaces: unshare says {}",
                String::from_utf8_lossy(&o.stderr).trim()
            ));
        }
        Err(e) => return Err(format!("unshare cannot run: {e}")),
    }
    match std::env::var("PENDULUM_RT_TWO_HOSTS_BRIDGE").as_deref() {
        Err(_) | Ok("link") => Ok(Bridge {
            flags: vec![
                "--bridge".into(),
                "link".into(),
                "--link".into(),
                link_binary()?.display().to_string(),
            ],
            program: "pendulum-link",
        }),
        Ok("tunnel") => {
            let candidates = [
                std::env::var_os("IOX2_LINK_TUNNEL_ZENOH").map(PathBuf::from),
                Some(target_dir().join("tools/zenoh-tunnel/bin/iox2-link-tunnel-zenoh")),
                Command::new("sh")
                    .args(["-c", "command -v iox2-link-tunnel-zenoh"])
                    .output()
                    .ok()
                    .filter(|o| o.status.success())
                    .map(|o| PathBuf::from(String::from_utf8_lossy(&o.stdout).trim())),
            ];
            let t = candidates.into_iter().flatten().find(|p| p.is_file()).ok_or(
                "PENDULUM_RT_TWO_HOSTS_BRIDGE=tunnel, but the tunnel binary iox2-link-tunnel-zenoh is not installed (cargo install iceoryx2-integrations-zenoh-link-tunnel-cli --version 0.10.0 --root <target>/tools/zenoh-tunnel)",
            )?;
            Ok(Bridge {
                flags: vec![
                    "--bridge".into(),
                    "tunnel".into(),
                    "--tunnel".into(),
                    t.display().to_string(),
                ],
                program: "iox2-link-tunnel-zenoh",
            })
        }
        Ok(other) => Err(format!(
            "PENDULUM_RT_TWO_HOSTS_BRIDGE={other}: must be link or tunnel"
        )),
    }
}

/// The link's binary, where `.ci/run` and `scripts/run_two_hosts.sh` build it
/// (`<target>/tools/zenoh-tunnel-build/release/pendulum-link`), built here once if missing.
/// The tests give it to the script (`--link`), so that the script does not run cargo for it
/// from inside `cargo test`: cargo's environment there differs from a shell's and made cargo
/// rebuild zenoh (minutes) on the first test's turn.
fn link_binary() -> Result<PathBuf, String> {
    static BUILT: std::sync::OnceLock<Result<PathBuf, String>> = std::sync::OnceLock::new();
    BUILT
        .get_or_init(|| {
            let dir = target_dir().join("tools/zenoh-tunnel-build");
            let bin = dir.join("release/pendulum-link");
            if bin.is_file() {
                return Ok(bin);
            }
            eprintln!(
                "two_hosts: building pendulum-link (link/, {}): minutes the first time",
                dir.display()
            );
            let o = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
                .args(["build", "--release", "-q", "--manifest-path"])
                .arg(workspace_root().join("link/Cargo.toml"))
                .arg("--target-dir")
                .arg(&dir)
                .output()
                .map_err(|e| format!("cargo: {e}"))?;
            if !o.status.success() || !bin.is_file() {
                return Err(format!(
                    "building pendulum-link failed: {}",
                    String::from_utf8_lossy(&o.stderr).trim()
                ));
            }
            Ok(bin)
        })
        .clone()
}

/// What the tests run across ([`bridge`]).
struct Bridge {
    /// run_two_hosts.sh's flags for it.
    flags: Vec<String>,
    /// The program name of one host's end (its process on each host).
    program: &'static str,
}

/// The turn of one two-host test (they run one at a time) and the bridge. A machine that
/// cannot run them (not root, no namespaces) fails the test with the reason: the tests are
/// `#[ignore]`d for that, and `--include-ignored` (the README's and CI's test command) means
/// "this machine has what they need".
fn ready() -> (std::sync::MutexGuard<'static, ()>, Bridge) {
    let turn = ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    match bridge() {
        Ok(b) => (turn, b),
        Err(why) => panic!("two_hosts: cannot run here: {why}"),
    }
}

/// A fresh output directory outside /tmp and /dev/shm (private to each simulated host): in the
/// target directory, or in /var/tmp when the target directory is itself under /tmp.
fn out_dir(tag: &str) -> PathBuf {
    let t = target_dir();
    let base = if t.starts_with("/tmp") || t.starts_with("/dev/shm") {
        PathBuf::from("/var/tmp")
    } else {
        t
    };
    let d = base.join(format!(
        "pendulum-rt-two-hosts-{}-{tag}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `scripts/run_two_hosts.sh <the bridge's flags> --out DIR ARGS`, output piped (binaries
/// built first).
fn two_hosts_command(bridge: &Bridge, out: &PathBuf, args: &[&str]) -> Command {
    let _ = binaries();
    let mut c = Command::new(workspace_root().join("scripts/run_two_hosts.sh"));
    c.args(&bridge.flags)
        .arg("--out")
        .arg(out)
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped());
    c
}

fn two_hosts(bridge: &Bridge, out: &PathBuf, args: &[&str]) -> Output {
    two_hosts_command(bridge, out, args)
        .output()
        .expect("running scripts/run_two_hosts.sh")
}

/// The pids of processes whose program ends in `/NAME` and whose arguments hold `--out DIR`
/// (read from /proc: no procps needed).
fn pids_of(name: &str, out: &std::path::Path) -> Vec<i32> {
    let want = out.to_str().unwrap();
    let mut pids = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let Some(pid) = e.file_name().to_str().and_then(|n| n.parse::<i32>().ok()) else {
            continue;
        };
        let Ok(raw) = std::fs::read(e.path().join("cmdline")) else {
            continue;
        };
        let argv: Vec<&[u8]> = raw.split(|&b| b == 0).collect();
        let is_prog = argv
            .first()
            .is_some_and(|a| a.ends_with(format!("/{name}").as_bytes()));
        let has_out = argv
            .windows(2)
            .any(|w| w[0] == b"--out" && w[1] == want.as_bytes());
        if is_prog && has_out {
            pids.push(pid);
        }
    }
    pids
}

/// Stops a script that is not where a test needs it (SIGTERM: it tears both hosts down), so
/// that it does not run on into the next test, and fails with `why` and what it printed.
fn give_up(child: std::process::Child, why: &str) -> ! {
    // SAFETY: kill(2) with the pid of a child we spawned and have not reaped.
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) };
    let o = child.wait_with_output().expect("waiting for the script");
    panic!("{why} within 60 s\n{}", text(&o));
}

fn text(o: &Output) -> String {
    format!(
        "status {:?}\n{}\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

#[test]
#[ignore = "needs root and network and mount namespaces (.ci/run runs as root and builds the link)"]
fn the_loop_across_two_hosts_loses_nothing_and_traces_as_the_local_loop() {
    let (_one, bridge) = ready();
    let args = ["--cycles", "100", "--period-ms", "100"];
    // the local loop, same law and settings (no rehearsal, as across the hosts)
    let local = out_dir("local");
    let domain = format!("t{}-2h-local", std::process::id());
    let (p, c) = spawn_pair(
        &domain,
        &local,
        &args,
        &["--rehearsal-us", "0"],
        &["--law", "ppid"],
    );
    let (po, co) = wait_pair(p, c);
    assert!(
        po.status.success() && co.status.success(),
        "{}",
        logs(&po, &co)
    );

    let remote = out_dir("remote");
    let o = two_hosts(&bridge, &remote, &[&args[..], &["--law", "ppid"]].concat());
    let all = text(&o);
    assert!(o.status.success(), "{all}");
    let r = read_json(&remote.join("report.json"));
    assert_eq!(r["cycles"], 100, "{all}");
    // the figures that subtract one host's clock from the other's are named as such, in
    // report.json and report.txt; a local run names none
    assert_eq!(
        r["two_clock_metrics"],
        serde_json::json!(["state_latency_ns", "torque_latency_ns"]),
        "{all}"
    );
    let txt = std::fs::read_to_string(remote.join("report.txt")).unwrap();
    assert!(
        txt.contains("state_latency_ns *") && txt.contains("one-host-only"),
        "{txt}"
    );
    let o = integration_tests::controller(&["report", "--out", local.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let l = read_json(&local.join("report.json"));
    assert!(l.get("two_clock_metrics").is_none(), "{l}");
    let p = read_json(&remote.join("plant.json"));
    let c = &p["counters"];
    for k in ["lost_samples", "rejected_samples", "controller_losses"] {
        assert_eq!(c[k], 0, "two hosts: {k} in {c}\n{all}");
    }
    // the loop does not change because a network is in between: the traces are equal row for
    // row up to the first cycle whose timing changed it (a torque that missed its deadline, in
    // either run: once in CI a 54 ms stall of this VM made one); without one, byte for byte
    let a = std::fs::read_to_string(local.join("trace.csv")).unwrap();
    let b = std::fs::read_to_string(remote.join("trace.csv")).unwrap();
    let (head, la) = integration_tests::parse_csv(&a);
    let (_, lb) = integration_tests::parse_csv(&b);
    let miss = head.iter().position(|h| h == "miss").unwrap();
    let first_miss = la
        .iter()
        .zip(&lb)
        .position(|(x, y)| x[miss] != 0.0 || y[miss] != 0.0)
        .unwrap_or(la.len().min(lb.len()));
    if first_miss == la.len() && la.len() == lb.len() {
        assert!(a == b, "trace.csv differs although no cycle missed\n{all}");
    }
    assert!(
        first_miss >= 50,
        "the first miss came at cycle {first_miss}\n{all}"
    );
    for k in 0..first_miss {
        assert_eq!(
            a.lines().nth(k + 1),
            b.lines().nth(k + 1),
            "trace.csv row {k} differs between the local and the two-host run"
        );
    }
    // the round trip, measured by the plant alone, includes both network hops: well above the
    // local one (µs), far below the period
    let (rt_local, rt_remote) = (round_trip(&local, "p50"), round_trip(&remote, "p50"));
    assert!(
        rt_remote > 10 * rt_local && rt_remote < 100_000_000,
        "round trip p50: local {rt_local} ns, two hosts {rt_remote} ns"
    );
    let _ = std::fs::remove_dir_all(&local);
    let _ = std::fs::remove_dir_all(&remote);
}

#[test]
#[ignore = "needs root and network and mount namespaces (.ci/run runs as root and builds the link)"]
fn a_plant_killed_on_its_host_ends_the_remote_controller_by_its_silence() {
    let (_one, bridge) = ready();
    let out = out_dir("kill");
    let child = two_hosts_command(
        &bridge,
        &out,
        &[
            "--cycles",
            "200",
            "--period-ms",
            "50",
            "--rejoin-timeout-s",
            "1",
        ],
    )
    .spawn()
    .unwrap();
    // wait until the plant runs, give the pair time to start its loop, then kill the plant
    let t0 = std::time::Instant::now();
    while pids_of("plant-proc", &out).is_empty() {
        if t0.elapsed().as_secs() >= 60 {
            give_up(child, "the plant never started");
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    std::thread::sleep(std::time::Duration::from_secs(4));
    let plants = pids_of("plant-proc", &out);
    assert_eq!(plants.len(), 1, "plant processes: {plants:?}");
    // SAFETY: kill(2) with a pid just read from /proc.
    assert_eq!(unsafe { libc::kill(plants[0], libc::SIGKILL) }, 0);
    let o = child.wait_with_output().unwrap();
    let all = text(&o);
    let clog = std::fs::read_to_string(out.join("controller.log")).unwrap_or_default();
    // the controller saw no plant process on its host: it ended on the silence, by itself,
    // with its results written, and not because the script stopped it
    assert!(clog.contains("taken as gone"), "{clog}\n{all}");
    let cj = read_json(&out.join("controller.json"));
    assert_eq!(cj["interrupted"], false, "{clog}");
    let answered = cj["counters"]["cycles"].as_u64().unwrap();
    assert!(
        answered > 10 && answered < 200,
        "{answered} answered\n{clog}"
    );
    let _ = std::fs::remove_dir_all(&out);
}

/// The plant's round trip histogram figure `q` (ns).
fn round_trip(dir: &std::path::Path, q: &str) -> u64 {
    read_json(&dir.join("plant.json"))["histograms"]["round_trip_ns"][q]
        .as_u64()
        .unwrap()
}

#[test]
#[ignore = "needs root and network and mount namespaces (.ci/run runs as root and builds the link)"]
fn a_delay_of_5_ms_each_way_shifts_the_round_trip_by_twice_that_and_misses_no_deadline() {
    let (_one, bridge) = ready();
    let args = ["--cycles", "100", "--period-ms", "100", "--law", "ppid"];
    let plain = out_dir("plain");
    let o = two_hosts(&bridge, &plain, &args);
    assert!(o.status.success(), "{}", text(&o));
    let delayed = out_dir("delay5");
    // tc netem where the kernel has it, else the link-delay relay (this VM's kernel has no
    // sch_netem); both delay each direction by 5 ms ± 1 ms
    let o = two_hosts(
        &bridge,
        &delayed,
        &[&args[..], &["--netem", "delay 5ms 1ms"]].concat(),
    );
    let all = text(&o);
    assert!(o.status.success(), "{all}");
    let link = std::fs::read_to_string(delayed.join("link.txt")).unwrap();
    assert!(
        link.contains("shaper: tc qdisc netem delay 5ms 1ms")
            || link.contains("shaper: link-delay relay"),
        "{link}"
    );
    let pj = read_json(&delayed.join("plant.json"));
    let c = &pj["counters"];
    for k in ["lost_samples", "rejected_samples", "controller_losses"] {
        assert_eq!(c[k], 0, "{k} in {c}\n{all}");
    }
    // no miss at the default deadline (half the period, 50 ms) unless this VM itself stalled
    // the path then: the plant's thread (its wake-up more than 20 ms late: the hypervisor, not
    // the link), or the unpinned SCHED_OTHER side of the path (bridge ends, relay, controller: a
    // state that took more than 25 ms to arrive, four times the most the relay adds, 6 ms;
    // seen once in a CI rehearsal: 59 ms, the plant's wake-up 2.5 ms late). At most 2.
    let misses = c["deadline_misses"].as_u64().unwrap();
    let late_wake = pj["histograms"]["wake_lateness_ns"]["max"]
        .as_u64()
        .unwrap();
    let slow_state =
        read_json(&delayed.join("report.json"))["histograms"]["state_latency_ns"]["max"]
            .as_u64()
            .unwrap();
    assert!(
        misses == 0 || (misses <= 2 && (late_wake > 20_000_000 || slow_state > 25_000_000)),
        "{misses} deadline misses at 5 ms delay (plant's latest wake-up {late_wake} ns, slowest state {slow_state} ns)\n{all}"
    );
    // every state crosses the link once and every torque once: + 2 × 5 ms; a round trip can
    // never be shorter than 2 × (5 − 1) ms
    let (min, p50, p50_plain) = (
        round_trip(&delayed, "min"),
        round_trip(&delayed, "p50"),
        round_trip(&plain, "p50"),
    );
    eprintln!(
        "round trip p50: {:.2} ms plain, {:.2} ms at 5 ms ± 1 ms each way (min {:.2} ms)",
        p50_plain as f64 / 1e6,
        p50 as f64 / 1e6,
        min as f64 / 1e6
    );
    assert!(min >= 8_000_000, "round trip min {min} ns < 8 ms\n{all}");
    let shift = p50 as f64 - p50_plain as f64;
    assert!(
        (6e6..=20e6).contains(&shift),
        "round trip p50 shifted by {shift} ns (expected about 10 ms)\n{all}"
    );
    // the delay changes the timing only: the same trajectory as without it
    let a = std::fs::read_to_string(plain.join("trace.csv")).unwrap();
    let b = std::fs::read_to_string(delayed.join("trace.csv")).unwrap();
    let plain_misses = read_json(&plain.join("plant.json"))["counters"]["deadline_misses"]
        .as_u64()
        .unwrap();
    if misses == 0 && plain_misses == 0 {
        assert!(a == b, "trace.csv differs with the delay\n{all}");
    }
    let _ = std::fs::remove_dir_all(&plain);
    let _ = std::fs::remove_dir_all(&delayed);
}

#[test]
#[ignore = "needs root and network and mount namespaces (.ci/run runs as root and builds the link)"]
fn a_one_second_link_cut_is_a_controller_loss_and_the_controller_returns_bumplessly() {
    let (_one, bridge) = ready();
    let out = out_dir("cut");
    // the loop starts about 1 s after the hosts (the plant waits for its controller first);
    // the cut at 5 s falls on the settled pendulum, around cycle 40
    let (loss_ms, period_ms, limit) = (300.0, 100.0, 100.0);
    let o = two_hosts(
        &bridge,
        &out,
        &[
            "--cycles",
            "120",
            "--period-ms",
            "100",
            "--law",
            "ppid",
            "--controller-loss-ms",
            "300",
            "--on-loss",
            "hold",
            "--cut-at-s",
            "5",
            "--cut-s",
            "1",
            "--rejoin-timeout-s",
            "3",
        ],
    );
    let all = text(&o);
    // the plant ended under control (status 0: not lost at the end), and so did the script
    assert!(o.status.success(), "{all}");
    let link = std::fs::read_to_string(out.join("link.txt")).unwrap();
    assert!(
        link.contains("link cut: down at") && link.contains("link cut: up at"),
        "{link}"
    );
    let pj = read_json(&out.join("plant.json"));
    let cj = read_json(&out.join("controller.json"));
    let s = &pj["info"]["supervisor"];
    assert_eq!(s["controller_losses"], 1, "{s}\n{all}");
    assert_eq!(s["takeovers"], 1, "{s}\n{all}");
    assert_eq!(s["ended_lost"], false, "{s}\n{all}");
    // declared lost within the loss time of the last accepted torque (checked at deadlines:
    // at most a period later)
    let detect = s["loss_detect_ms_max"].as_f64().unwrap();
    assert!(
        detect >= loss_ms && detect <= loss_ms + period_ms,
        "loss declared {detect} ms after the last accepted torque\n{all}"
    );
    // the safe state held the pendulum while the link was down (1 s − 0.3 s at least)
    let safe = s["safe_state_cycles"].as_u64().unwrap();
    assert!((6..=40).contains(&safe), "{safe} safe-state cycles\n{all}");
    let ev = s["events"].as_array().unwrap();
    let k_of = |name: &str| {
        ev.iter()
            .find(|e| e["event"] == name)
            .and_then(|e| e["k"].as_u64())
            .unwrap_or_else(|| panic!("no {name} event in {ev:?}"))
    };
    let (k_loss, k_back) = (k_of("loss"), k_of("takeover"));
    assert!(
        k_loss >= 20 && k_back > k_loss && k_back < 100,
        "loss at cycle {k_loss}, return at {k_back}\n{all}"
    );
    // the same controller came back, resumed from the state and the held torque: no kick
    let step = s["takeover_torque_step_max"].as_f64().unwrap();
    eprintln!(
        "link cut: loss at cycle {k_loss} after {detect} ms, {safe} safe-state cycles, return at cycle {k_back} with a torque step of {step:.4} N·m"
    );
    assert!(
        step <= 0.1 * limit,
        "return torque step {step} N·m > 10 % of the limit\n{all}"
    );
    let cc = &cj["counters"];
    assert_eq!(cc["sessions"], 1, "{cc}");
    // the states it answers while the plant still holds it lost are flagged: it resumes on the
    // first, and on any other answered before the plant took its torque. How many that is
    // depends on how soon each direction of the link carries samples again after the cut (1-4
    // seen across the link), a timing this test does not bound; the bound is the logical one:
    // only states published while the plant applied its safe state carry the flag
    let resumes = cc["loss_resumes"].as_u64().unwrap();
    assert!(
        (1..=safe).contains(&resumes),
        "the law was resumed {resumes} times on the return, over {safe} safe-state cycles: {cc}"
    );
    for k in ["lost_samples", "rejected_samples"] {
        assert_eq!(pj["counters"][k], 0, "plant {k}\n{all}");
        assert_eq!(cc[k], 0, "controller {k}\n{all}");
    }
    // and the pendulum is back on its reference
    let r = read_json(&out.join("report.json"));
    let e = r["metrics"]["final_e"].as_f64().unwrap();
    assert!(e.abs() < 1e-3, "final error {e}\n{all}");
    let _ = std::fs::remove_dir_all(&out);
}

/// The tunnel's iceoryx2 defaults, written by the script and printed in docs/TWO_HOSTS.md for
/// two real machines, must be at least what the processes ask for (a mirror service created by
/// the tunnel with smaller limits makes the process's open fail as incompatible); they are
/// written equal to the processes' constants. Needs neither root nor the tunnel.
#[test]
fn the_tunnel_configuration_in_the_script_and_the_docs_matches_the_services_limits() {
    use runtime::transport::{BUFFER, MAX_LISTENERS, MAX_NODES, MAX_SUBSCRIBERS, MAX_WRITERS};
    let want = [
        ("max-publishers", MAX_WRITERS),
        ("max-subscribers", MAX_SUBSCRIBERS),
        ("subscriber-max-buffer-size", BUFFER),
        ("max-notifiers", MAX_WRITERS),
        ("max-listeners", MAX_LISTENERS),
        ("max-nodes", MAX_NODES),
    ];
    for file in ["scripts/run_two_hosts.sh", "docs/TWO_HOSTS.md"] {
        let text = std::fs::read_to_string(workspace_root().join(file)).unwrap();
        for (key, value) in want {
            let found: Vec<usize> = text
                .lines()
                .filter_map(|l| l.trim().strip_prefix(key)?.trim().strip_prefix('='))
                .map(|v| v.trim().parse().unwrap_or(usize::MAX))
                .collect();
            assert!(!found.is_empty(), "{file}: no `{key} = N` line");
            assert!(
                found.iter().all(|&v| v == value),
                "{file}: {key} = {found:?}, the processes use {value}"
            );
        }
        for line in ["publisher-history-size = 0", "enable-safe-overflow = true"] {
            assert!(text.contains(line), "{file}: no `{line}`");
        }
    }
}

/// The pid of the bridge end (`program`) whose working directory is `dir` (read from /proc).
fn bridge_in(program: &str, dir: &std::path::Path) -> Option<i32> {
    let name = format!("/{program}");
    std::fs::read_dir("/proc").ok()?.flatten().find_map(|e| {
        let pid = e.file_name().to_str()?.parse::<i32>().ok()?;
        let raw = std::fs::read(e.path().join("cmdline")).ok()?;
        let prog = raw.split(|&b| b == 0).next()?;
        let cwd = std::fs::read_link(e.path().join("cwd")).ok()?;
        (prog.ends_with(name.as_bytes()) && cwd == dir).then_some(pid)
    })
}

/// `nsenter` into the mount and network namespaces of process `pid` (one simulated host),
/// working directory `wd`, running `program args`.
fn on_host_of(
    pid: i32,
    wd: &std::path::Path,
    program: &std::path::Path,
    args: &[String],
) -> Command {
    let mut c = Command::new("nsenter");
    c.arg(format!("--mount=/proc/{pid}/ns/mnt"))
        .arg(format!("--net=/proc/{pid}/ns/net"))
        .arg(format!("--wd={}", wd.display()))
        .arg("--")
        .arg(program)
        .args(args);
    c
}

/// The controller's end of the bridge (its link, or its tunnel) SIGKILLed mid-run; on the
/// controller's host something removes the dead end's node before a new one has bridged (here
/// the recorder, whose node creation cleans up dead nodes as every iceoryx2 node creation
/// does, the new end's included); then a new end, same command. The controller must not take the vanished bridge publisher for
/// a plant that left: it stays, and the plant takes it back. Without that (before the fix the
/// controller counted publishers on `pendulum/state`, which across hosts are the bridge's) the
/// controller ended in the gap and the plant held its safe state to the end.
#[test]
#[ignore = "needs root and network and mount namespaces (.ci/run runs as root and builds the link)"]
fn a_controller_outlives_its_bridge_killed_and_restarted_and_the_plant_takes_it_back() {
    let (_one, bridge) = ready();
    if let Err(why) = integration_tests::ensure_installed("nsenter", "util-linux") {
        panic!("two_hosts: cannot run here: {why}");
    }
    let out = out_dir("bridge-restart");
    // the recorder runs inside host B, which mounts its own /tmp: a binary under /tmp (a
    // CARGO_TARGET_DIR there) is copied beside the results first (out_dir is not under /tmp)
    let mut recorder = integration_tests::observer_binary().to_path_buf();
    if recorder.starts_with("/tmp") || recorder.starts_with("/dev/shm") {
        let copy = out.join("pendulum-observe");
        std::fs::copy(&recorder, &copy).unwrap();
        recorder = copy;
    }
    let domain = format!("t{}-2h-restart", std::process::id());
    let host_b = out.join("two-hosts/B");
    let child = two_hosts_command(
        &bridge,
        &out,
        &[
            "--cycles",
            "200",
            "--period-ms",
            "50",
            "--rejoin-timeout-s",
            "5",
            "--domain",
            &domain,
        ],
    )
    .spawn()
    .unwrap();
    let t0 = std::time::Instant::now();
    let (ctrl, old) = loop {
        let c = pids_of("controller-proc", &out);
        if let (Some(&c), Some(t)) = (c.first(), bridge_in(bridge.program, &host_b)) {
            break (c, t);
        }
        if t0.elapsed().as_secs() >= 60 {
            give_up(child, "the controller's host never started");
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    };
    // let the loop run past the reference step's settling (about 80 of the 200 cycles), then
    // kill the controller's end of the bridge
    std::thread::sleep(std::time::Duration::from_secs(5));
    // the old end's own command: its program is the path the script gave host B (a copy
    // when it lives under /tmp)
    let raw = std::fs::read(format!("/proc/{old}/cmdline")).unwrap();
    let mut argv = raw
        .split(|&b| b == 0)
        .filter(|a| !a.is_empty())
        .map(|a| String::from_utf8_lossy(a).into_owned());
    let program = PathBuf::from(argv.next().expect("the bridge end's argv[0]"));
    let args: Vec<String> = argv.collect();
    // SAFETY: kill(2) with a pid just read from /proc.
    assert_eq!(unsafe { libc::kill(old, libc::SIGKILL) }, 0);
    std::thread::sleep(std::time::Duration::from_millis(300));
    // the dead end's node removed on B, no bridge yet: one second of it
    let mcap = out.join("gap.mcap");
    let mut rec = on_host_of(
        ctrl,
        &host_b,
        &recorder,
        &[
            "record".into(),
            "--domain".into(),
            domain.clone(),
            "--out".into(),
            mcap.display().to_string(),
        ],
    )
    .stdout(std::process::Stdio::null())
    .stderr(std::process::Stdio::null())
    .spawn()
    .unwrap();
    let t1 = std::time::Instant::now();
    while !mcap.exists() {
        assert!(t1.elapsed().as_secs() < 20, "the recorder never subscribed");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    std::thread::sleep(std::time::Duration::from_secs(1));
    let controller_alive = std::path::Path::new(&format!("/proc/{ctrl}")).exists();
    // SAFETY: kill(2) with the pid of a child we spawned and have not reaped.
    unsafe { libc::kill(rec.id() as libc::pid_t, libc::SIGTERM) };
    let _ = rec.wait();
    // a new end on B, the same command (the script's teardown ends it with the namespace)
    let log = std::fs::File::create(out.join("bridge-B2.log")).unwrap();
    let mut new = on_host_of(ctrl, &host_b, &program, &args)
        .stdout(log.try_clone().unwrap())
        .stderr(log)
        .spawn()
        .unwrap();
    let o = child.wait_with_output().unwrap();
    let _ = new.wait();
    let all = text(&o);
    let plog = std::fs::read_to_string(out.join("plant.log")).unwrap_or_default();
    let clog = std::fs::read_to_string(out.join("controller.log")).unwrap_or_default();
    assert!(
        controller_alive,
        "the controller ended while its host had no bridge\n{clog}\n{all}"
    );
    assert!(o.status.success(), "{plog}\n{clog}\n{all}");
    assert!(plog.contains("a controller took over"), "{plog}\n{all}");
    // it ended on the silence after the plant's last cycle, by itself
    assert!(clog.contains("taken as gone"), "{clog}\n{all}");
    let r = read_json(&out.join("report.json"));
    let s = &r["supervisor"];
    assert_eq!(s["controller_losses"], 1, "{s}");
    assert_eq!(s["takeovers"], 1, "{s}");
    assert_eq!(r["sessions"], 1, "{r}");
    // the pendulum settled again after the held torque
    let final_e = r["metrics"]["final_e"].as_f64().unwrap();
    assert!(
        final_e.abs() < 1e-3,
        "final tracking error {final_e}\n{plog}"
    );
    let _ = std::fs::remove_dir_all(&out);
}

/// The zenoh Python binding's version: the zenoh pendulum-link is built with (link/Cargo.toml).
const PYTHON_ZENOH: &str = "eclipse-zenoh==1.10.2";

/// `<target>/tools/python-zenoh`, with zenoh's Python binding in it (pip, once: by `.ci/run`,
/// or here), or why it cannot be had.
fn python_zenoh() -> Result<PathBuf, String> {
    let dir = target_dir().join("tools/python-zenoh");
    let importable = || {
        Command::new("python3")
            .args(["-c", "import zenoh"])
            .env("PYTHONPATH", &dir)
            .output()
            .is_ok_and(|o| o.status.success())
    };
    if importable() {
        return Ok(dir);
    }
    // (Debian's own python3 marks its environment externally managed; --target does not touch
    // it, so the second try says so)
    let pip = |extra: &[&str]| {
        Command::new("python3")
            .args(["-m", "pip", "install", "-q"])
            .args(extra)
            .arg("--target")
            .arg(&dir)
            .arg(PYTHON_ZENOH)
            .output()
            .map_err(|e| format!("python3: {e} (apt-get install python3 python3-pip)"))
    };
    let mut o = pip(&[])?;
    if !o.status.success() {
        o = pip(&["--break-system-packages"])?;
    }
    if !o.status.success() || !importable() {
        return Err(format!(
            "pip install --target {} {PYTHON_ZENOH} failed: {}",
            dir.display(),
            String::from_utf8_lossy(&o.stderr).trim()
        ));
    }
    Ok(dir)
}

/// A third host (its own mount namespace in the hosts' network) runs zenoh's Python binding
/// (`scripts/watch_link.py`, connected to the plant host's link as a zenoh client) while the
/// loop runs across the link: it decodes every state and torque from the documented payload,
/// refuses none, and what it decoded is the loop's own trace, bit for bit (each state's θ and
/// each torque's u against trace.csv's row of its cycle).
#[test]
#[ignore = "needs root and network and mount namespaces (.ci/run runs as root and builds the link) and zenoh's Python binding (.ci/run installs it)"]
fn a_python_zenoh_subscriber_on_a_third_host_sees_the_loops_own_samples() {
    let (_one, bridge) = ready();
    if bridge.program != "pendulum-link" {
        panic!(
            "two_hosts: cannot run here: the watcher reads the link's documented payloads; PENDULUM_RT_TWO_HOSTS_BRIDGE names the tunnel"
        );
    }
    let pythonpath =
        python_zenoh().unwrap_or_else(|why| panic!("two_hosts: cannot run here: {why}"));
    let out = out_dir("watch");
    let csv = out.join("watch.csv");
    let watch = format!(
        "PYTHONPATH={} python3 scripts/watch_link.py --connect {{endpoint}} --domain {{domain}} --quiet --csv {}",
        pythonpath.display(),
        csv.display()
    );
    let o = two_hosts(
        &bridge,
        &out,
        &[
            "--cycles",
            "60",
            "--period-ms",
            "50",
            "--law",
            "ppid",
            "--watch",
            &watch,
        ],
    );
    let all = text(&o);
    assert!(o.status.success(), "{all}");
    let log = std::fs::read_to_string(out.join("watch.log")).unwrap_or_default();
    assert!(log.contains("watch exit status 0"), "{log}\n{all}");
    assert!(log.contains(" 0 refused"), "{log}");
    let (head, trace) =
        integration_tests::parse_csv(&std::fs::read_to_string(out.join("trace.csv")).unwrap());
    let col = |n: &str| head.iter().position(|h| h == n).unwrap();
    let (kc, theta, u) = (col("k"), col("theta"), col("u"));
    let by_k: std::collections::HashMap<usize, &Vec<f64>> =
        trace.iter().map(|r| (r[kc] as usize, r)).collect();
    let text = std::fs::read_to_string(&csv).unwrap();
    let (mut states, mut torques) = (0, 0);
    for line in text.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let flags: u32 = f[6].parse().unwrap();
        if flags & common::wire::FLAG_REHEARSAL != 0 {
            continue; // the plant's hellos and their echo
        }
        let k: usize = f[1].parse().unwrap();
        let row = by_k
            .get(&k)
            .unwrap_or_else(|| panic!("the watcher saw cycle {k}, trace.csv has no row of it"));
        match f[0] {
            "state" => {
                assert_eq!(
                    f[2].parse::<f64>().unwrap(),
                    row[theta],
                    "state {k}: θ\n{line}"
                );
                states += 1;
            }
            "torque" => {
                assert_eq!(
                    f[4].parse::<f64>().unwrap(),
                    row[u],
                    "torque {k}: u\n{line}"
                );
                torques += 1;
            }
            other => panic!("watch.csv: kind {other}"),
        }
    }
    // it connected within the loop's first second: it saw most of the 60 cycles
    assert!(
        states >= 40 && torques >= 40,
        "the watcher decoded {states} states and {torques} torques of 60 cycles\n{log}"
    );
    let _ = std::fs::remove_dir_all(&out);
}
