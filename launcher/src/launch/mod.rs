//! `pendulum run`: starts the recorder, the controller and the plant, holds them by pidfd
//! until the run ends, and merges and prints the report.
//!
//! # The steps
//! 1. Resolve every flag ([`crate::flags`]); choose the law if none was given (`ppid`, or
//!    `gpc` where the predictive PID's design is not stable at the period, said on stderr).
//! 2. Check each process's flags with its own `--check` (exit 2 with its one line on a bad
//!    value, before any shared memory is touched).
//! 3. Create the run directory and write `cmdline` (the launcher's arguments, one per line).
//! 4. `--cyclictest`: cyclictest on the plant's CPU before the loop.
//! 5. Start the recorder (`pendulum-observe record`, SCHED_OTHER) and wait until its file
//!    exists (it is subscribed then); start the controller and the plant, each with its stderr
//!    copied to the terminal and to `DIR/controller.log` / `DIR/plant.log`.
//! 6. Wait on the children's pidfds and on SIGINT/SIGTERM/SIGHUP (`poll`, no polling loop): a
//!    signal asks both processes to stop (SIGTERM); a controller that fails stops the plant;
//!    when the plant ends, the controller gets 5 s to end by itself, then SIGTERM.
//! 7. Stop the recorder, merge the report (in this process, as `pendulum report`, which also
//!    writes the resolved `config.toml`), `--cyclictest`: cyclictest after the loop and
//!    `pendulum-analyze floor`.
//! 8. Clean the domain (every way out, a SIGKILLed child included) and exit: 128 + the
//!    signal if one stopped the run, else the plant's status, else the controller's.
//!
//! Each child has `PENDULUM_RT_LAUNCHER_PID` set: if the launcher itself is SIGKILLed, the
//! kernel sends each child SIGTERM (PR_SET_PDEATHSIG) and they write their results.

use std::ffi::OsString;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use anyhow::{Context, Result};
use clap::ArgMatches;

use crate::flags::{Proc, Resolved, Routes};

/// How the launcher ends: an exit status.
pub type Status = u8;

/// Prints one line of the launcher to stderr (never panics on a closed stderr).
macro_rules! say {
    ($($t:tt)*) => {{
        let _ = writeln!(std::io::stderr(), "pendulum: {}", format!($($t)*));
    }};
}

/// The directory of the other binaries: the launcher's own (`target/release`), or
/// `PENDULUM_RT_BIN_DIR`.
pub(crate) fn bin_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("PENDULUM_RT_BIN_DIR") {
        return PathBuf::from(d);
    }
    std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(Path::to_path_buf))
        .unwrap_or_else(|| PathBuf::from("."))
}

/// Everything the launcher decided for one run.
#[derive(Debug)]
pub struct Plan {
    /// plant-proc's arguments.
    pub plant: Vec<OsString>,
    /// controller-proc's arguments (after `run`).
    pub controller: Vec<OsString>,
    /// The run directory.
    pub out: PathBuf,
    /// The domain.
    pub domain: String,
    /// Cycles (0: until stopped).
    pub cycles: u64,
    /// The period, ms.
    pub period_ms: f64,
    /// SCHED_FIFO priority (0: none).
    pub priority: u8,
    /// The plant's CPU.
    pub plant_cpu: usize,
    /// The controller's CPU.
    pub controller_cpu: usize,
    /// Record run.mcap.
    pub record: bool,
    /// cyclictest loops, if cyclictest runs.
    pub cyclictest: Option<u64>,
    /// The CPU latency target is off (cyclictest --laptop).
    pub dma_off: bool,
    /// Only check.
    pub check_only: bool,
    /// Only this process (`--side`).
    pub side: Option<Proc>,
}

fn usage(msg: impl std::fmt::Display) -> anyhow::Error {
    anyhow::Error::new(runtime::cli::UsageError(msg.to_string()))
}

/// `run`'s cycles when none is given: 10 s of periods, at least 10.
pub fn default_cycles(period_ms: f64) -> u64 {
    if period_ms <= 0.0 {
        return 100;
    }
    ((10_000.0 / period_ms + 0.5) as u64).max(10)
}

