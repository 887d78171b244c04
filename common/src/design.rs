//! The GPC design of the paper (docs/CONTROL.md S2–S5): Wang's augmented model, the prediction matrices
//! F and Φ, the unconstrained gain, the observer gain, and the predictive-PID gain match.
//!
//! A [`Design`] is computed once, off the real-time path; laws ([`crate::laws`]) copy what they
//! need from it.

use nalgebra::{
    Complex, DMatrix, DVector, Matrix2, Matrix3, RowDVector, RowVector2, RowVector3, Vector2,
    Vector3,
};
use serde::Serialize;

use crate::error::{DesignError, finite};
use crate::model::PlantParams;

/// How the observer poles are chosen (docs/CONTROL.md S4.4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ObserverPoles {
    /// "Ten times faster" read in continuous time: p1 = p2 = exp(−10·w0·Ts). The default.
    Cont10,
    /// The paper read literally: 10 × the discrete plant poles (an unstable observer).
    Naive10,
    /// p = eig(Ap)^10.
    Pow10,
    /// Two explicit poles: a real pair or a complex-conjugate pair.
    Explicit([Complex<f64>; 2]),
}

impl ObserverPoles {
    /// Parses `cont10`, `naive10`, `pow10`, or two explicit poles `p1,p2` where each is a real
    /// number or `a+bj` / `a-bj` (a conjugate pair), e.g. `0.5,0.6` or `0.3+0.2j,0.3-0.2j`.
    pub fn parse(s: &str) -> Result<Self, DesignError> {
        match s {
            "cont10" => return Ok(Self::Cont10),
            "naive10" => return Ok(Self::Naive10),
            "pow10" => return Ok(Self::Pow10),
            _ => {}
        }
        let bad = || DesignError::ObserverPoles(s.to_string());
        let parts: Vec<&str> = s.split(',').map(str::trim).collect();
        if parts.len() != 2 {
            return Err(bad());
        }
        let p1 = parse_complex(parts[0]).ok_or_else(bad)?;
        let p2 = parse_complex(parts[1]).ok_or_else(bad)?;
        let conj = (p1.re - p2.re).abs() <= 1e-12 && (p1.im + p2.im).abs() <= 1e-12;
        if !(p1.re.is_finite() && p1.im.is_finite() && p2.re.is_finite() && p2.im.is_finite())
            || !((p1.im == 0.0 && p2.im == 0.0) || conj)
        {
            return Err(bad());
        }
        Ok(Self::Explicit([p1, p2]))
    }

    /// The name used in reports.
    pub fn label(&self) -> String {
        match self {
            Self::Cont10 => "cont10".into(),
            Self::Naive10 => "naive10".into(),
            Self::Pow10 => "pow10".into(),
            Self::Explicit([a, b]) => format!("{}{:+}j,{}{:+}j", a.re, a.im, b.re, b.im),
        }
    }
}

fn parse_complex(s: &str) -> Option<Complex<f64>> {
    if let Ok(v) = s.parse::<f64>() {
        return Some(Complex::new(v, 0.0));
    }
    let body = s.strip_suffix('j').or_else(|| s.strip_suffix('i'))?;
    // split at the last sign that is not the leading one and not part of an exponent
    let bytes = body.as_bytes();
    let mut split = None;
    for i in (1..bytes.len()).rev() {
        if (bytes[i] == b'+' || bytes[i] == b'-') && !matches!(bytes[i - 1], b'e' | b'E') {
            split = Some(i);
            break;
        }
    }
    let i = split?;
    let re = body[..i].parse::<f64>().ok()?;
    let im_s = &body[i..];
    let im = match im_s {
        "+" => 1.0,
        "-" => -1.0,
        _ => im_s.parse::<f64>().ok()?,
    };
    Some(Complex::new(re, im))
}

