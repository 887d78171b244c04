//! Real-time set-up of the calling thread (CPU pinning, SCHED_FIFO, mlockall) and a
//! description of the machine, both meant to be written into the run's report.
//!
//! [`apply`] never fails: without the privilege it records a warning and the process runs
//! unprivileged; what is actually in force is read back from the kernel into [`RtGranted`].

use serde::{Deserialize, Serialize};
use thread_priority::{
    RealtimeThreadSchedulePolicy, ThreadPriority, ThreadPriorityValue, ThreadSchedulePolicy,
};

pub use runfiles::facts::{MachineInfo, RtGranted};

/// What the process asks for. Every field is optional: `None`/`false` leaves the current
/// setting alone.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RtRequest {
    /// Pin the calling thread to this CPU (`sched_setaffinity`). Threads created afterwards
    /// inherit the mask.
    pub cpu: Option<usize>,
    /// Run the calling thread `SCHED_FIFO` at this priority (1..=99).
    pub priority: Option<u8>,
    /// Lock all current and future pages in RAM (`mlockall(MCL_CURRENT | MCL_FUTURE)`).
    pub mlock: bool,
    /// Hold the CPU wake-up latency target (PM QoS, `/dev/cpu_dma_latency`) at this many µs
    /// for the whole process: [`hold_cpu_dma_latency`]. `None`: leave it alone.
    pub cpu_dma_latency_us: Option<u32>,
}

/// A real-time setting that was refused or could not be read back. [`apply`] records its
/// message in [`RtGranted::warnings`]; the other functions return it.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RtError {
    /// The CPU number is not below `CPU_SETSIZE`.
    #[error("affinity to CPU {cpu} refused (CPU number >= {setsize}): not pinned")]
    CpuOutOfRange {
        /// The requested CPU.
        cpu: usize,
        /// `CPU_SETSIZE`.
        setsize: usize,
    },
    /// `sched_setaffinity` failed.
    #[error("affinity to CPU {cpu} refused ({}): not pinned", errno_name(errno))]
    Affinity {
        /// The requested CPU.
        cpu: usize,
        /// The system call's error (named in the message, so not a `source`).
        errno: std::io::Error,
    },
    /// `sched_getaffinity` failed.
    #[error("affinity read-back failed ({})", errno_name(errno))]
    AffinityReadBack {
        /// The system call's error (named in the message, so not a `source`).
        errno: std::io::Error,
    },
    /// `SCHED_FIFO` at `priority` was refused.
    #[error("SCHED_FIFO {priority} refused ({reason}): running {running}")]
    Fifo {
        /// The requested priority.
        priority: u8,
        /// Why: an errno name (`EPERM`, ...) or the refusal's text.
        reason: String,
        /// The policy the thread runs under instead.
        running: String,
    },
    /// thread-priority refused the priority value 0 for `SCHED_OTHER`.
    #[error("{reason}")]
    PriorityValue {
        /// thread-priority's text.
        reason: String,
    },
    /// Switching to `SCHED_OTHER` was refused.
    #[error("SCHED_OTHER refused: {0}")]
    Normal(thread_priority::Error),
    /// `pthread_sigmask` failed.
    #[error("pthread_sigmask(SIG_BLOCK, {{SIGINT, SIGTERM, SIGHUP}})")]
    SignalMask(#[source] std::io::Error),
}

/// What a run maps and must be able to lock (iceoryx2's segments, the histograms, a trace of
/// a few hundred thousand rows): below this memory-lock limit `mlockall` is not attempted.
pub const MLOCK_NEEDED_BYTES: u64 = 512 << 20;

/// The memory-lock limit that applies to this process, bytes; `None` when it does not limit
/// it (RLIM_INFINITY, or CAP_IPC_LOCK: effective user root).
pub fn memlock_limit() -> Option<u64> {
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } == 0 {
        return None;
    }
    let mut r = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: `r` is a valid rlimit to write into.
    if unsafe { libc::getrlimit(libc::RLIMIT_MEMLOCK, &mut r) } != 0
        || r.rlim_cur == libc::RLIM_INFINITY
    {
        return None;
    }
    Some(r.rlim_cur)
}

