//! `scaling` (also `compare --scaling`): SCALING.md and its plot from the criterion output of
//! the `scaling` bench (`common/benches/scaling.rs`).
//!
//! **Step cost** = criterion's median wall time (CLOCK_MONOTONIC via `Instant`) of one
//! `ControlLaw::step`, ns. The benchmarked variants come from [`common::LawKind::ALL`]: one per
//! law, and for a constrained law ([`common::LawKind::constrained`]) two, `<law>-inactive`
//! and `<law>-active` (limits that never bind / that bind).

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result, bail};
use common::LawKind;
use plotters::style::RGBColor;
use runfiles::report::human_ns;
use serde_json::Value;

use crate::scaling_plot::plot_scaling;
use crate::{palette, scaling_tables};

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

/// Reads the bench's meta file and every point's `new/estimates.json`.
fn load(dir: &Path, meta_path: &Path) -> Result<(Value, Vec<Point>)> {
    let meta: Value =
        serde_json::from_str(&std::fs::read_to_string(meta_path).with_context(|| {
            format!(
                "reading {} (run the bench with SCALING_META set: scripts/scaling.sh)",
                meta_path.display()
            )
        })?)
        .with_context(|| format!("parsing {}", meta_path.display()))?;
    let mut pts = Vec::new();
    let mut missing = Vec::new();
    for p in meta["points"].as_array().into_iter().flatten() {
        let group = p["group"].as_str().unwrap_or("");
        let id = p["id"].as_str().unwrap_or("");
        let est = dir.join(group).join(id).join("new").join("estimates.json");
        let Ok(text) = std::fs::read_to_string(&est) else {
            missing.push(format!("{group}/{id}"));
            continue;
        };
        let e: Value =
            serde_json::from_str(&text).with_context(|| format!("parsing {}", est.display()))?;
        pts.push(Point {
            model: p["model"].as_str().unwrap_or("?").into(),
            law: p["law"].as_str().unwrap_or("?").into(),
            np: p["np"].as_u64().unwrap_or(0) as usize,
            nc: p["nc"].as_u64().unwrap_or(0) as usize,
            m: p["constraints"].as_u64().unwrap_or(0) as usize,
            sweeps: p["mean_sweeps"].as_f64().unwrap_or(0.0),
            hits: p["limit_hits"].as_u64().unwrap_or(0),
            median_ns: e["median"]["point_estimate"].as_f64().unwrap_or(f64::NAN),
        });
    }
    if !missing.is_empty() {
        eprintln!(
            "{} scaling: warning: {} of {} benchmarks have no \
             estimates under {} (not run, e.g. filtered out): {}{}",
            crate::PROGRAM,
            missing.len(),
            missing.len() + pts.len(),
            dir.display(),
            missing[..missing.len().min(3)].join(", "),
            if missing.len() > 3 { ", ..." } else { "" }
        );
    }
    if pts.is_empty() {
        bail!(
            "no benchmark estimates found under {} for the points of {}",
            dir.display(),
            meta_path.display()
        );
    }
    Ok((meta, pts))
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

/// Writes OUT/SCALING.md and IMG/scaling.svg/.png.
pub fn run(dir: &Path, meta_path: &Path, out: &Path, img: &Path, command: &str) -> Result<()> {
    let (meta, pts) = load(dir, meta_path)?;
    runfiles::report::prepare_out_dir(out)?;
    runfiles::report::prepare_out_dir(img)?;
    let machine = runfiles::facts::machine_info();
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# How the cost of one control step grows with the horizons\n\n\
         Generated by `{command}` from criterion's output of `common/benches/scaling.rs` \
         (`target/criterion/scaling-<model>-<law>/np<Np>_nc<Nc>/new/estimates.json`) and \
         the bench's side file; do not edit by hand. Criterion's output is not committed, so \
         `pendulum-analyze docs` cannot check these tables against the repository: \
         `scripts/scaling.sh` re-measures them. Machine: {}, kernel {}, {} CPUs \
         (a noisy 2-vCPU VM: the numbers are medians of criterion's samples).\n\n\
         **Step cost** = criterion's median wall time (CLOCK_MONOTONIC via `Instant`) of one \
         `ControlLaw::step`, in ns, hot caches, one thread, the law stepped through the \
         measurements of its own 200-sample closed loop (nonlinear plant from rest, square \
         wave ±0.1 rad, period 10 s, Ts = 0.1 s, w0 = 2.5 rad/s, r = 0.9), then reset. \
         `cgpc-active`: |u| ≤ 1, |Δu| ≤ 0.05 (the rate limit binds at every edge of the \
         square wave); `cgpc-inactive`: limits ±1e6 (the unconstrained optimum is always \
         feasible: 0 sweeps). QP: at most {} sweeps, tol {}. **sweeps** = mean Hildreth \
         sweeps per step over the run; **m** = 4·Nc constraints.\n",
        machine.cpu_model, machine.kernel, machine.cpus, meta["qp"]["max_iter"], meta["qp"]["tol"],
    );
    let _ = writeln!(
        s,
        "**Model.** The sweep uses the *hanging* model: on the *inverted* model F's entries \
         grow like cosh(w0·Ts·Np) and `Design::new` refuses H = ΦᵀΦ + r·I as numerically \
         singular for Np ≥ 100 (skipped: {}). The arithmetic of a step depends only on the \
         sizes (and, for `cgpc`, on the number of sweeps), not on the model; the inverted \
         model is measured where it builds, as a cross-check.\n",
        meta["skipped"]
            .as_array()
            .map(|a| a
                .iter()
                .map(|k| format!(
                    "{} Np={} Nc={}",
                    k["model"].as_str().unwrap_or("?"),
                    k["np"],
                    k["nc"]
                ))
                .collect::<Vec<_>>()
                .join(", "))
            .unwrap_or_default()
    );
    // expected growth
    let _ = writeln!(
        s,
        "## What each law computes per step (the expectation)\n\n\
         | law | work per step | expected growth |\n|---|---|---|\n\
         | `ppid` | 3 multiply-adds on the error history | constant |\n\
         | `ppid-eq` | 4 multiply-adds | constant |\n\
         | `ppid-bank` | the bank collapsed to 3 + 1 + 3 coefficients | constant |\n\
         | `gpc-state` | Ky·r − Kmpc·X (a 3-vector dot product) on the measured state | constant |\n\
         | `gpc` | the same on the observer state + the 2-state observer update | constant |\n\
         | `gpc-online` | E = r·1 − F·X̂ (Np×3), Φᵀ·E (Np×Nc), Cholesky solve (Nc²) | ∝ Np·Nc |\n\
         | `cgpc-inactive` | as `gpc-online` + E⁻¹f (Nc²) + the feasibility check Mc·x (4Nc×Nc) | ∝ Np·Nc + Nc² |\n\
         | `cgpc-active` | the same + sweeps × m² (m = 4·Nc) for the Hildreth sweeps | ∝ sweeps·m² once the QP is active |\n"
    );
    let vars = variants();
    scaling_tables::table(&mut s, &pts, &vars);
    scaling_tables::fits(&mut s, &pts, &vars);
    scaling_tables::parts(&mut s, &pts);
    scaling_tables::cross_check(&mut s, &pts, &vars);
    let plotted = match crate::plot::register_font() {
        Ok(_) => {
            plot_scaling(&pts, &vars, &img.join("scaling"))?;
            true
        }
        Err(e) => {
            eprintln!("{} scaling: warning: no plot: {e:#}", crate::PROGRAM);
            false
        }
    };
    if plotted {
        let rel = relative(img, out);
        let _ = writeln!(
            s,
            "## Plot\n\n![step cost vs Np·Nc, log-log]({rel}scaling.svg)\n\n\
             Step cost against Np·Nc per law (hanging model, log-log; lines: the fits above). \
             PNG: [`{rel}scaling.png`]({rel}scaling.png).\n"
        );
    }
    // the section `pairs --into` keeps in the file survives the regeneration
    if let Ok(old) = std::fs::read_to_string(out.join("SCALING.md"))
        && let Some(sec) = crate::pairs::section_of(&old)
    {
        let _ = writeln!(s, "\n{sec}");
    }
    std::fs::write(out.join("SCALING.md"), &s)
        .with_context(|| format!("writing {}/SCALING.md", out.display()))?;
    eprintln!(
        "{} scaling: wrote {}{}",
        crate::PROGRAM,
        out.join("SCALING.md").display(),
        if plotted {
            format!(" and {}/scaling.{{svg,png}}", img.display())
        } else {
            String::new()
        }
    );
    Ok(())
}

/// `img` relative to `out` as a link prefix ("img/"), or its full path.
fn relative(img: &Path, out: &Path) -> String {
    match img.strip_prefix(out) {
        Ok(r) if r.as_os_str().is_empty() => String::new(),
        Ok(r) => format!("{}/", r.display()),
        Err(_) => format!("{}/", img.display()),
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