/// Longest prediction horizon a design accepts (F and Φ have Np rows; at Np = 10 000 they
/// take 0.5 MB and a design takes well under a second).
pub const MAX_NP: usize = 10_000;
/// Longest control horizon a design accepts (H is Nc×Nc, the QP has 4·Nc constraints).
pub const MAX_NC: usize = 100;

/// Everything a design depends on. Start from [`DesignParams::paper_defaults`], set fields,
/// and call [`DesignParams::validate`] (`Design::new` validates too).
#[derive(Debug, Clone, PartialEq)]
pub struct DesignParams {
    /// The plant model and its sample time.
    pub plant: PlantParams,
    /// Prediction horizon Np ≥ Nc.
    pub np: usize,
    /// Control horizon Nc ≥ 1.
    pub nc: usize,
    /// Move-suppression weight r ≥ 0 (R = r·I).
    pub r: f64,
    /// Observer pole rule.
    pub observer: ObserverPoles,
    /// Accept observer poles on or outside the unit circle.
    pub allow_unstable_observer: bool,
    /// Size M of the predictive-PID bank (`ppid-bank`); `None` means M = Np.
    pub bank_m: Option<usize>,
    /// Use this discrete plant (Ap, Bp) instead of the model's exact ZOH (the model still gives
    /// Cp and the nonlinear plant). For checking printed numbers and for identified plants.
    pub discrete_override: Option<(Matrix2<f64>, Vector2<f64>)>,
    /// Use this observer gain L instead of placing poles; the poles are then eig(Ap − L Cp).
    pub observer_gain: Option<[f64; 2]>,
    /// Use these predictive-PID gains β instead of the matched ones (for `ppid`).
    pub pid_beta: Option<[f64; 3]>,
    /// Use this state gain Kmpc (and Ky = Kmpc\[2\]) instead of the optimal one; the PID gains
    /// are then matched to it.
    pub kmpc: Option<[f64; 3]>,
}

impl DesignParams {
    /// The paper's defaults (Np = 10, Nc = 3, r = 0.9, cont10 observer) on `plant`.
    pub fn paper_defaults(plant: PlantParams) -> Self {
        Self {
            plant,
            np: 10,
            nc: 3,
            r: 0.9,
            observer: ObserverPoles::Cont10,
            allow_unstable_observer: false,
            bank_m: None,
            discrete_override: None,
            observer_gain: None,
            pid_beta: None,
            kmpc: None,
        }
    }

    /// Checks the horizons and the weight (the plant was checked when it was built).
    pub fn validate(&self) -> Result<(), DesignError> {
        if self.nc == 0 {
            return Err(DesignError::NcZero);
        }
        if self.nc > MAX_NC {
            return Err(DesignError::HorizonTooLong {
                name: "control horizon Nc",
                value: self.nc,
                max: MAX_NC,
            });
        }
        if self.np > MAX_NP {
            return Err(DesignError::HorizonTooLong {
                name: "prediction horizon Np",
                value: self.np,
                max: MAX_NP,
            });
        }
        if self.np < self.nc {
            return Err(DesignError::NpLessThanNc {
                np: self.np,
                nc: self.nc,
            });
        }
        if finite("r", self.r)? < 0.0 {
            return Err(DesignError::NegativeWeight(self.r));
        }
        PlantParams::new(self.plant.model, self.plant.omega0, self.plant.ts)?;
        if let Some((ap, bp)) = &self.discrete_override {
            for v in ap.iter().chain(bp.iter()) {
                finite("ap/bp", *v)?;
            }
        }
        for v in self.observer_gain.iter().flatten() {
            finite("observer-gain", *v)?;
        }
        for v in self.kmpc.iter().flatten() {
            finite("kmpc", *v)?;
        }
        for v in self.pid_beta.iter().flatten() {
            finite("pid-beta", *v)?;
        }
        Ok(())
    }
}