/// Applies `req` to the calling thread, then reads back what is in force. Never fails: each
/// refused request adds a warning to [`RtGranted::warnings`] and the rest continues.
///
/// Call it from the thread that runs the loop, before spawning helper threads that should
/// inherit the affinity (the scheduling policy is per thread and is not changed for others).
/// After a successful mlockall, call [`prefault_stack`].
pub fn apply(req: &RtRequest) -> RtGranted {
    let mut warnings = Vec::new();

    if let Some(cpu) = req.cpu {
        if let Err(w) = set_affinity(cpu) {
            warnings.push(w.to_string());
        }
    }

    if let Some(prio) = req.priority {
        if let Err(w) = set_fifo(prio) {
            warnings.push(w.to_string());
        }
    }

    let mut mlock = false;
    let limit = memlock_limit();
    if req.mlock
        && let Some(bytes) = limit.filter(|&b| b < MLOCK_NEEDED_BYTES)
    {
        // MCL_FUTURE under a small limit would make every later mapping (the shared memory,
        // the trace) fail and the process abort: do not lock at all, say why
        warnings.push(format!(
            "mlockall skipped: the memory-lock limit is {} KiB, below the {} MiB a run maps (raise it with `ulimit -l unlimited`, or run as root); pages may be swapped or faulted in the loop",
            bytes / 1024,
            MLOCK_NEEDED_BYTES >> 20
        ));
    } else if req.mlock {
        // SAFETY: plain system call with constant flags.
        let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
        if rc == 0 {
            mlock = true;
        } else {
            let e = std::io::Error::last_os_error();
            warnings.push(format!(
                "mlockall(MCL_CURRENT|MCL_FUTURE) refused ({}): pages may be swapped or faulted in the loop",
                errno_name(&e)
            ));
        }
    }

    let cpu_dma_latency_us = req
        .cpu_dma_latency_us
        .and_then(|us| match hold_cpu_dma_latency(us) {
            Ok(held) => Some(held),
            Err(Some(w)) => {
                warnings.push(w);
                None
            }
            Err(None) => None,
        });

    // The smallest timer slack: without SCHED_FIFO the kernel would let every absolute sleep
    // end up to 50 µs late (measured: plant wake lateness p50 109 µs at SCHED_OTHER against
    // 61 µs at SCHED_FIFO, docs/results/extra/priority-*).
    // SAFETY: plain prctl with an integer argument.
    if unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong) } != 0 {
        let e = std::io::Error::last_os_error();
        warnings.push(format!(
            "PR_SET_TIMERSLACK 1 ns refused ({})",
            errno_name(&e)
        ));
    }
    // SAFETY: plain prctl; returns the slack or -1.
    let timer_slack_ns = i64::from(unsafe { libc::prctl(libc::PR_GET_TIMERSLACK) });

    // Read back.
    // SAFETY: pid 0 = the calling thread.
    let pol = unsafe { libc::sched_getscheduler(0) };
    let policy = if pol < 0 {
        let e = std::io::Error::last_os_error();
        warnings.push(format!("sched_getscheduler failed ({})", errno_name(&e)));
        "UNKNOWN".to_string()
    } else {
        policy_name(pol)
    };
    let mut param = libc::sched_param { sched_priority: 0 };
    // SAFETY: `param` is a valid, writable sched_param.
    let priority = if unsafe { libc::sched_getparam(0, &mut param) } == 0 {
        param.sched_priority
    } else {
        let e = std::io::Error::last_os_error();
        warnings.push(format!("sched_getparam failed ({})", errno_name(&e)));
        -1
    };
    let cpu = match get_affinity() {
        Ok(v) => Some(v),
        Err(w) => {
            warnings.push(w.to_string());
            None
        }
    };

    if let (Some(want), Some(set)) = (req.cpu, cpu.as_ref()) {
        if set.as_slice() != [want] && !warnings.iter().any(|w| w.starts_with("affinity")) {
            warnings.push(format!(
                "affinity to CPU {want} not in force: read back {set:?}"
            ));
        }
    }
    if let Some(want) = req.priority {
        let granted = policy == "SCHED_FIFO" && priority == i32::from(want);
        if !granted && !warnings.iter().any(|w| w.starts_with("SCHED_FIFO")) {
            warnings.push(format!(
                "SCHED_FIFO {want} not in force: read back {policy} {priority}"
            ));
        }
    }

    RtGranted {
        policy,
        priority,
        cpu,
        mlock,
        cpu_dma_latency_us,
        timer_slack_ns,
        warnings,
        seccomp: false,
    }
}

/// The open `/dev/cpu_dma_latency` of this process and the target written to it (or the
/// refusal, reported once).
static DMA_LATENCY: std::sync::OnceLock<Result<(std::fs::File, u32), String>> =
    std::sync::OnceLock::new();

