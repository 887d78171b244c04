//! The transport's errors: [`TransportError`], and [`PortError`], an iceoryx2 failure told in
//! the user's words.

use std::path::PathBuf;

use iceoryx2::node::{NodeCreationFailure, NodeListFailure};
use iceoryx2::port::listener::ListenerWaitError;
use iceoryx2::port::notifier::NotifierNotifyError;
use iceoryx2::port::update_connections::ConnectionFailure;
use iceoryx2::port::{LoanError, ReceiveError, SendError};
use iceoryx2::prelude::SemanticStringError;
use iceoryx2::service::service_name::ServiceNameError;

use super::{MAX_DOMAIN_LEN, MAX_NODES, MAX_SUBSCRIBERS, live_nodes};
use crate::files::{PrivateDirError, user_name};

/// What went wrong in [`crate::transport`]. Each variant names the domain (and the service,
/// where there is one) and carries the underlying error as its `source`, so `{:#}` prints
/// the whole chain on one line. The exception is [`TransportError::Port`]: see [`PortError`].
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TransportError {
    /// The domain name is empty or longer than [`MAX_DOMAIN_LEN`].
    #[error(
        "invalid domain {domain:?}: must be 1-{MAX_DOMAIN_LEN} characters, has {}",
        domain.len()
    )]
    DomainLength {
        /// The refused name.
        domain: String,
    },
    /// The domain name has a character outside `[A-Za-z0-9_-]`.
    #[error("invalid domain {domain:?}: character {character:?} is not in [A-Za-z0-9_-]")]
    DomainCharacter {
        /// The refused name.
        domain: String,
        /// Its first bad character.
        character: char,
    },
    /// The private root directory is refused ([`crate::files::private_root`]).
    #[error(transparent)]
    PrivateRoot(#[from] PrivateDirError),
    /// iceoryx2 does not accept the private root as its root path.
    #[error("{root}: not a usable iceoryx2 root path")]
    RootPath {
        /// The root directory.
        root: String,
        /// iceoryx2's error.
        #[source]
        source: SemanticStringError,
    },
    /// iceoryx2 does not accept the domain's prefix as a file name.
    #[error("domain {domain:?}: prefix {prefix:?} is no file name")]
    Prefix {
        /// The domain.
        domain: String,
        /// Its prefix ([`super::domain_prefix`]).
        prefix: String,
        /// iceoryx2's error.
        #[source]
        source: SemanticStringError,
    },
    /// iceoryx2 does not accept a service name.
    #[error("domain {domain}: service name {service:?}")]
    ServiceName {
        /// The domain.
        domain: String,
        /// The refused name.
        service: String,
        /// iceoryx2's error.
        #[source]
        source: ServiceNameError,
    },
    /// iceoryx2 does not accept a node name.
    #[error("domain {domain}: node name {node:?}")]
    NodeName {
        /// The domain.
        domain: String,
        /// The refused name.
        node: String,
        /// iceoryx2's error.
        #[source]
        source: SemanticStringError,
    },
    /// The SIGINT/SIGTERM handler could not be installed.
    #[error("installing the SIGINT/SIGTERM handler")]
    Signals(#[source] std::io::Error),
    /// The node-creation lock ([`super::create_node`]) could not be taken.
    #[error("domain {domain}: locking {} against concurrent node creation", path.display())]
    Lock {
        /// The domain.
        domain: String,
        /// The locked directory (the private root).
        path: PathBuf,
        /// `open` or `flock`'s error.
        #[source]
        source: std::io::Error,
    },
    /// A node that opens no service (clean-up, watch) could not be created.
    #[error("domain {domain}: creating the {purpose} node")]
    Node {
        /// The domain.
        domain: String,
        /// What the node is for, e.g. "clean-up".
        purpose: &'static str,
        /// iceoryx2's error.
        #[source]
        source: NodeCreationFailure,
    },
    /// The domain's node registry could not be read.
    #[error("domain {domain}: listing its nodes")]
    ListNodes {
        /// The domain.
        domain: String,
        /// iceoryx2's error.
        #[source]
        source: NodeListFailure,
    },
    /// [`super::clean_domain`] refused: live processes use the domain.
    #[error("domain {domain} is in use by {}: stop those processes first", users.join(", "))]
    InUse {
        /// The domain.
        domain: String,
        /// `"<node name> (pid <pid>)"` of each live node.
        users: Vec<String>,
    },
    /// A live process of the domain already has a node of this process's name (`"plant"` or
    /// `"controller"`): one of each per domain. Checked explicitly at start-up, because the
    /// services allow a second writer (the zenoh tunnel's port, docs/TWO_HOSTS.md).
    #[error(
        "another {node} already runs in domain {domain} ({}): stop it first, or give this one another --domain",
        pids.iter().map(|p| format!("pid {p}")).collect::<Vec<_>>().join(", ")
    )]
    AlreadyRunning {
        /// The domain.
        domain: String,
        /// `"plant"` or `"controller"`.
        node: String,
        /// The process ids of the other live nodes of that name.
        pids: Vec<i32>,
    },
    /// A file of the domain belongs to another user ([`super::check_not_squatted`]).
    #[error(
        "domain {domain}: {} belongs to {}, not to this user: another user holds this domain (or planted the file); choose another --domain",
        path.display(),
        user_name(*owner)
    )]
    Squatted {
        /// The domain.
        domain: String,
        /// The file.
        path: PathBuf,
        /// Its owner's uid.
        owner: u32,
    },
    /// The domain's node-counter segment exists but is not this user's owner-only file
    /// ([`super::node`]): another user may have planted it, or can write it.
    #[error(
        "domain {domain}: refusing {}: the node-counter segment is owned by {} with mode {mode:04o}, not this user's owner-only file (another user could overwrite it and lock the pair out of recovery); {}",
        path.display(),
        user_name(*owner),
        if *owner == crate::files::euid() {
            format!("remove it (`controller-proc clean --domain {domain}`)")
        } else {
            "choose another --domain".to_string()
        }
    )]
    OpenNodeCounter {
        /// The domain.
        domain: String,
        /// The segment's path in /dev/shm.
        path: PathBuf,
        /// Its owner's uid.
        owner: u32,
        /// Its permission bits (`mode & 0o7777`).
        mode: u32,
    },
    /// Creating (or inspecting) the owner-only node-counter segment failed ([`super::node`]).
    #[error("domain {domain}: creating the owner-only node-counter segment {}: {detail}", path.display())]
    NodeCounter {
        /// The domain.
        domain: String,
        /// The segment's path in /dev/shm.
        path: PathBuf,
        /// iceoryx2's or the system's error.
        detail: String,
    },
    /// After a node was created, a file of this user with the domain's prefix is open to group
    /// or others ([`super::node`]): iceoryx2 created a file this program does not pre-create.
    #[error(
        "domain {domain}: refusing to run: {} is open to other users (mode {mode:04o}); iceoryx2 created a shared file this program does not make owner-only (a changed file name in a new iceoryx2?), and another user could overwrite it",
        path.display()
    )]
    OpenToOthers {
        /// The domain.
        domain: String,
        /// The file.
        path: PathBuf,
        /// Its permission bits (`mode & 0o7777`).
        mode: u32,
    },
    /// Creating the node, a service or a port failed: the translated message.
    #[error(transparent)]
    Port(PortError),
    /// Loaning a sample failed.
    #[error("domain {domain}: {service}: loan_uninit")]
    Loan {
        /// The domain.
        domain: String,
        /// The outgoing service.
        service: &'static str,
        /// iceoryx2's error.
        #[source]
        source: LoanError,
    },
    /// Sending a sample failed.
    #[error("domain {domain}: {service}: send")]
    Send {
        /// The domain.
        domain: String,
        /// The outgoing service.
        service: &'static str,
        /// iceoryx2's error.
        #[source]
        source: SendError,
    },
    /// Notifying the peer failed.
    #[error("domain {domain}: {service}: notify")]
    Notify {
        /// The domain.
        domain: String,
        /// The outgoing event service.
        service: &'static str,
        /// iceoryx2's error.
        #[source]
        source: NotifierNotifyError,
    },
    /// Receiving a sample failed.
    #[error("domain {domain}: {service}: receive")]
    Receive {
        /// The domain.
        domain: String,
        /// The incoming service.
        service: &'static str,
        /// iceoryx2's error.
        #[source]
        source: ReceiveError,
    },
    /// Draining the incoming notifications failed.
    #[error("domain {domain}: {service}: listener try_wait")]
    ListenerWait {
        /// The domain.
        domain: String,
        /// The incoming event service.
        service: &'static str,
        /// iceoryx2's error.
        #[source]
        source: ListenerWaitError,
    },
    /// Waiting on the listener's socket failed (not `EINTR`: that is a timeout-like return).
    #[error("domain {domain}: {service}: ppoll on the listener socket")]
    Poll {
        /// The domain.
        domain: String,
        /// The incoming event service.
        service: &'static str,
        /// The system call's error.
        #[source]
        source: std::io::Error,
    },
    /// Connecting a port to the peer's ports failed.
    #[error("domain {domain}: {service}: {port} update_connections")]
    UpdateConnections {
        /// The domain.
        domain: String,
        /// The port's service.
        service: &'static str,
        /// `"publisher"`, `"subscriber"` or `"notifier"`.
        port: &'static str,
        /// iceoryx2's error.
        #[source]
        source: ConnectionFailure,
    },
}

