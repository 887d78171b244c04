//! `trace.csv`, the plant's per-cycle trace (its columns and units: [`TRACE_HEADER`], and
//! docs/METRICS.md): one header line, then one row of numbers per cycle. The plant writes it
//! with [`trace_csv`]; every reader (the analysis, the launcher's tools, the tests) goes
//! through [`Table`], so that a short or malformed row is the same error everywhere, naming the
//! file and the line.

use std::path::Path;

use anyhow::{Context, Result, anyhow, bail};

/// One row of `trace.csv`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TraceRow {
    /// The values at time k (r, u, Δu and the QP figures from the controller's answer).
    pub rec: common::sim::Record,
    /// The torque missed its deadline and the safe torque was applied.
    pub miss: bool,
    /// The controller was lost: the safe state was applied.
    pub lost: bool,
    /// The torque was clamped to the actuator limit.
    pub saturated: bool,
    /// A period skipped after a stall (module docs): simulated with the torque held, its
    /// state never published.
    pub skipped: bool,
}

/// Header of `trace.csv`: one row per cycle k of the plant's loop. `k` the cycle; `t` = k·Ts
/// (s); `r` the reference and `y` the measured output (rad); `u` the torque applied over the
/// cycle (N·m, after the actuator clamp or the safe torque/state); `du` = u(k) − u(k−1) (N·m);
/// `theta` (rad) and `theta_dot` (rad/s) the plant's state published at k; `qp_sweeps` the
/// controller's Hildreth sweeps for this sample (a count; 0 for laws without a QP);
/// `qp_limit_hit`, `miss` (the torque missed its deadline: one row per `deadline_misses`, never
/// a row of the safe state), `lost` (the controller was lost),
/// `saturated` (the torque was clamped) and `skipped` (a period skipped after a stall, its
/// state never published: the torque held) are 0 or 1. docs/METRICS.md lists them too.
pub const TRACE_HEADER: &str =
    "k,t,r,y,u,du,theta,theta_dot,qp_sweeps,qp_limit_hit,miss,lost,saturated,skipped";

/// Formats the trace as CSV ([`TRACE_HEADER`]); floats round-trip exactly.
pub fn trace_csv(rows: &[TraceRow]) -> String {
    let mut s = String::with_capacity(rows.len() * 170 + 100);
    s.push_str(TRACE_HEADER);
    s.push('\n');
    for r in rows {
        common::sim::csv_row(&r.rec, &mut s);
        for b in [r.miss, r.lost, r.saturated, r.skipped] {
            s.push(',');
            s.push(if b { '1' } else { '0' });
        }
        s.push('\n');
    }
    s
}

/// A CSV table of numbers with a header (lines starting with `#` and empty lines skipped).
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// The column names.
    pub header: Vec<String>,
    /// The rows, each as long as the header.
    pub rows: Vec<Vec<f64>>,
}

impl Table {
    /// Parses `text`; `what` (the file's path) names it in errors, with the line number.
    pub fn parse(text: &str, what: &str) -> Result<Self> {
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.starts_with('#') && !l.is_empty());
        let header: Vec<String> = lines
            .next()
            .ok_or_else(|| anyhow!("{what}: empty (no header)"))?
            .1
            .split(',')
            .map(str::to_string)
            .collect();
        let mut rows = Vec::new();
        for (n, l) in lines {
            let v: Vec<f64> = l
                .split(',')
                .map(|x| {
                    x.parse::<f64>()
                        .map_err(|_| anyhow!("{x:?} is not a number"))
                })
                .collect::<Result<_>>()
                .with_context(|| format!("{what}:{}", n + 1))?;
            if v.len() != header.len() {
                bail!(
                    "{what}:{}: {} values, the header has {} columns",
                    n + 1,
                    v.len(),
                    header.len()
                );
            }
            rows.push(v);
        }
        Ok(Self { header, rows })
    }

    /// Reads and parses the file at `path`.
    pub fn read(path: &Path) -> Result<Self> {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        Self::parse(&text, &path.display().to_string())
    }

    /// The index of column `name`, or an error naming the columns there are.
    pub fn col(&self, name: &str) -> Result<usize> {
        self.header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| anyhow!("no column {name} (columns: {})", self.header.join(",")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_short_or_malformed_row_is_an_error_naming_the_line() {
        let t = Table::parse("# c\nk,u\n0,1.5\n\n1,2\n", "f").unwrap();
        assert_eq!(t.rows, vec![vec![0.0, 1.5], vec![1.0, 2.0]]);
        assert_eq!(t.col("u").unwrap(), 1);
        assert!(t.col("x").unwrap_err().to_string().contains("k,u"));
        let e = format!("{:#}", Table::parse("k,u\n0,1\n1\n", "f").unwrap_err());
        assert!(e.contains("f:3") && e.contains("1 values"), "{e}");
        let e = format!("{:#}", Table::parse("k,u\n0,x\n", "f").unwrap_err());
        assert!(e.contains("f:2") && e.contains("\"x\""), "{e}");
        assert!(Table::parse("", "f").is_err());
    }
}
