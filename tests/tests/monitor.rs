//! `pendulum-observe monitor` for real: run in tmux (a private server, 120×40) against a live
//! pair, its screen captured (`tmux capture-pane`) and read like a user would.
//!
//! - [`shows_a_live_pair_and_leaves_it_undisturbed`]: the pair runs 60 cycles at 50 ms; the
//!   monitor attaches while it runs. Its screen shows the domain, θ, the counters with states
//!   received and the latency table; once the pair has finished it says the pair left and
//!   keeps the data; arrows and other keys do not end it, `q` does, with status 0 and the
//!   terminal restored (the `stty` settings before and after are the same). The pair ran all
//!   its cycles and never lost its controller, a sample or a deadline, and no iceoryx2 file
//!   of the domain is left.
//! - [`waits_for_the_pair_and_leaves_on_sigterm_or_after_wait_s`]: in an empty domain the
//!   monitor says it waits for the pair; SIGTERM ends it with status 0, the terminal restored
//!   and back on the normal screen; so do Esc and Ctrl-C (a key in raw mode); closing its
//!   terminal (SIGHUP) ends it with its node removed from the domain; with
//!   `--wait-s 1` it gives up with status 1, says why, and restores the terminal too.
//! - [`bad_flags_and_no_terminal_are_usage_errors`]: no tmux needed.
//!
//! Needs `tmux`: on a machine without it the test installs the Debian package itself
//! (`apt-get`, as root or through `sudo -n`). The two tests that need it are `#[ignore]`d;
//! under `--include-ignored` (the README's and CI's test command) a machine where tmux
//! cannot be had fails them with the reason. No timing is asserted: every wait polls the
//! screen up to a generous deadline.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use integration_tests::*;

/// A private tmux server (`tmux -L <socket>`), killed when dropped (on failure too).
struct Tmux {
    socket: String,
}

impl Tmux {
    /// A tmux server of its own; without tmux (and no way to install it) the test fails with
    /// the reason (the tests that need it are `#[ignore]`d for that).
    fn new(test: &str, socket: &str) -> Self {
        if let Err(e) = ensure_installed("tmux", "tmux") {
            panic!("{test}: cannot run here: {e}");
        }
        Self {
            socket: socket.to_string(),
        }
    }

    fn run(&self, args: &[&str]) -> Output {
        Command::new("tmux")
            .args(["-u", "-f", "/dev/null", "-L", &self.socket])
            .args(args)
            .output()
            .expect("running tmux")
    }

