//! [`Tap`]: a read-only observer of a domain's two sample streams, for tools beside the loop
//! (the recorder, the live monitor).
//!
//! A tap is one more subscriber on [`STATE_SERVICE`] and on [`TORQUE_SERVICE`] (iceoryx2
//! fan-out: the publisher writes each sample once into shared memory and hands every
//! subscriber its offset). It owns no publisher, no notifier and no listener:
//!
//! - it cannot inject a sample or a wake-up into the loop;
//! - the loop's notify costs what it costs without it (each listener of an event service adds
//!   one datagram per notify to the notifier's work; a tap adds none): a tap polls, it is
//!   never woken;
//! - a slow or stopped tap never blocks a publisher: the services have safe overflow, so a
//!   tap more than [`BUFFER`] samples behind loses its oldest samples (a gap in `seq` it can
//!   count), and the publisher's pool is sized by iceoryx2 for every subscriber's full buffer.
//!
//! What a tap does cost the loop, once: iceoryx2 0.10's `send` updates the publisher's
//! connections when the set of subscribers changed, so the first send after a tap attaches
//! maps the tap's channel (system calls and allocations on the publisher's thread), and the
//! first send after it leaves (or after a killed tap's node is cleaned up) unmaps it. A tap
//! started *before* the loop (as `scripts/run.sh` starts the recorder) is connected in the
//! loop's set-up ([`super::PlantPorts::wait_for_peer`]), off the real-time path.
//!
//! The tap's node is named (`recorder`, `monitor`, ...), so the processes' peer watch, which
//! looks for the node named `plant` or `controller`, never takes it for the peer.

use std::mem::ManuallyDrop;

use common::wire::{StateSample, TorqueSample};
use iceoryx2::config::Config;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe;

use super::endpoint::{named_node, open_pubsub};
use super::error::port_error;
use super::node::remove_domain_segment_if_unused;
use super::{BUFFER, CleanupReport, STATE_SERVICE, TORQUE_SERVICE, TransportError};

/// The iceoryx2 objects of a tap; field order is drop order (ports, services, node).
struct TapLink {
    state: Subscriber<ipc::Service, StateSample, ()>,
    torque: Subscriber<ipc::Service, TorqueSample, ()>,
    state_pubsub: publish_subscribe::PortFactory<ipc::Service, StateSample, ()>,
    torque_pubsub: publish_subscribe::PortFactory<ipc::Service, TorqueSample, ()>,
    node: Node<ipc::Service>,
}

/// A read-only subscriber to both sample streams of a domain (see the [module docs](self)).
pub struct Tap {
    link: ManuallyDrop<TapLink>,
    config: Config,
    domain: String,
    startup_cleanup: CleanupReport,
}

impl std::fmt::Debug for Tap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Tap")
            .field("domain", &self.domain)
            .field("node", &self.link.node.id())
            .finish()
    }
}

impl Tap {
    /// Creates a node named `node_name` in `domain` and subscribes to both services
    /// (open-or-create with the loop's own settings, so the tap may start before the loop).
    /// Removes dead nodes of the domain first, as the processes do.
    pub fn new(domain: &str, node_name: &str) -> Result<Self, TransportError> {
        let (config, node, startup_cleanup) = named_node::<ipc::Service>(domain, node_name)?;
        let state_pubsub = open_pubsub::<ipc::Service, StateSample>(&node, STATE_SERVICE, domain)?;
        let torque_pubsub =
            open_pubsub::<ipc::Service, TorqueSample>(&node, TORQUE_SERVICE, domain)?;
        let failed = |service: &str| {
            let what = format!("the {node_name}'s subscriber on {service}");
            move |e: &dyn std::fmt::Debug| port_error(domain, node_name, &what, e)
        };
        let state = state_pubsub
            .subscriber_builder()
            .buffer_size(BUFFER)
            .create()
            .map_err(|e| failed(STATE_SERVICE)(&e))?;
        let torque = torque_pubsub
            .subscriber_builder()
            .buffer_size(BUFFER)
            .create()
            .map_err(|e| failed(TORQUE_SERVICE)(&e))?;
        Ok(Self {
            link: ManuallyDrop::new(TapLink {
                state,
                torque,
                state_pubsub,
                torque_pubsub,
                node,
            }),
            config,
            domain: domain.to_string(),
            startup_cleanup,
        })
    }

    /// Takes the oldest unread state sample, if any (non-blocking).
    pub fn try_recv_state(&self) -> Result<Option<StateSample>, TransportError> {
        self.link
            .state
            .receive()
            .map(|s| s.map(|s| *s))
            .map_err(|source| TransportError::Receive {
                domain: self.domain.clone(),
                service: STATE_SERVICE,
                source,
            })
    }

    /// Takes the oldest unread torque sample, if any (non-blocking).
    pub fn try_recv_torque(&self) -> Result<Option<TorqueSample>, TransportError> {
        self.link
            .torque
            .receive()
            .map(|s| s.map(|s| *s))
            .map_err(|source| TransportError::Receive {
                domain: self.domain.clone(),
                service: TORQUE_SERVICE,
                source,
            })
    }

    /// True while the state service has a publisher (a plant is attached). A killed plant's
    /// publisher stays until its dead node is cleaned up ([`Tap::cleanup_dead_nodes`]).
    pub fn plant_publishing(&self) -> bool {
        self.link
            .state_pubsub
            .dynamic_config()
            .number_of_publishers()
            >= 1
    }

    /// True while the torque service has a publisher (a controller is attached).
    pub fn controller_publishing(&self) -> bool {
        self.link
            .torque_pubsub
            .dynamic_config()
            .number_of_publishers()
            >= 1
    }

    /// Removes dead nodes of the domain now (a killed plant or controller).
    pub fn cleanup_dead_nodes(&self) -> CleanupReport {
        CleanupReport::of(&self.link.node)
    }

    /// Dead nodes removed at construction.
    pub fn startup_cleanup(&self) -> CleanupReport {
        self.startup_cleanup
    }

    /// The domain given at construction.
    pub fn domain(&self) -> &str {
        &self.domain
    }
}

impl Drop for Tap {
    fn drop(&mut self) {
        // SAFETY: `link` is not used after this line and this is the only place it is dropped.
        unsafe { ManuallyDrop::drop(&mut self.link) };
        remove_domain_segment_if_unused(&self.domain, &self.config);
    }
}
