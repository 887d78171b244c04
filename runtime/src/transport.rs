//! iceoryx2 0.10 ports of the two processes, isolated per *domain*.
//!
//! # Domain
//!
//! A domain is a short name (see [`validate_domain`]). Each process builds its iceoryx2
//! [`Config`] from `Config::default()` (no config file is read) with the global prefix
//! [`domain_prefix`] = `iox2.<domain>.` and creates its node with `NodeBuilder::config`. Every
//! file iceoryx2 creates (shared memory in `/dev/shm`, service/node files and event sockets
//! under `/tmp/iceoryx2`) starts with that prefix, and every lookup (services, nodes) filters
//! by it, so two runs with different domains share nothing. The prefix does not start with
//! the default `iox2_`, so tools using the default config do not see the domain either.
//!
//! # Services
//!
//! | service            | pattern        | payload                          | writer      |
//! |--------------------|----------------|----------------------------------|-------------|
//! | [`STATE_SERVICE`]  | publish-subscribe + event | [`StateSample`]       | plant       |
//! | [`TORQUE_SERVICE`] | publish-subscribe + event | [`TorqueSample`]      | controller  |
//!
//! Pub-sub: `max_publishers(1)` (nobody else can inject samples), `max_subscribers(`
//! [`MAX_SUBSCRIBERS`]`)`, `history_size(0)`, `subscriber_max_buffer_size(`[`BUFFER`]`)` with
//! safe overflow (a publisher never blocks; a reader more than [`BUFFER`] samples behind loses
//! the oldest, which shows as a sequence gap). Event: `max_notifiers(1)`. Both sides use
//! `open_or_create` with identical settings, so either process may start first.
//!
//! # Hot path
//!
//! `try_recv_*`, `wait_*`, `drain_events` and `termination_requested` do not allocate after
//! construction. `publish_*` makes exactly one heap allocation per call, inside iceoryx2 0.10:
//! `Publisher::loan_uninit` → `SampleMutUninit::new` → `ChunkMutSharedState::new` boxes the
//! sample's shared state in an `Rc` (48 bytes, freed again by `send`); every iceoryx2 0.10
//! send path (`loan`, `loan_uninit`, `send_copy`) goes through it. Notify, send, receive and
//! the event waits allocate nothing. Verified by `tests/alloc_free.rs` with a counting global
//! allocator. Error paths allocate (the `anyhow` error).
//!
//! # Signals
//!
//! [`install_termination_handler`] (called by the processes first thing, and by the ports'
//! construction) installs a SIGINT/SIGTERM handler (signal-hook) that only sets an atomic flag:
//! the process no longer dies on the first signal, it polls [`termination_requested`], one
//! relaxed atomic load, no lock. A second SIGINT ends the process at once (exit status 130).
//! The handler has `SA_RESTART`, but the calls the loops block in are never restarted after a
//! handler (signal(7)): a blocking [`crate::clock::sleep_until_ns`] returns
//! [`crate::clock::SleepOutcome::Interrupted`] and a blocking `wait_*` (`ppoll`) returns
//! `Ok(false)` when the signal arrives.
//!
//! # Clean-up
//!
//! At construction dead nodes of the domain (a SIGKILLed peer) are removed explicitly and
//! counted ([`PlantPorts::startup_cleanup`]). On drop the ports, services and node are
//! released; the last node of the domain to leave also removes the domain's persistent
//! node-counter segment (`…node.0_10_0.global_mgmt` in /dev/shm, which iceoryx2 never removes
//! itself), so nothing of the domain is left ([`leftover_files`]).

use std::cell::RefCell;
use std::fmt::Debug;
use std::mem::{ManuallyDrop, MaybeUninit};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail};
use common::wire::{StateSample, TorqueSample};
use iceoryx2::config::Config;
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::sample_mut_uninit::SampleMutUninit;
use iceoryx2::service::port_factory::{event, publish_subscribe};
use serde::{Deserialize, Serialize};

/// Name of the plant → controller service (pub-sub of [`StateSample`] and its event).
pub const STATE_SERVICE: &str = "pendulum/state";
/// Name of the controller → plant service (pub-sub of [`TorqueSample`] and its event).
pub const TORQUE_SERVICE: &str = "pendulum/torque";
/// Subscriber buffer per connection: samples a slow reader may fall behind without loss.
/// Sized for the hypervisor's vCPU pauses (up to ~23 ms seen on the VM this was measured on) at a 1 ms
/// period with a rehearsal per cycle (two samples per cycle): 128 samples = 64 ms.
pub const BUFFER: usize = 128;
/// Subscribers allowed per pub-sub service (the peer plus monitoring tools).
pub const MAX_SUBSCRIBERS: usize = 4;
/// Listeners allowed per event service.
pub const MAX_LISTENERS: usize = 4;
/// Nodes allowed per service.
pub const MAX_NODES: usize = 8;
/// Longest domain name accepted by [`validate_domain`].
pub const MAX_DOMAIN_LEN: usize = 32;

