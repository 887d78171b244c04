//! The pendulum plant of the paper (docs/CONTROL.md S1): linear models, their exact zero-order-hold
//! discretisation, and the nonlinear sin θ plant integrated with classical RK4.

use nalgebra::{Matrix2, Matrix3, RowVector2, Vector2};
use serde::{Deserialize, Serialize};

use crate::error::{DesignError, finite};

/// Which pendulum model is used (docs/CONTROL.md S1.5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModelKind {
    /// The paper as printed: hanging pendulum θ̈ = −w0²θ + T with output y = θ̇ (Cp = [0 1]).
    /// Pathological (a closed-loop eigenvalue at exactly 1); kept for fidelity.
    Paper,
    /// Hanging pendulum θ̈ = −w0²θ + T with output y = θ (Cp = [1 0]).
    Hanging,
    /// Inverted pendulum θ̈ = +w0²θ + T with output y = θ (Cp = [1 0]); the default.
    Inverted,
}

impl ModelKind {
    /// All models, in CLI order.
    pub const ALL: [ModelKind; 3] = [ModelKind::Paper, ModelKind::Hanging, ModelKind::Inverted];

    /// The CLI name.
    pub fn name(self) -> &'static str {
        match self {
            ModelKind::Paper => "paper",
            ModelKind::Hanging => "hanging",
            ModelKind::Inverted => "inverted",
        }
    }

    /// Parses a CLI name.
    pub fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.name() == s)
    }

    /// A stable number for the wire ([`crate::wire::StateSample::model`]).
    pub fn code(self) -> u32 {
        match self {
            ModelKind::Paper => 1,
            ModelKind::Hanging => 2,
            ModelKind::Inverted => 3,
        }
    }

    /// Inverse of [`ModelKind::code`].
    pub fn from_code(code: u32) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.code() == code)
    }

    /// True for the upright (unstable) pendulum.
    pub fn inverted(self) -> bool {
        matches!(self, ModelKind::Inverted)
    }

    /// Output matrix Cp.
    pub fn cp(self) -> RowVector2<f64> {
        match self {
            ModelKind::Paper => RowVector2::new(0.0, 1.0),
            ModelKind::Hanging | ModelKind::Inverted => RowVector2::new(1.0, 0.0),
        }
    }

    /// Sign of the gravity term: θ̈ = sign·w0²·θ + T (−1 hanging, +1 inverted).
    pub fn gravity_sign(self) -> f64 {
        if self.inverted() { 1.0 } else { -1.0 }
    }
}

