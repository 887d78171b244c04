//! `pendulum compare`, `pendulum soak` and `pendulum pairs`: many runs, each one a
//! `pendulum run` of this same binary (the same launch code, its report and its clean-up), then
//! the analysis.
//!
//! A signal (Ctrl-C, SIGTERM, SIGHUP) reaches the runs in progress (a terminal sends it to the
//! whole process group; `pairs` also passes it on), which stop and write their results; the
//! tool then stops without starting another run and exits 128 + the signal.

use std::ffi::OsString;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::{Context, Result, anyhow};
use clap::Args;

use crate::launch::Status;

/// Prints one line of the tool `tool` to stderr.
fn say(tool: &str, msg: impl std::fmt::Display) {
    let _ = writeln!(std::io::stderr(), "pendulum {tool}: {msg}");
}

fn usage(msg: impl std::fmt::Display) -> anyhow::Error {
    anyhow::Error::new(runtime::cli::UsageError(msg.to_string()))
}

/// The directory of the binaries (the launcher's own).
fn bin_dir() -> PathBuf {
    crate::launch::bin_dir()
}

/// The signal that stopped the tool, if any (0: none), set by the handlers [`watch_signals`]
/// installs.
fn watch_signals() -> Result<Arc<AtomicUsize>> {
    let got = Arc::new(AtomicUsize::new(0));
    for sig in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
        signal_hook::flag::register_usize(sig, Arc::clone(&got), sig as usize)
            .context("a signal handler")?;
    }
    Ok(got)
}

/// `pendulum run ARGS`, its stdout and stderr into `log` (or the terminal's).
fn run_child(args: &[OsString], log: Option<&Path>) -> Result<std::process::Child> {
    let me = std::env::current_exe().context("the launcher's own path")?;
    let mut c = Command::new(me);
    c.arg("run").args(args).stdin(Stdio::null());
    if let Some(l) = log {
        let f = std::fs::File::create(l).with_context(|| format!("creating {}", l.display()))?;
        c.stdout(f.try_clone()?).stderr(f);
    }
    c.spawn().context("starting pendulum run")
}

/// UTC time as `YYYYMMDDTHHMMSSZ`.
fn stamp() -> String {
    crate::launch::utc_stamp()
}

/// 128 + the signal, if one arrived.
fn stopped(got: &AtomicUsize) -> Option<Status> {
    match got.load(Ordering::SeqCst) {
        0 => None,
        s => Some((128 + s) as u8),
    }
}

/// The status of a run as a shell shows it.
fn code(s: &ExitStatus) -> i32 {
    use std::os::unix::process::ExitStatusExt;
    s.code().unwrap_or_else(|| 128 + s.signal().unwrap_or(0))
}

// ---------------------------------------------------------------------------------------------

/// Run every control law (or --laws) through the two-process loop and compare cost and
/// tracking: DIR/compare.md, compare.json and the plots (pendulum-analyze compare).
#[derive(Debug, Args)]
#[command(
    after_help = "Examples:\n  pendulum compare\n  pendulum compare --laws \"ppid gpc\" --cycles 600 --period-ms 10\n  \
    pendulum compare --cycles 1000 --theta0 0.2 --out docs/results -- --no-law-rehearsal"
)]
pub struct CompareArgs {
    /// Cycles of each law's run.
    #[arg(long, default_value_t = 60, value_parser = clap::value_parser!(u64).range(1..))]
    cycles: u64,
    /// The period of every run, ms.
    #[arg(long, default_value = "100")]
    period_ms: String,
    /// The model (paper, hanging, inverted).
    #[arg(long, default_value = "inverted")]
    model: String,
    /// The scenario of the compared runs (step, ramp, square, sine).
    #[arg(long, default_value = "step")]
    scenario: String,
    /// The initial angle, rad.
    #[arg(long, default_value = "0", allow_hyphen_values = true)]
    theta0: String,
    /// The laws, separated by spaces (default: every law `pendulum-analyze laws` prints).
    #[arg(long)]
    laws: Option<String>,
    /// Cycles of the figure runs (ppid and gpc on the paper's other scenario). Default: 10 s.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    figure_cycles: Option<u64>,
    /// No figure runs.
    #[arg(long)]
    no_figure_runs: bool,
    /// No cyclictest beside each run (by default each run has cyclictest before and after
    /// its loop when rt-tests is installed: `pendulum run --cyclictest`).
    #[arg(long)]
    no_cyclictest: bool,
    /// The output directory (runs/, figure-runs/, logs/, compare.md, compare.json, the plots).
    /// Default: `runs/compare-<UTC time>`.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Flags for every `pendulum run`, after --.
    #[arg(last = true, allow_hyphen_values = true)]
    extra: Vec<OsString>,
}

