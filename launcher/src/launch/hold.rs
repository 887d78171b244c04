//! Holding a run (steps 5-8 of the module docs of [`super`]): the children by pidfd, the
//! signals by a pipe, one `poll`; their stderr teed to the terminal and the logs; the
//! recorder, cyclictest and the report merge around them; the domain cleaned on every way out.

use std::ffi::OsString;
use std::io::{Read, Write};
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd, RawFd};
use std::os::unix::net::UnixStream;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::Duration;

use anyhow::{Context, Result, anyhow};

use super::*;
use crate::flags::Proc;

/// A child's pidfd (`pidfd_open(2)`): readable once the child has ended.
pub(crate) fn pidfd(child: &Child) -> Result<OwnedFd> {
    // SAFETY: pidfd_open(2) with a pid we own and no flags; the result is checked.
    let fd = unsafe { libc::syscall(libc::SYS_pidfd_open, child.id() as libc::pid_t, 0) };
    if fd < 0 {
        return Err(std::io::Error::last_os_error()).context("pidfd_open");
    }
    // SAFETY: a new descriptor that nothing else owns.
    Ok(unsafe { OwnedFd::from_raw_fd(fd as RawFd) })
}

/// Waits until one of `fds` is readable or `timeout` passed (`None`: no limit); returns the
/// readable ones' indices.
pub(crate) fn wait_any(fds: &[RawFd], timeout: Option<Duration>) -> Vec<usize> {
    let mut p: Vec<libc::pollfd> = fds
        .iter()
        .map(|&fd| libc::pollfd {
            fd,
            events: libc::POLLIN,
            revents: 0,
        })
        .collect();
    let ms = timeout.map_or(-1, |t| t.as_millis().min(i32::MAX as u128) as i32);
    // SAFETY: poll(2) on an array we own, of its length.
    let n = unsafe { libc::poll(p.as_mut_ptr(), p.len() as libc::nfds_t, ms) };
    if n <= 0 {
        return Vec::new();
    }
    p.iter()
        .enumerate()
        .filter(|(_, x)| x.revents != 0)
        .map(|(i, _)| i)
        .collect()
}

/// A child, its pidfd, and its status once it ended.
struct Held {
    child: Child,
    fd: OwnedFd,
    status: Option<ExitStatus>,
}

impl Held {
    fn new(child: Child) -> Result<Self> {
        let fd = pidfd(&child)?;
        Ok(Self {
            child,
            fd,
            status: None,
        })
    }

    fn alive(&self) -> bool {
        self.status.is_none()
    }

    /// Reaps the child if it has ended.
    fn reap(&mut self) {
        if self.status.is_none() {
            if let Ok(Some(s)) = self.child.try_wait() {
                self.status = Some(s);
            }
        }
    }

    fn term(&self) {
        if self.alive() {
            // SAFETY: kill(2) on our own child, not yet reaped (so its pid is not reused).
            unsafe { libc::kill(self.child.id() as libc::pid_t, libc::SIGTERM) };
        }
    }

    /// Waits at most `t` for the end (None: no limit).
    fn wait_for(&mut self, t: Option<Duration>) {
        if self.alive() && !wait_any(&[self.fd.as_raw_fd()], t).is_empty() {
            self.reap();
        }
        if t.is_none() && self.alive() {
            self.status = self.child.wait().ok();
        }
    }

    /// The exit status as a shell shows it (128 + signal for a killed child).
    fn code(&self) -> i32 {
        match self.status {
            Some(s) => s.code().unwrap_or_else(|| 128 + s.signal().unwrap_or(0)),
            None => 0,
        }
    }
}

/// Copies a child's stderr to the terminal (a copy of the launcher's stderr made at start, so
/// that after a hang-up the launcher's own lines go to launcher.log and these do not) and to
/// `log`, until the child closes it. Errors on the terminal are ignored: the file is the copy
/// that counts.
fn tee(
    mut from: impl Read + Send + 'static,
    log: PathBuf,
    term: Option<std::fs::File>,
) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        let mut file = std::fs::File::create(&log).ok();
        let mut term = term;
        let mut buf = [0u8; 8192];
        loop {
            match from.read(&mut buf) {
                Ok(0) => break,
                Ok(n) => {
                    if let Some(f) = file.as_mut() {
                        let _ = f.write_all(&buf[..n]);
                    }
                    if let Some(t) = term.as_mut() {
                        if t.write_all(&buf[..n]).is_err() {
                            term = None;
                        }
                    }
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(_) => break,
            }
        }
    })
}

