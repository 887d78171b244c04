//! The JSON messages of `run.mcap` and their JSON Schemas.

use common::wire::{StateSample, TorqueSample};
use serde::{Deserialize, Serialize};

/// A state sample as recorded on [`super::STATE_TOPIC`] (the [`StateSample`] fields a user
/// reads; units as there).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateMsg {
    /// Cycle number k.
    pub seq: u64,
    /// Plant's CLOCK_MONOTONIC time (ns) just before the sample was sent.
    pub publish_ns: u64,
    /// Nominal period (ns).
    pub period_ns: u64,
    /// The plant process's incarnation (a new value: a restarted plant).
    pub incarnation: u64,
    /// Pendulum angle θ (rad).
    pub theta: f64,
    /// Angular velocity θ̇ (rad/s).
    pub theta_dot: f64,
    /// Measured output y (model output).
    pub y: f64,
    /// Torque (N·m) the plant applied over the previous period, after its limit.
    pub u_applied: f64,
    /// Natural frequency w0 (rad/s).
    pub omega0: f64,
}

impl From<&StateSample> for StateMsg {
    fn from(s: &StateSample) -> Self {
        Self {
            seq: s.seq,
            publish_ns: s.publish_ns,
            period_ns: s.period_ns,
            incarnation: s.incarnation,
            theta: s.theta,
            theta_dot: s.theta_dot,
            y: s.y,
            u_applied: s.u_applied,
            omega0: s.omega0,
        }
    }
}

/// A torque sample as recorded on [`super::TORQUE_TOPIC`] (units as in [`TorqueSample`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TorqueMsg {
    /// The `seq` of the state this torque answers.
    pub seq: u64,
    /// The plant incarnation whose state this answers.
    pub session: u64,
    /// The controller process's incarnation.
    pub incarnation: u64,
    /// Controller's CLOCK_MONOTONIC time (ns) when it took the state.
    pub state_recv_ns: u64,
    /// Controller's CLOCK_MONOTONIC time (ns) just before the torque was sent.
    pub publish_ns: u64,
    /// Time inside the law's step (ns).
    pub compute_ns: u64,
    /// Torque u(k) (N·m) the law commanded (before the plant's limit).
    pub u: f64,
    /// Reference r(k) the law tracked.
    pub r: f64,
    /// Increment Δu(k) (N·m).
    pub du: f64,
    /// Hildreth sweeps of the QP (0 without a QP).
    pub qp_sweeps: u32,
    /// True when the QP hit its sweep limit.
    pub qp_limit_hit: bool,
    /// States skipped as stale since the previous answer.
    pub skipped: u32,
}

impl From<&TorqueSample> for TorqueMsg {
    fn from(t: &TorqueSample) -> Self {
        Self {
            seq: t.seq,
            session: t.session,
            incarnation: t.incarnation,
            state_recv_ns: t.state_recv_ns,
            publish_ns: t.publish_ns,
            compute_ns: t.compute_ns,
            u: t.u,
            r: t.r,
            du: t.du,
            qp_sweeps: t.qp_sweeps,
            qp_limit_hit: t.flags & common::wire::FLAG_QP_LIMIT_HIT != 0,
            skipped: t.skipped,
        }
    }
}

/// Per-cycle timing on [`super::TIMING_TOPIC`], from a state and the torque that answers it
/// (both processes on one host: one CLOCK_MONOTONIC). All in ns.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimingMsg {
    /// Cycle number k.
    pub seq: u64,
    /// State publish → controller took it: the state's transport latency (ns).
    pub state_latency_ns: u64,
    /// Controller took the state → published the torque (ns): the law's step plus the
    /// controller's bookkeeping before the send.
    pub turnaround_ns: u64,
    /// Inside the law's step (ns), as the controller measured it.
    pub compute_ns: u64,
    /// State publish → torque publish (ns): the round trip short of the torque's own
    /// transport and the plant's wake-up (the plant's `round_trip` histogram has the full one).
    pub state_to_torque_ns: u64,
    /// This state's publish time minus the previous recorded state's, minus the period (ns,
    /// signed): the plant's period jitter; 0 for the first state of a session or after a gap.
    pub period_error_ns: i64,
}

/// JSON Schema of [`StateMsg`].
pub const STATE_SCHEMA: &str = r#"{
  "title": "pendulum.State",
  "description": "A state sample the plant published (cycle k)",
  "type": "object",
  "properties": {
    "seq": {"type": "integer", "description": "cycle number k"},
    "publish_ns": {"type": "integer", "description": "plant CLOCK_MONOTONIC time before the send, ns"},
    "period_ns": {"type": "integer", "description": "nominal period, ns"},
    "incarnation": {"type": "integer", "description": "plant process incarnation"},
    "theta": {"type": "number", "description": "pendulum angle, rad"},
    "theta_dot": {"type": "number", "description": "angular velocity, rad/s"},
    "y": {"type": "number", "description": "measured output y"},
    "u_applied": {"type": "number", "description": "torque applied over the previous period, N m"},
    "omega0": {"type": "number", "description": "natural frequency, rad/s"}
  }
}"#;

