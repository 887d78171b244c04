//! The common implementation of [`super::PlantPorts`] and [`super::ControllerPorts`]: one
//! node, two pub-sub services and two event services, four ports.

use std::cell::RefCell;
use std::fmt::Debug;
use std::mem::{ManuallyDrop, MaybeUninit};
use std::time::{Duration, Instant};

use common::wire::{StateSample, TorqueSample};
use iceoryx2::config::Config;
use iceoryx2::node::NodeView;
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::sample_mut_uninit::SampleMutUninit;
use iceoryx2::service::port_factory::{event, publish_subscribe};

use super::error::port_error;
use super::node::{create_node_with, remove_domain_segment_if_unused};
use super::{
    BUFFER, CleanupReport, MAX_LISTENERS, MAX_NODES, MAX_SUBSCRIBERS, MAX_WRITERS, TransportError,
    check_not_squatted, domain_config, install_termination_handler, termination_requested,
};

/// The iceoryx2 objects of one process. Field order is drop order: ports, then services,
/// then the node.
pub(super) struct Link<Tx: Payload, Rx: Payload> {
    pub(super) publisher: Publisher<ipc::Service, Tx, ()>,
    pub(super) subscriber: Subscriber<ipc::Service, Rx, ()>,
    pub(super) notifier: Notifier<ipc::Service>,
    pub(super) listener: Listener<ipc::Service>,
    pub(super) tx_pubsub: publish_subscribe::PortFactory<ipc::Service, Tx, ()>,
    pub(super) rx_pubsub: publish_subscribe::PortFactory<ipc::Service, Rx, ()>,
    pub(super) tx_event: event::PortFactory<ipc::Service>,
    pub(super) rx_event: event::PortFactory<ipc::Service>,
    pub(super) node: Node<ipc::Service>,
}

/// What a wire type needs to travel over the ports ([`StateSample`] and [`TorqueSample`]).
pub trait Payload: Debug + Copy + Send + ZeroCopySend + 'static {}
impl Payload for StateSample {}
impl Payload for TorqueSample {}

/// The common implementation of the two ports types.
pub(super) struct Endpoint<Tx: Payload, Rx: Payload> {
    pub(super) link: ManuallyDrop<Link<Tx, Rx>>,
    /// A sample loaned ahead of time by [`Endpoint::prepare`], so that the loan (cold after a
    /// sleep: ~6 µs here at a 10 ms period, against ~0.35 µs when warm) is off the latency path.
    /// Dropped before `link`.
    loaned: RefCell<Option<SampleMutUninit<ipc::Service, MaybeUninit<Tx>, ()>>>,
    /// The listener's Unix datagram socket (owned by the listener, valid while `link` lives).
    listener_fd: libc::c_int,
    config: Config,
    pub(super) domain: String,
    /// Outgoing and incoming service names (for errors).
    tx: &'static str,
    rx: &'static str,
    pub(super) startup_cleanup: CleanupReport,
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

fn service_name(domain: &str, s: &str) -> Result<ServiceName, TransportError> {
    ServiceName::new(s).map_err(|source| TransportError::ServiceName {
        domain: domain.to_string(),
        service: s.to_string(),
        source,
    })
}

pub(super) fn open_pubsub<S: iceoryx2::service::Service, T: Payload>(
    node: &Node<S>,
    name: &str,
    domain: &str,
) -> Result<publish_subscribe::PortFactory<S, T, ()>, TransportError> {
    node.service_builder(&service_name(domain, name)?)
        .publish_subscribe::<T>()
        .max_publishers(MAX_WRITERS)
        .max_subscribers(MAX_SUBSCRIBERS)
        .max_nodes(MAX_NODES)
        .history_size(0)
        .subscriber_max_buffer_size(BUFFER)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| port_error(domain, "?", &format!("opening the service {name}"), &e))
}

