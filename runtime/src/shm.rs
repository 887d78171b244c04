//! The /dev/shm a process of the pair needs, checked before any shared memory is touched, and a
//! SIGBUS told in words.
//!
//! # Why
//!
//! /dev/shm is a tmpfs: a segment's pages are allocated when first touched, and a page that
//! cannot be allocated (the file system is full) is a SIGBUS, not an error code. With
//! `mlockall(MCL_FUTURE)` every page of every segment a process maps is touched at `mmap`, so
//! in a 64 KiB /dev/shm both processes died with SIGBUS during set-up (exit status 135,
//! nothing on stderr). [`check_need`] computes the process's need up front ([`need_bytes`])
//! and refuses (exit status 2, one line naming the need and the free space, `statvfs` of
//! /dev/shm) before a node exists; [`install_sigbus_handler`] turns a SIGBUS that still
//! happens (another program filling /dev/shm meanwhile, a segment truncated by its owner) into
//! one line and exit status 1.
//!
//! # The need, and how it was measured
//!
//! A pair in one domain at the settings of [`crate::transport`] (`BUFFER` 128,
//! `MAX_SUBSCRIBERS` 4, `MAX_WRITERS` 2, `MAX_NODES` 8, history 0, iceoryx2 0.10's defaults
//! of 2 borrowed samples per subscriber and 2 loaned samples per publisher) has these files in
//! /dev/shm (`ls -l /dev/shm` while a pair runs; `du` gives one 4 KiB page for each file but
//! the data segments):
//!
//! | file | bytes | made by |
//! |---|---|---|
//! | `…_node.0_10_0.global_mgmt` | 16 | the first node (node counter) |
//! | `….dynamic` ×2 (pub-sub) | 1 463 | the first opener of each pub-sub service |
//! | `….dynamic` ×2 (event) | 1 351 | the first opener of each event service |
//! | `….data`, torque publisher | 77 406 | the controller's publisher |
//! | `….data`, state publisher | 73 230 | the plant's publisher |
//! | `….connection` ×2 | 2 838 | one per publisher–subscriber pair |
//! | `….event_mgmt` ×2 | 2 103 | one per listener |
//!
//! A publisher's data segment holds `MAX_SUBSCRIBERS × (BUFFER + 2) + 0 + 2` = 522 chunks of
//! `round_up(48 + size_of payload, 8)` bytes (iceoryx2's 48-byte sample header; 144 B for the
//! 96-byte [`TorqueSample`], 136 B for the 88-byte [`StateSample`]), plus
//! [`DATA_SEGMENT_OVERHEAD`] bytes of allocator management: 522 × 144 + 2 238 = 77 406 and
//! 522 × 136 + 2 238 = 73 230, as measured. tmpfs allocates whole pages, so the pair's files
//! take 46 pages (184 KiB) once both run.
//!
//! Each process maps both data segments (its own publisher's and, through its subscriber, the
//! peer's), all four service segments, the node counter, its listener's segment and its
//! ports' connections: at most `MAX_SUBSCRIBERS` for its publisher and `MAX_WRITERS` for its
//! subscriber. Under `mlockall` every mapped page is backed at once. So one process's need is
//!
//! ```text
//! need = pages(data(StateSample)) + pages(data(TorqueSample))      19 + 18 pages
//!      + 2 pages(pub-sub service) + 2 pages(event service)         4 pages
//!      + (MAX_SUBSCRIBERS + MAX_WRITERS) pages(connection)         6 pages
//!      + pages(listener) + pages(node counter)                     2 pages
//!      = 49 pages = 196 KiB (4 KiB pages)
//! ```
//!
//! 12 KiB above what a running pair uses (it makes 2 connections, not 6); the test
//! `the_shm_need_covers_a_running_pair` in `tests/tests/hygiene.rs` checks that the need is
//! at least what a real pair's files take, and at most 16 KiB more. Pages the domain's files
//! already have (the peer started first) are not needed again: [`check_need`] counts this
//! user's files of the domain (their allocated blocks) against the need, up to its shared
//! part (everything but this process's own data segment and listener). Not counted: the
//! segments of a recorder or monitor (their own process), and a bridge's second publisher on
//! a service (the zenoh tunnel, docs/TWO_HOSTS.md), whose data segment this process would map
//! too.

