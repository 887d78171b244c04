//! [`RecorderCounters`]: what the recorder saw, wrote and lost.

use std::collections::BTreeMap;

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};

/// What the recorder saw and wrote (counts). Written into the file as the
/// `pendulum.recorder` metadata record and printed by the recorder at its end.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RecorderCounters {
    /// State messages written (rehearsals excluded).
    pub states: u64,
    /// Torque messages written (rehearsal echoes excluded).
    pub torques: u64,
    /// Timing messages written (torques whose state was recorded).
    pub timings: u64,
    /// Rehearsal samples seen and not recorded (states and echoes).
    pub rehearsals: u64,
    /// State samples the recorder lost: gaps in `seq` within one plant incarnation (its
    /// subscriber buffer overflowed: the recorder fell behind by more than the buffer).
    pub states_lost: u64,
    /// Torque samples the recorder lost: gaps in `seq` within one session, less the states
    /// the controller itself skipped as stale (it never answered those).
    pub torques_lost: u64,
    /// Torques whose state was not recorded (no timing message for them).
    pub torques_unpaired: u64,
    /// States of each plant incarnation before the first one the recorder received (the
    /// first `seq` seen, summed over incarnations): the part of a session the recorder missed
    /// at its start, because it attached to a running plant or fell behind at once.
    #[serde(default)]
    pub states_missed_at_start: u64,
    /// Plant incarnations seen (sessions).
    pub plant_incarnations: u64,
}

impl RecorderCounters {
    pub(super) fn as_metadata(&self) -> BTreeMap<String, String> {
        let v = serde_json::to_value(self).expect("plain counters serialize");
        v.as_object()
            .expect("an object")
            .iter()
            .map(|(k, v)| (k.clone(), v.to_string()))
            .collect()
    }

    /// Reads the counters back from the `pendulum.recorder` metadata record.
    pub fn from_metadata(m: &BTreeMap<String, String>) -> Result<Self> {
        let obj: serde_json::Map<String, serde_json::Value> = m
            .iter()
            .map(|(k, v)| {
                let n: u64 = v
                    .parse()
                    .with_context(|| format!("recorder metadata {k} = {v:?}: not a count"))?;
                Ok((k.clone(), serde_json::Value::from(n)))
            })
            .collect::<Result<_>>()?;
        Ok(serde_json::from_value(serde_json::Value::Object(obj))?)
    }
}
