//! The local half of a link between two hosts (`pendulum-link`, docs/TWO_HOSTS.md): on the
//! plant's host it reads the plant's states and writes the torques that came over the network;
//! on the controller's host it reads the controller's torques and writes the states.
//!
//! One node named [`LINK_NODE`] in the domain, and two ports on each side:
//!
//! | host       | [`Inlet`] (subscriber + listener) | [`Outlet`] (publisher + notifier) |
//! |------------|-----------------------------------|-----------------------------------|
//! | plant      | [`STATE_SERVICE`]                 | [`TORQUE_SERVICE`]                |
//! | controller | [`TORQUE_SERVICE`]                | [`STATE_SERVICE`]                 |
//!
//! so each host's process sees what it sees through iceoryx2's zenoh tunnel: its peer's ports
//! exist (they are the link's), its peer's node does not (the link's node is not named
//! `plant` or `controller`): the plant greets a controller behind a bridge with its hello and
//! the controller judges a remote plant by its silence ([`crate::liveness`]). A link never
//! writes the service it reads, so nothing it forwards comes back to it.
//!
//! The services are opened with the processes' own settings (open-or-create, so the link may
//! start before or after its process), after the domain's dead nodes are removed; a second
//! live link of the domain on this host is refused by name. The ports use iceoryx2's
//! thread-safe variant ([`LinkService`], the same shared memory as the processes' `ipc`
//! ports), so the [`Outlet`] can be written from the network library's receive thread without
//! a hand-over to another thread.

use std::mem::MaybeUninit;
use std::time::Duration;

use common::wire::{StateSample, TorqueSample};
use iceoryx2::config::Config;
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use super::endpoint::{
    Payload, Polled, named_node, open_event, open_pubsub, ppoll_readable, refuse_a_second,
};
use super::error::port_error;
use super::install_termination_handler;
use super::node::remove_domain_segment_if_unused;
use super::{BUFFER, CleanupReport, STATE_SERVICE, TORQUE_SERVICE, TransportError};

/// iceoryx2's thread-safe inter-process variant: the same shared memory and sockets as the
/// processes' `ipc::Service`, with ports that may move between threads.
pub type LinkService = ipc_threadsafe::Service;

/// The name of a link's node (never `plant` or `controller`: the processes' peer watch looks
/// for those).
pub const LINK_NODE: &str = "link";

/// The reading half: a subscriber and a listener on one local service.
pub struct Inlet<T: Payload> {
    subscriber: Subscriber<LinkService, T, ()>,
    listener: Listener<LinkService>,
    /// The listener's Unix datagram socket (owned by the listener, valid while it lives).
    listener_fd: libc::c_int,
    domain: String,
    service: &'static str,
}

/// The writing half: a publisher and a notifier on one local service.
pub struct Outlet<T: Payload> {
    publisher: Publisher<LinkService, T, ()>,
    notifier: Notifier<LinkService>,
    domain: String,
    service: &'static str,
}

/// The link's node; drop it after its [`Inlet`] and [`Outlet`]: the last node of the domain
/// to leave removes the domain's node-counter segment, as the processes' ports do.
pub struct LinkNode {
    node: Node<LinkService>,
    config: Config,
    domain: String,
    /// Dead nodes of the domain removed when the link's node was created.
    pub startup_cleanup: CleanupReport,
}

macro_rules! debug_as {
    ($t:ident) => {
        impl<T: Payload> std::fmt::Debug for $t<T> {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.debug_struct(stringify!($t))
                    .field("domain", &self.domain)
                    .field("service", &self.service)
                    .finish()
            }
        }
    };
}
debug_as!(Inlet);
debug_as!(Outlet);

impl std::fmt::Debug for LinkNode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LinkNode")
            .field("domain", &self.domain)
            .field("node", &self.node.id())
            .finish()
    }
}

impl Drop for LinkNode {
    fn drop(&mut self) {
        remove_domain_segment_if_unused(&self.domain, &self.config);
    }
}

/// The link's ports on the plant's host: reads states, writes torques.
pub type PlantHost = (Inlet<StateSample>, Outlet<TorqueSample>, LinkNode);
/// The link's ports on the controller's host: reads torques, writes states.
pub type ControllerHost = (Inlet<TorqueSample>, Outlet<StateSample>, LinkNode);

/// Opens the link's node and ports on the plant's host of `domain` (module docs). Installs the
/// SIGINT/SIGTERM handler ([`install_termination_handler`]).
pub fn plant_host(domain: &str) -> Result<PlantHost, TransportError> {
    open(domain, STATE_SERVICE, TORQUE_SERVICE)
}

/// Opens the link's node and ports on the controller's host of `domain` (module docs).
/// Installs the SIGINT/SIGTERM handler ([`install_termination_handler`]).
pub fn controller_host(domain: &str) -> Result<ControllerHost, TransportError> {
    open(domain, TORQUE_SERVICE, STATE_SERVICE)
}