/// The git revision and a checksum of the uncommitted changes (outside docs/ and runs/), to
/// tell whether every run of a comparison came from one build.
fn source_id() -> String {
    let git = |args: &[&str]| {
        Command::new("git")
            .args(args)
            .stderr(Stdio::null())
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| o.stdout)
    };
    let Some(head) = git(&["rev-parse", "--short", "HEAD"]) else {
        return "no-git".into();
    };
    let diff = git(&["diff", "HEAD", "--", ".", ":!docs", ":!runs"]).unwrap_or_default();
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    diff.hash(&mut h);
    format!(
        "{} {:016x}",
        String::from_utf8_lossy(&head).trim(),
        h.finish()
    )
}

fn cyclictest_installed() -> bool {
    std::env::var_os("PATH")
        .is_some_and(|p| std::env::split_paths(&p).any(|d| d.join("cyclictest").is_file()))
}

/// `pendulum compare`: every law through the two-process loop on the same model, scenario and
/// period, into `DIR/runs/<law>/`; then ppid and gpc on the paper's other scenario(s) (ramp and
/// step, for Fig. 2 and Fig. 3) into DIR/figure-runs/; then `pendulum-analyze compare`, which
/// writes DIR/compare.json, DIR/compare.md and the plots. Logs: DIR/logs/.
pub fn compare(a: CompareArgs) -> Result<Status> {
    const T: &str = "compare";
    let bin = bin_dir();
    let period: f64 = a
        .period_ms
        .parse()
        .ok()
        .filter(|p: &f64| p.is_finite() && *p > 0.0)
        .ok_or_else(|| usage(format!("--period-ms {}: must be a number > 0", a.period_ms)))?;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("runs/compare-{}", stamp())));
    if out.join("runs").exists() {
        return Err(usage(format!(
            "--out {}: already holds runs/ (choose a new directory)",
            out.display()
        )));
    }
    let listed = Command::new(bin.join("pendulum-analyze"))
        .arg("laws")
        .output()
        .context("pendulum-analyze laws")?;
    let all: Vec<String> = String::from_utf8_lossy(&listed.stdout)
        .split_whitespace()
        .map(str::to_string)
        .collect();
    if all.is_empty() {
        return Err(anyhow!("pendulum-analyze laws printed no law"));
    }
    let laws: Vec<String> = match &a.laws {
        Some(l) => l.split_whitespace().map(str::to_string).collect(),
        None => all.clone(),
    };
    if laws.is_empty() {
        return Err(usage("--laws: give at least one law"));
    }
    for l in &laws {
        if !all.contains(l) {
            return Err(usage(format!(
                "--laws: unknown law '{l}' (laws: {})",
                all.join(" ")
            )));
        }
    }
    let figure_cycles = a
        .figure_cycles
        .unwrap_or(((10_000.0 / period).ceil() as u64).max(1));
    let fig_scenarios: Vec<&str> = if a.no_figure_runs {
        Vec::new()
    } else {
        ["ramp", "step"]
            .into_iter()
            .filter(|s| *s != a.scenario)
            .collect()
    };
    let mut ct: Vec<OsString> = Vec::new();
    if !a.no_cyclictest {
        if cyclictest_installed() {
            ct.push("--cyclictest".into());
        } else {
            say(
                T,
                "note: cyclictest (Debian rt-tests) is not installed: no outside anchor beside the probe",
            );
        }
    }
    let common = |dir: &Path, law: &str, scenario: &str, cycles: u64| -> Vec<OsString> {
        let mut v: Vec<OsString> = [
            "--model",
            &a.model,
            "--period-ms",
            &a.period_ms,
            "--theta0",
            &a.theta0,
            "--law",
            law,
            "--scenario",
            scenario,
            "--cycles",
            &cycles.to_string(),
        ]
        .iter()
        .map(OsString::from)
        .collect();
        v.push("--out".into());
        v.push(dir.as_os_str().to_owned());
        v.extend(ct.iter().cloned());
        v.extend(a.extra.iter().cloned());
        v
    };
    // every flag checked first, by the launcher and the processes (one line, exit 2)
    let mut check = common(
        &out.join("runs").join(&laws[0]),
        &laws[0],
        &a.scenario,
        a.cycles,
    );
    check.push("--check".into());
    let s = run_child(&check, None)?.wait()?;
    if !s.success() {
        return Ok(2);
    }
    let logs = out.join("logs");
    std::fs::create_dir_all(out.join("runs"))
        .with_context(|| format!("creating {}", out.display()))?;
    std::fs::create_dir_all(&logs)?;
    let src0 = source_id();
    std::fs::write(logs.join("source.txt"), format!("{src0}\n"))?;
    let got = watch_signals()?;
    let total = laws.len() + fig_scenarios.len() * 2;
    let mut i = 0;
    let one = |label: String, dir: PathBuf, args: Vec<OsString>| -> Result<Option<Status>> {
        let src = source_id();
        if src != src0 {
            say(
                T,
                format!(
                    "warning: the source changed since the first run ({src0} -> {src}): the runs may not share one build"
                ),
            );
            let mut f = std::fs::OpenOptions::new()
                .append(true)
                .open(logs.join("source.txt"))?;
            writeln!(
                f,
                "{}: {src}",
                dir.file_name().unwrap_or_default().to_string_lossy()
            )?;
        }
        let log = logs.join(format!(
            "{}.log",
            dir.file_name().unwrap_or_default().to_string_lossy()
        ));
        say(T, format!("{label} ..."));
        let t0 = std::time::Instant::now();
        let s = run_child(&args, Some(&log))?.wait()?;
        if let Some(st) = stopped(&got) {
            say(
                T,
                format!(
                    "interrupted during {label}; its results are in {}",
                    dir.display()
                ),
            );
            return Ok(Some(st));
        }
        if !s.success() {
            say(
                T,
                format!(
                    "error: the run failed (exit {}); last lines of {}:",
                    code(&s),
                    log.display()
                ),
            );
            let text = std::fs::read_to_string(&log).unwrap_or_default();
            let lines: Vec<&str> = text.lines().collect();
            for l in &lines[lines.len().saturating_sub(15)..] {
                let _ = writeln!(std::io::stderr(), "{l}");
            }
            return Ok(Some(1));
        }
        let line = std::fs::read_to_string(dir.join("report.txt"))
            .unwrap_or_default()
            .lines()
            .find(|l| l.starts_with("cycles ") && l.contains("| lost"))
            .map(str::to_string);
        say(
            T,
            format!(
                "  done in {} s: {}",
                t0.elapsed().as_secs(),
                line.unwrap_or_else(|| format!("see {}", log.display()))
            ),
        );
        Ok(None)
    };
    for law in &laws {
        i += 1;
        let dir = out.join("runs").join(law);
        let label = format!(
            "[{i}/{total}] {law} ({}, {} cycles at {} ms)",
            a.scenario, a.cycles, a.period_ms
        );
        if let Some(s) = one(label, dir.clone(), common(&dir, law, &a.scenario, a.cycles))? {
            return Ok(s);
        }
    }
    let mut fig_args: Vec<OsString> = Vec::new();
    for s in &fig_scenarios {
        for law in ["ppid", "gpc"] {
            i += 1;
            let dir = out.join("figure-runs").join(format!("{s}-{law}"));
            let label =
                format!("[{i}/{total}] {law} ({s}, {figure_cycles} cycles, for the figure)");
            if let Some(st) = one(label, dir.clone(), common(&dir, law, s, figure_cycles))? {
                return Ok(st);
            }
            fig_args.push("--figure-run".into());
            fig_args.push(dir.into_os_string());
        }
    }
    say(T, "comparing ...");
    let log = std::fs::File::create(logs.join("compare.log"))?;
    let s = Command::new(bin.join("pendulum-analyze"))
        .arg("compare")
        .arg("--out")
        .arg(&out)
        .args(laws.iter().map(|l| out.join("runs").join(l)))
        .args(&fig_args)
        .stdout(log)
        .status()
        .context("pendulum-analyze compare")?;
    if !s.success() {
        return Err(anyhow!(
            "pendulum-analyze compare failed (exit {})",
            code(&s)
        ));
    }
    say(
        T,
        format!(
            "results in {} (compare.md, compare.json, compute_percentiles.svg, fig2_ramp.svg, fig3_step.svg)",
            out.display()
        ),
    );
    let _ = write!(
        std::io::stdout(),
        "{}",
        std::fs::read_to_string(out.join("compare.md")).unwrap_or_default()
    );
    Ok(0)
}