impl TransportError {
    /// The translated iceoryx2 failure, if this is one.
    pub fn port_error(&self) -> Option<&PortError> {
        match self {
            Self::Port(p) => Some(p),
            _ => None,
        }
    }
}

/// An iceoryx2 failure told in the user's words: what happened, in which domain, what to do.
/// The iceoryx2 error's own name is kept in [`PortError::iceoryx2`]; the processes print it
/// on a second, indented line for bug reports ([`crate::cli::exit_status`]). It is not the
/// error's `source` on purpose: `{:#}` would append it to the first line.
#[derive(Debug, Clone)]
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
/// pendulum/state") by process `node_name` (`"?"`: no particular process) in `domain`.
pub(super) fn port_error(
    domain: &str,
    node_name: &str,
    what: &str,
    e: &dyn std::fmt::Debug,
) -> TransportError {
    let name = format!("{e:?}");
    let others = || {
        let me = std::process::id() as i32;
        live_nodes(domain)
            .unwrap_or_default()
            .into_iter()
            .filter(|(n, p)| n == node_name && *p != me)
            .map(|(_, p)| format!("pid {p}"))
            .collect::<Vec<String>>()
    };
    TransportError::Port(PortError {
        message: translate(domain, node_name, what, &name, others),
        iceoryx2: name,
    })
}

