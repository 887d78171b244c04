//! `pendulum-analyze pairs DIR`: how the loop's cost grows with the number of independent
//! plant/controller pairs on the machine (`scripts/scale_pairs.sh`): `DIR/k<K>/p<i>/` holds
//! pair i of the run with K pairs.
//!
//! # Metrics, per K (all pairs of that K)
//! - *misses*: deadline misses summed over the pairs (a count);
//! - *lost*: lost samples, both directions, summed (a count);
//! - *wake p99* and *round trip p99*: the 99th percentile of the plant's wake lateness and of
//!   the round trip (CLOCK_MONOTONIC, µs) over every cycle of every pair: the pairs' `.hlog`
//!   interval logs added into one distribution (exact to 3 significant digits);
//! - *loop CPU*: each process's loop CPU time (CLOCK_THREAD_CPUTIME_ID) over its own loop
//!   wall time, summed over the 2K processes and divided by the machine's CPUs, %;
//!   (the kernel's tick-sampled `/proc/stat` is not used: at HZ 250 it misses most of these
//!   short bursts, measured 1.9 % busy for one pair whose threads' own clocks said 6.4 %);
//! - *fell*: pairs whose pendulum left the reference by more than 1 rad at some cycle (max |e|
//!   of the plant's trace; the step itself is 0.5 rad), whose timing is not a result;
//! - the first K with a deadline miss, and the first K whose misses exceed 0.1 % of its cycles
//!   (on a shared VM a single hypervisor pause can miss a deadline at any K).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use plotters::prelude::*;
use serde::Serialize;

use crate::plot::{legend, pe, register_font};
use crate::run::Run;

/// One K.
#[derive(Debug, Clone, Serialize)]
pub struct Level {
    /// Pairs run at once.
    pub k: usize,
    /// Pairs with a report.
    pub reported: usize,
    /// Deadline misses, all pairs.
    pub misses: u64,
    /// Lost samples, all pairs.
    pub lost: u64,
    /// Cycles, all pairs.
    pub cycles: u64,
    /// Wake lateness p99 over all pairs, µs.
    pub wake_p99_us: f64,
    /// Round trip p99 over all pairs, µs.
    pub round_trip_p99_us: f64,
    /// Round trip p50 over all pairs, µs.
    pub round_trip_p50_us: f64,
    /// The loop threads' CPU shares (each: loop CPU time / its own loop wall time) summed
    /// over the 2K processes and divided by the CPUs, %; an upper bound of the loops' share
    /// of the machine when their loops do not overlap exactly.
    pub loop_cpu_percent: f64,

    /// Pairs whose pendulum fell (max |e| > 1 rad).
    pub fell: usize,
}

/// The subdirectories `<prefix><n>` of `dir`, by n.
fn numbered(dir: &Path, prefix: char) -> Result<Vec<(usize, PathBuf)>> {
    let mut v: Vec<(usize, PathBuf)> = std::fs::read_dir(dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .flatten()
        .filter_map(|e| {
            let n = e.file_name().to_string_lossy().into_owned();
            n.strip_prefix(prefix)?.parse().ok().map(|i| (i, e.path()))
        })
        .collect();
    v.sort();
    Ok(v)
}

/// Reads every K of `dir`.
pub fn levels(dir: &Path) -> Result<Vec<Level>> {
    let ks = numbered(dir, 'k')?;
    if ks.is_empty() {
        bail!(
            "{}: no k<K>/ directories (written by scripts/scale_pairs.sh)",
            dir.display()
        );
    }
    let mut out = Vec::new();
    for (k, kdir) in ks {
        let mut wake = crate::hlog::empty();
        let mut rt = crate::hlog::empty();
        let (mut misses, mut lost, mut cycles, mut cpu, mut fell, mut reported) =
            (0, 0, 0, 0.0, 0, 0);
        let mut cpus = 2usize;
        for (_, d) in numbered(&kdir, 'p')? {
            if !d.join("report.json").exists() {
                continue;
            }
            let run = Run::load(&d)?;
            let r = run.report();
            reported += 1;
            misses += r.deadline_misses;
            lost += r.lost_samples;
            cycles += r.cycles;
            cpu += r.cpu_percent.plant + r.cpu_percent.controller;
            cpus = r.machine.cpus.max(1);
            let e = r.metrics.max_abs_e;
            if e.is_nan() || e > 1.0 {
                fell += 1;
            }
            wake.add(run.histogram("wake_lateness_ns")?)
                .map_err(|e| anyhow::anyhow!("{}: {e:?}", d.display()))?;
            rt.add(run.histogram("round_trip_ns")?)
                .map_err(|e| anyhow::anyhow!("{}: {e:?}", d.display()))?;
        }
        let us = |h: &hdrhistogram::Histogram<u64>, q: f64| {
            h.highest_equivalent(h.value_at_quantile(q)) as f64 / 1e3
        };
        out.push(Level {
            k,
            reported,
            misses,
            lost,
            cycles,
            wake_p99_us: us(&wake, 0.99),
            round_trip_p99_us: us(&rt, 0.99),
            round_trip_p50_us: us(&rt, 0.50),
            loop_cpu_percent: cpu / cpus as f64,
            fell,
        });
    }
    Ok(out)
}

/// Start and end markers of the section `pairs --into FILE` keeps in a Markdown file (the
/// scaling report carries it over when it regenerates SCALING.md).
pub const SECTION: (&str, &str) = ("<!-- pairs:begin -->", "<!-- pairs:end -->");

/// `text` with the marked section replaced by `section` (appended when absent).
pub fn with_section(text: &str, section: &str) -> String {
    let block = format!("{}\n{}{}\n", SECTION.0, section, SECTION.1);
    match (text.find(SECTION.0), text.find(SECTION.1)) {
        (Some(a), Some(b)) if b > a => {
            format!(
                "{}{}{}",
                &text[..a],
                block,
                text[b + SECTION.1.len()..].trim_start_matches('\n')
            )
        }
        _ => format!(
            "{}\n{block}",
            text.trim_end_matches('\n').to_string() + "\n"
        ),
    }
}

/// The marked section of `text`, markers included, if any.
pub fn section_of(text: &str) -> Option<&str> {
    let a = text.find(SECTION.0)?;
    let b = text.find(SECTION.1)?;
    (b > a).then(|| &text[a..b + SECTION.1.len()])
}

/// pairs.md.
pub fn markdown(levels: &[Level], dir: &Path) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| K pairs | reported | cycles | deadline misses | lost | fell | wake p99 | round trip p50 | round trip p99 | loop CPU |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|");
    for l in levels {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {:.1} µs | {:.2} µs | {:.1} µs | {:.2} % |",
            l.k,
            l.reported,
            l.cycles,
            l.misses,
            l.lost,
            l.fell,
            l.wake_p99_us,
            l.round_trip_p50_us,
            l.round_trip_p99_us,
            l.loop_cpu_percent,
        );
    }
    let first = levels.iter().find(|l| l.misses > 0);
    let _ = writeln!(
        s,
        "\nFirst K with a deadline miss: {}.",
        first.map_or("none of these".to_string(), |l| l.k.to_string())
    );
    let many = levels
        .iter()
        .find(|l| l.cycles > 0 && l.misses as f64 > 0.001 * l.cycles as f64);
    let _ = writeln!(
        s,
        "First K whose misses exceed 0.1 % of its cycles: {}.",
        many.map_or("none of these".to_string(), |l| l.k.to_string())
    );
    let _ = writeln!(
        s,
        "\nFrom the runs in `{}` (`pendulum-analyze pairs`).",
        dir.display()
    );
    s
}

