//! Every control law of the paper behind one interface (docs/CONTROL.md S3–S6).
//!
//! A law is built once from a [`Design`] with [`build`] and then stepped with one
//! [`Measurement`] per sample. `step` allocates nothing, never panics on finite input, and does
//! only the arithmetic the law needs: all gains are precomputed. Adding a law is one struct, one
//! [`LawKind`] arm (with its arms in [`LawKind::family`], [`LawKind::constrained`] and
//! [`LawKind::solves_online`]) and one arm in [`build`]; the processes and the analysis
//! (`pendulum-analyze`) never look at law names.

use serde::{Deserialize, Serialize};

use crate::design::Design;
use crate::error::{DesignError, finite};
use crate::qp::QpSettings;

/// The laws the product implements (CLI names in [`LawKind::name`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LawKind {
    /// Predictive PID, paper eq. 32–33 (M = 0 gains, measured errors).
    Ppid,
    /// Exact GPC equivalent in PID form (β of M = 0 plus γ·Δu(k−1)).
    PpidEq,
    /// Bank of M = Np predictive PIDs on model-predicted errors.
    PpidBank,
    /// Unconstrained GPC with the precomputed gain on the observer state.
    Gpc,
    /// Unconstrained GPC with the precomputed gain on the measured state.
    GpcState,
    /// Unconstrained GPC solved on line each sample (Cholesky of H computed once).
    GpcOnline,
    /// Constrained GPC: Hildreth QP with amplitude and rate limits, observer state.
    Cgpc,
}

impl LawKind {
    /// All laws in the order reports list them.
    pub const ALL: [LawKind; 7] = [
        LawKind::Ppid,
        LawKind::PpidEq,
        LawKind::PpidBank,
        LawKind::Gpc,
        LawKind::GpcState,
        LawKind::GpcOnline,
        LawKind::Cgpc,
    ];

    /// CLI name.
    pub fn name(self) -> &'static str {
        match self {
            LawKind::Ppid => "ppid",
            LawKind::PpidEq => "ppid-eq",
            LawKind::PpidBank => "ppid-bank",
            LawKind::Gpc => "gpc",
            LawKind::GpcState => "gpc-state",
            LawKind::GpcOnline => "gpc-online",
            LawKind::Cgpc => "cgpc",
        }
    }

    /// One line on what the law is (the CLI's help for its name).
    pub fn summary(self) -> &'static str {
        match self {
            LawKind::Ppid => "Predictive PID of the paper (eq. 32–33), gains matched at M = 0",
            LawKind::PpidEq => "Exact GPC equivalent in PID form (β plus γ·Δu(k−1))",
            LawKind::PpidBank => "Bank of M + 1 predictive PIDs on model-predicted errors (M = Np)",
            LawKind::Gpc => "Unconstrained GPC, precomputed gain, observer state",
            LawKind::GpcState => "Unconstrained GPC, precomputed gain, measured state",
            LawKind::GpcOnline => {
                "Unconstrained GPC solved on line each sample (Cholesky of H once)"
            }
            LawKind::Cgpc => "Constrained GPC: Hildreth QP with amplitude and rate limits",
        }
    }

    /// Parses a CLI name.
    pub fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|l| l.name() == s)
    }

    /// A stable number for logs and the wire.
    pub fn code(self) -> u32 {
        Self::ALL.iter().position(|&l| l == self).unwrap_or(0) as u32 + 1
    }

    /// The family the law belongs to: a predictive PID (`Pid`, whatever its gains) or a GPC
    /// (`Gpc`: the receding-horizon optimisation of docs/CONTROL.md S5–S6, in any form).
    /// `ppid-eq` is `Pid`: it is the GPC's equivalent written and run as a PID.
    pub fn family(self) -> LawFamily {
        match self {
            LawKind::Ppid | LawKind::PpidEq | LawKind::PpidBank => LawFamily::Pid,
            LawKind::Gpc | LawKind::GpcState | LawKind::GpcOnline | LawKind::Cgpc => LawFamily::Gpc,
        }
    }

    /// The law enforces amplitude and rate limits with a QP (its step's cost depends on how
    /// many constraints are active; its runs report QP sweeps).
    pub fn constrained(self) -> bool {
        match self {
            LawKind::Cgpc => true,
            LawKind::Ppid
            | LawKind::PpidEq
            | LawKind::PpidBank
            | LawKind::Gpc
            | LawKind::GpcState
            | LawKind::GpcOnline => false,
        }
    }

    /// The law solves its optimisation on line each sample (its step's cost grows with the
    /// horizons Np, Nc) rather than applying gains precomputed by the design (constant cost).
    pub fn solves_online(self) -> bool {
        match self {
            LawKind::GpcOnline | LawKind::Cgpc => true,
            LawKind::Ppid
            | LawKind::PpidEq
            | LawKind::PpidBank
            | LawKind::Gpc
            | LawKind::GpcState => false,
        }
    }
}