/// Holds the CPU wake-up latency target at `us` µs until the process exits: opens
/// `/dev/cpu_dma_latency` and writes the target as a 32-bit integer (the PM QoS interface:
/// the kernel keeps the request while the file stays open, and applies the smallest of all
/// open requests; at 0 the CPUs stay out of the idle states whose exit takes longer, so a
/// wake-up does not pay for leaving deep idle, and the caches survive the wait). Needs write
/// access to the device (root, by default).
///
/// Returns the target held. Once per process: a later call returns the first call's target
/// (`Ok`) or `Err(None)` after a refusal, whose reason the first call returned as
/// `Err(Some(warning))`.
pub fn hold_cpu_dma_latency(us: u32) -> Result<u32, Option<String>> {
    let mut first = false;
    let held = DMA_LATENCY.get_or_init(|| {
        first = true;
        use std::io::Write as _;
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/cpu_dma_latency")
            .map_err(|e| {
                format!(
                    "cannot hold the CPU latency target at {us} µs: /dev/cpu_dma_latency: {} (run as root, or give --cpu-dma-latency-us off); idle CPUs may wake up later",
                    errno_name(&e)
                )
            })?;
        let v = i32::try_from(us).unwrap_or(i32::MAX);
        f.write_all(&v.to_ne_bytes()).map_err(|e| {
            format!(
                "cannot hold the CPU latency target at {us} µs: writing /dev/cpu_dma_latency: {}",
                errno_name(&e)
            )
        })?;
        Ok((f, us))
    });
    match held {
        Ok((_, us)) => Ok(*us),
        Err(w) if first => Err(Some(w.clone())),
        Err(_) => Err(None),
    }
}

/// The system-wide CPU latency target now in force, µs (read from `/dev/cpu_dma_latency`:
/// the smallest request of all processes, or the default 2 000 000 000 when none); `None`
/// when the device cannot be read.
pub fn cpu_dma_latency_in_force() -> Option<u32> {
    use std::io::Read as _;
    let mut f = std::fs::File::open("/dev/cpu_dma_latency").ok()?;
    let mut b = [0u8; 4];
    f.read_exact(&mut b).ok()?;
    u32::try_from(i32::from_ne_bytes(b)).ok()
}

fn set_affinity(cpu: usize) -> Result<(), RtError> {
    let setsize = libc::CPU_SETSIZE as usize;
    if cpu >= setsize {
        return Err(RtError::CpuOutOfRange { cpu, setsize });
    }
    // SAFETY: cpu_set_t is plain data; zeroed is the empty set.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    // SAFETY: cpu < CPU_SETSIZE was checked.
    unsafe { libc::CPU_SET(cpu, &mut set) };
    // SAFETY: `set` is a valid cpu_set_t of the given size; pid 0 = calling thread.
    let rc = unsafe { libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) };
    if rc != 0 {
        return Err(RtError::Affinity {
            cpu,
            errno: std::io::Error::last_os_error(),
        });
    }
    Ok(())
}

/// The calling thread's CPU affinity set (`sched_getaffinity`), in ascending order.
pub fn get_affinity() -> Result<Vec<usize>, RtError> {
    // SAFETY: cpu_set_t is plain data.
    let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
    // SAFETY: `set` is a valid, writable cpu_set_t of the given size.
    let rc =
        unsafe { libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) };
    if rc != 0 {
        return Err(RtError::AffinityReadBack {
            errno: std::io::Error::last_os_error(),
        });
    }
    Ok((0..libc::CPU_SETSIZE as usize)
        // SAFETY: i < CPU_SETSIZE.
        .filter(|&i| unsafe { libc::CPU_ISSET(i, &set) })
        .collect())
}

fn set_fifo(prio: u8) -> Result<(), RtError> {
    let refused = |why: &str| RtError::Fifo {
        priority: prio,
        reason: why.to_string(),
        running: current_policy(),
    };
    if !(1..=99).contains(&prio) {
        return Err(refused("priority outside 1..=99"));
    }
    let value = ThreadPriorityValue::try_from(prio).map_err(|e| refused(&e))?;
    match thread_priority::set_thread_priority_and_policy(
        thread_priority::thread_native_id(),
        ThreadPriority::Crossplatform(value),
        ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
    ) {
        Ok(()) => Ok(()),
        Err(thread_priority::Error::OS(code)) => Err(refused(&errno_name(
            &std::io::Error::from_raw_os_error(code),
        ))),
        Err(e) => Err(refused(&e.to_string())),
    }
}

