//! `--config FILE.toml` and the resolved settings of a run: crate `flags` (`flags::config`),
//! re-exported here, and the one step that needs the results files of the real-time layer.

pub use flags::config::*;

/// Writes `config.<section>.toml` into `results` from the recorded settings (nothing if none).
pub fn write_resolved_into(results: &mut crate::results::Results, section: &str) {
    if let Some(text) = resolved_text() {
        results.write(&format!("config.{section}.toml"), text.as_bytes());
    }
}
