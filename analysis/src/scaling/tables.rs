//! The sections of SCALING.md computed from the points: the cost table, the log-log fits and
//! their reading, the parts of a step at the paper's design, the inverted cross-check. Costs
//! are criterion's median wall time of one `ControlLaw::step`, ns.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use common::LawKind;

use super::model::{Point, Variant, constrained_name, fit, get, growth, ns};

/// The table of step costs, one row per (Np, Nc) of the hanging sweep, one column per variant;
/// the sweeps and limit hits of the first constrained law's `-active` variant.
pub fn table(s: &mut String, pts: &[Point], vars: &[Variant]) {
    let _ = writeln!(
        s,
        "## Measured step cost, hanging model\n\n| Np | Nc | Np·Nc | {} | sweeps (active) | limit hits |",
        vars.iter()
            .map(|v| format!("`{}`", v.name))
            .collect::<Vec<_>>()
            .join(" | ")
    );
    let _ = writeln!(s, "|---|---|---|{}---|---|", "---|".repeat(vars.len()));
    let mut combos: Vec<(usize, usize)> = pts
        .iter()
        .filter(|p| p.model == "hanging")
        .map(|p| (p.np, p.nc))
        .collect();
    combos.sort_unstable();
    combos.dedup();
    let active = vars.iter().find(|v| v.active == Some(true));
    for &(np, nc) in &combos {
        let cells: Vec<String> = vars
            .iter()
            .map(|v| get(pts, "hanging", &v.name, np, nc).map_or("–".into(), |p| ns(p.median_ns)))
            .collect();
        let act = active.and_then(|a| get(pts, "hanging", &a.name, np, nc));
        let _ = writeln!(
            s,
            "| {np} | {nc} | {} | {} | {} | {} |",
            np * nc,
            cells.join(" | "),
            act.map_or("–".into(), |p| format!("{:.1}", p.sweeps)),
            act.map_or("–".into(), |p| p.hits.to_string()),
        );
    }
}