/// A complete design (all matrices of docs/CONTROL.md S1–S5), immutable once built.
#[derive(Debug, Clone)]
pub struct Design {
    /// The parameters it was built from.
    pub params: DesignParams,
    /// Discrete plant matrix Ap (exact ZOH).
    pub ap: Matrix2<f64>,
    /// Discrete input matrix Bp.
    pub bp: Vector2<f64>,
    /// Output matrix Cp.
    pub cp: RowVector2<f64>,
    /// Augmented A = [[Ap, 0], [Cp Ap, 1]].
    pub a: Matrix3<f64>,
    /// Augmented B = [Bp; Cp Bp].
    pub b: Vector3<f64>,
    /// Augmented C = [0 0 1].
    pub c: RowVector3<f64>,
    /// F (Np×3): row i = C A^(i+1).
    pub f: DMatrix<f64>,
    /// Φ (Np×Nc): Φ[i, j] = C A^(i−j) B for i ≥ j.
    pub phi: DMatrix<f64>,
    /// H = ΦᵀΦ + r·I (Nc×Nc).
    pub h: DMatrix<f64>,
    /// G = H⁻¹Φᵀ (Nc×Np).
    pub g: DMatrix<f64>,
    /// Setpoint gain Ky = Σ_j G[0, j].
    pub ky: f64,
    /// State gain Kmpc = G[0, :]·F.
    pub kmpc: RowVector3<f64>,
    /// Observer gain L (2×1).
    pub l_ob: Vector2<f64>,
    /// The observer poles placed: eig(Ap − L Cp) equals these.
    pub observer_poles: [Complex<f64>; 2],
    /// Γ_0 (3×3) of the M = 0 gain match.
    pub gamma0: Matrix3<f64>,
    /// Predictive PID gains β = [β0, β1, β2] = Kmpc·Γ_0⁻¹.
    pub pid_beta: RowVector3<f64>,
    /// The same as [kp, ki, kd].
    pub pid_kp_ki_kd: [f64; 3],
    /// γ = β2·Cp Ap⁻¹ Bp of `ppid-eq`.
    pub gamma_eq: f64,
    /// M of the PID bank.
    pub bank_m: usize,
    /// Γ_M (3×3) of the bank.
    pub gamma_bank: Matrix3<f64>,
    /// Bank gains β(M) = Kmpc·Γ_M⁻¹.
    pub bank_beta: RowVector3<f64>,
    /// Eigenvalues of A − B·Kmpc (the state-feedback closed loop).
    pub closed_loop_eigenvalues: [Complex<f64>; 3],
    /// Eigenvalues of the linear plant in closed loop with `ppid` (state [x(k), u(k−1),
    /// e(k−1), e(k−2)]): any modulus ≥ 1 means `ppid` is not stable on this model.
    pub ppid_closed_loop_eigenvalues: [Complex<f64>; 5],
}

/// F (Np×n) and Φ (Np×Nc) of any augmented model (docs/CONTROL.md S2.3): row i of F is C A^(i+1),
/// Φ[i, j] = C A^(i−j) B for i ≥ j, else 0.
pub fn prediction_matrices(
    a: &DMatrix<f64>,
    b: &DVector<f64>,
    c: &RowDVector<f64>,
    np: usize,
    nc: usize,
) -> (DMatrix<f64>, DMatrix<f64>) {
    let mut f = DMatrix::zeros(np, a.ncols());
    let mut step = vec![0.0; np]; // C A^i B, i = 0..Np-1
    let mut cai = c.clone();
    for (i, s) in step.iter_mut().enumerate() {
        *s = (&cai * b)[0];
        cai = &cai * a;
        f.set_row(i, &cai);
    }
    let phi = DMatrix::from_fn(np, nc, |i, j| if i >= j { step[i - j] } else { 0.0 });
    (f, phi)
}

