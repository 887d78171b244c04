//! Typed errors for every parameter the control core validates.
//!
//! Each variant names the bad value and says why it is bad, so a command-line front end can print
//! it as a one-line error.

use thiserror::Error;

/// A design or run parameter that the control core refuses.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum DesignError {
    /// A number that must be finite is NaN or infinite.
    #[error("{name} = {value} is not a finite number")]
    NonFinite {
        /// Parameter name as the user knows it.
        name: &'static str,
        /// The offending value.
        value: f64,
    },
    /// A number outside the range the model and the laws can represent.
    #[error("{name} = {value} is outside [-{max}, {max}] {unit}")]
    OutOfRange {
        /// Parameter name as the user knows it.
        name: &'static str,
        /// The offending value.
        value: f64,
        /// The largest magnitude accepted.
        max: f64,
        /// Its unit.
        unit: &'static str,
    },
    /// The control horizon is zero.
    #[error("control horizon Nc = 0: it must be at least 1")]
    NcZero,
    /// The prediction horizon is shorter than the control horizon.
    #[error(
        "prediction horizon Np = {np} is shorter than the control horizon Nc = {nc}: need Np >= Nc"
    )]
    NpLessThanNc {
        /// Prediction horizon.
        np: usize,
        /// Control horizon.
        nc: usize,
    },
    /// A horizon is longer than the design accepts ([`crate::design::MAX_NP`],
    /// [`crate::design::MAX_NC`]).
    #[error("{name} = {value} is too long: at most {max} (the matrices grow with it)")]
    HorizonTooLong {
        /// "prediction horizon Np" or "control horizon Nc".
        name: &'static str,
        /// The offending value.
        value: usize,
        /// The largest accepted.
        max: usize,
    },
    /// The closed loop of the chosen law on the linear model is not stable.
    #[error(
        "law {law}: the closed loop on the linear model is NOT stable (spectral radius {radius:.4} >= 1){hint}; pass --allow-unstable to run it anyway"
    )]
    UnstableLoop {
        /// Law name.
        law: &'static str,
        /// Largest |z| of the closed loop's eigenvalues.
        radius: f64,
        /// What to change (may be empty).
        hint: String,
    },
    /// The move-suppression weight is negative.
    #[error("weight r = {0} is negative: it must be >= 0")]
    NegativeWeight(f64),
    /// H = ΦᵀΦ + rI is not positive definite (r = 0 with a rank-deficient Φ).
    #[error("H = PhiᵀPhi + r·I is singular with r = {0}: raise r above 0")]
    SingularHessian(f64),
    /// The sample period is zero or negative.
    #[error("sample period Ts = {0} s is not positive")]
    NonPositivePeriod(f64),
    /// The pendulum's natural frequency is zero or negative.
    #[error("omega0 = {0} rad/s is not positive")]
    NonPositiveOmega(f64),
    /// The torque limits are empty or inverted.
    #[error("torque limits u-min = {umin} >= u-max = {umax}: need u-min < u-max")]
    TorqueLimits {
        /// Lower limit.
        umin: f64,
        /// Upper limit.
        umax: f64,
    },
    /// The lower rate limit would forbid any decrease.
    #[error("du-min = {0} is not negative: the lower rate limit must be < 0")]
    RateMin(f64),
    /// The upper rate limit would forbid any increase.
    #[error("du-max = {0} is not positive: the upper rate limit must be > 0")]
    RateMax(f64),
    /// An observer pole is outside the unit circle and the user did not ask for it.
    #[error(
        "observer pole {re}{im:+}j (|z| = {modulus:.4}) is outside the unit circle: the observer \
         would diverge (allow it explicitly to use it anyway)"
    )]
    UnstableObserverPole {
        /// Real part.
        re: f64,
        /// Imaginary part.
        im: f64,
        /// Modulus |z|.
        modulus: f64,
    },
    /// Explicit observer poles that are not a real pair or a complex-conjugate pair.
    #[error("observer poles {0}: give two real poles or one complex-conjugate pair")]
    ObserverPoles(String),
    /// The plant is not observable from its output, so no observer gain exists.
    #[error("the plant is not observable from y = Cp·x (det O = {0}): no observer gain exists")]
    Unobservable(f64),
    /// Γ_M of the predictive PID gain match is singular.
    #[error("Gamma_M for M = {0} is singular: no PID gains match the GPC gain")]
    SingularGamma(usize),
    /// The QP iteration limit is zero.
    #[error("qp-max-iter = 0: the QP needs at least one sweep")]
    QpMaxIter,
    /// The QP tolerance is not positive.
    #[error("qp-tol = {0} is not positive")]
    QpTol(f64),
    /// A scenario parameter is out of range.
    #[error("scenario {name} = {value}: {why}")]
    Scenario {
        /// Parameter name.
        name: &'static str,
        /// Offending value.
        value: f64,
        /// Why it is refused.
        why: &'static str,
    },
}

/// Returns `NonFinite` unless `value` is finite, and `OutOfRange` unless |value| ≤ `max`.
pub fn within(
    name: &'static str,
    value: f64,
    max: f64,
    unit: &'static str,
) -> Result<f64, DesignError> {
    let v = finite(name, value)?;
    if v.abs() <= max {
        Ok(v)
    } else {
        Err(DesignError::OutOfRange {
            name,
            value,
            max,
            unit,
        })
    }
}

/// Returns `NonFinite` unless `value` is finite.
pub fn finite(name: &'static str, value: f64) -> Result<f64, DesignError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(DesignError::NonFinite { name, value })
    }
}
