//! Hildreth's quadratic-programming procedure (Wang 2009, `QPhild`; docs/CONTROL.md S6.3).
//!
//! Solves min ½ xᵀE x + fᵀx subject to Mc x ≤ γ with E symmetric positive definite, by
//! coordinate ascent on the dual. Everything that depends only on E and Mc (E⁻¹, P = Mc E⁻¹ Mcᵀ,
//! E⁻¹Mcᵀ) is computed once in [`Hildreth::new`]; [`Hildreth::solve`] allocates nothing.

use nalgebra::{DMatrix, DVector};

use crate::error::DesignError;

/// Stopping rule of the Hildreth sweeps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpSettings {
    /// Maximum number of sweeps over all constraints (Wang: 38; the vectors: 2000).
    pub max_iter: u32,
    /// Stop when ‖λ − λ_previous‖² < tol after a sweep (Wang: 1e-7; the vectors: 1e-20).
    pub tol: f64,
}

impl QpSettings {
    /// The product's default: the reference vectors' settings (2000 sweeps, 1e-20), which reach
    /// the exact optimum to ~1e-12 on the paper's problem; lower them to bound worst-case cost.
    pub const DEFAULT: QpSettings = QpSettings {
        max_iter: 2000,
        tol: 1e-20,
    };

    /// Validates max_iter ≥ 1 and tol > 0.
    pub fn new(max_iter: u32, tol: f64) -> Result<Self, DesignError> {
        if max_iter == 0 {
            return Err(DesignError::QpMaxIter);
        }
        if !(tol.is_finite() && tol > 0.0) {
            return Err(DesignError::QpTol(tol));
        }
        Ok(Self { max_iter, tol })
    }
}

impl Default for QpSettings {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// What one solve did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct QpStats {
    /// Dual sweeps performed (0 when the unconstrained optimum was feasible).
    pub sweeps: u32,
    /// The sweeps stopped at `max_iter` without meeting the tolerance.
    pub limit_hit: bool,
    /// Constraints with λ > 0 at the end (active set size).
    pub active: u32,
}

/// A Hildreth solver for a fixed E and Mc; γ and f change per solve.
#[derive(Debug, Clone)]
pub struct Hildreth {
    settings: QpSettings,
    e_inv: DMatrix<f64>,
    mc: DMatrix<f64>,
    p: DMatrix<f64>,
    e_inv_mct: DMatrix<f64>,
    x0: DVector<f64>,
    d: DVector<f64>,
    lambda: DVector<f64>,
}

impl Hildreth {
    /// Precomputes the dual for E (n×n, SPD) and Mc (m×n).
    pub fn new(
        e: &DMatrix<f64>,
        mc: DMatrix<f64>,
        settings: QpSettings,
    ) -> Result<Self, DesignError> {
        let n = e.nrows();
        let chol = e
            .clone()
            .cholesky()
            .ok_or(DesignError::SingularHessian(0.0))?;
        let e_inv = chol.inverse();
        let e_inv_mct = &e_inv * mc.transpose();
        let p = &mc * &e_inv_mct;
        let m = mc.nrows();
        Ok(Self {
            settings,
            e_inv,
            mc,
            p,
            e_inv_mct,
            x0: DVector::zeros(n),
            d: DVector::zeros(m),
            lambda: DVector::zeros(m),
        })
    }

    /// Number of constraints m.
    pub fn constraints(&self) -> usize {
        self.mc.nrows()
    }

    /// The multipliers λ of the last solve.
    pub fn lambda(&self) -> &DVector<f64> {
        &self.lambda
    }

    /// Solves for `f` (n) and `gamma` (m) into `x` (n). Allocation-free.
    pub fn solve(
        &mut self,
        f: &DVector<f64>,
        gamma: &DVector<f64>,
        x: &mut DVector<f64>,
    ) -> QpStats {
        // x0 = −E⁻¹ f, the unconstrained optimum
        self.x0.gemv(-1.0, &self.e_inv, f, 0.0);
        // d = Mc E⁻¹ f + γ = γ − Mc x0; d_i < 0 ⇔ constraint i violated by x0
        self.d.copy_from(gamma);
        self.d.gemv(-1.0, &self.mc, &self.x0, 1.0);
        self.lambda.fill(0.0);
        if self.d.iter().all(|&di| di >= 0.0) {
            x.copy_from(&self.x0);
            return QpStats::default();
        }
        let m = self.d.len();
        let mut sweeps = 0;
        let mut converged = false;
        while sweeps < self.settings.max_iter {
            sweeps += 1;
            let mut change = 0.0;
            for i in 0..m {
                let pii = self.p[(i, i)];
                let mut w = self.d[i];
                for j in 0..m {
                    if j != i {
                        w += self.p[(i, j)] * self.lambda[j];
                    }
                }
                let new = (-w / pii).max(0.0);
                let delta = new - self.lambda[i];
                change += delta * delta;
                self.lambda[i] = new;
            }
            if change < self.settings.tol {
                converged = true;
                break;
            }
        }
        x.copy_from(&self.x0);
        x.gemv(-1.0, &self.e_inv_mct, &self.lambda, 1.0);
        let active = self.lambda.iter().filter(|&&l| l > 0.0).count() as u32;
        QpStats {
            sweeps,
            limit_hit: !converged,
            active,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn feasible_unconstrained_optimum_needs_no_sweep() {
        let e = DMatrix::from_row_slice(2, 2, &[2.0, 0.0, 0.0, 2.0]);
        let mc = DMatrix::from_row_slice(1, 2, &[1.0, 1.0]);
        let mut q = Hildreth::new(&e, mc, QpSettings::DEFAULT).unwrap();
        let f = DVector::from_vec(vec![-1.0, -1.0]);
        let mut x = DVector::zeros(2);
        let s = q.solve(&f, &DVector::from_vec(vec![10.0]), &mut x);
        assert_eq!(s.sweeps, 0);
        assert!((x[0] - 0.5).abs() < 1e-15 && (x[1] - 0.5).abs() < 1e-15);
        // now the constraint x0 + x1 <= 0.5 binds: optimum (0.25, 0.25)
        let s = q.solve(&f, &DVector::from_vec(vec![0.5]), &mut x);
        assert!(s.sweeps >= 1 && !s.limit_hit && s.active == 1);
        assert!(
            (x[0] - 0.25).abs() < 1e-12 && (x[1] - 0.25).abs() < 1e-12,
            "{x}"
        );
    }
}
