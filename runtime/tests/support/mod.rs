//! Helpers shared by the integration tests: unique domains and child processes that re-run
//! the test binary itself in a given role.
#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::process::{Child, ChildStdout, Command, ExitStatus, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// Environment variable naming the role a child process plays.
pub const ROLE: &str = "RUNTIME_TEST_ROLE";
/// Environment variable carrying the domain of the child process.
pub const DOMAIN: &str = "RUNTIME_TEST_DOMAIN";

/// A domain nobody else uses: tag, pid and time (at most 32 characters).
pub fn unique_domain(tag: &str) -> String {
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos()
        % 1_000_000_000_000;
    let d = format!("{tag}_{}_{t}", std::process::id());
    runtime::validate_domain(&d).unwrap();
    d
}

/// The role of this process if it was started by [`child`], else `None`.
pub fn role() -> Option<(String, String)> {
    let role = std::env::var(ROLE).ok()?;
    let domain = std::env::var(DOMAIN).unwrap_or_default();
    Some((role, domain))
}

/// A command re-running only the test `entry` of this test binary with the given role.
pub fn child(entry: &str, role: &str, domain: &str) -> Command {
    let mut c = Command::new(std::env::current_exe().unwrap());
    c.args([entry, "--exact", "--nocapture", "--test-threads=1"])
        .env(ROLE, role)
        .env(DOMAIN, domain)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit());
    c
}

/// Reads the child's stdout lines on a helper thread.
pub fn lines(out: ChildStdout) -> mpsc::Receiver<String> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for l in BufReader::new(out).lines() {
            let Ok(l) = l else { break };
            if tx.send(l).is_err() {
                break;
            }
        }
    });
    rx
}

/// Waits until a line containing `needle` arrives; returns all lines read so far.
pub fn wait_line(rx: &mpsc::Receiver<String>, needle: &str, timeout: Duration) -> Vec<String> {
    let end = Instant::now() + timeout;
    let mut seen = Vec::new();
    loop {
        let left = end.saturating_duration_since(Instant::now());
        match rx.recv_timeout(left) {
            Ok(l) => {
                let hit = l.contains(needle);
                seen.push(l);
                if hit {
                    return seen;
                }
            }
            Err(_) => panic!("no line containing {needle:?} within {timeout:?}; got {seen:?}"),
        }
    }
}

/// Waits for the child to exit; kills it and panics after `timeout`.
pub fn wait_exit(ch: &mut Child, timeout: Duration) -> ExitStatus {
    let end = Instant::now() + timeout;
    loop {
        if let Some(s) = ch.try_wait().unwrap() {
            return s;
        }
        if Instant::now() > end {
            let _ = ch.kill();
            let _ = ch.wait();
            panic!("child {} did not exit within {timeout:?}", ch.id());
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Lines still buffered from the child (after it exited).
pub fn rest(rx: &mpsc::Receiver<String>) -> Vec<String> {
    let mut v = Vec::new();
    while let Ok(l) = rx.recv_timeout(Duration::from_millis(500)) {
        v.push(l);
    }
    v
}
