//! The flags of the processes' design, law, scenario and initial state, and the checks of
//! their values (re-exported by [`crate::cli`], where the processes read them).

use clap::{Args, ValueEnum};
use nalgebra::{Matrix2, Vector2};

use crate::cli::UsageError;

use common::laws::LawConfig;
use common::{
    Design, DesignError, DesignParams, LawKind, Limits, ModelKind, ObserverPoles, PlantKind,
    PlantParams, QpSettings, Scenario,
};

/// Pendulum model (docs/CONTROL.md S1.5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ModelArg {
    /// The paper as printed: hanging pendulum, output θ̇ (pathological; for fidelity).
    Paper,
    /// Hanging pendulum, output θ.
    Hanging,
    /// Inverted pendulum, output θ (default).
    Inverted,
}

impl From<ModelArg> for ModelKind {
    fn from(m: ModelArg) -> Self {
        match m {
            ModelArg::Paper => ModelKind::Paper,
            ModelArg::Hanging => ModelKind::Hanging,
            ModelArg::Inverted => ModelKind::Inverted,
        }
    }
}

/// A control law on the command line: every [`LawKind`] by its [`LawKind::name`], with
/// [`LawKind::summary`] as its help, so a new law in [`LawKind::ALL`] needs no edit here.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LawArg(pub LawKind);

const LAW_ARGS: [LawArg; LawKind::ALL.len()] = {
    let mut a = [LawArg(LawKind::ALL[0]); LawKind::ALL.len()];
    let mut i = 0;
    while i < a.len() {
        a[i] = LawArg(LawKind::ALL[i]);
        i += 1;
    }
    a
};

impl ValueEnum for LawArg {
    fn value_variants<'a>() -> &'a [Self] {
        &LAW_ARGS
    }

    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        Some(clap::builder::PossibleValue::new(self.0.name()).help(self.0.summary()))
    }
}

impl From<LawArg> for LawKind {
    fn from(l: LawArg) -> Self {
        l.0
    }
}

/// How the simulated plant advances.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PlantArg {
    /// x ← Ap x + Bp u.
    Linear,
    /// sin θ plant, RK4 with 10 substeps, torque held (default).
    Nonlinear,
}

impl From<PlantArg> for PlantKind {
    fn from(p: PlantArg) -> Self {
        match p {
            PlantArg::Linear => PlantKind::Linear,
            PlantArg::Nonlinear => PlantKind::Nonlinear,
        }
    }
}

/// Reference trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ScenarioArg {
    /// r = amplitude (paper Scenario 2: 0.5).
    Step,
    /// r = slope·t (paper Scenario 1: 0.1/s).
    Ramp,
    /// ±amplitude, switching every half period.
    Square,
    /// amplitude·sin(2πt/period).
    Sine,
}

/// The model and its sample time.
#[derive(Debug, Clone, Args)]
pub struct ModelFlags {
    /// Pendulum model.
    #[arg(long, value_enum, default_value = "inverted")]
    pub model: ModelArg,
    /// Natural frequency w0 = sqrt(g/l), rad/s.
    #[arg(long, default_value_t = 2.5, allow_negative_numbers = true)]
    pub omega0: f64,
    /// Sample period in ms (0.1 to 10000); the model's Ts is period-ms/1000.
    #[arg(long, default_value_t = 100.0, allow_negative_numbers = true)]
    pub period_ms: f64,
}

impl ModelFlags {
    /// The validated plant.
    pub fn plant(&self) -> Result<PlantParams, UsageError> {
        let (lo, hi) = PERIOD_MS_RANGE;
        if !(self.period_ms.is_finite() && self.period_ms >= lo && self.period_ms <= hi) {
            return Err(UsageError(format!(
                "--period-ms {}: must be a number of ms in [{lo}, {hi}]",
                self.period_ms
            )));
        }
        Ok(PlantParams::new(
            self.model.into(),
            self.omega0,
            self.period_ms / 1000.0,
        )?)
    }
}

