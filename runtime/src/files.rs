//! Where a domain's files live, and the checks that keep other local users from blocking or
//! reading a run.
//!
//! # The private root
//! iceoryx2 keeps its node and service registries and its event sockets under a *root path*
//! (`/tmp/iceoryx2/` by default: a directory any local user can create first, with their own
//! owner and mode). The processes point it, through their own iceoryx2 configuration, at a
//! directory only the running user can write ([`private_root`]):
//! `$XDG_RUNTIME_DIR/pendulum-rt/` when `XDG_RUNTIME_DIR` is set (a per-user 0700 directory
//! on systemd machines), else `/tmp/pendulum-rt-<uid>/`. It is created 0700 if missing, and
//! used only if it is a real directory (not a symlink) owned by this user with no access for
//! group or others; anything else is refused with one line naming the path and why. A root
//! run and a non-root run therefore never share (or break) each other's directory.
//!
//! # What stays in /dev/shm
//! The shared-memory segments must live in `/dev/shm`, which every user can write. Their names
//! start with the domain's prefix `iox2.<domain>.`; `scripts/run.sh` makes each run's domain
//! unpredictable (a random suffix). For a predictable domain (the default `pendulum`),
//! [`crate::transport::check_not_squatted`] refuses, before any node is created, a file of the domain that
//! another user owns, naming the path and the owner: such a file (e.g. an empty or 16-byte
//! node-counter segment created in advance) would otherwise make iceoryx2 fail or wait.

use std::os::unix::fs::{DirBuilderExt, MetadataExt};
use std::path::{Path, PathBuf};

/// Why the private root (or the `XDG_RUNTIME_DIR` it would live in) is not used; each message
/// names the path and what to do.
#[derive(Debug, thiserror::Error)]
pub enum PrivateDirError {
    /// The directory could not be inspected (`lstat` failed).
    #[error("{}", path.display())]
    Stat {
        /// The directory.
        path: PathBuf,
        /// `lstat`'s error.
        #[source]
        source: std::io::Error,
    },
    /// The directory could not be created.
    #[error("creating {}", path.display())]
    Create {
        /// The directory.
        path: PathBuf,
        /// `mkdir`'s error.
        #[source]
        source: std::io::Error,
    },
    /// The path is a symbolic link.
    #[error(
        "refusing {}: it is a symbolic link (another user may have planted it); remove it",
        path.display()
    )]
    Symlink {
        /// The path.
        path: PathBuf,
    },
    /// The path is not a directory.
    #[error("refusing {}: it is not a directory; remove it", path.display())]
    NotADirectory {
        /// The path.
        path: PathBuf,
    },
    /// The directory belongs to another user.
    #[error(
        "refusing {}: it is owned by {}, not by this user ({}); remove it or set XDG_RUNTIME_DIR to a directory of yours",
        path.display(),
        user_name(*owner),
        user_name(euid())
    )]
    Owner {
        /// The directory.
        path: PathBuf,
        /// Its owner's uid.
        owner: u32,
    },
    /// The directory is open to group or others.
    #[error(
        "refusing {}: its mode is {mode:04o}, open to other users; `chmod 700` it or remove it",
        path.display()
    )]
    Mode {
        /// The directory.
        path: PathBuf,
        /// Its permission bits (`mode & 0o7777`).
        mode: u32,
    },
}

/// This process's effective user id.
pub fn euid() -> u32 {
    // SAFETY: geteuid has no preconditions.
    unsafe { libc::geteuid() }
}

/// A user's name for messages: from `/etc/passwd`, else `uid N`.
pub fn user_name(uid: u32) -> String {
    std::fs::read_to_string("/etc/passwd")
        .ok()
        .and_then(|t| {
            t.lines().find_map(|l| {
                let f: Vec<&str> = l.split(':').collect();
                (f.len() > 2 && f[2].parse::<u32>().ok() == Some(uid))
                    .then(|| format!("{} (uid {uid})", f[0]))
            })
        })
        .unwrap_or_else(|| format!("uid {uid}"))
}

/// Checks that `dir` is a real directory owned by this user, closed to group and others.
fn check_private(dir: &Path) -> Result<(), PrivateDirError> {
    let path = || dir.to_path_buf();
    let m = std::fs::symlink_metadata(dir).map_err(|source| PrivateDirError::Stat {
        path: path(),
        source,
    })?;
    if m.file_type().is_symlink() {
        return Err(PrivateDirError::Symlink { path: path() });
    }
    if !m.is_dir() {
        return Err(PrivateDirError::NotADirectory { path: path() });
    }
    if m.uid() != euid() {
        return Err(PrivateDirError::Owner {
            path: path(),
            owner: m.uid(),
        });
    }
    if m.mode() & 0o077 != 0 {
        return Err(PrivateDirError::Mode {
            path: path(),
            mode: m.mode() & 0o7777,
        });
    }
    Ok(())
}

/// The directory for iceoryx2's registries and sockets (see the module docs), created 0700
/// if missing and checked; ends with `/` as iceoryx2 expects.
pub fn private_root() -> Result<PathBuf, PrivateDirError> {
    let base = match std::env::var_os("XDG_RUNTIME_DIR").map(PathBuf::from) {
        Some(x) if x.is_absolute() && check_private(&x).is_ok() => x.join("pendulum-rt"),
        _ => PathBuf::from(format!("/tmp/pendulum-rt-{}", euid())),
    };
    match std::fs::DirBuilder::new().mode(0o700).create(&base) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(source) => return Err(PrivateDirError::Create { path: base, source }),
    }
    check_private(&base)?;
    let mut s = base.into_os_string();
    s.push("/");
    Ok(PathBuf::from(s))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_private_root_is_ours_and_closed() {
        let r = private_root().unwrap();
        let m = std::fs::metadata(&r).unwrap();
        assert_eq!(m.uid(), euid());
        assert_eq!(m.mode() & 0o077, 0);
        assert!(r.to_string_lossy().ends_with('/'));
    }

    #[test]
    fn an_open_or_linked_directory_is_refused() {
        let base = std::env::temp_dir().join(format!("pendulum-rt-files-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&base);
        std::fs::create_dir_all(&base).unwrap();
        let open = base.join("open");
        std::fs::DirBuilder::new()
            .mode(0o777)
            .create(&open)
            .unwrap();
        std::fs::set_permissions(&open, std::os::unix::fs::PermissionsExt::from_mode(0o777))
            .unwrap();
        let e = check_private(&open).unwrap_err().to_string();
        assert!(e.contains("0777") && e.contains("open"), "{e}");
        let link = base.join("link");
        std::os::unix::fs::symlink(&open, &link).unwrap();
        let e = check_private(&link).unwrap_err().to_string();
        assert!(e.contains("symbolic link"), "{e}");
        let e = check_private(&base.join("missing")).unwrap_err();
        assert!(matches!(e, PrivateDirError::Stat { .. }), "{e:?}");
        let full = format!("{:#}", anyhow::Error::from(e));
        assert!(
            full.contains("missing: ") && full.contains("No such file"),
            "{full}"
        );
        let _ = std::fs::remove_dir_all(&base);
    }
}
