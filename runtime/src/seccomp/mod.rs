//! The loop thread's system-call allow-list, enforced by the kernel (seccomp-BPF).
//!
//! # One table
//!
//! [`LOOP_SYSCALLS`] is the only list of the system calls a loop thread (`plant-rt`,
//! `controller-rt`) may make, each with its number, its [`Class`], the arguments it is allowed
//! with ([`Args`]) and a one-line why. Two readers use it:
//!
//! - the filter ([`LoopFilter`]): built from every entry, installed on the loop thread after
//!   its set-up, just before the first cycle;
//! - `tests/tests/rt_syscalls.rs`: its steady-state assertion allows exactly the
//!   [`Class::Steady`] names ([`steady_names`]: `clock_nanosleep`, `ppoll`, `sendto`,
//!   `recvfrom`) between the thread's two renamings, whatever the other classes allow.
//!
//! The other classes are what the loop thread does besides its cycles, measured with
//! `strace -f` on both loop threads while a recorder attached and left, while the controller
//! was SIGKILLed and replaced (the plant's side), while the plant was SIGKILLed and restarted
//! (the controller's side) and with a SIGINT delivered to the loop (docs/SUPERVISION.md,
//! "seccomp"):
//!
//! - [`Class::ConnectionUpdate`]: a peer coming or going makes iceoryx2 open, map, stat and
//!   close the peer's shared-memory segments, remove a departed peer's connection segment and
//!   open a datagram socket to a new event listener, from inside the loop's
//!   `update_connections`. Measured: `openat`, `newfstatat`, `fcntl`, `mmap`, `munmap`,
//!   `fchmod`, `unlink`, `close`, `socket`, `connect`. Added from the source (the same code
//!   path when this side gets there first, or when the peer holds a lock): `ftruncate`,
//!   `futex`, `sched_yield`, and glibc's malloc growing or trimming the thread's arena
//!   (`mprotect`, `madvise`).
//! - [`Class::Signal`]: SIGINT/SIGTERM land on the loop thread (the other threads block them):
//!   `rt_sigreturn` after the flag handler, `exit_group` for a second SIGINT (status 130); and
//!   the two calls of the SIGSYS report below.
//! - [`Class::Exit`]: the end of the loop and of its thread: the thread's name given back
//!   (`prctl(PR_SET_NAME)`, the end marker of the strace test), the closing activity snapshot
//!   (`getrusage`, `pread64` of `/proc/thread-self/io`, opened before the filter), the thread's
//!   CPU clock (`clock_gettime`: no vDSO for it), and glibc's thread exit (`rt_sigprocmask`,
//!   `madvise` of the unused stack, `futex` to wake the joining thread, `exit`).
//!
//! Arguments are restricted where the calls the loop needs are a recognisable subset: e.g.
//! `openat` only with `O_NOFOLLOW` (glibc's `shm_open`, iceoryx2's only way to open a file
//! here, always adds it; `std::fs::File::open` never does, so file I/O is still refused),
//! `mmap` only `MAP_SHARED` (an anonymous private mapping, i.e. a large allocation, is
//! refused), `write` only to the report's own descriptor (a print to stderr is refused),
//! `prctl` only `PR_SET_NAME`.
//!
//! # Why a dedicated thread
//!
//! A filter applies to the thread that installs it (no `SECCOMP_FILTER_FLAG_TSYNC`) and to
//! the threads it creates afterwards, and can never be removed. So each process runs its loop
//! on a thread of its own whose end is the loop's end ([`crate::lifecycle::drive`]): the main
//! thread spawns it after the set-up and joins it, then writes the results (file I/O the
//! filter would refuse). The helper threads (peer watch, event printer, progress, wake
//! probe) exist before it and are not filtered.
//!
//! # What happens to anything else: SIGSYS, with one line
//!
//! A call outside the list is not executed: the filter returns `SECCOMP_RET_TRAP`, and the
//! kernel sends SIGSYS to the loop thread. The handler ([`LoopFilter::install`] sets it, process-wide,
//! `SA_RESETHAND`) writes one line to stderr with the call's number and name, e.g.
//!
//! ```text
//! plant-proc: the loop thread made system call 39 (getpid), outside the allow-list (runtime::seccomp); killed by SIGSYS
//! ```
//!
//! then re-raises SIGSYS on the thread (`tgkill`); the disposition is the default again, so the
//! process ends by SIGSYS (status 128 + 31 in a shell) as soon as the handler returns. This
//! was chosen over `SECCOMP_RET_KILL_PROCESS`, which ends the process the same way but
//! silently: the number is then only in the kernel's audit log, if audit is on. The handler
//! is async-signal-safe (no allocation, no lock: a stack buffer and one `write(2)` to a
//! duplicate of stderr that only it uses, which the filter allows). If SIGSYS is blocked or
//! the handler cannot run, the kernel kills the process with SIGSYS itself: a forbidden call
//! never completes either way. Consequence: a panic on the loop thread (its message is a
//! `write` to stderr) is reported as system call 1 (`write`); rerun with `--no-seccomp` to see
//! the message.
//!
//! # Turning it off, and the test hook
//!
//! `--no-seccomp` (both processes, [`crate::cli::RtFlags`]) runs the loop without the filter;
//! the report says which (`rt.seccomp` in plant.json/controller.json/report.json, `seccomp
//! on|off` in report.txt).
//!
//! The test of the kill (`tests/tests/seccomp.rs`) needs the loop itself to make a forbidden
//! call. The hidden hook for it is the environment variable [`SELFTEST_ENV`]
//! (`PENDULUM_RT_SECCOMP_SELFTEST=getpid@K`): the loop thread then calls `getpid` (a raw
//! system call) at cycle K. It cannot be set by accident: it is not a flag, its value must be
//! exactly `getpid@K` (K >= 1; any other value refuses the run), and a process that has it
//! says so on stderr before the loop.

