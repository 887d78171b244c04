//! The control core against the reference vectors (`tests/data/paper_np10_nc3_r0.9.json`,
//! full doubles from an independent numpy implementation). Tolerance: |a − b| ≤ 1e-9·max(1, |b|).

use common::design::{UnconstrainedGain, prediction_matrices};
use common::laws::{self, LawConfig};
use common::sim::simulate;
use common::*;
use nalgebra::{DMatrix, DVector, RowDVector, Vector2};
use serde_json::Value;

const TOL: f64 = 1e-9;

fn vectors() -> Value {
    let text = include_str!("data/paper_np10_nc3_r0.9.json");
    serde_json::from_str(text).expect("vectors parse")
}

fn close(what: &str, got: f64, want: f64) {
    let err = (got - want).abs();
    assert!(
        err <= TOL * want.abs().max(1.0),
        "{what}: got {got:e}, want {want:e} (error {err:e})"
    );
}

fn num(v: &Value) -> f64 {
    v.as_f64().expect("number")
}

fn vec1(v: &Value) -> Vec<f64> {
    // accepts [a, b] and [[a], [b]] and [[a, b]]
    let arr = v.as_array().expect("array");
    arr.iter()
        .flat_map(|x| match x {
            Value::Array(inner) => inner.iter().map(num).collect::<Vec<_>>(),
            other => vec![num(other)],
        })
        .collect()
}

fn mat(v: &Value) -> Vec<Vec<f64>> {
    v.as_array().expect("rows").iter().map(vec1).collect()
}

fn close_vec(what: &str, got: &[f64], want: &[f64]) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        close(&format!("{what}[{i}]"), *g, *w);
    }
}

fn close_mat(what: &str, got: &DMatrix<f64>, want: &[Vec<f64>]) {
    assert_eq!(got.nrows(), want.len(), "{what}: rows");
    for (i, row) in want.iter().enumerate() {
        assert_eq!(got.ncols(), row.len(), "{what}: cols");
        for (j, w) in row.iter().enumerate() {
            close(&format!("{what}[{i},{j}]"), got[(i, j)], *w);
        }
    }
}

fn dm<const R: usize, const C: usize>(m: &nalgebra::SMatrix<f64, R, C>) -> DMatrix<f64> {
    DMatrix::from_fn(R, C, |i, j| m[(i, j)])
}

const VARIANTS: [(&str, ModelKind); 3] = [
    ("V1_paper_hanging_velocity_out", ModelKind::Paper),
    ("V2_hanging_angle_out", ModelKind::Hanging),
    ("V3_inverted_angle_out", ModelKind::Inverted),
];

fn design(model: ModelKind, observer: ObserverPoles) -> Design {
    let plant = PlantParams::new(model, 2.5, 0.1).unwrap();
    let mut p = DesignParams::paper_defaults(plant);
    p.observer = observer;
    p.allow_unstable_observer = true;
    Design::new(p).unwrap()
}