/// The unconstrained GPC gain (docs/CONTROL.md S3): H = ΦᵀΦ + r·I, G = H⁻¹Φᵀ, Ky = Σ G[0, :],
/// Kmpc = G[0, :]·F.
#[derive(Debug, Clone)]
pub struct UnconstrainedGain {
    /// H (Nc×Nc).
    pub h: DMatrix<f64>,
    /// G (Nc×Np).
    pub g: DMatrix<f64>,
    /// Ky.
    pub ky: f64,
    /// Kmpc (1×n).
    pub kmpc: RowDVector<f64>,
}

impl UnconstrainedGain {
    /// Computes the gain; fails if r < 0 or H is not positive definite.
    pub fn new(phi: &DMatrix<f64>, f: &DMatrix<f64>, r: f64) -> Result<Self, DesignError> {
        if finite("r", r)? < 0.0 {
            return Err(DesignError::NegativeWeight(r));
        }
        let nc = phi.ncols();
        let h = phi.transpose() * phi + DMatrix::identity(nc, nc) * r;
        let chol = h
            .clone()
            .cholesky()
            .ok_or(DesignError::SingularHessian(r))?;
        // a numerically singular H passes Cholesky with a tiny pivot: refuse it as well
        let min_pivot = chol
            .l_dirty()
            .diagonal()
            .iter()
            .fold(f64::INFINITY, |m, v| m.min(v.abs()));
        let max_pivot = chol
            .l_dirty()
            .diagonal()
            .iter()
            .fold(0.0f64, |m, v| m.max(v.abs()));
        if min_pivot.is_nan() || min_pivot <= 1e-7 * max_pivot {
            return Err(DesignError::SingularHessian(r));
        }
        let g = chol.solve(&phi.transpose());
        if !g.iter().all(|v| v.is_finite()) {
            return Err(DesignError::SingularHessian(r));
        }
        let ky = g.row(0).iter().sum();
        let kmpc = g.row(0) * f;
        Ok(Self { h, g, ky, kmpc })
    }
}

/// C·A^j for any integer j (A⁻¹ for j < 0).
pub fn c_a_pow(
    c: &RowVector3<f64>,
    a: &Matrix3<f64>,
    a_inv: &Matrix3<f64>,
    j: i64,
) -> RowVector3<f64> {
    let mut row = *c;
    let m = if j >= 0 { a } else { a_inv };
    for _ in 0..j.unsigned_abs() {
        row *= m;
    }
    row
}

/// Γ_M (3×3) with row d = Σ_{i=0..M} C A^(i−d) (docs/CONTROL.md S5.3).
pub fn gamma_m(
    c: &RowVector3<f64>,
    a: &Matrix3<f64>,
    a_inv: &Matrix3<f64>,
    m: usize,
) -> Matrix3<f64> {
    let mut g = Matrix3::zeros();
    for d in 0..3i64 {
        let mut row = RowVector3::zeros();
        for i in 0..=m as i64 {
            row += c_a_pow(c, a, a_inv, i - d);
        }
        g.set_row(d as usize, &row);
    }
    g
}

/// Observer gain by Ackermann on the dual (docs/CONTROL.md S4.3): L = φ(Ap)·O⁻¹·[0, 1]ᵀ.
pub fn ackermann_observer(
    ap: &Matrix2<f64>,
    cp: &RowVector2<f64>,
    poles: [Complex<f64>; 2],
) -> Result<Vector2<f64>, DesignError> {
    let sum = (poles[0] + poles[1]).re;
    let prod = (poles[0] * poles[1]).re;
    let phi = ap * ap - ap * sum + Matrix2::identity() * prod;
    let mut o = Matrix2::zeros();
    o.set_row(0, cp);
    o.set_row(1, &(cp * ap));
    let det = o.determinant();
    if det.abs() < 1e-12 {
        return Err(DesignError::Unobservable(det));
    }
    let o_inv = o.try_inverse().ok_or(DesignError::Unobservable(det))?;
    Ok(phi * o_inv * Vector2::new(0.0, 1.0))
}

