//! [`PlantPorts`] and [`ControllerPorts`]: the two processes' sides of the link, one type each
//! over the common `Endpoint` (private).

use std::time::Duration;

use common::wire::{StateSample, TorqueSample};

use super::endpoint::Endpoint;
use super::{CleanupReport, STATE_SERVICE, TORQUE_SERVICE, TransportError, termination_requested};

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
                the SIGINT/SIGTERM handler ([`install_termination_handler`](super::install_termination_handler)).")]
            pub fn new(domain: &str) -> Result<Self, TransportError> {
                Endpoint::new(domain, $node, $txs, $rxs).map($name)
            }

            #[doc = concat!("Sends one ", $txn, " (loan_uninit, write_payload, send) and \
                notifies the ", $txn, " event. One heap allocation per call, inside iceoryx2 0.10's \
                `loan_uninit` (a 48-byte `Rc`, freed by `send`); nothing else allocates.")]
            #[inline]
            pub fn $publish(&self, v: &$tx) -> Result<(), TransportError> {
                self.0.publish(v)
            }

            #[doc = concat!("Loans the next ", $txn, " now, so that the next publish only \
                writes and sends (call it when idle, e.g. right after a cycle). One heap \
                allocation inside iceoryx2 0.10's `loan_uninit` (a 48-byte `Rc`).")]
            #[inline]
            pub fn prepare_publish(&self) -> Result<(), TransportError> {
                self.0.prepare()
            }

            #[doc = concat!("Takes the oldest unread ", $rxn, ", if any (non-blocking, \
                allocation-free). Call until `None` to get all.")]
            #[inline]
            pub fn $try_recv(&self) -> Result<Option<$rx>, TransportError> {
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
            pub fn $wait(&self, timeout: Duration) -> Result<bool, TransportError> {
                self.0.wait_event(timeout)
            }

            /// Makes the first use of both event sockets before the loop, so that the loop's
            /// first cycle makes no system call a later one does not: iceoryx2 0.10 switches a
            /// listener's and a notifier's Unix socket to non-blocking mode (`fcntl` F_GETFL +
            /// F_SETFL) on first use. Drains pending notifications and sends one to the peer,
            /// which treats it like any spurious wake-up (a notification is always followed by
            /// a `try_recv_*`). Call once the peer is connected.
            pub fn warm_up(&self) -> Result<(), TransportError> {
                self.0.warm_up()
            }

            /// Discards pending notifications of the incoming event without blocking; returns
            /// how many there were. Allocation-free.
            #[inline]
            pub fn drain_events(&self) -> Result<u64, TransportError> {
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
            pub fn wait_for_peer(&self, timeout: Duration, stop: &dyn Fn() -> bool) -> Result<bool, TransportError> {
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
