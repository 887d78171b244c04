//! The OS layer shared by `plant-proc` and `controller-proc`: the monotonic clock and absolute
//! sleeps ([`clock`]), real-time set-up and machine facts ([`rt`]), the iceoryx2 ports of both
//! processes ([`transport`]) and latency histograms ([`hist`]).
//!
//! Timing vocabulary (all from `CLOCK_MONOTONIC`, in ns, recorded in [`hist::Hist`]):
//! - *wake lateness*: actual wake-up − scheduled absolute wake-up, per cycle, per process.
//! - *period jitter*: |actual interval between consecutive wake-ups − nominal period|.
//! - *state latency*: controller's receive time − plant's publish timestamp in the sample.
//! - *compute time*: time inside the control law's step for one sample (report
//!   [`clock::timer_overhead`] beside it).
//! - *torque latency*: plant's receive time − controller's publish timestamp.
//! - *round trip*: plant's receive time of torque k − plant's publish time of state k.

#![warn(missing_docs)]

pub mod activity;
pub mod cli;
pub mod clock;
pub mod config;
pub mod events;
pub mod files;
pub mod iox2log;
pub mod lifecycle;
pub mod liveness;
pub mod results;
pub mod rt;
pub mod rtalloc;
pub mod seccomp;
pub mod shell;
pub mod shm;
pub mod transport;

// The run directory's data (crate `runfiles`), under the paths the processes have always used.
pub use runfiles::{hist, report, trace};

pub use clock::{
    SleepOutcome, TimerOverhead, now_ns, sleep_until_ns, thread_cpu_ns, timer_overhead,
};
pub use hist::{Hist, Summary};
pub use rt::{
    MachineInfo, RtError, RtGranted, RtRequest, apply, block_termination_signals, machine_info,
    prefault_stack,
};
pub use transport::{
    CleanupReport, ControllerPorts, PlantPorts, TransportError, leftover_files,
    termination_requested, validate_domain,
};
