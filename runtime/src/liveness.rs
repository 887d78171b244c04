//! Liveness of the peer process: iceoryx2's node registry tells *who* the peer is, the kernel
//! tells *when* it ends.
//!
//! A [`PeerWatch`] thread (not real-time) finds the peer's live iceoryx2 nodes in the domain
//! (`Node::list`, nodes named `"plant"` or `"controller"`), takes each one's process id from
//! its `UniqueNodeId` and opens a *pidfd* for it (`pidfd_open(2)`, Linux ≥ 5.3). It then blocks
//! in `poll(2)` on those descriptors: the kernel makes a pidfd readable the instant its process
//! exits, however it ends (clean exit, SIGKILL, crash), so a dead peer is noticed within
//! microseconds of its death, not after a polling interval. It then looks at the peer's nodes
//! again and classifies the end:
//!
//! - *replaced*: another live node of the peer's name is listed (a new incarnation started
//!   before the watch looked, e.g. a plant restarted within milliseconds of its SIGKILL). Its
//!   start-up clean-up may already have removed the dead node, so whether the old process was
//!   killed or exited cleanly is not asked: the peer is there, and that is what counts;
//! - *death*: the node is left in iceoryx2's `Dead` state (the process died without leaving
//!   the domain: killed, crashed), and no other peer node is alive;
//! - *leave*: the node is gone and no other peer node is alive: the process removed it itself
//!   (a clean exit).
//!
//! The watch removes the dead nodes' resources (`Node::try_cleanup_dead_nodes`, which also
//! releases their ports so that a new peer can take its place) and records the time.
//!
//! # One consistent look at the registry
//!
//! Every listing is taken under the exclusive node-creation lock ([`crate::transport::node`]),
//! tried for at most [`LIST_LOCK_TIMEOUT`] (never blocking on another process for longer;
//! without it the list is read as it is). Node creations of these processes hold the shared
//! lock, so the listing never sees a half-made node, and a node created during the look is
//! seen on the next one. Which process removed a dead node first (the new peer's start-up
//! clean-up, this watch, the recorder) then changes nothing for a restart: the new peer's
//! node is registered before its clean-up runs, so an old node found gone comes with the new
//! one alive, a replacement.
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

/// How long the watch tries for the exclusive node-creation lock before it lists the registry
/// without it (a node creation holds the shared lock for well under a millisecond).
pub const LIST_LOCK_TIMEOUT: Duration = Duration::from_millis(100);

/// What the watch has seen, shared with the loop (all relaxed atomics, latched counts).
#[derive(Debug, Default)]
pub struct PeerEvents {
    /// Peer processes that died without leaving the domain (SIGKILL, crash).
    pub deaths: AtomicU64,
    /// Peer processes that exited after leaving the domain cleanly.
    pub leaves: AtomicU64,
    /// Peer processes that ended while another live node of the peer's name was listed (a
    /// new incarnation had already started: a restart), however they ended.
    pub replaced: AtomicU64,
    /// Of `replaced`, the ends whose node was still listed as dead when the watch looked
    /// (killed or crashed; 0 when the new peer had already removed it).
    pub replaced_dead: AtomicU64,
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