// ---------------------------------------------------------------------------------------------

/// Run K pairs at once for each K of --ks and tabulate the cost per K (pendulum-analyze
/// pairs).
#[derive(Debug, Args)]
#[command(
    after_help = "Examples:\n  pendulum pairs\n  pendulum pairs --ks \"1 2 4\" --cycles 500\n  \
    pendulum pairs --out docs/results/warm/pairs --into docs/SCALING.md"
)]
pub struct PairsArgs {
    /// The numbers of pairs, separated by spaces (each 1..=64).
    #[arg(long, default_value = "1 2 4 8 16 32")]
    ks: String,
    /// The period, ms.
    #[arg(long, default_value = "10")]
    period_ms: String,
    /// Cycles of every pair.
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u64).range(1..))]
    cycles: u64,
    /// The law of every pair.
    #[arg(long, default_value = "ppid")]
    law: String,
    /// The output directory (`DIR/k<K>/p<i>/` per pair; pairs.md, pairs.json and the plot).
    /// Default: `runs/pairs-<UTC time>`; it must not exist yet.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Also put the table into this Markdown file (its section is replaced on the next --into).
    #[arg(long)]
    into: Option<PathBuf>,
    /// Flags for every pair's `pendulum run`, after --.
    #[arg(last = true, allow_hyphen_values = true)]
    extra: Vec<OsString>,
}

