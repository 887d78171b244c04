//! How the cost of one `step` of every law grows with the horizons (criterion).
//!
//! # What is measured
//! *Step cost*: wall time (criterion's estimate from `std::time::Instant`, i.e.
//! CLOCK_MONOTONIC, in ns) of one call of [`ControlLaw::step`], hot caches, one thread, the law
//! stepped through the measurements of its own closed-loop simulation (as `benches/laws.rs`
//! does): 200 samples, then `reset` and again from sample 0, so branches and QP activity are
//! those of a real run.
//!
//! # The sweep
//! Np ∈ {10, 20, 50, 100, 200} × Nc ∈ {3, 5, 10, 20, 50} with Nc ≤ Np (22 designs), r = 0.9,
//! Ts = 0.1 s, w0 = 2.5 rad/s, on the **hanging** model: on the inverted model F's entries
//! grow like cosh(w0·Ts·Np) (1.3e5 at Np = 50) and `Design::new` refuses H = ΦᵀΦ + r·I as
//! numerically singular for every Np ≥ 100, so the inverted model cannot give the sweep; the
//! hanging model builds every combination and does exactly the same arithmetic per step (the
//! cost of a step does not depend on the numbers, only on the sizes and on the QP's sweeps).
//! The inverted model is measured as a cross-check where it builds (Np ≤ 50) for `gpc-online`
//! and constrained `cgpc`, and for every law at the paper's design (Np = 10, Nc = 3).
//!
//! Reference: square wave ±0.1 rad, period 10 s, nonlinear plant from rest. Variants:
//! - `cgpc-active`: |Δu| ≤ 0.05, |u| ≤ 1 per sample: the rate limit binds at each edge of
//!   the square wave, so the Hildreth QP sweeps (at most 2000 sweeps, tol 1e-20, the product's
//!   default);
//! - `cgpc-inactive`: |u|, |Δu| ≤ 1e6: the unconstrained optimum is always feasible, the QP
//!   only checks feasibility (0 sweeps);
//! - every other law: its own closed loop on the same reference.
//!
//! # Output
//! Criterion groups `scaling-<model>-<law>` with ids `np<Np>_nc<Nc>`
//! (`target/criterion/<group>/<id>/new/estimates.json`). When the environment variable
//! `SCALING_META` names a file, the bench also writes there, as JSON, for every benchmark:
//! model, law, Np, Nc, the number of QP constraints m = 4·Nc, the mean QP sweeps per step and
//! how many of the 200 steps hit the iteration limit, and the designs that were skipped and
//! why. `scripts/scaling.sh` turns both into `docs/SCALING.md`.

mod support;

use common::laws::{self, LawConfig};
use common::sim::simulate;
use common::*;
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};

/// Prediction horizons of the sweep.
const NPS: [usize; 5] = [10, 20, 50, 100, 200];
/// Control horizons of the sweep.
const NCS: [usize; 5] = [3, 5, 10, 20, 50];
/// Samples of each closed-loop run the law is stepped through.
const SAMPLES: u64 = 200;

/// One law variant of the sweep: the law and the limits it runs with.
#[derive(Debug, Clone, Copy)]
struct Variant {
    /// Name in the group id (`cgpc-active`, `cgpc-inactive`, or the law's CLI name).
    name: &'static str,
    /// The law.
    kind: LawKind,
    /// Its configuration (limits matter for `cgpc` only).
    cfg: LawConfig,
}

/// Tight limits: |u| ≤ 1, |Δu| ≤ 0.05 (the rate limit binds at every edge of the reference).
fn tight() -> LawConfig {
    LawConfig {
        limits: Limits::new(-1.0, 1.0, -0.05, 0.05).unwrap(),
        ..LawConfig::default()
    }
}

/// Limits so loose that the unconstrained optimum is always feasible.
fn loose() -> LawConfig {
    LawConfig {
        limits: Limits::new(-1e6, 1e6, -1e6, 1e6).unwrap(),
        ..LawConfig::default()
    }
}

/// Every variant: the six unconstrained laws, then `cgpc` with active and inactive limits.
fn variants() -> Vec<Variant> {
    let mut v: Vec<Variant> = LawKind::ALL
        .into_iter()
        .filter(|k| *k != LawKind::Cgpc)
        .map(|kind| Variant {
            name: kind.name(),
            kind,
            cfg: LawConfig::default(),
        })
        .collect();
    v.push(Variant {
        name: "cgpc-active",
        kind: LawKind::Cgpc,
        cfg: tight(),
    });
    v.push(Variant {
        name: "cgpc-inactive",
        kind: LawKind::Cgpc,
        cfg: loose(),
    });
    v
}

/// The reference of every run: square wave ±0.1 rad, period 10 s.
const REFERENCE: Scenario = Scenario::Square {
    amplitude: 0.1,
    period_s: 10.0,
};

/// The measurements of the law's own closed-loop run, and its QP statistics over the run
/// (mean sweeps per step, steps that hit the iteration limit).
fn measurements(d: &Design, v: &Variant) -> (Vec<Measurement>, f64, u32) {
    let mut law = laws::build(v.kind, d, &v.cfg).unwrap();
    let recs = simulate(
        d.params.plant,
        PlantKind::Nonlinear,
        law.as_mut(),
        &REFERENCE,
        SAMPLES,
        [0.0, 0.0],
    );
    let sweeps = recs.iter().map(|r| f64::from(r.qp_sweeps)).sum::<f64>() / recs.len() as f64;
    let hits = recs.iter().filter(|r| r.qp_limit_hit).count() as u32;
    let ms = recs
        .iter()
        .map(|r| Measurement {
            r: r.r,
            y: r.y,
            x: [r.theta, r.theta_dot],
        })
        .collect();
    (ms, sweeps, hits)
}

