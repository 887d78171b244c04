//! `run.mcap`: a run's sample streams in MCAP, the recording format of ROS 2 bags, Foxglove
//! and PlotJuggler. A crate of its own, above `runtime`: the recorder, the replay and the
//! tests use it; the real-time binaries do not depend on it (no MCAP code in them).
//!
//! # Layout
//!
//! Three channels, every message JSON (`message_encoding = "json"`) with a JSON Schema
//! (`schema encoding = "jsonschema"`), so viewers show named fields:
//!
//! | topic | schema | one message per | fields |
//! |---|---|---|---|
//! | [`STATE_TOPIC`] | `pendulum.State` | state sample the plant published | [`StateMsg`] |
//! | [`TORQUE_TOPIC`] | `pendulum.Torque` | torque sample the controller published | [`TorqueMsg`] |
//! | [`TIMING_TOPIC`] | `pendulum.Timing` | torque whose state was recorded too | [`TimingMsg`] |
//!
//! Rehearsal samples (the plant's cache warm-up before each real state, and their echoes) are
//! not recorded; the recorder counts them. Every message's MCAP `log_time` and `publish_time`
//! are the sample's own `publish_ns` (the publisher's CLOCK_MONOTONIC) shifted to Unix time by
//! one offset (CLOCK_REALTIME − CLOCK_MONOTONIC) read when the recorder started, so the viewers'
//! time axis is wall time while the spacing between messages is the monotonic clock's; the raw
//! monotonic stamps are in the messages.
//!
//! Metadata records: `pendulum.config` (`plant`, `controller`: the processes' resolved
//! settings as TOML, `cmdline`), written when the recorder finishes if it was given the run
//! directory, and `pendulum.recorder` (its counters, [`RecorderCounters`]).
//!
//! # Memory and durability
//!
//! The writer keeps one chunk in memory (at most [`Options::chunk_bytes`], uncompressed) and
//! one small index entry per chunk written; [`Writer::flush`] closes the open chunk (the
//! recorder does it every second), so a recorder killed with SIGKILL loses at most that much.
//! A file whose recorder was killed has no summary section; [`read`] then reads every
//! complete chunk and says the file was cut.
//!
//! # Damaged files
//!
//! [`read`] checks every chunk's CRC, the data section's and the summary section's before it
//! decodes a message, and refuses a damaged file with a [`Damaged`] error naming the record
//! ([`read_with`] and [`ReadOptions`] turn the checks off; see the `read` module's docs).

mod counters;
mod msgs;
mod pair;
mod read;
mod verify;
mod write;

pub use counters::RecorderCounters;
pub use msgs::{
    CHANNELS, Channel, MESSAGE_VERSION, Stamp, StateMsg, TimingMsg, TorqueMsg, upgrade_v1,
};
pub use pair::Pairer;
pub use read::{ReadOptions, Recording, read, read_with};
pub use verify::{Checked, Damaged, Problem};
pub use write::{BYTES_PER_CYCLE, Options, Writer, reserve_for_cycles};

/// Topic of the state samples.
pub const STATE_TOPIC: &str = "/pendulum/state";
/// Topic of the torque samples.
pub const TORQUE_TOPIC: &str = "/pendulum/torque";
/// Topic of the per-cycle timing derived from a state and its torque.
pub const TIMING_TOPIC: &str = "/pendulum/timing";
/// Name of the metadata record with the run's settings.
pub const CONFIG_METADATA: &str = "pendulum.config";
/// Name of the metadata record with the recording's format: key `message_version`
/// ([`MESSAGE_VERSION`]), written first in the data section. A file without it is version 1.
pub const RECORDING_METADATA: &str = "pendulum.recording";
/// Name of the metadata record with the recorder's counters.
pub const RECORDER_METADATA: &str = "pendulum.recorder";
/// File name of the recording in a run directory.
pub const FILE_NAME: &str = "run.mcap";
