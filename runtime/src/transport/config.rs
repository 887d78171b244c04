//! The domain: its name, its file prefix and the iceoryx2 configuration built from them.

use iceoryx2::config::Config;
use iceoryx2::prelude::{FileName, SemanticString};

use super::TransportError;

/// Longest domain name accepted by [`validate_domain`].
pub const MAX_DOMAIN_LEN: usize = 32;

/// Checks that `name` is 1–32 characters of `[A-Za-z0-9_-]`; the error names the bad value.
pub fn validate_domain(name: &str) -> Result<(), TransportError> {
    if name.is_empty() || name.len() > MAX_DOMAIN_LEN {
        return Err(TransportError::DomainLength {
            domain: name.to_string(),
        });
    }
    if let Some(c) = name
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || *c == '_' || *c == '-'))
    {
        return Err(TransportError::DomainCharacter {
            domain: name.to_string(),
            character: c,
        });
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
pub fn domain_config(domain: &str) -> Result<Config, TransportError> {
    validate_domain(domain)?;
    let mut cfg = Config::default();
    // registries and sockets in a directory only this user can write (crate::files)
    let root = crate::files::private_root()?;
    let root_s = root.to_string_lossy();
    cfg.global
        .set_root_path(
            &iceoryx2::prelude::Path::new(root_s.as_bytes()).map_err(|source| {
                TransportError::RootPath {
                    root: root_s.to_string(),
                    source,
                }
            })?,
        );
    let prefix = domain_prefix(domain);
    cfg.global.prefix =
        FileName::new(prefix.as_bytes()).map_err(|source| TransportError::Prefix {
            domain: domain.to_string(),
            prefix: prefix.clone(),
            source,
        })?;
    cfg.global.node.cleanup_dead_nodes_on_creation = false;
    Ok(cfg)
}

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
        assert!(e.ends_with("must be 1-32 characters, has 33"), "{e}");
        let e = validate_domain("a.b").unwrap_err().to_string();
        assert_eq!(
            e,
            "invalid domain \"a.b\": character '.' is not in [A-Za-z0-9_-]"
        );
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