/// A duplicate of the launcher's stderr, for the children's log copies.
fn term_copy() -> Option<std::fs::File> {
    // SAFETY: dup(2) of our own stderr; the new descriptor is owned by the File.
    let fd = unsafe { libc::dup(2) };
    // SAFETY: fd is a new descriptor nothing else owns.
    (fd >= 0).then(|| unsafe { std::fs::File::from_raw_fd(fd) })
}

/// The three signals that stop a run, each on a pipe that `poll` watches.
struct StopSignals {
    /// (signal number, read end).
    pipes: Vec<(i32, UnixStream)>,
    ids: Vec<signal_hook::SigId>,
}

impl StopSignals {
    fn install() -> Result<Self> {
        let mut pipes = Vec::new();
        let mut ids = Vec::new();
        for sig in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
            let (r, w) = UnixStream::pair().context("a signal pipe")?;
            r.set_nonblocking(true)?;
            ids.push(signal_hook::low_level::pipe::register(sig, w).context("a signal handler")?);
            pipes.push((sig, r));
        }
        Ok(Self { pipes, ids })
    }

    fn fds(&self) -> Vec<RawFd> {
        self.pipes.iter().map(|(_, r)| r.as_raw_fd()).collect()
    }

    /// The signal behind pipe `i`, its bytes drained.
    fn take(&self, i: usize) -> i32 {
        let (sig, r) = &self.pipes[i];
        let mut b = [0u8; 64];
        let mut rr = r;
        while matches!(rr.read(&mut b), Ok(n) if n > 0) {}
        *sig
    }
}

impl Drop for StopSignals {
    fn drop(&mut self) {
        for id in self.ids.drain(..) {
            signal_hook::low_level::unregister(id);
        }
    }
}

/// Removes the domain's files when dropped (every way out).
struct CleanDomain(String);

impl Drop for CleanDomain {
    fn drop(&mut self) {
        let _ = runtime::transport::clean_domain(&self.0);
    }
}

/// cyclictest on the plant's CPU at the run's period and priority; `when` = before|after.
fn run_cyclictest(p: &Plan, loops: u64, when: &str) {
    let interval_us = (p.period_ms * 1000.0) as u64;
    let hist_us = interval_us.max(100_000);
    say!(
        "cyclictest {when} the loop: -m -p {} -a {} -i {interval_us} -l {loops} ...",
        p.priority,
        p.plant_cpu
    );
    let mut c = Command::new("cyclictest");
    c.args([
        "-m",
        "-p",
        &p.priority.to_string(),
        "-a",
        &p.plant_cpu.to_string(),
        "-t1",
    ])
    .args([
        "-i",
        &interval_us.to_string(),
        "-l",
        &loops.to_string(),
        "-q",
    ])
    .args(["-h", &hist_us.to_string()]);
    if p.dma_off {
        c.arg("--laptop");
    }
    c.arg(format!(
        "--json={}",
        p.out.join(format!("cyclictest-{when}.json")).display()
    ));
    let txt = p.out.join(format!("cyclictest-{when}.txt"));
    match c.stdin(Stdio::null()).output() {
        Ok(o) => {
            let mut text = String::from_utf8_lossy(&o.stdout).into_owned();
            text.push_str(&String::from_utf8_lossy(&o.stderr));
            let kept: Vec<&str> = text
                .lines()
                .filter(|l| !l.starts_with(|c: char| c.is_ascii_digit()))
                .collect();
            let _ = std::fs::write(&txt, kept.join("\n") + "\n");
            if !o.status.success() {
                say!(
                    "warning: cyclictest {when} the loop failed (see {})",
                    txt.display()
                );
            }
        }
        Err(e) => say!("warning: cyclictest {when} the loop failed: {e}"),
    }
}

/// `--side`: only one process, its stderr the launcher's, held by pidfd; a signal is passed
/// on (SIGTERM) and the launcher exits with the process's status; the domain is cleaned after.
fn run_side(p: &Plan, side: Proc, bin: &Path) -> Result<Status> {
    let _clean = CleanDomain(p.domain.clone());
    let signals = StopSignals::install()?;
    let me = std::process::id().to_string();
    let (prog, sub, args): (&str, &[&str], &[OsString]) = match side {
        Proc::Plant => ("plant-proc", &[], &p.plant),
        Proc::Controller => ("controller-proc", &["run"], &p.controller),
    };
    let child = Command::new(bin.join(prog))
        .args(sub)
        .args(args)
        .env(runtime::transport::signals::LAUNCHER_PID_ENV, &me)
        .stdin(Stdio::null())
        .spawn()
        .with_context(|| format!("starting {prog}"))?;
    let mut h = Held::new(child)?;
    while h.alive() {
        let mut fds = signals.fds();
        fds.push(h.fd.as_raw_fd());
        for i in wait_any(&fds, None) {
            if i < 3 {
                let _ = signals.take(i);
                h.term();
            } else {
                h.reap();
            }
        }
    }
    Ok(h.code().clamp(0, 255) as u8)
}

