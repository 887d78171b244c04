//! The closed-loop protocol of docs/CONTROL.md S7: reference scenarios, the per-step record, the offline
//! simulator and the tracking metrics. The two-process loop follows the same protocol, so a run
//! without deadline misses reproduces [`simulate`] exactly.

use serde::{Deserialize, Serialize};

use crate::error::{DesignError, finite};
use crate::laws::{Actuation, ControlLaw, Measurement};
use crate::model::{Plant, PlantKind, PlantParams};

/// A reference trajectory r(k).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Scenario {
    /// r(k) = amplitude (the paper's Scenario 2 uses 0.5).
    Step {
        /// Level.
        amplitude: f64,
    },
    /// r(k) = slope·k·Ts (the paper's Scenario 1 uses 0.1 rad/s).
    Ramp {
        /// Slope, units of y per second.
        slope: f64,
    },
    /// ±amplitude, starting high, switching every half period.
    Square {
        /// Level.
        amplitude: f64,
        /// Full period, s.
        period_s: f64,
    },
    /// amplitude·sin(2π t / period).
    Sine {
        /// Amplitude.
        amplitude: f64,
        /// Period, s.
        period_s: f64,
    },
}

impl Scenario {
    /// Scenario names accepted by [`Scenario::from_name`].
    pub const NAMES: [&'static str; 4] = ["step", "ramp", "square", "sine"];

    /// Builds a scenario by name. `amplitude` is the level (step, square, sine) or the slope
    /// (ramp); `None` picks the paper's values (0.5, or 0.1 for the ramp). `period_s` is used by
    /// square and sine (`None`: 10 s).
    pub fn from_name(
        name: &str,
        amplitude: Option<f64>,
        period_s: Option<f64>,
    ) -> Option<Result<Self, DesignError>> {
        let amp = amplitude.unwrap_or(if name == "ramp" { 0.1 } else { 0.5 });
        let per = period_s.unwrap_or(10.0);
        let s = match name {
            "step" => Scenario::Step { amplitude: amp },
            "ramp" => Scenario::Ramp { slope: amp },
            "square" => Scenario::Square {
                amplitude: amp,
                period_s: per,
            },
            "sine" => Scenario::Sine {
                amplitude: amp,
                period_s: per,
            },
            _ => return None,
        };
        Some(s.validate().map(|()| s))
    }

    /// Checks that every number is finite and periods are positive.
    pub fn validate(&self) -> Result<(), DesignError> {
        match *self {
            Scenario::Step { amplitude } => finite("amplitude", amplitude).map(drop),
            Scenario::Ramp { slope } => finite("slope", slope).map(drop),
            Scenario::Square {
                amplitude,
                period_s,
            }
            | Scenario::Sine {
                amplitude,
                period_s,
            } => {
                finite("amplitude", amplitude)?;
                if finite("scenario-period", period_s)? <= 0.0 {
                    return Err(DesignError::Scenario {
                        name: "period",
                        value: period_s,
                        why: "must be > 0 s",
                    });
                }
                Ok(())
            }
        }
    }

    /// The name.
    pub fn name(&self) -> &'static str {
        match self {
            Scenario::Step { .. } => "step",
            Scenario::Ramp { .. } => "ramp",
            Scenario::Square { .. } => "square",
            Scenario::Sine { .. } => "sine",
        }
    }

    /// r(k) at sample k with sample time `ts` (s).
    #[inline]
    pub fn reference(&self, k: u64, ts: f64) -> f64 {
        let t = k as f64 * ts;
        match *self {
            Scenario::Step { amplitude } => amplitude,
            Scenario::Ramp { slope } => slope * k as f64 * ts,
            Scenario::Square {
                amplitude,
                period_s,
            } => {
                if (t / period_s).fract() < 0.5 {
                    amplitude
                } else {
                    -amplitude
                }
            }
            Scenario::Sine {
                amplitude,
                period_s,
            } => amplitude * (2.0 * std::f64::consts::PI * t / period_s).sin(),
        }
    }
}

