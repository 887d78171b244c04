//! The command-line layer of pendulum-rt's programs, below the real-time layer: the usage
//! error and exit-status policy, clap's hardening of float and boolean flags, `--config
//! FILE.toml` and the resolved settings ([`config`]), and the flags of the design, the law, the
//! scenario and the initial state ([`process`], re-exported by [`cli`]). The real-time binaries read it through
//! `runtime::cli` (which adds the real-time flags); the offline tools (`pendulum-analyze`)
//! depend on it without the real-time layer.

#![warn(missing_docs)]

pub mod cli;
pub mod config;
pub mod process;