/// Checks that `name` is 1–32 characters of `[A-Za-z0-9_-]`; the error names the bad value.
pub fn validate_domain(name: &str) -> Result<()> {
    if name.is_empty() || name.len() > MAX_DOMAIN_LEN {
        bail!(
            "invalid domain {name:?}: must be 1-{MAX_DOMAIN_LEN} characters, has {}",
            name.len()
        );
    }
    if let Some(c) = name
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || *c == '_' || *c == '-'))
    {
        bail!("invalid domain {name:?}: character {c:?} is not in [A-Za-z0-9_-]");
    }
    Ok(())
}

/// The iceoryx2 global prefix of `domain`'s files: `iox2.<domain>.` (the `.` cannot occur in
/// a domain, so no domain's prefix is a prefix of another's).
pub fn domain_prefix(domain: &str) -> String {
    format!("iox2.{domain}.")
}

/// The iceoryx2 configuration of `domain`: `Config::default()` (no `iceoryx2.toml` is read:
/// a site's iceoryx2 configuration does not apply to these processes) with the root path set
/// to this user's private directory ([`crate::files::private_root`]), the global prefix
/// [`domain_prefix`] and automatic dead-node clean-up at node creation turned off (the ports do
/// it explicitly, to count it).
pub fn domain_config(domain: &str) -> Result<Config> {
    validate_domain(domain)?;
    let mut cfg = Config::default();
    // registries and sockets in a directory only this user can write (crate::files)
    let root = crate::files::private_root()?;
    let root_s = root.to_string_lossy();
    cfg.global.set_root_path(
        &iceoryx2::prelude::Path::new(root_s.as_bytes())
            .map_err(|e| anyhow!("{root_s}: not a usable iceoryx2 root path: {e:?}"))?,
    );
    let prefix = domain_prefix(domain);
    cfg.global.prefix = FileName::new(prefix.as_bytes())
        .map_err(|e| anyhow!("domain {domain:?}: prefix {prefix:?} is no file name: {e:?}"))?;
    cfg.global.node.cleanup_dead_nodes_on_creation = false;
    Ok(cfg)
}

/// Files of `domain` that still exist: entries of `/dev/shm` and (recursively) of the iceoryx2
/// root directory (`/tmp/iceoryx2`) whose name starts with [`domain_prefix`]. Empty once every
/// process of the domain has dropped its ports.
pub fn leftover_files(domain: &str) -> Vec<PathBuf> {
    let prefix = domain_prefix(domain);
    let mut out = Vec::new();
    let shm = iceoryx2_bb_posix::config::SHARED_MEMORY_DIRECTORY.to_string();
    collect_prefixed(Path::new(&shm), &prefix, false, &mut out);
    if let Ok(root) = crate::files::private_root() {
        collect_prefixed(&root, &prefix, true, &mut out);
    }
    out.sort();
    out
}

fn collect_prefixed(dir: &Path, prefix: &str, recurse: bool, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let path = e.path();
        if e.file_name().to_string_lossy().starts_with(prefix) {
            out.push(path.clone());
        }
        if recurse && e.file_type().is_ok_and(|t| t.is_dir()) {
            collect_prefixed(&path, prefix, true, out);
        }
    }
}

static TERMINATION: std::sync::OnceLock<std::sync::Arc<AtomicBool>> = std::sync::OnceLock::new();

/// Installs the SIGINT/SIGTERM handler of the processes (idempotent; see the module docs):
/// the signals set the flag that [`termination_requested`] reads; a SIGINT that arrives when
/// the flag is already set ends the process with status 130 (a second Ctrl-C).
pub fn install_termination_handler() -> Result<()> {
    let mut result = Ok(());
    TERMINATION.get_or_init(|| {
        let flag = std::sync::Arc::new(AtomicBool::new(false));
        let register = || -> std::io::Result<()> {
            // the conditional shutdown first: it acts on the flag as it was before this signal
            signal_hook::flag::register_conditional_shutdown(
                signal_hook::consts::SIGINT,
                130,
                std::sync::Arc::clone(&flag),
            )?;
            for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
                signal_hook::flag::register(sig, std::sync::Arc::clone(&flag))?;
            }
            Ok(())
        };
        if let Err(e) = register() {
            result = Err(anyhow::Error::from(e).context("installing the SIGINT/SIGTERM handler"));
        }
        flag
    });
    result
}

