//! [`read`]: a recording back into typed messages, its CRCs checked first.
//!
//! # Damaged files
//!
//! The writer (mcap's defaults) saves three kinds of CRC32, and [`read`] checks all three
//! before it decodes a message ([`ReadOptions::verify`], on unless turned off):
//!
//! - every complete chunk's `uncompressed_crc`: the CRC of the chunk's records (for a
//!   compressed chunk, of its records once decompressed);
//! - the data end record's `data_section_crc`: the CRC of every byte from the start of the file
//!   up to that record (header, schemas, channels, chunks, message indexes, metadata);
//! - the footer's `summary_crc`: the CRC of every byte after the data end record up to the
//!   footer's own CRC field (the indexes and statistics).
//!
//! A CRC of 0 means "not computed" and is skipped. A mismatch is a [`Damaged`] error, one line
//! naming the file, the record and both CRCs:
//!
//! ```text
//! runs/x/run.mcap: chunk 3 at byte 81234 is damaged: saved CRC 0x5e0c41a2, computed 0x1b2f0c9d
//! ```
//!
//! (chunks counted from 1 in file order, at the byte offset of the chunk record), or `the
//! data section (bytes 0 to B)`, or `the summary section (bytes A to B)`. A file whose
//! records do not lead to its footer although it ends with MCAP's end magic (a damaged record
//! length) is damaged too.
//!
//! A file **cut short** (a killed recorder: it ends before its data end record) is not
//! damaged: every complete chunk in it is checked, the messages up to the last complete
//! chunk are read, and [`Recording::cut`] says where it ends. A file cut inside its summary
//! section (after the data end record, whose CRC then covers every message) reads as whole.
//!
//! [`ReadOptions { verify: false }`](ReadOptions) reads without the checks, as before they
//! existed: any read error is then taken for the end of a cut file.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result, bail};

use super::counters::RecorderCounters;
use super::msgs::{StateMsg, TimingMsg, TorqueMsg};
use super::verify::{self, Checked, Damaged};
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
    /// What the CRC checks covered; `None` when the file was read without them
    /// ([`ReadOptions::verify`] off).
    pub checked: Option<Checked>,
}

/// How [`read_with`] reads.
#[derive(Debug, Clone, Copy)]
pub struct ReadOptions {
    /// Check the chunk, data section and summary section CRCs first and refuse a damaged file
    /// with a [`Damaged`] error (see [Damaged files](super#damaged-files)). Default: on.
    pub verify: bool,
}

impl Default for ReadOptions {
    fn default() -> Self {
        Self { verify: true }
    }
}

impl Recording {
    /// The version of the messages' encoding ([`super::MESSAGE_VERSION`]): the
    /// `pendulum.recording` metadata's `message_version`, 1 for a file without that record
    /// (written before it existed). An unknown version is an error.
    pub fn message_version(&self) -> Result<u32> {
        let Some(m) = self.metadata.get(super::RECORDING_METADATA) else {
            return Ok(1);
        };
        let v = m.get("message_version").map(String::as_str).unwrap_or("");
        match v.parse::<u32>() {
            Ok(n) if (1..=super::MESSAGE_VERSION).contains(&n) => Ok(n),
            _ => bail!(
                "message_version {v:?} of its {} metadata is not one this build reads (1 to {})",
                super::RECORDING_METADATA,
                super::MESSAGE_VERSION
            ),
        }
    }

    /// The recorder's counters (absent from a cut file).
    pub fn counters(&self) -> Option<Result<RecorderCounters>> {
        self.metadata
            .get(RECORDER_METADATA)
            .map(RecorderCounters::from_metadata)
    }
}

fn decode<T: serde::de::DeserializeOwned>(
    path: &Path,
    version: u32,
    topic: &str,
    seq: u32,
    data: &[u8],
) -> Result<T> {
    let typed = if version == 1 {
        serde_json::from_slice(data)
            .and_then(|v| serde_json::from_value(super::msgs::upgrade_v1(topic, v)))
    } else {
        serde_json::from_slice(data)
    };
    typed.with_context(|| {
        format!(
            "{}: message {seq} on {topic} is not a valid {topic} message",
            path.display()
        )
    })
}

