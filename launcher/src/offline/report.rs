//! `pendulum report` (and `controller-proc report`, which runs it): merges the two processes' results into report.json/report.txt.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

/// Flags of `report`.
#[derive(Debug, Args)]
pub struct ReportCmd {
    /// The run directory both processes wrote to (plant.json, controller.json).
    #[arg(long, default_value = "runs/last")]
    pub out: PathBuf,
}

impl ReportCmd {
    /// Writes DIR/report.json and DIR/report.txt and prints the text.
    pub fn run(self) -> Result<()> {
        let text = runtime::report::merge(&self.out, &runtime::rt::machine_info())?;
        print!("{text}");
        Ok(())
    }
}