/// The log-log slopes of every variant over the hanging sweep, of the on-line solvers on the
/// larger sizes, and of each constrained law's QP sweeps; then their reading.
pub fn fits(s: &mut String, pts: &[Point], vars: &[Variant]) {
    let _ = writeln!(
        s,
        "\n## Growth, checked: log-log least-squares slopes\n\n\
         Slope b of log10(cost) against log10(size) over the hanging sweep (cost ∝ size^b; \
         b ≈ 0: constant, b ≈ 1: linear). R² = the fit's coefficient of determination.\n\n\
         | law | size | slope b | R² | cost range over the sweep | reading |\n|---|---|---|---|---|---|"
    );
    let mut slopes: BTreeMap<String, f64> = BTreeMap::new();
    for v in vars {
        let h: Vec<&Point> = pts
            .iter()
            .filter(|p| p.model == "hanging" && p.law == v.name && p.median_ns.is_finite())
            .collect();
        if h.is_empty() {
            continue;
        }
        let xy: Vec<(f64, f64)> = h
            .iter()
            .map(|p| (((p.np * p.nc) as f64).log10(), p.median_ns.log10()))
            .collect();
        let lo = h.iter().map(|p| p.median_ns).fold(f64::INFINITY, f64::min);
        let hi = h.iter().map(|p| p.median_ns).fold(0.0, f64::max);
        if let Some((b, _, r2)) = fit(&xy) {
            slopes.insert(v.name.clone(), b);
            let _ = writeln!(
                s,
                "| `{}` | Np·Nc | {b:.2} | {r2:.2} | {} – {} | {} |",
                v.name,
                ns(lo),
                ns(hi),
                growth(b)
            );
        }
    }
    // online solve on the larger sizes (where the fixed overhead no longer dominates)
    for v in vars
        .iter()
        .filter(|v| v.law.solves_online() && v.active != Some(true))
    {
        let xy: Vec<(f64, f64)> = pts
            .iter()
            .filter(|p| p.model == "hanging" && p.law == v.name && p.np * p.nc >= 1000)
            .map(|p| (((p.np * p.nc) as f64).log10(), p.median_ns.log10()))
            .collect();
        if let Some((b, _, r2)) = fit(&xy) {
            let _ = writeln!(
                s,
                "| `{}` (Np·Nc ≥ 1000 only) | Np·Nc | {b:.2} | {r2:.2} | | {} |",
                v.name,
                growth(b)
            );
        }
    }
    // the sweeps: extra cost of the active QP over the inactive one against sweeps·m²
    let constrained: Vec<LawKind> = LawKind::ALL
        .into_iter()
        .filter(|l| l.constrained())
        .collect();
    let mut sweep_slopes = Vec::new();
    for &law in &constrained {
        let (act, inact) = (constrained_name(law, true), constrained_name(law, false));
        let mut sweep_xy = Vec::new();
        let mut per_op = Vec::new();
        for p in pts
            .iter()
            .filter(|p| p.model == "hanging" && p.law == act && p.sweeps > 0.0)
        {
            if let Some(q) = get(pts, "hanging", &inact, p.np, p.nc) {
                let extra = p.median_ns - q.median_ns;
                let work = p.sweeps * (p.m * p.m) as f64;
                if extra > 0.0 {
                    sweep_xy.push((work.log10(), extra.log10()));
                    per_op.push(extra / work);
                }
            }
        }
        if let Some((b, _, r2)) = fit(&sweep_xy) {
            per_op.sort_by(f64::total_cmp);
            let med = per_op[per_op.len() / 2];
            let _ = writeln!(
                s,
                "| `{act}` − `{inact}` | sweeps·m² | {b:.2} | {r2:.2} | | {}; median {:.2} ns per sweep·m² unit |",
                growth(b),
                med
            );
            sweep_slopes.push((act, inact, b));
        }
    }
    let _ = writeln!(s);
    let get_s = |k: &str| slopes.get(k).copied().unwrap_or(f64::NAN);
    let constant: Vec<&str> = LawKind::ALL
        .iter()
        .filter(|l| !l.solves_online())
        .map(|l| l.name())
        .collect();
    let flat: Vec<&str> = constant
        .iter()
        .copied()
        .filter(|k| get_s(k).abs() < 0.1)
        .collect();
    let _ = write!(
        s,
        "Reading: of the laws expected to cost a constant, {} of {} have |slope| < 0.1 \
         (slopes {}){}.",
        flat.len(),
        constant.len(),
        constant
            .iter()
            .map(|k| format!("`{k}` {:.2}", get_s(k)))
            .collect::<Vec<_>>()
            .join(", "),
        if flat.len() == constant.len() {
            ": their cost does not grow with the horizons (all gains are precomputed)"
        } else {
            ": the others grow, against the expectation"
        },
    );
    for law in LawKind::ALL
        .into_iter()
        .filter(|l| l.solves_online() && !l.constrained())
    {
        let b = get_s(law.name());
        let _ = write!(
            s,
            " `{law}` grows with slope {b:.2} in Np·Nc over the whole sweep ({}).",
            growth(b),
        );
    }
    for (act, inact, qs) in sweep_slopes {
        let _ = write!(
            s,
            " `{act}`'s extra cost over `{inact}` grows with slope {qs:.2} in \
             sweeps·m² ({}): the QP's cost is the number of sweeps times the square of the \
             number of constraints, and the number of sweeps depends on the problem, not \
             only on its size (see the sweeps column).",
            growth(qs)
        );
    }
    let _ = writeln!(s, "\n");
}

