//! The run directory of pendulum-rt as data, shared by the processes that write it and the
//! tools that read it: the report types and their schema ([`report`]), the latency histograms
//! and their `.hgrm`/`.hlog` files ([`hist`]), the plant's `trace.csv` ([`trace`]), the
//! merged resolved settings `config.toml` ([`report::merge_resolved`]) and the plain facts a
//! process reports about itself and its machine ([`facts`]).
//!
//! Nothing here talks to iceoryx2 or parses flags: an offline reader (`pendulum-analyze`)
//! depends on this crate and not on the real-time layer (`runtime`), which fills the facts and
//! re-exports these modules under their old paths (`runtime::report`, `runtime::hist`,
//! `runtime::trace`).

#![warn(missing_docs)]

pub mod facts;
pub mod hist;
pub mod report;
pub mod trace;

pub use facts::{LoopTime, MachineInfo, ProcessFacts, RtGranted, ThreadActivity, TimerOverhead};
pub use hist::{Hist, Summary};

/// Current `CLOCK_MONOTONIC` in nanoseconds: the clock of every measured interval (the same
/// clock as `runtime::clock::now_ns`, read without libc). 0 if it cannot be read.
pub fn monotonic_ns() -> u64 {
    let ts = rustix::time::clock_gettime(rustix::time::ClockId::Monotonic);
    (ts.tv_sec as u64)
        .wrapping_mul(1_000_000_000)
        .wrapping_add(ts.tv_nsec as u64)
}

/// The current wall-clock time as the results files store it (`start_time`, `end_time`):
/// UTC, RFC 3339, whole seconds.
pub fn utc_now() -> String {
    humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string()
}
