//! The stall watch: the machine's pauses, seen on every CPU the plant may run on, with the
//! time each one happened (`--stall-watch-us`).
//!
//! The wake-up probe ([`crate::probe`]) wakes once per period, half a period away from the
//! plant, on whichever CPU the scheduler picks: it cannot see a pause of a few milliseconds that
//! falls between two of its wake-ups or on the other CPU. A pause of that kind (this VM's
//! hypervisor stops a vCPU for 2–23 ms dozens of times a minute, `spec/realtime.md`) can still
//! delay any thread of the loop's path past the torque deadline. The stall watch runs one thread
//! per CPU of the plant's affinity set, pinned to that CPU at `SCHED_FIFO` (priority 99 by
//! default: above the loop, so that only the machine can hold it back), sleeping to absolute
//! deadlines every `interval` (CLOCK_MONOTONIC). Each wake-up later than `threshold` is a
//! *stall*: `{cpu, at_ns, late_ns}`, where `at_ns` is the scheduled wake-up in ns after the
//! loop's cycle 0 (the plant's `t0`; negative before it) and `late_ns` the actual wake-up −
//! the scheduled one. A stall of `late_ns` at `at_ns` means that CPU ran nothing of the guest's
//! from about `at_ns` to `at_ns + late_ns`. Results: `stalls.json` in the run directory.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;

use anyhow::{Context, Result};
use runtime::RtGranted;
use runtime::cli::{UsageError, bounded};
use runtime::clock::{SleepOutcome, now_ns, sleep_until_ns};
use runtime::rt::RtRequest;
use serde::Serialize;

/// Stalls kept per CPU (a 10 min run at 1 ms with a stall every 100 ms fits); the rest are
/// counted in [`CpuWatch::dropped`].
pub const MAX_STALLS_PER_CPU: usize = 8192;

/// One wake-up of a stall-watch thread later than the threshold.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Stall {
    /// The CPU the thread is pinned to.
    pub cpu: usize,
    /// The scheduled wake-up, ns after the loop's cycle 0 (CLOCK_MONOTONIC; negative before).
    pub at_ns: i64,
    /// Actual wake-up − scheduled wake-up, ns.
    pub late_ns: u64,
}

/// What one CPU's thread saw.
#[derive(Debug, Clone, Serialize)]
pub struct CpuWatch {
    /// The CPU.
    pub cpu: usize,
    /// Wake-ups made.
    pub wakes: u64,
    /// The largest lateness of any wake-up, ns.
    pub late_max_ns: u64,
    /// Stalls beyond [`MAX_STALLS_PER_CPU`], counted and not kept.
    pub dropped: u64,
    /// The thread's scheduling as read back (its warnings say what was refused).
    pub rt: RtGranted,
}

/// `stalls.json`: the watch's settings, each CPU's counts and every stall kept, in time order.
#[derive(Debug, Clone, Serialize)]
pub struct StallLog {
    /// The interval between a thread's wake-ups, ns.
    pub interval_ns: u64,
    /// A wake-up at least this late is a stall, ns.
    pub threshold_ns: u64,
    /// The SCHED_FIFO priority asked for.
    pub priority: u8,
    /// One entry per CPU watched.
    pub cpus: Vec<CpuWatch>,
    /// Every stall kept, ordered by `at_ns`.
    pub stalls: Vec<Stall>,
}

impl StallLog {
    /// One line for the plant's summary: how many stalls, on which CPUs, the longest.
    pub fn summary(&self) -> String {
        let max = self.cpus.iter().map(|c| c.late_max_ns).max().unwrap_or(0);
        format!(
            "stall watch: {} stalls of at least {} µs on CPUs {:?} (every {} µs), the longest {:.3} ms; in stalls.json",
            self.stalls.len() as u64 + self.cpus.iter().map(|c| c.dropped).sum::<u64>(),
            self.threshold_ns / 1000,
            self.cpus.iter().map(|c| c.cpu).collect::<Vec<_>>(),
            self.interval_ns / 1000,
            max as f64 / 1e6
        )
    }
}

/// The settings of a watch.
#[derive(Debug, Clone, Copy)]
pub struct WatchSettings {
    /// The interval between a thread's wake-ups, ns (> 0).
    pub interval_ns: u64,
    /// A wake-up at least this late is a stall, ns.
    pub threshold_ns: u64,
    /// SCHED_FIFO priority of every thread (1..=99).
    pub priority: u8,
}

/// The watch's settings and CPUs from the plant's `--stall-watch-us`, `--stall-threshold-us` and
/// `--stall-priority` (`None` when off), or the one-line error naming the bad value; the CPUs
/// are the calling thread's affinity set.
pub fn from_flags(
    us: f64,
    threshold_us: f64,
    priority: u8,
) -> Result<Option<(WatchSettings, Vec<usize>)>, UsageError> {
    let us = bounded("stall-watch-us", us, 0.0, 1e6, "µs")?;
    let threshold = bounded("stall-threshold-us", threshold_us, 0.0, 1e6, "µs")?;
    if !(1..=99).contains(&priority) {
        return Err(UsageError(format!(
            "--stall-priority {}: must be 1..=99",
            priority
        )));
    }
    if us == 0.0 {
        return Ok(None);
    }
    if us < 100.0 {
        return Err(UsageError(format!(
            "--stall-watch-us {us}: must be 0 (off) or at least 100 µs"
        )));
    }
    let cpus = runtime::rt::get_affinity()
        .map_err(|e| UsageError(format!("--stall-watch-us {us}: {e}")))?;
    Ok(Some((
        WatchSettings {
            interval_ns: (us * 1e3).round() as u64,
            threshold_ns: (threshold * 1e3).round() as u64,
            priority,
        },
        cpus,
    )))
}