/// One logged step of the closed loop (values at time k, before the state update).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Record {
    /// Sample number.
    pub k: u64,
    /// Time k·Ts, s.
    pub t: f64,
    /// Reference r(k).
    pub r: f64,
    /// Output y(k).
    pub y: f64,
    /// Torque u(k).
    pub u: f64,
    /// Δu(k).
    pub du: f64,
    /// θ(k).
    pub theta: f64,
    /// θ̇(k).
    pub theta_dot: f64,
    /// QP sweeps at k.
    pub qp_sweeps: u32,
    /// QP iteration limit hit at k.
    pub qp_limit_hit: bool,
}

/// Tracking metrics of docs/CONTROL.md S7.4 over a whole run (e = r − y).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct Metrics {
    /// Integral of absolute error, Ts·Σ|e|.
    #[serde(deserialize_with = "f64_or_nan")]
    #[cfg_attr(feature = "schema", schemars(with = "Option<f64>"))]
    pub iae: f64,
    /// max |e|.
    #[serde(deserialize_with = "f64_or_nan")]
    #[cfg_attr(feature = "schema", schemars(with = "Option<f64>"))]
    pub max_abs_e: f64,
    /// e at the last step.
    #[serde(deserialize_with = "f64_or_nan")]
    #[cfg_attr(feature = "schema", schemars(with = "Option<f64>"))]
    pub final_e: f64,
    /// 2 % settling time, s: the first t after which |e| ≤ 0.02·|r_final| holds to the end
    /// (band 0.02·max|r| when r_final = 0); `None` if never settled.
    pub settling_time_2pct: Option<f64>,
    /// First t with |y| ≥ 0.1·|r_final|; `None` if never reached.
    pub t10: Option<f64>,
    /// Control effort Ts·Σu².
    #[serde(deserialize_with = "f64_or_nan")]
    #[cfg_attr(feature = "schema", schemars(with = "Option<f64>"))]
    pub effort: f64,
    /// max |u|.
    #[serde(deserialize_with = "f64_or_nan")]
    #[cfg_attr(feature = "schema", schemars(with = "Option<f64>"))]
    pub max_abs_u: f64,
    /// Σ|Δu|.
    #[serde(deserialize_with = "f64_or_nan")]
    #[cfg_attr(feature = "schema", schemars(with = "Option<f64>"))]
    pub sum_abs_du: f64,
}

/// Reads a metric that a diverged run wrote as `null` (JSON has no NaN or infinity) back as NaN.
fn f64_or_nan<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

impl Metrics {
    /// Computes the metrics of a run with sample time `ts` (s).
    pub fn from_records(records: &[Record], ts: f64) -> Self {
        let Some(last) = records.last() else {
            return Self::default();
        };
        let r_final = last.r;
        let max_r = records.iter().fold(0.0f64, |m, rec| m.max(rec.r.abs()));
        let band = 0.02 * if r_final != 0.0 { r_final.abs() } else { max_r };
        let mut m = Self {
            final_e: last.r - last.y,
            ..Self::default()
        };
        let mut settled_from: Option<usize> = None;
        for (i, rec) in records.iter().enumerate() {
            let e = rec.r - rec.y;
            m.iae += ts * e.abs();
            m.max_abs_e = m.max_abs_e.max(e.abs());
            m.effort += ts * rec.u * rec.u;
            m.max_abs_u = m.max_abs_u.max(rec.u.abs());
            m.sum_abs_du += rec.du.abs();
            if e.abs() <= band {
                settled_from.get_or_insert(i);
            } else {
                settled_from = None;
            }
            if m.t10.is_none() && r_final != 0.0 && rec.y.abs() >= 0.1 * r_final.abs() {
                m.t10 = Some(rec.t);
            }
        }
        m.settling_time_2pct = settled_from.map(|i| records[i].t);
        m
    }
}

/// The measurement a law sees at time k: the scenario's reference r(k) (at t = k·Ts), the
/// output y and the state x.
#[inline]
pub fn measurement(scenario: &Scenario, k: u64, ts: f64, x: [f64; 2], y: f64) -> Measurement {
    Measurement {
        r: scenario.reference(k, ts),
        y,
        x,
    }
}