#[test]
fn every_matrix_and_gain_of_all_three_variants_matches() {
    let v = vectors();
    for (key, model) in VARIANTS {
        let ref_ = &v["variants"][key];
        let d = design(model, ObserverPoles::Cont10);
        let name = model.name();
        close_mat(
            &format!("{name} Ac"),
            &dm(&d.params.plant.ac()),
            &mat(&ref_["Ac"]),
        );
        close_mat(&format!("{name} Ap"), &dm(&d.ap), &mat(&ref_["Ap"]));
        close_vec(&format!("{name} Bp"), d.bp.as_slice(), &vec1(&ref_["Bp"]));
        close_vec(
            &format!("{name} Cp"),
            &[d.cp[0], d.cp[1]],
            &vec1(&ref_["Cp"]),
        );
        close_mat(&format!("{name} A"), &dm(&d.a), &mat(&ref_["A"]));
        close_vec(&format!("{name} B"), d.b.as_slice(), &vec1(&ref_["B"]));
        close_vec(
            &format!("{name} C"),
            &[d.c[0], d.c[1], d.c[2]],
            &vec1(&ref_["C"]),
        );
        close_mat(&format!("{name} F"), &d.f, &mat(&ref_["F"]));
        close_mat(&format!("{name} Phi"), &d.phi, &mat(&ref_["Phi"]));
        close_mat(&format!("{name} H"), &d.h, &mat(&ref_["H"]));
        close_mat(&format!("{name} G"), &d.g, &mat(&ref_["G"]));
        close(&format!("{name} Ky"), d.ky, num(&ref_["Ky"]));
        close_vec(
            &format!("{name} Kmpc"),
            &[d.kmpc[0], d.kmpc[1], d.kmpc[2]],
            &vec1(&ref_["Kmpc"]),
        );
        assert_eq!(d.kmpc[2], d.ky, "{name}: Kmpc[2] must equal Ky exactly");
        // closed-loop eigenvalues, as a set
        let want = mat(&ref_["closed_loop_eig_A_minus_BKmpc"]);
        for w in &want {
            let best = d
                .closed_loop_eigenvalues
                .iter()
                .map(|z| ((z.re - w[0]).powi(2) + (z.im - w[1]).powi(2)).sqrt())
                .fold(f64::INFINITY, f64::min);
            assert!(
                best <= 1e-9,
                "{name}: eigenvalue {w:?} not found in {:?}",
                d.closed_loop_eigenvalues
            );
        }
        close_vec(
            &format!("{name} L cont10"),
            d.l_ob.as_slice(),
            &vec1(&ref_["L_ob_cont10"]),
        );
        let poles = vec1(&ref_["observer_poles_cont10"]);
        let placed = (d.ap - d.l_ob * d.cp).complex_eigenvalues();
        for (z, w) in placed.iter().zip(&poles) {
            // a double pole: eig of a defective matrix is only accurate to sqrt(eps)
            assert!(
                (z.re - w).abs() < 1e-7 && z.im.abs() < 1e-7,
                "{name}: pole {z} vs {w}"
            );
        }
        let naive = design(model, ObserverPoles::Naive10);
        close_vec(
            &format!("{name} L naive10"),
            naive.l_ob.as_slice(),
            &vec1(&ref_["L_ob_naive10"]),
        );
        let pow = design(model, ObserverPoles::Pow10);
        close_vec(
            &format!("{name} L pow10"),
            pow.l_ob.as_slice(),
            &vec1(&ref_["L_ob_pow10"]),
        );
        // predictive PID gain match
        close_mat(
            &format!("{name} Gamma0"),
            &dm(&d.gamma0),
            &mat(&ref_["Gamma0"]),
        );
        close_vec(
            &format!("{name} beta M=0"),
            d.pid_beta.as_slice(),
            &vec1(&ref_["K_pid_M0"]),
        );
        close_vec(
            &format!("{name} kp ki kd M=0"),
            &d.pid_kp_ki_kd,
            &vec1(&ref_["pid_kp_ki_kd_M0"]),
        );
        close(
            &format!("{name} gamma_eq"),
            d.gamma_eq,
            num(&ref_["gamma_eq"]),
        );
        assert_eq!(d.bank_m, 10);
        close_mat(
            &format!("{name} Gamma_M10"),
            &dm(&d.gamma_bank),
            &mat(&ref_["Gamma_M10"]),
        );
        close_vec(
            &format!("{name} beta M=10"),
            d.bank_beta.as_slice(),
            &vec1(&ref_["K_pid_M10"]),
        );
    }
}

fn law_for(tag: &str) -> LawKind {
    match tag {
        "gpc_obs" => LawKind::Gpc,
        "gpc_full" => LawKind::GpcState,
        "ppid0" => LawKind::Ppid,
        "ppid_eq" => LawKind::PpidEq,
        "ppid_bank" => LawKind::PpidBank,
        "cgpc_obs" => LawKind::Cgpc,
        other => panic!("unknown law tag {other}"),
    }
}