    /// Deaths + leaves + replacements: changes whenever a peer process ended. One relaxed
    /// load each.
    #[inline]
    pub fn ends(&self) -> u64 {
        self.deaths.load(Ordering::Acquire)
            + self.leaves.load(Ordering::Acquire)
            + self.replaced.load(Ordering::Acquire)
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

/// A node's id and its process id.
type NodePid = (u128, i32);

/// Nodes named `name` in the domain of `config`: (node id, pid) of the live ones and of the
/// dead ones; listed under the exclusive node-creation lock when it can be had within
/// [`LIST_LOCK_TIMEOUT`] (module docs).
fn peer_nodes(
    domain: &str,
    config: &iceoryx2::config::Config,
    name: &str,
) -> (Vec<NodePid>, Vec<NodePid>) {
    let _lock = crate::transport::node::CreationLock::try_exclusive(domain, LIST_LOCK_TIMEOUT);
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
            NodeState::Dead(view) if named(view.details()) => {
                let pid = view.id().pid::<ipc::Service>().map_or(-1, |p| p.value());
                dead.push((view.id().value(), pid));
            }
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

    /// Whether a peer was found dead (killed or crashed) at least once, replaced or not.
    pub fn peer_died(&self) -> bool {
        self.events.deaths.load(Ordering::Relaxed)
            + self.events.replaced_dead.load(Ordering::Relaxed)
            > 0
    }
}

/// How the watch classified one ended (or found dead) peer node (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum End {
    Replaced { dead: bool },
    Death,
    Leave,
}

/// The end of node `id`: `dead` (listed as dead) and the live nodes of the peer's name
/// (`alive`, with `ended` the nodes whose processes are known to have exited).
fn classify(id: u128, dead: bool, alive: &[NodePid], ended: &[u128]) -> End {
    if alive.iter().any(|(a, _)| *a != id && !ended.contains(a)) {
        End::Replaced { dead }
    } else if dead {
        End::Death
    } else {
        End::Leave
    }
}

/// Whether process `pid` is still running: a pidfd can be opened for it and is not readable
/// (the kernel makes it readable once the process has exited, zombie or not).
fn process_alive(pid: i32) -> bool {
    if pid <= 0 {
        return false;
    }
    let Some(fd) = pidfd_open(pid) else {
        return false;
    };
    let mut p = libc::pollfd {
        fd,
        events: libc::POLLIN,
        revents: 0,
    };
    // SAFETY: one valid pollfd entry; a zero timeout never blocks.
    let rc = unsafe { libc::poll(&raw mut p, 1, 0) };
    close_fd(fd);
    rc == 0
}

fn count(ev: &PeerEvents, end: End, noticed: u64) {
    ev.last_end_ns.store(noticed, Ordering::Relaxed);
    let c = match end {
        End::Replaced { dead } => {
            if dead {
                ev.replaced_dead.fetch_add(1, Ordering::Relaxed);
            }
            &ev.replaced
        }
        End::Death => &ev.deaths,
        End::Leave => &ev.leaves,
    };
    c.fetch_add(1, Ordering::Release);
}

fn watch(
    domain: &str,
    config: &iceoryx2::config::Config,
    peer: &str,
    ev: &PeerEvents,
    stop: &AtomicBool,
) {
    // the peers being watched: (node id, pidfd); node ids whose end was already counted
    let mut watched: Vec<(u128, libc::c_int)> = Vec::new();
    let mut counted: Vec<u128> = Vec::new();
    while !stop.load(Ordering::Relaxed) {
        let (alive, dead) = peer_nodes(domain, config, peer);
        // A peer that died before we could watch it. A node listed dead whose process still
        // exists is not: iceoryx2 lists a node as dead while it is being removed (a clean
        // exit in progress, a refused second plant leaving) or cleaned up; a watched node
        // is judged when its pidfd fires, never here.
        let noticed = crate::clock::now_ns();
        let mut new_dead = false;
        for &(id, pid) in &dead {
            if !counted.contains(&id)
                && !watched.iter().any(|(w, _)| *w == id)
                && !process_alive(pid)
            {
                counted.push(id);
                count(ev, classify(id, true, &alive, &[]), noticed);
                new_dead = true;
            }
        }
        if new_dead {
            ev.cleaned
                .fetch_add(cleanup_dead(domain, config), Ordering::Relaxed);
        }
        for (id, pid) in alive {
            if !watched.iter().any(|(w, _)| *w == id)
                && !counted.contains(&id)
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
        // replaced (another peer node is alive), died (left its node behind, now Dead) or
        // left (removed its node itself)?
        let (alive, dead) = peer_nodes(domain, config, peer);
        let dead_ids: Vec<u128> = dead.iter().map(|&(id, _)| id).collect();
        for &id in &ended {
            if !counted.contains(&id) {
                counted.push(id);
                count(
                    ev,
                    classify(id, dead_ids.contains(&id), &alive, &ended),
                    noticed,
                );
            }
        }
        if ended.iter().any(|id| dead_ids.contains(id)) {
            ev.cleaned
                .fetch_add(cleanup_dead(domain, config), Ordering::Relaxed);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_end_beside_another_live_peer_node_is_a_replacement_however_it_ended() {
        let new = [(2u128, 20)];
        assert_eq!(classify(1, true, &new, &[1]), End::Replaced { dead: true });
        // the new peer's clean-up removed the dead node before the watch looked
        assert_eq!(
            classify(1, false, &new, &[1]),
            End::Replaced { dead: false }
        );
        // alone: the node tells
        assert_eq!(classify(1, true, &[], &[1]), End::Death);
        assert_eq!(classify(1, false, &[], &[1]), End::Leave);
        // a node whose own process ended in the same batch replaces nothing
        assert_eq!(classify(1, false, &new, &[1, 2]), End::Leave);
        assert_eq!(classify(1, false, &[(1, 10)], &[1]), End::Leave);
    }
}