/// Everything a GPC design depends on.
#[derive(Debug, Clone, Args)]
pub struct DesignFlags {
    /// The model flags.
    #[command(flatten)]
    pub model: ModelFlags,
    /// Prediction horizon Np in samples (Nc <= Np <= 10000). Default: it follows the period,
    /// Np = max(round(--horizon-s / Ts), 5, Nc), so that the default design balances the
    /// pendulum at every period from 0.1 ms to 10 s (Np = 10 at the paper's 100 ms, 1000 at
    /// 1 ms). Above about 250 ms `ppid` is unstable with every horizon (use a GPC law there).
    #[arg(long)]
    pub np: Option<usize>,
    /// Prediction horizon in seconds, used when --np is not given (0 < h <= 100).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub horizon_s: f64,
    /// Run a design whose closed loop on the linear model is not stable (spectral radius >=
    /// 1). Without it `run` and `--check` refuse such a design with exit status 2.
    #[arg(long)]
    pub allow_unstable: bool,
    /// Control horizon Nc (>= 1).
    #[arg(long, default_value_t = 3)]
    pub nc: usize,
    /// Move-suppression weight r (R = r·I, r >= 0).
    #[arg(long, default_value_t = 0.9, allow_negative_numbers = true)]
    pub r: f64,
    /// Observer poles: cont10 (exp(-10·w0·Ts), default), naive10 (10 × plant poles: unstable),
    /// pow10 (plant poles^10), or two explicit poles "p1,p2" (reals or a pair "a+bj,a-bj").
    #[arg(long, default_value = "cont10", allow_hyphen_values = true)]
    pub observer_poles: String,
    /// Accept observer poles on or outside the unit circle (naive10, pow10 on `inverted`).
    #[arg(long)]
    pub allow_unstable_observer: bool,
    /// Size M of the predictive-PID bank of `ppid-bank` (default: Np).
    #[arg(long)]
    pub bank_m: Option<usize>,
    /// Use this discrete Ap "a11,a12,a21,a22" instead of the model's exact ZOH (needs --bp);
    /// e.g. the paper's printed numbers. The model still gives Cp and the nonlinear plant.
    #[arg(
        long,
        value_name = "A11,A12,A21,A22",
        allow_hyphen_values = true,
        requires = "bp"
    )]
    pub ap: Option<String>,
    /// Use this discrete Bp "b1,b2" (with --ap).
    #[arg(
        long,
        value_name = "B1,B2",
        allow_hyphen_values = true,
        requires = "ap"
    )]
    pub bp: Option<String>,
    /// Use this observer gain "l1,l2" instead of placing poles (poles become eig(Ap − L Cp)).
    #[arg(long, value_name = "L1,L2", allow_hyphen_values = true)]
    pub observer_gain: Option<String>,
    /// Use this state gain "k1,k2,k3" (Ky = k3) instead of the optimal GPC gain.
    #[arg(long, value_name = "K1,K2,K3", allow_hyphen_values = true)]
    pub kmpc: Option<String>,
    /// Use these predictive-PID gains "b0,b1,b2" for `ppid` instead of the matched ones.
    #[arg(long, value_name = "B0,B1,B2", allow_hyphen_values = true)]
    pub pid_beta: Option<String>,
}

/// Parses exactly `N` comma-separated finite numbers for flag `flag`.
pub fn numbers<const N: usize>(flag: &str, text: &str) -> Result<[f64; N], UsageError> {
    let bad = || {
        UsageError(format!(
            "--{flag} {text:?}: expected {N} comma-separated numbers"
        ))
    };
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != N {
        return Err(bad());
    }
    let mut out = [0.0; N];
    for (o, p) in out.iter_mut().zip(parts) {
        *o = p.parse::<f64>().map_err(|_| bad())?;
        if !o.is_finite() {
            return Err(UsageError(format!("--{flag}: {p} is not a finite number")));
        }
    }
    Ok(out)
}