/// Eigenvalues of the velocity-form PID loop on the linear plant with r = 0, sorted by modulus
/// (largest first). State z(k) = [x(k), u(k−1), e(k−1), e(k−2)], e(k) = −Cp x(k).
pub fn ppid_loop_eigenvalues(
    ap: &Matrix2<f64>,
    bp: &Vector2<f64>,
    cp: &RowVector2<f64>,
    beta: &RowVector3<f64>,
) -> [Complex<f64>; 5] {
    // u(k) = u(k−1) − β0 Cp x(k) + β1 e(k−1) + β2 e(k−2)
    let mut u_row = nalgebra::RowSVector::<f64, 5>::zeros();
    u_row[0] = -beta[0] * cp[0];
    u_row[1] = -beta[0] * cp[1];
    u_row[2] = 1.0;
    u_row[3] = beta[1];
    u_row[4] = beta[2];
    let mut m = nalgebra::SMatrix::<f64, 5, 5>::zeros();
    for i in 0..2 {
        for j in 0..2 {
            m[(i, j)] = ap[(i, j)];
        }
        for j in 0..5 {
            m[(i, j)] += bp[i] * u_row[j];
        }
    }
    m.set_row(2, &u_row);
    m[(3, 0)] = -cp[0];
    m[(3, 1)] = -cp[1];
    m[(4, 3)] = 1.0;
    let ev = m.complex_eigenvalues();
    let mut out = [ev[0], ev[1], ev[2], ev[3], ev[4]];
    out.sort_by(|x, y| y.norm().total_cmp(&x.norm()).then(y.im.total_cmp(&x.im)));
    out
}

fn eig2(m: &Matrix2<f64>) -> [Complex<f64>; 2] {
    let tr = m.trace();
    let det = m.determinant();
    let disc = Complex::new(tr * tr / 4.0 - det, 0.0).sqrt();
    let half = Complex::new(tr / 2.0, 0.0);
    [half + disc, half - disc]
}