/// Puts the calling thread back under `SCHED_OTHER` (for helper threads that inherited
/// SCHED_FIFO from the thread that spawned them but must never compete with the loop).
pub fn make_this_thread_normal() -> Result<(), RtError> {
    thread_priority::set_thread_priority_and_policy(
        thread_priority::thread_native_id(),
        ThreadPriority::Crossplatform(
            ThreadPriorityValue::try_from(0u8)
                .map_err(|reason| RtError::PriorityValue { reason })?,
        ),
        ThreadSchedulePolicy::Normal(thread_priority::NormalThreadSchedulePolicy::Other),
    )
    .map_err(RtError::Normal)
}

/// For a helper thread that must notice events promptly but never compete with the loop: if
/// it inherited SCHED_FIFO, it keeps SCHED_FIFO at priority 1, the lowest real-time priority
/// (below every loop unless the loop itself asked for 1), so that SCHED_OTHER work (builds,
/// other programs) cannot delay it by a scheduler slice; otherwise it stays as it is.
pub fn lower_this_thread_to_fifo_floor() -> Result<(), RtError> {
    // SAFETY: pid 0 = calling thread.
    if unsafe { libc::sched_getscheduler(0) } & !0x4000_0000 != libc::SCHED_FIFO {
        return Ok(());
    }
    let param = libc::sched_param { sched_priority: 1 };
    // SAFETY: pid 0 = calling thread; a valid sched_param.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } != 0 {
        return make_this_thread_normal();
    }
    Ok(())
}

fn current_policy() -> String {
    // SAFETY: pid 0 = calling thread.
    let p = unsafe { libc::sched_getscheduler(0) };
    if p < 0 {
        "UNKNOWN".into()
    } else {
        policy_name(p)
    }
}

fn policy_name(p: libc::c_int) -> String {
    const SCHED_RESET_ON_FORK: libc::c_int = 0x4000_0000;
    match p & !SCHED_RESET_ON_FORK {
        libc::SCHED_OTHER => "SCHED_OTHER".into(),
        libc::SCHED_FIFO => "SCHED_FIFO".into(),
        libc::SCHED_RR => "SCHED_RR".into(),
        libc::SCHED_BATCH => "SCHED_BATCH".into(),
        libc::SCHED_IDLE => "SCHED_IDLE".into(),
        6 => "SCHED_DEADLINE".into(),
        other => format!("UNKNOWN({other})"),
    }
}

/// "EPERM", "ENOMEM", ... for the common cases, else the OS message.
fn errno_name(e: &std::io::Error) -> String {
    match e.raw_os_error() {
        Some(libc::EPERM) => "EPERM".into(),
        Some(libc::ENOMEM) => "ENOMEM".into(),
        Some(libc::EINVAL) => "EINVAL".into(),
        Some(libc::ESRCH) => "ESRCH".into(),
        Some(libc::EAGAIN) => "EAGAIN".into(),
        _ => e.to_string(),
    }
}

/// Blocks SIGINT, SIGTERM and SIGHUP in the calling thread (`pthread_sigmask(SIG_BLOCK)`); threads it
/// creates afterwards inherit the mask.
///
/// A process-directed signal is delivered to one thread that does not block it, the main
/// thread first. The loop's `clock_nanosleep` or event wait is only interrupted (`EINTR`) if
/// the signal lands on the loop's thread, so call this in every other thread (or, if the loop
/// does not run on the main thread, in the main thread before spawning the others). The
/// termination flag itself is process-wide and is seen by every thread either way.
pub fn block_termination_signals() -> Result<(), RtError> {
    // SAFETY: sigset_t is plain data, initialised by sigemptyset before use.
    let mut set: libc::sigset_t = unsafe { std::mem::zeroed() };
    // SAFETY: `set` is a valid sigset_t; SIGINT/SIGTERM/SIGHUP are valid signal numbers.
    unsafe {
        libc::sigemptyset(&mut set);
        libc::sigaddset(&mut set, libc::SIGINT);
        libc::sigaddset(&mut set, libc::SIGTERM);
        libc::sigaddset(&mut set, libc::SIGHUP);
    }
    // SAFETY: valid set pointer; the old mask is not needed.
    let rc = unsafe { libc::pthread_sigmask(libc::SIG_BLOCK, &set, std::ptr::null_mut()) };
    if rc != 0 {
        return Err(RtError::SignalMask(std::io::Error::from_raw_os_error(rc)));
    }
    Ok(())
}