use std::collections::BTreeMap;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicI32, AtomicU64, Ordering};

use seccompiler::{
    BpfProgram, SeccompAction, SeccompCmpArgLen, SeccompCmpOp, SeccompCondition, SeccompFilter,
    SeccompRule,
};

mod table;

pub use table::*;

/// Why the filter could not be built or installed (one line, naming the step).
#[derive(Debug, thiserror::Error)]
pub enum SeccompError {
    /// seccompiler refused the table (a bug of the table) or this architecture.
    #[error("building the seccomp filter: {0}")]
    Build(String),
    /// The kernel refused `prctl(PR_SET_NO_NEW_PRIVS)` or `seccomp(SECCOMP_SET_MODE_FILTER)`.
    #[error("installing the seccomp filter: {0}")]
    Install(String),
    /// `sigaction(SIGSYS)` failed.
    #[error("installing the SIGSYS report handler: {0}")]
    Handler(std::io::Error),
}

/// The filter of [`LOOP_SYSCALLS`], compiled for the descriptors it names, ready for
/// [`LoopFilter::install`] on the loop thread.
#[derive(Debug)]
pub struct LoopFilter {
    prog: BpfProgram,
    process: &'static str,
    report_fd: i32,
}

fn condition(arg: u8, op: SeccompCmpOp, value: u64) -> Result<SeccompCondition, SeccompError> {
    SeccompCondition::new(arg, SeccompCmpArgLen::Dword, op, value)
        .map_err(|e| SeccompError::Build(e.to_string()))
}

fn rule(c: SeccompCondition) -> Result<SeccompRule, SeccompError> {
    SeccompRule::new(vec![c]).map_err(|e| SeccompError::Build(e.to_string()))
}

