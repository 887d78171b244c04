//! The observer of docs/CONTROL.md S4 and the linear model stepped backwards ([`Backstep`]),
//! which every law's `resume` uses.

use nalgebra::{Matrix2, RowVector2, Vector2, Vector3};

use crate::design::Design;

/// The linear model stepped backwards with the torque held: x(k−1) = Ap⁻¹ (x(k) − Bp u), used
/// by [`ControlLaw::resume`](super::ControlLaw::resume) to reconstruct a law's past from the current measurement.
#[derive(Debug, Clone, Copy)]
pub struct Backstep {
    pub(super) ap_inv: Matrix2<f64>,
    pub(super) bp: Vector2<f64>,
    pub(super) cp: RowVector2<f64>,
}

impl Backstep {
    /// From a design's Ap, Bp, Cp (Ap is invertible: it is a matrix exponential).
    pub fn new(d: &Design) -> Self {
        Self {
            ap_inv: d.ap.try_inverse().unwrap_or_else(Matrix2::identity),
            bp: d.bp,
            cp: d.cp,
        }
    }

    /// x(k−1) from x(k), with u(k−1) = `u`.
    #[inline]
    pub fn prev(&self, x: [f64; 2], u: f64) -> [f64; 2] {
        let p = self.ap_inv * (Vector2::new(x[0], x[1]) - self.bp * u);
        [p[0], p[1]]
    }

    /// The output Cp·x.
    #[inline]
    pub fn output(&self, x: [f64; 2]) -> f64 {
        self.cp[0] * x[0] + self.cp[1] * x[1]
    }
}

/// The observer of docs/CONTROL.md S4 (prediction form on the 2-state plant).
#[derive(Debug, Clone)]
pub struct Observer {
    pub(super) ap: Matrix2<f64>,
    pub(super) bp: Vector2<f64>,
    pub(super) cp: RowVector2<f64>,
    pub(super) l: Vector2<f64>,
    pub(super) xhat: Vector2<f64>,
    pub(super) xhat_prev: Vector2<f64>,
    pub(super) back: Backstep,
}

impl Observer {
    /// An observer at x̂(0) = 0 (x̂(−1) := x̂(0)).
    pub fn new(d: &Design) -> Self {
        Self {
            ap: d.ap,
            bp: d.bp,
            cp: d.cp,
            l: d.l_ob,
            xhat: Vector2::zeros(),
            xhat_prev: Vector2::zeros(),
            back: Backstep::new(d),
        }
    }

    /// Starts the estimate at the measured state x(k) (the state sample carries θ and θ̇), with
    /// x̂(k−1) stepped back from it with the held torque `u` ([`Backstep`]), for
    /// [`ControlLaw::resume`](super::ControlLaw::resume).
    pub fn resume(&mut self, x: [f64; 2], u: f64) {
        let p = self.back.prev(x, u);
        self.xhat = Vector2::new(x[0], x[1]);
        self.xhat_prev = Vector2::new(p[0], p[1]);
    }

    /// X̂(k) = [x̂(k) − x̂(k−1); y(k)].
    #[inline]
    pub fn augmented(&self, y: f64) -> Vector3<f64> {
        let dx = self.xhat - self.xhat_prev;
        Vector3::new(dx[0], dx[1], y)
    }

    /// x̂(k+1) = Ap x̂(k) + Bp u(k) + L (y(k) − Cp x̂(k)).
    #[inline]
    pub fn update(&mut self, y: f64, u: f64) {
        let innov = y - (self.cp * self.xhat)[0];
        let next = self.ap * self.xhat + self.bp * u + self.l * innov;
        self.xhat_prev = self.xhat;
        self.xhat = next;
    }

    /// Back to x̂ = 0.
    pub fn reset(&mut self) {
        self.xhat = Vector2::zeros();
        self.xhat_prev = Vector2::zeros();
    }

    /// The observer's state (x̂(k), x̂(k−1)), for [`ControlLaw::rehearse`](super::ControlLaw::rehearse).
    #[inline]
    pub fn save(&self) -> [Vector2<f64>; 2] {
        [self.xhat, self.xhat_prev]
    }

    /// Restores a state taken by [`Observer::save`].
    #[inline]
    pub fn restore(&mut self, s: [Vector2<f64>; 2]) {
        [self.xhat, self.xhat_prev] = s;
    }

    /// The current estimate x̂(k).
    pub fn estimate(&self) -> [f64; 2] {
        [self.xhat[0], self.xhat[1]]
    }
}
