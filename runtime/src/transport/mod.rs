//! iceoryx2 0.10 ports of the two processes, isolated per *domain*.
//!
//! # Domain
//!
//! A domain is a short name (see [`validate_domain`]). Each process builds its iceoryx2
//! [`Config`](iceoryx2::config::Config) from `Config::default()` (no config file is read) with the global prefix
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
//! Pub-sub: `max_publishers(`[`MAX_WRITERS`]`)` (the writing process and one bridge port, so
//! that iceoryx2's zenoh tunnel can carry the service to another host; a second plant or
//! controller is refused by node name at start-up, [`TransportError::AlreadyRunning`]),
//! `max_subscribers(`
//! [`MAX_SUBSCRIBERS`]`)`, `history_size(0)`, `subscriber_max_buffer_size(`[`BUFFER`]`)` with
//! safe overflow (a publisher never blocks; a reader more than [`BUFFER`] samples behind loses
//! the oldest, which shows as a sequence gap). Event: `max_notifiers(`[`MAX_WRITERS`]`)`. Both sides use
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
//! allocator. Error paths allocate (the [`TransportError`]'s strings).
//!
//! # Signals
//!
//! [`install_termination_handler`] (called by the processes first thing, and by the ports'
//! construction) installs a SIGINT/SIGTERM/SIGHUP handler (signal-hook) that only sets an
//! atomic flag (SIGHUP, a closed terminal, means what SIGTERM means), and follows the launcher's
//! death ([`signals::LAUNCHER_PID_ENV`]: `PR_SET_PDEATHSIG`):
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
//! itself), so nothing of the domain is left ([`leftover_files`]). Nodes are created, and that
//! segment removed, under a lock that keeps the removal out of a concurrent node creation
//! ([`node`] says exactly what it covers).
//!
//! # Errors
//!
//! Everything fallible returns [`TransportError`]: the domain (and the service) in its
//! message, iceoryx2's or the system's error as its `source`. A failure to create the node,
//! a service or a port is translated into what to do ([`PortError`]).
//!
//! # Layout
//!
//! [`config`]: the domain and its iceoryx2 configuration;
//! [`error`]: the errors; [`signals`]: the termination flag;
//! [`node`]: node creation and the node-counter segment;
//! [`ports`] over `endpoint`: the ports of both processes;
//! [`scan`]: the domain's files, its live nodes, clean-up;
//! [`tap`]: a read-only observer of both streams (recorder, monitor);
//! [`bridge`]: the local half of a link between two hosts (`pendulum-link`).

pub mod bridge;
pub mod config;
mod endpoint;
pub mod error;
pub mod node;
pub mod ports;
pub mod scan;
pub mod signals;
pub mod tap;

pub use config::{MAX_DOMAIN_LEN, domain_config, domain_prefix, validate_domain};
pub use endpoint::Payload;
pub use error::{PortError, TransportError};
pub use node::create_node;
pub use ports::{ControllerPorts, PlantPorts};
pub use scan::{
    Cleaned, CleanupReport, check_not_squatted, clean_domain, cleanup_domain, domains_with_files,
    leftover_files, live_nodes,
};
pub use signals::{install_termination_handler, termination_requested};
pub use tap::Tap;

// Used in the module docs' table.
#[allow(unused_imports)]
use common::wire::{StateSample, TorqueSample};

/// Name of the plant → controller service (pub-sub of [`StateSample`] and its event).
pub const STATE_SERVICE: &str = "pendulum/state";
/// Name of the controller → plant service (pub-sub of [`TorqueSample`] and its event).
pub const TORQUE_SERVICE: &str = "pendulum/torque";
/// Subscriber buffer per connection: samples a slow reader may fall behind without loss.
/// Sized for the hypervisor's vCPU pauses (up to ~23 ms seen on the VM this was measured on) at a 1 ms
/// period with a rehearsal per cycle (two samples per cycle): 128 samples = 64 ms.
pub const BUFFER: usize = 128;
/// Publishers per pub-sub service and notifiers per event service: the process that writes
/// it, and one bridge port (the zenoh tunnel's, which both reads and writes every service it
/// bridges; docs/TWO_HOSTS.md). A second plant or controller is refused by name at start-up
/// ([`TransportError::AlreadyRunning`]), not by this limit.
pub const MAX_WRITERS: usize = 2;
/// Subscribers allowed per pub-sub service (the peer plus monitoring tools).
pub const MAX_SUBSCRIBERS: usize = 4;
/// Listeners allowed per event service.
pub const MAX_LISTENERS: usize = 4;
/// Nodes allowed per service.
pub const MAX_NODES: usize = 8;