/// The two families of laws of the paper ([`LawKind::family`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LawFamily {
    /// Predictive PID laws (a PID's three gains on errors, measured or predicted).
    Pid,
    /// Generalised predictive control (receding-horizon optimisation, with or without limits).
    Gpc,
}

impl LawFamily {
    /// All families, in report order.
    pub const ALL: [LawFamily; 2] = [LawFamily::Pid, LawFamily::Gpc];

    /// CLI name (`pid`, `gpc`).
    pub fn name(self) -> &'static str {
        match self {
            LawFamily::Pid => "pid",
            LawFamily::Gpc => "gpc",
        }
    }

    /// Parses a CLI name.
    pub fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|f| f.name() == s)
    }
}

impl std::fmt::Display for LawFamily {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::fmt::Display for LawKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Amplitude and rate limits of `cgpc` (docs/CONTROL.md S6.2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct Limits {
    /// Lower torque limit.
    pub umin: f64,
    /// Upper torque limit.
    pub umax: f64,
    /// Lower limit of Δu (< 0).
    pub dumin: f64,
    /// Upper limit of Δu (> 0).
    pub dumax: f64,
}

impl Limits {
    /// The reference vectors' limits: |u| ≤ 8, |Δu| ≤ 0.4.
    pub const VECTORS: Limits = Limits {
        umin: -8.0,
        umax: 8.0,
        dumin: -0.4,
        dumax: 0.4,
    };

    /// Validates umin < umax, Δumin < 0 < Δumax, all finite.
    pub fn new(umin: f64, umax: f64, dumin: f64, dumax: f64) -> Result<Self, DesignError> {
        finite("u-min", umin)?;
        finite("u-max", umax)?;
        finite("du-min", dumin)?;
        finite("du-max", dumax)?;
        if umin >= umax {
            return Err(DesignError::TorqueLimits { umin, umax });
        }
        if dumin >= 0.0 {
            return Err(DesignError::RateMin(dumin));
        }
        if dumax <= 0.0 {
            return Err(DesignError::RateMax(dumax));
        }
        Ok(Self {
            umin,
            umax,
            dumin,
            dumax,
        })
    }
}

impl Default for Limits {
    fn default() -> Self {
        Self::VECTORS
    }
}

/// Options a law may need beyond the design.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LawConfig {
    /// Limits (used by `cgpc`).
    pub limits: Limits,
    /// QP stopping rule (used by `cgpc`).
    pub qp: QpSettings,
}

/// One sample delivered to a law at time k.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// Reference r(k).
    pub r: f64,
    /// Measured output y(k) = Cp x(k).
    pub y: f64,
    /// Measured state x(k) = [θ, θ̇] (used by full-state laws only).
    pub x: [f64; 2],
}

/// What a law decided at time k.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Actuation {
    /// Torque u(k).
    pub u: f64,
    /// Δu(k) = u(k) − u(k−1).
    pub du: f64,
    /// QP sweeps this sample (0 without a QP).
    pub qp_sweeps: u32,
    /// The QP hit its iteration limit this sample.
    pub qp_limit_hit: bool,
}

