//! `controller-proc compare`: placeholder, being written.

use anyhow::Result;
use clap::Args;

/// Flags of `compare`.
#[derive(Debug, Args)]
pub struct CompareCmd {}

impl CompareCmd {
    /// Runs the command.
    pub fn run(self) -> Result<()> {
        anyhow::bail!("not implemented yet")
    }
}
