//! Every system call of both loop threads, traced by `strace`: one cycle of either process
//! prints nothing, does no file I/O, maps no memory and never waits on or wakes a lock.
//!
//! Both processes run under `strace -f` (40 cycles at 50 ms, in their own domain), once per
//! wake-up mode, the hybrid and event ones with the recorder (`pendulum-observe record`)
//! subscribed to both streams, as `scripts/run.sh` runs it: an extra subscriber adds no system
//! call to either loop. Each loop thread renames itself `plant-rt` / `controller-rt` just before its
//! first cycle and back just after its last (`runtime::activity`), and `strace` prints those
//! `prctl(PR_SET_NAME, ...)` calls, so the trace marks exactly the loop. Every system call the
//! loop thread made in between must be one of the steady-state calls of the one table of
//! allowed calls, `runtime::seccomp::LOOP_SYSCALLS` ([`allowed`]: its `Class::Steady` entries,
//! each with its why there):
//!
//! - `clock_nanosleep`: the absolute-time sleep (plant's schedule, controller's hybrid wake-up);
//! - `ppoll`: a blocking wait on an iceoryx2 event socket (with an hrtimer timeout);
//! - `sendto`: an iceoryx2 event notification (a Unix datagram);
//! - `recvfrom`: draining iceoryx2 event notifications.
//!
//! The same table is the seccomp filter both loop threads run under (on by default): the
//! processes must say so in their reports (`rt.seccomp`), so this test also proves that the
//! filter lets a whole run through, the recorder attached. The table's other classes (a peer
//! coming or going, signals, the thread's end) are allowed by the filter, but not here: none of
//! them happens in these runs' loops.
//!
//! Anything else fails the test with the offending lines: `write`/`writev` (a print or a log),
//! `openat`/`read` (file I/O), `mmap`/`munmap`/`brk` (allocation reaching the kernel), `futex`
//! (waiting on, or waking a waiter of, a lock another thread holds: an uncontended lock makes
//! no system call, so a `futex` here means the loop thread shared a lock with someone), or
//! anything new. Signals delivered to the loop thread are reported too.
//!
//! Needs `strace`: on a machine without a working one the test installs the Debian package
//! itself (`apt-get`, as root or through `sudo -n`), or unpacks it under the target directory
//! where the system copy cannot be used, so the README's test command needs nothing
//! installed by hand.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use integration_tests::*;

const CYCLES: u64 = 40;

/// The system calls a loop thread may make in steady state: the `Class::Steady` entries of
/// `runtime::seccomp::LOOP_SYSCALLS` (see the module docs for why each is there).
fn allowed() -> Vec<&'static str> {
    runtime::seccomp::steady_names()
}

/// What one loop thread did between its two renamings.
#[derive(Debug, Default)]
struct Window {
    /// Threads that entered the window (must be exactly one).
    threads: Vec<String>,
    /// Whether the window was closed (the thread renamed itself back).
    closed: bool,
    /// System call name → count.
    calls: BTreeMap<String, u64>,
    /// Lines of calls outside [`allowed`] and of signals (first 20).
    offending: Vec<String>,
}

/// Parses an `strace -f -qq` output file (lines `TID  call(args) = ret`, with
/// `<unfinished ...>` / `<... call resumed>` pairs, `--- SIG... ---` and `+++ ... +++`).
fn window(trace: &Path, rt_name: &str) -> Window {
    let text =
        std::fs::read_to_string(trace).unwrap_or_else(|e| panic!("{}: {e}", trace.display()));
    let start_marker = format!("prctl(PR_SET_NAME, \"{rt_name}\"");
    let allowed = allowed();
    let mut w = Window::default();
    let mut inside: Option<String> = None;
    for line in text.lines() {
        let (tid, rest) = match line.split_once(char::is_whitespace) {
            Some((t, r)) if t.chars().all(|c| c.is_ascii_digit()) => (t, r.trim_start()),
            _ => continue,
        };
        if rest.starts_with(&start_marker) {
            w.threads.push(tid.to_string());
            inside = Some(tid.to_string());
            continue;
        }
        if inside.as_deref() != Some(tid) {
            continue;
        }
        if rest.starts_with("prctl(PR_SET_NAME,") {
            w.closed = true;
            inside = None;
            continue;
        }
        if rest.starts_with("<...") {
            continue; // the second half of a call already counted
        }
        if rest.starts_with("---") || rest.starts_with("+++") {
            if w.offending.len() < 20 {
                w.offending.push(line.to_string());
            }
            continue;
        }
        let name: String = rest
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
            .collect();
        if !allowed.contains(&name.as_str()) && w.offending.len() < 20 {
            w.offending.push(line.to_string());
        }
        *w.calls.entry(name).or_default() += 1;
    }
    w
}

