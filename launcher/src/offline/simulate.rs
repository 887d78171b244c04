//! `pendulum simulate` (and `controller-proc simulate`, which runs it): the offline closed loop of docs/CONTROL.md S7.

use std::io::Write;

use anyhow::{Context, Result};
use clap::Args;
use common::sim::{CSV_HEADER, csv_row, simulate_limited};
use common::{Metrics, laws};

use runtime::cli::UsageError;
use runtime::cli::{DesignFlags, InitialFlags, LawFlags, ScenarioFlags};

/// Flags of `simulate`.
#[derive(Debug, Args)]
pub struct SimulateCmd {
    #[command(flatten)]
    law: LawFlags,
    #[command(flatten)]
    design: DesignFlags,
    #[command(flatten)]
    scenario: ScenarioFlags,
    #[command(flatten)]
    initial: InitialFlags,
    /// Number of samples to simulate.
    #[arg(long, default_value_t = 100)]
    cycles: u64,
    /// Write the per-step trace as CSV to FILE, or to stdout with "-".
    #[arg(long, value_name = "FILE|-")]
    csv: Option<String>,
    /// Actuator limit of the simulated plant, N·m: every torque is clamped to ±this before it
    /// is applied, as `plant-proc --torque-limit` does (same default), so a loop run equals
    /// this simulation also when the limit is reached.
    #[arg(long, default_value_t = runtime::cli::DEFAULT_TORQUE_LIMIT)]
    torque_limit: f64,
    /// Print the metrics as one JSON object on stdout (after the CSV, if that goes to stdout).
    #[arg(long)]
    json: bool,
}

/// Prints the S7 metrics as `# name value` lines.
pub fn metrics_lines(m: &Metrics) -> String {
    let opt = |v: Option<f64>| v.map_or_else(|| "never".to_string(), |t| format!("{t}"));
    format!(
        "# iae {}\n# max_abs_e {}\n# final_e {}\n# settling_time_2pct_s {}\n# t10_s {}\n# effort {}\n# max_abs_u {}\n# sum_abs_du {}\n",
        m.iae,
        m.max_abs_e,
        m.final_e,
        opt(m.settling_time_2pct),
        opt(m.t10),
        m.effort,
        m.max_abs_u,
        m.sum_abs_du
    )
}

impl SimulateCmd {
    /// Runs the simulation.
    pub fn run(self) -> Result<()> {
        let d = self.design.design()?;
        let (kind, cfg) = self.law.config().map_err(UsageError::from)?;
        let scenario = self.scenario.scenario().map_err(UsageError::from)?;
        let x0 = self.initial.x0().map_err(UsageError::from)?;
        if self.cycles == 0 {
            return Err(UsageError("--cycles 0: simulate needs at least one cycle".into()).into());
        }
        let limit = runtime::cli::torque_limit(self.torque_limit)?;
        let mut law = laws::build(kind, &d, &cfg).map_err(UsageError::from)?;
        let records = simulate_limited(
            d.params.plant,
            self.initial.plant.into(),
            law.as_mut(),
            &scenario,
            self.cycles,
            x0,
            limit,
        );
        let metrics = Metrics::from_records(&records, d.params.plant.ts);
        if let Some(dest) = &self.csv {
            let mut text = String::with_capacity(records.len() * 160);
            text.push_str(CSV_HEADER);
            text.push('\n');
            for r in &records {
                csv_row(r, &mut text);
                text.push('\n');
            }
            if dest == "-" {
                std::io::stdout()
                    .lock()
                    .write_all(text.as_bytes())
                    .context("writing CSV to stdout")?;
            } else {
                std::fs::write(dest, text).with_context(|| format!("writing {dest}"))?;
            }
        }
        eprint!(
            "# simulate: law {kind}, model {}, scenario {}, plant {}, {} cycles\n{}",
            d.params.plant.model,
            scenario.name(),
            self.initial.plant.to_possible_value_name(),
            self.cycles,
            metrics_lines(&metrics)
        );
        if self.json {
            println!("{}", serde_json::to_string(&metrics)?);
        }
        Ok(())
    }
}

trait ValueName {
    fn to_possible_value_name(&self) -> String;
}

impl<T: clap::ValueEnum> ValueName for T {
    fn to_possible_value_name(&self) -> String {
        self.to_possible_value()
            .map(|v| v.get_name().to_string())
            .unwrap_or_default()
    }
}