/// Runs the pair as planned; returns the launcher's exit status.
pub fn run(p: Plan, argv: &[OsString]) -> Result<Status> {
    let bin = bin_dir();
    if p.cyclictest.is_some() {
        let found = std::env::var_os("PATH").is_some_and(|path| {
            std::env::split_paths(&path).any(|d| d.join("cyclictest").is_file())
        });
        if !found {
            return Err(usage(
                "--cyclictest: cyclictest is not installed (Debian: apt-get install rt-tests)",
            ));
        }
    }
    // every flag and value checked by the process that takes it, before anything starts
    let check = |prog: &str, sub: &[&str], args: &[OsString]| -> Result<bool> {
        let s = Command::new(bin.join(prog))
            .args(sub)
            .args(args)
            .arg("--check")
            .stdin(Stdio::null())
            .status()
            .with_context(|| format!("starting {}", bin.join(prog).display()))?;
        Ok(s.success())
    };
    let want = |q: Proc| p.side.is_none_or(|s| s == q);
    if want(Proc::Controller) && !check("controller-proc", &["run"], &p.controller)? {
        return Ok(2);
    }
    if want(Proc::Plant) && !check("plant-proc", &[], &p.plant)? {
        return Ok(2);
    }
    if p.check_only {
        match p.side {
            Some(q) => say!("check: {} accepts its flags", q.program()),
            None => say!("check: both processes accept their flags"),
        }
        return Ok(0);
    }
    std::fs::create_dir_all(&p.out).with_context(|| format!("creating {}", p.out.display()))?;
    if let Some(side) = p.side {
        return run_side(&p, side, &bin);
    }
    let mut cmdline = String::new();
    for a in argv {
        cmdline.push_str(&a.to_string_lossy());
        cmdline.push('\n');
    }
    std::fs::write(p.out.join("cmdline"), cmdline).context("writing cmdline")?;
    if let Some(loops) = p.cyclictest {
        run_cyclictest(&p, loops, "before");
    }
    let _clean = CleanDomain(p.domain.clone());
    let signals = StopSignals::install()?;
    let me = std::process::id().to_string();
    let env = (runtime::transport::signals::LAUNCHER_PID_ENV, me.as_str());
    let mut interrupted: Option<i32> = None;

    let mut rec = None;
    if p.record {
        let mcap = p.out.join("run.mcap");
        let _ = std::fs::remove_file(&mcap);
        let log = std::fs::File::create(p.out.join("recorder.log")).context("recorder.log")?;
        let child = Command::new(bin.join("pendulum-observe"))
            .args(["record", "--domain", &p.domain])
            .arg("--out")
            .arg(&mcap)
            .arg("--run-dir")
            .arg(&p.out)
            .args(["--expect-cycles", &p.cycles.to_string()])
            .env(env.0, env.1)
            .stdin(Stdio::null())
            .stderr(log)
            .spawn()
            .context("starting pendulum-observe record")?;
        let mut h = Held::new(child)?;
        // the file appears once the recorder is subscribed: then the loop's set-up connects it
        for _ in 0..200 {
            if std::fs::metadata(&mcap).is_ok_and(|m| m.len() > 0) {
                break;
            }
            if !wait_any(&[h.fd.as_raw_fd()], Some(Duration::from_millis(50))).is_empty() {
                h.reap();
                break;
            }
        }
        if !std::fs::metadata(&mcap).is_ok_and(|m| m.len() > 0) {
            let log = std::fs::read_to_string(p.out.join("recorder.log")).unwrap_or_default();
            say!(
                "error: the recorder did not start (see {}/recorder.log; --no-record runs without it):\n{log}",
                p.out.display()
            );
            h.term();
            h.wait_for(Some(Duration::from_secs(5)));
            return Ok(1);
        }
        rec = Some(h);
    }
    let spawn = |prog: &str,
                 sub: &[&str],
                 args: &[OsString],
                 log: &str|
     -> Result<(Held, std::thread::JoinHandle<()>)> {
        let mut child = Command::new(bin.join(prog))
            .args(sub)
            .args(args)
            .env(env.0, env.1)
            .stdin(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .with_context(|| format!("starting {prog}"))?;
        let err = child
            .stderr
            .take()
            .ok_or_else(|| anyhow!("{prog}: no stderr"))?;
        let t = tee(err, p.out.join(log), term_copy());
        Ok((Held::new(child)?, t))
    };
    let (mut ctrl, ctrl_tee) = spawn("controller-proc", &["run"], &p.controller, "controller.log")?;
    let (mut plant, plant_tee) = match spawn("plant-proc", &[], &p.plant, "plant.log") {
        Ok(x) => x,
        Err(e) => {
            ctrl.term();
            ctrl.wait_for(None);
            return Err(e);
        }
    };

    let stop = |sig: i32, interrupted: &mut Option<i32>, plant: &Held, ctrl: &Held, out: &Path| {
        if interrupted.is_none() {
            *interrupted = Some(sig);
        }
        if sig == libc::SIGHUP {
            // a closed terminal: whatever the launcher prints from here goes to the run directory
            if let Ok(f) = std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(out.join("launcher.log"))
            {
                // SAFETY: dup2(2) of a descriptor we own onto our stdout and stderr.
                unsafe {
                    libc::dup2(f.as_raw_fd(), 1);
                    libc::dup2(f.as_raw_fd(), 2);
                }
            }
        }
        say!("stopping both processes ...");
        plant.term();
        ctrl.term();
    };
    // hold both until the plant ends; a controller that fails stops the plant
    while plant.alive() {
        let mut fds = signals.fds();
        fds.push(plant.fd.as_raw_fd());
        if ctrl.alive() {
            fds.push(ctrl.fd.as_raw_fd());
        }
        for i in wait_any(&fds, None) {
            if i < 3 {
                let sig = signals.take(i);
                stop(sig, &mut interrupted, &plant, &ctrl, &p.out);
            } else if i == 3 {
                plant.reap();
            } else {
                ctrl.reap();
                if ctrl.code() != 0 {
                    plant.term();
                }
            }
        }
    }
    // the controller stops by itself once the plant has gone; give it a moment, then ask it to
    let deadline = std::time::Instant::now() + Duration::from_secs(5);
    while ctrl.alive() {
        let left = deadline.saturating_duration_since(std::time::Instant::now());
        if left.is_zero() {
            ctrl.term();
            ctrl.wait_for(None);
            break;
        }
        let mut fds = signals.fds();
        fds.push(ctrl.fd.as_raw_fd());
        for i in wait_any(&fds, Some(left)) {
            if i < 3 {
                let sig = signals.take(i);
                stop(sig, &mut interrupted, &plant, &ctrl, &p.out);
            } else {
                ctrl.reap();
            }
        }
    }
    // both are gone: the recorder writes what is left, its metadata and summary, and exits
    if let Some(mut r) = rec {
        r.term();
        r.wait_for(None);
        let log = std::fs::read_to_string(p.out.join("recorder.log")).unwrap_or_default();
        if let Some(last) = log.lines().last() {
            say!("{last}");
        }
        if r.code() != 0 {
            say!(
                "warning: the recorder exited {} (see {}/recorder.log)",
                r.code(),
                p.out.display()
            );
        }
    }
    let _ = ctrl_tee.join();
    let _ = plant_tee.join();
    drop(signals);

    if p.out.join("plant.json").is_file() && p.out.join("controller.json").is_file() {
        // the merge, in this process (`pendulum report`): the text report on stdout
        let merged = crate::offline::report::ReportCmd { out: p.out.clone() }.run();
        if let Err(e) = merged {
            say!("error: merging the report: {e:#}");
        }
    }
    if let Some(loops) = p.cyclictest {
        if interrupted.is_none() && p.out.join("report.json").is_file() {
            run_cyclictest(&p, loops, "after");
            let ok = Command::new(bin.join("pendulum-analyze"))
                .arg("floor")
                .arg(&p.out)
                .stdin(Stdio::null())
                .status()
                .is_ok_and(|s| s.success());
            if !ok {
                say!("warning: pendulum-analyze floor failed");
            }
        }
    }
    let _ = writeln!(std::io::stdout(), "results: {}", p.out.display());
    if let Some(sig) = interrupted {
        say!("interrupted; the results above are of the cycles that ran");
        return Ok((128 + sig) as u8);
    }
    let (rc, crc) = (plant.code(), ctrl.code());
    if rc != 0 || crc != 0 {
        say!(
            "plant exited {rc}, controller exited {crc} (see {0}/plant.log, {0}/controller.log)",
            p.out.display()
        );
        return Ok((if rc != 0 { rc } else { crc }).clamp(0, 255) as u8);
    }
    Ok(0)
}