/// `pendulum pairs`: how the cost of the loop grows with the number of loops on the machine.
/// For each K, K independent pairs at once, each a `pendulum run` in its own domain, pinned
/// round-robin to the two CPUs (pair i: plant on CPU i mod 2, controller on the other),
/// SCHED_FIFO 80, no recorder; then `pendulum-analyze pairs DIR` writes DIR/pairs.md,
/// DIR/pairs.json and DIR/pairs.svg/.png.
pub fn pairs(a: PairsArgs) -> Result<Status> {
    const T: &str = "pairs";
    let bin = bin_dir();
    let mut ks = Vec::new();
    for k in a.ks.split_whitespace() {
        match k.parse::<usize>() {
            Ok(k) if (1..=64).contains(&k) => ks.push(k),
            _ => {
                return Err(usage(format!(
                    "--ks: '{k}' is not a whole number from 1 to 64"
                )));
            }
        }
    }
    if ks.is_empty() {
        return Err(usage("--ks: give at least one K"));
    }
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("runs/pairs-{}", stamp())));
    if out.exists() {
        return Err(usage(format!(
            "--out {}: already exists (choose a new directory)",
            out.display()
        )));
    }
    let tag = format!("sp{}", std::process::id());
    let pair_args = |k: usize, i: usize, dir: &Path, check: bool| -> Vec<OsString> {
        let mut v: Vec<OsString> = [
            "--law",
            &a.law,
            "--period-ms",
            &a.period_ms,
            "--cycles",
            &a.cycles.to_string(),
            "--priority",
            "80",
            "--no-record",
            "--progress-s",
            "0",
            "--peer-timeout-s",
            "60",
            "--plant-cpu",
            &(i % 2).to_string(),
            "--controller-cpu",
            &((i + 1) % 2).to_string(),
            "--domain",
            &format!("{tag}-k{k}-p{i}"),
        ]
        .iter()
        .map(OsString::from)
        .collect();
        v.push("--out".into());
        v.push(dir.as_os_str().to_owned());
        v.extend(a.extra.iter().cloned());
        if check {
            v.push("--check".into());
        }
        v
    };
    let probe = std::env::temp_dir().join(format!("pendulum-pairs-check-{}", std::process::id()));
    let s = run_child(&pair_args(1, 0, &probe, true), None)?.wait()?;
    let _ = std::fs::remove_dir_all(&probe);
    if !s.success() {
        return Ok(2);
    }
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let got = watch_signals()?;
    for &k in &ks {
        say(
            T,
            format!(
                "K = {k} pairs, {} cycles at {} ms ...",
                a.cycles, a.period_ms
            ),
        );
        let mut kids = Vec::new();
        for i in 0..k {
            let d = out.join(format!("k{k}")).join(format!("p{i}"));
            std::fs::create_dir_all(&d)?;
            let c = run_child(&pair_args(k, i, &d, false), Some(&d.join("launcher.log")))?;
            kids.push((d, c));
        }
        // held by pidfd; a signal (poll returns EINTR) is passed on to every pair's launcher,
        // which stops both processes and merges the pair's report
        let mut held = Vec::new();
        for (d, c) in kids {
            let fd = crate::launch::pidfd(&c)?;
            held.push((d, c, fd, None::<ExitStatus>));
        }
        let mut failed = 0;
        let mut passed_on = false;
        loop {
            for (d, c, _, st) in held.iter_mut().filter(|h| h.3.is_none()) {
                if let Some(s) = c.try_wait()? {
                    if !s.success() {
                        failed += 1;
                        say(
                            T,
                            format!("warning: {}: exit {} (see its logs)", d.display(), code(&s)),
                        );
                    }
                    *st = Some(s);
                }
            }
            let live: Vec<&(
                PathBuf,
                std::process::Child,
                std::os::fd::OwnedFd,
                Option<ExitStatus>,
            )> = held.iter().filter(|h| h.3.is_none()).collect();
            if live.is_empty() {
                break;
            }
            if stopped(&got).is_some() && !passed_on {
                for (_, c, _, _) in &live {
                    // SAFETY: kill(2) on our own child, not yet reaped.
                    unsafe { libc::kill(c.id() as libc::pid_t, libc::SIGTERM) };
                }
                passed_on = true;
            }
            use std::os::fd::AsRawFd;
            let fds: Vec<i32> = live.iter().map(|h| h.2.as_raw_fd()).collect();
            crate::launch::wait_any(&fds, None);
        }
        if failed > 0 {
            say(
                T,
                format!(
                    "warning: K = {k}: {failed} pair(s) exited non-zero (see {}/k{k}/p*/*.log)",
                    out.display()
                ),
            );
        }
        if let Some(s) = stopped(&got) {
            say(T, "interrupted");
            return Ok(s);
        }
    }
    let mut c = Command::new(bin.join("pendulum-analyze"));
    c.arg("pairs").arg(&out);
    if let Some(f) = &a.into {
        c.arg("--into").arg(f);
    }
    let s = c.status().context("pendulum-analyze pairs")?;
    Ok(if s.success() { 0 } else { 1 })
}

