//! `rt::apply` in child processes (so the test process keeps its scheduling): unprivileged
//! (as `nobody` when the tests run as root) it must not fail and must report what was
//! refused; privileged it must read back exactly what was asked for.

mod support;

use std::time::Duration;

use runtime::rt::{RtGranted, RtRequest, apply, machine_info, prefault_stack};
use support::{child, lines, rest, role, wait_exit};

fn request() -> RtRequest {
    RtRequest {
        cpu: Some(0),
        priority: Some(80),
        mlock: true,
        cpu_dma_latency_us: None,
    }
}

/// The child: applies the request and prints what was granted as JSON.
#[test]
fn child_entry() {
    if role().is_none() {
        return;
    }
    let g = apply(&request());
    if g.mlock {
        prefault_stack();
    }
    println!("GRANTED {}", serde_json::to_string(&g).unwrap());
}

fn run_child(as_nobody: bool) -> RtGranted {
    let mut cmd = child("child_entry", "apply", "");
    if as_nobody {
        use std::os::unix::process::CommandExt;
        cmd.uid(65534).gid(65534);
    }
    let mut ch = cmd.spawn().unwrap();
    let out = lines(ch.stdout.take().unwrap());
    let status = wait_exit(&mut ch, Duration::from_secs(20));
    let out = rest(&out);
    assert!(status.success(), "{status:?} {out:?}");
    let line = out
        .iter()
        .find_map(|l| l.split_once("GRANTED ").map(|(_, j)| j.to_string()))
        .unwrap_or_else(|| panic!("no GRANTED line in {out:?}"));
    serde_json::from_str(&line).unwrap()
}

fn is_root() -> bool {
    // SAFETY: plain system call.
    unsafe { libc::geteuid() == 0 }
}

#[test]
fn unprivileged_apply_does_not_fail() {
    // As root, drop to nobody for the child; otherwise we are unprivileged already.
    let g = run_child(is_root());
    eprintln!("unprivileged: {g:?}");
    if g.policy != "SCHED_FIFO" {
        assert!(
            g.warnings
                .iter()
                .any(|w| w.starts_with("SCHED_FIFO 80 refused (EPERM): running SCHED_OTHER")),
            "{g:?}"
        );
        assert_eq!(g.priority, 0);
    }
    // Affinity needs no privilege for one's own thread.
    assert_eq!(g.cpu, Some(vec![0]), "{g:?}");
    if !g.mlock {
        assert!(
            g.warnings.iter().any(|w| w.starts_with("mlockall")),
            "{g:?}"
        );
    }
}

#[test]
#[ignore = "needs root (SCHED_FIFO, mlockall)"]
fn privileged_apply_reads_back_what_was_asked() {
    assert!(is_root(), "this test needs root (SCHED_FIFO, mlockall)");
    let g = run_child(false);
    eprintln!("privileged: {g:?}");
    assert_eq!(g.policy, "SCHED_FIFO", "{g:?}");
    assert_eq!(g.priority, 80);
    assert_eq!(g.cpu, Some(vec![0]));
    assert!(g.mlock);
    assert!(g.warnings.is_empty(), "{g:?}");
}

#[test]
fn bad_requests_warn_instead_of_failing() {
    let g = apply(&RtRequest {
        cpu: Some(100_000),
        priority: Some(0),
        mlock: false,
        cpu_dma_latency_us: None,
    });
    assert!(
        g.warnings
            .iter()
            .any(|w| w.starts_with("affinity to CPU 100000 refused")),
        "{g:?}"
    );
    assert!(
        g.warnings
            .iter()
            .any(|w| w.starts_with("SCHED_FIFO 0 refused")),
        "{g:?}"
    );
    assert_ne!(g.policy, "SCHED_FIFO");
}

#[test]
fn machine_info_serializes() {
    let m = machine_info();
    let j = serde_json::to_string(&m).unwrap();
    let back: runtime::rt::MachineInfo = serde_json::from_str(&j).unwrap();
    assert_eq!(back, m);
    eprintln!("{j}");
}
