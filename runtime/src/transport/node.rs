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
//!
//! # The segment is owner-only: created here, before iceoryx2 would create it 0666
//!
//! iceoryx2 0.10 creates the node-counter segment with `enable_global_access(true)`, i.e.
//! mode 0666: any local user could overwrite it (its version word or its counter) and every
//! later node creation of the domain fails (`UnableToGenerateUniqueNodeId`), which locks a
//! running pair out of recovery (a replacement controller cannot start). So before any
//! iceoryx2 node of a domain is built, inside the creation lock, `create_node_with` creates
//! the segment itself (`ensure_private_node_counter`) through iceoryx2's own storage layer
//! (`iceoryx2_cal::dynamic_storage::posix_shared_memory`, the storage iceoryx2's `ipc`
//! service uses for it) with iceoryx2's prefix, suffix, path and name, the same payload layout
//! (`#[repr(C)]`, one `AtomicU32`) and type name, `has_ownership(false)` (nobody unlinks it on
//! drop) and `enable_global_access(false)`: mode 0600. iceoryx2's `open_or_create` then *opens*
//! this file: its open checks only that the file is readable by its owner and that the version
//! word matches (`posix_shared_memory::Builder::open_impl`), never the mode. In /dev/shm
//! (sticky, mode 1777) another user can neither write, truncate, unlink nor rename a 0600
//! file of ours.
//!
//! If the segment already exists it is used only if it is a regular file owned by this user
//! with no group or other permission bit (`fstat`); otherwise the node is not built and the
//! run refuses with one line naming the file, its owner and its mode
//! ([`TransportError::OpenNodeCounter`]). After the node is built, every file of this user in
//! /dev/shm with the domain's prefix is checked again, and one open to group or others is
//! refused ([`TransportError::OpenToOthers`]): that catches an iceoryx2 that names the
//! segment differently (then our file would not be the one it opens) or adds another
//! world-writable file.
//!
//! Why not a umask around iceoryx2's creation: iceoryx2 creates the file 0200 and then
//! `fchmod`s it to its final mode, and `fchmod` ignores the umask. Why not a private prefix:
//! the name is `<prefix><hash of the type name>_node.<version><global_mgmt_suffix>` in
//! /dev/shm whatever the prefix, and /dev/shm is open to every user. The file name is composed
//! inside iceoryx2 from a private constant (`node`), the package version and
//! `global.node.global_mgmt_suffix`, and the hash of the private payload type's name
//! (`iceoryx2::node::global_management_segment::State`); `node_counter_config` composes
//! the same, and the unit test `the_node_counter_segment_is_owner_only` fails if iceoryx2's
//! file is not ours (0600) after a node is created.

use std::os::fd::AsRawFd;
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

use iceoryx2::config::Config;
use iceoryx2::node::NodeCreationFailure;
use iceoryx2::prelude::*;
use iceoryx2_bb_concurrency::atomic::AtomicU32;
use iceoryx2_cal::dynamic_storage::DynamicStorageCreateError;
use iceoryx2_cal::dynamic_storage::posix_shared_memory::{
    Builder as StorageBuilder, Configuration as StorageConfiguration, Storage,
};
use iceoryx2_cal::dynamic_storage::{DynamicStorage, DynamicStorageBuilder};
use iceoryx2_cal::named_concept::{NamedConceptBuilder, NamedConceptConfiguration};

use super::TransportError;

/// The node-counter segment's payload: the layout of iceoryx2 0.10's private
/// `node::global_management_segment::State` (`#[repr(C)]`, one `AtomicU32` from
/// `iceoryx2_bb_concurrency`), which iceoryx2 opens in the file this module creates.
#[derive(Debug, Default, ZeroCopySend)]
#[repr(C)]
struct NodeCounter {
    node_counter: AtomicU32,
}

/// `core::any::type_name` of iceoryx2's `State`: its SHA-1 is part of the file name.
const ICEORYX2_STATE_TYPE: &str = "iceoryx2::node::global_management_segment::State";

/// iceoryx2's private `GLOBAL_MGMT_NAME`.
const NODE_COUNTER_NAME: &[u8] = b"node";

