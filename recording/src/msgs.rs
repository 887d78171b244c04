//! The JSON messages of `run.mcap` (and of `pendulum-observe serve`) and their JSON Schemas.
//!
//! # Encoding (version [`MESSAGE_VERSION`])
//!
//! Every message is one JSON object whose keys are exactly its struct's fields, all present
//! (the schemas list every key in `required` and refuse others). Numbers keep their value in
//! every reader, JavaScript's `JSON.parse` (Foxglove's) included:
//!
//! - the 64-bit process ids (`incarnation`, `session`: random 64-bit values) are decimal
//!   **strings**: as JSON numbers, JavaScript would round them to 53 bits;
//! - every stamp is given twice: as integer nanoseconds of CLOCK_MONOTONIC (`publish_ns`, exact
//!   in JavaScript while below 2^53 ns, 104 days after boot) and as `{sec, nsec}`
//!   (`publish_time`: the same instant, seconds and nanoseconds of CLOCK_MONOTONIC, exact
//!   always; the `time` form of Foxglove's schemas);
//! - durations (`*_ns` of [`TimingMsg`], `compute_ns`) and counters are integers far below 2^53;
//! - floats are written with the shortest digits that read back to the same bits (serde_json
//!   with `float_roundtrip`).
//!
//! The schemas are generated from the types below (schemars, JSON Schema draft 2020-12 with
//! `$schema`), so they cannot drift from the messages. Version 1 recordings (before
//! [`MESSAGE_VERSION`] 2: ids as JSON numbers, no `{sec, nsec}` stamps, no version metadata)
//! still read: the reader upgrades each message ([`upgrade_v1`]).

use std::borrow::Cow;

use common::wire::{StateSample, TorqueSample};
use schemars::{JsonSchema, Schema, SchemaGenerator, json_schema};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// Version of the message encoding, written in the recording's `pendulum.recording`
/// metadata (key `message_version`). 1: ids as JSON numbers, no `{sec, nsec}` stamps (files
/// without the metadata record); 2: this module's encoding.
pub const MESSAGE_VERSION: u32 = 2;

/// An instant as seconds and nanoseconds (`nsec` < 10^9): the `time` form of Foxglove's and
/// ROS's schemas. In these messages the clock is the publisher's CLOCK_MONOTONIC.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Stamp {
    /// Whole seconds.
    pub sec: u64,
    /// Nanoseconds past `sec` (0 ..= 999 999 999).
    #[schemars(range(max = 999_999_999))]
    pub nsec: u32,
}

impl Stamp {
    /// `ns` nanoseconds as seconds and nanoseconds (exact).
    pub fn from_ns(ns: u64) -> Self {
        Self {
            sec: ns / 1_000_000_000,
            nsec: (ns % 1_000_000_000) as u32,
        }
    }
}

/// Serde for a 64-bit id as a decimal string (version 2); a JSON integer (version 1) reads too.
mod id_string {
    use super::*;

    pub fn serialize<S: Serializer>(v: &u64, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(v)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<u64, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Either<'a> {
            Int(u64),
            #[serde(borrow)]
            Str(Cow<'a, str>),
        }
        match Either::deserialize(d)? {
            Either::Int(v) => Ok(v),
            Either::Str(s) => {
                if s.is_empty() || !s.bytes().all(|b| b.is_ascii_digit()) {
                    return Err(serde::de::Error::custom(format!(
                        "id {s:?} is not a decimal u64"
                    )));
                }
                s.parse().map_err(serde::de::Error::custom)
            }
        }
    }
}

/// Schema of a 64-bit id written as a decimal string.
struct IdString;

impl JsonSchema for IdString {
    fn schema_name() -> Cow<'static, str> {
        "IdString".into()
    }

    fn json_schema(_: &mut SchemaGenerator) -> Schema {
        json_schema!({
            "type": "string",
            "pattern": "^(0|[1-9][0-9]{0,19})$",
            "description": "an unsigned 64-bit id as a decimal string (exact in JavaScript)"
        })
    }
}

