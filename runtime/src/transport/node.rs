//! Building iceoryx2 nodes, and removing the domain's node-counter segment that iceoryx2 leaves.
//!
//! # The node-counter segment
//!
//! iceoryx2 0.10 keeps one shared-memory segment per domain (`…node.0_10_0.global_mgmt` in
//! /dev/shm) holding a counter that feeds node ids. `NodeBuilder::create` opens it (creating
//! it if missing), increments the counter and unmaps it again before it registers the node;
//! no node owns it and iceoryx2 never removes it. The last node of the domain to leave removes
//! it here (`remove_domain_segment_if_unused`), so that nothing of a finished run is left.
//!
//! # The window, and the lock that closes it
//!
//! Between opening the segment and registering its node, a process in `NodeBuilder::create`
//! is not listed by `Node::list`: a removal that only checked the list could unlink the
//! segment while that process uses it. Every node these processes create is therefore built
//! under a *shared* `flock` on this user's private root directory ([`create_node`]), and the
//! removal lists the nodes and unlinks the segment under an *exclusive* one. So, for nodes
//! built through this module, the removal sees either the finished node in the list (and
//! keeps the segment) or no creation at all in progress (the next creation makes a new
//! segment). The lock is per user, not per domain (all domains of the user share the
//! directory), and is held for microseconds. A node built without this module (another
//! program using [`super::domain_config`]) is not covered; if the removal caught one mid-way,
//! that process would keep its own mapping and the next node of the domain would start a new
//! counter at 0, which iceoryx2 combines with the pid and the creation time in nanoseconds,
//! so ids stay distinct unless one process creates two nodes in the same nanosecond.

use std::os::fd::AsRawFd;
use std::path::PathBuf;

use iceoryx2::config::Config;
use iceoryx2::node::NodeCreationFailure;
use iceoryx2::prelude::*;

use super::TransportError;

/// A `flock` on this user's private root directory, released on drop (closing the file).
#[derive(Debug)]
pub(crate) struct CreationLock {
    _dir: std::fs::File,
}

impl CreationLock {
    /// Shared: held while a node is being created. Several creations may hold it at once.
    pub(super) fn shared(domain: &str) -> Result<Self, TransportError> {
        Self::take(domain, libc::LOCK_SH)
    }

    /// Exclusive: held while the domain's nodes are counted and its segment removed.
    pub(super) fn exclusive(domain: &str) -> Result<Self, TransportError> {
        Self::take(domain, libc::LOCK_EX)
    }

    /// Exclusive, tried without blocking every millisecond for at most `timeout`: `None` if
    /// the lock could not be had in that time (a creation holding it that long is stuck; the
    /// caller goes on without it) or the directory cannot be opened. For the peer watch
    /// ([`crate::liveness`]), which must never block on another process.
    pub(crate) fn try_exclusive(domain: &str, timeout: std::time::Duration) -> Option<Self> {
        let deadline = std::time::Instant::now() + timeout;
        loop {
            match Self::take(domain, libc::LOCK_EX | libc::LOCK_NB) {
                Ok(lock) => return Some(lock),
                Err(TransportError::Lock { source, .. })
                    if source.raw_os_error() == Some(libc::EWOULDBLOCK)
                        && std::time::Instant::now() < deadline =>
                {
                    std::thread::sleep(std::time::Duration::from_millis(1));
                }
                Err(_) => return None,
            }
        }
    }

    fn take(domain: &str, op: libc::c_int) -> Result<Self, TransportError> {
        let path: PathBuf = crate::files::private_root()?;
        let error = |source| TransportError::Lock {
            domain: domain.to_string(),
            path: path.clone(),
            source,
        };
        // a directory opens read-only on Linux; the descriptor is close-on-exec
        let dir = std::fs::File::open(&path).map_err(error)?;
        loop {
            // SAFETY: `dir` is an open descriptor for the whole call; flock has no other
            // preconditions.
            if unsafe { libc::flock(dir.as_raw_fd(), op) } == 0 {
                return Ok(Self { _dir: dir });
            }
            let e = std::io::Error::last_os_error();
            if e.raw_os_error() != Some(libc::EINTR) {
                return Err(error(e));
            }
        }
    }
}

/// Builds a node with `config`, named `name` if given, under the shared creation lock (see the
/// [module docs](self)) and with `SignalHandlingMode::Disabled`: signal-hook owns SIGINT and
/// SIGTERM ([`super::install_termination_handler`]), and iceoryx2's own handler
/// (`HandleTerminationRequests`) would replace it. iceoryx2's failure goes through `failed`.
pub(super) fn create_node_with(
    domain: &str,
    config: &Config,
    name: Option<&NodeName>,
    failed: impl FnOnce(NodeCreationFailure) -> TransportError,
) -> Result<Node<ipc::Service>, TransportError> {
    let _lock = CreationLock::shared(domain)?;
    let mut builder = NodeBuilder::new().config(config);
    if let Some(name) = name {
        builder = builder.name(name);
    }
    builder
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(failed)
}

/// Builds an unnamed node of `domain` (its [`super::domain_config`] in `config`) that opens
/// no service, for `purpose` (named in the error, e.g. "clean-up"). Like the ports' nodes it
/// is created under the node-creation lock and leaves SIGINT/SIGTERM to signal-hook (see the
/// [module docs](self)).
pub fn create_node(
    domain: &str,
    config: &Config,
    purpose: &'static str,
) -> Result<Node<ipc::Service>, TransportError> {
    create_node_with(domain, config, None, |source| TransportError::Node {
        domain: domain.to_string(),
        purpose,
        source,
    })
}

/// Removes `domain`'s node-counter segment if no node of the domain (alive or dead) is listed,
/// under the exclusive creation lock (see the [module docs](self)). Returns whether it was
/// removed.
pub(super) fn remove_domain_segment_if_unused(domain: &str, config: &Config) -> bool {
    let Ok(_lock) = CreationLock::exclusive(domain) else {
        return false;
    };
    let mut listed = 0usize;
    let ok = Node::<ipc::Service>::list(config, |_| {
        listed += 1;
        CallbackProgression::Continue
    })
    .is_ok();
    if !ok || listed > 0 {
        return false;
    }
    // Why iceoryx2's `#[doc(hidden)]` testing function: iceoryx2 0.10 has no public API that
    // removes this segment (nodes open it without ownership; `Node` and `NodeBuilder` never
    // remove it), and its file name is composed inside iceoryx2 from a private constant
    // (`node`), the package version and `global.node.global_mgmt_suffix`; unlinking it by a
    // hand-made name would hard-code that and silently leave the file behind if it changed,
    // while this function computes the name the creator used and breaks the build if it goes.
    // SAFETY: the function requires that no other process uses the domain. Under the
    // exclusive lock no node of the domain is listed (alive or dead) and no node creation
    // through this module is in progress, and only a node creation maps the segment; a node
    // built without this module is not covered (module docs: what happens then).
    matches!(
        unsafe { iceoryx2::testing::remove_global_mgmt_segment::<ipc::Service>(config) },
        Ok(true)
    )
}
