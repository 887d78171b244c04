//! The one clock of the project: `CLOCK_MONOTONIC`, in nanoseconds.
//!
//! Every timestamp on the wire, in the histograms and in the reports comes from [`now_ns`], so
//! values taken by the plant and by the controller on the same machine can be subtracted.
//! Periodic loops sleep to an absolute deadline with [`sleep_until_ns`] (no drift, unlike a
//! relative sleep).

pub use runfiles::facts::TimerOverhead;

const NS_PER_S: u64 = 1_000_000_000;

/// Current `CLOCK_MONOTONIC` time in nanoseconds (since an arbitrary, boot-related origin).
///
/// Goes through the vDSO: no system call, no allocation. Never fails on Linux; should
/// `clock_gettime` ever fail, 0 is returned (the caller sees a time jump backwards instead of a
/// panic in the RT loop).
#[inline]
pub fn now_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC is always supported on Linux.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    if rc != 0 {
        return 0;
    }
    (ts.tv_sec as u64)
        .wrapping_mul(NS_PER_S)
        .wrapping_add(ts.tv_nsec as u64)
}

/// Result of [`sleep_until_ns`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SleepOutcome {
    /// The deadline has passed (or was already in the past when called).
    Reached,
    /// A signal handler ran before the deadline (`EINTR`). The caller should check for a
    /// termination request and call again with the same deadline.
    Interrupted,
}

/// Sleeps until the absolute `CLOCK_MONOTONIC` time `deadline_ns` with
/// `clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)`.
///
/// Returns [`SleepOutcome::Interrupted`] on `EINTR` (a caught signal, e.g. SIGTERM/SIGINT with
/// the process's handler installed: `clock_nanosleep` is never restarted after a handler,
/// whatever `SA_RESTART` says), [`SleepOutcome::Reached`] otherwise; a deadline already past
/// still makes the system call, which returns at once. No allocation, no retry loop inside.
#[inline]
pub fn sleep_until_ns(deadline_ns: u64) -> SleepOutcome {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / NS_PER_S) as libc::time_t,
        tv_nsec: (deadline_ns % NS_PER_S) as libc::c_long,
    };
    // SAFETY: `ts` is a valid timespec; the remain pointer may be null with TIMER_ABSTIME.
    let rc = unsafe {
        libc::clock_nanosleep(
            libc::CLOCK_MONOTONIC,
            libc::TIMER_ABSTIME,
            &ts,
            std::ptr::null_mut(),
        )
    };
    // clock_nanosleep returns the error number directly (it does not set errno).
    if rc == libc::EINTR {
        SleepOutcome::Interrupted
    } else {
        SleepOutcome::Reached
    }
}

/// Measures [`TimerOverhead`] over `samples` back-to-back [`now_ns`] pairs (at least 1).
/// Allocates a buffer of `samples` values: call it before the RT loop.
pub fn timer_overhead(samples: usize) -> TimerOverhead {
    let n = samples.max(1);
    let mut d = Vec::with_capacity(n);
    for _ in 0..n {
        let a = now_ns();
        let b = now_ns();
        d.push(b.saturating_sub(a));
    }
    d.sort_unstable();
    TimerOverhead {
        samples: n,
        min_ns: d[0],
        p50_ns: d[n / 2],
        max_ns: d[n - 1],
    }
}

/// CPU time consumed by the calling thread so far (`CLOCK_THREAD_CPUTIME_ID`), in ns. Used to
/// report a loop's CPU share: (cpu_end − cpu_start) / (wall_end − wall_start).
pub fn thread_cpu_ns() -> u64 {
    clock_ns(libc::CLOCK_THREAD_CPUTIME_ID)
}

/// `clock_gettime(id)` in ns (saturating), 0 if the clock cannot be read.
fn clock_ns(id: libc::clockid_t) -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; `id` is one of the constant clocks above,
    // all supported on Linux.
    let rc = unsafe { libc::clock_gettime(id, &mut ts) };
    if rc != 0 {
        return 0;
    }
    (ts.tv_sec as u64)
        .saturating_mul(1_000_000_000)
        .saturating_add(ts.tv_nsec as u64)
}

/// Current `CLOCK_REALTIME` (Unix time) in nanoseconds. Only for labelling (e.g. the MCAP
/// recording's time axis); never for a measured interval. 0 if the clock cannot be read.
pub fn realtime_ns() -> u64 {
    clock_ns(libc::CLOCK_REALTIME)
}

pub use runfiles::utc_now;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn monotonic_and_sleep_reaches_deadline() {
        let a = now_ns();
        let deadline = a + 2_000_000;
        assert_eq!(sleep_until_ns(deadline), SleepOutcome::Reached);
        let b = now_ns();
        assert!(b >= deadline, "woke {} ns early", deadline - b);
        // A deadline in the past returns at once.
        assert_eq!(sleep_until_ns(a), SleepOutcome::Reached);
    }

    #[test]
    fn overhead_is_ordered() {
        let o = timer_overhead(1000);
        assert_eq!(o.samples, 1000);
        assert!(o.min_ns <= o.p50_ns && o.p50_ns <= o.max_ns);
        assert!(o.p50_ns < 1_000_000);
    }
}