/// The duplicate of stderr that only the SIGSYS report writes to (made once per process,
/// close-on-exec, never closed); -1 if stderr is closed.
pub fn report_fd() -> i32 {
    static FD: OnceLock<i32> = OnceLock::new();
    // SAFETY: F_DUPFD_CLOEXEC duplicates descriptor 2 onto the lowest free one >= 3 (or fails).
    *FD.get_or_init(|| unsafe { libc::fcntl(2, libc::F_DUPFD_CLOEXEC, 3) })
}

impl LoopFilter {
    /// Compiles [`LOOP_SYSCALLS`] for `process`'s loop thread: `activity_fd` is the thread's
    /// open `/proc/thread-self/io` (`None`: the calls on it are not allowed). Allocates: call
    /// it before the real-time section.
    pub fn build(process: &'static str, activity_fd: Option<i32>) -> Result<Self, SeccompError> {
        let report_fd = report_fd();
        let mut rules: BTreeMap<i64, Vec<SeccompRule>> = BTreeMap::new();
        // numbers any of whose entries allows every argument: an empty rule list matches all
        let mut unconditional: Vec<i64> = Vec::new();
        for s in LOOP_SYSCALLS {
            let mut add = |c: SeccompCondition| -> Result<(), SeccompError> {
                rules.entry(s.nr).or_default().push(rule(c)?);
                Ok(())
            };
            match s.args {
                Args::Any => unconditional.push(s.nr),
                Args::OneOf(arg, values) => {
                    for &v in values {
                        add(condition(arg, SeccompCmpOp::Eq, v)?)?;
                    }
                }
                Args::Masked(arg, mask, value) => {
                    add(condition(arg, SeccompCmpOp::MaskedEq(mask), value)?)?;
                }
                Args::Fd(arg, which) => {
                    let fd = match which {
                        Fd::Report => Some(report_fd).filter(|&fd| fd >= 0),
                        Fd::Activity => activity_fd,
                    };
                    // no descriptor: nothing of this entry can match
                    if let Some(fd) = fd {
                        add(condition(arg, SeccompCmpOp::Eq, fd as u64)?)?;
                    }
                }
            }
        }
        for nr in unconditional {
            rules.insert(nr, Vec::new());
        }
        let arch = std::env::consts::ARCH
            .try_into()
            .map_err(|e: seccompiler::BackendError| SeccompError::Build(e.to_string()))?;
        let filter = SeccompFilter::new(rules, SeccompAction::Trap, SeccompAction::Allow, arch)
            .map_err(|e| SeccompError::Build(e.to_string()))?;
        let prog: BpfProgram = filter
            .try_into()
            .map_err(|e: seccompiler::BackendError| SeccompError::Build(e.to_string()))?;
        Ok(Self {
            prog,
            process,
            report_fd,
        })
    }

    /// Installs the SIGSYS report handler (process-wide) and then the filter on the calling
    /// thread, for good. No allocation. After this the thread may only make the calls of
    /// [`LOOP_SYSCALLS`].
    pub fn install(&self) -> Result<(), SeccompError> {
        let _ = REPORT.set(Report {
            process: self.process,
        });
        REPORT_FD.store(self.report_fd, Ordering::Relaxed);
        // SAFETY: getpid and gettid have no preconditions.
        let (pid, tid) = unsafe { (libc::getpid(), libc::gettid()) };
        PID.store(pid, Ordering::Relaxed);
        TID.store(tid, Ordering::Relaxed);
        install_handler().map_err(SeccompError::Handler)?;
        seccompiler::apply_filter(&self.prog).map_err(|e| SeccompError::Install(e.to_string()))
    }
}

/// What the SIGSYS handler knows (set before the filter is installed).
#[derive(Debug)]
struct Report {
    process: &'static str,
}

static REPORT: OnceLock<Report> = OnceLock::new();
static REPORT_FD: AtomicI32 = AtomicI32::new(-1);
static PID: AtomicI32 = AtomicI32::new(0);
static TID: AtomicI32 = AtomicI32::new(0);

/// `si_code` of a SIGSYS sent by seccomp (`SYS_SECCOMP`).
const SYS_SECCOMP: libc::c_int = 1;