/// True once SIGINT or SIGTERM has been received by this process (latched: stays true), after
/// [`install_termination_handler`]. One relaxed atomic load: no lock, no system call, no
/// allocation.
#[inline]
pub fn termination_requested() -> bool {
    TERMINATION.get().is_some_and(|f| f.load(Ordering::Relaxed))
}

/// Result of a dead-node clean-up in the domain.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CleanupReport {
    /// Dead nodes whose stale resources were removed.
    pub cleaned: u64,
    /// Dead nodes that could not be removed (permissions, or another process is cleaning).
    pub failed: u64,
}

/// The iceoryx2 objects of one process. Field order is drop order: ports, then services,
/// then the node.
struct Link<Tx: Payload, Rx: Payload> {
    publisher: Publisher<ipc::Service, Tx, ()>,
    subscriber: Subscriber<ipc::Service, Rx, ()>,
    notifier: Notifier<ipc::Service>,
    listener: Listener<ipc::Service>,
    tx_pubsub: publish_subscribe::PortFactory<ipc::Service, Tx, ()>,
    rx_pubsub: publish_subscribe::PortFactory<ipc::Service, Rx, ()>,
    tx_event: event::PortFactory<ipc::Service>,
    rx_event: event::PortFactory<ipc::Service>,
    node: Node<ipc::Service>,
}

/// What a wire type needs to travel over the ports.
trait Payload: Debug + Copy + ZeroCopySend + 'static {}
impl Payload for StateSample {}
impl Payload for TorqueSample {}

/// The common implementation of [`PlantPorts`] and [`ControllerPorts`].
struct Endpoint<Tx: Payload, Rx: Payload> {
    link: ManuallyDrop<Link<Tx, Rx>>,
    /// A sample loaned ahead of time by [`Endpoint::prepare`], so that the loan (cold after a
    /// sleep: ~6 µs here at a 10 ms period, against ~0.35 µs when warm) is off the latency path.
    /// Dropped before `link`.
    loaned: RefCell<Option<SampleMutUninit<ipc::Service, MaybeUninit<Tx>, ()>>>,
    /// The listener's Unix datagram socket (owned by the listener, valid while `link` lives).
    listener_fd: libc::c_int,
    config: Config,
    domain: String,
    startup_cleanup: CleanupReport,
}

impl<Tx: Payload, Rx: Payload> Debug for Endpoint<Tx, Rx> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Endpoint")
            .field("domain", &self.domain)
            .field("node", &self.link.node.id())
            .field("startup_cleanup", &self.startup_cleanup)
            .finish()
    }
}

fn service_name(s: &str) -> Result<ServiceName> {
    ServiceName::new(s).map_err(|e| anyhow!("service name {s:?}: {e:?}"))
}

/// An iceoryx2 failure told in the user's words: what happened, in which domain, what to do.
/// The iceoryx2 error's own name is kept in [`PortError::iceoryx2`]; the processes print it
/// on a second, indented line for bug reports.
#[derive(Debug)]
pub struct PortError {
    /// What happened and what to do.
    pub message: String,
    /// iceoryx2's error (its `Debug` form).
    pub iceoryx2: String,
}

impl std::fmt::Display for PortError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for PortError {}

/// Translates iceoryx2 error `e` of step `what` (e.g. "the plant's publisher on
/// pendulum/state") by process `node_name` in `domain`.
fn port_error(domain: &str, node_name: &str, what: &str, e: &dyn Debug) -> anyhow::Error {
    let name = format!("{e:?}");
    let message = if name.contains("ExceedsMax") && node_name == "?" {
        format!(
            "domain {domain}: {what}: more processes use the domain than it allows ({MAX_NODES}): stop some, or use another --domain"
        )
    } else if name.contains("ExceedsMax") {
        let me = std::process::id() as i32;
        let pids: Vec<String> = live_nodes(domain)
            .unwrap_or_default()
            .into_iter()
            .filter(|(n, p)| n == node_name && *p != me)
            .map(|(_, p)| format!("pid {p}"))
            .collect();
        format!(
            "another {node_name} already runs in domain {domain}{}: stop it first, or give this one another --domain",
            if pids.is_empty() {
                String::new()
            } else {
                format!(" ({})", pids.join(", "))
            }
        )
    } else if name.contains("Incompatible") || name.contains("VersionMismatch") {
        format!(
            "domain {domain}: {what}: the service was created with other settings or another sample layout (another pendulum-rt version?); stop that process, or run `controller-proc clean --domain {domain}`, or use another --domain"
        )
    } else if name.contains("Permission") {
        format!(
            "domain {domain}: {what}: no permission for the domain's files (they belong to another user); use another --domain"
        )
    } else {
        format!(
            "domain {domain}: {what} failed; if a crashed run left files behind, `controller-proc clean --domain {domain}` removes them, or use another --domain"
        )
    };
    PortError {
        message,
        iceoryx2: name,
    }
    .into()
}

