//! The plots of `compare`: compute time by percentile (`compute_percentiles`) and the paper's
//! Fig. 2/3 (`fig2_ramp`, `fig3_step`), each as SVG and PNG.

use std::path::Path;

use anyhow::{Result, bail};
use common::LawKind;
use plotters::coord::Shift;
use plotters::prelude::*;
use runfiles::report::human_ns;

use crate::compare::Comparison;
use crate::compare::figures::Trace;
use crate::plot::palette::law_color as color;
use crate::plot::{Curve, curve, keyed, legend, log_ticks, pe, us_label};

/// compute_percentiles.svg/.png: every law's compute time by percentile, with the
/// machine's floor (the probe) for scale.
pub fn percentiles(cmp: &Comparison, out: &Path) -> Result<()> {
    let curves: Vec<(LawKind, Curve)> = cmp
        .rows
        .iter()
        .filter(|r| !r.compute_hist.is_empty())
        .map(|r| (r.run.law(), curve(&r.compute_hist)))
        .collect();
    let probe = cmp.probe_all.as_ref().map(|(_, h)| curve(h));
    let all_pts = curves
        .iter()
        .flat_map(|c| c.1.0.iter())
        .chain(probe.iter().flat_map(|p| p.0.iter()));
    let (mut ylo, mut yhi, mut xhi) = (f64::INFINITY, f64::NEG_INFINITY, 2.0f64);
    for &(x, y) in all_pts {
        ylo = ylo.min(y);
        yhi = yhi.max(y);
        xhi = xhi.max(x);
    }
    if !ylo.is_finite() {
        bail!("no compute values to plot");
    }
    let (ylo, yhi) = ((ylo - 0.05).floor(), (yhi + 0.05).ceil());
    let xhi = xhi.ceil().max(2.0);
    let f = cmp.first();
    let title = format!(
        "compute time per step by percentile: two-process runs, {} model, {}, period {}, {} cycles",
        f.model(),
        f.scenario(),
        human_ns(f.period_ns() as f64),
        f.report().cycles
    );
    let p = PercentilePlot {
        title,
        curves,
        probe,
        xhi,
        ylo,
        yhi,
    };
    crate::plot::both!(
        &out.join("compute_percentiles"),
        (1000, 600),
        draw_percentiles,
        &p
    )
}

/// What compute_percentiles shows.
#[derive(Debug)]
pub struct PercentilePlot {
    /// Caption.
    title: String,
    /// Per law: its curve and its maximum (see [`curve`]).
    curves: Vec<(LawKind, Curve)>,
    /// The probe's curve and maximum.
    probe: Option<Curve>,
    /// Right end of the x axis, log10(1/(1 − q)).
    xhi: f64,
    /// Bottom of the y axis, log10(µs).
    ylo: f64,
    /// Top of the y axis, log10(µs).
    yhi: f64,
}

/// Draws [`PercentilePlot`] on any backend.
fn draw_percentiles<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    p: &PercentilePlot,
) -> Result<()> {
    pe(root.fill(&WHITE))?;
    let mut chart = pe(ChartBuilder::on(root)
        .caption(&p.title, ("sans-serif", 18))
        .margin(15)
        .margin_right(35)
        .x_label_area_size(45)
        .y_label_area_size(65)
        .build_cartesian_2d(
            keyed(0f64..p.xhi, (0..=p.xhi as i32).map(f64::from).collect()),
            keyed(p.ylo..p.yhi, log_ticks(p.ylo, p.yhi)),
        ))?;
    pe(chart
        .configure_mesh()
        .light_line_style(RGBColor(235, 235, 235))
        .x_desc(
            "percentile (axis: log 1/(1 − percentile)); dot = maximum, drawn at 1/(1 − p) = number of values",
        )
        .y_desc("µs (log scale)")
        .x_label_formatter(&|x: &f64| {
            let p = 100.0 * (1.0 - 10f64.powf(-*x));
            match x.round() as i32 {
                0 => "0%".into(),
                n => format!("{p:.prec$}%", prec = (n - 2).max(0) as usize),
            }
        })
        .y_label_formatter(&us_label)
        .label_style(("sans-serif", 14))
        .draw())?;
    for (law, (pts, max)) in &p.curves {
        let c = color(*law);
        pe(chart.draw_series(LineSeries::new(pts.clone(), c.stroke_width(2))))?
            .label(law.name())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        pe(chart.draw_series(std::iter::once(Circle::new(*max, 4, c.filled()))))?;
    }
    if let Some((pts, max)) = &p.probe {
        let g = RGBColor(120, 120, 120);
        pe(chart.draw_series(DashedLineSeries::new(pts.clone(), 6, 4, g.stroke_width(2))))?
            .label("machine floor: probe wake lateness (all runs)")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], g.stroke_width(2)));
        pe(chart.draw_series(std::iter::once(Circle::new(*max, 4, g.filled()))))?;
    }
    legend(&mut chart, SeriesLabelPosition::UpperLeft, 14)?;
    Ok(())
}

