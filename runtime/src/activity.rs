//! What the kernel counted for the loop thread while it ran the loop: read/write system calls
//! and their bytes (`/proc/thread-self/io`), page faults and context switches
//! (`getrusage(RUSAGE_THREAD)`), plus the thread's name while it runs the loop.
//!
//! This is the run-time evidence, in every report, that one cycle prints nothing and does no
//! file I/O: any `write(2)` to a terminal, pipe or file (an `eprintln!`, a log line, a trace
//! flush) counts in `write_syscalls` and `bytes_written`; any `read(2)` counts in
//! `read_syscalls`. iceoryx2's shared memory is plain loads and stores, and its event
//! notifications are `sendto`/`recvfrom` on a Unix datagram socket, which the kernel does not
//! count as file I/O. The integration tests assert zero for both processes, and
//! `tests/tests/rt_syscalls.rs` checks the complete set of system calls with `strace`.
//!
//! The window opens `/proc/thread-self/io` once, before its opening snapshot, and keeps it open
//! to the closing one (the loop thread's seccomp filter allows a `pread64` of that descriptor
//! and nothing else of the kind: [`crate::seccomp`]). A snapshot reads it with exactly one
//! `pread64(2)` at offset 0 into a stack buffer (no allocation); the kernel formats the file
//! before it accounts that read, so the snapshot that opens the window adds exactly one read
//! syscall and its byte count to the window, and [`Window::stop`] subtracts exactly that.

use std::ffi::CStr;
use std::fs::File;
use std::os::fd::AsRawFd;
use std::os::unix::fs::FileExt;

pub use runfiles::facts::ThreadActivity;

/// The I/O part of a snapshot and the length of the one `read` that produced it.
#[derive(Debug, Clone, Copy)]
struct IoSnap {
    syscr: u64,
    syscw: u64,
    rchar: u64,
    wchar: u64,
    len: u64,
}

fn read_io(f: Option<&File>) -> Option<IoSnap> {
    let mut buf = [0u8; 512];
    let n = f?.read_at(&mut buf, 0).ok()?;
    let text = std::str::from_utf8(&buf[..n]).ok()?;
    let field = |name: &str| -> Option<u64> {
        text.lines()
            .find_map(|l| l.strip_prefix(name)?.strip_prefix(':'))
            .and_then(|v| v.trim().parse().ok())
    };
    Some(IoSnap {
        syscr: field("syscr")?,
        syscw: field("syscw")?,
        rchar: field("rchar")?,
        wchar: field("wchar")?,
        len: n as u64,
    })
}

fn rusage() -> Option<libc::rusage> {
    // SAFETY: rusage is plain data; getrusage fills it for the calling thread.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: `u` is a valid, writable rusage.
    (unsafe { libc::getrusage(libc::RUSAGE_THREAD, &mut u) } == 0).then_some(u)
}

fn activity(io: IoSnap, ru: &libc::rusage) -> ThreadActivity {
    ThreadActivity {
        read_syscalls: io.syscr,
        write_syscalls: io.syscw,
        bytes_read: io.rchar,
        bytes_written: io.wchar,
        minor_faults: ru.ru_minflt as u64,
        major_faults: ru.ru_majflt as u64,
        voluntary_switches: ru.ru_nvcsw as u64,
        involuntary_switches: ru.ru_nivcsw as u64,
    }
}

/// Sets the calling thread's name (`prctl(PR_SET_NAME)`, at most 15 bytes are kept); it shows
/// in `ps -L`, `top -H`, `/proc/PID/task/TID/comm` and in `strace`'s output.
pub fn set_thread_name(name: &CStr) {
    // SAFETY: PR_SET_NAME reads a NUL-terminated string; `name` is one.
    unsafe { libc::prctl(libc::PR_SET_NAME, name.as_ptr()) };
}

/// The calling thread's name (`prctl(PR_GET_NAME)`), as the 16-byte buffer the kernel fills.
fn thread_name() -> [u8; 16] {
    let mut buf = [0u8; 16];
    // SAFETY: PR_GET_NAME writes at most 16 bytes, NUL included, into the buffer.
    unsafe { libc::prctl(libc::PR_GET_NAME, buf.as_mut_ptr()) };
    buf
}