/// The storage configuration iceoryx2's `GlobalManagementSegment::dynamic_storage_config`
/// builds for `config`: prefix, suffix `.<major>_<minor>_<patch><global_mgmt_suffix>`, path
/// hint the root path, and iceoryx2's payload type name.
fn node_counter_config(config: &Config) -> StorageConfiguration<NodeCounter> {
    let mut suffix = config.global.node.global_mgmt_suffix;
    let v = iceoryx2_bb_elementary::package_version::PackageVersion::get();
    let version = format!(".{}_{}_{}", v.major(), v.minor(), v.patch());
    // the suffix is a short constant ("global_mgmt"): a few more bytes always fit a FileName
    let _ = suffix.insert_bytes(0, version.as_bytes());
    let mut cfg = StorageConfiguration::<NodeCounter>::default()
        .prefix(&config.global.prefix)
        .suffix(&suffix)
        .path_hint(config.global.root_path());
    // SAFETY: `NodeCounter` has the layout of the type named (see its docs); the name only
    // enters the file name's hash, so that this is the file iceoryx2 opens.
    unsafe {
        <Storage<NodeCounter> as DynamicStorage<NodeCounter>>::__internal_set_type_name_in_config(
            &mut cfg,
            ICEORYX2_STATE_TYPE,
        )
    };
    cfg
}

fn node_counter_name() -> FileName {
    // a valid constant file name
    FileName::new(NODE_COUNTER_NAME).expect("\"node\" is a file name")
}

/// Path of the domain's node-counter segment in /dev/shm (the name iceoryx2 0.10 uses).
pub fn node_counter_path(config: &Config) -> PathBuf {
    let name = node_counter_config(config)
        .path_for(&node_counter_name())
        .file_name();
    Path::new(&iceoryx2_bb_posix::config::SHARED_MEMORY_DIRECTORY.to_string())
        .join(String::from_utf8_lossy(name.as_bytes()).as_ref())
}

/// Creates `domain`'s node-counter segment owner-only (0600, counter 0) unless it exists; an
/// existing one must be a regular file of this user with no group/other permission bit. Call
/// under the creation lock, before a node is built (see the [module docs](self)).
pub(super) fn ensure_private_node_counter(
    domain: &str,
    config: &Config,
) -> Result<(), TransportError> {
    let path = node_counter_path(config);
    let created = StorageBuilder::<NodeCounter>::new(&node_counter_name())
        .config(&node_counter_config(config))
        .has_ownership(false)
        .enable_global_access(false)
        .initializer(|v, _| {
            v.write(NodeCounter::default());
            true
        })
        .create();
    match created {
        // unmapped at once; without ownership the file stays
        Ok(storage) => {
            drop(storage);
            Ok(())
        }
        Err(DynamicStorageCreateError::AlreadyExists) => check_owner_only(domain, &path),
        Err(e) => Err(TransportError::NodeCounter {
            domain: domain.to_string(),
            path,
            detail: format!("{e:?}"),
        }),
    }
}

/// Refuses `path` unless it is a regular file owned by this user with no group or other
/// permission bit (`open(O_PATH | O_NOFOLLOW)` + `fstat`: a symbolic link is refused, not
/// followed).
fn check_owner_only(domain: &str, path: &Path) -> Result<(), TransportError> {
    use std::os::unix::fs::OpenOptionsExt;
    let failed = |detail: String| TransportError::NodeCounter {
        domain: domain.to_string(),
        path: path.to_path_buf(),
        detail,
    };
    let file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_PATH | libc::O_NOFOLLOW)
        .open(path)
        .map_err(|e| failed(format!("opening it to check its owner: {e}")))?;
    let m = file.metadata().map_err(|e| failed(format!("fstat: {e}")))?;
    let mode = m.mode() & 0o7777;
    if !m.file_type().is_file() || m.uid() != crate::files::euid() || mode & 0o077 != 0 {
        return Err(TransportError::OpenNodeCounter {
            domain: domain.to_string(),
            path: path.to_path_buf(),
            owner: m.uid(),
            mode: if m.file_type().is_file() {
                mode
            } else {
                m.mode()
            },
        });
    }
    Ok(())
}

/// Refuses any file of this user in /dev/shm with `domain`'s prefix that group or others may
/// access (see the [module docs](self)).
pub(super) fn check_no_open_file(domain: &str) -> Result<(), TransportError> {
    let shm = iceoryx2_bb_posix::config::SHARED_MEMORY_DIRECTORY.to_string();
    let prefix = super::domain_prefix(domain);
    let me = crate::files::euid();
    let Ok(entries) = std::fs::read_dir(&shm) else {
        return Ok(());
    };
    for e in entries.flatten() {
        if !e.file_name().to_string_lossy().starts_with(&prefix) {
            continue;
        }
        let Ok(m) = e.metadata() else { continue };
        if m.uid() == me && m.mode() & 0o077 != 0 {
            return Err(TransportError::OpenToOthers {
                domain: domain.to_string(),
                path: e.path(),
                mode: m.mode() & 0o7777,
            });
        }
    }
    Ok(())
}