/// The interface of every law.
/// The body of a [`ControlLaw::rehearse`]: saves the fields `step` carries from one sample to
/// the next (Copy values; `observer FIELD` also saves and restores that observer through its
/// `save`/`restore`), runs `step` (its result kept from the optimiser by `black_box`), and puts
/// them back, so that the next `step` returns bit for bit what it would have returned without
/// the rehearsal (`common/tests/identities.rs` checks every law). Every field `step` does not
/// rewrite from scratch must be listed.
macro_rules! rehearse_keeping {
    ($law:ident, $m:ident; $($field:ident),+ $(; observer $obs:ident)?) => {{
        $(let observed = $law.$obs.save();)?
        let saved = ($($law.$field,)+);
        std::hint::black_box($law.step($m));
        ($($law.$field,)+) = saved;
        $($law.$obs.restore(observed);)?
    }};
}

pub trait ControlLaw: Send + std::fmt::Debug {
    /// Computes u(k) from one measurement and advances the law's internal state (its observer,
    /// its error history) to k + 1. Allocation-free.
    fn step(&mut self, m: &Measurement) -> Actuation;
    /// Returns to the state before the first sample (u(−1) = 0, observer at 0).
    fn reset(&mut self);
    /// Which law this is.
    fn kind(&self) -> LawKind;
    /// Runs the whole computation of [`ControlLaw::step`] for `m` and then puts the law's
    /// state back exactly as it was: the next `step` returns bit for bit what it would have
    /// returned without this call. Its only purpose is to bring the law's code, gains and
    /// state into the caches and TLB shortly before a real sample is due (the controller
    /// process does it on the plant's rehearsal, see `FLAG_REHEARSAL`). Allocation-free.
    ///
    /// The default does nothing, so a law that does not implement it is simply not warmed.
    /// Implement it by saving the fields `step` carries from one sample to the next, calling
    /// `step`, and restoring them: the laws here do it with `rehearse_keeping!`.
    fn rehearse(&mut self, m: &Measurement) {
        let _ = m;
    }
    /// Prepares the law to take over a plant that is already running (bumpless transfer),
    /// instead of starting from rest: `m` is the current measurement and `u_applied` the torque
    /// the plant applied over the previous period. Afterwards the law behaves as if it had been
    /// in the loop all along with the torque held at `u_applied`: its integrator holds
    /// `u_applied`, and the past it needs (errors, previous states, the observer's estimate) is
    /// reconstructed from the measured state by stepping the linear model back with that torque
    /// ([`Backstep`]). The next `step(m)` then returns `u_applied` plus the increment the law
    /// would compute in steady operation, not a jump from zero. Allocation-free. Every law must
    /// implement it (there is no default): a law that forgets it would kick the plant.
    fn resume(&mut self, m: &Measurement, u_applied: f64);
}

mod cgpc;
mod gpc;
mod observer;
mod ppid;

use cgpc::Cgpc;
use gpc::{Gpc, GpcOnline, GpcState};
pub use observer::{Backstep, Observer};
use ppid::{Ppid, PpidBank, PpidEq};

