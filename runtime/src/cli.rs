//! Command-line flags of the processes: the generic layer (usage errors, `--config`, the
//! process flags of the design and the law) is crate `flags`, re-exported here under the paths
//! the processes use; this module adds what needs the real-time layer: [`RtFlags`] (CPU,
//! priority, memory lock, domain) and [`exit_status`], which names an iceoryx2 failure.

use clap::Args;

pub use flags::cli::*;

/// As [`flags::cli::exit_status`] (0; 2 for a [`UsageError`]; 1 otherwise, the error on one
/// line prefixed by `name`), and an iceoryx2 failure names iceoryx2's own error on a second,
/// indented line, for bug reports.
pub fn exit_status(name: &str, result: anyhow::Result<()>) -> std::process::ExitCode {
    flags::cli::exit_status_with(name, result, |e| {
        e.chain()
            .find_map(|c| {
                c.downcast_ref::<crate::transport::PortError>().or_else(|| {
                    c.downcast_ref::<crate::transport::TransportError>()
                        .and_then(crate::transport::TransportError::port_error)
                })
            })
            .map(|p| format!("iceoryx2: {}", p.iceoryx2))
    })
}

/// Real-time set-up and the shared-memory domain, common to both processes.
#[derive(Debug, Clone, Args)]
pub struct RtFlags {
    /// Pin the process to this CPU (affinity). Default: not pinned.
    #[arg(long)]
    pub cpu: Option<usize>,
    /// Run the real-time loop under SCHED_FIFO at this priority (1–99). Needs root or
    /// CAP_SYS_NICE; without it the process warns and continues under SCHED_OTHER. 0: do not
    /// ask for SCHED_FIFO at all (SCHED_OTHER, no warning), as `scripts/run.sh --priority 0`.
    #[arg(long, value_parser = clap::value_parser!(u8).range(0..=99))]
    pub priority: Option<u8>,
    /// Do not lock memory (mlockall is attempted by default).
    #[arg(long)]
    pub no_mlock: bool,
    /// Run the loop thread without its seccomp system-call allow-list (installed by default
    /// just before the first cycle; a call outside it ends the process by SIGSYS with one
    /// line naming the call). The report says which (`seccomp on|off`).
    #[arg(long)]
    pub no_seccomp: bool,
    /// iceoryx2 domain: processes meet only within the same domain (1–32 of A–Z a–z 0–9 _ -).
    #[arg(long, default_value = "pendulum")]
    pub domain: String,
    /// Read flags from this TOML file first (keys = the long flags without --; top-level keys
    /// for both processes, `[plant]` and `[controller]` tables for one; the command line
    /// overrides it). Every run directory gets config.toml, which reruns the run exactly.
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<std::path::PathBuf>,
    /// Hold the CPU wake-up latency target (/dev/cpu_dma_latency, PM QoS) at this many µs
    /// for the whole run, as cyclictest does: 0 keeps the CPUs out of deep idle, so a wake-up
    /// does not pay for leaving it and the caches stay warm. `off`: leave it alone. Needs root;
    /// without it one warning, and the run goes on.
    #[arg(long, default_value = "0", value_parser = parse_dma_latency, value_name = "US|off")]
    pub cpu_dma_latency_us: DmaLatency,
}

/// `--cpu-dma-latency-us`: a target in µs, or off.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DmaLatency(pub Option<u32>);

fn parse_dma_latency(s: &str) -> Result<DmaLatency, String> {
    if s == "off" {
        return Ok(DmaLatency(None));
    }
    match s.parse::<u32>() {
        Ok(us) if us <= 2_000_000_000 => Ok(DmaLatency(Some(us))),
        _ => Err(format!(
            "{s:?}: a whole number of µs from 0 to 2000000000, or off"
        )),
    }
}

impl RtFlags {
    /// The request for [`crate::rt::apply`].
    pub fn request(&self) -> crate::rt::RtRequest {
        crate::rt::RtRequest {
            cpu: self.cpu,
            // 0 means "no SCHED_FIFO", the same as not giving the flag
            priority: self.priority.filter(|p| *p > 0),
            mlock: !self.no_mlock,
            cpu_dma_latency_us: self.cpu_dma_latency_us.0,
        }
    }

    /// Checks the values before any shared memory is touched.
    pub fn validate(&self) -> Result<(), UsageError> {
        crate::transport::validate_domain(&self.domain)
            .map_err(|e| UsageError(format!("{e:#}")))?;
        if let Some(cpu) = self.cpu {
            let n = std::thread::available_parallelism().map_or(1, usize::from);
            // SAFETY: sysconf has no preconditions.
            let online = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_CONF) };
            let max = if online > 0 { online as usize } else { n };
            if cpu >= max {
                return Err(UsageError(format!(
                    "--cpu {cpu}: this machine has CPUs 0..{}",
                    max - 1
                )));
            }
        }
        Ok(())
    }
}
