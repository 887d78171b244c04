//! `pendulum compare`: every law (or `--laws`) through the two-process loop, then
//! `pendulum-analyze compare`.

use std::ffi::OsString;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use anyhow::{Context, Result, anyhow};
use clap::Args;

use super::*;
use crate::launch::Status;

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
