//! What a process knows about itself and its machine, as plain data for the reports: the
//! real-time set-up as granted ([`RtGranted`]), the machine ([`MachineInfo`]), the cost of a
//! timestamp ([`TimerOverhead`]), the kernel's counters of the loop thread
//! ([`ThreadActivity`]), the loop's times ([`LoopTime`]) and the facts a process carries to
//! its report ([`ProcessFacts`]). The real-time layer (crate `runtime`) fills them, except
//! [`machine_info`], which reads `/proc` and `/sys` with std alone so that the offline tools
//! describe a machine the same way.

use serde::{Deserialize, Serialize};

/// What is in force after `runtime::rt::apply`, read back from the kernel for the calling thread.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct RtGranted {
    /// Scheduling policy read back with `sched_getscheduler`: `"SCHED_FIFO"`, `"SCHED_RR"`,
    /// `"SCHED_OTHER"`, `"SCHED_BATCH"`, `"SCHED_IDLE"`, `"SCHED_DEADLINE"` or `"UNKNOWN(n)"`.
    pub policy: String,
    /// Static priority read back with `sched_getparam` (0 for the non-RT policies, -1 if it
    /// could not be read).
    pub priority: i32,
    /// The CPU affinity set read back with `sched_getaffinity` (the CPUs the thread may run on;
    /// all online CPUs when not pinned); `None` if it could not be read.
    pub cpu: Option<Vec<usize>>,
    /// Whether `mlockall(MCL_CURRENT | MCL_FUTURE)` succeeded in this call.
    pub mlock: bool,
    /// The CPU wake-up latency target this process holds, µs (`/dev/cpu_dma_latency`, see
    /// `runtime::rt::hold_cpu_dma_latency`); `null` when it holds none (not asked, or refused: then a
    /// warning says why).
    pub cpu_dma_latency_us: Option<u32>,
    /// The calling thread's timer slack, ns, read back with `prctl(PR_GET_TIMERSLACK)` after
    /// `runtime::rt::apply` set it to 1 ns (-1 if it could not be read). The kernel lets a SCHED_OTHER
    /// thread's timers expire up to this late to batch wake-ups (50 µs by default); a
    /// SCHED_FIFO thread has none (reads back 0). Needs no privilege.
    pub timer_slack_ns: i64,
    /// One entry per request that was refused or could not be verified, e.g.
    /// `"SCHED_FIFO 80 refused (EPERM): running SCHED_OTHER"`.
    pub warnings: Vec<String>,
    /// Whether the loop thread ran under the kernel-enforced system-call allow-list
    /// (`runtime::seccomp`; `false` with `--no-seccomp`, when the loop did not run, for the
    /// plant's wake probe, and in files written before it existed).
    #[serde(default)]
    pub seccomp: bool,
}

/// The machine a run was measured on, for the report.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct MachineInfo {
    /// Kernel release (`uname -r`).
    pub kernel: String,
    /// Preemption model: from `/sys/kernel/debug/sched/preempt` when readable (the active mode
    /// of a `PREEMPT_DYNAMIC` kernel, e.g. `"PREEMPT_DYNAMIC (active: full)"`), else from
    /// `uname -v`: `"PREEMPT_RT"`, `"PREEMPT_DYNAMIC"` (plus `preempt=` from the kernel command
    /// line if given), `"PREEMPT"`, or `"NONE/VOLUNTARY"`.
    pub preemption: String,
    /// `model name` from `/proc/cpuinfo` (empty if absent).
    pub cpu_model: String,
    /// Online CPUs (`sysconf(_SC_NPROCESSORS_ONLN)`).
    pub cpus: usize,
    /// Host name (`uname -n`).
    pub hostname: String,
}

/// The cost of one timestamp: the difference between two back-to-back `runtime::clock::now_ns` calls, in ns
/// (`CLOCK_MONOTONIC`). Report it beside every duration measured with two timestamps (e.g.
/// compute time), since such a duration includes one timestamp's cost.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct TimerOverhead {
    /// Number of back-to-back pairs measured.
    pub samples: usize,
    /// Smallest difference of a pair (ns).
    pub min_ns: u64,
    /// Median difference of a pair (ns).
    pub p50_ns: u64,
    /// Largest difference of a pair (ns); includes any preemption that hit a pair.
    pub max_ns: u64,
}

/// Counters of the calling thread between two instants. All are event counts of the kernel
/// for that one thread (other threads of the process are not included).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct ThreadActivity {
    /// `read`-family system calls (`read`, `readv`, `pread64`, `preadv`; `syscr` of
    /// `/proc/thread-self/io`).
    pub read_syscalls: u64,
    /// `write`-family system calls (`write`, `writev`, `pwrite64`, `pwritev`; `syscw`). Printing
    /// anything counts here.
    pub write_syscalls: u64,
    /// Bytes passed to `read`-family calls (`rchar`), from any file, pipe or terminal.
    pub bytes_read: u64,
    /// Bytes passed to `write`-family calls (`wchar`).
    pub bytes_written: u64,
    /// Minor page faults (`ru_minflt`): a page mapped without I/O. With `mlockall` and the
    /// pre-faulted stack and pool these should be 0 in steady state.
    pub minor_faults: u64,
    /// Major page faults (`ru_majflt`): a page read from disk.
    pub major_faults: u64,
    /// Voluntary context switches (`ru_nvcsw`): every blocking sleep or wait (one or more per
    /// cycle is expected).
    pub voluntary_switches: u64,
    /// Involuntary context switches (`ru_nivcsw`): the thread was preempted (by a
    /// higher-priority thread, RT throttling or the tick of a non-RT policy).
    pub involuntary_switches: u64,
}