/// The next deadline after a wake-up at `wake` for the deadline `sched`: one interval on, or,
/// when the wake-up came later than that, the first deadline of the grid after it (the missed
/// ones are covered by this wake-up's lateness).
pub fn next_deadline(sched: u64, wake: u64, interval_ns: u64) -> u64 {
    let next = sched + interval_ns;
    if wake < next {
        next
    } else {
        next + ((wake - next) / interval_ns + 1) * interval_ns
    }
}

/// A running watch.
#[derive(Debug)]
pub struct StallWatch {
    settings: WatchSettings,
    stop: Arc<AtomicBool>,
    handles: Vec<JoinHandle<(CpuWatch, Vec<Stall>)>>,
}

impl StallWatch {
    /// Starts one thread per CPU in `cpus`, each pinned there at SCHED_FIFO, its first
    /// wake-up one interval from now; stall times are taken relative to `t0`.
    pub fn start(cpus: &[usize], settings: WatchSettings, t0: u64) -> Result<Self> {
        anyhow::ensure!(settings.interval_ns > 0, "stall watch: interval 0");
        let stop = Arc::new(AtomicBool::new(false));
        let mut handles = Vec::with_capacity(cpus.len());
        for &cpu in cpus {
            let flag = Arc::clone(&stop);
            let h = std::thread::Builder::new()
                .name(format!("stall-watch-{cpu}"))
                .spawn(move || watch_one(cpu, settings, t0, &flag))
                .with_context(|| format!("starting the stall watch on CPU {cpu}"))?;
            handles.push(h);
        }
        Ok(Self {
            settings,
            stop,
            handles,
        })
    }

    /// Stops every thread (after its current sleep) and returns what they saw.
    pub fn finish(self) -> StallLog {
        self.stop.store(true, Ordering::Relaxed);
        let mut cpus = Vec::new();
        let mut stalls = Vec::new();
        for h in self.handles {
            if let Ok((c, s)) = h.join() {
                cpus.push(c);
                stalls.extend(s);
            }
        }
        stalls.sort_by_key(|s| (s.at_ns, s.cpu));
        StallLog {
            interval_ns: self.settings.interval_ns,
            threshold_ns: self.settings.threshold_ns,
            priority: self.settings.priority,
            cpus,
            stalls,
        }
    }
}

fn watch_one(
    cpu: usize,
    settings: WatchSettings,
    t0: u64,
    stop: &AtomicBool,
) -> (CpuWatch, Vec<Stall>) {
    let _ = runtime::rt::block_termination_signals();
    let rt = runtime::rt::apply(&RtRequest {
        cpu: Some(cpu),
        priority: Some(settings.priority),
        mlock: false,
        cpu_dma_latency_us: None,
    });
    let mut stalls = Vec::with_capacity(MAX_STALLS_PER_CPU);
    let (mut wakes, mut late_max_ns, mut dropped) = (0u64, 0u64, 0u64);
    let mut sched = now_ns() + settings.interval_ns;
    while !stop.load(Ordering::Relaxed) {
        while sleep_until_ns(sched) == SleepOutcome::Interrupted {}
        let wake = now_ns();
        let late = wake.saturating_sub(sched);
        wakes += 1;
        late_max_ns = late_max_ns.max(late);
        if late >= settings.threshold_ns {
            if stalls.len() < MAX_STALLS_PER_CPU {
                stalls.push(Stall {
                    cpu,
                    at_ns: sched as i64 - t0 as i64,
                    late_ns: late,
                });
            } else {
                dropped += 1;
            }
        }
        sched = next_deadline(sched, wake, settings.interval_ns);
    }
    let watch = CpuWatch {
        cpu,
        wakes,
        late_max_ns,
        dropped,
        rt,
    };
    (watch, stalls)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_next_deadline_stays_on_the_grid_and_skips_the_ones_a_stall_covered() {
        assert_eq!(next_deadline(1000, 1010, 100), 1100);
        assert_eq!(next_deadline(1000, 1099, 100), 1100);
        // woke at or after the next deadline: the first grid point after the wake-up
        assert_eq!(next_deadline(1000, 1100, 100), 1200);
        assert_eq!(next_deadline(1000, 1350, 100), 1400);
    }

    #[test]
    fn a_watch_on_this_threads_cpus_wakes_and_reports_each_cpu_once() {
        let cpus = runtime::rt::get_affinity().unwrap();
        let w = StallWatch::start(
            &cpus,
            WatchSettings {
                interval_ns: 1_000_000,
                threshold_ns: 0,
                priority: 99,
            },
            now_ns(),
        )
        .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(30));
        let log = w.finish();
        assert_eq!(log.cpus.len(), cpus.len());
        for c in &log.cpus {
            assert!(c.wakes >= 5, "{c:?}");
            // threshold 0: every wake-up is kept, on the CPU it was pinned to
            let on_cpu = log.stalls.iter().filter(|s| s.cpu == c.cpu).count() as u64;
            assert_eq!(on_cpu + c.dropped, c.wakes, "{c:?}");
            // without root the thread runs SCHED_OTHER and says so; pinned either way
            assert_eq!(c.rt.cpu.as_deref(), Some(&[c.cpu][..]), "{c:?}");
        }
        assert!(log.stalls.windows(2).all(|w| w[0].at_ns <= w[1].at_ns));
    }
}