/// Reads `path` with its CRCs checked ([`read_with`] with the default [`ReadOptions`]).
pub fn read(path: &Path) -> Result<Recording> {
    read_with(path, ReadOptions::default())
}

/// Reads `path`: every message of the three topics (others are an error: not a recording of
/// this project) and the metadata records. With [`ReadOptions::verify`] a damaged file is a
/// [`Damaged`] error (downcast the [`anyhow::Error`] to tell it from others). A file cut short
/// (no data end record, no summary, no end magic) is read up to its last complete record and
/// marked [`Recording::cut`].
pub fn read_with(path: &Path, opts: ReadOptions) -> Result<Recording> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let mut rec = Recording::default();
    if bytes.len() < mcap::MAGIC.len() && mcap::MAGIC.starts_with(&bytes) {
        // created and cut before its first record: nothing to check, nothing to read
        rec.cut = Some(format!(
            "the file ends inside its magic ({} bytes)",
            bytes.len()
        ));
        return Ok(rec);
    }
    if !bytes.starts_with(mcap::MAGIC) {
        bail!(
            "{}: not an MCAP file: it does not start with MCAP's magic",
            path.display()
        );
    }
    let walk = if opts.verify {
        let w = verify::check(&bytes).map_err(|(record, problem)| Damaged {
            path: path.to_path_buf(),
            record,
            problem,
        })?;
        rec.checked = Some(w.checked);
        rec.cut.clone_from(&w.cut);
        Some(w)
    } else {
        None
    };
    // a read error where the checks found the data section whole is not a cut
    let whole = walk.as_ref().is_some_and(|w| w.cut.is_none());
    let stream_error = |rec: &mut Recording, e: mcap::McapError| -> Result<()> {
        if whole {
            bail!("{}: {e}", path.display());
        }
        rec.cut
            .get_or_insert_with(|| format!("the file ends inside a record ({e})"));
        Ok(())
    };
    let opts = enumset::enum_set!(mcap::read::Options::IgnoreEndMagic);
    for r in mcap::read::LinearReader::new_with_options(&bytes, opts)
        .map_err(|e| anyhow::anyhow!("{}: not an MCAP file: {e}", path.display()))?
    {
        match r {
            Ok(mcap::records::Record::Metadata(m)) => {
                rec.metadata.insert(m.name, m.metadata);
            }
            // metadata records are in the data section; the summary may be cut (checked above)
            Ok(mcap::records::Record::DataEnd(_)) => break,
            Ok(_) => {}
            Err(e) => {
                stream_error(&mut rec, e)?;
                break;
            }
        }
    }
    let version = rec
        .message_version()
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    let stream = mcap::MessageStream::new_with_options(&bytes, opts)
        .map_err(|e| anyhow::anyhow!("{}: not an MCAP file: {e}", path.display()))?;
    for m in stream {
        let m = match m {
            Ok(m) => m,
            Err(e) => {
                stream_error(&mut rec, e)?;
                break;
            }
        };
        let topic = m.channel.topic.as_str();
        match topic {
            STATE_TOPIC => rec
                .states
                .push(decode(path, version, topic, m.sequence, &m.data)?),
            TORQUE_TOPIC => rec
                .torques
                .push(decode(path, version, topic, m.sequence, &m.data)?),
            TIMING_TOPIC => rec
                .timings
                .push(decode(path, version, topic, m.sequence, &m.data)?),
            other => bail!(
                "{}: unknown topic {other:?} (not a pendulum-rt recording?)",
                path.display()
            ),
        }
    }
    if rec.cut.is_none() && !rec.metadata.contains_key(RECORDER_METADATA) {
        rec.cut = Some("no recorder metadata: the recorder did not finish".to_string());
    }
    Ok(rec)
}
