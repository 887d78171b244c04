//! Identities docs/CONTROL.md promises between laws and designs, checked over whole runs.

use common::laws::{self, LawConfig};
use common::sim::simulate;
use common::*;
use nalgebra::Matrix3;

fn design(model: ModelKind, np: usize, nc: usize, r: f64) -> Design {
    let plant = PlantParams::new(model, 2.5, 0.1).unwrap();
    let mut p = DesignParams::paper_defaults(plant);
    (p.np, p.nc, p.r) = (np, nc, r);
    Design::new(p).unwrap()
}

fn run(
    d: &Design,
    law: LawKind,
    scenario: &Scenario,
    x0: [f64; 2],
    n: u64,
    plant: PlantKind,
) -> Vec<Record> {
    let mut l = laws::build(law, d, &LawConfig::default()).unwrap();
    simulate(d.params.plant, plant, l.as_mut(), scenario, n, x0)
}

/// Largest difference in u, y, Δu, relative to max(1, |value|).
fn max_diff(a: &[Record], b: &[Record]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| {
            let rel = |x: f64, y: f64| (x - y).abs() / y.abs().max(1.0);
            rel(p.u, q.u).max(rel(p.y, q.y)).max(rel(p.du, q.du))
        })
        .fold(0.0, f64::max)
}

const SCENARIOS: [Scenario; 4] = [
    Scenario::Step { amplitude: 0.5 },
    Scenario::Ramp { slope: 0.1 },
    Scenario::Square {
        amplitude: 0.3,
        period_s: 4.0,
    },
    Scenario::Sine {
        amplitude: 0.2,
        period_s: 3.0,
    },
];

#[test]
fn gpc_online_equals_gpc_over_whole_runs() {
    for model in [ModelKind::Hanging, ModelKind::Inverted] {
        // Long horizons on the inverted model make F's entries grow like cosh(w0·Ts·Np)
        // (1.3e5 at Np = 50): the two evaluation orders then differ by conditioning, not by a
        // bug, so the 1e-9 identity is asserted on horizons where F stays below ~1e3.
        let horizons: &[(usize, usize)] = match model {
            ModelKind::Inverted => &[(10, 3), (20, 5), (25, 10)],
            _ => &[(10, 3), (20, 5), (50, 10)],
        };
        for &(np, nc) in horizons {
            let d = design(model, np, nc, 0.9);
            for s in &SCENARIOS {
                // the nonlinear hanging pendulum cannot follow a 0.1 rad/s ramp for 40 s (it
                // tips over and spins, amplifying rounding chaotically): ramp on the linear plant
                let plant = match s {
                    Scenario::Ramp { .. } => PlantKind::Linear,
                    _ => PlantKind::Nonlinear,
                };
                for x0 in [[0.0, 0.0], [0.2, 0.0]] {
                    let a = run(&d, LawKind::Gpc, s, x0, 400, plant);
                    let b = run(&d, LawKind::GpcOnline, s, x0, 400, plant);
                    let diff = max_diff(&a, &b);
                    assert!(
                        diff <= 1e-9,
                        "{model} Np={np} Nc={nc} {s:?} {x0:?}: {diff:e}"
                    );
                }
            }
        }
    }
}

#[test]
fn ppid_eq_equals_gpc_state_from_rest() {
    for model in ModelKind::ALL {
        let d = design(model, 10, 3, 0.9);
        for s in &SCENARIOS {
            let a = run(&d, LawKind::PpidEq, s, [0.0, 0.0], 60, PlantKind::Linear);
            let b = run(&d, LawKind::GpcState, s, [0.0, 0.0], 60, PlantKind::Linear);
            let diff = max_diff(&a, &b);
            assert!(diff <= 1e-9, "{model} {s:?}: {diff:e}");
        }
    }
}

#[test]
fn beta_times_gamma_m_is_kmpc_and_dc_gain_matches() {
    for model in ModelKind::ALL {
        for (np, nc) in [(10, 3), (20, 5), (30, 30)] {
            let d = design(model, np, nc, 0.9);
            for (gamma, beta, m) in [
                (d.gamma0, d.pid_beta, 0usize),
                (d.gamma_bank, d.bank_beta, d.bank_m),
            ] {
                let back = beta * gamma;
                for i in 0..3 {
                    assert!(
                        (back[i] - d.kmpc[i]).abs() <= 1e-9 * d.kmpc[i].abs().max(1.0),
                        "{model} M={m}"
                    );
                }
                let dc = (m as f64 + 1.0) * (beta[0] + beta[1] + beta[2]);
                assert!(
                    (dc - d.ky).abs() <= 1e-9,
                    "{model} M={m}: (M+1)Σβ = {dc}, Ky = {}",
                    d.ky
                );
            }
        }
    }
}