/// One step of the law at time k, as both the simulator and the controller process do it;
/// returns r(k) and the actuation.
#[inline]
pub fn law_step(
    law: &mut dyn ControlLaw,
    scenario: &Scenario,
    k: u64,
    ts: f64,
    x: [f64; 2],
    y: f64,
) -> (f64, Actuation) {
    let m = measurement(scenario, k, ts, x, y);
    (m.r, law.step(&m))
}

/// A rehearsal of [`law_step`] for the same inputs ([`ControlLaw::rehearse`]): the same
/// computation, and the law's state is left exactly as it was.
#[inline]
pub fn law_rehearse(
    law: &mut dyn ControlLaw,
    scenario: &Scenario,
    k: u64,
    ts: f64,
    x: [f64; 2],
    y: f64,
) {
    law.rehearse(&measurement(scenario, k, ts, x, y));
}

/// The actuator limit: `u` clamped to [−limit, +limit] (N·m), and whether it was clamped.
/// The plant applies exactly this to every torque it receives, and [`simulate_limited`] does
/// the same, so a loop run still equals the offline run when the limit is reached.
#[inline]
pub fn saturate(u: f64, limit: f64) -> (f64, bool) {
    if u > limit {
        (limit, true)
    } else if u < -limit {
        (-limit, true)
    } else {
        (u, false)
    }
}

/// Runs the closed loop offline for `cycles` steps from x(0) = `x0` (docs/CONTROL.md S7), without an
/// actuator limit.
pub fn simulate(
    plant: PlantParams,
    plant_kind: PlantKind,
    law: &mut dyn ControlLaw,
    scenario: &Scenario,
    cycles: u64,
    x0: [f64; 2],
) -> Vec<Record> {
    simulate_limited(plant, plant_kind, law, scenario, cycles, x0, f64::INFINITY)
}

/// [`simulate`] with the plant's actuator limit `torque_limit` (N·m, [`saturate`]): the record's
/// `u` is the torque applied, `du` the applied increment, as in the plant's trace.
pub fn simulate_limited(
    plant: PlantParams,
    plant_kind: PlantKind,
    law: &mut dyn ControlLaw,
    scenario: &Scenario,
    cycles: u64,
    x0: [f64; 2],
    torque_limit: f64,
) -> Vec<Record> {
    let mut p = Plant::new(plant, plant_kind, x0);
    let mut out = Vec::with_capacity(cycles as usize);
    let mut u_prev = 0.0;
    for k in 0..cycles {
        let x = p.state();
        let y = p.output();
        let (r, mut a) = law_step(law, scenario, k, plant.ts, x, y);
        let (u, clamped) = saturate(a.u, torque_limit);
        if clamped {
            a.du = u - u_prev;
            a.u = u;
        }
        u_prev = a.u;
        out.push(Record {
            k,
            t: k as f64 * plant.ts,
            r,
            y,
            u: a.u,
            du: a.du,
            theta: x[0],
            theta_dot: x[1],
            qp_sweeps: a.qp_sweeps,
            qp_limit_hit: a.qp_limit_hit,
        });
        p.advance(a.u);
    }
    out
}

/// Header of the trace CSV written by `simulate --csv` and by the plant (`trace.csv`).
pub const CSV_HEADER: &str = "k,t,r,y,u,du,theta,theta_dot,qp_sweeps,qp_limit_hit";

/// Appends one CSV row (no newline) for `rec`; floats use Rust's shortest round-trip form, so
/// parsing the text gives back the same bits.
pub fn csv_row(rec: &Record, out: &mut String) {
    use std::fmt::Write;
    let _ = write!(
        out,
        "{},{},{},{},{},{},{},{},{},{}",
        rec.k,
        rec.t,
        rec.r,
        rec.y,
        rec.u,
        rec.du,
        rec.theta,
        rec.theta_dot,
        rec.qp_sweeps,
        u8::from(rec.qp_limit_hit)
    );
}