impl std::fmt::Display for ModelKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A validated plant: model, natural frequency w0 (rad/s) and sample time Ts (s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantParams {
    /// Model variant.
    pub model: ModelKind,
    /// Natural frequency w0 = sqrt(g/l), rad/s.
    pub omega0: f64,
    /// Sample time Ts, s.
    pub ts: f64,
}

impl PlantParams {
    /// Validates w0 > 0 and Ts > 0, both finite.
    pub fn new(model: ModelKind, omega0: f64, ts: f64) -> Result<Self, DesignError> {
        if finite("omega0", omega0)? <= 0.0 {
            return Err(DesignError::NonPositiveOmega(omega0));
        }
        if finite("period", ts)? <= 0.0 {
            return Err(DesignError::NonPositivePeriod(ts));
        }
        Ok(Self { model, omega0, ts })
    }

    /// Continuous system matrix Ac = [[0, 1], [±w0², 0]].
    pub fn ac(&self) -> Matrix2<f64> {
        Matrix2::new(
            0.0,
            1.0,
            self.model.gravity_sign() * self.omega0 * self.omega0,
            0.0,
        )
    }

    /// Continuous input matrix Bc = [0, 1]ᵀ.
    pub fn bc(&self) -> Vector2<f64> {
        Vector2::new(0.0, 1.0)
    }

    /// Exact ZOH discretisation in closed form (docs/CONTROL.md S1.4): returns (Ap, Bp).
    pub fn zoh(&self) -> (Matrix2<f64>, Vector2<f64>) {
        let w = self.omega0;
        let a = w * self.ts;
        if self.model.inverted() {
            let (c, s) = (a.cosh(), a.sinh());
            (
                Matrix2::new(c, s / w, w * s, c),
                Vector2::new((c - 1.0) / (w * w), s / w),
            )
        } else {
            let (s, c) = a.sin_cos();
            (
                Matrix2::new(c, s / w, -w * s, c),
                Vector2::new((1.0 - c) / (w * w), s / w),
            )
        }
    }

    /// ZOH by the matrix exponential of [[Ac, Bc], [0, 0]]·Ts (general form, any Ac).
    pub fn zoh_expm(&self) -> (Matrix2<f64>, Vector2<f64>) {
        let ac = self.ac();
        let bc = self.bc();
        let mut m = Matrix3::zeros();
        m.fixed_view_mut::<2, 2>(0, 0).copy_from(&(ac * self.ts));
        m.fixed_view_mut::<2, 1>(0, 2).copy_from(&(bc * self.ts));
        let e = m.exp();
        (
            e.fixed_view::<2, 2>(0, 0).into_owned(),
            e.fixed_view::<2, 1>(0, 2).into_owned(),
        )
    }

    /// Right-hand side of the nonlinear plant: [θ̇, ±w0² sin θ + T].
    #[inline]
    pub fn nonlinear_rhs(&self, x: Vector2<f64>, torque: f64) -> Vector2<f64> {
        Vector2::new(
            x[1],
            self.model.gravity_sign() * self.omega0 * self.omega0 * x[0].sin() + torque,
        )
    }

    /// Advances the nonlinear plant by one period Ts with the torque held (docs/CONTROL.md S1.6):
    /// classical RK4 with `substeps` equal substeps (docs/CONTROL.md S1.6 uses 10).
    #[inline]
    pub fn rk4_period(&self, mut x: Vector2<f64>, torque: f64, substeps: usize) -> Vector2<f64> {
        let n = substeps.max(1);
        let h = self.ts / n as f64;
        for _ in 0..n {
            let k1 = self.nonlinear_rhs(x, torque);
            let k2 = self.nonlinear_rhs(x + k1 * (h / 2.0), torque);
            let k3 = self.nonlinear_rhs(x + k2 * (h / 2.0), torque);
            let k4 = self.nonlinear_rhs(x + k3 * h, torque);
            x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        }
        x
    }
}

/// RK4 substeps per period used by the product (docs/CONTROL.md S1.6).
pub const RK4_SUBSTEPS: usize = 10;

/// How the simulated plant advances between samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlantKind {
    /// x ← Ap x + Bp u (exact for the linear model).
    Linear,
    /// The sin θ plant, RK4 with [`RK4_SUBSTEPS`] substeps, torque held.
    Nonlinear,
}

impl PlantKind {
    /// CLI name.
    pub fn name(self) -> &'static str {
        match self {
            PlantKind::Linear => "linear",
            PlantKind::Nonlinear => "nonlinear",
        }
    }
}

/// A simulated plant: the state x = [θ, θ̇] and one-period updates. Allocation-free.
#[derive(Debug, Clone)]
pub struct Plant {
    params: PlantParams,
    kind: PlantKind,
    ap: Matrix2<f64>,
    bp: Vector2<f64>,
    cp: RowVector2<f64>,
    x: Vector2<f64>,
}

impl Plant {
    /// A plant at state `x0` = [θ0, θ̇0].
    pub fn new(params: PlantParams, kind: PlantKind, x0: [f64; 2]) -> Self {
        let (ap, bp) = params.zoh();
        Self {
            params,
            kind,
            ap,
            bp,
            cp: params.model.cp(),
            x: Vector2::new(x0[0], x0[1]),
        }
    }

    /// Current state [θ, θ̇].
    #[inline]
    pub fn state(&self) -> [f64; 2] {
        [self.x[0], self.x[1]]
    }

    /// Measured output y = Cp x.
    #[inline]
    pub fn output(&self) -> f64 {
        (self.cp * self.x)[0]
    }

    /// Advances one period with torque `u` held.
    #[inline]
    pub fn advance(&mut self, u: f64) {
        self.x = match self.kind {
            PlantKind::Linear => self.ap * self.x + self.bp * u,
            PlantKind::Nonlinear => self.params.rk4_period(self.x, u, RK4_SUBSTEPS),
        };
    }

    /// The plant's parameters.
    pub fn params(&self) -> &PlantParams {
        &self.params
    }
}