/// A design on `model` with horizons (np, nc), or why it does not build.
fn design(model: ModelKind, np: usize, nc: usize) -> Result<Design, DesignError> {
    let plant = PlantParams::new(model, 2.5, 0.1)?;
    let mut p = DesignParams::paper_defaults(plant);
    p.np = np;
    p.nc = nc;
    Design::new(p)
}

/// The JSON side file (`SCALING_META`), filled as benchmarks are registered.
#[derive(Debug, Default)]
struct Meta {
    /// One object per benchmark.
    points: Vec<serde_json::Value>,
    /// One object per design that `Design::new` refused.
    skipped: Vec<serde_json::Value>,
}

/// Benchmarks one step of `v` on `d` into `group`, recording its QP statistics in `meta`.
fn bench_one(
    g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    d: &Design,
    v: &Variant,
    meta: &mut Meta,
) {
    let (np, nc) = (d.params.np, d.params.nc);
    let (ms, sweeps, hits) = measurements(d, v);
    let finite = ms
        .iter()
        .all(|m| m.y.is_finite() && m.x.iter().all(|x| x.is_finite()));
    meta.points.push(serde_json::json!({
        "model": d.params.plant.model.name(),
        "law": v.name,
        "np": np,
        "nc": nc,
        "constraints": if v.kind == LawKind::Cgpc { 4 * nc } else { 0 },
        "mean_sweeps": sweeps,
        "limit_hits": hits,
        "steps": SAMPLES,
        "finite": finite,
        "group": g_name(d.params.plant.model, v.name),
        "id": id(np, nc),
    }));
    let mut law = laws::build(v.kind, d, &v.cfg).unwrap();
    g.bench_function(BenchmarkId::from_parameter(id(np, nc)), |b| {
        support::step_through(b, law.as_mut(), &ms)
    });
}

/// Criterion group name of a model and variant.
fn g_name(model: ModelKind, variant: &str) -> String {
    format!("scaling-{}-{variant}", model.name())
}

/// Benchmark id of a design.
fn id(np: usize, nc: usize) -> String {
    format!("np{np}_nc{nc}")
}

/// All (Np, Nc) of the sweep with Nc ≤ Np.
fn horizons() -> Vec<(usize, usize)> {
    NPS.iter()
        .flat_map(|&np| {
            NCS.iter()
                .filter(move |&&nc| nc <= np)
                .map(move |&nc| (np, nc))
        })
        .collect()
}

/// Registers the sweep (hanging model), then the cross-check (inverted model), and writes the
/// side file.
fn bench_scaling(c: &mut Criterion) {
    let mut meta = Meta::default();
    // the sweep: hanging model, every law, every (Np, Nc)
    let mut hanging = Vec::new();
    for (np, nc) in horizons() {
        match design(ModelKind::Hanging, np, nc) {
            Ok(d) => hanging.push(d),
            Err(e) => meta.skipped.push(serde_json::json!({
                "model": "hanging", "np": np, "nc": nc, "why": e.to_string() })),
        }
    }
    for v in variants() {
        let mut g = c.benchmark_group(g_name(ModelKind::Hanging, v.name));
        for d in &hanging {
            bench_one(&mut g, d, &v, &mut meta);
        }
        g.finish();
    }
    // the cross-check: inverted model where it builds
    let mut inverted = Vec::new();
    for (np, nc) in horizons() {
        match design(ModelKind::Inverted, np, nc) {
            Ok(d) => inverted.push(d),
            Err(e) => meta.skipped.push(serde_json::json!({
                "model": "inverted", "np": np, "nc": nc, "why": e.to_string() })),
        }
    }
    for v in variants() {
        let sweep = matches!(v.name, "gpc-online" | "cgpc-active");
        let mut g = c.benchmark_group(g_name(ModelKind::Inverted, v.name));
        for d in inverted
            .iter()
            .filter(|d| sweep || (d.params.np == 10 && d.params.nc == 3))
        {
            bench_one(&mut g, d, &v, &mut meta);
        }
        g.finish();
    }
    if let Some(path) = std::env::var_os("SCALING_META") {
        let doc = serde_json::json!({
            "what": "one ControlLaw::step per benchmark; see common/benches/scaling.rs",
            "samples_per_run": SAMPLES,
            "reference": REFERENCE,
            "limits": { "cgpc-active": tight().limits, "cgpc-inactive": loose().limits,
                        "others": LawConfig::default().limits },
            "qp": { "max_iter": QpSettings::DEFAULT.max_iter, "tol": QpSettings::DEFAULT.tol },
            "points": meta.points,
            "skipped": meta.skipped,
        });
        std::fs::write(&path, serde_json::to_string_pretty(&doc).unwrap() + "\n")
            .expect("writing SCALING_META");
    }
}

criterion_group! {
    name = benches;
    // 22 designs × 9 laws: short windows by default (about 6 min in all, the figures of
    // docs/SCALING.md); criterion's --warm-up-time/--measurement-time still override them
    config = Criterion::default()
        .warm_up_time(std::time::Duration::from_millis(300))
        .measurement_time(std::time::Duration::from_secs(1));
    targets = bench_scaling
}
criterion_main!(benches);