use std::os::unix::fs::MetadataExt;
use std::sync::atomic::{AtomicBool, AtomicPtr, AtomicUsize, Ordering};

use common::wire::{StateSample, TorqueSample};

use crate::cli::UsageError;
use crate::transport::{BUFFER, MAX_SUBSCRIBERS, MAX_WRITERS, domain_prefix};

/// iceoryx2 0.10's publish-subscribe sample header before each payload, bytes.
pub const CHUNK_HEADER: usize = 48;
/// Samples a subscriber may hold and a publisher may loan (iceoryx2 0.10's defaults, which
/// the services keep).
pub const BORROWED_PER_SUBSCRIBER: usize = 2;
/// See [`BORROWED_PER_SUBSCRIBER`].
pub const LOANED_PER_PUBLISHER: usize = 2;
/// A data segment's bytes besides its chunks (the pool allocator's management and alignment
/// slack), measured at 522 chunks (module docs).
pub const DATA_SEGMENT_OVERHEAD: usize = 2238;
/// A pub-sub service's dynamic segment, bytes (measured).
pub const PUBSUB_SERVICE_BYTES: usize = 1463;
/// An event service's dynamic segment, bytes (measured).
pub const EVENT_SERVICE_BYTES: usize = 1351;
/// One publisher–subscriber connection, bytes (measured).
pub const CONNECTION_BYTES: usize = 2838;
/// One listener's segment (`….event_mgmt`), bytes (measured).
pub const LISTENER_BYTES: usize = 2103;
/// The domain's node counter, bytes.
pub const NODE_COUNTER_BYTES: usize = 16;

/// Chunks in one publisher's data segment: iceoryx2's
/// `max_subscribers × (buffer + borrowed) + history + loaned`, history 0.
pub const fn data_segment_chunks() -> usize {
    MAX_SUBSCRIBERS * (BUFFER + BORROWED_PER_SUBSCRIBER) + LOANED_PER_PUBLISHER
}

/// Bytes of the data segment of a publisher of `payload`-byte samples (module docs).
pub const fn data_segment_bytes(payload: usize) -> usize {
    data_segment_chunks() * (CHUNK_HEADER + payload).next_multiple_of(8) + DATA_SEGMENT_OVERHEAD
}

/// The memory page size.
fn page() -> u64 {
    // SAFETY: sysconf has no preconditions.
    let p = unsafe { libc::sysconf(libc::_SC_PAGESIZE) };
    if p > 0 { p as u64 } else { 4096 }
}

fn pages(bytes: usize) -> u64 {
    (bytes as u64).div_ceil(page()) * page()
}

/// The part of one process's need that is its own: its publisher's data segment and its
/// listener's segment (the peer never makes these).
fn own_bytes(tx_payload: usize) -> u64 {
    pages(data_segment_bytes(tx_payload)) + pages(LISTENER_BYTES)
}

/// /dev/shm bytes one process of the pair (plant or controller: the same files) needs with
/// nothing of the domain there yet, in whole pages (module docs: the formula).
pub fn need_bytes() -> u64 {
    let state = size_of::<StateSample>();
    let torque = size_of::<TorqueSample>();
    pages(data_segment_bytes(state))
        + pages(data_segment_bytes(torque))
        + 2 * pages(PUBSUB_SERVICE_BYTES)
        + 2 * pages(EVENT_SERVICE_BYTES)
        + (MAX_SUBSCRIBERS + MAX_WRITERS) as u64 * pages(CONNECTION_BYTES)
        + pages(LISTENER_BYTES)
        + pages(NODE_COUNTER_BYTES)
}