/// Default actuator limit, N·m: above every law's peak torque in the paper's scenarios (the
/// largest seen: |u| = 32.3 for `ppid` stepping to 0.5 rad from rest at 100 ms), so that the
/// limit changes no result of a healthy run and only catches a runaway or a kick.
pub const DEFAULT_TORQUE_LIMIT: f64 = 100.0;

/// Checks an actuator limit (`--torque-limit`): finite and positive.
pub fn torque_limit(v: f64) -> Result<f64, UsageError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(UsageError(format!(
            "--torque-limit {v}: must be a positive number of N·m"
        )))
    }
}

/// Checks that `v` (flag `--flag`, unit `unit`) is finite and within [lo, hi]; the error names
/// the value and the range.
pub fn bounded(flag: &str, v: f64, lo: f64, hi: f64, unit: &str) -> Result<f64, UsageError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(v)
    } else {
        Err(UsageError(format!(
            "--{flag} {v}: must be a number of {unit} in [{lo}, {hi}]"
        )))
    }
}

/// Memory one process of a run needs up front (bytes): `capacity` trace rows of `row_bytes`
/// plus `hists` histograms, each keeping `capacity` raw values (8 bytes), its HdrHistogram
/// counters (1 ns..60 s at 3 digits: under 0.5 MB) and one interval mark (32 bytes) per second
/// of a run of `capacity` periods of `period_ns`.
pub fn run_memory_bytes(capacity: u64, row_bytes: u64, hists: u64, period_ns: u64) -> u64 {
    let seconds = capacity.saturating_mul(period_ns) / 1_000_000_000 + 4;
    capacity
        .saturating_mul(row_bytes.saturating_add(hists * 8))
        .saturating_add(hists * (512 * 1024))
        .saturating_add(seconds.saturating_mul(hists * 32))
}

/// The most memory a run may lock up front: half of the machine's RAM, at most 16 GiB.
pub fn memory_limit_bytes() -> u64 {
    // SAFETY: sysconf has no preconditions.
    let (pages, size) = unsafe {
        (
            libc::sysconf(libc::_SC_PHYS_PAGES),
            libc::sysconf(libc::_SC_PAGESIZE),
        )
    };
    let phys = if pages > 0 && size > 0 {
        pages as u64 * size as u64
    } else {
        8 << 30
    };
    (phys / 2).min(16 << 30)
}

/// Refuses (exit status 2) a run whose up-front memory ([`run_memory_bytes`]) exceeds
/// [`memory_limit_bytes`]; the error says how much and what to change.
pub fn check_run_memory(bytes: u64, cycles: u64) -> Result<(), UsageError> {
    let limit = memory_limit_bytes();
    if bytes <= limit {
        return Ok(());
    }
    let gib = |b: u64| b as f64 / (1u64 << 30) as f64;
    Err(UsageError(format!(
        "{}: the trace and histograms would need {:.1} GiB, more than the limit of {:.1} GiB (half the RAM, at most 16); {}",
        if cycles > 0 {
            format!("--cycles {cycles}")
        } else {
            "--capacity".to_string()
        },
        gib(bytes),
        gib(limit),
        if cycles > 0 {
            "run fewer cycles, or --cycles 0 (until Ctrl-C) with a smaller --capacity"
        } else {
            "keep fewer rows"
        }
    )))
}

/// The shortest default prediction horizon, samples: at long periods round(1 s / Ts) would
/// drop to 1–3 samples, too short to stabilise the inverted pendulum (spectral radius 1.2 at
/// 300 ms with Np = 3), while 5 is stable for every GPC law up to 10 s.
pub const MIN_DEFAULT_NP: usize = 5;

/// Shortest and longest period the processes accept, ms (0.1 ms = 10 kHz; 10 s).
pub const PERIOD_MS_RANGE: (f64, f64) = (0.1, 10_000.0);

