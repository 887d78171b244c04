//! The loop threads' seccomp allow-list is enforced (`runtime::seccomp`): a system call outside
//! it, made by the loop itself, ends the process by SIGSYS with one line on stderr naming the
//! call, and `--no-seccomp` turns the filter off (the report says which).
//!
//! The forbidden call comes from the hidden test hook of `runtime::seccomp`: the environment
//! variable `PENDULUM_RT_SECCOMP_SELFTEST=getpid@5` makes the loop thread call `getpid` at
//! cycle 5 (not a flag; any other value refuses the run; a process that has it says so before
//! its loop).

use std::os::unix::process::ExitStatusExt;
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};

use integration_tests::*;

const ENV: &str = runtime::seccomp::SELFTEST_ENV;

/// The pair's tests run one at a time (both pin CPUs 0 and 1 at SCHED_FIFO).
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn spawn(plant: bool, domain: &str, out: &Path, args: &[&str], hook: Option<&str>) -> Child {
    let (pb, cb) = binaries();
    let mut c = Command::new(if plant { pb } else { cb });
    if !plant {
        c.arg("run");
    }
    c.args(["--domain", domain, "--out", out.to_str().unwrap()])
        .args(["--cpu", if plant { "0" } else { "1" }, "--priority", "80"])
        .args(["--period-ms", "20"])
        .args(args)
        .env_remove(ENV)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    if let Some(v) = hook {
        c.env(ENV, v);
    }
    c.spawn().expect("spawn")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Runs a pair whose `victim` ("plant" or "controller") has the hook set to `hook`; returns
/// both outputs (victim first), the victim's output directory and the domain.
fn run_pair(
    victim: &str,
    hook: &str,
    extra: &[&str],
) -> (Output, Output, std::path::PathBuf, String) {
    let (domain, out) = scratch(&format!("seccomp-{victim}"));
    let (co, po) = (out.join("c"), out.join("p"));
    let plant_is_victim = victim == "plant";
    let c = spawn(
        false,
        &domain,
        &co,
        &[&["--cycles", "0", "--rejoin-timeout-s", "0.5"], extra].concat(),
        (!plant_is_victim).then_some(hook),
    );
    let p = spawn(
        true,
        &domain,
        &po,
        &[&["--cycles", "30", "--controller-loss-ms", "100"], extra].concat(),
        plant_is_victim.then_some(hook),
    );
    let p = p.wait_with_output().expect("plant output");
    let c = c.wait_with_output().expect("controller output");
    let dir = if plant_is_victim { po } else { co };
    if plant_is_victim {
        (p, c, dir, domain)
    } else {
        (c, p, dir, domain)
    }
}

fn killed_by_sigsys_with_one_line(victim: &str) {
    let _one = ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let (v, other, dir, domain) = run_pair(victim, "getpid@5", &[]);
    let log = format!(
        "--- {victim} ---\n{}\n--- the other ---\n{}",
        stderr(&v),
        stderr(&other)
    );
    assert_eq!(
        v.status.signal(),
        Some(libc::SIGSYS),
        "{victim}: ended by SIGSYS ({:?})\n{log}",
        v.status
    );
    let expected = format!(
        "{victim}-proc: the loop thread made system call {} (getpid), outside the allow-list (runtime::seccomp); killed by SIGSYS",
        libc::SYS_getpid
    );
    let text = stderr(&v);
    let lines: Vec<&str> = text.lines().filter(|l| l.contains("SIGSYS")).collect();
    assert_eq!(lines, [expected.as_str()], "{victim}: the one line\n{log}");
    assert!(
        text.contains(&format!(
            "{ENV}: the loop will make a forbidden getpid at cycle 5"
        )),
        "{victim}: the armed hook is announced\n{log}"
    );
    // its results files were reserved before the loop (runtime::results): they stay empty
    let json = dir.join(format!("{victim}.json"));
    assert!(
        std::fs::metadata(&json).map_or(0, |m| m.len()) == 0,
        "{victim}: killed in its loop, it wrote no results"
    );
    // the other process saw its peer die and ended by itself, with its results
    assert!(
        other.status.code().is_some(),
        "the other process ended normally: {:?}\n{log}",
        other.status
    );
    let _ = runtime::transport::clean_domain(&domain);
    let _ = std::fs::remove_dir_all(dir.parent().unwrap());
}

#[test]
fn a_forbidden_call_in_the_plant_loop_ends_it_by_sigsys_with_one_line() {
    killed_by_sigsys_with_one_line("plant");
}

#[test]
fn a_forbidden_call_in_the_controller_loop_ends_it_by_sigsys_with_one_line() {
    killed_by_sigsys_with_one_line("controller");
}

#[test]
fn no_seccomp_lets_the_same_call_through_and_the_report_says_off() {
    let _one = ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let (v, other, dir, domain) = run_pair("plant", "getpid@5", &["--no-seccomp"]);
    let log = format!("{}\n{}", stderr(&v), stderr(&other));
    assert_eq!(v.status.code(), Some(0), "{log}");
    let p = read_json(&dir.join("plant.json"));
    assert_eq!(p["rt"]["seccomp"], false, "{log}");
    let c = read_json(&dir.parent().unwrap().join("c/controller.json"));
    assert_eq!(c["rt"]["seccomp"], false, "{log}");
    let _ = runtime::transport::clean_domain(&domain);
    let _ = std::fs::remove_dir_all(dir.parent().unwrap());
}

#[test]
fn a_malformed_hook_value_refuses_the_run() {
    let _one = ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let (v, other, dir, domain) = run_pair("plant", "getpid", &[]);
    let log = format!("{}\n{}", stderr(&v), stderr(&other));
    assert_eq!(v.status.code(), Some(1), "{log}");
    assert!(
        stderr(&v).contains(&format!(
            "{ENV}=\"getpid\": the only value is getpid@K (K >= 1)"
        )),
        "{log}"
    );
    let _ = runtime::transport::clean_domain(&domain);
    let _ = std::fs::remove_dir_all(dir.parent().unwrap());
}
