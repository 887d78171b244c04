//! [`LOOP_SYSCALLS`], the one list of the system calls a loop thread may make (see the module
//! docs of [`super`]), with their classes and allowed arguments, and the names of the calls the
//! SIGSYS report may meet.

/// Why a system call is on the list (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Class {
    /// Every cycle makes these: the only calls `rt_syscalls.rs` allows in steady state.
    Steady,
    /// A peer coming or going (iceoryx2's connection updates inside the loop).
    ConnectionUpdate,
    /// A signal delivered to the loop thread, and the SIGSYS report itself.
    Signal,
    /// The end of the loop and of its thread.
    Exit,
}

/// A descriptor the filter learns when it is built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fd {
    /// The duplicate of stderr that only the SIGSYS report writes to.
    Report,
    /// The loop thread's open `/proc/thread-self/io` ([`crate::activity`]).
    Activity,
}

/// The arguments a system call is allowed with (the low 32 bits of the argument are compared:
/// every restricted argument is an `int`).
#[derive(Debug, Clone, Copy)]
pub enum Args {
    /// Any arguments.
    Any,
    /// Argument `.0` (0-based) is one of `.1`.
    OneOf(u8, &'static [u64]),
    /// Argument `.0` masked with `.1` equals `.2`.
    Masked(u8, u64, u64),
    /// Argument `.0` is the descriptor `.1`.
    Fd(u8, Fd),
}

/// One entry of [`LOOP_SYSCALLS`].
#[derive(Debug, Clone, Copy)]
pub struct LoopSyscall {
    /// The system call's name (as `strace` prints it).
    pub name: &'static str,
    /// Its number on this architecture (`libc::SYS_*`).
    pub nr: i64,
    /// Why it is allowed.
    pub class: Class,
    /// Which arguments.
    pub args: Args,
    /// One line on why the loop thread makes it.
    pub why: &'static str,
}

const fn sys(
    name: &'static str,
    nr: i64,
    class: Class,
    args: Args,
    why: &'static str,
) -> LoopSyscall {
    LoopSyscall {
        name,
        nr,
        class,
        args,
        why,
    }
}

use Class::{ConnectionUpdate, Exit, Signal, Steady};

/// The system calls a loop thread may make: the one table of the filter and of
/// `tests/tests/rt_syscalls.rs` (module docs). A call may appear in more than one class.
pub const LOOP_SYSCALLS: &[LoopSyscall] = &[
    sys(
        "clock_nanosleep",
        libc::SYS_clock_nanosleep,
        Steady,
        Args::Any,
        "the absolute-time sleep (plant's schedule, controller's hybrid wake-up)",
    ),
    sys(
        "ppoll",
        libc::SYS_ppoll,
        Steady,
        Args::Any,
        "a blocking wait on an iceoryx2 event socket (with an hrtimer timeout)",
    ),
    sys(
        "sendto",
        libc::SYS_sendto,
        Steady,
        Args::Any,
        "an iceoryx2 event notification (a Unix datagram)",
    ),
    sys(
        "recvfrom",
        libc::SYS_recvfrom,
        Steady,
        Args::Any,
        "draining iceoryx2 event notifications",
    ),
    sys(
        "openat",
        libc::SYS_openat,
        ConnectionUpdate,
        Args::Masked(2, libc::O_NOFOLLOW as u64, libc::O_NOFOLLOW as u64),
        "opening a peer's shared-memory segment (glibc's shm_open adds O_NOFOLLOW; File::open does not)",
    ),
    sys(
        "newfstatat",
        libc::SYS_newfstatat,
        ConnectionUpdate,
        Args::Masked(3, libc::AT_EMPTY_PATH as u64, libc::AT_EMPTY_PATH as u64),
        "the size of an opened segment (fstat of the descriptor: AT_EMPTY_PATH)",
    ),
    sys(
        "fcntl",
        libc::SYS_fcntl,
        ConnectionUpdate,
        Args::OneOf(
            1,
            &[
                libc::F_GETFD as u64,
                libc::F_GETFL as u64,
                libc::F_SETFL as u64,
            ],
        ),
        "iceoryx2 checks a new descriptor (F_GETFD) and makes an event socket non-blocking",
    ),
    sys(
        "ftruncate",
        libc::SYS_ftruncate,
        ConnectionUpdate,
        Args::Any,
        "sizing a connection segment this side creates (open-or-create, when it gets there first)",
    ),
    sys(
        "mmap",
        libc::SYS_mmap,
        ConnectionUpdate,
        Args::Masked(3, 0x0f, libc::MAP_SHARED as u64),
        "mapping a peer's segment (MAP_SHARED only: an allocation's private mapping is refused)",
    ),
    sys(
        "munmap",
        libc::SYS_munmap,
        ConnectionUpdate,
        Args::Any,
        "unmapping a departed peer's segment",
    ),
    sys(
        "fchmod",
        libc::SYS_fchmod,
        ConnectionUpdate,
        Args::Any,
        "iceoryx2 makes a segment 0600 before it removes it",
    ),
    sys(
        "unlink",
        libc::SYS_unlink,
        ConnectionUpdate,
        Args::Any,
        "removing a departed peer's connection segment (glibc's shm_unlink)",
    ),
    sys(
        "close",
        libc::SYS_close,
        ConnectionUpdate,
        Args::Any,
        "closing a segment's or an event socket's descriptor",
    ),
    sys(
        "socket",
        libc::SYS_socket,
        ConnectionUpdate,
        Args::OneOf(0, &[libc::AF_UNIX as u64]),
        "a Unix datagram socket to a new peer's event listener",
    ),
    sys(
        "connect",
        libc::SYS_connect,
        ConnectionUpdate,
        Args::Any,
        "connecting that socket to the listener's path",
    ),
    sys(
        "futex",
        libc::SYS_futex,
        ConnectionUpdate,
        Args::Any,
        "a shared-memory lock of the service held by the peer during an update",
    ),
    sys(
        "sched_yield",
        libc::SYS_sched_yield,
        ConnectionUpdate,
        Args::Any,
        "iceoryx2's adaptive wait while a peer finishes creating a segment",
    ),
    sys(
        "mprotect",
        libc::SYS_mprotect,
        ConnectionUpdate,
        Args::OneOf(2, &[(libc::PROT_READ | libc::PROT_WRITE) as u64]),
        "glibc's malloc growing the thread's arena for a connection's bookkeeping",
    ),
    sys(
        "madvise",
        libc::SYS_madvise,
        ConnectionUpdate,
        Args::OneOf(2, &[libc::MADV_DONTNEED as u64]),
        "glibc's malloc giving freed arena pages back",
    ),
    sys(
        "rt_sigreturn",
        libc::SYS_rt_sigreturn,
        Signal,
        Args::Any,
        "the return from a signal handler (SIGINT/SIGTERM set the stop flag on this thread)",
    ),
    sys(
        "exit_group",
        libc::SYS_exit_group,
        Signal,
        Args::Any,
        "a second SIGINT ends the process at once (status 130) from its handler",
    ),
    sys(
        "write",
        libc::SYS_write,
        Signal,
        Args::Fd(0, Fd::Report),
        "the SIGSYS report's one line, to its own duplicate of stderr (stderr itself is refused)",
    ),
    sys(
        "tgkill",
        libc::SYS_tgkill,
        Signal,
        Args::OneOf(2, &[libc::SIGSYS as u64]),
        "the SIGSYS report re-raising SIGSYS after its line",
    ),
    sys(
        "prctl",
        libc::SYS_prctl,
        Exit,
        Args::OneOf(0, &[libc::PR_SET_NAME as u64]),
        "the thread gives its RT name back (the end marker of rt_syscalls.rs)",
    ),
    sys(
        "getrusage",
        libc::SYS_getrusage,
        Exit,
        Args::OneOf(0, &[libc::RUSAGE_THREAD as u64]),
        "the closing activity snapshot: faults and context switches of the thread",
    ),
    sys(
        "pread64",
        libc::SYS_pread64,
        Exit,
        Args::Fd(0, Fd::Activity),
        "the closing activity snapshot: /proc/thread-self/io, opened before the filter",
    ),
    sys(
        "clock_gettime",
        libc::SYS_clock_gettime,
        Exit,
        Args::OneOf(
            0,
            &[
                libc::CLOCK_THREAD_CPUTIME_ID as u64,
                libc::CLOCK_MONOTONIC as u64,
            ],
        ),
        "the loop's CPU time (no vDSO for it); CLOCK_MONOTONIC where the vDSO falls back",
    ),
    sys(
        "close",
        libc::SYS_close,
        Exit,
        Args::Fd(0, Fd::Activity),
        "closing /proc/thread-self/io after the closing snapshot",
    ),
    sys(
        "rt_sigprocmask",
        libc::SYS_rt_sigprocmask,
        Exit,
        Args::Any,
        "glibc blocks the signals of a thread that ends",
    ),
    sys(
        "madvise",
        libc::SYS_madvise,
        Exit,
        Args::OneOf(2, &[libc::MADV_DONTNEED as u64]),
        "glibc gives the ended thread's unused stack back",
    ),
    sys(
        "futex",
        libc::SYS_futex,
        Exit,
        Args::Any,
        "the thread's end wakes the thread that joins it",
    ),
    sys(
        "munmap",
        libc::SYS_munmap,
        Exit,
        Args::Any,
        "glibc frees the ended thread's thread-local blocks",
    ),
    sys(
        "sigaltstack",
        libc::SYS_sigaltstack,
        Exit,
        Args::Any,
        "std removes the ended thread's stack-overflow signal stack (then munmaps it)",
    ),
    sys("exit", libc::SYS_exit, Exit, Args::Any, "the thread ends"),
];

/// The names of the [`Class::Steady`] calls: what `rt_syscalls.rs` allows between the loop
/// thread's two renamings.
pub fn steady_names() -> Vec<&'static str> {
    LOOP_SYSCALLS
        .iter()
        .filter(|s| s.class == Steady)
        .map(|s| s.name)
        .collect()
}