/// pairs.svg and pairs.png: wake and round-trip p99 (µs, log) against K (log 2).
pub fn plot(levels: &[Level], stem: &Path) -> Result<()> {
    register_font()?;
    let kmax = levels.iter().map(|l| l.k).max().unwrap_or(1) as f64;
    let ymax = levels
        .iter()
        .map(|l| l.wake_p99_us.max(l.round_trip_p99_us))
        .fold(1.0f64, f64::max);
    let ymin = levels
        .iter()
        .map(|l| l.round_trip_p99_us.min(l.wake_p99_us))
        .fold(f64::INFINITY, f64::min)
        .max(0.1);
    draw(
        SVGBackend::new(&stem.with_extension("svg"), (800, 500)).into_drawing_area(),
        levels,
        (kmax, ymin, ymax),
    )?;
    draw(
        BitMapBackend::new(&stem.with_extension("png"), (800, 500)).into_drawing_area(),
        levels,
        (kmax, ymin, ymax),
    )
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    levels: &[Level],
    (kmax, ymin, ymax): (f64, f64, f64),
) -> Result<()> {
    pe(root.fill(&WHITE))?;
    let mut chart = pe(ChartBuilder::on(&root)
        .caption(
            "p99 over all pairs against the number of pairs (10 ms period)",
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(
            (0.8f64..kmax * 1.25).log_scale(),
            (ymin / 1.5..ymax * 1.5).log_scale(),
        ))?;
    pe(chart
        .configure_mesh()
        .x_desc("K pairs at once")
        .y_desc("µs")
        .x_label_formatter(&|x| format!("{x:.0}"))
        .draw())?;
    for (name, color, f) in [
        (
            "plant wake lateness p99",
            BLUE,
            (|l: &Level| l.wake_p99_us) as fn(&Level) -> f64,
        ),
        ("round trip p99", RED, |l: &Level| l.round_trip_p99_us),
    ] {
        let pts: Vec<(f64, f64)> = levels.iter().map(|l| (l.k as f64, f(l))).collect();
        pe(chart.draw_series(LineSeries::new(pts.clone(), color.stroke_width(2))))?
            .label(name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color));
        pe(chart.draw_series(pts.into_iter().map(|p| Circle::new(p, 4, color.filled()))))?;
    }
    legend(&mut chart, SeriesLabelPosition::UpperLeft, 13)?;
    pe(root.present())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_marked_section_is_appended_once_then_replaced() {
        let a = with_section("# Title\n\nbody\n", "one\n");
        assert!(
            a.starts_with("# Title\n\nbody\n") && a.contains("one"),
            "{a}"
        );
        let b = with_section(&a, "two\n");
        assert!(!b.contains("one") && b.contains("two"), "{b}");
        assert_eq!(b.matches(SECTION.0).count(), 1);
        assert_eq!(
            section_of(&b).unwrap(),
            format!("{}\ntwo\n{}", SECTION.0, SECTION.1)
        );
        assert!(section_of("# nothing").is_none());
    }
}
