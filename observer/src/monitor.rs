//! `pendulum-observe monitor` (placeholder until the next commit).
use clap::Args;

/// Flags of `monitor`.
#[derive(Debug, Args)]
pub struct MonitorCmd {
    /// The domain to watch.
    #[arg(long)]
    pub domain: String,
}

impl MonitorCmd {
    /// Runs the monitor.
    pub fn run(self) -> anyhow::Result<()> {
        crate::check_domain(&self.domain)?;
        anyhow::bail!("not built yet")
    }
}