/// The head of a `siginfo_t` for SIGSYS (`_sigsys` of the kernel's union, 64-bit layout).
#[repr(C)]
struct SigsysInfo {
    signo: libc::c_int,
    errno: libc::c_int,
    code: libc::c_int,
    call_addr: *mut libc::c_void,
    syscall: libc::c_int,
    arch: libc::c_uint,
}

/// A line built in a stack buffer (no allocation: usable in a signal handler).
struct Line {
    buf: [u8; 256],
    len: usize,
}

impl Line {
    fn push(&mut self, s: &[u8]) {
        for &b in s {
            if self.len < self.buf.len() {
                self.buf[self.len] = b;
                self.len += 1;
            }
        }
    }

    fn number(&mut self, mut n: u64) {
        let mut digits = [0u8; 20];
        let mut i = digits.len();
        loop {
            i -= 1;
            digits[i] = b'0' + (n % 10) as u8;
            n /= 10;
            if n == 0 {
                break;
            }
        }
        self.push(&digits[i..]);
    }
}

/// The report line for system call `nr` (see the module docs).
fn report_line(process: &str, nr: i64) -> Line {
    let mut l = Line {
        buf: [0; 256],
        len: 0,
    };
    l.push(process.as_bytes());
    l.push(b"-proc: the loop thread made system call ");
    if nr < 0 {
        l.push(b"-");
    }
    l.number(nr.unsigned_abs());
    l.push(b" (");
    l.push(syscall_name(nr).as_bytes());
    l.push(b"), outside the allow-list (runtime::seccomp); killed by SIGSYS\n");
    l
}

extern "C" fn on_sigsys(_sig: libc::c_int, info: *mut libc::siginfo_t, _ctx: *mut libc::c_void) {
    // SAFETY: the kernel passes a valid siginfo_t; a SIGSYS's has the `_sigsys` layout.
    let info = unsafe { &*info.cast::<SigsysInfo>() };
    if info.code == SYS_SECCOMP {
        let process = REPORT.get().map_or("pendulum-rt", |r| r.process);
        let line = report_line(process, i64::from(info.syscall));
        // SAFETY: writes `len` initialised bytes of the stack buffer; async-signal-safe.
        unsafe {
            libc::write(
                REPORT_FD.load(Ordering::Relaxed),
                line.buf.as_ptr().cast(),
                line.len,
            )
        };
    }
    // SA_RESETHAND made the disposition the default again: the SIGSYS raised here is delivered
    // as soon as this handler returns, and ends the process
    // SAFETY: tgkill with this process's id and the loop thread's id; async-signal-safe.
    unsafe {
        libc::syscall(
            libc::SYS_tgkill,
            PID.load(Ordering::Relaxed),
            TID.load(Ordering::Relaxed),
            libc::SIGSYS,
        )
    };
}

fn install_handler() -> std::io::Result<()> {
    // SAFETY: sigaction is plain data, fully initialised below; the handler has the
    // SA_SIGINFO signature.
    unsafe {
        let mut sa: libc::sigaction = std::mem::zeroed();
        sa.sa_sigaction = on_sigsys as *const () as usize;
        sa.sa_flags = libc::SA_SIGINFO | libc::SA_RESETHAND;
        libc::sigemptyset(&mut sa.sa_mask);
        if libc::sigaction(libc::SIGSYS, &sa, std::ptr::null_mut()) != 0 {
            return Err(std::io::Error::last_os_error());
        }
    }
    Ok(())
}

/// The environment variable of the hidden test hook (module docs): `getpid@K`.
pub const SELFTEST_ENV: &str = "PENDULUM_RT_SECCOMP_SELFTEST";

/// The cycle at which the loop makes its forbidden call (0: never).
static SELFTEST_AT: AtomicU64 = AtomicU64::new(0);