fn open_pubsub<T: Payload>(
    node: &Node<ipc::Service>,
    name: &str,
    domain: &str,
) -> Result<publish_subscribe::PortFactory<ipc::Service, T, ()>> {
    node.service_builder(&service_name(name)?)
        .publish_subscribe::<T>()
        .max_publishers(1)
        .max_subscribers(MAX_SUBSCRIBERS)
        .max_nodes(MAX_NODES)
        .history_size(0)
        .subscriber_max_buffer_size(BUFFER)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| port_error(domain, "?", &format!("opening the service {name}"), &e))
}

fn open_event(
    node: &Node<ipc::Service>,
    name: &str,
    domain: &str,
) -> Result<event::PortFactory<ipc::Service>> {
    node.service_builder(&service_name(name)?)
        .event()
        .max_notifiers(1)
        .max_listeners(MAX_LISTENERS)
        .max_nodes(MAX_NODES)
        .open_or_create()
        .map_err(|e| {
            port_error(
                domain,
                "?",
                &format!("opening the event service {name}"),
                &e,
            )
        })
}

impl<Tx: Payload, Rx: Payload> Endpoint<Tx, Rx> {
    fn new(domain: &str, node_name: &str, tx: &str, rx: &str) -> Result<Self> {
        let config = domain_config(domain)?;
        check_not_squatted(domain)?;
        let name =
            NodeName::new(node_name).map_err(|e| anyhow!("node name {node_name:?}: {e:?}"))?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(&config)
            // signal-hook owns SIGINT/SIGTERM (install_termination_handler): iceoryx2 must not
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| {
                port_error(
                    domain,
                    node_name,
                    &format!("creating the {node_name}'s node"),
                    &e,
                )
            })?;

        // Remove what a dead (e.g. SIGKILLed) process of this domain left behind, before the
        // services are opened, and count it.
        let state = node.try_cleanup_dead_nodes();
        let startup_cleanup = CleanupReport {
            cleaned: state.cleanups,
            failed: state.failed_cleanups,
        };

        install_termination_handler()?;

        let tx_pubsub = open_pubsub::<Tx>(&node, tx, domain)?;
        let rx_pubsub = open_pubsub::<Rx>(&node, rx, domain)?;
        let tx_event = open_event(&node, tx, domain)?;
        let rx_event = open_event(&node, rx, domain)?;

        let publisher = tx_pubsub.publisher_builder().create().map_err(|e| {
            port_error(
                domain,
                node_name,
                &format!("the {node_name}'s publisher on {tx}"),
                &e,
            )
        })?;
        let subscriber = rx_pubsub
            .subscriber_builder()
            .buffer_size(BUFFER)
            .create()
            .map_err(|e| {
                port_error(
                    domain,
                    node_name,
                    &format!("the {node_name}'s subscriber on {rx}"),
                    &e,
                )
            })?;
        let notifier = tx_event.notifier_builder().create().map_err(|e| {
            port_error(
                domain,
                node_name,
                &format!("the {node_name}'s notifier on {tx}"),
                &e,
            )
        })?;
        let listener = rx_event.listener_builder().create().map_err(|e| {
            port_error(
                domain,
                node_name,
                &format!("the {node_name}'s listener on {rx}"),
                &e,
            )
        })?;

        // SAFETY: only read; the listener owns and outlives the descriptor's use here.
        let listener_fd = unsafe { listener.file_descriptor().native_handle() };

