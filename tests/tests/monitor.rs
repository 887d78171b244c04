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

/// The number after `label` on the line that has one (`│states      38  │`).
fn counter(screen: &str, label: &str) -> Option<u64> {
    let pat = format!("│{label} ");
    screen.lines().find_map(|l| {
        let rest = l.split_once(&pat)?.1;
        rest.split_whitespace().next()?.parse().ok()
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