pub(super) fn open_event<S: iceoryx2::service::Service>(
    node: &Node<S>,
    name: &str,
    domain: &str,
) -> Result<event::PortFactory<S>, TransportError> {
    node.service_builder(&service_name(domain, name)?)
        .event()
        .max_notifiers(MAX_WRITERS)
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

/// The domain's configuration and a node named `node_name` in it, after the squatting check;
/// then what dead (e.g. SIGKILLed) processes of the domain left behind is removed, before any
/// service is opened, and counted.
pub(super) fn named_node<S: iceoryx2::service::Service>(
    domain: &str,
    node_name: &str,
) -> Result<(Config, Node<S>, CleanupReport), TransportError> {
    let config = domain_config(domain)?;
    check_not_squatted(domain)?;
    let name = NodeName::new(node_name).map_err(|source| TransportError::NodeName {
        domain: domain.to_string(),
        node: node_name.to_string(),
        source,
    })?;
    let node = create_node_with(domain, &config, Some(&name), |e| {
        port_error(
            domain,
            node_name,
            &format!("creating the {node_name}'s node"),
            &e,
        )
    })?;
    let cleanup = CleanupReport::of(&node);
    Ok((config, node, cleanup))
}

/// Refuses (naming their pids) other live nodes of the domain called `node_name`.
pub(super) fn refuse_a_second<S: iceoryx2::service::Service>(
    node: &Node<S>,
    domain: &str,
    node_name: &str,
) -> Result<(), TransportError> {
    let mut pids = Vec::new();
    Node::<S>::list(node.config(), |state| {
        if let NodeState::Alive(view) = &state
            && view.id() != node.id()
            && view
                .details()
                .as_ref()
                .is_some_and(|d| d.name().as_str() == node_name)
        {
            pids.push(view.id().pid::<S>().map_or(-1, |p| p.value()));
        }
        CallbackProgression::Continue
    })
    .map_err(|source| TransportError::ListNodes {
        domain: domain.to_string(),
        source,
    })?;
    if pids.is_empty() {
        Ok(())
    } else {
        Err(TransportError::AlreadyRunning {
            domain: domain.to_string(),
            node: node_name.to_string(),
            pids,
        })
    }
}

/// What [`ppoll_readable`] saw.
pub(super) enum Polled {
    /// The descriptor became readable.
    Readable,
    /// The deadline passed while waiting.
    TimedOut,
    /// The deadline had passed before the call: nothing was waited for.
    Expired,
    /// A signal ended the wait (EINTR).
    Interrupted,
}

/// Waits until `fd` is readable or CLOCK_MONOTONIC reaches `deadline_ns`: one `ppoll` with an
/// hrtimer-precise relative timeout and no signal-mask change. Allocation-free.
#[inline]
pub(super) fn ppoll_readable(fd: libc::c_int, deadline_ns: u64) -> std::io::Result<Polled> {
    let now = crate::clock::now_ns();
    if now >= deadline_ns {
        return Ok(Polled::Expired);
    }
    let left = deadline_ns - now;
    let ts = libc::timespec {
        tv_sec: (left / 1_000_000_000) as libc::time_t,
        tv_nsec: (left % 1_000_000_000) as libc::c_long,
    };
    let mut pfd = libc::pollfd {
        fd,
        events: libc::POLLIN,
        revents: 0,
    };
    // SAFETY: one valid, writable pollfd (count 1), a valid timespec, and a null signal mask
    // (no mask change); the caller keeps the descriptor open for the call.
    let rc = unsafe { libc::ppoll(&mut pfd, 1, &ts, std::ptr::null()) };
    if rc < 0 {
        let e = std::io::Error::last_os_error();
        if e.raw_os_error() == Some(libc::EINTR) {
            return Ok(Polled::Interrupted);
        }
        return Err(e);
    }
    Ok(if rc == 0 {
        Polled::TimedOut
    } else {
        Polled::Readable
    })
}

impl<Tx: Payload, Rx: Payload> Endpoint<Tx, Rx> {
    pub(super) fn new(
        domain: &str,
        node_name: &str,
        tx: &'static str,
        rx: &'static str,
    ) -> Result<Self, TransportError> {
        let (config, node, startup_cleanup) = named_node::<ipc::Service>(domain, node_name)?;

        // One plant and one controller per domain: the services admit a second writer (a
        // bridge's port), so a second process of this name is refused here, by name. Checked
        // after this node is registered: of two starting at once, at least one sees the other.
        refuse_a_second(&node, domain, node_name)?;

        install_termination_handler()?;

        let tx_pubsub = open_pubsub::<ipc::Service, Tx>(&node, tx, domain)?;
        let rx_pubsub = open_pubsub::<ipc::Service, Rx>(&node, rx, domain)?;
        let tx_event = open_event(&node, tx, domain)?;
        let rx_event = open_event(&node, rx, domain)?;

        let failed = |port: &str, service: &str| {
            let what = format!("the {node_name}'s {port} on {service}");
            move |e: &dyn Debug| port_error(domain, node_name, &what, e)
        };
        let publisher = tx_pubsub
            .publisher_builder()
            .create()
            .map_err(|e| failed("publisher", tx)(&e))?;
        let subscriber = rx_pubsub
            .subscriber_builder()
            .buffer_size(BUFFER)
            .create()
            .map_err(|e| failed("subscriber", rx)(&e))?;
        let notifier = tx_event
            .notifier_builder()
            .create()
            .map_err(|e| failed("notifier", tx)(&e))?;
        let listener = rx_event
            .listener_builder()
            .create()
            .map_err(|e| failed("listener", rx)(&e))?;

        // SAFETY: `native_handle` is unsafe because the caller could close or replace the
        // descriptor behind the listener's back; it is only stored and passed to `ppoll`, and
        // `link` (which owns the listener) is dropped only in `Drop`, after the last use.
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
            tx,
            rx,
            startup_cleanup,
        })
    }

    /// Loans the next outgoing sample now (no-op if one is already loaned).
    pub(super) fn prepare(&self) -> Result<(), TransportError> {
        let mut slot = self.loaned.borrow_mut();
        if slot.is_none() {
            *slot = Some(self.loan()?);
        }
        Ok(())
    }

    fn loan(&self) -> Result<SampleMutUninit<ipc::Service, MaybeUninit<Tx>, ()>, TransportError> {
        self.link
            .publisher
            .loan_uninit()
            .map_err(|source| TransportError::Loan {
                domain: self.domain.clone(),
                service: self.tx,
                source,
            })
    }

    fn notify(&self) -> Result<(), TransportError> {
        self.link
            .notifier
            .notify()
            .map(drop)
            .map_err(|source| TransportError::Notify {
                domain: self.domain.clone(),
                service: self.tx,
                source,
            })
    }

    #[inline]
    pub(super) fn publish(&self, v: &Tx) -> Result<(), TransportError> {
        let prepared = self.loaned.borrow_mut().take();
        let sample = match prepared {
            Some(s) => s,
            None => self.loan()?,
        };
        let sample = sample.write_payload(*v);
        sample.send().map_err(|source| TransportError::Send {
            domain: self.domain.clone(),
            service: self.tx,
            source,
        })?;
        self.notify()
    }

    #[inline]
    pub(super) fn try_recv(&self) -> Result<Option<Rx>, TransportError> {
        Ok(self
            .link
            .subscriber
            .receive()
            .map_err(|source| TransportError::Receive {
                domain: self.domain.clone(),
                service: self.rx,
                source,
            })?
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
    pub(super) fn wait_event(&self, timeout: Duration) -> Result<bool, TransportError> {
        let deadline = crate::clock::now_ns().saturating_add(timeout.as_nanos() as u64);
        loop {
            if self.drain_events()? > 0 {
                return Ok(true);
            }
            match ppoll_readable(self.listener_fd, deadline) {
                Ok(Polled::Readable) => {}
                Ok(Polled::TimedOut) => return Ok(self.drain_events()? > 0),
                Ok(Polled::Expired | Polled::Interrupted) => return Ok(false),
                Err(source) => {
                    return Err(TransportError::Poll {
                        domain: self.domain.clone(),
                        service: self.rx,
                        source,
                    });
                }
            }
        }
    }

    #[inline]
    pub(super) fn drain_events(&self) -> Result<u64, TransportError> {
        match self.link.listener.try_wait(|_| {}) {
            Ok(n) => Ok(n),
            Err(ListenerWaitError::InterruptSignal) => Ok(0),
            Err(source) => Err(TransportError::ListenerWait {
                domain: self.domain.clone(),
                service: self.rx,
                source,
            }),
        }
    }

    pub(super) fn warm_up(&self) -> Result<(), TransportError> {
        self.drain_events()?;
        self.notify()
    }

    pub(super) fn peer_connected(&self) -> bool {
        let l = &*self.link;
        l.tx_pubsub.dynamic_config().number_of_subscribers() >= 1
            && l.rx_pubsub.dynamic_config().number_of_publishers() >= 1
            && l.tx_event.dynamic_config().number_of_listeners() >= 1
            && l.rx_event.dynamic_config().number_of_notifiers() >= 1
    }

    pub(super) fn peer_publishing(&self) -> bool {
        self.link.rx_pubsub.dynamic_config().number_of_publishers() >= 1
    }

    pub(super) fn wait_for_peer(
        &self,
        timeout: Duration,
        stop: &dyn Fn() -> bool,
    ) -> Result<bool, TransportError> {
        let start = Instant::now();
        loop {
            if self.peer_connected() {
                let l = &*self.link;
                let failed = |port, service| {
                    move |source| TransportError::UpdateConnections {
                        domain: self.domain.clone(),
                        service,
                        port,
                        source,
                    }
                };
                l.publisher
                    .update_connections()
                    .map_err(failed("publisher", self.tx))?;
                l.subscriber
                    .update_connections()
                    .map_err(failed("subscriber", self.rx))?;
                l.notifier
                    .update_connections()
                    .map_err(failed("notifier", self.tx))?;
                return Ok(true);
            }
            if stop() || termination_requested() || start.elapsed() >= timeout {
                return Ok(false);
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    pub(super) fn cleanup_dead_nodes(&self) -> CleanupReport {
        CleanupReport::of(&self.link.node)
    }
}

impl<Tx: Payload, Rx: Payload> Drop for Endpoint<Tx, Rx> {
    fn drop(&mut self) {
        // a loaned sample refers to the publisher: return it first
        self.loaned.get_mut().take();
        // SAFETY: `link` is not used after this line (the rest of `drop` reads only `config`
        // and `domain`), and this is the only place it is dropped.
        unsafe { ManuallyDrop::drop(&mut self.link) };
        remove_domain_segment_if_unused(&self.domain, &self.config);
    }
}
