//! Plotting helpers shared by every plot (plotters; each plot is written as SVG and PNG): the
//! font, the legend, log axes with round ticks, percentile curves.

pub mod compare;
pub mod palette;

use std::path::PathBuf;
use std::sync::OnceLock;

use anyhow::{Result, anyhow};
use hdrhistogram::Histogram;
use plotters::prelude::*;

/// Font files tried, in order, after $PENDULUM_FONT (Debian: fonts-dejavu-core).
const FONT_CANDIDATES: [&str; 4] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
];

/// Registers a TrueType font as plotters' "sans-serif" (once); returns its path.
pub fn register_font() -> Result<PathBuf> {
    static FONT: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    FONT.get_or_init(|| {
        let mut tried = Vec::new();
        let env = std::env::var_os("PENDULUM_FONT").map(PathBuf::from);
        for p in env
            .into_iter()
            .chain(FONT_CANDIDATES.iter().map(PathBuf::from))
        {
            if let Ok(bytes) = std::fs::read(&p) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return Ok(p);
                }
            }
            tried.push(p.display().to_string());
        }
        Err(format!(
            "no usable TrueType font (tried $PENDULUM_FONT and {}): install Debian's \
             fonts-dejavu-core or set PENDULUM_FONT to a .ttf file",
            tried.join(", ")
        ))
    })
    .clone()
    .map_err(|e| anyhow!(e))
}

/// Converts a plotters error.
pub fn pe<T, E: std::fmt::Debug>(r: Result<T, E>) -> Result<T> {
    r.map_err(|e| anyhow!("drawing: {e:?}"))
}

/// The legend box every plot uses: at `pos`, on a translucent white ground, framed.
pub fn legend<'a, DB: DrawingBackend + 'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    pos: SeriesLabelPosition,
    font_size: u32,
) -> Result<()> {
    pe(chart
        .configure_series_labels()
        .position(pos)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", font_size))
        .draw())
}

/// Draws with `$f(&root, $data)` into `$stem.svg` and `$stem.png` of size `$size`.
macro_rules! both {
    ($stem:expr, $size:expr, $f:path, $data:expr) => {{
        use anyhow::Context as _;
        use plotters::prelude::IntoDrawingArea as _;
        let stem: &std::path::Path = $stem;
        let svg = stem.with_extension("svg");
        let png = stem.with_extension("png");
        {
            let root = plotters::prelude::SVGBackend::new(&svg, $size).into_drawing_area();
            $f(&root, $data)?;
            crate::plot::pe(root.present())
                .with_context(|| format!("writing {}", svg.display()))?;
        }
        {
            let root = plotters::prelude::BitMapBackend::new(&png, $size).into_drawing_area();
            $f(&root, $data)?;
            crate::plot::pe(root.present())
                .with_context(|| format!("writing {}", png.display()))?;
        }
        Ok::<(), anyhow::Error>(())
    }};
}
pub(crate) use both;

/// A linear f64 axis whose ticks are exactly the given values (a log axis drawn on
/// log10-transformed data: the ticks sit at the log10 of round numbers).
#[derive(Debug, Clone)]
pub struct Keyed {
    /// Start of the axis.
    lo: f64,
    /// End of the axis.
    hi: f64,
    /// Tick positions.
    keys: Vec<f64>,
}

/// An axis from `range` with ticks at `keys`.
pub fn keyed(range: std::ops::Range<f64>, keys: Vec<f64>) -> Keyed {
    Keyed {
        lo: range.start,
        hi: range.end,
        keys,
    }
}

impl Ranged for Keyed {
    type FormatOption = plotters::coord::ranged1d::DefaultFormatting;
    type ValueType = f64;

    /// Linear map of `v` onto the pixel range.
    fn map(&self, v: &f64, limit: (i32, i32)) -> i32 {
        if self.hi == self.lo {
            return (limit.1 - limit.0) / 2;
        }
        let t = (v - self.lo) / (self.hi - self.lo);
        limit.0 + (t * f64::from(limit.1 - limit.0)).round() as i32
    }

    /// The given ticks (bold), no light lines.
    fn key_points<H: plotters::coord::ranged1d::KeyPointHint>(&self, hint: H) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            // no light mesh lines between the ticks
            return Vec::new();
        }
        self.keys.clone()
    }

    /// The axis range.
    fn range(&self) -> std::ops::Range<f64> {
        self.lo..self.hi
    }
}

/// Log10 axis ticks: 1, 2, 5 per decade from `lo` to `hi` (both log10 values).
pub fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let mut v = Vec::new();
    let mut d = lo.floor() as i32;
    while f64::from(d) <= hi.ceil() {
        for m in [1.0f64, 2.0, 5.0] {
            let t = f64::from(d) + m.log10();
            if t >= lo - 1e-9 && t <= hi + 1e-9 {
                v.push(t);
            }
        }
        d += 1;
    }
    v
}

/// A value in µs for a log10(µs) axis label.
pub fn us_label(y: &f64) -> String {
    let v = 10f64.powf(*y);
    if v >= 100.0 {
        format!("{v:.0}")
    } else {
        format!("{v:.3}")
            .trim_end_matches('0')
            .trim_end_matches('.')
            .to_string()
    }
}

/// The percentile curve of `h`: (log10(1/(1 − q)), log10(value in µs)) for q < 1, and the
/// maximum placed at 1/(1 − q) = count (the "1 in N" position of the largest of N values).
pub fn curve(h: &Histogram<u64>) -> Curve {
    let mut pts = Vec::new();
    for it in h.iter_quantiles(5) {
        let q = it.quantile_iterated_to();
        if q >= 1.0 {
            break;
        }
        let x = (1.0 / (1.0 - q)).log10();
        let y = (h.highest_equivalent(it.value_iterated_to()) as f64 / 1e3).log10();
        pts.push((x, y));
    }
    let xmax = (h.len().max(1) as f64).log10();
    let ymax = (h.max() as f64 / 1e3).log10();
    pts.push((xmax, ymax));
    (pts, (xmax, ymax))
}

/// A percentile curve (log10 x, log10 µs) and its maximum point.
pub type Curve = (Vec<(f64, f64)>, (f64, f64));

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_ticks_are_1_2_5_per_decade_inside_the_range() {
        let t = log_ticks(-1.0, 1.0);
        let v: Vec<f64> = t
            .iter()
            .map(|x| (10f64.powf(*x) * 1e6).round() / 1e6)
            .collect();
        assert_eq!(v, vec![0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0]);
    }
}
