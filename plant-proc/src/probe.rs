//! A cyclictest-style wake-up probe: the machine's own floor, measured beside the plant.
//!
//! A thread with the plant's affinity and scheduling policy sleeps to absolute deadlines
//! t0 + P/2 + k·P (half a period out of phase with the plant, so the two never compete for the
//! CPU at the same instant) and records *probe wake lateness* = actual wake-up − scheduled
//! wake-up (CLOCK_MONOTONIC, ns). It does nothing else, so its lateness is what the kernel and
//! hypervisor alone add to a timed wake-up at this period.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;

use anyhow::Result;
use runtime::clock::{SleepOutcome, now_ns, sleep_until_ns};
use runtime::hist::Hist;
use runtime::rt::{RtGranted, RtRequest};

/// Name of the probe's histogram (its `.hgrm`/`.hlog` files).
pub const HIST_NAME: &str = "probe_wake_lateness_ns";

/// A running probe.
#[derive(Debug)]
pub struct Probe {
    stop: Arc<AtomicBool>,
    handle: JoinHandle<(Hist, RtGranted)>,
}

impl Probe {
    /// Starts the probe thread: first wake-up at `t0 + period/2`, at most `cycles` wake-ups
    /// (0: until stopped).
    pub fn start(
        req: RtRequest,
        t0: u64,
        period_ns: u64,
        cycles: u64,
        capacity: usize,
    ) -> Result<Self> {
        let mut hist = Hist::for_run(HIST_NAME, capacity, period_ns)?;
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let handle = std::thread::Builder::new()
            .name("wake-probe".into())
            .spawn(move || {
                let _ = runtime::rt::block_termination_signals();
                let granted = runtime::rt::apply(&RtRequest {
                    mlock: false,
                    ..req
                });
                let mut k = 0u64;
                while !flag.load(Ordering::Relaxed) && (cycles == 0 || k < cycles) {
                    let sched = t0 + period_ns / 2 + k * period_ns;
                    while sleep_until_ns(sched) == SleepOutcome::Interrupted {}
                    let wake = now_ns();
                    hist.record(wake.saturating_sub(sched));
                    hist.tick(wake);
                    k += 1;
                }
                hist.close_interval(now_ns());
                (hist, granted)
            })?;
        Ok(Self { stop, handle })
    }

    /// Stops the probe (after its current sleep) and returns its histogram.
    pub fn finish(self) -> Option<(Hist, RtGranted)> {
        self.stop.store(true, Ordering::Relaxed);
        self.handle.join().ok()
    }
}