/// Reads [`SELFTEST_ENV`] (before the loop): `Ok(Some(K))` when it arms the hook, `Ok(None)`
/// when it is unset, an error naming the value otherwise.
pub fn arm_selftest_from_env() -> Result<Option<u64>, String> {
    let Some(v) = std::env::var_os(SELFTEST_ENV) else {
        return Ok(None);
    };
    let k = v
        .to_str()
        .and_then(|s| s.strip_prefix("getpid@"))
        .and_then(|k| k.parse::<u64>().ok())
        .filter(|&k| k >= 1)
        .ok_or_else(|| format!("{SELFTEST_ENV}={v:?}: the only value is getpid@K (K >= 1)"))?;
    SELFTEST_AT.store(k, Ordering::Relaxed);
    Ok(Some(k))
}

/// The hook's place in a loop, once per cycle `k`: one relaxed load when unarmed; at the armed
/// cycle, a raw `getpid` system call (outside the allow-list).
#[inline]
pub fn selftest_point(k: u64) {
    let at = SELFTEST_AT.load(Ordering::Relaxed);
    if at != 0 && k == at {
        // SAFETY: getpid has no preconditions (made raw: glibc does not cache it, and the
        // filter must see it).
        unsafe { libc::syscall(libc::SYS_getpid) };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_steady_state_is_the_four_calls() {
        assert_eq!(
            steady_names(),
            ["clock_nanosleep", "ppoll", "sendto", "recvfrom"]
        );
    }

    #[test]
    fn every_entry_has_a_why_and_no_entry_is_repeated_in_its_class() {
        for (i, s) in LOOP_SYSCALLS.iter().enumerate() {
            assert!(!s.why.is_empty(), "{}", s.name);
            assert!(
                !LOOP_SYSCALLS[..i]
                    .iter()
                    .any(|o| o.nr == s.nr && o.class == s.class),
                "{} twice in {:?}",
                s.name,
                s.class
            );
            assert!(
                LOOP_SYSCALLS
                    .iter()
                    .all(|o| o.nr != s.nr || o.name == s.name),
                "{}: one number, one name",
                s.name
            );
        }
    }

    #[test]
    fn the_report_line_names_the_call() {
        let l = report_line("plant", libc::SYS_getpid);
        let text = std::str::from_utf8(&l.buf[..l.len]).unwrap();
        assert_eq!(
            text,
            format!(
                "plant-proc: the loop thread made system call {} (getpid), outside the allow-list (runtime::seccomp); killed by SIGSYS\n",
                libc::SYS_getpid
            )
        );
        let l = report_line("controller", 99_999);
        assert!(
            std::str::from_utf8(&l.buf[..l.len])
                .unwrap()
                .contains("call 99999 (?)")
        );
    }

    #[test]
    fn the_filter_builds_with_and_without_the_activity_descriptor() {
        LoopFilter::build("plant", Some(7)).unwrap();
        LoopFilter::build("plant", None).unwrap();
    }

    #[test]
    fn a_filtered_thread_runs_sleeps_and_ends_normally() {
        // the thread ends through the Exit class (glibc's and std's thread exit): if a call of
        // it were missing, this test process would die by SIGSYS
        let filter = LoopFilter::build("plant", None).unwrap();
        let r = std::thread::scope(|s| {
            s.spawn(|| {
                // the thread's first malloc maps its arena: before the filter, as the loop does
                drop(std::hint::black_box(vec![0u8; 100]));
                filter.install().unwrap();
                let t = crate::clock::now_ns() + 1_000_000;
                crate::clock::sleep_until_ns(t);
                let v: Vec<u8> = vec![1; 32];
                v.len() + crate::clock::thread_cpu_ns().min(1) as usize
            })
            .join()
        });
        assert_eq!(r.unwrap(), 33);
    }

    #[test]
    fn the_selftest_value_is_exact() {
        // the parser only (the variable is not set in the test process)
        assert_eq!(arm_selftest_from_env(), Ok(None));
    }
}