impl DesignFlags {
    /// The prediction horizon: `--np`, or max(round(horizon / Ts), Nc).
    pub fn np(&self) -> Result<usize, UsageError> {
        if let Some(np) = self.np {
            return Ok(np);
        }
        let h = self.horizon_s;
        if !(h.is_finite() && h > 0.0 && h <= 100.0) {
            return Err(UsageError(format!(
                "--horizon-s {h}: must be a number of seconds in (0, 100]"
            )));
        }
        let ts = self.model.plant()?.ts;
        let np = (h / ts).round();
        if np > common::design::MAX_NP as f64 {
            return Err(UsageError(format!(
                "--horizon-s {h}: at the period of {} ms that is Np = {np} samples, more than {}; shorten the horizon or give --np",
                self.model.period_ms,
                common::design::MAX_NP
            )));
        }
        Ok((np as usize).max(MIN_DEFAULT_NP).max(self.nc))
    }

    /// Refuses (exit status 2) a design whose closed loop with law `kind` on the linear model
    /// is not stable, unless `--allow-unstable`; returns the spectral radius.
    pub fn check_stable(&self, kind: LawKind, d: &Design) -> Result<f64, UsageError> {
        let radius = common::laws::closed_loop_radius(kind, d);
        if radius < 1.0 || self.allow_unstable {
            return Ok(radius);
        }
        let hint = if self.np.is_some() {
            format!(
                " with --np {} at {} ms; without --np the horizon follows the period (--horizon-s)",
                d.params.np, self.model.period_ms
            )
        } else {
            format!(
                " with Np = {}, Nc = {}, r = {} at {} ms{}",
                d.params.np,
                d.params.nc,
                d.params.r,
                self.model.period_ms,
                if kind == LawKind::Ppid && self.model.period_ms >= 250.0 {
                    " (the predictive PID cannot balance this pendulum at periods of about 250 ms and more with any horizon: use --law gpc)"
                } else {
                    ""
                }
            )
        };
        Err(DesignError::UnstableLoop {
            law: kind.name(),
            radius,
            hint,
        }
        .into())
    }

    /// The validated design.
    pub fn design(&self) -> Result<Design, UsageError> {
        let mut p = DesignParams::paper_defaults(self.model.plant()?);
        if let (Some(ap), Some(bp)) = (&self.ap, &self.bp) {
            let a = numbers::<4>("ap", ap)?;
            let b = numbers::<2>("bp", bp)?;
            p.discrete_override = Some((
                Matrix2::new(a[0], a[1], a[2], a[3]),
                Vector2::new(b[0], b[1]),
            ));
        }
        p.observer_gain = self
            .observer_gain
            .as_deref()
            .map(|t| numbers::<2>("observer-gain", t))
            .transpose()?;
        p.kmpc = self
            .kmpc
            .as_deref()
            .map(|t| numbers::<3>("kmpc", t))
            .transpose()?;
        p.pid_beta = self
            .pid_beta
            .as_deref()
            .map(|t| numbers::<3>("pid-beta", t))
            .transpose()?;
        p.np = self.np()?;
        p.nc = self.nc;
        p.r = self.r;
        p.observer = ObserverPoles::parse(&self.observer_poles)?;
        p.allow_unstable_observer = self.allow_unstable_observer;
        p.bank_m = self.bank_m;
        Ok(Design::new(p)?)
    }
}

/// Law choice and the constrained law's limits and QP stopping rule.
#[derive(Debug, Clone, Args)]
pub struct LawFlags {
    /// Control law.
    #[arg(long, value_enum, default_value = "ppid")]
    pub law: LawArg,
    /// Lower torque limit of `cgpc`.
    #[arg(long, default_value_t = -8.0, allow_negative_numbers = true)]
    pub u_min: f64,
    /// Upper torque limit of `cgpc`.
    #[arg(long, default_value_t = 8.0, allow_negative_numbers = true)]
    pub u_max: f64,
    /// Lower limit of Δu per sample for `cgpc` (< 0).
    #[arg(long, default_value_t = -0.4, allow_negative_numbers = true)]
    pub du_min: f64,
    /// Upper limit of Δu per sample for `cgpc` (> 0).
    #[arg(long, default_value_t = 0.4, allow_negative_numbers = true)]
    pub du_max: f64,
    /// Maximum Hildreth sweeps per sample (Wang uses 38).
    #[arg(long, default_value_t = 2000)]
    pub qp_max_iter: u32,
    /// Hildreth stops when ‖Δλ‖² < tol (Wang uses 1e-7).
    #[arg(long, default_value_t = 1e-20)]
    pub qp_tol: f64,
}