#[test]
fn matrix_exponential_zoh_equals_closed_form() {
    for model in ModelKind::ALL {
        for (w0, ts) in [
            (2.5, 0.1),
            (2.5, 0.001),
            (1.0, 0.5),
            (7.0, 0.02),
            (0.3, 2.0),
        ] {
            let p = PlantParams::new(model, w0, ts).unwrap();
            let (a1, b1) = p.zoh();
            let (a2, b2) = p.zoh_expm();
            let da = (a1 - a2).abs().max();
            let db = (b1 - b2).abs().max();
            assert!(
                da <= 1e-12 && db <= 1e-12,
                "{model} w0={w0} Ts={ts}: {da:e} {db:e}"
            );
        }
    }
}

#[test]
fn ppid_bank_collapsed_form_equals_the_literal_double_sum() {
    // Δu = Σ_{i=0..M} Σ_d β_d ê(k+i−d), evaluated literally, against the law's O(1) form.
    let d = design(ModelKind::Inverted, 10, 3, 0.9);
    let a_inv = d.a_inv();
    let s = Scenario::Sine {
        amplitude: 0.2,
        period_s: 3.0,
    };
    let recs = run(&d, LawKind::PpidBank, &s, [0.2, 0.0], 30, PlantKind::Linear);
    let m = d.bank_m as i64;
    let mut e_hist = [0.0f64; 2];
    let mut x_prev = [recs[0].theta, recs[0].theta_dot];
    for rec in &recs {
        let x = [rec.theta, rec.theta_dot];
        let xa = nalgebra::Vector3::new(x[0] - x_prev[0], x[1] - x_prev[1], rec.y);
        let e_meas = |j: i64| match j {
            0 => rec.r - rec.y,
            -1 => e_hist[0],
            _ => e_hist[1],
        };
        let mut du = 0.0;
        for i in 0..=m {
            for dd in 0..3i64 {
                let j = i - dd;
                let e = if j <= 0 {
                    e_meas(j)
                } else {
                    rec.r - (common::design::c_a_pow(&d.c, &d.a, &a_inv, j) * xa)[0]
                };
                du += d.bank_beta[dd as usize] * e;
            }
        }
        assert!(
            (du - rec.du).abs() <= 1e-10 * du.abs().max(1.0),
            "k={}: {du} vs {}",
            rec.k,
            rec.du
        );
        e_hist = [rec.r - rec.y, e_hist[0]];
        x_prev = x;
    }
    let _unused: Matrix3<f64> = d.gamma0;
}

#[test]
fn rehearsing_between_steps_changes_no_output_bit_of_any_law() {
    // every law, both models, with the cgpc QP active: a run with a rehearsal (on a different
    // measurement) before every step equals the plain run bit for bit
    let cfg = LawConfig {
        limits: Limits::new(-1.0, 1.0, -0.05, 0.05).unwrap(),
        qp: QpSettings::DEFAULT,
    };
    let scenario = Scenario::Square {
        amplitude: 0.5,
        period_s: 2.0,
    };
    for model in [ModelKind::Inverted, ModelKind::Hanging] {
        let d = design(model, 10, 3, 0.9);
        let plant = d.params.plant;
        for kind in LawKind::ALL {
            let mut plain = laws::build(kind, &d, &cfg).unwrap();
            let mut warmed = laws::build(kind, &d, &cfg).unwrap();
            let mut p = Plant::new(plant, PlantKind::Linear, [0.1, 0.0]);
            let mut sweeps = 0;
            for k in 0..400u64 {
                let (x, y) = (p.state(), p.output());
                // a rehearsal with other inputs than the real sample
                warmed.rehearse(&Measurement {
                    r: 0.3,
                    y: y + 0.2,
                    x: [x[0] - 0.1, x[1] + 1.0],
                });
                common::sim::law_rehearse(warmed.as_mut(), &scenario, k, plant.ts, x, y);
                let (_, a) = common::sim::law_step(plain.as_mut(), &scenario, k, plant.ts, x, y);
                let (_, b) = common::sim::law_step(warmed.as_mut(), &scenario, k, plant.ts, x, y);
                assert!(
                    a.u.to_bits() == b.u.to_bits() && a.du.to_bits() == b.du.to_bits() && a == b,
                    "{model:?} {kind}: step {k} differs after a rehearsal: {a:?} vs {b:?}"
                );
                sweeps += a.qp_sweeps;
                p.advance(a.u.clamp(-50.0, 50.0));
                if !p.state().iter().all(|v| v.is_finite() && v.abs() < 10.0) {
                    p = Plant::new(plant, PlantKind::Linear, [0.1, 0.0]);
                }
            }
            if kind == LawKind::Cgpc {
                assert!(sweeps > 0, "{model:?}: the QP never ran");
            }
        }
    }
}
