//! Liveness of the peer process: iceoryx2's node registry tells *who* the peer is, the kernel
//! tells *when* it ends.
//!
//! A [`PeerWatch`] thread (not real-time) finds the peer's live iceoryx2 nodes in the domain
//! (`Node::list`, nodes named `"plant"` or `"controller"`), takes each one's process id from
//! its `UniqueNodeId` and opens a *pidfd* for it (`pidfd_open(2)`, Linux ≥ 5.3). It then blocks
//! in `poll(2)` on those descriptors: the kernel makes a pidfd readable the instant its process
//! exits, however it ends (clean exit, SIGKILL, crash), so a dead peer is noticed within
//! microseconds of its death, not after a polling interval. It then looks at the peer's node
//! again: a node left in iceoryx2's `Dead` state means the process died without leaving the
//! domain (killed, crashed); the watch counts a *death*, removes the dead node's resources
//! (`Node::try_cleanup_dead_nodes`, which also releases its ports so that a new peer can take
//! its place) and records the time. A process that exited cleanly removed its node itself;
//! that is counted as a *leave*.
//!
//! Discovery of a new peer (none known yet, or a new controller taking over) is a short poll of
//! the node registry (every [`DISCOVERY_INTERVAL`]); detection of its end is not polled.
//!
//! The real-time loop reads the counters with one relaxed atomic load each: no lock, no system
//! call. The thread runs SCHED_OTHER (it lowers itself if it inherited SCHED_FIFO), blocks
//! SIGINT/SIGTERM (they stay with the loop thread), allocates and does file I/O freely.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

use anyhow::{Context, Result};
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;

/// How often the watch looks for a new peer node in the registry (discovery only; the end of
/// a known peer is signalled by the kernel at once).
pub const DISCOVERY_INTERVAL: Duration = Duration::from_millis(20);

/// What the watch has seen, shared with the loop (all relaxed atomics, latched counts).
#[derive(Debug, Default)]
pub struct PeerEvents {
    /// Peer processes that died without leaving the domain (SIGKILL, crash).
    pub deaths: AtomicU64,
    /// Peer processes that exited after leaving the domain cleanly.
    pub leaves: AtomicU64,
    /// CLOCK_MONOTONIC time (ns) at which the last death or leave was noticed (0: never).
    pub last_end_ns: AtomicU64,
    /// Dead nodes removed.
    pub cleaned: AtomicU64,
    /// Peer nodes found alive in this host's registry and taken under watch (0: the peer was
    /// never seen on this host; with samples arriving, it is on another host, behind a bridge).
    pub found: AtomicU64,
}

impl PeerEvents {
    /// Whether the peer's process was ever found in this host's registry (false: it is on
    /// another host, behind a bridge, or never came). One relaxed load.
    #[inline]
    pub fn peer_found_here(&self) -> bool {
        self.found.load(Ordering::Acquire) > 0
    }

    /// Deaths + leaves: changes whenever a peer process ended. One relaxed load each.
    #[inline]
    pub fn ends(&self) -> u64 {
        self.deaths.load(Ordering::Acquire) + self.leaves.load(Ordering::Acquire)
    }
}

/// The watch thread; dropping it stops it.
#[derive(Debug)]
pub struct PeerWatch {
    events: Arc<PeerEvents>,
    stop: Arc<AtomicBool>,
    handle: Option<std::thread::JoinHandle<()>>,
}

/// `pidfd_open(pid, 0)`; `None` if the process is already gone or the kernel lacks pidfds.
fn pidfd_open(pid: libc::pid_t) -> Option<libc::c_int> {
    // SAFETY: a plain system call with two integer arguments; the returned descriptor is owned
    // by the caller and closed by `close_fd`.
    let fd = unsafe { libc::syscall(libc::SYS_pidfd_open, pid, 0) };
    (fd >= 0).then_some(fd as libc::c_int)
}

fn close_fd(fd: libc::c_int) {
    // SAFETY: `fd` came from pidfd_open and is closed exactly once.
    unsafe { libc::close(fd) };
}

/// Nodes named `name` in the domain of `config`: (node id, pid) of the live ones, and the ids
/// of the dead ones.
fn peer_nodes(config: &iceoryx2::config::Config, name: &str) -> (Vec<(u128, i32)>, Vec<u128>) {
    let mut alive = Vec::new();
    let mut dead = Vec::new();
    let named = |d: &Option<iceoryx2::node::NodeDetails>| {
        d.as_ref().is_some_and(|d| d.name().as_str() == name)
    };
    let _ = Node::<ipc::Service>::list(config, |state| {
        match &state {
            NodeState::Alive(view) if named(view.details()) => {
                if let Ok(pid) = view.id().pid::<ipc::Service>() {
                    alive.push((view.id().value(), pid.value()));
                }
            }
            NodeState::Dead(view) if named(view.details()) => dead.push(view.id().value()),
            _ => {}
        }
        CallbackProgression::Continue
    });
    (alive, dead)
}

