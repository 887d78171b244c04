//! The plot of `scaling`: step cost against Np·Nc per variant, log-log, with the fitted lines.

use std::path::Path;

use anyhow::{Result, bail};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::model::{Point, Variant, fit};
use crate::plot::{self, legend, pe};

/// scaling.svg/.png: cost vs Np·Nc, log-log, one colour per variant ([`Variant::color`]); a
/// fitted line for every variant but the `-active` ones (their cost follows the sweeps).
pub fn plot_scaling(pts: &[Point], vars: &[Variant], stem: &Path) -> Result<()> {
    let series: Vec<Series<'_>> = vars
        .iter()
        .map(|v| {
            let mut xy: Vec<(f64, f64)> = pts
                .iter()
                .filter(|p| p.model == "hanging" && p.law == v.name && p.median_ns.is_finite())
                .map(|p| (((p.np * p.nc) as f64).log10(), (p.median_ns / 1e3).log10()))
                .collect();
            xy.sort_by(|a, b| a.0.total_cmp(&b.0));
            (v.name.as_str(), v.color, xy, v.active != Some(true))
        })
        .filter(|s| !s.2.is_empty())
        .collect();
    let (mut xlo, mut xhi, mut ylo, mut yhi) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for (_, _, xy, _) in &series {
        for &(x, y) in xy {
            xlo = xlo.min(x);
            xhi = xhi.max(x);
            ylo = ylo.min(y);
            yhi = yhi.max(y);
        }
    }
    if !xlo.is_finite() {
        bail!("nothing to plot");
    }
    let (xlo, xhi) = ((xlo - 0.05).floor(), xhi + 0.15);
    let (ylo, yhi) = ((ylo - 0.05).floor(), (yhi + 0.05).ceil());
    let p = ScalingPlot {
        series,
        xlo,
        xhi,
        ylo,
        yhi,
    };
    plot::both!(stem, (1000, 650), draw_scaling, &p)
}

/// One variant's points in scaling.svg: name, colour, (log10 Np·Nc, log10 µs) sorted by x,
/// and whether its fitted line is drawn.
type Series<'a> = (&'a str, RGBColor, Vec<(f64, f64)>, bool);

/// What scaling.svg shows.
#[derive(Debug)]
struct ScalingPlot<'a> {
    /// Per variant: name, colour, points, fitted line or not ([`Series`]).
    series: Vec<Series<'a>>,
    /// x axis, log10.
    xlo: f64,
    /// x axis, log10.
    xhi: f64,
    /// y axis, log10 µs.
    ylo: f64,
    /// y axis, log10 µs.
    yhi: f64,
}

/// Draws a [`ScalingPlot`] on any backend.
fn draw_scaling<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    p: &ScalingPlot<'_>,
) -> Result<()> {
    pe(root.fill(&WHITE))?;
    let mut chart = pe(ChartBuilder::on(root)
        .caption(
            "one control step vs horizon size (criterion, hanging model)",
            ("sans-serif", 18),
        )
        .margin(15)
        .margin_right(40)
        .x_label_area_size(45)
        .y_label_area_size(65)
        .build_cartesian_2d(
            plot::keyed(p.xlo..p.xhi, plot::log_ticks(p.xlo, p.xhi)),
            plot::keyed(p.ylo..p.yhi, plot::log_ticks(p.ylo, p.yhi)),
        ))?;
    pe(chart
        .configure_mesh()
        .light_line_style(RGBColor(235, 235, 235))
        .x_desc("Np·Nc (log scale)")
        .y_desc("µs per step (log scale)")
        .x_label_formatter(&|x: &f64| format!("{:.0}", 10f64.powf(*x)))
        .y_label_formatter(&plot::us_label)
        .label_style(("sans-serif", 14))
        .draw())?;
    for (name, c, xy, fitted) in &p.series {
        let c = *c;
        pe(chart.draw_series(xy.iter().map(|&p| Circle::new(p, 3, c.filled()))))?
            .label(*name)
            .legend(move |(x, y)| Circle::new((x + 10, y), 4, c.filled()));
        if *fitted && let Some((b, a, _)) = fit(xy) {
            let (x0, x1) = (xy[0].0, xy[xy.len() - 1].0);
            pe(chart.draw_series(LineSeries::new(
                vec![(x0, a + b * x0), (x1, a + b * x1)],
                c.stroke_width(1),
            )))?;
        }
    }
    legend(&mut chart, SeriesLabelPosition::UpperLeft, 14)?;
    Ok(())
}