impl LawFlags {
    /// The law and its validated options.
    pub fn config(&self) -> Result<(LawKind, LawConfig), DesignError> {
        let limits = Limits::new(self.u_min, self.u_max, self.du_min, self.du_max)?;
        let qp = QpSettings::new(self.qp_max_iter, self.qp_tol)?;
        Ok((self.law.into(), LawConfig { limits, qp }))
    }
}

/// The reference trajectory.
#[derive(Debug, Clone, Args)]
pub struct ScenarioFlags {
    /// Reference scenario.
    #[arg(long, value_enum, default_value = "step")]
    pub scenario: ScenarioArg,
    /// Level of step/square/sine (default 0.5) or slope of the ramp per second (default 0.1).
    #[arg(long, allow_negative_numbers = true)]
    pub amplitude: Option<f64>,
    /// Period of square and sine, s (default 10).
    #[arg(long, allow_negative_numbers = true)]
    pub scenario_period: Option<f64>,
}

impl ScenarioFlags {
    /// The validated scenario.
    pub fn scenario(&self) -> Result<Scenario, DesignError> {
        let name = match self.scenario {
            ScenarioArg::Step => "step",
            ScenarioArg::Ramp => "ramp",
            ScenarioArg::Square => "square",
            ScenarioArg::Sine => "sine",
        };
        Scenario::from_name(name, self.amplitude, self.scenario_period)
            .expect("every ScenarioArg has a Scenario")
    }
}

/// Largest |θ(0)| accepted, rad (about 16 turns: beyond it no scenario of the paper applies).
pub const THETA0_MAX: f64 = 100.0;
/// Largest |θ̇(0)| accepted, rad/s.
pub const THETA_DOT0_MAX: f64 = 1000.0;

/// Initial state of the simulated plant.
#[derive(Debug, Clone, Args)]
pub struct InitialFlags {
    /// Initial angle θ(0), rad.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub theta0: f64,
    /// Initial angular velocity θ̇(0), rad/s.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub theta_dot0: f64,
    /// Plant simulation: nonlinear (sin θ, RK4) or linear (exact ZOH).
    #[arg(long, value_enum, default_value = "nonlinear")]
    pub plant: PlantArg,
}

impl InitialFlags {
    /// Validated x(0): θ(0) within ±[`THETA0_MAX`] rad, θ̇(0) within ±[`THETA_DOT0_MAX`]
    /// rad/s (a state the model can step without overflowing: its torques and the laws'
    /// predictions stay finite).
    pub fn x0(&self) -> Result<[f64; 2], DesignError> {
        Ok([
            common::error::within("theta0", self.theta0, THETA0_MAX, "rad")?,
            common::error::within("theta-dot0", self.theta_dot0, THETA_DOT0_MAX, "rad/s")?,
        ])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct Design {
        #[command(flatten)]
        d: DesignFlags,
    }

    #[test]
    fn a_horizon_too_long_for_the_period_is_one_line_naming_both() {
        let t = Design::try_parse_from(["t", "--horizon-s", "100", "--period-ms", "0.1"])
            .expect("flags parse");
        let e = t.d.np().expect_err("Np beyond MAX_NP").to_string();
        assert!(
            e.starts_with("--horizon-s 100: at the period of 0.1 ms"),
            "{e}"
        );
        assert!(e.contains("; shorten the horizon or give --np"), "{e}");
        assert!(!e.contains("  "), "a run of spaces in {e:?}");
        assert!(!e.contains('\n'), "{e:?}");
    }
}
