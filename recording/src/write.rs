//! [`Writer`]: appends the sample streams to `run.mcap` as they arrive.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use anyhow::{Context, Result};
use common::wire::{StateSample, TorqueSample};
use serde::Serialize;

use super::counters::RecorderCounters;
use super::msgs::{CHANNELS, MESSAGE_VERSION};
use super::pair::Pairer;
use super::{RECORDER_METADATA, RECORDING_METADATA};

/// How the file is written.
#[derive(Debug, Clone, Copy)]
pub struct Options {
    /// Target size of one chunk (bytes, uncompressed): the writer's memory for messages.
    pub chunk_bytes: u64,
    /// Disk space reserved for the file when it is created (bytes, `fallocate` with
    /// `FALLOC_FL_KEEP_SIZE`, see [`runtime::results`]); what is not used is returned at
    /// [`Writer::finish`]. 0: nothing reserved. [`reserve_for_cycles`] computes it.
    pub reserve_bytes: u64,
    /// Compress each chunk with zstd (the default; [`Options::compress`] false: stored as
    /// is, as before version 2 of the messages). Readers of MCAP decompress on their own
    /// (Foxglove, Python's `mcap` with `zstandard`).
    pub compress: bool,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            chunk_bytes: 256 * 1024,
            reserve_bytes: 0,
            compress: true,
        }
    }
}

/// Upper bound of the recording's bytes per answered cycle: a state, a torque and a timing
/// message with their record headers and their share of the chunk and message indexes,
/// uncompressed (898 B measured per cycle in message version 2, 1000 cycles at 10 ms; 201 B
/// zstd-compressed: `docs/RECORDING.md`), with a margin of 70 %.
pub const BYTES_PER_CYCLE: u64 = 1536;

/// The reservation for a recording of `cycles` cycles: [`BYTES_PER_CYCLE`] each, plus 1 MiB
/// for the header, schemas, metadata and summary and one chunk of `chunk_bytes` in flight.
pub fn reserve_for_cycles(cycles: u64, chunk_bytes: u64) -> u64 {
    (1 << 20) + chunk_bytes + cycles.saturating_mul(BYTES_PER_CYCLE)
}

/// An MCAP error as one line: the path, and for an I/O error the system's own message with its
/// errno (`No space left on device (os error 28)`), which the MCAP error's text leaves out.
fn describe(path: &Path, what: &str, e: &mcap::McapError) -> anyhow::Error {
    match e {
        mcap::McapError::Io(io) => anyhow::anyhow!("{what} {}: {io}", path.display()),
        other => anyhow::anyhow!("{what} {}: {other}", path.display()),
    }
}

/// Appends state and torque samples to an MCAP file (see the [module docs](super)).
pub struct Writer {
    w: mcap::Writer<BufWriter<File>>,
    /// The file's path, for the errors.
    path: std::path::PathBuf,
    /// A second descriptor of the file and the bytes reserved for it (returned at the end).
    reserved: Option<(File, u64)>,
    state_ch: u16,
    torque_ch: u16,
    timing_ch: u16,
    /// MCAP message sequence number (per file).
    sequence: u32,
    /// CLOCK_REALTIME − CLOCK_MONOTONIC (ns) at creation: maps sample stamps to Unix time.
    offset_ns: i128,
    pairer: Pairer,
    buf: Vec<u8>,
    /// Messages written per topic: (states, torques, timings).
    written: (u64, u64, u64),
}

impl std::fmt::Debug for Writer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Writer")
            .field("counters", &self.counters())
            .finish()
    }
}

fn mcap_err(path: &Path) -> impl Fn(mcap::McapError) -> anyhow::Error + '_ {
    move |e| describe(path, "writing", &e)
}