// ---------------------------------------------------------------------------------------------

/// Run one pair for --minutes (optionally under stress-ng) and print what it lost, missed and
/// skipped, each miss checked against the wake-up probe.
#[derive(Debug, Args)]
#[command(
    after_help = "Examples:\n  pendulum soak --minutes 10\n  pendulum soak --minutes 10 --load\n  \
    pendulum soak --minutes 2 --period-ms 10 -- --law gpc"
)]
pub struct SoakArgs {
    /// Minutes to run (0 < N <= 1440).
    #[arg(long, default_value = "10")]
    minutes: String,
    /// Run stress-ng on both CPUs for the whole run (2 cpu, 1 io and 1 vm worker of 512 MB);
    /// installed with apt-get when missing (as root, or through sudo).
    #[arg(long)]
    load: bool,
    /// The period, ms.
    #[arg(long, default_value = "100")]
    period_ms: String,
    /// The run directory. Default: `runs/soak-<UTC time>[-load]`.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Run nothing: print the summary of the finished run in DIR (its report.json, trace.csv
    /// and probe .hlog), e.g. of a run started with `pendulum run` or of a committed one.
    #[arg(long, value_name = "DIR")]
    summarize: Option<PathBuf>,
    /// Flags for `pendulum run`, after --.
    #[arg(last = true, allow_hyphen_values = true)]
    extra: Vec<OsString>,
}