impl Design {
    /// Builds and validates the whole design.
    pub fn new(params: DesignParams) -> Result<Self, DesignError> {
        params.validate()?;
        let (np, nc, r) = (params.np, params.nc, params.r);
        let (ap, bp) = params
            .discrete_override
            .unwrap_or_else(|| params.plant.zoh());
        let cp = params.plant.model.cp();

        // S2: augmented model
        let mut a = Matrix3::zeros();
        a.fixed_view_mut::<2, 2>(0, 0).copy_from(&ap);
        a.fixed_view_mut::<1, 2>(2, 0).copy_from(&(cp * ap));
        a[(2, 2)] = 1.0;
        let cpbp = (cp * bp)[0];
        let b = Vector3::new(bp[0], bp[1], cpbp);
        let c = RowVector3::new(0.0, 0.0, 1.0);
        let a_inv = a.try_inverse().ok_or(DesignError::SingularGamma(0))?;

        let (f, phi) = prediction_matrices(
            &DMatrix::from_fn(3, 3, |i, j| a[(i, j)]),
            &DVector::from_fn(3, |i, _| b[i]),
            &RowDVector::from_fn(3, |_, j| c[j]),
            np,
            nc,
        );
        let gain = UnconstrainedGain::new(&phi, &f, r)?;
        let (h, g, ky) = (gain.h, gain.g, gain.ky);
        let (ky, kmpc) = match params.kmpc {
            Some(k) => (k[2], RowVector3::new(k[0], k[1], k[2])),
            None => (
                ky,
                RowVector3::new(gain.kmpc[0], gain.kmpc[1], gain.kmpc[2]),
            ),
        };

        // S4: observer
        let plant_poles = eig2(&ap);
        let target = match params.observer {
            ObserverPoles::Cont10 => {
                let p = (-10.0 * params.plant.omega0 * params.plant.ts).exp();
                [Complex::new(p, 0.0); 2]
            }
            ObserverPoles::Naive10 => [plant_poles[0] * 10.0, plant_poles[1] * 10.0],
            ObserverPoles::Pow10 => [plant_poles[0].powi(10), plant_poles[1].powi(10)],
            ObserverPoles::Explicit(p) => p,
        };
        let (l_ob, observer_poles) = match params.observer_gain {
            // the poles placed (eig(Ap − L Cp) equals them; tests check it, to sqrt(eps) for a
            // double pole)
            None => (ackermann_observer(&ap, &cp, target)?, target),
            Some(l) => {
                let l = Vector2::new(l[0], l[1]);
                (l, eig2(&(ap - l * cp)))
            }
        };
        if !params.allow_unstable_observer {
            for p in observer_poles {
                if p.norm() >= 1.0 {
                    return Err(DesignError::UnstableObserverPole {
                        re: p.re,
                        im: p.im,
                        modulus: p.norm(),
                    });
                }
            }
        }

        // S5: PID gain match
        let gamma0 = gamma_m(&c, &a, &a_inv, 0);
        let g0_inv = gamma0.try_inverse().ok_or(DesignError::SingularGamma(0))?;
        let pid_beta = match params.pid_beta {
            Some(b) => RowVector3::new(b[0], b[1], b[2]),
            None => kmpc * g0_inv,
        };
        let (b0, b1, b2) = (pid_beta[0], pid_beta[1], pid_beta[2]);
        let pid_kp_ki_kd = [-b1 - 2.0 * b2, b0 + b1 + b2, b2];
        let ap_inv = ap.try_inverse().ok_or(DesignError::SingularGamma(0))?;
        let gamma_eq = b2 * (cp * ap_inv * bp)[0];
        let bank_m = params.bank_m.unwrap_or(np);
        let gamma_bank = gamma_m(&c, &a, &a_inv, bank_m);
        let gb_inv = gamma_bank
            .try_inverse()
            .ok_or(DesignError::SingularGamma(bank_m))?;
        let bank_beta = kmpc * gb_inv;

        let ppid_closed_loop_eigenvalues = ppid_loop_eigenvalues(&ap, &bp, &cp, &pid_beta);
        let cl = a - b * kmpc;
        let ev = cl.complex_eigenvalues();
        let mut closed_loop_eigenvalues = [ev[0], ev[1], ev[2]];
        closed_loop_eigenvalues
            .sort_by(|x, y| y.norm().total_cmp(&x.norm()).then(y.im.total_cmp(&x.im)));

        Ok(Self {
            params,
            ap,
            bp,
            cp,
            a,
            b,
            c,
            f,
            phi,
            h,
            g,
            ky,
            kmpc,
            l_ob,
            observer_poles,
            gamma0,
            pid_beta,
            pid_kp_ki_kd,
            gamma_eq,
            bank_m,
            gamma_bank,
            bank_beta,
            closed_loop_eigenvalues,
            ppid_closed_loop_eigenvalues,
        })
    }

    /// A⁻¹ of the augmented model.
    pub fn a_inv(&self) -> Matrix3<f64> {
        self.a
            .try_inverse()
            .expect("checked invertible in Design::new")
    }

