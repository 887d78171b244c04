//! The predictive-PID family (docs/CONTROL.md S5): `ppid`, `ppid-eq` and `ppid-bank`.

use nalgebra::{RowVector3, Vector3};

use super::*;
use crate::design::{Design, c_a_pow};

#[derive(Debug)]
pub(super) struct Ppid {
    pub(super) beta: [f64; 3],
    pub(super) back: Backstep,
    pub(super) e1: f64,
    pub(super) e2: f64,
    pub(super) u: f64,
}

impl ControlLaw for Ppid {
    #[inline]
    fn step(&mut self, m: &Measurement) -> Actuation {
        let e = m.r - m.y;
        let du = self.beta[0] * e + self.beta[1] * self.e1 + self.beta[2] * self.e2;
        self.e2 = self.e1;
        self.e1 = e;
        self.u += du;
        Actuation {
            u: self.u,
            du,
            ..Default::default()
        }
    }
    fn reset(&mut self) {
        (self.e1, self.e2, self.u) = (0.0, 0.0, 0.0);
    }
    fn kind(&self) -> LawKind {
        LawKind::Ppid
    }
    fn rehearse(&mut self, m: &Measurement) {
        rehearse_keeping!(self, m; e1, e2, u);
    }
    fn resume(&mut self, m: &Measurement, u_applied: f64) {
        let x1 = self.back.prev(m.x, u_applied);
        let x2 = self.back.prev(x1, u_applied);
        self.e1 = m.r - self.back.output(x1);
        self.e2 = m.r - self.back.output(x2);
        self.u = u_applied;
    }
}

#[derive(Debug)]
pub(super) struct PpidEq {
    pub(super) beta: [f64; 3],
    pub(super) back: Backstep,
    pub(super) gamma: f64,
    pub(super) y1: f64,
    pub(super) y2: f64,
    pub(super) du1: f64,
    pub(super) u: f64,
    pub(super) started: bool,
}

impl ControlLaw for PpidEq {
    #[inline]
    fn step(&mut self, m: &Measurement) -> Actuation {
        if !self.started {
            (self.y1, self.y2, self.started) = (m.y, m.y, true);
        }
        let du = self.beta[0] * (m.r - m.y)
            + self.beta[1] * (m.r - self.y1)
            + self.beta[2] * (m.r - self.y2)
            + self.gamma * self.du1;
        self.y2 = self.y1;
        self.y1 = m.y;
        self.du1 = du;
        self.u += du;
        Actuation {
            u: self.u,
            du,
            ..Default::default()
        }
    }
    fn reset(&mut self) {
        (self.y1, self.y2, self.du1, self.u, self.started) = (0.0, 0.0, 0.0, 0.0, false);
    }
    fn kind(&self) -> LawKind {
        LawKind::PpidEq
    }
    fn rehearse(&mut self, m: &Measurement) {
        rehearse_keeping!(self, m; y1, y2, du1, u, started);
    }
    fn resume(&mut self, m: &Measurement, u_applied: f64) {
        let x1 = self.back.prev(m.x, u_applied);
        let x2 = self.back.prev(x1, u_applied);
        (self.y1, self.y2) = (self.back.output(x1), self.back.output(x2));
        // u(k−1) = u(k−2) = u_applied: no increment in the reconstructed past
        (self.du1, self.u, self.started) = (0.0, u_applied, true);
    }
}

/// The bank Σ_{i=0..M} Σ_d β_d ê(k+i−d) collapsed to its coefficients (exact, constant cost):
/// measured errors e(k), e(k−1), e(k−2) weigh `cm`; the predicted errors r − C Aʲ X(k), j ≥ 1,
/// add `cr`·r − `w`·X(k).
#[derive(Debug)]
pub(super) struct PpidBank {
    pub(super) cm: [f64; 3],
    pub(super) cr: f64,
    pub(super) w: RowVector3<f64>,
    pub(super) back: Backstep,
    pub(super) e1: f64,
    pub(super) e2: f64,
    pub(super) x_prev: Option<[f64; 2]>,
    pub(super) u: f64,
}

impl PpidBank {
    pub(super) fn new(d: &Design) -> Self {
        let a_inv = d.a_inv();
        let m = d.bank_m as i64;
        let beta = d.bank_beta;
        let mut cm = [0.0; 3];
        let mut cr = 0.0;
        let mut w = RowVector3::zeros();
        for j in -2..=m {
            // c_j = Σ_{d: 0 ≤ j + d ≤ M} β_d
            let cj: f64 = (0..3i64)
                .filter(|dd| (0..=m).contains(&(j + dd)))
                .map(|dd| beta[dd as usize])
                .sum();
            if j <= 0 {
                cm[(-j) as usize] += cj;
            } else {
                cr += cj;
                w += c_a_pow(&d.c, &d.a, &a_inv, j) * cj;
            }
        }
        Self {
            cm,
            cr,
            w,
            back: Backstep::new(d),
            e1: 0.0,
            e2: 0.0,
            x_prev: None,
            u: 0.0,
        }
    }
}

impl ControlLaw for PpidBank {
    #[inline]
    fn step(&mut self, m: &Measurement) -> Actuation {
        let xp = self.x_prev.unwrap_or(m.x);
        let xa = Vector3::new(m.x[0] - xp[0], m.x[1] - xp[1], m.y);
        let e = m.r - m.y;
        let du = self.cm[0] * e + self.cm[1] * self.e1 + self.cm[2] * self.e2 + self.cr * m.r
            - (self.w * xa)[0];
        self.e2 = self.e1;
        self.e1 = e;
        self.x_prev = Some(m.x);
        self.u += du;
        Actuation {
            u: self.u,
            du,
            ..Default::default()
        }
    }
    fn reset(&mut self) {
        (self.e1, self.e2, self.x_prev, self.u) = (0.0, 0.0, None, 0.0);
    }
    fn kind(&self) -> LawKind {
        LawKind::PpidBank
    }
    fn rehearse(&mut self, m: &Measurement) {
        rehearse_keeping!(self, m; e1, e2, x_prev, u);
    }
    fn resume(&mut self, m: &Measurement, u_applied: f64) {
        let x1 = self.back.prev(m.x, u_applied);
        let x2 = self.back.prev(x1, u_applied);
        self.e1 = m.r - self.back.output(x1);
        self.e2 = m.r - self.back.output(x2);
        (self.x_prev, self.u) = (Some(x1), u_applied);
    }
}