impl ThreadActivity {
    /// The counts of `self` less those of the earlier snapshot `o` (saturating).
    pub fn minus(self, o: Self) -> Self {
        Self {
            read_syscalls: self.read_syscalls.saturating_sub(o.read_syscalls),
            write_syscalls: self.write_syscalls.saturating_sub(o.write_syscalls),
            bytes_read: self.bytes_read.saturating_sub(o.bytes_read),
            bytes_written: self.bytes_written.saturating_sub(o.bytes_written),
            minor_faults: self.minor_faults.saturating_sub(o.minor_faults),
            major_faults: self.major_faults.saturating_sub(o.major_faults),
            voluntary_switches: self.voluntary_switches.saturating_sub(o.voluntary_switches),
            involuntary_switches: self
                .involuntary_switches
                .saturating_sub(o.involuntary_switches),
        }
    }
}

/// What a process knows about itself at the end of a run, besides its measurements.
#[derive(Debug, Clone)]
pub struct ProcessFacts {
    /// `"plant"` or `"controller"`.
    pub process: &'static str,
    /// RT set-up as granted.
    pub rt: RtGranted,
    /// Timer overhead measured at start-up.
    pub timer_overhead: TimerOverhead,
    /// Dead nodes cleaned at start-up.
    pub stale_nodes_cleaned: u64,
    /// The process's command line (argv).
    pub cmdline: Vec<String>,
    /// When the RT start-up began, UTC, RFC 3339.
    pub start_time: String,
    /// Whether the loop thread is to run under the seccomp allow-list (`runtime::seccomp`);
    /// `true` unless the process was given `--no-seccomp`.
    pub seccomp: bool,
}

/// Wall and thread-CPU time of a loop, and what the kernel counted for the loop thread
/// (`runtime::activity`), for the process report's `loop_*` fields. All zero when the loop did
/// not run.
#[derive(Debug, Default, Clone, Copy)]
pub struct LoopTime {
    /// Wall time of the loop, ns (CLOCK_MONOTONIC).
    pub wall_ns: u64,
    /// CPU time of the loop thread, ns (CLOCK_THREAD_CPUTIME_ID).
    pub cpu_ns: u64,
    /// The kernel's counters for the loop thread over the loop (`None` where unavailable).
    pub activity: Option<ThreadActivity>,
    /// Whether the loop ran under the seccomp allow-list (the filter was installed).
    pub seccomp: bool,
}

/// Collects [`MachineInfo`] from `/proc` and `/sys` (the same values as `uname` and
/// `sysconf(_SC_NPROCESSORS_ONLN)`). Never fails: unreadable items are empty strings / 0.
pub fn machine_info() -> MachineInfo {
    let read = |p: &str| {
        std::fs::read_to_string(p)
            .map(|s| s.trim().to_string())
            .unwrap_or_default()
    };
    let kernel = read("/proc/sys/kernel/osrelease");
    let version = read("/proc/sys/kernel/version");
    let hostname = read("/proc/sys/kernel/hostname");
    let preemption = preemption_model(&version);
    let cpu_model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_default();
    let cpus = cpu_list_len(&read("/sys/devices/system/cpu/online"));
    MachineInfo {
        kernel,
        preemption,
        cpu_model,
        cpus,
        hostname,
    }
}

/// The number of CPUs in a kernel CPU list (`0-1`, `0,2-3`; 0 if it does not parse).
pub fn cpu_list_len(list: &str) -> usize {
    let mut n = 0;
    for part in list.split(',').filter(|p| !p.is_empty()) {
        let (a, b) = part.split_once('-').unwrap_or((part, part));
        match (a.trim().parse::<usize>(), b.trim().parse::<usize>()) {
            (Ok(a), Ok(b)) if b >= a => n += b - a + 1,
            _ => return 0,
        }
    }
    n
}

/// The preemption model ([`MachineInfo::preemption`]) from the active mode of a
/// `PREEMPT_DYNAMIC` kernel when readable, else from `uname -v` (`uname_v`).
pub fn preemption_model(uname_v: &str) -> String {
    if let Ok(s) = std::fs::read_to_string("/sys/kernel/debug/sched/preempt") {
        // e.g. "none voluntary (full) lazy": the active mode is in parentheses.
        let active = s
            .split_whitespace()
            .find(|w| w.starts_with('(') && w.ends_with(')'))
            .map(|w| w.trim_matches(|c| c == '(' || c == ')').to_string());
        if let Some(a) = active {
            return format!("PREEMPT_DYNAMIC (active: {a})");
        }
    }
    let words: Vec<&str> = uname_v.split_whitespace().collect();
    if words.contains(&"PREEMPT_RT") {
        return "PREEMPT_RT".into();
    }
    if words.contains(&"PREEMPT_DYNAMIC") {
        let cmdline = std::fs::read_to_string("/proc/cmdline").unwrap_or_default();
        return match cmdline
            .split_whitespace()
            .find_map(|w| w.strip_prefix("preempt="))
        {
            Some(m) => format!("PREEMPT_DYNAMIC (preempt={m} on the command line)"),
            None => "PREEMPT_DYNAMIC".into(),
        };
    }
    if words.contains(&"PREEMPT") {
        return "PREEMPT".into();
    }
    "NONE/VOLUNTARY".into()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cpu_lists_count_their_cpus() {
        assert_eq!(cpu_list_len("0-1"), 2);
        assert_eq!(cpu_list_len("0,2-3"), 3);
        assert_eq!(cpu_list_len("0"), 1);
        assert_eq!(cpu_list_len("x"), 0);
    }
}