/// A state sample as recorded on [`super::STATE_TOPIC`] (the [`StateSample`] fields a user
/// reads; units as there).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(
    title = "pendulum.State",
    description = "A state sample the plant published on /pendulum/state (SI units: rad, rad/s, N·m; times in ns of the plant's CLOCK_MONOTONIC)."
)]
pub struct StateMsg {
    /// Cycle number k.
    pub seq: u64,
    /// Plant's CLOCK_MONOTONIC time (ns) just before the sample was sent.
    pub publish_ns: u64,
    /// `publish_ns` as `{sec, nsec}` (exact in every reader).
    pub publish_time: Stamp,
    /// Nominal period (ns).
    pub period_ns: u64,
    /// The plant process's incarnation (a new value: a restarted plant), a decimal string.
    #[serde(with = "id_string")]
    #[schemars(with = "IdString")]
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
            publish_time: Stamp::from_ns(s.publish_ns),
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
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(
    title = "pendulum.Torque",
    description = "A torque sample the controller published on /pendulum/torque (N·m; times in ns of the controller's CLOCK_MONOTONIC)."
)]
pub struct TorqueMsg {
    /// The `seq` of the state this torque answers.
    pub seq: u64,
    /// The plant incarnation whose state this answers, a decimal string.
    #[serde(with = "id_string")]
    #[schemars(with = "IdString")]
    pub session: u64,
    /// The controller process's incarnation, a decimal string.
    #[serde(with = "id_string")]
    #[schemars(with = "IdString")]
    pub incarnation: u64,
    /// Controller's CLOCK_MONOTONIC time (ns) when it took the state.
    pub state_recv_ns: u64,
    /// `state_recv_ns` as `{sec, nsec}`.
    pub state_recv_time: Stamp,
    /// Controller's CLOCK_MONOTONIC time (ns) just before the torque was sent.
    pub publish_ns: u64,
    /// `publish_ns` as `{sec, nsec}`.
    pub publish_time: Stamp,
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
            state_recv_time: Stamp::from_ns(t.state_recv_ns),
            publish_ns: t.publish_ns,
            publish_time: Stamp::from_ns(t.publish_ns),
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
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(
    title = "pendulum.Timing",
    description = "Per-cycle timing on /pendulum/timing, from a state and the torque that answers it (one host, one CLOCK_MONOTONIC; all in ns)."
)]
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

/// One channel of a recording (and of the live server): its topic, the name of its schema and
/// the schema's text.
#[derive(Debug, Clone, Copy)]
pub struct Channel {
    /// The topic ([`super::STATE_TOPIC`], …).
    pub topic: &'static str,
    /// The schema's name (`pendulum.State`, …), as MCAP and Foxglove show it.
    pub schema_name: &'static str,
    schema: fn() -> Schema,
}

impl Channel {
    /// The channel's JSON Schema (draft 2020-12), generated from its message type, as
    /// pretty-printed JSON.
    pub fn schema(&self) -> String {
        serde_json::to_string_pretty(&(self.schema)()).expect("a schema is JSON")
    }
}

/// The three channels, in the order the writer registers them.
pub const CHANNELS: [Channel; 3] = [
    Channel {
        topic: super::STATE_TOPIC,
        schema_name: "pendulum.State",
        schema: || schemars::schema_for!(StateMsg),
    },
    Channel {
        topic: super::TORQUE_TOPIC,
        schema_name: "pendulum.Torque",
        schema: || schemars::schema_for!(TorqueMsg),
    },
    Channel {
        topic: super::TIMING_TOPIC,
        schema_name: "pendulum.Timing",
        schema: || schemars::schema_for!(TimingMsg),
    },
];