fn open<In: Payload, Out: Payload>(
    domain: &str,
    input: &'static str,
    output: &'static str,
) -> Result<(Inlet<In>, Outlet<Out>, LinkNode), TransportError> {
    let (config, node, startup_cleanup) = named_node::<LinkService>(domain, LINK_NODE)?;
    refuse_a_second(&node, domain, LINK_NODE)?;
    install_termination_handler()?;
    let failed = |port: &str, service: &str| {
        let what = format!("the link's {port} on {service}");
        move |e: &dyn std::fmt::Debug| port_error(domain, LINK_NODE, &what, e)
    };
    let in_pubsub = open_pubsub::<LinkService, In>(&node, input, domain)?;
    let in_event = open_event(&node, input, domain)?;
    let out_pubsub = open_pubsub::<LinkService, Out>(&node, output, domain)?;
    let out_event = open_event(&node, output, domain)?;
    let subscriber = in_pubsub
        .subscriber_builder()
        .buffer_size(BUFFER)
        .create()
        .map_err(|e| failed("subscriber", input)(&e))?;
    let listener = in_event
        .listener_builder()
        .create()
        .map_err(|e| failed("listener", input)(&e))?;
    let publisher = out_pubsub
        .publisher_builder()
        .create()
        .map_err(|e| failed("publisher", output)(&e))?;
    let notifier = out_event
        .notifier_builder()
        .create()
        .map_err(|e| failed("notifier", output)(&e))?;
    // SAFETY: `native_handle` is unsafe because the caller could close or replace the
    // descriptor behind the listener's back; it is only stored and passed to `ppoll` while the
    // listener (a field of the same Inlet) lives.
    let listener_fd = unsafe { listener.file_descriptor().native_handle() };
    Ok((
        Inlet {
            subscriber,
            listener,
            listener_fd,
            domain: domain.to_string(),
            service: input,
        },
        Outlet {
            publisher,
            notifier,
            domain: domain.to_string(),
            service: output,
        },
        LinkNode {
            node,
            config,
            domain: domain.to_string(),
            startup_cleanup,
        },
    ))
}

impl<T: Payload> Inlet<T> {
    /// The local service this half reads.
    pub fn service(&self) -> &'static str {
        self.service
    }

    /// Takes the oldest unread sample, if any (non-blocking). Call until `None`.
    pub fn try_recv(&self) -> Result<Option<T>, TransportError> {
        Ok(self
            .subscriber
            .receive()
            .map_err(|source| TransportError::Receive {
                domain: self.domain.clone(),
                service: self.service,
                source,
            })?
            .map(|s| *s))
    }

    /// Discards pending notifications without blocking; returns how many there were.
    pub fn drain_events(&self) -> Result<u64, TransportError> {
        match self.listener.try_wait(|_| {}) {
            Ok(n) => Ok(n),
            Err(ListenerWaitError::InterruptSignal) => Ok(0),
            Err(source) => Err(TransportError::ListenerWait {
                domain: self.domain.clone(),
                service: self.service,
                source,
            }),
        }
    }

    /// Blocks until the local writer notifies or `timeout` passes (hrtimer-precise `ppoll` on
    /// the listener's socket, as the processes wait); drains the notifications. `Ok(true)` if
    /// one arrived; `Ok(false)` on timeout or when a signal interrupted the wait. Always
    /// follow with [`Inlet::try_recv`]: a sample may be there without a notification.
    pub fn wait(&self, timeout: Duration) -> Result<bool, TransportError> {
        let deadline = crate::clock::now_ns().saturating_add(timeout.as_nanos() as u64);
        loop {
            if self.drain_events()? > 0 {
                return Ok(true);
            }
            match ppoll_readable(self.listener_fd, deadline) {
                Ok(Polled::Readable) => continue,
                Ok(Polled::TimedOut) => return Ok(self.drain_events()? > 0),
                Ok(Polled::Expired | Polled::Interrupted) => return Ok(false),
                Err(source) => {
                    return Err(TransportError::Poll {
                        domain: self.domain.clone(),
                        service: self.service,
                        source,
                    });
                }
            }
        }
    }
}

impl<T: Payload> Outlet<T> {
    /// The local service this half writes.
    pub fn service(&self) -> &'static str {
        self.service
    }

    /// Sends one sample (loan, write, send) and notifies the local reader.
    pub fn publish(&self, v: &T) -> Result<(), TransportError> {
        let sample: iceoryx2::sample_mut_uninit::SampleMutUninit<LinkService, MaybeUninit<T>, ()> =
            self.publisher
                .loan_uninit()
                .map_err(|source| TransportError::Loan {
                    domain: self.domain.clone(),
                    service: self.service,
                    source,
                })?;
        sample
            .write_payload(*v)
            .send()
            .map_err(|source| TransportError::Send {
                domain: self.domain.clone(),
                service: self.service,
                source,
            })?;
        self.notifier
            .notify()
            .map(drop)
            .map_err(|source| TransportError::Notify {
                domain: self.domain.clone(),
                service: self.service,
                source,
            })
    }
}
