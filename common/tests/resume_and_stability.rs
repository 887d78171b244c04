//! `ControlLaw::resume` (bumpless takeover) for every law, and `closed_loop_radius` against
//! the linear closed loop it describes.

use common::laws::{self, closed_loop_radius};
use common::sim::measurement;
use common::{
    ControlLaw, Design, DesignParams, LawConfig, LawKind, ModelKind, Plant, PlantKind, PlantParams,
    Scenario,
};

fn design(period_s: f64, np: usize) -> Design {
    let plant = PlantParams::new(ModelKind::Inverted, 2.5, period_s).unwrap();
    let mut p = DesignParams::paper_defaults(plant);
    p.np = np;
    Design::new(p).unwrap()
}

/// Runs `law` in closed loop on the nonlinear plant for `n` steps from θ0 = 0.2 stepping to
/// 0.5 rad; returns the plant and the last applied torque.
fn run(d: &Design, law: &mut dyn ControlLaw, n: u64) -> (Plant, f64) {
    let sc = Scenario::Step { amplitude: 0.5 };
    let mut p = Plant::new(d.params.plant, PlantKind::Nonlinear, [0.2, 0.0]);
    let mut u = 0.0;
    for k in 0..n {
        let m = measurement(&sc, k, d.params.plant.ts, p.state(), p.output());
        u = law.step(&m).u;
        p.advance(u);
    }
    (p, u)
}

#[test]
fn a_resumed_law_continues_where_the_running_one_was_without_a_torque_jump() {
    let d = design(0.1, 10);
    let sc = Scenario::Step { amplitude: 0.5 };
    for kind in LawKind::ALL {
        if kind == LawKind::Cgpc {
            continue; // the reference limits (|u| <= 8) cannot hold 0.5 rad: checked below
        }
        let cfg = LawConfig::default();
        let mut running = laws::build(kind, &d, &cfg).unwrap();
        let (plant, u_applied) = run(&d, running.as_mut(), 150);
        let k = 150;
        let m = measurement(&sc, k, d.params.plant.ts, plant.state(), plant.output());
        let mut fresh = laws::build(kind, &d, &cfg).unwrap();
        fresh.resume(&m, u_applied);
        let u_new = fresh.step(&m).u;
        let u_run = running.step(&m).u;
        // the takeover criterion is 10 % of the 100 N·m limit; a settled loop is far inside it
        assert!(
            (u_new - u_applied).abs() < 0.1,
            "{kind}: first torque {u_new} against the applied {u_applied}"
        );
        assert!(
            (u_new - u_run).abs() < 0.1,
            "{kind}: resumed {u_new}, running {u_run}"
        );
        // a law that is reset instead kicks: this is what resume prevents
        let mut reset = laws::build(kind, &d, &cfg).unwrap();
        let u_reset = reset.step(&m).u;
        assert!(
            (u_reset - u_applied).abs() > 1.0,
            "{kind}: from rest {u_reset} vs applied {u_applied} (the check above would be vacuous)"
        );
    }
}

#[test]
fn a_resumed_cgpc_starts_from_the_applied_torque() {
    let d = design(0.1, 10);
    let sc = Scenario::Step { amplitude: 0.05 };
    let cfg = LawConfig::default();
    let mut running = laws::build(LawKind::Cgpc, &d, &cfg).unwrap();
    let mut p = Plant::new(d.params.plant, PlantKind::Nonlinear, [0.0, 0.0]);
    let mut u = 0.0;
    for k in 0..150 {
        let m = measurement(&sc, k, d.params.plant.ts, p.state(), p.output());
        u = running.step(&m).u;
        p.advance(u);
    }
    let m = measurement(&sc, 150, d.params.plant.ts, p.state(), p.output());
    let mut fresh = laws::build(LawKind::Cgpc, &d, &cfg).unwrap();
    fresh.resume(&m, u);
    let a = fresh.step(&m);
    assert!(
        (a.u - u).abs() <= 0.4 + 1e-12,
        "rate limit held from u = {u}: {}",
        a.u
    );
    assert!((a.u - running.step(&m).u).abs() < 0.05);
}

/// Max |x| of the linear closed loop after `n` steps from a small perturbation (r = 0).
fn linear_growth(d: &Design, kind: LawKind, n: u64) -> f64 {
    let cfg = LawConfig::default();
    let mut law = laws::build(kind, d, &cfg).unwrap();
    let sc = Scenario::Step { amplitude: 0.0 };
    let mut p = Plant::new(d.params.plant, PlantKind::Linear, [1e-6, 0.0]);
    for k in 0..n {
        let m = measurement(&sc, k, d.params.plant.ts, p.state(), p.output());
        let u = law.step(&m).u;
        p.advance(u);
    }
    p.state()[0].abs().max(p.state()[1].abs())
}

#[test]
fn the_spectral_radius_predicts_whether_the_linear_loop_converges() {
    // the old default (Np = 10) at 10 ms is unstable for ppid, the period-following one is not
    let old = design(0.01, 10);
    let new = design(0.01, 100);
    let r_old = closed_loop_radius(LawKind::Ppid, &old);
    let r_new = closed_loop_radius(LawKind::Ppid, &new);
    assert!(r_old > 1.0 && r_new < 1.0, "{r_old} {r_new}");
    assert!(linear_growth(&old, LawKind::Ppid, 3000) > 1e-3);
    assert!(linear_growth(&new, LawKind::Ppid, 3000) < 1e-6);
    // every law at its default horizon converges at 100 ms, and each radius agrees
    let d = design(0.1, 10);
    for kind in LawKind::ALL {
        let r = closed_loop_radius(kind, &d);
        assert!(r < 1.0, "{kind}: {r}");
        assert!(linear_growth(&d, kind, 400) < 1e-7, "{kind}");
    }
    // ppid at 500 ms: unstable by its radius and in the simulation
    let long = design(0.5, 5);
    assert!(closed_loop_radius(LawKind::Ppid, &long) > 1.0);
    assert!(linear_growth(&long, LawKind::Ppid, 200) > 1.0);
    assert!(closed_loop_radius(LawKind::PpidBank, &long) < 1.0);
    assert!(linear_growth(&long, LawKind::PpidBank, 200) < 1e-6);
}