fn check_run(name: &str, run: &Value, records: &[Record]) {
    type Getter = fn(&Record) -> f64;
    let series: [(&str, Getter); 6] = [
        ("y", |r| r.y),
        ("u", |r| r.u),
        ("du", |r| r.du),
        ("e", |r| r.r - r.y),
        ("theta", |r| r.theta),
        ("thetadot", |r| r.theta_dot),
    ];
    let mut checked = 0;
    for (col, get) in series {
        if run.get(col).is_none() {
            continue;
        }
        let want = vec1(&run[col]);
        assert_eq!(want.len(), 20);
        let got: Vec<f64> = records.iter().take(want.len()).map(get).collect();
        close_vec(&format!("{name} {col}"), &got, &want);
        checked += 1;
    }
    assert!(checked >= 5, "{name}: only {checked} series compared");
}

#[test]
fn first_20_steps_of_all_24_linear_runs_per_variant_match() {
    let v = vectors();
    let cfg = LawConfig {
        limits: Limits::VECTORS,
        qp: QpSettings::new(2000, 1e-20).unwrap(),
    };
    let mut runs_checked = 0;
    for (key, model) in VARIANTS {
        let d = design(model, ObserverPoles::Cont10);
        let runs = v["variants"][key]["runs"].as_object().unwrap();
        for (run_name, run) in runs {
            let parts: Vec<&str> = run_name.split('|').collect();
            if parts.len() != 3 {
                continue; // the nonlinear run, checked below
            }
            let scenario = Scenario::from_name(parts[0], None, None).unwrap().unwrap();
            let x0 = match parts[1] {
                "ic0" => [0.0, 0.0],
                "ic_theta0.2" => [0.2, 0.0],
                other => panic!("unknown ic {other}"),
            };
            let mut law = laws::build(law_for(parts[2]), &d, &cfg).unwrap();
            let recs = simulate(
                d.params.plant,
                PlantKind::Linear,
                law.as_mut(),
                &scenario,
                20,
                x0,
            );
            check_run(&format!("{} {run_name}", model.name()), run, &recs);
            runs_checked += 1;
        }
    }
    assert_eq!(runs_checked, 72);
}

#[test]
fn nonlinear_run_matches() {
    let v = vectors();
    for (key, model) in VARIANTS {
        let d = design(model, ObserverPoles::Cont10);
        let run = &v["variants"][key]["runs"]["step|ic0|gpc_full|NONLINEAR"];
        let mut law = laws::build(LawKind::GpcState, &d, &LawConfig::default()).unwrap();
        let scenario = Scenario::Step { amplitude: 0.5 };
        let recs = simulate(
            d.params.plant,
            PlantKind::Nonlinear,
            law.as_mut(),
            &scenario,
            20,
            [0.0, 0.0],
        );
        check_run(&format!("{} nonlinear", model.name()), run, &recs);
    }
}

#[test]
fn rk4_step_matches() {
    let v = vectors();
    let rk = &v["rk4_check"];
    let x0 = vec1(&rk["x0"]);
    let (t, ts) = (num(&rk["T"]), num(&rk["Ts"]));
    let n = rk["nsub"].as_u64().unwrap() as usize;
    for (model, key) in [
        (ModelKind::Hanging, "hanging"),
        (ModelKind::Inverted, "inverted"),
    ] {
        let p = PlantParams::new(model, 2.5, ts).unwrap();
        let x = p.rk4_period(Vector2::new(x0[0], x0[1]), t, n);
        close_vec(&format!("rk4 {key}"), x.as_slice(), &vec1(&rk[key]));
    }
}