        Ok(Self {
            loaned: RefCell::new(None),
            listener_fd,
            link: ManuallyDrop::new(Link {
                publisher,
                subscriber,
                notifier,
                listener,
                tx_pubsub,
                rx_pubsub,
                tx_event,
                rx_event,
                node,
            }),
            config,
            domain: domain.to_string(),
            startup_cleanup,
        })
    }

    /// Loans the next outgoing sample now (no-op if one is already loaned).
    fn prepare(&self) -> Result<()> {
        let mut slot = self.loaned.borrow_mut();
        if slot.is_none() {
            *slot = Some(self.link.publisher.loan_uninit().context("loan_uninit")?);
        }
        Ok(())
    }

    #[inline]
    fn publish(&self, v: &Tx) -> Result<()> {
        let prepared = self.loaned.borrow_mut().take();
        let sample = match prepared {
            Some(s) => s,
            None => self.link.publisher.loan_uninit().context("loan_uninit")?,
        };
        let sample = sample.write_payload(*v);
        sample.send().context("send")?;
        self.link.notifier.notify().context("notify")?;
        Ok(())
    }

    #[inline]
    fn try_recv(&self) -> Result<Option<Rx>> {
        Ok(self
            .link
            .subscriber
            .receive()
            .context("receive")?
            .map(|s| *s))
    }

    /// Waits for a notification with an hrtimer-precise timeout.
    ///
    /// Not `Listener::timed_wait`: iceoryx2 0.10 implements it with `SO_RCVTIMEO`, which the
    /// kernel counts in jiffies and rounds up by one more (measured here, HZ=250: any timeout
    /// up to 4 ms waits 8 ms, 5 ms waits 12 ms, 10 ms waits 16 ms), and a timeout below 1 µs
    /// becomes 0 = wait forever. Instead: drain non-blocking (`try_wait`), and if nothing was
    /// pending, `ppoll` the listener's socket until readable or the deadline, then drain again.
    /// A readable socket with no event behind it (a datagram left from an earlier drain) just
    /// loops.
    #[inline]
    fn wait_event(&self, timeout: Duration) -> Result<bool> {
        let deadline = crate::clock::now_ns().saturating_add(timeout.as_nanos() as u64);
        loop {
            if self.drain_events()? > 0 {
                return Ok(true);
            }
            let now = crate::clock::now_ns();
            if now >= deadline {
                return Ok(false);
            }
            let left = deadline - now;
            let ts = libc::timespec {
                tv_sec: (left / 1_000_000_000) as libc::time_t,
                tv_nsec: (left % 1_000_000_000) as libc::c_long,
            };
            let mut pfd = libc::pollfd {
                fd: self.listener_fd,
                events: libc::POLLIN,
                revents: 0,
            };
            // SAFETY: one valid pollfd, a valid timespec, no signal mask change.
            let rc = unsafe { libc::ppoll(&mut pfd, 1, &ts, std::ptr::null()) };
            if rc < 0 {
                let e = std::io::Error::last_os_error();
                if e.raw_os_error() == Some(libc::EINTR) {
                    return Ok(false);
                }
                return Err(anyhow::Error::from(e).context("ppoll on the listener socket"));
            }
            if rc == 0 {
                return Ok(self.drain_events()? > 0);
            }
        }
    }

    #[inline]
    fn drain_events(&self) -> Result<u64> {
        match self.link.listener.try_wait(|_| {}) {
            Ok(n) => Ok(n),
            Err(ListenerWaitError::InterruptSignal) => Ok(0),
            Err(e) => Err(anyhow!("{e:?}")).context("listener try_wait"),
        }
    }

    fn peer_connected(&self) -> bool {
        let l = &*self.link;
        l.tx_pubsub.dynamic_config().number_of_subscribers() >= 1
            && l.rx_pubsub.dynamic_config().number_of_publishers() >= 1
            && l.tx_event.dynamic_config().number_of_listeners() >= 1
            && l.rx_event.dynamic_config().number_of_notifiers() >= 1
    }

    fn peer_publishing(&self) -> bool {
        self.link.rx_pubsub.dynamic_config().number_of_publishers() >= 1
    }

    fn wait_for_peer(&self, timeout: Duration, stop: &dyn Fn() -> bool) -> Result<bool> {
        let start = Instant::now();
        loop {
            if self.peer_connected() {
                let l = &*self.link;
                l.publisher
                    .update_connections()
                    .map_err(|e| anyhow!("{e:?}"))
                    .context("publisher update_connections")?;
                l.subscriber
                    .update_connections()
                    .map_err(|e| anyhow!("{e:?}"))
                    .context("subscriber update_connections")?;
                l.notifier
                    .update_connections()
                    .map_err(|e| anyhow!("{e:?}"))
                    .context("notifier update_connections")?;
                return Ok(true);
            }
            if stop() || termination_requested() || start.elapsed() >= timeout {
                return Ok(false);
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    fn cleanup_dead_nodes(&self) -> CleanupReport {
        let s = self.link.node.try_cleanup_dead_nodes();
        CleanupReport {
            cleaned: s.cleanups,
            failed: s.failed_cleanups,
        }
    }
}

impl<Tx: Payload, Rx: Payload> Drop for Endpoint<Tx, Rx> {
    fn drop(&mut self) {
        // a loaned sample refers to the publisher: return it first
        self.loaned.get_mut().take();
        // SAFETY: `link` is never used again; this is the only place it is dropped.
        unsafe { ManuallyDrop::drop(&mut self.link) };
        remove_domain_segment_if_unused(&self.config);
    }
}

/// iceoryx2 keeps a per-domain node-counter segment (`has_ownership(false)`) that no node
/// removes; the last node of the domain to leave removes it here. A node being created at
/// this very moment keeps its mapping; the counter only feeds unique ids that also contain the
/// pid and the time, so a restart of the counter is harmless. Returns whether it was removed.
fn remove_domain_segment_if_unused(config: &Config) -> bool {
    let mut remaining = 0usize;
    let listed = Node::<ipc::Service>::list(config, |_| {
        remaining += 1;
        CallbackProgression::Continue
    });
    if listed.is_ok() && remaining == 0 {
        // SAFETY: no node of the domain exists, alive or dead (see above). The function is
        // public but `#[doc(hidden)]` in iceoryx2 0.10 (module `testing`).
        matches!(
            unsafe { iceoryx2::testing::remove_global_mgmt_segment::<ipc::Service>(config) },
            Ok(true)
        )
    } else {
        false
    }
}

/// Removes what dead processes of `domain` left behind (e.g. after a SIGKILL) without opening
/// any service: creates a temporary node, cleans up dead nodes, drops the node, and removes
/// the domain's node-counter segment if no node is left. Afterwards [`leftover_files`] is
/// empty unless a live process still uses the domain.
pub fn cleanup_domain(domain: &str) -> Result<CleanupReport> {
    let config = domain_config(domain)?;
    let node = NodeBuilder::new()
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| anyhow!("{e:?}"))
        .with_context(|| format!("domain {domain}: creating the clean-up node"))?;
    let s = node.try_cleanup_dead_nodes();
    drop(node);
    remove_domain_segment_if_unused(&config);
    Ok(CleanupReport {
        cleaned: s.cleanups,
        failed: s.failed_cleanups,
    })
}

macro_rules! ports {
    ($(#[$doc:meta])* $name:ident, $node:literal, $tx:ty, $rx:ty, $txs:expr, $rxs:expr,
     $publish:ident, $try_recv:ident, $wait:ident, $txn:literal, $rxn:literal) => {
        $(#[$doc])*
        #[derive(Debug)]
        pub struct $name(Endpoint<$tx, $rx>);

        impl $name {
            #[doc = concat!("Creates the ", $node, "'s node, services and ports in `domain` \
                (open-or-create, so the peer may or may not exist yet). Removes dead nodes of \
                the domain first ([`", stringify!($name), "::startup_cleanup`]) and installs \
                the SIGINT/SIGTERM handler ([`install_termination_handler`]).")]
            pub fn new(domain: &str) -> Result<Self> {
                Endpoint::new(domain, $node, $txs, $rxs).map($name)
            }

            #[doc = concat!("Sends one ", $txn, " (loan_uninit, write_payload, send) and \
                notifies the ", $txn, " event. One heap allocation per call, inside iceoryx2 0.10's \
                `loan_uninit` (a 48-byte `Rc`, freed by `send`); nothing else allocates.")]
            #[inline]
            pub fn $publish(&self, v: &$tx) -> Result<()> {
                self.0.publish(v)
            }

            #[doc = concat!("Loans the next ", $txn, " now, so that the next publish only \
                writes and sends (call it when idle, e.g. right after a cycle). One heap \
                allocation inside iceoryx2 0.10's `loan_uninit` (a 48-byte `Rc`).")]
            #[inline]
            pub fn prepare_publish(&self) -> Result<()> {
                self.0.prepare()
            }

            #[doc = concat!("Takes the oldest unread ", $rxn, ", if any (non-blocking, \
                allocation-free). Call until `None` to get all.")]
            #[inline]
            pub fn $try_recv(&self) -> Result<Option<$rx>> {
                self.0.try_recv()
            }

            #[doc = concat!("Blocks on the ", $rxn, " event until the peer notifies or \
                `timeout` passes; drains all pending notifications. `Ok(true)` if at least one \
                notification arrived; `Ok(false)` on timeout or when a signal interrupted the \
                wait (check [`", stringify!($name), "::termination_requested`]). The timeout is \
                hrtimer-precise (`ppoll`, not iceoryx2's jiffy-rounded `timed_wait`); \
                `Duration::ZERO` polls without blocking. A notification \
                may be older than a sample already taken: always follow with `try_recv_*`. \
                Allocation-free.")]
            #[inline]
            pub fn $wait(&self, timeout: Duration) -> Result<bool> {
                self.0.wait_event(timeout)
            }

            /// Makes the first use of both event sockets before the loop, so that the loop's
            /// first cycle makes no system call a later one does not: iceoryx2 0.10 switches a
            /// listener's and a notifier's Unix socket to non-blocking mode (`fcntl` F_GETFL +
            /// F_SETFL) on first use. Drains pending notifications and sends one to the peer,
            /// which treats it like any spurious wake-up (a notification is always followed by
            /// a `try_recv_*`). Call once the peer is connected.
            pub fn warm_up(&self) -> Result<()> {
                self.0.drain_events()?;
                self.0.link.notifier.notify().context("notify")?;
                Ok(())
            }

            /// Discards pending notifications of the incoming event without blocking; returns
            /// how many there were. Allocation-free.
            #[inline]
            pub fn drain_events(&self) -> Result<u64> {
                self.0.drain_events()
            }

            /// True once SIGINT/SIGTERM was received (latched); see
            /// [`termination_requested`](crate::transport::termination_requested).
            #[inline]
            pub fn termination_requested(&self) -> bool {
                termination_requested()
            }

            /// True when the peer's ports exist: a subscriber and a listener on our outgoing
            /// service, a publisher and a notifier on our incoming one (counts from the
            /// services' dynamic config).
            pub fn peer_connected(&self) -> bool {
                self.0.peer_connected()
            }

            /// True while a publisher exists on our incoming service (the peer's). A peer that
            /// leaves removes it at once; a killed peer's stays until its dead node is cleaned
            /// up ([`crate::liveness::PeerWatch`] does that). Reads a counter in shared memory:
            /// no system call, no allocation.
            #[inline]
            pub fn peer_publishing(&self) -> bool {
                self.0.peer_publishing()
            }

            /// Polls (every 1 ms) until [`Self::peer_connected`], then updates the
            /// connections of all ports so the next send reaches the peer, and returns
            /// `Ok(true)`. Returns `Ok(false)` on `timeout`, when `stop()` returns true, or on
            /// a termination request.
            pub fn wait_for_peer(&self, timeout: Duration, stop: &dyn Fn() -> bool) -> Result<bool> {
                self.0.wait_for_peer(timeout, stop)
            }

            /// Dead nodes removed at construction.
            pub fn startup_cleanup(&self) -> CleanupReport {
                self.0.startup_cleanup
            }

            /// Removes dead nodes of the domain now (e.g. after a missed deadline, when the
            /// peer may have crashed). Allocates; not for every cycle.
            pub fn cleanup_dead_nodes(&self) -> CleanupReport {
                self.0.cleanup_dead_nodes()
            }

            /// The domain given at construction.
            pub fn domain(&self) -> &str {
                &self.0.domain
            }
        }
    };
}

ports!(
    /// The plant's side: publishes [`StateSample`]s on [`STATE_SERVICE`], receives
    /// [`TorqueSample`]s from [`TORQUE_SERVICE`]. Dropping it releases everything.
    PlantPorts, "plant", StateSample, TorqueSample, STATE_SERVICE, TORQUE_SERVICE,
    publish_state, try_recv_torque, wait_torque_event, "state", "torque"
);

ports!(
    /// The controller's side: publishes [`TorqueSample`]s on [`TORQUE_SERVICE`], receives
    /// [`StateSample`]s from [`STATE_SERVICE`]. Dropping it releases everything.
    ControllerPorts, "controller", TorqueSample, StateSample, TORQUE_SERVICE, STATE_SERVICE,
    publish_torque, try_recv_state, wait_state_event, "torque", "state"
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn domains() {
        assert!(validate_domain("a").is_ok());
        assert!(validate_domain("Run_01-x").is_ok());
        assert!(validate_domain(&"x".repeat(32)).is_ok());
        let e = validate_domain(&"x".repeat(33)).unwrap_err().to_string();
        assert!(e.contains(&"x".repeat(33)), "{e}");
        let e = validate_domain("a.b").unwrap_err().to_string();
        assert!(e.contains("\"a.b\""), "{e}");
        assert!(validate_domain("").is_err());
        assert!(validate_domain("a/b").is_err());
        assert!(validate_domain("ä").is_err());
    }

    #[test]
    fn config_carries_prefix() {
        let c = domain_config("abc").unwrap();
        assert_eq!(c.global.prefix.to_string(), "iox2.abc.");
        assert!(domain_config("a b").is_err());
    }
}

/// Live nodes of `domain`: (node name, process id) of every node whose process is alive.
/// Reads the domain's node registry (file I/O): not for the real-time path.
pub fn live_nodes(domain: &str) -> Result<Vec<(String, i32)>> {
    use iceoryx2::node::NodeView;
    let config = domain_config(domain)?;
    let mut out = Vec::new();
    Node::<ipc::Service>::list(&config, |state| {
        if let NodeState::Alive(view) = &state {
            let name = view
                .details()
                .as_ref()
                .map_or_else(|| "?".to_string(), |d| d.name().as_str().to_string());
            let pid = view.id().pid::<ipc::Service>().map_or(-1, |p| p.value());
            out.push((name, pid));
        }
        CallbackProgression::Continue
    })
    .map_err(|e| anyhow!("{e:?}"))
    .with_context(|| format!("domain {domain}: listing its nodes"))?;
    Ok(out)
}

/// Every domain that has files on this machine: the `<domain>` of every `iox2.<domain>.…`
/// entry in `/dev/shm` and under the iceoryx2 root directory, sorted, each once.
pub fn domains_with_files() -> Vec<String> {
    let mut found = Vec::new();
    let shm = iceoryx2_bb_posix::config::SHARED_MEMORY_DIRECTORY.to_string();
    collect_prefixed(Path::new(&shm), "iox2.", false, &mut found);
    if let Ok(root) = crate::files::private_root() {
        collect_prefixed(&root, "iox2.", true, &mut found);
    }
    let mut domains: Vec<String> = found
        .iter()
        .filter_map(|p| {
            let name = p.file_name()?.to_str()?;
            let rest = name.strip_prefix("iox2.")?;
            let d = rest.split('.').next()?;
            validate_domain(d).is_ok().then(|| d.to_string())
        })
        .collect();
    domains.sort();
    domains.dedup();
    domains
}

/// What [`clean_domain`] did.
#[derive(Debug, Clone, Default)]
pub struct Cleaned {
    /// Files and directories that existed before and are gone now.
    pub removed: Vec<PathBuf>,
    /// Files of the domain still there (not ours to remove, or in use).
    pub left: Vec<PathBuf>,
}

/// Removes every file of `domain` when no live process uses it: dead nodes through iceoryx2
/// ([`cleanup_domain`]), then any file with the domain's prefix still left that this user owns.
/// Refuses (an error naming the processes) while a node of the domain is alive.
pub fn clean_domain(domain: &str) -> Result<Cleaned> {
    let live = live_nodes(domain)?;
    if !live.is_empty() {
        let who: Vec<String> = live.iter().map(|(n, p)| format!("{n} (pid {p})")).collect();
        bail!(
            "domain {domain} is in use by {}: stop those processes first",
            who.join(", ")
        );
    }
    let before = leftover_files(domain);
    cleanup_domain(domain)?;
    // SAFETY: geteuid has no preconditions.
    let me = unsafe { libc::geteuid() };
    let mut rest = leftover_files(domain);
    // deepest first, so that a directory is empty when its turn comes
    rest.sort_by_key(|p| std::cmp::Reverse(p.components().count()));
    for p in &rest {
        use std::os::unix::fs::MetadataExt;
        let Ok(m) = std::fs::symlink_metadata(p) else {
            continue;
        };
        if m.uid() != me {
            continue;
        }
        let _ = if m.is_dir() {
            std::fs::remove_dir(p)
        } else {
            std::fs::remove_file(p)
        };
    }
    let left = leftover_files(domain);
    let removed = before.into_iter().filter(|p| !left.contains(p)).collect();
    Ok(Cleaned { removed, left })
}

/// Refuses (one line naming the path and its owner) any file of `domain` in `/dev/shm` or
/// under the private root that another user owns. Call before creating a node.
pub fn check_not_squatted(domain: &str) -> Result<()> {
    use std::os::unix::fs::MetadataExt;
    let me = crate::files::euid();
    let files = leftover_files(domain);
    let mut idle = None;
    for p in files {
        let Ok(m) = std::fs::symlink_metadata(&p) else {
            continue;
        };
        // an empty node-counter segment of ours, left by a process killed while it created
        // it, would make iceoryx2 wait for its initialisation: remove it if nobody is there
        if m.uid() == me
            && m.len() == 0
            && p.to_string_lossy().ends_with("global_mgmt")
            && *idle.get_or_insert_with(|| live_nodes(domain).is_ok_and(|l| l.is_empty()))
        {
            let _ = std::fs::remove_file(&p);
            continue;
        }
        if m.uid() != me {
            bail!(
                "domain {domain}: {} belongs to {}, not to this user: another user holds this domain (or planted the file); choose another --domain",
                p.display(),
                crate::files::user_name(m.uid())
            );
        }
    }
    Ok(())
}