/// Names of the calls a loop is most likely to make by mistake, for the SIGSYS line (the
/// table's own names are looked up first).
const SUSPECTS: &[(i64, &str)] = &[
    (libc::SYS_read, "read"),
    (libc::SYS_readv, "readv"),
    (libc::SYS_writev, "writev"),
    (libc::SYS_pwrite64, "pwrite64"),
    (libc::SYS_lseek, "lseek"),
    (libc::SYS_getpid, "getpid"),
    (libc::SYS_gettid, "gettid"),
    (libc::SYS_brk, "brk"),
    (libc::SYS_mremap, "mremap"),
    (libc::SYS_ioctl, "ioctl"),
    (libc::SYS_fsync, "fsync"),
    (libc::SYS_fdatasync, "fdatasync"),
    (libc::SYS_nanosleep, "nanosleep"),
    (libc::SYS_getrandom, "getrandom"),
    (libc::SYS_statx, "statx"),
    (libc::SYS_getdents64, "getdents64"),
    (libc::SYS_rt_sigaction, "rt_sigaction"),
    (libc::SYS_clone, "clone"),
    (libc::SYS_clone3, "clone3"),
    (libc::SYS_kill, "kill"),
    (libc::SYS_sched_setscheduler, "sched_setscheduler"),
    (libc::SYS_sched_setaffinity, "sched_setaffinity"),
    (libc::SYS_mlock, "mlock"),
    (libc::SYS_flock, "flock"),
    (libc::SYS_unlinkat, "unlinkat"),
    (libc::SYS_recvmsg, "recvmsg"),
    (libc::SYS_sendmsg, "sendmsg"),
    #[cfg(target_arch = "x86_64")]
    (libc::SYS_open, "open"),
    #[cfg(target_arch = "x86_64")]
    (libc::SYS_poll, "poll"),
    #[cfg(target_arch = "x86_64")]
    (libc::SYS_stat, "stat"),
    #[cfg(target_arch = "x86_64")]
    (libc::SYS_fstat, "fstat"),
];

/// The name of system call `nr` as far as this module knows it (`"?"` otherwise: look it up
/// with `ausyscall NR`).
pub fn syscall_name(nr: i64) -> &'static str {
    LOOP_SYSCALLS
        .iter()
        .map(|s| (s.nr, s.name))
        .chain(SUSPECTS.iter().copied())
        .find(|&(n, _)| n == nr)
        .map_or("?", |(_, name)| name)
}
