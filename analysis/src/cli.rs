//! The subcommands of `pendulum-analyze` and their flags.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use common::{LawFamily, LawKind};
use flags::cli::UsageError;

use crate::compare::Comparison;
use crate::compare::figures;
use crate::plot::compare as plot_compare;
use crate::run::Run;
use crate::{PROGRAM, cyclictest, plot, scaling};

/// Offline analysis of pendulum-rt's runs: compares the two-process runs of several laws,
/// turns the scaling bench into SCALING.md, lists the laws.
#[derive(Debug, Parser)]
#[command(name = "pendulum-analyze", version, about, long_about = None, after_help = "Examples:\n  pendulum-analyze compare --out runs/cmp runs/ppid runs/gpc\n  pendulum-analyze floor runs/x\n  pendulum-analyze laws --help")]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Compare the runs of several laws: compare.json, compare.md and plots (with --scaling:
    /// the same as `scaling`).
    Compare(CompareCmd),
    /// SCALING.md and its plot from the criterion output of the `scaling` bench.
    Scaling(ScalingCmd),
    /// Print the laws (`common::LawKind::ALL`), one name per line.
    Laws(LawsCmd),
    /// The machine's floor of one run: cyclictest before and after the loop beside the plant's
    /// wake lateness and the probe, with the ratios (floor.md, floor.json in RUN_DIR).
    Floor(FloorCmd),
    /// The table and plot of scripts/scale_pairs.sh: per K pairs, misses, lost, wake and
    /// round-trip p99, CPU share (pairs.md, pairs.json, pairs.svg/.png in DIR).
    Pairs(PairsCmd),
    /// Regenerate every figures block (`<!-- figures: GENERATOR ARGS -->` … `<!-- /figures
    /// -->`) of README.md and the Markdown files under docs/ from the committed run
    /// directories they name; with --check, write nothing and exit 1 naming each file whose
    /// blocks differ.
    Docs(DocsCmd),
}

/// Flags of `docs`.
#[derive(Debug, Args)]
pub struct DocsCmd {
    /// The repository's root (README.md and docs/ are under it; the markers' paths are
    /// relative to it).
    #[arg(long, value_name = "DIR", default_value = ".")]
    pub root: PathBuf,
    /// Write nothing: exit 1 if a block differs from what its generator writes now.
    #[arg(long)]
    pub check: bool,
}