/// A random domain name: `pendulum-<pid>-<8 hex digits>` (its file names in /dev/shm cannot be
/// guessed in advance).
fn random_domain() -> String {
    let mut b = [0u8; 4];
    let _ = std::fs::File::open("/dev/urandom").and_then(|mut f| f.read_exact(&mut b));
    format!(
        "pendulum-{}-{:08x}",
        std::process::id(),
        u32::from_le_bytes(b)
    )
}

/// UTC time as `YYYYMMDDTHHMMSSZ`.
pub(crate) fn utc_stamp() -> String {
    let s = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0);
    let (days, rem) = (s.div_euclid(86_400), s.rem_euclid(86_400));
    // civil from days (Howard Hinnant's algorithm)
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}{m:02}{d:02}T{:02}{:02}{:02}Z",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

/// Runs `controller-proc run --check` with `args`; returns success and stderr.
fn ctrl_check(bin: &Path, args: &[OsString]) -> Result<(bool, String)> {
    let o = Command::new(bin.join("controller-proc"))
        .arg("run")
        .args(args)
        .arg("--check")
        .stdin(Stdio::null())
        .output()
        .with_context(|| format!("starting {}", bin.join("controller-proc").display()))?;
    Ok((
        o.status.success(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    ))
}

/// Resolves the plan of a run from `m`.
pub fn plan(routes: &Routes, m: &ArgMatches) -> Result<Plan> {
    if let Some(v) = m.get_one::<String>("cpu") {
        return Err(usage(format!(
            "--cpu {v}: the launcher pins both processes itself (the plant to CPU 0, the \
             controller to CPU 1); give --plant-cpu N and --controller-cpu N"
        )));
    }
    let r = Resolved::new(routes, m).map_err(usage)?;
    let side = match m.get_one::<String>("side").map(String::as_str) {
        Some("plant") => Some(Proc::Plant),
        Some(_) => Some(Proc::Controller),
        None => None,
    };
    let own_bool = |k: &str| m.get_flag(k) || matches!(r.own(k), Some(toml::Value::Boolean(true)));
    let own_uint = |k: &str| -> Result<Option<u64>> {
        if let Ok(Some(v)) = m.try_get_one::<u64>(k) {
            return Ok(Some(*v));
        }
        if let Ok(Some(v)) = m.try_get_one::<usize>(k) {
            return Ok(Some(*v as u64));
        }
        match r.own(k) {
            None => Ok(None),
            Some(toml::Value::Integer(i)) if *i >= 0 => Ok(Some(*i as u64)),
            Some(other) => Err(usage(format!(
                "--config: key {k}: a whole number >= 0, not {other}"
            ))),
        }
    };
    let period_ms: f64 = match r.pair_value("period-ms").map_err(usage)? {
        Some(v) => v
            .parse()
            .map_err(|_| usage(format!("--period-ms {v}: not a number")))?,
        None => 100.0,
    };
    let cycles: u64 = match r.pair_value("cycles").map_err(usage)? {
        Some(v) => v
            .parse()
            .map_err(|_| usage(format!("--cycles {v}: not a whole number")))?,
        None => default_cycles(period_ms),
    };
    let priority: u8 = match r.pair_value("priority").map_err(usage)? {
        Some(v) => v
            .parse()
            .map_err(|_| usage(format!("--priority {v}: not in 0..=99")))?,
        None => 80,
    };
    let domain = r
        .pair_value("domain")
        .map_err(usage)?
        .unwrap_or_else(random_domain);
    let ncpu = std::thread::available_parallelism().map_or(1, |n| n.get());
    let plant_cpu = match own_uint("plant-cpu")? {
        Some(c) => c as usize,
        None => r.table_cpu(Proc::Plant).map_err(usage)?.unwrap_or(0),
    };
    let controller_cpu = match own_uint("controller-cpu")? {
        Some(c) => c as usize,
        None => match r.table_cpu(Proc::Controller).map_err(usage)? {
            Some(c) => c,
            None if ncpu < 2 => {
                say!("warning: only {ncpu} CPU: both processes share CPU 0");
                0
            }
            None => 1,
        },
    };
    let pin = !own_bool("no-pin");
    if pin && plant_cpu == controller_cpu && ncpu >= 2 {
        say!("warning: the plant and the controller are both pinned to CPU {plant_cpu}");
    }
    let record = !own_bool("no-record");
    let ct_loops = own_uint("cyclictest-loops")?;
    let cyclictest = if own_bool("cyclictest") || ct_loops.is_some() {
        Some(ct_loops.unwrap_or(if cycles == 0 || cycles > 1000 {
            1000
        } else {
            cycles
        }))
    } else {
        None
    };
    let dma_off = r.value(Proc::Plant, "cpu-dma-latency-us").as_deref() == Some("off");
    let wake = r
        .value(Proc::Controller, "wake")
        .unwrap_or_else(|| "hybrid".into());
    if wake == "spin" && priority != 0 {
        say!(
            "warning: --wake spin holds CPU {controller_cpu} at SCHED_FIFO {priority}; the \
             kernel's RT throttling stalls it for tens of ms now and then (docs/MEASURED.md)"
        );
    }
    let bin = bin_dir();
    // the flags the launcher decides are passed once, by it
    let decided = ["out", "domain", "cycles", "priority", "period-ms"];
    let common = |p: Proc| -> Vec<OsString> {
        let mut w = r.words(routes, p, &decided);
        for (k, v) in [
            ("period-ms", format!("{period_ms}")),
            ("cycles", cycles.to_string()),
            ("domain", domain.clone()),
            ("priority", priority.to_string()),
        ] {
            w.push(format!("--{k}").into());
            w.push(v.into());
        }
        w
    };
    let mut controller = common(Proc::Controller);
    if pin {
        controller.extend(["--cpu".into(), controller_cpu.to_string().into()]);
    }
    let law = match r.value(Proc::Controller, "law") {
        Some(l) => l,
        None if side == Some(Proc::Plant) => "ppid".into(),
        None => {
            let mut probe = controller.clone();
            probe.extend(["--out".into(), std::env::temp_dir().into_os_string()]);
            let mut ppid = probe.clone();
            ppid.extend(["--law".into(), "ppid".into()]);
            let (ok, msg) = ctrl_check(&bin, &ppid)?;
            let mut law = "ppid".to_string();
            if !ok && msg.contains("NOT stable") {
                let mut gpc = probe.clone();
                gpc.extend(["--law".into(), "gpc".into()]);
                if ctrl_check(&bin, &gpc)?.0 {
                    say!(
                        "note: {}",
                        msg.trim().trim_start_matches("controller-proc: error: ")
                    );
                    say!(
                        "note: using --law gpc, which is stable here (pass --law ppid \
                         --allow-unstable to run ppid anyway)"
                    );
                    law = "gpc".into();
                }
            }
            controller.extend(["--law".into(), law.clone().into()]);
            law
        }
    };
    let out = match r.pair_value("out").map_err(usage)? {
        Some(o) => PathBuf::from(o),
        None => PathBuf::from(format!("runs/{}-{law}-{}", utc_stamp(), std::process::id())),
    };
    controller.extend(["--out".into(), out.clone().into_os_string()]);
    let mut plant = common(Proc::Plant);
    if pin {
        plant.extend(["--cpu".into(), plant_cpu.to_string().into()]);
    }
    plant.extend(["--out".into(), out.clone().into_os_string()]);
    if r.value(Proc::Plant, "progress-s").is_none() {
        let long = cycles == 0 || cycles as f64 * period_ms > 10_000.0;
        plant.extend(["--progress-s".into(), if long { "5" } else { "0" }.into()]);
    }
    Ok(Plan {
        plant,
        controller,
        out,
        domain,
        cycles,
        period_ms,
        priority,
        plant_cpu,
        controller_cpu,
        record,
        cyclictest,
        dma_off,
        check_only: m.get_flag("check"),
        side,
    })
}

mod hold;

pub use hold::run;
pub(crate) use hold::{pidfd, wait_any};