/// Free bytes in /dev/shm for this user (`statvfs`: `f_bavail × f_frsize`); `None` if it
/// cannot be asked.
pub fn free_bytes() -> Option<u64> {
    let dir =
        std::ffi::CString::new(iceoryx2_bb_posix::config::SHARED_MEMORY_DIRECTORY.to_string())
            .ok()?;
    // SAFETY: statvfs writes only into `s`; a zeroed statvfs is a valid value.
    let mut s: libc::statvfs = unsafe { std::mem::zeroed() };
    // SAFETY: a valid C string and a valid pointer to `s`.
    if unsafe { libc::statvfs(dir.as_ptr(), &mut s) } != 0 {
        return None;
    }
    Some(s.f_bavail as u64 * s.f_frsize as u64)
}

/// Bytes already allocated (`st_blocks × 512`) to this user's files of `domain` in /dev/shm.
pub fn domain_allocated_bytes(domain: &str) -> u64 {
    let prefix = domain_prefix(domain);
    let me = crate::files::euid();
    let dir = iceoryx2_bb_posix::config::SHARED_MEMORY_DIRECTORY.to_string();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    entries
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
        .filter_map(|e| e.metadata().ok())
        .filter(|m| m.uid() == me && m.is_file())
        .map(|m| m.blocks() * 512)
        .sum()
}

/// Refuses (exit status 2: a [`UsageError`] whose one line names the need and the free space)
/// a start whose /dev/shm cannot hold what this process will map ([`need_bytes`], less what
/// this user's files of `domain` already hold of its shared part). `tx_payload`: the size of
/// the sample this process publishes. Call before any node or segment exists. Passes when
/// `statvfs` cannot be asked.
pub fn check_need(domain: &str, tx_payload: usize) -> Result<(), UsageError> {
    let Some(free) = free_bytes() else {
        return Ok(());
    };
    let need = need_bytes();
    let shared = need - own_bytes(tx_payload);
    let there = domain_allocated_bytes(domain).min(shared);
    let still = need - there;
    if still <= free {
        return Ok(());
    }
    let kib = |b: u64| b.div_ceil(1024);
    let dir = iceoryx2_bb_posix::config::SHARED_MEMORY_DIRECTORY.to_string();
    let dir = dir.trim_end_matches('/');
    Err(UsageError(format!(
        "{dir} is too small for domain {domain:?}: this process needs {} KiB of shared memory{}, {} KiB are free; free space in {dir} or make it larger (e.g. `mount -o remount,size=64m {dir}`)",
        kib(still),
        if there > 0 {
            format!(" ({} KiB more are already there)", kib(there))
        } else {
            String::new()
        },
        kib(free),
    )))
}

static NAME_PTR: AtomicPtr<u8> = AtomicPtr::new(std::ptr::null_mut());
static NAME_LEN: AtomicUsize = AtomicUsize::new(0);
static IN_LOOP: AtomicBool = AtomicBool::new(false);

const SETUP_LINE: &[u8] = b": SIGBUS in set-up: /dev/shm is full or a segment was truncated (a shared-memory page could not be backed); free space in /dev/shm and start again\n";
const LOOP_LINE: &[u8] = b": SIGBUS in the loop: /dev/shm is full or a segment was truncated (a shared-memory page could not be backed); the run's results are lost\n";

extern "C" fn on_sigbus(_: libc::c_int) {
    let ptr = NAME_PTR.load(Ordering::Relaxed);
    let len = NAME_LEN.load(Ordering::Relaxed);
    let line = if IN_LOOP.load(Ordering::Relaxed) {
        LOOP_LINE
    } else {
        SETUP_LINE
    };
    // SAFETY: write(2) and _exit(2) are async-signal-safe; `ptr`/`len` come from a
    // `&'static str` (or are null/0), `line` is a static.
    unsafe {
        if !ptr.is_null() {
            libc::write(2, ptr.cast(), len);
        }
        libc::write(2, line.as_ptr().cast(), line.len());
        libc::_exit(1);
    }
}