/// README.md and every `*.md` under `root/docs`, in name order.
pub fn markdown_files(root: &Path) -> Result<Vec<PathBuf>> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) -> Result<()> {
        let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
            .with_context(|| format!("reading {}", dir.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .collect();
        entries.sort();
        for p in entries {
            if p.is_dir() {
                walk(&p, out)?;
            } else if p.extension().is_some_and(|x| x == "md") {
                out.push(p);
            }
        }
        Ok(())
    }
    let mut out = vec![root.join("README.md")];
    walk(&root.join("docs"), &mut out)?;
    Ok(out)
}

impl DocsCmd {
    /// Regenerates (or checks) every block; prints one line per file with blocks.
    pub fn run(self) -> Result<()> {
        let mut stale = Vec::new();
        for f in markdown_files(&self.root)? {
            let text =
                std::fs::read_to_string(&f).with_context(|| format!("reading {}", f.display()))?;
            let n = crate::docfigs::blocks(&text)
                .with_context(|| format!("{}", f.display()))?
                .len();
            if n == 0 {
                continue;
            }
            let new = crate::docfigs::regenerate(&text, &self.root)
                .with_context(|| format!("{}", f.display()))?;
            let rel = f
                .strip_prefix(&self.root)
                .unwrap_or(&f)
                .display()
                .to_string();
            if new == text {
                eprintln!("{PROGRAM} docs: {rel}: {n} block(s) up to date");
            } else if self.check {
                eprintln!("{PROGRAM} docs: {rel}: {n} block(s), some differ from their generator");
                stale.push(rel);
            } else {
                std::fs::write(&f, &new).with_context(|| format!("writing {}", f.display()))?;
                eprintln!("{PROGRAM} docs: {rel}: {n} block(s) regenerated");
            }
        }
        if !stale.is_empty() {
            anyhow::bail!(
                "{} differ from their generators: run `pendulum-analyze docs` and commit",
                stale.join(", ")
            );
        }
        Ok(())
    }
}

/// Flags of `pairs`.
#[derive(Debug, Args)]
pub struct PairsCmd {
    /// The output directory of scripts/scale_pairs.sh (`k<K>/p<i>/` run directories).
    #[arg(value_name = "DIR")]
    pub dir: PathBuf,
    /// Also put the table, under a heading, into this Markdown file (e.g. docs/SCALING.md),
    /// replacing the section an earlier `--into` wrote.
    #[arg(long, value_name = "FILE")]
    pub into: Option<PathBuf>,
}

impl PairsCmd {
    /// Writes DIR/pairs.md, pairs.json and the plot, and prints the table.
    pub fn run(self) -> Result<()> {
        let levels = crate::pairs::levels(&self.dir)?;
        let md = crate::pairs::markdown(&levels, &self.dir);
        std::fs::write(self.dir.join("pairs.md"), &md)
            .with_context(|| format!("writing {}/pairs.md", self.dir.display()))?;
        runfiles::report::write_json(&self.dir.join("pairs.json"), &levels)?;
        if let Err(e) = crate::pairs::plot(&levels, &self.dir.join("pairs")) {
            eprintln!("{}: warning: no plot: {e:#}", crate::PROGRAM);
        }
        if let Some(file) = &self.into {
            let old = std::fs::read_to_string(file).unwrap_or_default();
            let base = file.parent().unwrap_or(Path::new("."));
            let img = self
                .dir
                .strip_prefix(base)
                .unwrap_or(&self.dir)
                .join("pairs.svg");
            // the table as a figures block, so that `pendulum-analyze docs` checks it
            let rel = self.dir.display().to_string();
            let block = crate::docfigs::pairs_table(Path::new("."), &rel)?;
            let section = format!(
                "## How the loop's cost grows with the number of loops\n\n\
                 `scripts/scale_pairs.sh` runs K independent plant/controller pairs at once, each \
                 in its own domain, pinned round-robin to the two CPUs, SCHED_FIFO 80, 10 ms \
                 period, the CPU latency target held; p99 over every cycle of every pair.\n\n\
                 {}pairs {rel} -->\n{block}{}\n\n![p99 against K]({})\n",
                crate::docfigs::OPEN,
                crate::docfigs::CLOSE,
                img.display()
            );
            std::fs::write(file, crate::pairs::with_section(&old, &section))
                .with_context(|| format!("writing {}", file.display()))?;
        }
        print!("{md}");
        Ok(())
    }
}

/// Flags of `floor`.
#[derive(Debug, Args)]
pub struct FloorCmd {
    /// A run directory of `scripts/run.sh --cyclictest` (report.json, cyclictest-before.json,
    /// cyclictest-after.json).
    #[arg(value_name = "RUN_DIR")]
    pub dir: PathBuf,
}

impl FloorCmd {
    /// Writes RUN_DIR/floor.md and RUN_DIR/floor.json and prints the table.
    pub fn run(self) -> Result<()> {
        let f = crate::floor::floor(&self.dir)?;
        let md = f.markdown();
        std::fs::write(self.dir.join("floor.md"), &md)
            .with_context(|| format!("writing {}/floor.md", self.dir.display()))?;
        runfiles::report::write_json(&self.dir.join("floor.json"), &f.json())?;
        print!("{md}");
        Ok(())
    }
}

impl Command {
    /// Runs the subcommand.
    pub fn run(self) -> Result<()> {
        match self {
            Command::Compare(c) => c.run(),
            Command::Scaling(c) => c.run(),
            Command::Laws(c) => c.run(),
            Command::Floor(c) => c.run(),
            Command::Pairs(c) => c.run(),
            Command::Docs(c) => c.run(),
        }
    }
}

/// Flags of `compare`.
#[derive(Debug, Args)]
pub struct CompareCmd {
    /// Output directory: compare.json, compare.md and the plots (SVG and PNG) go here; with
    /// --scaling, SCALING.md goes here and the plot into --img-dir.
    #[arg(long)]
    pub out: PathBuf,
    /// Run directories to compare (each with report.json, trace.csv and the .hlog files of one
    /// law, written by scripts/run.sh); one run per law.
    #[arg(value_name = "RUN_DIR")]
    pub runs: Vec<PathBuf>,
    /// Extra run directories used for the Fig. 2/Fig. 3 plots only (ppid and gpc on the
    /// scenario the compared runs did not use). Repeatable.
    #[arg(long = "figure-run", value_name = "RUN_DIR")]
    pub figure_runs: Vec<PathBuf>,
    /// Seconds of each trace shown in fig2_ramp and fig3_step (the paper shows 10 s).
    #[arg(long, default_value_t = 10.0)]
    pub figure_seconds: f64,
    /// Output of `cyclictest -q` run at the same interval, shown beside the project's probe.
    #[arg(long, value_name = "FILE")]
    pub cyclictest: Option<PathBuf>,
    /// Scaling mode: the criterion output directory (target/criterion) of the `scaling` bench.
    #[arg(long, value_name = "CRITERION_DIR")]
    pub scaling: Option<PathBuf>,
    /// Scaling mode: the JSON the bench wrote to $SCALING_META (default
    /// CRITERION_DIR/scaling_meta.json).
    #[arg(long, value_name = "FILE")]
    pub scaling_meta: Option<PathBuf>,
    /// Scaling mode: directory of scaling.svg/scaling.png (default OUT/img).
    #[arg(long, value_name = "DIR")]
    pub img_dir: Option<PathBuf>,
    /// Scaling mode: the command line shown in SCALING.md as the one that reproduces it.
    #[arg(long, default_value = "scripts/scaling.sh")]
    pub command: String,
}

/// Flags of `scaling`.
#[derive(Debug, Args)]
pub struct ScalingCmd {
    /// The criterion output directory (target/criterion) of the `scaling` bench.
    #[arg(value_name = "CRITERION_DIR")]
    pub criterion: PathBuf,
    /// Directory of SCALING.md.
    #[arg(long)]
    pub out: PathBuf,
    /// The JSON the bench wrote to $SCALING_META (default CRITERION_DIR/scaling_meta.json).
    #[arg(long, value_name = "FILE")]
    pub meta: Option<PathBuf>,
    /// Directory of scaling.svg/scaling.png (default OUT/img).
    #[arg(long, value_name = "DIR")]
    pub img_dir: Option<PathBuf>,
    /// The command line shown in SCALING.md as the one that reproduces it.
    #[arg(long, default_value = "scripts/scaling.sh")]
    pub command: String,
}

/// Flags of `laws`.
#[derive(Debug, Args)]
pub struct LawsCmd {
    /// Only the laws of this family (`pid` or `gpc`, [`LawKind::family`]).
    #[arg(long, value_parser = parse_family)]
    pub family: Option<LawFamily>,
    /// One line per law: name, family, `constrained`/`-`, `online`/`-`, and the law's summary,
    /// separated by tabs.
    #[arg(long)]
    pub long: bool,
}

/// Parses a family name for `--family`.
fn parse_family(s: &str) -> Result<LawFamily, String> {
    LawFamily::from_name(s).ok_or_else(|| {
        let names: Vec<&str> = LawFamily::ALL.iter().map(|f| f.name()).collect();
        format!("unknown family {s:?} (one of {})", names.join(", "))
    })
}

impl LawsCmd {
    /// What `laws` prints.
    pub fn text(&self) -> String {
        let mut s = String::new();
        for law in LawKind::ALL
            .into_iter()
            .filter(|l| self.family.is_none_or(|f| l.family() == f))
        {
            if self.long {
                let _ = writeln!(
                    s,
                    "{law}\t{}\t{}\t{}\t{}",
                    law.family(),
                    if law.constrained() {
                        "constrained"
                    } else {
                        "-"
                    },
                    if law.solves_online() { "online" } else { "-" },
                    law.summary()
                );
            } else {
                let _ = writeln!(s, "{law}");
            }
        }
        s
    }

    /// Prints the laws.
    pub fn run(self) -> Result<()> {
        print!("{}", self.text());
        Ok(())
    }
}

impl ScalingCmd {
    /// Writes OUT/SCALING.md and IMG/scaling.svg/.png.
    pub fn run(self) -> Result<()> {
        let meta = self
            .meta
            .unwrap_or_else(|| self.criterion.join("scaling_meta.json"));
        let img = self.img_dir.unwrap_or_else(|| self.out.join("img"));
        scaling::run(&self.criterion, &meta, &self.out, &img, &self.command)
    }
}

/// Loads every run directory of `dirs`.
fn load_all(dirs: &[PathBuf]) -> Result<Vec<Run>> {
    dirs.iter().map(|d| Run::load(d)).collect()
}

impl CompareCmd {
    /// Runs the command.
    pub fn run(self) -> Result<()> {
        if !(self.figure_seconds.is_finite() && self.figure_seconds > 0.0) {
            return Err(UsageError(format!(
                "--figure-seconds {}: must be > 0",
                self.figure_seconds
            ))
            .into());
        }
        if let Some(dir) = self.scaling {
            return ScalingCmd {
                criterion: dir,
                out: self.out,
                meta: self.scaling_meta,
                img_dir: self.img_dir,
                command: self.command,
            }
            .run();
        }
        if self.runs.is_empty() {
            return Err(UsageError(
                "compare needs at least one RUN_DIR (or --scaling CRITERION_DIR)".into(),
            )
            .into());
        }
        runfiles::report::prepare_out_dir(&self.out)?;
        let runs = load_all(&self.runs)?;
        let figure_runs = load_all(&self.figure_runs)?;
        let cyclictest = match &self.cyclictest {
            Some(p) => Some(cyclictest::parse(
                &std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?,
            )),
            None => None,
        };
        let cmp = Comparison::new(runs, cyclictest)?;
        runfiles::report::write_json(&self.out.join("compare.json"), &cmp.json())?;
        let mut md = cmp.markdown();
        let font = plot::register_font();
        match &font {
            Ok(path) => {
                let figs = plots(&cmp, &figure_runs, self.figure_seconds, &self.out)?;
                let _ = writeln!(
                    md,
                    "\nPlots (SVG and PNG, text in {}): {}.",
                    path.display(),
                    figs.iter()
                        .map(|f| format!("[`{f}.svg`]({f}.svg)"))
                        .collect::<Vec<_>>()
                        .join(", ")
                );
            }
            Err(e) => {
                eprintln!("{PROGRAM} compare: warning: no plots: {e:#}");
                let _ = writeln!(md, "\nNo plots: {e:#}.");
            }
        }
        std::fs::write(self.out.join("compare.md"), &md)
            .with_context(|| format!("writing {}/compare.md", self.out.display()))?;
        print!("{md}");
        eprintln!(
            "{PROGRAM} compare: wrote compare.json, compare.md{} to {}",
            if font.is_ok() { " and the plots" } else { "" },
            self.out.display()
        );
        Ok(())
    }
}

/// Draws compute_percentiles, fig2_ramp and fig3_step into `out`; returns their stems.
fn plots(
    cmp: &Comparison,
    figure_runs: &[Run],
    seconds: f64,
    out: &Path,
) -> Result<Vec<&'static str>> {
    let mut figs = Vec::new();
    plot_compare::percentiles(cmp, out)?;
    figs.push("compute_percentiles");
    for (scenario, stem, fig) in [
        ("ramp", "fig2_ramp", "Fig. 2"),
        ("step", "fig3_step", "Fig. 3"),
    ] {
        let traces = figures::traces(cmp, figure_runs, scenario, seconds)?;
        plot_compare::figure(&traces, scenario, fig, &out.join(stem))?;
        figs.push(stem);
    }
    Ok(figs)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn laws_prints_every_law_once_and_filters_by_family() {
        let all = LawsCmd {
            family: None,
            long: false,
        }
        .text();
        let names: Vec<&str> = all.lines().collect();
        let want: Vec<&str> = LawKind::ALL.iter().map(|l| l.name()).collect();
        assert_eq!(names, want);
        for f in LawFamily::ALL {
            let some = LawsCmd {
                family: Some(f),
                long: true,
            }
            .text();
            for line in some.lines() {
                let law = LawKind::from_name(line.split('\t').next().unwrap()).unwrap();
                assert_eq!(law.family(), f, "{line}");
            }
        }
        assert!(parse_family("nope").is_err());
    }

    #[test]
    fn the_flags_of_compare_are_kept() {
        let cli = Cli::try_parse_from([
            "pendulum-analyze",
            "compare",
            "--out",
            "/tmp/x",
            "a",
            "b",
            "--figure-run",
            "c",
            "--figure-seconds",
            "5",
            "--cyclictest",
            "ct.txt",
            "--scaling",
            "crit",
            "--scaling-meta",
            "m.json",
            "--img-dir",
            "img",
            "--command",
            "cmd",
        ])
        .unwrap();
        let Command::Compare(c) = cli.command else {
            panic!("not compare")
        };
        assert_eq!(c.runs.len(), 2);
        assert_eq!(c.figure_runs, vec![PathBuf::from("c")]);
        assert_eq!(c.scaling_meta, Some(PathBuf::from("m.json")));
    }
}