#[test]
fn wang_example_matches() {
    let v = vectors();
    let w = &v["wang_example_1_2"];
    let (ap, bp, cp) = (num(&w["Ap"]), num(&w["Bp"]), num(&w["Cp"]));
    let (np, nc) = (
        w["Np"].as_u64().unwrap() as usize,
        w["Nc"].as_u64().unwrap() as usize,
    );
    // augmented model of the 1-state plant
    let a = DMatrix::from_row_slice(2, 2, &[ap, 0.0, cp * ap, 1.0]);
    let b = DVector::from_vec(vec![bp, cp * bp]);
    let c = RowDVector::from_vec(vec![0.0, 1.0]);
    let (f, phi) = prediction_matrices(&a, &b, &c, np, nc);
    close_mat("wang F", &f, &mat(&w["F"]));
    close_mat("wang Phi", &phi, &mat(&w["Phi"]));
    let x = DVector::from_vec(vec1(&w["X"]));
    let setpoint = num(&w["r"]);
    for (rw, key) in [(0.0, "dU_rw0"), (10.0, "dU_rw10")] {
        let gain = UnconstrainedGain::new(&phi, &f, rw).unwrap();
        let free = DVector::from_element(np, setpoint) - &f * &x;
        let du = &gain.g * free;
        close_vec(&format!("wang {key}"), du.as_slice(), &vec1(&w[key]));
    }
    let gain = UnconstrainedGain::new(&phi, &f, 10.0).unwrap();
    close("wang Ky", gain.ky, num(&w["Ky_rw10"]));
    close_vec("wang Kmpc", gain.kmpc.as_slice(), &vec1(&w["Kmpc_rw10"]));
}

#[test]
fn both_hildreth_problems_match() {
    let v = vectors();
    for (i, t) in v["hildreth_tests"].as_array().unwrap().iter().enumerate() {
        let e = mat(&t["E"]);
        let n = e.len();
        let e = DMatrix::from_fn(n, n, |i, j| e[i][j]);
        let mc = mat(&t["Mc"]);
        let m = mc.len();
        let mc = DMatrix::from_fn(m, n, |i, j| mc[i][j]);
        let f = DVector::from_vec(vec1(&t["f"]));
        let gam = DVector::from_vec(vec1(&t["gam"]));
        let mut q = Hildreth::new(&e, mc, QpSettings::new(2000, 1e-20).unwrap()).unwrap();
        let mut x = DVector::zeros(n);
        let stats = q.solve(&f, &gam, &mut x);
        close_vec(&format!("hildreth {i} x"), x.as_slice(), &vec1(&t["x_opt"]));
        close_vec(
            &format!("hildreth {i} lambda"),
            q.lambda().as_slice(),
            &vec1(&t["lambda_hildreth"]),
        );
        assert_eq!(
            u64::from(stats.sweeps),
            t["iters"].as_u64().unwrap(),
            "hildreth {i} sweeps"
        );
        assert!(!stats.limit_hit);
        // unconstrained optimum −E⁻¹f
        let x_unc = e.clone().cholesky().unwrap().solve(&(-&f));
        close_vec(
            &format!("hildreth {i} unconstrained"),
            x_unc.as_slice(),
            &vec1(&t["x_unconstrained"]),
        );
    }
}

#[test]
fn paper_typo_model_reproduces_the_printed_f() {
    let v = vectors();
    let t = &v["paper_typo_model"];
    let ap = mat(&t["Ap"]);
    let bp = vec1(&t["Bp"]);
    let plant = PlantParams::new(ModelKind::Paper, 2.5, 0.1).unwrap();
    let mut p = DesignParams::paper_defaults(plant);
    p.discrete_override = Some((
        nalgebra::Matrix2::new(ap[0][0], ap[0][1], ap[1][0], ap[1][1]),
        nalgebra::Vector2::new(bp[0], bp[1]),
    ));
    let d = Design::new(p).unwrap();
    close_mat("typo F", &d.f, &mat(&t["F"]));
    close_mat("typo Phi", &d.phi, &mat(&t["Phi"]));
    close("typo Ky", d.ky, num(&t["Ky"]));
    close_vec(
        "typo Kmpc",
        &[d.kmpc[0], d.kmpc[1], d.kmpc[2]],
        &vec1(&t["Kmpc"]),
    );
    // the printed (legible) rows agree to the 4 decimals printed
    let printed = mat(&t["printed_F_rows_1_2_3_5_6_8_9_10"]);
    for (row, want) in [0usize, 1, 2, 4, 5, 7, 8, 9].iter().zip(&printed) {
        for (c, w) in want.iter().enumerate() {
            let got = d.f[(*row, c)];
            assert!(
                (got - w).abs() <= 0.5e-4 + 1e-12,
                "F[{row},{c}] {got} vs printed {w}"
            );
        }
    }
}