/// Builds `kind` from `design` (all gains precomputed here, off the real-time path).
pub fn build(
    kind: LawKind,
    design: &Design,
    cfg: &LawConfig,
) -> Result<Box<dyn ControlLaw>, DesignError> {
    let beta = [design.pid_beta[0], design.pid_beta[1], design.pid_beta[2]];
    Ok(match kind {
        LawKind::Ppid => Box::new(Ppid {
            beta,
            back: Backstep::new(design),
            e1: 0.0,
            e2: 0.0,
            u: 0.0,
        }),
        LawKind::PpidEq => Box::new(PpidEq {
            beta,
            back: Backstep::new(design),
            gamma: design.gamma_eq,
            y1: 0.0,
            y2: 0.0,
            du1: 0.0,
            u: 0.0,
            started: false,
        }),
        LawKind::PpidBank => Box::new(PpidBank::new(design)),
        LawKind::Gpc => Box::new(Gpc {
            ky: design.ky,
            kmpc: design.kmpc,
            obs: Observer::new(design),
            u: 0.0,
        }),
        LawKind::GpcState => Box::new(GpcState {
            ky: design.ky,
            kmpc: design.kmpc,
            back: Backstep::new(design),
            x_prev: None,
            u: 0.0,
        }),
        LawKind::GpcOnline => Box::new(GpcOnline::new(design)?),
        LawKind::Cgpc => Box::new(Cgpc::new(design, cfg)?),
    })
}

/// Checks a measurement before it reaches a law (non-finite values are refused upstream).
pub fn check_measurement(m: &Measurement) -> Result<(), DesignError> {
    finite("r", m.r)?;
    finite("y", m.y)?;
    finite("theta", m.x[0])?;
    finite("theta_dot", m.x[1])?;
    Ok(())
}

/// The spectral radius (largest |z| of the eigenvalues) of the closed loop of law `kind` with
/// the *linear* model of `design` (r = 0; below 1: the loop is stable). Each law's loop:
///
/// - `ppid`: the plant with the velocity-form PID, state [x(k), u(k−1), e(k−1), e(k−2)]
///   ([`Design::ppid_closed_loop_eigenvalues`]);
/// - `ppid-eq`, `gpc-state`: the state feedback A − B·Kmpc on the augmented state [Δx, y]
///   ([`Design::closed_loop_eigenvalues`]; `ppid-eq` equals `gpc-state` from rest);
/// - `gpc`, `gpc-online`, `cgpc`: the same with the observer, whose poles join the closed
///   loop's (separation principle); for `cgpc` this is the loop while no constraint is
///   active, i.e. near the equilibrium;
/// - `ppid-bank`: the plant with the collapsed bank, state [x(k), x(k−1), u(k−1), e(k−1),
///   e(k−2)].
pub fn closed_loop_radius(kind: LawKind, design: &Design) -> f64 {
    let max = |z: &[nalgebra::Complex<f64>]| z.iter().map(|c| c.norm()).fold(0.0, f64::max);
    match kind {
        LawKind::Ppid => max(&design.ppid_closed_loop_eigenvalues),
        LawKind::PpidEq | LawKind::GpcState => max(&design.closed_loop_eigenvalues),
        LawKind::Gpc | LawKind::GpcOnline | LawKind::Cgpc => {
            max(&design.closed_loop_eigenvalues).max(max(&design.observer_poles))
        }
        LawKind::PpidBank => {
            let b = PpidBank::new(design);
            let (ap, bp, cp) = (design.ap, design.bp, design.cp);
            // u(k) = u(k−1) + du(k) as a row over z = [x0, x1, xp0, xp1, u1, e1, e2]
            let mut u_row = nalgebra::RowSVector::<f64, 7>::zeros();
            for j in 0..2 {
                u_row[j] = -b.cm[0] * cp[j] - b.w[j] - b.w[2] * cp[j];
                u_row[2 + j] = b.w[j];
            }
            u_row[4] = 1.0;
            u_row[5] = b.cm[1];
            u_row[6] = b.cm[2];
            let mut m = nalgebra::SMatrix::<f64, 7, 7>::zeros();
            for i in 0..2 {
                for j in 0..2 {
                    m[(i, j)] = ap[(i, j)];
                }
                for j in 0..7 {
                    m[(i, j)] += bp[i] * u_row[j];
                }
                m[(2 + i, i)] = 1.0;
            }
            m.set_row(4, &u_row);
            m[(5, 0)] = -cp[0];
            m[(5, 1)] = -cp[1];
            m[(6, 5)] = 1.0;
            max(m.complex_eigenvalues().as_slice())
        }
    }
}
