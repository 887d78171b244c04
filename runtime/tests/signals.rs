//! SIGTERM handling with the process's handler (`install_termination_handler`, installed by
//! the ports; no libtest harness: the child processes run the code under test on their main
//! thread, see Cargo.toml).
//!
//! Checks: a SIGTERM interrupts `clock_nanosleep` (EINTR → `SleepOutcome::Interrupted`) and a
//! blocking event wait (`Ok(false)`); `termination_requested()` latches; a SIGTERM that
//! arrives before the loop is not lost; with the loop on a non-main thread,
//! `block_termination_signals()` in the main thread steers the signal to the loop thread; the
//! process then exits normally and leaves no file of its domain behind; a second SIGINT ends a
//! process that is stuck in its shutdown with status 130.

mod support;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use runtime::clock::{now_ns, sleep_until_ns};
use runtime::transport::{ControllerPorts, leftover_files};
use support::{child, lines, rest, role, unique_domain, wait_exit, wait_line};

fn child_main(role: &str, domain: &str) {
    match role {
        "sleep" => {
            let ports = ControllerPorts::new(domain).unwrap();
            println!("READY");
            sleep_loop(&ports);
        }
        "wait" => {
            let ports = ControllerPorts::new(domain).unwrap();
            println!("READY");
            loop {
                let t0 = Instant::now();
                let woke = ports.wait_state_event(Duration::from_secs(30)).unwrap();
                println!("WAIT {woke} after {:?}", t0.elapsed());
                if ports.termination_requested() {
                    println!("TERM");
                    break;
                }
            }
        }
        "early" => {
            let ports = ControllerPorts::new(domain).unwrap();
            println!("READY");
            // The signal arrives during this (EINTR-retrying) sleep, before the loop.
            std::thread::sleep(Duration::from_millis(500));
            assert!(
                ports.termination_requested(),
                "SIGTERM before the loop was lost"
            );
            assert!(ports.termination_requested(), "not latched");
            println!("TERM");
        }
        "thread" => {
            // Loop on a spawned thread; the main thread blocks the signals first.
            runtime::rt::block_termination_signals().unwrap();
            let domain = domain.to_string();
            let h = std::thread::spawn(move || {
                // The spawned thread inherits the blocked mask; unblock it here.
                // SAFETY: plain sigset manipulation and pthread_sigmask on this thread.
                unsafe {
                    let mut set: libc::sigset_t = std::mem::zeroed();
                    libc::sigemptyset(&mut set);
                    libc::sigaddset(&mut set, libc::SIGTERM);
                    libc::sigaddset(&mut set, libc::SIGINT);
                    libc::pthread_sigmask(libc::SIG_UNBLOCK, &set, std::ptr::null_mut());
                }
                let ports = ControllerPorts::new(&domain).unwrap();
                println!("READY");
                sleep_loop(&ports);
            });
            h.join().unwrap();
        }
        "stuck" => {
            // a shutdown that never finishes: only a second SIGINT can end it
            let ports = ControllerPorts::new(domain).unwrap();
            println!("READY");
            while !ports.termination_requested() {
                std::thread::sleep(Duration::from_millis(5));
            }
            println!("FIRST");
            loop {
                std::thread::sleep(Duration::from_millis(5));
            }
        }
        other => panic!("unknown role {other}"),
    }
}

fn sleep_loop(ports: &ControllerPorts) {
    loop {
        let r = sleep_until_ns(now_ns() + 30_000_000_000);
        println!("SLEEP {r:?}");
        if ports.termination_requested() {
            println!("TERM");
            break;
        }
    }
}

fn case(role: &str, expect: &str, delay: Duration) {
    let domain = unique_domain("term");
    let mut ch = child("", role, &domain).spawn().unwrap();
    let out = lines(ch.stdout.take().unwrap());
    wait_line(&out, "READY", Duration::from_secs(20));
    std::thread::sleep(delay);
    let t0 = Instant::now();
    // SAFETY: plain system call on our own child.
    assert_eq!(
        unsafe { libc::kill(ch.id() as libc::pid_t, libc::SIGTERM) },
        0
    );
    let status = wait_exit(&mut ch, Duration::from_secs(10));
    let exit_after = t0.elapsed();
    let out = rest(&out);
    assert!(status.success(), "{role}: {status:?} {out:?}");
    assert!(out.iter().any(|l| l.contains(expect)), "{role}: {out:?}");
    assert!(out.iter().any(|l| l.contains("TERM")), "{role}: {out:?}");
    assert_eq!(leftover_files(&domain), Vec::<PathBuf>::new(), "{role}");
    println!("test signals::{role} ... ok (exited {exit_after:?} after SIGTERM; {out:?})");
}

/// The first SIGINT only sets the flag; a second one ends the process with status 130.
fn second_sigint() {
    let domain = unique_domain("int2");
    let mut ch = child("", "stuck", &domain).spawn().unwrap();
    let out = lines(ch.stdout.take().unwrap());
    wait_line(&out, "READY", Duration::from_secs(20));
    let pid = ch.id() as libc::pid_t;
    // SAFETY: plain system call on our own child.
    let sigint = || assert_eq!(unsafe { libc::kill(pid, libc::SIGINT) }, 0);
    sigint();
    wait_line(&out, "FIRST", Duration::from_secs(10));
    assert!(
        ch.try_wait().unwrap().is_none(),
        "the first SIGINT ended the process"
    );
    sigint();
    let status = wait_exit(&mut ch, Duration::from_secs(10));
    assert_eq!(status.code(), Some(130), "second SIGINT: {status:?}");
    // a process ended this way leaves its node behind: the next start cleans it up
    runtime::transport::cleanup_domain(&domain).unwrap();
    assert_eq!(leftover_files(&domain), Vec::<PathBuf>::new());
    println!("test signals::second_sigint ... ok (exit status 130)");
}

fn main() {
    if let Some((role, domain)) = role() {
        child_main(&role, &domain);
        return;
    }
    case("sleep", "SLEEP Interrupted", Duration::from_millis(200));
    case("wait", "WAIT false", Duration::from_millis(200));
    case("early", "TERM", Duration::ZERO);
    case("thread", "SLEEP Interrupted", Duration::from_millis(200));
    second_sigint();
    println!("signals: 5 cases passed");
}
