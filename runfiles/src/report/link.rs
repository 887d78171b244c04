//! `link-<host>.json`: what one end of the project's network link (`pendulum-link`,
//! docs/TWO_HOSTS.md) measured over its life. Written by the link at its exit, read by the
//! merge into `report.json` (`links`) and `report.txt` (one line per end).

use std::path::Path;

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};

/// The two hosts a link end may serve, in the order the report lists them.
pub const LINK_HOSTS: [&str; 2] = ["plant", "controller"];

/// One end's own time per forwarded sample (CLOCK_MONOTONIC, ns; an HdrHistogram of 3
/// significant digits; all 0 when nothing was forwarded that way).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct LinkHop {
    /// Samples timed.
    pub count: u64,
    /// Median, ns.
    pub p50: u64,
    /// 99th percentile, ns.
    pub p99: u64,
    /// Largest, ns.
    pub max: u64,
}

/// `link-<host>.json` (module docs). Every figure is the link process's own.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct LinkReport {
    /// `plant` or `controller`: the loop process on this end's host.
    pub host: String,
    /// The loop's domain.
    pub domain: String,
    /// This end's zenoh id.
    pub zid: String,
    /// The zenoh key it put the local process's samples on.
    pub out_key: String,
    /// The zenoh key it subscribed to.
    pub in_key: String,
    /// The publisher's congestion control: `block` or `drop`.
    pub congestion: String,
    /// zenoh's low-latency unicast transport was on.
    pub lowlatency: bool,
    /// Samples taken from iceoryx2 and put on zenoh.
    pub to_network: u64,
    /// Samples received from zenoh and published into iceoryx2.
    pub from_network: u64,
    /// Payloads of another length, refused (never forwarded).
    pub rejected_length: u64,
    /// Payloads of another layout version, refused (never forwarded).
    pub rejected_version: u64,
    /// Failures to publish a received sample into iceoryx2.
    pub publish_errors: u64,
    /// Failures to put a local sample on zenoh.
    pub put_errors: u64,
    /// The first failure or refusal, in words (`null`: none).
    pub first_error: Option<String>,
    /// Its life from its zenoh session's opening to its end, s (CLOCK_MONOTONIC).
    pub wall_s: f64,
    /// CPU time of the whole link process over that life (user + system, every thread,
    /// zenoh's included; getrusage RUSAGE_SELF), s.
    pub cpu_s: f64,
    /// `100 · cpu_s / wall_s`: its share of one CPU, %.
    pub cpu_percent: f64,
    /// From a sample taken from iceoryx2 to zenoh's put returned (encode + put).
    pub to_network_ns: LinkHop,
    /// From zenoh's callback entered to iceoryx2's notify returned (decode + loan + send +
    /// notify).
    pub from_network_ns: LinkHop,
}

impl LinkReport {
    /// Payloads refused.
    pub fn refused(&self) -> u64 {
        self.rejected_length + self.rejected_version
    }

    /// Failures to forward.
    pub fn errors(&self) -> u64 {
        self.publish_errors + self.put_errors
    }

    /// One line: counts, refusals, errors, CPU share and the end's own time per sample.
    pub fn summary(&self) -> String {
        format!(
            "link ({} host): {} samples to zenoh, {} from zenoh, {} refused, {} errors | {:.1} % of one CPU ({:.2} s CPU in {:.1} s) | own time per sample p50 {} out, {} in",
            self.host,
            self.to_network,
            self.from_network,
            self.refused(),
            self.errors(),
            self.cpu_percent,
            self.cpu_s,
            self.wall_s,
            super::human_ns(self.to_network_ns.p50 as f64),
            super::human_ns(self.from_network_ns.p50 as f64),
        )
    }

    /// `DIR/link-<host>.json`.
    pub fn path(dir: &Path, host: &str) -> std::path::PathBuf {
        dir.join(format!("link-{host}.json"))
    }

    /// The link reports in `dir` (`link-plant.json`, `link-controller.json`, whichever
    /// exist, in that order); a file that exists but does not parse is an error naming it.
    pub fn load_all(dir: &Path) -> Result<Vec<Self>> {
        let mut all = Vec::new();
        for host in LINK_HOSTS {
            let path = Self::path(dir, host);
            if path.exists() {
                let v = super::read_value(&path)?;
                all.push(
                    super::from_value(v).with_context(|| format!("reading {}", path.display()))?,
                );
            }
        }
        Ok(all)
    }
}