/// Removes this user's node-counter segment of `domain` if it is open to group or others and
/// no node of the domain is alive, under the exclusive creation lock (for `clean`: a segment
/// left by a build before the owner-only creation, which `create_node_with` refuses).
/// Returns whether it was removed.
pub(super) fn remove_open_node_counter(domain: &str, config: &Config) -> bool {
    let path = node_counter_path(config);
    let open = std::fs::symlink_metadata(&path)
        .is_ok_and(|m| m.uid() == crate::files::euid() && m.mode() & 0o077 != 0);
    if !open {
        return false;
    }
    let Ok(_lock) = CreationLock::exclusive(domain) else {
        return false;
    };
    if !super::live_nodes(domain).is_ok_and(|l| l.is_empty()) {
        return false;
    }
    std::fs::remove_file(&path).is_ok()
}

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
/// [module docs](self)), after the domain's node-counter segment exists owner-only
/// (`ensure_private_node_counter`; refused if it exists open to others or another user's),
/// and refuses it if afterwards a file of this user with the domain's prefix is open to others
/// ([`check_no_open_file`]). The node is built with `SignalHandlingMode::Disabled`: signal-hook owns SIGINT and
/// SIGTERM ([`super::install_termination_handler`]), and iceoryx2's own handler
/// (`HandleTerminationRequests`) would replace it. iceoryx2's failure goes through `failed`.
pub(super) fn create_node_with<S: iceoryx2::service::Service>(
    domain: &str,
    config: &Config,
    name: Option<&NodeName>,
    failed: impl FnOnce(NodeCreationFailure) -> TransportError,
) -> Result<Node<S>, TransportError> {
    let _lock = CreationLock::shared(domain)?;
    ensure_private_node_counter(domain, config)?;
    let mut builder = NodeBuilder::new().config(config);
    if let Some(name) = name {
        builder = builder.name(name);
    }
    let node = builder
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<S>()
        .map_err(failed)?;
    check_no_open_file(domain)?;
    Ok(node)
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Fails if the pre-creation is removed: iceoryx2 alone makes the segment 0666.
    #[test]
    fn the_node_counter_segment_is_owner_only() {
        let domain = format!("u{}-mgmt", std::process::id());
        let config = super::super::domain_config(&domain).unwrap();
        let path = node_counter_path(&config);
        assert!(
            path.to_string_lossy().ends_with("_node.0_10_0.global_mgmt"),
            "{}",
            path.display()
        );
        let _ = std::fs::remove_file(&path);
        let node = create_node(&domain, &config, "test").unwrap();
        let m = std::fs::metadata(&path).expect("iceoryx2's node-counter segment is ours");
        assert_eq!(m.mode() & 0o7777, 0o600, "{}", path.display());
        assert_eq!(m.uid(), crate::files::euid());
        // a second node of the domain opens the same file and gets a distinct id
        let second = create_node(&domain, &config, "test").unwrap();
        assert_ne!(node.id(), second.id());
        assert_eq!(std::fs::metadata(&path).unwrap().mode() & 0o7777, 0o600);
        drop((node, second));
        assert!(remove_domain_segment_if_unused(&domain, &config));
        assert!(!path.exists());
    }

    #[test]
    fn an_existing_segment_open_to_others_is_refused_with_path_owner_and_mode() {
        let domain = format!("u{}-open", std::process::id());
        let config = super::super::domain_config(&domain).unwrap();
        let path = node_counter_path(&config);
        std::fs::write(&path, [0u8; 16]).unwrap();
        std::fs::set_permissions(&path, std::os::unix::fs::PermissionsExt::from_mode(0o666))
            .unwrap();
        let e = create_node(&domain, &config, "test")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(&path.display().to_string())
                && e.contains("mode 0666")
                && e.contains("owned by"),
            "{e}"
        );
        assert!(remove_open_node_counter(&domain, &config));
        let node = create_node(&domain, &config, "test").unwrap();
        drop(node);
        assert!(remove_domain_segment_if_unused(&domain, &config));
    }
}