/// Installs the SIGBUS handler: one line on stderr (`<process>: SIGBUS in set-up: /dev/shm is
/// full or a segment was truncated ...`, or `... in the loop ...` after [`entering_loop`]),
/// written with write(2) only, then `_exit(1)`. `process` prefixes the line (`plant-proc`).
pub fn install_sigbus_handler(process: &'static str) -> std::io::Result<()> {
    NAME_PTR.store(process.as_ptr().cast_mut(), Ordering::Relaxed);
    NAME_LEN.store(process.len(), Ordering::Relaxed);
    // SAFETY: a zeroed sigaction is valid; the handler is an `extern "C" fn(c_int)` that only
    // calls async-signal-safe functions.
    unsafe {
        let mut sa: libc::sigaction = std::mem::zeroed();
        sa.sa_sigaction = on_sigbus as extern "C" fn(libc::c_int) as libc::sighandler_t;
        libc::sigemptyset(&mut sa.sa_mask);
        if libc::sigaction(libc::SIGBUS, &sa, std::ptr::null_mut()) != 0 {
            return Err(std::io::Error::last_os_error());
        }
    }
    Ok(())
}

/// From now on a SIGBUS is reported as one in the loop (one relaxed store: the set-up is over).
pub fn entering_loop() {
    IN_LOOP.store(true, Ordering::Relaxed);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_segment_sizes_are_the_measured_ones() {
        assert_eq!(data_segment_chunks(), 522);
        assert_eq!(data_segment_bytes(size_of::<TorqueSample>()), 77_406);
        assert_eq!(data_segment_bytes(size_of::<StateSample>()), 73_230);
        if page() == 4096 {
            assert_eq!(need_bytes(), 196 * 1024);
        }
    }

    #[test]
    fn a_fresh_domain_fits_this_machines_dev_shm() {
        // the real /dev/shm is large here: the check passes for a fresh domain
        let d = format!("u{}-need", std::process::id());
        assert!(check_need(&d, size_of::<StateSample>()).is_ok());
        assert!(free_bytes().is_some());
    }

    #[test]
    fn a_sigbus_is_one_line_and_exit_status_1() {
        let mut fds = [0; 2];
        // SAFETY: pipe writes two descriptors into `fds`.
        assert_eq!(unsafe { libc::pipe(fds.as_mut_ptr()) }, 0);
        // SAFETY: the child calls only async-signal-safe functions (dup2, sigaction, raise,
        // write, _exit) before it ends.
        let pid = unsafe { libc::fork() };
        assert!(pid >= 0);
        if pid == 0 {
            // SAFETY: in the child: async-signal-safe calls only (see above).
            unsafe {
                libc::dup2(fds[1], 2);
                let _ = install_sigbus_handler("test-proc");
                libc::raise(libc::SIGBUS);
                libc::_exit(99);
            }
        }
        // SAFETY: closing our copy of the write end; reading into a local buffer.
        unsafe { libc::close(fds[1]) };
        let mut buf = vec![0u8; 512];
        let mut n = 0usize;
        loop {
            // SAFETY: `buf[n..]` has room for `buf.len() - n` bytes.
            let r = unsafe { libc::read(fds[0], buf[n..].as_mut_ptr().cast(), buf.len() - n) };
            if r <= 0 || n == buf.len() {
                break;
            }
            n += r as usize;
        }
        let mut status = 0;
        // SAFETY: waiting for our own child.
        unsafe { libc::waitpid(pid, &mut status, 0) };
        let line = String::from_utf8_lossy(&buf[..n]).into_owned();
        assert!(libc::WIFEXITED(status), "{status:#x}");
        assert_eq!(libc::WEXITSTATUS(status), 1);
        assert!(
            line.starts_with(
                "test-proc: SIGBUS in set-up: /dev/shm is full or a segment was truncated"
            ),
            "{line}"
        );
        assert_eq!(line.lines().count(), 1);
    }
}