fn runs(strace: &Path) -> bool {
    Command::new(strace)
        .arg("-V")
        .output()
        .is_ok_and(|o| o.status.success())
}

/// A working `strace`, so that the README's test command needs nothing installed by hand:
/// the one on the PATH; else the Debian package, installed with apt-get (as root or through
/// `sudo -n`); else, where the system copy cannot be used (e.g. hidden by a mount), the
/// package unpacked privately under the target directory (`apt-get download` +
/// `dpkg-deb -x`; its libraries come with the system install). Once per test process.
fn strace() -> Result<PathBuf, String> {
    static FOUND: std::sync::OnceLock<Result<PathBuf, String>> = std::sync::OnceLock::new();
    FOUND
        .get_or_init(|| {
            let system = PathBuf::from("strace");
            if runs(&system) {
                return Ok(system);
            }
            let dir = target_dir().join("tools").join("strace");
            let private = dir.join("usr/bin/strace");
            if runs(&private) {
                return Ok(private);
            }
            eprintln!("rt_syscalls: no working strace: installing the Debian package");
            let tmp = std::env::temp_dir();
            as_root(&["apt-get", "update", "-qq"], &tmp)?;
            as_root(
                &[
                    "apt-get",
                    "install",
                    "-y",
                    "-qq",
                    "--no-install-recommends",
                    "strace",
                ],
                &tmp,
            )?;
            if runs(&system) {
                return Ok(system);
            }
            std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
            let o = Command::new("apt-get")
                .args(["download", "-qq", "strace"])
                .current_dir(&dir)
                .output()
                .map_err(|e| format!("apt-get download: {e}"))?;
            if !o.status.success() {
                return Err(format!(
                    "apt-get download strace: {}",
                    String::from_utf8_lossy(&o.stderr).trim()
                ));
            }
            let deb = std::fs::read_dir(&dir)
                .map_err(|e| e.to_string())?
                .flatten()
                .map(|e| e.path())
                .find(|p| p.extension().is_some_and(|x| x == "deb"))
                .ok_or("apt-get download left no .deb")?;
            let ok = Command::new("dpkg-deb")
                .arg("-x")
                .arg(&deb)
                .arg(&dir)
                .status()
                .is_ok_and(|s| s.success());
            if ok && runs(&private) {
                Ok(private)
            } else {
                Err(format!("{} unpacked but does not run", private.display()))
            }
        })
        .clone()
}

