//! The unconstrained GPC family (docs/CONTROL.md S3): `gpc`, `gpc-state` and `gpc-online`.

use nalgebra::{Cholesky, DMatrix, DVector, Dyn, RowVector3, Vector3};

use super::*;
use crate::design::Design;
use crate::error::DesignError;

#[derive(Debug)]
pub(super) struct Gpc {
    pub(super) ky: f64,
    pub(super) kmpc: RowVector3<f64>,
    pub(super) obs: Observer,
    pub(super) u: f64,
}

impl ControlLaw for Gpc {
    #[inline]
    fn step(&mut self, m: &Measurement) -> Actuation {
        let xa = self.obs.augmented(m.y);
        let du = self.ky * m.r - (self.kmpc * xa)[0];
        self.u += du;
        self.obs.update(m.y, self.u);
        Actuation {
            u: self.u,
            du,
            ..Default::default()
        }
    }
    fn reset(&mut self) {
        self.obs.reset();
        self.u = 0.0;
    }
    fn kind(&self) -> LawKind {
        LawKind::Gpc
    }
    fn rehearse(&mut self, m: &Measurement) {
        // the other fields are scratch, fully rewritten by every step
        rehearse_keeping!(self, m; u; observer obs);
    }
    fn resume(&mut self, m: &Measurement, u_applied: f64) {
        self.obs.resume(m.x, u_applied);
        self.u = u_applied;
    }
}

#[derive(Debug)]
pub(super) struct GpcState {
    pub(super) ky: f64,
    pub(super) kmpc: RowVector3<f64>,
    pub(super) back: Backstep,
    pub(super) x_prev: Option<[f64; 2]>,
    pub(super) u: f64,
}

impl ControlLaw for GpcState {
    #[inline]
    fn step(&mut self, m: &Measurement) -> Actuation {
        let xp = self.x_prev.unwrap_or(m.x);
        let xa = Vector3::new(m.x[0] - xp[0], m.x[1] - xp[1], m.y);
        let du = self.ky * m.r - (self.kmpc * xa)[0];
        self.x_prev = Some(m.x);
        self.u += du;
        Actuation {
            u: self.u,
            du,
            ..Default::default()
        }
    }
    fn reset(&mut self) {
        (self.x_prev, self.u) = (None, 0.0);
    }
    fn kind(&self) -> LawKind {
        LawKind::GpcState
    }
    fn rehearse(&mut self, m: &Measurement) {
        rehearse_keeping!(self, m; x_prev, u);
    }
    fn resume(&mut self, m: &Measurement, u_applied: f64) {
        (self.x_prev, self.u) = (Some(self.back.prev(m.x, u_applied)), u_applied);
    }
}

/// GPC solved on line: E = r·1 − F X̂, then H ΔU = Φᵀ E by the Cholesky factor of H.
#[derive(Debug)]
pub(super) struct GpcOnline {
    pub(super) f: DMatrix<f64>,
    pub(super) phi: DMatrix<f64>,
    pub(super) chol: Cholesky<f64, Dyn>,
    pub(super) err: DVector<f64>,
    pub(super) rhs: DVector<f64>,
    pub(super) obs: Observer,
    pub(super) u: f64,
}

impl GpcOnline {
    pub(super) fn new(d: &Design) -> Result<Self, DesignError> {
        let chol =
            d.h.clone()
                .cholesky()
                .ok_or(DesignError::SingularHessian(d.params.r))?;
        Ok(Self {
            f: d.f.clone(),
            phi: d.phi.clone(),
            chol,
            err: DVector::zeros(d.params.np),
            rhs: DVector::zeros(d.params.nc),
            obs: Observer::new(d),
            u: 0.0,
        })
    }
}

/// Free-response error r·1 − F X into `err`.
#[inline]
pub(super) fn free_error(err: &mut DVector<f64>, f: &DMatrix<f64>, r: f64, xa: &Vector3<f64>) {
    err.fill(r);
    err.gemv(-1.0, f, xa, 1.0);
}

impl ControlLaw for GpcOnline {
    #[inline]
    fn step(&mut self, m: &Measurement) -> Actuation {
        let xa = self.obs.augmented(m.y);
        free_error(&mut self.err, &self.f, m.r, &xa);
        self.rhs.gemv_tr(1.0, &self.phi, &self.err, 0.0);
        self.chol.solve_mut(&mut self.rhs);
        let du = self.rhs[0];
        self.u += du;
        self.obs.update(m.y, self.u);
        Actuation {
            u: self.u,
            du,
            ..Default::default()
        }
    }
    fn reset(&mut self) {
        self.obs.reset();
        self.u = 0.0;
    }
    fn kind(&self) -> LawKind {
        LawKind::GpcOnline
    }
    fn rehearse(&mut self, m: &Measurement) {
        // the other fields are scratch, fully rewritten by every step
        rehearse_keeping!(self, m; u; observer obs);
    }
    fn resume(&mut self, m: &Measurement, u_applied: f64) {
        self.obs.resume(m.x, u_applied);
        self.u = u_applied;
    }
}