/// stress-ng, stopped (SIGKILL to the pid) when dropped.
struct Stress(Option<std::process::Child>);

impl Drop for Stress {
    fn drop(&mut self) {
        if let Some(c) = self.0.as_mut() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// The soak's three summary lines of the run in `out`: what it lost, rejected, missed and
/// skipped, each deadline miss checked against the wake-up probe (a miss is "explained" when
/// the probe's worst wake-up in the same second of the run, or the one before, was at least
/// 1 ms late: the machine itself stalled then), the tails beside the probe's, and whether the
/// pendulum stayed up.
pub fn soak_summary(out: &Path, load: bool) -> Result<Vec<String>> {
    let r: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("report.json")).context("report.json")?,
    )
    .context("report.json")?;
    let h = &r["histograms"];
    let us = |name: &str, q: &str| {
        h[name][q]
            .as_f64()
            .map_or("-".to_string(), |v| format!("{:.1}", v / 1e3))
    };
    let period_ns = r["period_ns"].as_u64().unwrap_or(1).max(1);
    let trace = runtime::trace::Table::read(&out.join("trace.csv"))?;
    let (ik, im) = (trace.col("k")?, trace.col("miss")?);
    let miss_s: Vec<i64> = trace
        .rows
        .iter()
        .filter(|row| row[im] == 1.0)
        .map(|row| (row[ik] as u64 * period_ns / 1_000_000_000) as i64)
        .collect();
    let mut probe_max = std::collections::BTreeMap::new();
    let hlog = out.join("probe_wake_lateness_ns.hlog");
    if hlog.exists() {
        let iv = runtime::hist::read_hlog(&hlog)?;
        let start = iv.first().map_or(0.0, |i| i.start_s);
        for i in iv {
            probe_max.insert((i.start_s - start) as i64, i.histogram.max());
        }
    }
    let stall = |s: i64| {
        probe_max
            .get(&s)
            .copied()
            .unwrap_or(0)
            .max(probe_max.get(&(s - 1)).copied().unwrap_or(0))
            >= 1_000_000
    };
    let explained = miss_s.iter().filter(|s| stall(**s)).count();
    let n = |k: &str| r[k].to_string();
    let sup = &r["supervisor"];
    let m = &r["metrics"];
    let final_e = m["final_e"].as_f64();
    Ok(vec![
        format!(
            "soak: {} cycles at {} ms{}: lost {} | rejected {} | deadline misses {} ({explained} explained by a probe stall >= 1 ms in the same second) | overruns {} | stale skipped {} | controller losses {}",
            n("cycles"),
            period_ns as f64 / 1e6,
            if load { " under stress-ng" } else { "" },
            n("lost_samples"),
            n("rejected_samples"),
            n("deadline_misses"),
            n("overruns"),
            n("stale_skipped"),
            sup["controller_losses"]
        ),
        format!(
            "soak: wake lateness p99/max {}/{} µs | probe p99/max {}/{} µs | round trip p50/p99/max {}/{}/{} µs",
            us("wake_lateness_ns", "p99"),
            us("wake_lateness_ns", "max"),
            us("probe_wake_lateness_ns", "p99"),
            us("probe_wake_lateness_ns", "max"),
            us("round_trip_ns", "p50"),
            us("round_trip_ns", "p99"),
            us("round_trip_ns", "max")
        ),
        format!(
            "soak: tracking final e {} | max|e| {} (the pendulum {})",
            m["final_e"],
            m["max_abs_e"],
            if final_e.is_some_and(|e| e.abs() < 0.02) {
                "stayed up"
            } else {
                "FELL or did not settle"
            }
        ),
    ])
}