    /// The design as plain numbers, for JSON and human output.
    pub fn report(&self) -> DesignReport {
        let rows = |m: &DMatrix<f64>| -> Vec<Vec<f64>> {
            (0..m.nrows())
                .map(|i| m.row(i).iter().copied().collect())
                .collect()
        };
        let cpx = |z: &Complex<f64>| [z.re, z.im];
        DesignReport {
            model: self.params.plant.model.name().to_string(),
            omega0: self.params.plant.omega0,
            ts: self.params.plant.ts,
            np: self.params.np,
            nc: self.params.nc,
            r: self.params.r,
            observer_rule: match self.params.observer_gain {
                Some(l) => format!("gain {},{}", l[0], l[1]),
                None => self.params.observer.label(),
            },
            ap: [
                [self.ap[(0, 0)], self.ap[(0, 1)]],
                [self.ap[(1, 0)], self.ap[(1, 1)]],
            ],
            bp: [self.bp[0], self.bp[1]],
            cp: [self.cp[0], self.cp[1]],
            a: (0..3)
                .map(|i| self.a.row(i).iter().copied().collect())
                .collect(),
            b: self.b.iter().copied().collect(),
            f: rows(&self.f),
            phi: rows(&self.phi),
            h: rows(&self.h),
            ky: self.ky,
            kmpc: [self.kmpc[0], self.kmpc[1], self.kmpc[2]],
            l_ob: [self.l_ob[0], self.l_ob[1]],
            observer_poles: self.observer_poles.iter().map(cpx).collect(),
            pid_beta: [self.pid_beta[0], self.pid_beta[1], self.pid_beta[2]],
            pid_kp_ki_kd: self.pid_kp_ki_kd,
            gamma_eq: self.gamma_eq,
            bank_m: self.bank_m,
            bank_beta: [self.bank_beta[0], self.bank_beta[1], self.bank_beta[2]],
            closed_loop_eigenvalues: self.closed_loop_eigenvalues.iter().map(cpx).collect(),
            ppid_closed_loop_eigenvalues: self
                .ppid_closed_loop_eigenvalues
                .iter()
                .map(cpx)
                .collect(),
            ppid_spectral_radius: self.ppid_closed_loop_eigenvalues[0].norm(),
            closed_loop_spectral_radius: self.closed_loop_eigenvalues[0].norm(),
        }
    }
}

/// A design as plain numbers (the `controller-proc design --json` object).
/// Complex numbers are `[re, im]`; matrices are arrays of rows.
#[derive(Debug, Clone, Serialize)]
pub struct DesignReport {
    /// Model name.
    pub model: String,
    /// w0, rad/s.
    pub omega0: f64,
    /// Ts, s.
    pub ts: f64,
    /// Prediction horizon.
    pub np: usize,
    /// Control horizon.
    pub nc: usize,
    /// Move-suppression weight.
    pub r: f64,
    /// Observer pole rule.
    pub observer_rule: String,
    /// Ap (2×2).
    pub ap: [[f64; 2]; 2],
    /// Bp (2).
    pub bp: [f64; 2],
    /// Cp (2).
    pub cp: [f64; 2],
    /// Augmented A (3×3).
    pub a: Vec<Vec<f64>>,
    /// Augmented B (3).
    pub b: Vec<f64>,
    /// F (Np×3).
    pub f: Vec<Vec<f64>>,
    /// Φ (Np×Nc).
    pub phi: Vec<Vec<f64>>,
    /// H (Nc×Nc).
    pub h: Vec<Vec<f64>>,
    /// Ky.
    pub ky: f64,
    /// Kmpc (3).
    pub kmpc: [f64; 3],
    /// Observer gain L (2).
    pub l_ob: [f64; 2],
    /// eig(Ap − L Cp) as [re, im].
    pub observer_poles: Vec<[f64; 2]>,
    /// β0, β1, β2 of the M = 0 predictive PID.
    pub pid_beta: [f64; 3],
    /// kp, ki, kd of the M = 0 predictive PID.
    pub pid_kp_ki_kd: [f64; 3],
    /// γ of `ppid-eq`.
    pub gamma_eq: f64,
    /// M of `ppid-bank`.
    pub bank_m: usize,
    /// β of `ppid-bank`.
    pub bank_beta: [f64; 3],
    /// eig(A − B Kmpc) as [re, im], largest modulus first.
    pub closed_loop_eigenvalues: Vec<[f64; 2]>,
    /// Largest |z| of `closed_loop_eigenvalues`.
    pub closed_loop_spectral_radius: f64,
    /// Eigenvalues of the `ppid` loop on the linear plant, largest modulus first.
    pub ppid_closed_loop_eigenvalues: Vec<[f64; 2]>,
    /// Largest |z| of `ppid_closed_loop_eigenvalues` (≥ 1: `ppid` is not stable here).
    pub ppid_spectral_radius: f64,
}