/// The calling thread's name, as text (lossy).
pub fn thread_name_string() -> String {
    let buf = thread_name();
    CStr::from_bytes_until_nul(&buf)
        .map(|c| c.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// The name the loop thread carries while it runs the loop: `plant-rt` or `controller-rt`.
pub fn rt_thread_name(process: &str) -> &'static CStr {
    if process == "plant" {
        c"plant-rt"
    } else {
        c"controller-rt"
    }
}

/// A measurement window on the calling thread: [`Window::start`] just before the loop,
/// [`Window::stop`] just after it, on the same thread. The thread carries `name` in between.
#[derive(Debug)]
pub struct Window {
    file: Option<File>,
    io0: Option<IoSnap>,
    ru0: Option<libc::rusage>,
    old_name: [u8; 16],
}

/// The first step of a [`Window`]: the calling thread's `/proc/thread-self/io` opened, no
/// snapshot taken yet ([`Window::open`]).
#[derive(Debug)]
pub struct OpenWindow {
    file: Option<File>,
}

impl OpenWindow {
    /// The descriptor the snapshots read (`None` where `/proc/thread-self/io` cannot be opened).
    pub fn fd(&self) -> Option<i32> {
        self.file.as_ref().map(AsRawFd::as_raw_fd)
    }

    /// Takes the opening snapshot, runs `seal` (the loop thread installs its seccomp filter
    /// there: after the last call the filter would refuse, before the renaming that starts the
    /// traced window), then names the thread `name`.
    pub fn start_sealed(self, name: &CStr, seal: impl FnOnce()) -> Window {
        let old_name = thread_name();
        let io0 = read_io(self.file.as_ref());
        let ru0 = rusage();
        seal();
        set_thread_name(name);
        Window {
            file: self.file,
            io0,
            ru0,
            old_name,
        }
    }
}

impl Window {
    /// Opens the calling thread's counters file, for [`OpenWindow::start_sealed`].
    pub fn open() -> OpenWindow {
        OpenWindow {
            file: File::open("/proc/thread-self/io").ok(),
        }
    }

    /// Takes the opening snapshot, then names the thread `name` (so that in a system-call
    /// trace the renaming marks the start of exactly the measured code).
    pub fn start(name: &CStr) -> Self {
        Self::open().start_sealed(name, || ())
    }

    /// Takes the closing snapshot, restores the thread's name and returns what happened on the
    /// thread in between (`None` where `/proc/thread-self/io` or `getrusage` is unavailable).
    pub fn stop(self) -> Option<ThreadActivity> {
        if let Ok(old) = CStr::from_bytes_until_nul(&self.old_name) {
            set_thread_name(old);
        }
        let ru1 = rusage();
        let io1 = read_io(self.file.as_ref());
        let (io0, io1, ru0, ru1) = (self.io0?, io1?, self.ru0?, ru1?);
        // the opening snapshot's own read() is accounted after it formatted the file: remove it
        let opening = IoSnap {
            syscr: io0.syscr + 1,
            rchar: io0.rchar + io0.len,
            ..io0
        };
        Some(activity(io1, &ru1).minus(activity(opening, &ru0)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::{Read, Write};

    #[test]
    fn an_empty_window_counts_no_io() {
        let w = Window::start(c"t-empty");
        let a = w.stop().expect("/proc/thread-self/io is readable");
        assert_eq!(a.read_syscalls, 0, "{a:?}");
        assert_eq!(a.write_syscalls, 0, "{a:?}");
        assert_eq!(a.bytes_read, 0, "{a:?}");
        assert_eq!(a.bytes_written, 0, "{a:?}");
    }

    #[test]
    fn a_write_and_a_read_in_the_window_are_counted_exactly() {
        let path = std::env::temp_dir().join(format!("activity-{}", std::process::id()));
        let mut f = std::fs::File::create(&path).unwrap();
        let w = Window::start(c"t-io");
        f.write_all(b"0123456789").unwrap();
        let mut r = std::fs::File::open(&path).unwrap();
        let mut buf = [0u8; 4];
        r.read_exact(&mut buf).unwrap();
        let a = w.stop().unwrap();
        std::fs::remove_file(&path).unwrap();
        assert_eq!((a.write_syscalls, a.bytes_written), (1, 10), "{a:?}");
        assert_eq!((a.read_syscalls, a.bytes_read), (1, 4), "{a:?}");
    }

    #[test]
    fn the_thread_carries_the_name_inside_the_window_only() {
        std::thread::spawn(|| {
            let before = thread_name();
            let w = Window::start(c"t-named");
            assert_eq!(&thread_name()[..8], b"t-named\0");
            w.stop();
            assert_eq!(thread_name(), before);
        })
        .join()
        .unwrap();
    }
}