/// Unblocks SIGINT and SIGTERM in the calling thread (the loop thread, whose creator blocks
/// them while the loop runs: [`crate::lifecycle::on_loop_thread`]).
pub fn unblock_termination_signals() -> Result<(), RtError> {
    // SAFETY: sigset_t is plain data, initialised by sigemptyset before use.
    let mut set: libc::sigset_t = unsafe { std::mem::zeroed() };
    // SAFETY: `set` is a valid sigset_t; SIGINT/SIGTERM are valid signal numbers.
    unsafe {
        libc::sigemptyset(&mut set);
        libc::sigaddset(&mut set, libc::SIGINT);
        libc::sigaddset(&mut set, libc::SIGTERM);
    }
    // SAFETY: valid set pointer; the old mask is not needed.
    let rc = unsafe { libc::pthread_sigmask(libc::SIG_UNBLOCK, &set, std::ptr::null_mut()) };
    if rc != 0 {
        return Err(RtError::SignalMask(std::io::Error::from_raw_os_error(rc)));
    }
    Ok(())
}

/// Bytes of stack touched by [`prefault_stack`].
pub const PREFAULT_STACK_BYTES: usize = 256 * 1024;

/// Touches [`PREFAULT_STACK_BYTES`] (256 KiB) of the calling thread's stack, one write per
/// 4 KiB page, so that after `mlockall(MCL_FUTURE)` those pages are resident and the loop takes
/// no page fault when its stack grows. The thread's stack must be larger than 256 KiB (the
/// main thread has 8 MiB, std threads 2 MiB by default).
#[inline(never)]
pub fn prefault_stack() {
    let mut buf = [0u8; PREFAULT_STACK_BYTES];
    let mut i = 0;
    while i < PREFAULT_STACK_BYTES {
        // SAFETY: i < buf.len(); volatile so the writes are not optimised away.
        unsafe { std::ptr::write_volatile(buf.as_mut_ptr().add(i), 1) };
        i += 4096;
    }
    std::hint::black_box(&buf);
}

/// Collects [`MachineInfo`] (crate `runfiles`: read from `/proc` and `/sys`, so that the
/// offline tools report the machine the same way).
pub use runfiles::facts::machine_info;

#[cfg(test)]
mod tests {
    use super::*;
    use runfiles::facts::preemption_model;

    #[test]
    fn preemption_from_uname() {
        assert_eq!(preemption_model("#1 SMP PREEMPT_RT Tue"), "PREEMPT_RT");
        assert_eq!(preemption_model("#1 SMP PREEMPT Tue"), "PREEMPT");
        assert_eq!(preemption_model("#1 SMP Tue"), "NONE/VOLUNTARY");
        assert!(preemption_model("#1 SMP PREEMPT_DYNAMIC @0").starts_with("PREEMPT_DYNAMIC"));
    }

    #[test]
    fn policy_names() {
        assert_eq!(policy_name(libc::SCHED_FIFO), "SCHED_FIFO");
        assert_eq!(policy_name(libc::SCHED_OTHER | 0x4000_0000), "SCHED_OTHER");
    }

    #[test]
    fn refusals_keep_their_messages() {
        assert_eq!(
            set_affinity(libc::CPU_SETSIZE as usize)
                .unwrap_err()
                .to_string(),
            format!(
                "affinity to CPU {0} refused (CPU number >= {0}): not pinned",
                libc::CPU_SETSIZE
            )
        );
        let e = RtError::Affinity {
            cpu: 3,
            errno: std::io::Error::from_raw_os_error(libc::EPERM),
        };
        assert_eq!(
            e.to_string(),
            "affinity to CPU 3 refused (EPERM): not pinned"
        );
        let e = set_fifo(0).unwrap_err().to_string();
        assert!(
            e.starts_with("SCHED_FIFO 0 refused (priority outside 1..=99): running SCHED_"),
            "{e}"
        );
        let e = RtError::SignalMask(std::io::Error::from_raw_os_error(libc::EINVAL));
        assert_eq!(
            e.to_string(),
            "pthread_sigmask(SIG_BLOCK, {SIGINT, SIGTERM, SIGHUP})"
        );
        assert!(std::error::Error::source(&e).is_some());
    }

    #[test]
    fn machine_info_is_filled() {
        let m = machine_info();
        assert!(!m.kernel.is_empty());
        assert!(m.cpus >= 1);
    }

    #[test]
    fn empty_request_changes_nothing_and_reads_back() {
        let g = apply(&RtRequest::default());
        assert!(g.warnings.is_empty(), "{:?}", g.warnings);
        assert!(g.cpu.as_ref().is_some_and(|c| !c.is_empty()));
        assert!(!g.mlock);
        prefault_stack();
    }
}
