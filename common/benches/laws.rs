//! Cost of one `step` of every law, and of building a design (criterion).
//!
//! Each law is stepped through the measurements of its own closed-loop run (inverted model,
//! step to 0.5 from θ0 = 0.2, nonlinear plant, 200 samples), so branches and QP activity are
//! those of a real run; at the end of the 200 samples the law is reset (once per 200 steps).

mod support;

use std::hint::black_box;

use common::laws::{self, LawConfig};
use common::sim::simulate;
use common::*;
use criterion::{Criterion, criterion_group, criterion_main};

fn measurements(d: &Design, kind: LawKind, cfg: &LawConfig) -> Vec<Measurement> {
    let mut law = laws::build(kind, d, cfg).unwrap();
    let s = Scenario::Step { amplitude: 0.5 };
    simulate(
        d.params.plant,
        PlantKind::Nonlinear,
        law.as_mut(),
        &s,
        200,
        [0.2, 0.0],
    )
    .iter()
    .map(|r| Measurement {
        r: r.r,
        y: r.y,
        x: [r.theta, r.theta_dot],
    })
    .collect()
}

fn bench_steps(c: &mut Criterion) {
    let plant = PlantParams::new(ModelKind::Inverted, 2.5, 0.1).unwrap();
    let d = Design::new(DesignParams::paper_defaults(plant)).unwrap();
    let cfg = LawConfig::default();
    let mut g = c.benchmark_group("step");
    for kind in LawKind::ALL {
        let ms = measurements(&d, kind, &cfg);
        let mut law = laws::build(kind, &d, &cfg).unwrap();
        g.bench_function(kind.name(), |b| support::step_through(b, law.as_mut(), &ms));
    }
    g.finish();
}

fn bench_design(c: &mut Criterion) {
    let plant = PlantParams::new(ModelKind::Inverted, 2.5, 0.1).unwrap();
    let p = DesignParams::paper_defaults(plant);
    c.bench_function("design/np10_nc3", |b| {
        b.iter(|| Design::new(black_box(p.clone())).unwrap())
    });
    let d = Design::new(p).unwrap();
    let cfg = LawConfig::default();
    c.bench_function("build/cgpc", |b| {
        b.iter(|| laws::build(LawKind::Cgpc, black_box(&d), &cfg).unwrap())
    });
}

criterion_group!(benches, bench_steps, bench_design);
criterion_main!(benches);