/// A version 1 message (ids as numbers, no `{sec, nsec}` stamps) as version 2: adds
/// `publish_time` (and `state_recv_time` on a torque) from the `*_ns` stamps. The ids need no
/// change (their reader takes numbers too). Anything else is left for the typed decode to
/// refuse.
pub fn upgrade_v1(topic: &str, mut v: serde_json::Value) -> serde_json::Value {
    let stamp = |o: &serde_json::Map<String, serde_json::Value>, k: &str| {
        o.get(k)
            .and_then(serde_json::Value::as_u64)
            .map(|ns| serde_json::to_value(Stamp::from_ns(ns)).expect("a stamp is JSON"))
    };
    if let Some(o) = v.as_object_mut() {
        let pairs: &[(&str, &str)] = match topic {
            super::STATE_TOPIC => &[("publish_ns", "publish_time")],
            super::TORQUE_TOPIC => &[
                ("publish_ns", "publish_time"),
                ("state_recv_ns", "state_recv_time"),
            ],
            _ => &[],
        };
        for (ns, time) in pairs {
            if let Some(s) = stamp(o, ns) {
                o.entry(*time).or_insert(s);
            }
        }
    }
    v
}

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

    fn torque() -> TorqueSample {
        TorqueSample {
            incarnation: u64::MAX - 2,
            ..TorqueSample::reply(&state(), 1, 0)
        }
    }

    fn timing() -> TimingMsg {
        TimingMsg {
            seq: 0,
            state_latency_ns: 1,
            turnaround_ns: 2,
            compute_ns: 3,
            state_to_torque_ns: 4,
            period_error_ns: -5,
        }
    }

    fn messages() -> [serde_json::Value; 3] {
        let s = StateSample {
            incarnation: 10_570_564_816_735_661_758,
            publish_ns: 1_234_567_890_123,
            ..state()
        };
        [
            serde_json::to_value(StateMsg::from(&s)).unwrap(),
            serde_json::to_value(TorqueMsg::from(&torque())).unwrap(),
            serde_json::to_value(timing()).unwrap(),
        ]
    }

    fn validator(c: &Channel) -> jsonschema::Validator {
        let schema: serde_json::Value = serde_json::from_str(&c.schema()).unwrap();
        assert_eq!(
            schema["$schema"], "https://json-schema.org/draft/2020-12/schema",
            "{}",
            c.schema_name
        );
        jsonschema::validator_for(&schema).expect("a valid JSON Schema")
    }

    #[test]
    fn every_schema_requires_exactly_its_messages_keys_and_refuses_others() {
        for (c, msg) in CHANNELS.iter().zip(messages()) {
            let schema: serde_json::Value = serde_json::from_str(&c.schema()).unwrap();
            let mut keys: Vec<&String> = msg.as_object().unwrap().keys().collect();
            let mut req: Vec<&str> = schema["required"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_str().unwrap())
                .collect();
            let mut props: Vec<&String> =
                schema["properties"].as_object().unwrap().keys().collect();
            keys.sort();
            req.sort_unstable();
            props.sort();
            assert_eq!(keys, props, "{}", c.schema_name);
            assert_eq!(
                keys.iter().map(|k| k.as_str()).collect::<Vec<_>>(),
                req,
                "{}",
                c.schema_name
            );
            assert_eq!(schema["title"], c.schema_name);
            let v = validator(c);
            assert!(v.is_valid(&msg), "{}: {msg}", c.schema_name);
            assert!(
                !v.is_valid(&serde_json::json!({})),
                "{}: {{}}",
                c.schema_name
            );
            let mut extra = msg.clone();
            extra["surplus"] = 1.into();
            assert!(!v.is_valid(&extra), "{}: an unknown key", c.schema_name);
        }
    }

    #[test]
    fn schemas_read_as_plain_text_for_a_viewer() {
        // a viewer shows the descriptions: no rustdoc link syntax, no Rust paths
        for c in CHANNELS {
            let s = c.schema();
            assert!(
                !s.contains("[`") && !s.contains("super::"),
                "{}: {s}",
                c.topic
            );
            assert!(
                s.contains(c.topic),
                "{}: the description names the topic",
                c.topic
            );
        }
    }

    #[test]
    fn ids_are_exact_decimal_strings_and_stamps_split_exactly() {
        let [s, t, _] = messages();
        assert_eq!(s["incarnation"], "10570564816735661758");
        assert_eq!(t["incarnation"], (u64::MAX - 2).to_string());
        assert_eq!(
            s["publish_time"],
            serde_json::json!({"sec": 1234, "nsec": 567_890_123})
        );
        let v = validator(&CHANNELS[0]);
        for bad in ["", "01", "-1", "1e3", "184467440737095516150"] {
            let mut m = s.clone();
            m["incarnation"] = bad.into();
            assert!(!v.is_valid(&m), "id {bad:?} validates");
        }
        let mut m = s.clone();
        m["incarnation"] = 7.into();
        assert!(!v.is_valid(&m), "a numeric id validates against version 2");
        let mut m = s.clone();
        m["publish_time"]["nsec"] = 1_000_000_000.into();
        assert!(!v.is_valid(&m), "nsec out of range validates");
        let back: StateMsg = serde_json::from_value(s).unwrap();
        assert_eq!(back.incarnation, 10_570_564_816_735_661_758);
        let back: TorqueMsg = serde_json::from_value(t).unwrap();
        assert_eq!(back, TorqueMsg::from(&torque()));
    }

    #[test]
    fn a_version_1_message_reads_after_its_upgrade() {
        let v1 = serde_json::json!({
            "seq": 3, "publish_ns": 2_000_000_007u64, "period_ns": 100,
            "incarnation": 7, "theta": 0.5, "theta_dot": 0.0, "y": 0.0,
            "u_applied": 0.0, "omega0": 2.5
        });
        assert!(serde_json::from_value::<StateMsg>(v1.clone()).is_err());
        let m: StateMsg =
            serde_json::from_value(upgrade_v1(super::super::STATE_TOPIC, v1)).unwrap();
        assert_eq!(m.incarnation, 7);
        assert_eq!(m.publish_time, Stamp { sec: 2, nsec: 7 });
        let mut t = serde_json::to_value(TorqueMsg::from(&torque())).unwrap();
        let o = t.as_object_mut().unwrap();
        o.remove("publish_time");
        o.remove("state_recv_time");
        o.insert("session".into(), 7.into());
        let m: TorqueMsg =
            serde_json::from_value(upgrade_v1(super::super::TORQUE_TOPIC, t)).unwrap();
        assert_eq!(m.session, 7);
        assert_eq!(m.publish_time, Stamp::from_ns(m.publish_ns));
        assert_eq!(m.state_recv_time, Stamp::from_ns(m.state_recv_ns));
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
