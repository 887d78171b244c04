//! The scaling report's data: one benchmark ([`Point`]), the benchmarked variants of the laws
//! ([`Variant`], [`variants`]), the least-squares fit and the words and formats the tables and
//! the plot share.

use common::LawKind;
use plotters::style::RGBColor;
use runfiles::report::human_ns;

use crate::plot::palette;

/// One benchmark: its meta data from the bench and criterion's estimate.
#[derive(Debug, Clone)]
pub struct Point {
    /// Model name.
    pub model: String,
    /// Law variant (`cgpc-active`, `cgpc-inactive` or a law's name).
    pub law: String,
    /// Np.
    pub np: usize,
    /// Nc.
    pub nc: usize,
    /// QP constraints m (4·Nc for cgpc, else 0).
    pub m: usize,
    /// Mean Hildreth sweeps per step over the stepped run.
    pub sweeps: f64,
    /// Steps of the run (of 200) that hit the iteration limit.
    pub hits: u64,
    /// Criterion's median time per step, ns.
    pub median_ns: f64,
}

/// Least-squares line through (x, y): (slope, intercept, R²).
pub fn fit(pts: &[(f64, f64)]) -> Option<(f64, f64, f64)> {
    let n = pts.len() as f64;
    if pts.len() < 2 {
        return None;
    }
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let syy: f64 = pts.iter().map(|p| (p.1 - my).powi(2)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let b = sxy / sxx;
    let r2 = if syy > 0.0 {
        (sxy * sxy) / (sxx * syy)
    } else {
        1.0
    };
    Some((b, my - b * mx, r2))
}

/// One benchmarked variant of a law.
#[derive(Debug, Clone, PartialEq)]
pub struct Variant {
    /// Its name in the bench's groups: the law's name, or `<law>-inactive` / `<law>-active`.
    pub name: String,
    /// The law.
    pub law: LawKind,
    /// For a constrained law: whether the limits bind (`-active`) or never do (`-inactive`).
    pub active: Option<bool>,
    /// Its colour in the plot: the law's, except for a constrained law's `-inactive` variant,
    /// which takes the next colour after those of the laws.
    pub color: RGBColor,
}

/// The name of the variant of a constrained `law` whose limits bind (`active`) or never do.
pub fn constrained_name(law: LawKind, active: bool) -> String {
    format!("{law}-{}", if active { "active" } else { "inactive" })
}

/// The variants in report order: [`LawKind::ALL`], a constrained law as its `-inactive` then
/// its `-active` variant.
pub fn variants() -> Vec<Variant> {
    let mut v = Vec::new();
    let mut extra = LawKind::ALL.len();
    for law in LawKind::ALL {
        if law.constrained() {
            v.push(Variant {
                name: constrained_name(law, false),
                law,
                active: Some(false),
                color: palette::color_at(extra),
            });
            extra += 1;
            v.push(Variant {
                name: constrained_name(law, true),
                law,
                active: Some(true),
                color: palette::law_color(law),
            });
        } else {
            v.push(Variant {
                name: law.name().to_string(),
                law,
                active: None,
                color: palette::law_color(law),
            });
        }
    }
    v
}

/// The point of `model`, `law`, (np, nc).
pub(crate) fn get<'a>(
    pts: &'a [Point],
    model: &str,
    law: &str,
    np: usize,
    nc: usize,
) -> Option<&'a Point> {
    pts.iter()
        .find(|p| p.model == model && p.law == law && p.np == np && p.nc == nc)
}

/// Formats ns compactly.
pub(crate) fn ns(v: f64) -> String {
    if v.is_nan() {
        "–".into()
    } else {
        human_ns(v)
    }
}

/// Words for a log-log slope.
pub(crate) fn growth(b: f64) -> &'static str {
    if b.abs() < 0.1 {
        "constant"
    } else if b < 0.7 {
        "sub-linear"
    } else if b <= 1.3 {
        "about linear"
    } else {
        "super-linear"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fit_recovers_the_exponent_of_a_power_law() {
        let pts: Vec<(f64, f64)> = [10.0f64, 100.0, 1000.0, 10_000.0]
            .iter()
            .map(|&x| (x.log10(), (3.0 * x.powf(0.8)).log10()))
            .collect();
        let (b, a, r2) = fit(&pts).unwrap();
        assert!((b - 0.8).abs() < 1e-12 && (a - 3f64.log10()).abs() < 1e-12);
        assert!((r2 - 1.0).abs() < 1e-12);
        assert!(fit(&pts[..1]).is_none());
    }

    #[test]
    fn every_law_has_its_variants_and_a_constrained_law_two() {
        let v = variants();
        for law in LawKind::ALL {
            let n = v.iter().filter(|x| x.law == law).count();
            assert_eq!(n, if law.constrained() { 2 } else { 1 }, "{law}");
        }
        let names: Vec<&str> = v.iter().map(|x| x.name.as_str()).collect();
        let mut dedup = names.clone();
        dedup.sort_unstable();
        dedup.dedup();
        assert_eq!(dedup.len(), names.len(), "{names:?}");
        for (i, a) in v.iter().enumerate() {
            for b in &v[i + 1..] {
                assert_ne!(a.color, b.color, "{} and {}", a.name, b.name);
            }
        }
    }
}