/// The message of [`port_error`] for iceoryx2 error name `name`; `others` lists the pids of
/// the other live processes named `node_name`.
fn translate(
    domain: &str,
    node_name: &str,
    what: &str,
    name: &str,
    others: impl FnOnce() -> Vec<String>,
) -> String {
    if name.contains("ExceedsMax") && node_name == "?" {
        format!(
            "domain {domain}: {what}: more processes use the domain than it allows ({MAX_NODES}): stop some, or use another --domain"
        )
    } else if name.contains("ExceedsMaxSupportedSubscribers") {
        format!(
            "domain {domain}: {what}: every subscriber place of the domain's services is taken ({MAX_SUBSCRIBERS}: the peer process and up to {} observers: recorders, monitors, servers): end an observer (pendulum-observe record, monitor or serve) first, or run without the recorder (--no-record)",
            MAX_SUBSCRIBERS - 1
        )
    } else if name.contains("ExceedsMax") {
        let pids = others();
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
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hot_path_errors_name_domain_service_and_iceoryx2_error() {
        let e = TransportError::Send {
            domain: "d1".into(),
            service: super::super::STATE_SERVICE,
            source: SendError::ConnectionBrokenSinceSenderNoLongerExists,
        };
        assert_eq!(e.to_string(), "domain d1: pendulum/state: send");
        let full = format!("{:#}", anyhow::Error::from(e));
        assert!(
            full.starts_with("domain d1: pendulum/state: send: ")
                && full.contains("ConnectionBrokenSinceSenderNoLongerExists"),
            "{full}"
        );
        let e = TransportError::ListenerWait {
            domain: "d2".into(),
            service: "pendulum/torque",
            source: ListenerWaitError::InternalFailure,
        };
        assert_eq!(
            e.to_string(),
            "domain d2: pendulum/torque: listener try_wait"
        );
        assert!(std::error::Error::source(&e).is_some());
        assert!(e.port_error().is_none());
    }

    #[test]
    fn port_errors_keep_the_iceoryx2_name_out_of_the_message() {
        let e = port_error(
            "dp",
            "?",
            "opening the service pendulum/state",
            &NodeCreationFailure::InsufficientPermissions,
        );
        let p = e.port_error().expect("a port error").clone();
        assert_eq!(p.iceoryx2, "InsufficientPermissions");
        assert_eq!(
            e.to_string(),
            "domain dp: opening the service pendulum/state: no permission for the domain's files (they belong to another user); use another --domain"
        );
        assert!(std::error::Error::source(&e).is_none());
        assert_eq!(format!("{:#}", anyhow::Error::from(e)), p.message);
    }

    #[test]
    fn translations() {
        let none = Vec::new;
        // too many observers is not "another plant"
        let m = translate("d", "plant", "x", "ExceedsMaxSupportedSubscribers", none);
        assert!(
            m.starts_with("domain d: x: every subscriber place of the domain's services is taken (4: the peer process and up to 3 observers"),
            "{m}"
        );
        let m = translate("d", "?", "x", "ExceedsMaxNumberOfNodes", none);
        assert!(
            m.contains("more processes use the domain than it allows (8)"),
            "{m}"
        );
        let m = translate("d", "plant", "x", "ExceedsMaxSupportedPublishers", || {
            vec!["pid 7".into()]
        });
        assert_eq!(
            m,
            "another plant already runs in domain d (pid 7): stop it first, or give this one another --domain"
        );
        let m = translate("d", "plant", "x", "ExceedsMaxSupportedPublishers", none);
        assert!(
            m.starts_with("another plant already runs in domain d: "),
            "{m}"
        );
        let m = translate("d", "plant", "x", "IncompatibleTypes", none);
        assert!(m.contains("controller-proc clean --domain d"), "{m}");
        let m = translate("d", "plant", "x", "InternalError", none);
        assert!(m.starts_with("domain d: x failed; "), "{m}");
    }

    #[test]
    fn squatted_and_in_use_name_the_domain() {
        let e = TransportError::InUse {
            domain: "dd".into(),
            users: vec!["plant (pid 1)".into(), "controller (pid 2)".into()],
        };
        assert_eq!(
            e.to_string(),
            "domain dd is in use by plant (pid 1), controller (pid 2): stop those processes first"
        );
        let e = TransportError::Squatted {
            domain: "dd".into(),
            path: "/dev/shm/iox2.dd.x".into(),
            owner: 0,
        };
        let s = e.to_string();
        assert!(
            s.starts_with("domain dd: /dev/shm/iox2.dd.x belongs to "),
            "{s}"
        );
        assert!(s.contains("uid 0"), "{s}");
    }

    #[test]
    fn a_second_process_of_a_name_is_refused_with_the_pids() {
        let e = TransportError::AlreadyRunning {
            domain: "d".into(),
            node: "controller".into(),
            pids: vec![7],
        };
        assert_eq!(
            e.to_string(),
            "another controller already runs in domain d (pid 7): stop it first, or give this one another --domain"
        );
    }
}