/// Removes the domain's dead nodes (their ports, services' registrations, files); returns how
/// many.
fn cleanup_dead(domain: &str, config: &iceoryx2::config::Config) -> u64 {
    let mut cfg = config.clone();
    cfg.global.node.cleanup_dead_nodes_on_creation = false;
    match crate::transport::create_node(domain, &cfg, "peer-watch clean-up") {
        Ok(node) => node.try_cleanup_dead_nodes().cleanups,
        Err(_) => 0,
    }
}

impl PeerWatch {
    /// Starts watching the processes whose nodes are named `peer` (`"plant"` or
    /// `"controller"`) in `domain`.
    pub fn start(domain: &str, peer: &'static str) -> Result<Self> {
        let config = crate::transport::domain_config(domain)?;
        let domain = domain.to_string();
        let events = Arc::new(PeerEvents::default());
        let stop = Arc::new(AtomicBool::new(false));
        let (ev, st) = (Arc::clone(&events), Arc::clone(&stop));
        let handle = std::thread::Builder::new()
            .name("peer-watch".into())
            .spawn(move || {
                let _ = crate::rt::block_termination_signals();
                // prompt, never above the loop: SCHED_FIFO 1 if the process is SCHED_FIFO
                let _ = crate::rt::lower_this_thread_to_fifo_floor();
                watch(&domain, &config, peer, &ev, &st);
            })
            .context("spawning the peer-watch thread")?;
        Ok(Self {
            events,
            stop,
            handle: Some(handle),
        })
    }

    /// The counters the loop reads.
    pub fn events(&self) -> Arc<PeerEvents> {
        Arc::clone(&self.events)
    }

    /// Whether a peer was found dead (killed or crashed) at least once.
    pub fn peer_died(&self) -> bool {
        self.events.deaths.load(Ordering::Relaxed) > 0
    }
}

fn watch(
    domain: &str,
    config: &iceoryx2::config::Config,
    peer: &str,
    ev: &PeerEvents,
    stop: &AtomicBool,
) {
    // the peers being watched: (node id, pidfd); dead node ids already counted
    let mut watched: Vec<(u128, libc::c_int)> = Vec::new();
    let mut counted: Vec<u128> = Vec::new();
    // counts the dead nodes not counted yet, removes them; returns how many were new
    let mut reap = |dead: &[u128], noticed: u64| -> u64 {
        let new: Vec<u128> = dead
            .iter()
            .copied()
            .filter(|id| !counted.contains(id))
            .collect();
        if new.is_empty() {
            return 0;
        }
        counted.extend(&new);
        ev.last_end_ns.store(noticed, Ordering::Relaxed);
        ev.deaths.fetch_add(new.len() as u64, Ordering::Release);
        ev.cleaned
            .fetch_add(cleanup_dead(domain, config), Ordering::Relaxed);
        new.len() as u64
    };
    while !stop.load(Ordering::Relaxed) {
        let (alive, dead) = peer_nodes(config, peer);
        // a peer that died before we could watch it
        reap(&dead, crate::clock::now_ns());
        for (id, pid) in alive {
            if !watched.iter().any(|(w, _)| *w == id)
                && let Some(fd) = pidfd_open(pid)
            {
                watched.push((id, fd));
                ev.found.fetch_add(1, Ordering::Release);
            }
        }
        if watched.is_empty() {
            std::thread::sleep(DISCOVERY_INTERVAL);
            continue;
        }
        let mut fds: Vec<libc::pollfd> = watched
            .iter()
            .map(|&(_, fd)| libc::pollfd {
                fd,
                events: libc::POLLIN,
                revents: 0,
            })
            .collect();
        // SAFETY: `fds` is a valid array of `fds.len()` pollfd entries.
        let rc = unsafe {
            libc::poll(
                fds.as_mut_ptr(),
                fds.len() as libc::nfds_t,
                DISCOVERY_INTERVAL.as_millis() as libc::c_int,
            )
        };
        if rc <= 0 {
            continue;
        }
        let noticed = crate::clock::now_ns();
        let mut ended = Vec::new();
        for i in (0..fds.len()).rev() {
            if fds[i].revents != 0 {
                close_fd(watched[i].1);
                ended.push(watched.remove(i).0);
            }
        }
        // died (left its node behind, now Dead) or left (removed its node itself)?
        let (_, dead) = peer_nodes(config, peer);
        let died = ended.iter().filter(|id| dead.contains(id)).count() as u64;
        reap(&dead, noticed);
        let left = ended.len() as u64 - died;
        if left > 0 {
            ev.last_end_ns.store(noticed, Ordering::Relaxed);
            ev.leaves.fetch_add(left, Ordering::Release);
        }
    }
    for (_, fd) in watched {
        close_fd(fd);
    }
}

impl Drop for PeerWatch {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// A new random 64-bit *incarnation* id for this process (never 0), from the kernel's
/// `getrandom(2)`: every process start gets its own, carried in every sample it sends, so that
/// its peer can tell a restarted process from the one it knew.
pub fn new_incarnation() -> u64 {
    loop {
        let mut v = 0u64;
        // SAFETY: writes at most 8 bytes into `v`, which is 8 bytes long.
        let n = unsafe { libc::getrandom((&raw mut v).cast(), 8, 0) };
        if n == 8 && v != 0 {
            return v;
        }
    }
}
