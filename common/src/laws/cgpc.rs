//! Constrained GPC (docs/CONTROL.md S6): `cgpc`, the Hildreth QP on line.

use nalgebra::{DMatrix, DVector};

use super::gpc::free_error;
use super::*;
use crate::design::Design;
use crate::error::DesignError;
use crate::qp::Hildreth;

/// Constrained GPC (docs/CONTROL.md S6) on the observer state.
#[derive(Debug)]
pub(super) struct Cgpc {
    pub(super) f: DMatrix<f64>,
    pub(super) phi: DMatrix<f64>,
    pub(super) qp: Hildreth,
    pub(super) limits: Limits,
    pub(super) nc: usize,
    pub(super) err: DVector<f64>,
    pub(super) lin: DVector<f64>,
    pub(super) gam: DVector<f64>,
    pub(super) du_vec: DVector<f64>,
    pub(super) obs: Observer,
    pub(super) u: f64,
}

impl Cgpc {
    pub(super) fn new(d: &Design, cfg: &LawConfig) -> Result<Self, DesignError> {
        let nc = d.params.nc;
        let e = &d.h * 2.0;
        // Mc = [T; −T; I; −I], T lower-triangular ones
        let mc = DMatrix::from_fn(4 * nc, nc, |i, j| {
            let (blk, row) = (i / nc, i % nc);
            match blk {
                0 => f64::from(u8::from(j <= row)),
                1 => -f64::from(u8::from(j <= row)),
                2 => f64::from(u8::from(j == row)),
                _ => -f64::from(u8::from(j == row)),
            }
        });
        Ok(Self {
            f: d.f.clone(),
            phi: d.phi.clone(),
            qp: Hildreth::new(&e, mc, cfg.qp)?,
            limits: cfg.limits,
            nc,
            err: DVector::zeros(d.params.np),
            lin: DVector::zeros(nc),
            gam: DVector::zeros(4 * nc),
            du_vec: DVector::zeros(nc),
            obs: Observer::new(d),
            u: 0.0,
        })
    }
}

impl ControlLaw for Cgpc {
    #[inline]
    fn step(&mut self, m: &Measurement) -> Actuation {
        let xa = self.obs.augmented(m.y);
        free_error(&mut self.err, &self.f, m.r, &xa);
        // f = −2 Φᵀ (r·1 − F X̂)
        self.lin.gemv_tr(-2.0, &self.phi, &self.err, 0.0);
        let (lim, nc, up) = (self.limits, self.nc, self.u);
        for i in 0..nc {
            self.gam[i] = lim.umax - up;
            self.gam[nc + i] = -lim.umin + up;
            self.gam[2 * nc + i] = lim.dumax;
            self.gam[3 * nc + i] = -lim.dumin;
        }
        let stats = self.qp.solve(&self.lin, &self.gam, &mut self.du_vec);
        let du0 = self.du_vec[0].clamp(lim.dumin, lim.dumax);
        self.u = (up + du0).clamp(lim.umin, lim.umax);
        let du = self.u - up;
        self.obs.update(m.y, self.u);
        Actuation {
            u: self.u,
            du,
            qp_sweeps: stats.sweeps,
            qp_limit_hit: stats.limit_hit,
        }
    }
    fn reset(&mut self) {
        self.obs.reset();
        self.u = 0.0;
    }
    fn kind(&self) -> LawKind {
        LawKind::Cgpc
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
