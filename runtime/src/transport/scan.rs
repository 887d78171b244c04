//! What a domain has on disk and who uses it: the scan of /dev/shm and the private root for
//! the domain's files, the live nodes, and the clean-up of what dead processes left.

use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use serde::{Deserialize, Serialize};

use super::node::{
    CreationLock, create_node_with, remove_domain_segment_if_unused, remove_open_node_counter,
};
use super::{TransportError, domain_config, domain_prefix, validate_domain};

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

/// Live nodes of `domain`: (node name, process id) of every node whose process is alive.
/// Reads the domain's node registry (file I/O): not for the real-time path.
pub fn live_nodes(domain: &str) -> Result<Vec<(String, i32)>, TransportError> {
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
    .map_err(|source| TransportError::ListNodes {
        domain: domain.to_string(),
        source,
    })?;
    Ok(out)
}

/// Result of a dead-node clean-up in the domain.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CleanupReport {
    /// Dead nodes whose stale resources were removed.
    pub cleaned: u64,
    /// Dead nodes that could not be removed (permissions, or another process is cleaning).
    pub failed: u64,
}

impl CleanupReport {
    pub(super) fn of<S: iceoryx2::service::Service>(node: &Node<S>) -> Self {
        let s = node.try_cleanup_dead_nodes();
        Self {
            cleaned: s.cleanups,
            failed: s.failed_cleanups,
        }
    }
}

/// Removes what dead processes of `domain` left behind (e.g. after a SIGKILL) without opening
/// any service: creates a temporary node, cleans up dead nodes, drops the node, and removes
/// the domain's node-counter segment if no node is left. Afterwards [`leftover_files`] is
/// empty unless a live process still uses the domain.
pub fn cleanup_domain(domain: &str) -> Result<CleanupReport, TransportError> {
    let config = domain_config(domain)?;
    let node =
        create_node_with::<ipc::Service>(domain, &config, None, |source| TransportError::Node {
            domain: domain.to_string(),
            purpose: "clean-up",
            source,
        })?;
    let report = CleanupReport::of(&node);
    drop(node);
    remove_domain_segment_if_unused(domain, &config);
    Ok(report)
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
pub fn clean_domain(domain: &str) -> Result<Cleaned, TransportError> {
    let live = live_nodes(domain)?;
    if !live.is_empty() {
        return Err(TransportError::InUse {
            domain: domain.to_string(),
            users: live.iter().map(|(n, p)| format!("{n} (pid {p})")).collect(),
        });
    }
    let before = leftover_files(domain);
    // a node-counter segment of ours open to others (left by an older build) is refused by
    // the node creation below: removed first, as nobody uses the domain
    remove_open_node_counter(domain, &domain_config(domain)?);
    cleanup_domain(domain)?;
    let me = crate::files::euid();
    let mut rest = leftover_files(domain);
    // deepest first, so that a directory is empty when its turn comes
    rest.sort_by_key(|p| std::cmp::Reverse(p.components().count()));
    for p in &rest {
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
///
/// An empty node-counter segment of this user, left by a process killed while it created it,
/// would make iceoryx2 wait for its initialisation: it is removed if no node of the domain is
/// alive, under the exclusive node-creation lock ([`super::node`]), so that it is never the
/// segment of a node creation still in progress.
pub fn check_not_squatted(domain: &str) -> Result<(), TransportError> {
    let me = crate::files::euid();
    let files = leftover_files(domain);
    let mut idle = None;
    for p in files {
        let Ok(m) = std::fs::symlink_metadata(&p) else {
            continue;
        };
        if m.uid() == me && m.len() == 0 && p.to_string_lossy().ends_with("global_mgmt") {
            let lock = idle.get_or_insert_with(|| {
                CreationLock::exclusive(domain)
                    .ok()
                    .filter(|_| live_nodes(domain).is_ok_and(|l| l.is_empty()))
            });
            // re-checked under the lock: a creation that finished since the scan filled it
            if lock.is_some() && std::fs::metadata(&p).is_ok_and(|m| m.len() == 0) {
                let _ = std::fs::remove_file(&p);
                continue;
            }
        }
        if m.uid() != me {
            return Err(TransportError::Squatted {
                domain: domain.to_string(),
                path: p,
                owner: m.uid(),
            });
        }
    }
    Ok(())
}