/// `pendulum soak`: one pair for N minutes (optionally under stress-ng), then what a long run
/// lost, rejected, missed and skipped ([`soak_summary`]).
pub fn soak(a: SoakArgs) -> Result<Status> {
    const T: &str = "soak";
    if let Some(dir) = &a.summarize {
        let load = a.load;
        for l in soak_summary(dir, load)? {
            let _ = writeln!(std::io::stdout(), "{l}");
        }
        return Ok(0);
    }
    let minutes: f64 = a
        .minutes
        .parse()
        .ok()
        .filter(|m: &f64| *m > 0.0 && *m <= 1440.0)
        .ok_or_else(|| {
            usage(format!(
                "--minutes {}: must be a number of minutes in (0, 1440]",
                a.minutes
            ))
        })?;
    let period: f64 = a
        .period_ms
        .parse()
        .ok()
        .filter(|p: &f64| p.is_finite() && *p > 0.0)
        .ok_or_else(|| usage(format!("--period-ms {}: must be a number > 0", a.period_ms)))?;
    let cycles = ((minutes * 60_000.0 / period) as u64).max(1);
    let out = a.out.clone().unwrap_or_else(|| {
        PathBuf::from(format!(
            "runs/soak-{}{}",
            stamp(),
            if a.load { "-load" } else { "" }
        ))
    });
    let mut args: Vec<OsString> = vec![
        "--period-ms".into(),
        a.period_ms.clone().into(),
        "--cycles".into(),
        cycles.to_string().into(),
        "--out".into(),
        out.clone().into_os_string(),
    ];
    args.extend(a.extra.iter().cloned());
    let mut check = args.clone();
    check.push("--check".into());
    if !run_child(&check, None)?.wait()?.success() {
        return Ok(2);
    }
    let mut stress = Stress(None);
    if a.load {
        let have = std::env::var_os("PATH")
            .is_some_and(|p| std::env::split_paths(&p).any(|d| d.join("stress-ng").is_file()));
        if !have {
            say(T, "installing stress-ng (Debian package) ...");
            // SAFETY: geteuid(2) has no preconditions.
            let root = unsafe { libc::geteuid() } == 0;
            let sh = format!(
                "{s}apt-get update -qq && DEBIAN_FRONTEND=noninteractive {s}apt-get install -y -qq --no-install-recommends stress-ng >/dev/null",
                s = if root { "" } else { "sudo " }
            );
            let ok = Command::new("sh")
                .args(["-c", &sh])
                .status()
                .is_ok_and(|s| s.success());
            if !ok {
                return Err(anyhow!(
                    "--load: stress-ng could not be installed (apt-get install stress-ng)"
                ));
            }
        }
        let secs = (minutes * 60.0) as u64 + 60;
        let c = Command::new("stress-ng")
            .args([
                "--cpu",
                "2",
                "--io",
                "1",
                "--vm",
                "1",
                "--vm-bytes",
                "512M",
                "--quiet",
            ])
            .arg("--timeout")
            .arg(format!("{secs}s"))
            .stdin(Stdio::null())
            .spawn()
            .context("starting stress-ng")?;
        say(
            T,
            format!(
                "stress-ng running (pid {}): 2 cpu, 1 io, 1 vm (512 MB) workers",
                c.id()
            ),
        );
        stress.0 = Some(c);
    }
    say(
        T,
        format!(
            "{} min = {cycles} cycles at {} ms{} -> {}",
            a.minutes,
            a.period_ms,
            if a.load { " under load" } else { "" },
            out.display()
        ),
    );
    let got = watch_signals()?;
    let s = run_child(&args, None)?.wait()?;
    drop(stress);
    if out.join("report.json").is_file() {
        for l in soak_summary(&out, a.load)? {
            let _ = writeln!(std::io::stdout(), "{l}");
        }
    }
    if let Some(st) = stopped(&got) {
        return Ok(st);
    }
    Ok(code(&s).clamp(0, 255) as u8)
}