    /// Starts session `name`, 120×40, running `sh script`.
    fn start(&self, name: &str, script: &Path) {
        let cmd = format!("sh {}", script.display());
        let o = self.run(&[
            "new-session",
            "-d",
            "-s",
            name,
            "-x",
            "120",
            "-y",
            "40",
            &cmd,
        ]);
        assert!(
            o.status.success(),
            "tmux new-session: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }

    /// The visible screen of session `name` (empty once it is gone).
    fn capture(&self, name: &str) -> String {
        String::from_utf8_lossy(&self.run(&["capture-pane", "-p", "-t", name]).stdout).into()
    }

    fn alive(&self, name: &str) -> bool {
        self.run(&["has-session", "-t", name]).status.success()
    }

    /// A pane variable of session `name` (`#{pane_pid}`, `#{alternate_on}`).
    fn display(&self, name: &str, format: &str) -> String {
        let o = self.run(&["display-message", "-p", "-t", name, format]);
        String::from_utf8_lossy(&o.stdout).trim().to_string()
    }

    fn send_keys(&self, name: &str, keys: &str) {
        let o = self.run(&["send-keys", "-t", name, keys]);
        assert!(o.status.success(), "tmux send-keys {keys}");
    }

    /// Captures the screen until `ok` holds or `timeout` passes; the last screen and whether
    /// `ok` held.
    fn wait_screen(
        &self,
        name: &str,
        timeout: Duration,
        ok: impl Fn(&str) -> bool,
    ) -> (String, bool) {
        let end = Instant::now() + timeout;
        loop {
            let s = self.capture(name);
            if ok(&s) {
                return (s, true);
            }
            if Instant::now() >= end {
                return (s, false);
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        let _ = self.run(&["kill-server"]);
        // tmux leaves its socket file behind: $TMUX_TMPDIR (or /tmp)/tmux-<uid>/<socket>
        let dir = std::env::var_os("TMUX_TMPDIR").unwrap_or_else(|| "/tmp".into());
        // SAFETY: getuid has no preconditions.
        let uid = unsafe { libc::getuid() };
        let _ = std::fs::remove_file(
            Path::new(&dir)
                .join(format!("tmux-{uid}"))
                .join(&self.socket),
        );
    }
}

/// Polls `f` every 100 ms until it is true or `timeout` passes.
fn wait_until(timeout: Duration, f: impl Fn() -> bool) -> bool {
    let end = Instant::now() + timeout;
    while Instant::now() < end {
        if f() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    f()
}

/// A shell script that runs the monitor with `args`, its stderr into `dir/monitor.err`, and
/// then writes `rc=<status> tty=<restored|changed>` to `dir/monitor.result` (the `stty`
/// settings before and after compared), prints `monitor exited: ...` and, with `linger`,
/// keeps the pane open.
fn monitor_script(dir: &Path, args: &[&str], linger: bool) -> (PathBuf, PathBuf) {
    let result = dir.join("monitor.result");
    let script = dir.join("monitor.sh");
    let text = format!(
        r#"before=$(stty -g)
'{bin}' monitor {args} 2>'{err}'
rc=$?
after=$(stty -g)
if [ "$before" = "$after" ]; then t=restored; else t=changed; fi
echo "rc=$rc tty=$t" >'{result}.tmp' && mv '{result}.tmp' '{result}'
echo "monitor exited: rc=$rc tty=$t"
{linger}
"#,
        bin = observer_binary().display(),
        args = args.join(" "),
        err = dir.join("monitor.err").display(),
        result = result.display(),
        linger = if linger { "exec sleep 600" } else { "" },
    );
    std::fs::write(&script, text).expect("writing the script");
    (script, result)
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_default()
}

/// The number after `label` in the panel cell that holds just the two (`│states   38│`,
/// whatever panel is beside it).
fn counter(screen: &str, label: &str) -> Option<u64> {
    cells(screen).iter().find_map(|c| {
        let rest = c.strip_prefix(label)?;
        if !rest.starts_with(' ') || rest.split_whitespace().count() != 1 {
            return None;
        }
        rest.trim().parse().ok()
    })
}

#[test]
#[ignore = "needs tmux (the test installs the Debian package as root or through sudo -n)"]
fn shows_a_live_pair_and_leaves_it_undisturbed() {
    const TEST: &str = "monitor live";
    let (domain, out) = scratch("monitor");
    let tmux = Tmux::new(TEST, &domain);
    let mon = out.join("mon");
    std::fs::create_dir_all(&mon).unwrap();
    let (script, result) =
        monitor_script(&mon, &["--domain", &domain, "--refresh-ms", "100"], false);
    let (p, c) = spawn_pair(
        &domain,
        &out,
        &["--cycles", "60", "--period-ms", "50"],
        &["--torque-deadline-ms", "45"],
        &[],
    );
    // attach to the running pair (it waits for the pair if it is not there yet)
    std::thread::sleep(Duration::from_millis(500));
    tmux.start("live", &script);
    std::thread::sleep(Duration::from_millis(1500));
    let (live, ok) = tmux.wait_screen("live", Duration::from_secs(20), |s| {
        counter(s, "states").is_some_and(|n| n > 0)
    });
    let err = || read(&mon.join("monitor.err"));
    assert!(
        ok,
        "{TEST}: no states counted on the screen:\n{live}\nstderr: {}",
        err()
    );
    eprintln!("{TEST}: the live screen:\n{live}");
    for want in [
        format!("domain {domain}"),
        "θ (rad)".to_string(),
        "u (N·m)".to_string(),
        "p50 µs".to_string(),
        "p99 µs".to_string(),
        "max µs".to_string(),
        "state latency".to_string(),
        "|period error|".to_string(),
        "torques lost".to_string(),
    ] {
        assert!(
            live.contains(&want),
            "{TEST}: {want:?} not on the screen:\n{live}"
        );
    }

    // the pair runs to its end, undisturbed
    let (po, co) = wait_pair(p, c);
    let logs = logs(&po, &co);
    assert!(
        po.status.success() && co.status.success(),
        "{TEST}: a process failed\n{logs}"
    );
    let pj = read_json(&out.join("plant.json"));
    let pc = &pj["counters"];
    assert_eq!(pc["cycles"], 60, "{TEST}: {pc}\n{logs}");
    assert_eq!(pc["controller_losses"], 0, "{TEST}: {pc}\n{logs}");
    assert_eq!(pc["lost_samples"], 0, "{TEST}: {pc}\n{logs}");
    assert_eq!(pc["deadline_misses"], 0, "{TEST}: {pc}\n{logs}");
    let cj = read_json(&out.join("controller.json"));
    assert_eq!(
        cj["counters"]["lost_samples"], 0,
        "{TEST}: {}",
        cj["counters"]
    );

    // the monitor says the pair left and keeps its data
    let gone = format!("the pair left domain {domain}");
    let (after, ok) = tmux.wait_screen("live", Duration::from_secs(15), |s| s.contains(&gone));
    assert!(
        ok,
        "{TEST}: {gone:?} not on the screen:\n{after}\nstderr: {}",
        err()
    );
    eprintln!("{TEST}: the screen after the pair left:\n{after}");
    assert!(
        after.contains("plant: absent") && after.contains("controller: absent"),
        "{after}"
    );
    let states = counter(&after, "states").unwrap_or(0);
    assert!(
        states >= counter(&live, "states").unwrap_or(0) && states <= 60,
        "{TEST}: {states} states after the run:\n{after}"
    );
    assert!(after.contains("state latency"), "{after}");

    // other keys (escape sequences) do not leave
    for key in ["Up", "Left", "F5", "a"] {
        tmux.send_keys("live", key);
    }
    std::thread::sleep(Duration::from_millis(500));
    assert!(
        tmux.alive("live") && !result.exists(),
        "{TEST}: an arrow, F5 or a ended the monitor"
    );

    // q leaves: the session ends, status 0, the terminal as it was
    tmux.send_keys("live", "q");
    assert!(
        wait_until(Duration::from_secs(10), || !tmux.alive("live")),
        "{TEST}: the monitor did not leave on q:\n{}",
        tmux.capture("live")
    );
    assert_eq!(
        read(&result).trim(),
        "rc=0 tty=restored",
        "stderr: {}",
        err()
    );
    assert!(err().trim().is_empty(), "{TEST}: monitor stderr: {}", err());
    let left = runtime::transport::leftover_files(&domain);
    assert!(left.is_empty(), "{TEST}: iceoryx2 files left: {left:?}");
    let _ = std::fs::remove_dir_all(&out);
}

/// True while process `pid` exists and is not a zombie.
fn running(pid: i32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|st| {
        // "pid (comm) S ...": the state follows the last ')'
        st.rsplit_once(')')
            .and_then(|(_, rest)| rest.split_whitespace().next())
            .is_some_and(|state| state != "Z" && state != "X")
    })
}

/// The monitor's process: the child of the pane's shell.
fn monitor_pid(tmux: &Tmux, session: &str) -> Option<i32> {
    let sh: i32 = tmux.display(session, "#{pane_pid}").parse().ok()?;
    let children = std::fs::read_to_string(format!("/proc/{sh}/task/{sh}/children")).ok()?;
    children.split_whitespace().next()?.parse().ok()
}

#[test]
#[ignore = "needs tmux (the test installs the Debian package as root or through sudo -n)"]
fn waits_for_the_pair_and_leaves_on_sigterm_or_after_wait_s() {
    const TEST: &str = "monitor waiting";
    let (domain, out) = scratch("monitor-wait");
    let tmux = Tmux::new(TEST, &domain);
    let (script, result) = monitor_script(&out, &["--domain", &domain, "--wait-s", "0"], true);
    tmux.start("wait", &script);
    let waiting = format!("waiting for the pair in domain {domain}");
    let (screen, ok) = tmux.wait_screen("wait", Duration::from_secs(20), |s| s.contains(&waiting));
    assert!(
        ok,
        "{TEST}: {waiting:?} not on the screen:\n{screen}\nstderr: {}",
        read(&out.join("monitor.err"))
    );
    assert!(screen.contains("plant: absent"), "{screen}");
    assert_eq!(
        tmux.display("wait", "#{alternate_on}"),
        "1",
        "the monitor uses the alternate screen"
    );

    let pid = monitor_pid(&tmux, "wait").expect("the monitor's pid");
    // SAFETY: kill has no memory preconditions; pid is the monitor this test started.
    assert_eq!(unsafe { libc::kill(pid, libc::SIGTERM) }, 0);
    assert!(
        wait_until(Duration::from_secs(10), || result.exists()),
        "{TEST}: the monitor did not end on SIGTERM:\n{}",
        tmux.capture("wait")
    );
    assert_eq!(read(&result).trim(), "rc=0 tty=restored");
    // back on the normal screen, where the script's line is
    let (screen, ok) = tmux.wait_screen("wait", Duration::from_secs(5), |s| {
        s.contains("monitor exited: rc=0 tty=restored")
    });
    assert!(ok, "{TEST}: after SIGTERM:\n{screen}");
    assert_eq!(tmux.display("wait", "#{alternate_on}"), "0", "{screen}");

    // Esc and Ctrl-C (a key in raw mode, not a signal) leave as q does
    for (i, key) in ["Escape", "C-c"].into_iter().enumerate() {
        let dir = out.join(format!("key-{i}"));
        std::fs::create_dir_all(&dir).unwrap();
        let (script, result) = monitor_script(&dir, &["--domain", &domain, "--wait-s", "0"], false);
        let session = format!("key-{i}");
        tmux.start(&session, &script);
        let (screen, ok) =
            tmux.wait_screen(&session, Duration::from_secs(20), |s| s.contains(&waiting));
        assert!(ok, "{TEST}: {key}: not waiting:\n{screen}");
        tmux.send_keys(&session, key);
        assert!(
            wait_until(Duration::from_secs(10), || result.exists()),
            "{TEST}: the monitor did not leave on {key}:\n{}",
            tmux.capture(&session)
        );
        assert_eq!(read(&result).trim(), "rc=0 tty=restored", "{key}");
    }

    // a closed terminal (tmux kill-session: SIGHUP) ends it too, its node removed
    let dir = out.join("hup");
    std::fs::create_dir_all(&dir).unwrap();
    // the monitor is the pane's process itself (exec), so that tmux reaps it
    let script = dir.join("monitor.sh");
    std::fs::write(
        &script,
        format!(
            "exec '{}' monitor --domain {domain} --wait-s 0 2>'{}'\n",
            observer_binary().display(),
            dir.join("monitor.err").display()
        ),
    )
    .unwrap();
    tmux.start("hup", &script);
    let (screen, ok) = tmux.wait_screen("hup", Duration::from_secs(20), |s| s.contains(&waiting));
    assert!(ok, "{TEST}: SIGHUP: not waiting:\n{screen}");
    let pid: i32 = tmux
        .display("hup", "#{pane_pid}")
        .parse()
        .expect("the pane's pid");
    assert!(tmux.run(&["kill-session", "-t", "hup"]).status.success());
    assert!(
        wait_until(Duration::from_secs(10), || !running(pid)),
        "{TEST}: the monitor (pid {pid}) outlived its terminal"
    );
    let left = runtime::transport::leftover_files(&domain);
    assert!(
        left.is_empty(),
        "{TEST}: after SIGHUP, iceoryx2 files left: {left:?}"
    );

    // --wait-s 1 without a pair: status 1, one line saying why, the terminal restored
    let dir = out.join("give-up");
    std::fs::create_dir_all(&dir).unwrap();
    let (script, result) = monitor_script(&dir, &["--domain", &domain, "--wait-s", "1"], false);
    tmux.start("give-up", &script);
    assert!(
        wait_until(Duration::from_secs(20), || result.exists()),
        "{TEST}: --wait-s 1 did not give up"
    );
    assert_eq!(read(&result).trim(), "rc=1 tty=restored");
    let err = read(&dir.join("monitor.err"));
    assert!(
        err.contains(&format!(
            "no plant or controller appeared in domain {domain} within --wait-s 1 s"
        )),
        "{err}"
    );
    let left = runtime::transport::leftover_files(&domain);
    assert!(left.is_empty(), "{TEST}: iceoryx2 files left: {left:?}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn bad_flags_and_no_terminal_are_usage_errors() {
    let run = |args: &[&str]| {
        let o = Command::new(observer_binary())
            .arg("monitor")
            .args(args)
            .output()
            .expect("running pendulum-observe");
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stderr).to_string(),
        )
    };
    for (args, want) in [
        (
            &["--domain", "x", "--window-s", "0"][..],
            "--window-s 0: must be between 1 and 600",
        ),
        (
            &["--domain", "x", "--window-s", "601"][..],
            "--window-s 601: must be between 1 and 600",
        ),
        (
            &["--domain", "x", "--refresh-ms", "49"][..],
            "--refresh-ms 49: must be between 50 and 5000",
        ),
        (
            &["--domain", "x", "--poll-ms", "0"][..],
            "--poll-ms 0: must be between 1 and 1000",
        ),
        (&["--domain", "a/b"][..], "--domain \"a/b\""),
        // stdout is a pipe here
        (&["--domain", "x"][..], "standard output is not one"),
    ] {
        let (code, err) = run(args);
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: one line: {err}");
    }
    let (code, help) = {
        let o = Command::new(observer_binary())
            .args(["monitor", "--help"])
            .output()
            .unwrap();
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stdout).to_string(),
        )
    };
    assert_eq!(code, Some(0));
    for flag in [
        "--domain",
        "--window-s",
        "--refresh-ms",
        "--poll-ms",
        "--wait-s",
    ] {
        assert!(help.contains(flag), "{flag} not in --help:\n{help}");
    }
}

/// Nearest-rank `q` (in percent) of sorted `v`: the value at 0-based index ⌈n·q/100⌉ − 1.
fn nearest_rank(v: &[u64], q: usize) -> u64 {
    v[((v.len() * q).div_ceil(100)).max(1) - 1]
}

/// `ns` in `unit` (`µs`, `ms`, `s`) with three decimals, rounded half up: what the monitor's
/// latency table must show for it, computed here, not with the monitor's code.
fn in_unit(ns: u64, unit: &str) -> String {
    let per: u64 = match unit {
        "µs" => 1,
        "ms" => 1_000,
        "s" => 1_000_000,
        other => panic!("unknown unit {other:?}"),
    };
    let t = (ns + per / 2) / per;
    format!("{}.{:03}", t / 1000, t % 1000)
}

/// The panel cells of a screen: each line's text between two `│`, trimmed.
fn cells(screen: &str) -> Vec<String> {
    screen
        .lines()
        .flat_map(|l| {
            let parts: Vec<&str> = l.split('│').collect();
            let n = parts.len();
            parts
                .into_iter()
                .enumerate()
                .filter(move |(i, _)| *i > 0 && *i + 1 < n)
                .map(|(_, p)| p.trim().to_string())
                .collect::<Vec<_>>()
        })
        .collect()
}

#[test]
#[ignore = "needs tmux (the test installs the Debian package as root or through sudo -n)"]
fn every_number_on_screen_at_80x24_60x20_40x12_is_the_recordings() {
    const TEST: &str = "monitor sizes";
    let (domain, out) = scratch("monsize");
    let tmux = Tmux::new(TEST, &domain);
    // the pair's binaries first: a build after the monitor started would eat its --wait-s
    let _ = binaries();
    const SIZES: [(u16, u16); 3] = [(80, 24), (60, 20), (40, 12)];
    // one monitor (a domain has places for the peer and three observers: the recorder and
    // this one), resized to each size once the pair has left and its figures are final
    let dir = out.join("mon");
    std::fs::create_dir_all(&dir).unwrap();
    let (script, _) = monitor_script(
        &dir,
        &[
            "--domain",
            &domain,
            "--refresh-ms",
            "100",
            "--window-s",
            "60",
        ],
        true,
    );
    let name = "sizes";
    let cmd = format!("sh {}", script.display());
    let o = tmux.run(&[
        "new-session",
        "-d",
        "-s",
        name,
        "-x",
        "80",
        "-y",
        "24",
        &cmd,
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // it waits for the pair, so that it sees every sample from the first
    let (s, ok) = tmux.wait_screen(name, Duration::from_secs(20), |s| s.contains("waiting"));
    assert!(
        ok,
        "{TEST}: not waiting:\n{s}\n{}",
        read(&dir.join("monitor.err"))
    );
    let rec = start_recorder(&domain, &out, &[]);
    let (p, c) = spawn_pair(
        &domain,
        &out,
        &["--cycles", "150", "--period-ms", "20"],
        &["--theta0", "0.1"],
        &["--law", "cgpc"],
    );
    // ten 12 ms stalls of the plant, 130 ms apart, once the loop runs (20 states on the
    // monitor's screen): each one that holds a wake-up (11 chances in 20) makes it more than
    // 1 ms late, a period error of at least four digits in µs, as wide as the figures that
    // were cut at 80×24; none is long enough to skip a period (its gap would exclude it)
    let (s, ok) = tmux.wait_screen(name, Duration::from_secs(30), |s| {
        counter(s, "states").is_some_and(|n| n >= 20)
    });
    assert!(ok, "{TEST}: the loop did not start:\n{s}");
    for _ in 0..10 {
        // SAFETY: kill(2) with the pid of a child we spawned and have not reaped.
        let stopped = unsafe { libc::kill(p.id() as libc::pid_t, libc::SIGSTOP) };
        std::thread::sleep(Duration::from_millis(12));
        // SAFETY: as above.
        let continued = unsafe { libc::kill(p.id() as libc::pid_t, libc::SIGCONT) };
        assert_eq!(
            (stopped, continued),
            (0, 0),
            "{TEST}: SIGSTOP/SIGCONT to the plant"
        );
        std::thread::sleep(Duration::from_millis(130));
    }
    let (po, co) = wait_pair(p, c);
    assert!(
        po.status.success() && co.status.success(),
        "{TEST}: {}",
        logs(&po, &co)
    );
    let ro = terminate(rec);
    assert!(
        ro.status.success(),
        "{}",
        String::from_utf8_lossy(&ro.stderr)
    );

    // the same window from the recording (the whole run: --window-s 60)
    let r = recording::read(&out.join("run.mcap")).expect("run.mcap");
    // (a tap's losses are counted, and the monitor's counters must say the same)
    assert!(
        r.states.len() >= 90,
        "{TEST}: {} states recorded",
        r.states.len()
    );
    let mut rows: Vec<Vec<u64>> = vec![
        r.timings.iter().map(|t| t.state_latency_ns).collect(),
        r.timings.iter().map(|t| t.turnaround_ns).collect(),
        r.timings.iter().map(|t| t.compute_ns).collect(),
        r.timings.iter().map(|t| t.state_to_torque_ns).collect(),
        r.states
            .windows(2)
            .filter(|w| w[0].incarnation == w[1].incarnation && w[1].seq == w[0].seq + 1)
            .map(|w| {
                (w[1].publish_ns as i64 - w[0].publish_ns as i64 - w[1].period_ns as i64)
                    .unsigned_abs()
            })
            .collect(),
    ];
    for v in &mut rows {
        v.sort_unstable();
    }
    let stall = *rows[4].last().unwrap();
    assert!(
        stall >= 1_000_000,
        "{TEST}: ten stalls gave a period error of only {stall} ns"
    );
    let counters = r.counters().unwrap().unwrap();
    let want_counters: [(&str, u64); 6] = [
        ("states", r.states.len() as u64),
        ("torques", r.torques.len() as u64),
        ("rehearsals", counters.rehearsals),
        ("states lost", counters.states_lost),
        ("torques lost", counters.torques_lost),
        ("plant incarnations", counters.plant_incarnations),
    ];
    const LABELS: [&str; 5] = [
        "state latency",
        "turnaround",
        "compute",
        "state→torque",
        "|period error|",
    ];

    let words = |s: &str| s.split_whitespace().collect::<Vec<_>>().join(" ");
    let gone = format!("the pair left domain {domain}");
    let (screen, ok) =
        tmux.wait_screen(name, Duration::from_secs(20), |s| words(s).contains(&gone));
    let err = read(&dir.join("monitor.err"));
    assert!(ok, "{TEST}: the pair's leaving not said:\n{screen}\n{err}");
    for (w, h) in SIZES {
        let o = tmux.run(&[
            "resize-window",
            "-t",
            name,
            "-x",
            &w.to_string(),
            "-y",
            &h.to_string(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(
            tmux.display(name, "#{window_width}x#{window_height}"),
            format!("{w}x{h}")
        );
        // redrawn at the new size (every 100 ms, and on the resize itself)
        std::thread::sleep(Duration::from_millis(800));
        let screen = tmux.capture(name);
        assert!(
            words(&screen).contains("pair left"),
            "{TEST} {w}×{h}: not redrawn:\n{screen}"
        );
        eprintln!("{TEST}: {w}×{h}:\n{screen}");
        let cells = cells(&screen);
        let mut checked = 0;
        let mut hidden_any = false;
        // the counters: each label shown with the recording's count
        for (label, want) in want_counters {
            let found: Vec<&String> = cells
                .iter()
                .filter(|c| {
                    c.strip_prefix(label).is_some_and(|rest| {
                        rest.starts_with(' ') && rest.split_whitespace().count() == 1
                    })
                })
                .collect();
            match found.as_slice() {
                [] => hidden_any = true,
                [c] => {
                    let got = c[label.len()..].trim();
                    assert_eq!(got, want.to_string(), "{TEST} {w}×{h}: {label}:\n{screen}");
                    checked += 1;
                }
                more => panic!("{TEST} {w}×{h}: {label} shown {} times", more.len()),
            }
        }
        // the latency table: its header names the columns shown and their units
        let head = cells.iter().find(|c| {
            let t: Vec<&str> = c.split_whitespace().collect();
            t.iter().any(|x| *x == "max" || *x == "p99" || *x == "p50")
                && t.iter().any(|x| ["µs", "ms", "s"].contains(x))
        });
        match head {
            None => hidden_any = true,
            Some(head) => {
                let t: Vec<&str> = head.split_whitespace().collect();
                let mut cols: Vec<(&str, Option<&str>)> = Vec::new();
                let mut i = 0;
                while i < t.len() {
                    if t[i] == "n" {
                        cols.push(("n", None));
                        i += 1;
                    } else {
                        cols.push((t[i], Some(t[i + 1])));
                        i += 2;
                    }
                }
                if cols.len() < 4 {
                    hidden_any = true;
                }
                for (row, label) in LABELS.iter().enumerate() {
                    let cell = cells
                        .iter()
                        .find(|c| c.starts_with(label))
                        .unwrap_or_else(|| panic!("{TEST} {w}×{h}: no row {label}:\n{screen}"));
                    let got: Vec<&str> = cell[label.len()..].split_whitespace().collect();
                    let v = &rows[row];
                    let want: Vec<String> = cols
                        .iter()
                        .map(|(c, unit)| match (*c, unit) {
                            ("n", _) => v.len().to_string(),
                            ("p50", Some(u)) => in_unit(nearest_rank(v, 50), u),
                            ("p99", Some(u)) => in_unit(nearest_rank(v, 99), u),
                            ("max", Some(u)) => in_unit(*v.last().unwrap(), u),
                            other => panic!("{TEST}: column {other:?}"),
                        })
                        .collect();
                    assert_eq!(
                        got, want,
                        "{TEST} {w}×{h}: {label}: a figure cut or wrong (columns {cols:?}):\n{screen}"
                    );
                    checked += got.len();
                }
            }
        }
        // what is hidden is said, with the size that shows everything
        let flat = words(&screen);
        if hidden_any {
            assert!(
                flat.contains(&format!("terminal {w}×{h}:")) && flat.contains("hidden, needs"),
                "{TEST} {w}×{h}: parts hidden without a word:\n{screen}"
            );
        }
        assert!(
            checked > 0 || flat.contains("latency panel hidden"),
            "{TEST} {w}×{h}: no figure on the screen, and the latency panel not said hidden:\n{screen}"
        );
        // no figure with a float's rounding noise (`60.00000000000001`)
        assert!(
            !screen.contains("0000000"),
            "{TEST} {w}×{h}: a figure with rounding noise:\n{screen}"
        );
        eprintln!("{TEST}: {w}×{h}: {checked} figures equal to the recording's");
    }
    let _ = std::fs::remove_dir_all(&out);
}