/// JSON Schema of [`TorqueMsg`].
pub const TORQUE_SCHEMA: &str = r#"{
  "title": "pendulum.Torque",
  "description": "A torque sample the controller published, answering state seq",
  "type": "object",
  "properties": {
    "seq": {"type": "integer", "description": "cycle number k of the state answered"},
    "session": {"type": "integer", "description": "plant incarnation answered"},
    "incarnation": {"type": "integer", "description": "controller process incarnation"},
    "state_recv_ns": {"type": "integer", "description": "controller CLOCK_MONOTONIC time it took the state, ns"},
    "publish_ns": {"type": "integer", "description": "controller CLOCK_MONOTONIC time before the send, ns"},
    "compute_ns": {"type": "integer", "description": "time in the law's step, ns"},
    "u": {"type": "number", "description": "commanded torque u(k), N m"},
    "r": {"type": "number", "description": "reference r(k)"},
    "du": {"type": "number", "description": "increment du(k), N m"},
    "qp_sweeps": {"type": "integer", "description": "Hildreth sweeps of the QP"},
    "qp_limit_hit": {"type": "boolean", "description": "the QP hit its sweep limit"},
    "skipped": {"type": "integer", "description": "states skipped as stale since the previous answer"}
  }
}"#;

/// JSON Schema of [`TimingMsg`].
pub const TIMING_SCHEMA: &str = r#"{
  "title": "pendulum.Timing",
  "description": "Per-cycle timing from a state and its torque (one host, CLOCK_MONOTONIC), ns",
  "type": "object",
  "properties": {
    "seq": {"type": "integer", "description": "cycle number k"},
    "state_latency_ns": {"type": "integer", "description": "state publish to controller receive, ns"},
    "turnaround_ns": {"type": "integer", "description": "controller receive to torque publish, ns"},
    "compute_ns": {"type": "integer", "description": "time in the law's step, ns"},
    "state_to_torque_ns": {"type": "integer", "description": "state publish to torque publish, ns"},
    "period_error_ns": {"type": "integer", "description": "state publish spacing minus the period, ns"}
  }
}"#;

#[cfg(test)]
mod tests {
    use super::*;

    fn state() -> StateSample {
        StateSample {
            seq: 3,
            publish_ns: 10,
            period_ns: 100,
            incarnation: 7,
            theta: 0.0,
            theta_dot: 0.0,
            y: 0.0,
            omega0: 2.5,
            u_applied: 0.0,
            model: 0,
            layout_version: common::wire::WIRE_VERSION,
            flags: 0,
            skipped_periods: 0,
        }
    }

    /// The schema's property names are exactly the message's keys (they cannot drift).
    fn same_keys<T: Serialize>(v: &T, schema: &str) {
        let msg = serde_json::to_value(v).unwrap();
        let schema: serde_json::Value = serde_json::from_str(schema).unwrap();
        let mut a: Vec<&String> = msg.as_object().unwrap().keys().collect();
        let mut b: Vec<&String> = schema["properties"].as_object().unwrap().keys().collect();
        a.sort();
        b.sort();
        assert_eq!(a, b);
    }

    #[test]
    fn every_schema_names_exactly_its_messages_fields() {
        let s = state();
        same_keys(&StateMsg::from(&s), STATE_SCHEMA);
        let t = TorqueSample::reply(&s, 1, 0);
        same_keys(&TorqueMsg::from(&t), TORQUE_SCHEMA);
        same_keys(
            &TimingMsg {
                seq: 0,
                state_latency_ns: 0,
                turnaround_ns: 0,
                compute_ns: 0,
                state_to_torque_ns: 0,
                period_error_ns: 0,
            },
            TIMING_SCHEMA,
        );
    }

    #[test]
    fn a_message_round_trips_bit_for_bit_through_json() {
        // serde_json parses floats exactly only with its `float_roundtrip` feature: without it
        // about a third of these come back one ulp off (seen in a replay from run.mcap)
        let mut x = 0x2545_f491_4f6c_dd1d_u64;
        for _ in 0..10_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let v = f64::from_bits(x);
            if !v.is_finite() {
                continue;
            }
            let s = StateSample {
                theta: v,
                theta_dot: v * 1e-3,
                y: (v.abs() + 1.0).ln(),
                ..state()
            };
            let m = StateMsg::from(&s);
            let back: StateMsg = serde_json::from_slice(&serde_json::to_vec(&m).unwrap()).unwrap();
            assert_eq!(back.theta.to_bits(), m.theta.to_bits(), "{v:e}");
            assert_eq!(back.theta_dot.to_bits(), m.theta_dot.to_bits());
            assert_eq!(back.y.to_bits(), m.y.to_bits());
        }
    }
}