/// A figure like the paper's Fig. 2/3: reference and output (top), torque (bottom) of
/// `ppid` and `gpc`.
pub fn figure(traces: &[Trace], scenario: &str, fig: &str, stem: &Path) -> Result<()> {
    let sources: Vec<String> = traces
        .iter()
        .map(|t| format!("{}: {}", t.law, t.source))
        .collect();
    let all_two_process = traces.iter().all(|t| t.run.is_some());
    let first = &traces[0];
    let (model, period) = first
        .run
        .as_ref()
        .map_or(("?".to_string(), 0.0), |r| (r.model.clone(), r.period_ns));
    let mut kinds: Vec<&str> = traces.iter().map(|t| t.kind).collect();
    kinds.dedup();
    let shown = traces
        .iter()
        .flat_map(|t| t.t.last().copied())
        .fold(0.0, f64::max);
    let run_s = traces.iter().map(|t| t.run_s).fold(0.0, f64::max);
    let title = format!(
        "{fig} ({scenario}), ppid vs gpc: {}{}{}",
        if all_two_process {
            format!("two-process, {}", kinds.join(" / "))
        } else {
            kinds.join(" / ")
        },
        if period > 0.0 {
            format!(", {model}, Ts = {}", human_ns(period))
        } else {
            String::new()
        },
        if run_s > shown + 1.5 * period / 1e9 + 1e-9 {
            format!(", first {shown:.0} s of {run_s:.0} s")
        } else {
            String::new()
        }
    );
    let tmax = traces
        .iter()
        .flat_map(|t| t.t.last().copied())
        .fold(0.0, f64::max)
        .max(1e-3);
    let range = |f: &dyn Fn(&Trace) -> Vec<f64>| {
        let (lo, hi) = traces
            .iter()
            .flat_map(f)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
        let pad = ((hi - lo) * 0.08).max(1e-3);
        (lo - pad, hi + pad)
    };
    let (ylo, yhi) = range(&|t| t.r.iter().chain(t.y.iter()).copied().collect());
    let (ulo, uhi) = range(&|t| t.u.clone());
    let f = FigurePlot {
        title,
        traces: traces.to_vec(),
        sources,
        tmax,
        ylo,
        yhi,
        ulo,
        uhi,
    };
    crate::plot::both!(stem, (900, 720), draw_figure, &f)
}

/// What a Fig. 2/3 plot shows.
#[derive(Debug)]
pub struct FigurePlot {
    /// Caption.
    title: String,
    /// ppid and gpc.
    traces: Vec<Trace>,
    /// One line per trace: where it came from.
    sources: Vec<String>,
    /// Right end of the time axis, s.
    tmax: f64,
    /// y axis of the top panel.
    ylo: f64,
    /// y axis of the top panel.
    yhi: f64,
    /// y axis of the torque panel.
    ulo: f64,
    /// y axis of the torque panel.
    uhi: f64,
}

/// Draws a [`FigurePlot`] on any backend.
fn draw_figure<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, f: &FigurePlot) -> Result<()> {
    pe(root.fill(&WHITE))?;
    let (top, rest) = root.split_vertically(380);
    let (bottom, foot) = rest.split_vertically(300);
    let mut c1 = pe(ChartBuilder::on(&top)
        .caption(&f.title, ("sans-serif", 17))
        .margin(12)
        .x_label_area_size(30)
        .y_label_area_size(60)
        .build_cartesian_2d(0f64..f.tmax, f.ylo..f.yhi))?;
    pe(c1
        .configure_mesh()
        .light_line_style(RGBColor(235, 235, 235))
        .y_desc("θ, r (rad)")
        .label_style(("sans-serif", 13))
        .draw())?;
    let r = &f.traces[0];
    pe(c1.draw_series(DashedLineSeries::new(
        r.t.iter().copied().zip(r.r.iter().copied()),
        6,
        4,
        BLACK.stroke_width(2),
    )))?
    .label("reference r")
    .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    for t in &f.traces {
        let c = color(t.law);
        pe(c1.draw_series(LineSeries::new(
            t.t.iter().copied().zip(t.y.iter().copied()),
            c.stroke_width(2),
        )))?
        .label(format!("y, {}", t.law))
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    legend(&mut c1, SeriesLabelPosition::LowerRight, 13)?;
    let mut c2 = pe(ChartBuilder::on(&bottom)
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0f64..f.tmax, f.ulo..f.uhi))?;
    pe(c2
        .configure_mesh()
        .light_line_style(RGBColor(235, 235, 235))
        .x_desc("t (s)")
        .y_desc("torque u")
        .label_style(("sans-serif", 13))
        .draw())?;
    for t in &f.traces {
        let c = color(t.law);
        pe(c2.draw_series(LineSeries::new(
            t.t.iter().copied().zip(t.u.iter().copied()),
            c.stroke_width(2),
        )))?
        .label(format!("u, {}", t.law))
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    legend(&mut c2, SeriesLabelPosition::UpperRight, 13)?;
    for (i, s) in f.sources.iter().enumerate() {
        pe(foot.draw(&Text::new(
            s.clone(),
            (15, 2 + 16 * i as i32),
            ("sans-serif", 12),
        )))?;
    }
    Ok(())
}