/// One traced pair at a time: the `spin` controller holds CPU 1 at SCHED_FIFO, which would
/// starve another pair's controller pinned there.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn run(law: &str, wake: &str, record: bool) {
    let _one = ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let strace = strace().unwrap_or_else(|e| {
        panic!(
            "this test needs strace and could not install it ({e}); install it by hand: apt-get install strace"
        )
    });
    eprintln!("rt_syscalls: strace: {}", strace.display());
    let (domain, out) = scratch(&format!("strace-{wake}"));
    std::fs::create_dir_all(&out).unwrap();
    let ptrace = out.join("plant.strace");
    let ctrace = out.join("controller.strace");
    let wrap = |f: &Path| {
        vec![
            strace.display().to_string(),
            "-f".to_string(),
            "-qq".to_string(),
            "-o".to_string(),
            f.to_str().unwrap().to_string(),
        ]
    };
    let (pw, cw) = (wrap(&ptrace), wrap(&ctrace));
    let pw: Vec<&str> = pw.iter().map(String::as_str).collect();
    let cw: Vec<&str> = cw.iter().map(String::as_str).collect();
    let cycles = CYCLES.to_string();
    let common = ["--cycles", &cycles, "--period-ms", "50"];
    let recorder = record.then(|| start_recorder(&domain, &out, &[]));
    let (p, c) = spawn_pair_wrapped(
        &pw,
        &cw,
        &domain,
        &out,
        &common,
        &["--torque-deadline-ms", "45"],
        &["--law", law, "--wake", wake],
    );
    let (po, co) = wait_pair(p, c);
    let logs = logs(&po, &co);
    assert!(
        po.status.success() && co.status.success(),
        "{law}/{wake}: a process failed under strace\n{logs}"
    );
    if let Some(rec) = recorder {
        let o = terminate(rec);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let r = recording::read(&out.join("run.mcap")).unwrap();
        assert_eq!(
            r.states.len() as u64,
            CYCLES,
            "{law}/{wake}: the recorder was attached through the whole loop"
        );
    }

    for (process, trace, rt_name) in [
        ("plant", &ptrace, "plant-rt"),
        ("controller", &ctrace, "controller-rt"),
    ] {
        let w = window(trace, rt_name);
        let what = format!("{law}/{wake}: {process} loop thread");
        assert_eq!(
            w.threads.len(),
            1,
            "{what}: expected one thread renamed {rt_name:?} in {}, found {:?}\n{logs}",
            trace.display(),
            w.threads
        );
        assert!(w.closed, "{what}: the loop never ended in the trace");
        assert!(
            w.offending.is_empty(),
            "{what} made system calls outside {:?} (or got signals):\n{}\nall calls: {:?}",
            allowed(),
            w.offending.join("\n"),
            w.calls
        );
        if process == "plant" {
            // the window covers the whole loop: one absolute sleep per wake-up at least; a
            // stall of this VM (an overrun) skips its cycle and the ones whose instant passed
            // (never slept for): cycles - skipped + overruns (plant-proc's cycle.rs)
            let pc = &read_json(&out.join("plant.json"))["counters"];
            let (skipped, overruns) = (
                pc["skipped_periods"].as_u64().unwrap_or(0),
                pc["overruns"].as_u64().unwrap_or(0),
            );
            let sleeps = w.calls.get("clock_nanosleep").copied().unwrap_or(0);
            assert!(
                sleeps >= CYCLES - skipped + overruns,
                "{what}: {sleeps} clock_nanosleep calls for {CYCLES} cycles: {:?}",
                w.calls
            );
        }
        eprintln!("{what}: {:?}", w.calls);
        let report = read_json(&out.join(format!("{process}.json")));
        assert_eq!(
            report["rt"]["seccomp"], true,
            "{what}: ran under the seccomp allow-list\n{logs}"
        );
    }
    let left = runtime::transport::leftover_files(&domain);
    assert!(
        left.is_empty(),
        "{law}/{wake}: iceoryx2 files left: {left:?}"
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn loop_threads_make_only_sleep_and_event_syscalls_hybrid_ppid() {
    run("ppid", "hybrid", true);
}

#[test]
fn loop_threads_make_only_sleep_and_event_syscalls_event_cgpc() {
    run("cgpc", "event", true);
}

#[test]
fn loop_threads_make_only_sleep_and_event_syscalls_spin_gpc_online() {
    run("gpc-online", "spin", false);
}

#[test]
fn the_parser_flags_a_write_inside_the_window() {
    // the parser itself must be able to fail: a synthetic trace with a write in the window
    let dir = std::env::temp_dir().join(format!("strace-parse-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("t.strace");
    std::fs::write(
        &f,
        "10  openat(AT_FDCWD, \"x\", O_RDONLY) = 3\n\
         10  prctl(PR_SET_NAME, \"plant-rt\") = 0\n\
         11  write(2, \"other thread\", 12) = 12\n\
         10  clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, {tv_sec=1, tv_nsec=0},  <unfinished ...>\n\
         10  <... clock_nanosleep resumed>NULL) = 0\n\
         10  write(2, \"oops\", 4) = 4\n\
         10  prctl(PR_SET_NAME, \"plant-proc\") = 0\n\
         10  write(1, \"after\", 5) = 5\n",
    )
    .unwrap();
    let w = window(&f, "plant-rt");
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(w.threads, ["10"]);
    assert!(w.closed);
    assert_eq!(w.calls.get("clock_nanosleep"), Some(&1));
    assert_eq!(w.calls.get("write"), Some(&1));
    assert_eq!(w.offending.len(), 1, "{:?}", w.offending);
    assert!(w.offending[0].contains("oops"));
}