/// The parts of a step at the paper's design (inverted model, Np = 10, Nc = 3): each part is
/// the difference of the medians of two laws that differ by that part (the chain `ppid`,
/// `gpc-state`, `gpc`, `gpc-online`, `cgpc` without and with active limits); omitted when one
/// of them was not benchmarked.
pub fn parts(s: &mut String, pts: &[Point]) {
    if let (Some(pp), Some(gs), Some(g), Some(go), Some(ci), Some(ca)) = (
        get(pts, "inverted", LawKind::Ppid.name(), 10, 3),
        get(pts, "inverted", LawKind::GpcState.name(), 10, 3),
        get(pts, "inverted", LawKind::Gpc.name(), 10, 3),
        get(pts, "inverted", LawKind::GpcOnline.name(), 10, 3),
        get(
            pts,
            "inverted",
            &constrained_name(LawKind::Cgpc, false),
            10,
            3,
        ),
        get(
            pts,
            "inverted",
            &constrained_name(LawKind::Cgpc, true),
            10,
            3,
        ),
    ) {
        let _ = writeln!(
            s,
            "## Which part costs what, at the paper's design (inverted, Np = 10, Nc = 3)\n\n\
             Differences of medians of the same bench (each part = one law minus the law \
             without that part; a difference within a few ns is noise).\n\n\
             | part | how | ns per step |\n|---|---|---|\n\
             | PID gain product (whole `ppid` step) | `ppid` | {} |\n\
             | state-gain product (whole `gpc-state` step) | `gpc-state` | {} |\n\
             | observer update | `gpc` − `gpc-state` | {} |\n\
             | online solve (F·X̂, Φᵀ·E, Cholesky solve) instead of the precomputed gain | `gpc-online` − `gpc` | {} |\n\
             | QP set-up and feasibility check, no sweep | `cgpc-inactive` − `gpc-online` | {} |\n\
             | Hildreth sweeps ({:.1} per step on average, m = {}) | `cgpc-active` − `cgpc-inactive` | {} |\n\
             | whole `cgpc-active` step | `cgpc-active` | {} ({:.0}× `ppid`) |\n",
            ns(pp.median_ns),
            ns(gs.median_ns),
            ns(g.median_ns - gs.median_ns),
            ns(go.median_ns - g.median_ns),
            ns(ci.median_ns - go.median_ns),
            ca.sweeps,
            ca.m,
            ns(ca.median_ns - ci.median_ns),
            ns(ca.median_ns),
            ca.median_ns / pp.median_ns,
        );
    }
}

/// The inverted model's points beside the hanging model's at the same sizes, and the ratio of
/// their costs without QP sweeps (every variant but the `-active` ones).
pub fn cross_check(s: &mut String, pts: &[Point], vars: &[Variant]) {
    let active: Vec<String> = vars
        .iter()
        .filter(|v| v.active == Some(true))
        .map(|v| v.name.clone())
        .collect();
    let inv: Vec<&Point> = pts.iter().filter(|p| p.model == "inverted").collect();
    if !inv.is_empty() {
        let _ = writeln!(
            s,
            "## Cross-check on the inverted model (where it builds)\n\n\
             | law | Np | Nc | inverted | hanging | sweeps inverted | sweeps hanging | limit hits inverted |\n\
             |---|---|---|---|---|---|---|---|"
        );
        for p in inv {
            let h = get(pts, "hanging", &p.law, p.np, p.nc);
            let _ = writeln!(
                s,
                "| `{}` | {} | {} | {} | {} | {:.1} | {} | {} |",
                p.law,
                p.np,
                p.nc,
                ns(p.median_ns),
                h.map_or("–".into(), |h| ns(h.median_ns)),
                p.sweeps,
                h.map_or("–".into(), |h| format!("{:.1}", h.sweeps)),
                p.hits
            );
        }
        let ratios: Vec<f64> = pts
            .iter()
            .filter(|p| p.model == "inverted" && !active.contains(&p.law))
            .filter_map(|p| {
                get(pts, "hanging", &p.law, p.np, p.nc).map(|h| p.median_ns / h.median_ns)
            })
            .collect();
        if !ratios.is_empty() {
            let lo = ratios.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = ratios.iter().copied().fold(0.0, f64::max);
            let _ = writeln!(
                s,
                "\nWithout QP sweeps, inverted/hanging cost ratios at the same sizes are \
                 {lo:.2}–{hi:.2}; {} differs through its number of sweeps (the \
                 sweeps columns), which depends on the model's conditioning.\n",
                active
                    .iter()
                    .map(|a| format!("`{a}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
    }
}