impl Writer {
    /// Creates `path` (truncating it) and writes the header, schemas and channels.
    pub fn create(path: &Path, opts: Options) -> Result<Self> {
        let f = File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let mut reserved = None;
        if opts.reserve_bytes > 0 {
            let kib = opts.reserve_bytes.div_ceil(1024);
            let free = runtime::results::free_bytes(path.parent().unwrap_or(Path::new(".")))
                .map_or("unknown".into(), |b| format!("{} KiB", b / 1024));
            match runtime::results::reserve_file(&f, opts.reserve_bytes) {
                Ok(true) => {
                    reserved = Some((
                        f.try_clone()
                            .with_context(|| format!("duplicating {}", path.display()))?,
                        opts.reserve_bytes,
                    ))
                }
                Ok(false) => {}
                Err(e) => {
                    drop(f);
                    let _ = std::fs::remove_file(path);
                    anyhow::bail!(runtime::cli::UsageError(format!(
                        "--out {}: the recording needs up to {kib} KiB and the file system has {free} free ({e}): free some space, choose another --out, or run without the recorder (--no-record)",
                        path.display()
                    )));
                }
            }
        }
        let e = mcap_err(path);
        let mut w = mcap::WriteOptions::new()
            .compression(opts.compress.then_some(mcap::Compression::Zstd))
            .chunk_size(Some(opts.chunk_bytes))
            .profile("")
            .library(concat!("pendulum-rt ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(f))
            .map_err(&e)?;
        let none = BTreeMap::new();
        let mut ids = [0u16; 3];
        for (id, c) in ids.iter_mut().zip(&CHANNELS) {
            let schema = w
                .add_schema(c.schema_name, "jsonschema", c.schema().as_bytes())
                .map_err(&e)?;
            *id = w.add_channel(schema, c.topic, "json", &none).map_err(&e)?;
        }
        let [state_ch, torque_ch, timing_ch] = ids;
        // first in the data section, so that a cut file says its version too
        w.write_metadata(&mcap::records::Metadata {
            name: RECORDING_METADATA.to_string(),
            metadata: BTreeMap::from([(
                "message_version".to_string(),
                MESSAGE_VERSION.to_string(),
            )]),
        })
        .map_err(&e)?;
        let offset_ns =
            i128::from(runtime::clock::realtime_ns()) - i128::from(runtime::clock::now_ns());
        Ok(Self {
            w,
            path: path.to_path_buf(),
            reserved,
            state_ch,
            torque_ch,
            timing_ch,
            sequence: 0,
            offset_ns,
            pairer: Pairer::default(),
            buf: Vec::with_capacity(512),
            written: (0, 0, 0),
        })
    }

    /// The counters so far.
    pub fn counters(&self) -> RecorderCounters {
        RecorderCounters {
            states: self.written.0,
            torques: self.written.1,
            timings: self.written.2,
            ..self.pairer.counters()
        }
    }

    fn put<T: Serialize>(&mut self, channel_id: u16, stamp_ns: u64, msg: &T) -> Result<()> {
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, msg)?;
        let t = (i128::from(stamp_ns) + self.offset_ns).clamp(0, i128::from(u64::MAX)) as u64;
        self.sequence = self.sequence.wrapping_add(1);
        self.w
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id,
                    sequence: self.sequence,
                    log_time: t,
                    publish_time: t,
                },
                &self.buf,
            )
            .map_err(|e| describe(&self.path, "writing a message to", &e))
    }

    /// Records a state sample (a rehearsal is only counted).
    pub fn state(&mut self, s: &StateSample) -> Result<()> {
        if let Some(m) = self.pairer.state(s) {
            self.put(self.state_ch, s.publish_ns, &m)?;
            self.written.0 += 1;
        }
        Ok(())
    }

    /// Records a torque sample and, if its state was recorded, its timing (a rehearsal echo
    /// is only counted). Record the states of a poll before its torques ([`Pairer`]).
    pub fn torque(&mut self, t: &TorqueSample) -> Result<()> {
        if let Some((m, timing)) = self.pairer.torque(t) {
            self.put(self.torque_ch, t.publish_ns, &m)?;
            self.written.1 += 1;
            if let Some(timing) = timing {
                self.put(self.timing_ch, t.publish_ns, &timing)?;
                self.written.2 += 1;
            }
        }
        Ok(())
    }

    /// Closes the open chunk and flushes it to the file (a later SIGKILL loses nothing
    /// written before).
    pub fn flush(&mut self) -> Result<()> {
        self.w
            .flush()
            .map_err(|e| describe(&self.path, "flushing", &e))
    }

    /// Writes the metadata records (`config`: the `pendulum.config` entries, if any; the
    /// recorder's counters) and the summary, and closes the file.
    pub fn finish(mut self, config: Option<BTreeMap<String, String>>) -> Result<RecorderCounters> {
        let path = self.path.clone();
        let err = |e: mcap::McapError| describe(&path, "finishing", &e);
        if let Some(c) = config {
            self.w
                .write_metadata(&mcap::records::Metadata {
                    name: super::CONFIG_METADATA.to_string(),
                    metadata: c,
                })
                .map_err(err)?;
        }
        self.w
            .write_metadata(&mcap::records::Metadata {
                name: RECORDER_METADATA.to_string(),
                metadata: self.counters().as_metadata(),
            })
            .map_err(err)?;
        self.w.finish().map_err(err)?;
        if let Some((f, reserved)) = &self.reserved {
            let used = f.metadata().map_or(*reserved, |m| m.len());
            runtime::results::release_unused(f, used, *reserved);
        }
        Ok(self.counters())
    }
}
