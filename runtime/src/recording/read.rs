//! [`read`]: a recording back into typed messages.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result, bail};

use super::counters::RecorderCounters;
use super::msgs::{StateMsg, TimingMsg, TorqueMsg};
use super::{RECORDER_METADATA, STATE_TOPIC, TIMING_TOPIC, TORQUE_TOPIC};

/// A recording, read whole.
#[derive(Debug, Default)]
pub struct Recording {
    /// State messages in file order.
    pub states: Vec<StateMsg>,
    /// Torque messages in file order.
    pub torques: Vec<TorqueMsg>,
    /// Timing messages in file order.
    pub timings: Vec<TimingMsg>,
    /// Metadata records by name.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// `Some(reason)` when the file ends before its end (a killed recorder): everything up to
    /// the last complete chunk is in the vectors above.
    pub cut: Option<String>,
}

impl Recording {
    /// The recorder's counters (absent from a cut file).
    pub fn counters(&self) -> Option<Result<RecorderCounters>> {
        self.metadata
            .get(RECORDER_METADATA)
            .map(RecorderCounters::from_metadata)
    }
}

fn decode<T: serde::de::DeserializeOwned>(
    path: &Path,
    topic: &str,
    seq: u32,
    data: &[u8],
) -> Result<T> {
    serde_json::from_slice(data).with_context(|| {
        format!(
            "{}: message {seq} on {topic} is not a valid {topic} message",
            path.display()
        )
    })
}

/// Reads `path`: every message of the three topics (others are an error: not a recording of
/// this project) and the metadata records. A file cut short (no summary, no end magic) is read
/// up to its last complete record and marked [`Recording::cut`].
pub fn read(path: &Path) -> Result<Recording> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let mut rec = Recording::default();
    let opts = enumset::enum_set!(mcap::read::Options::IgnoreEndMagic);
    let stream = mcap::MessageStream::new_with_options(&bytes, opts)
        .map_err(|e| anyhow::anyhow!("{}: not an MCAP file: {e}", path.display()))?;
    for m in stream {
        let m = match m {
            Ok(m) => m,
            Err(e) => {
                rec.cut = Some(format!("the file ends inside a record ({e})"));
                break;
            }
        };
        let topic = m.channel.topic.as_str();
        match topic {
            STATE_TOPIC => rec.states.push(decode(path, topic, m.sequence, &m.data)?),
            TORQUE_TOPIC => rec.torques.push(decode(path, topic, m.sequence, &m.data)?),
            TIMING_TOPIC => rec.timings.push(decode(path, topic, m.sequence, &m.data)?),
            other => bail!(
                "{}: unknown topic {other:?} (not a pendulum-rt recording?)",
                path.display()
            ),
        }
    }
    for r in mcap::read::LinearReader::new_with_options(&bytes, opts)
        .map_err(|e| anyhow::anyhow!("{}: not an MCAP file: {e}", path.display()))?
    {
        match r {
            Ok(mcap::records::Record::Metadata(m)) => {
                rec.metadata.insert(m.name, m.metadata);
            }
            Ok(_) => {}
            Err(e) => {
                rec.cut
                    .get_or_insert_with(|| format!("the file ends inside a record ({e})"));
                break;
            }
        }
    }
    if rec.cut.is_none() && !rec.metadata.contains_key(RECORDER_METADATA) {
        rec.cut = Some("no recorder metadata: the recorder did not finish".to_string());
    }
    Ok(rec)
}
