//! `controller-proc run`: the controller process against a running `plant-proc`.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::Args;
use common::laws;
use controller_proc::{ControllerConfig, ControllerLoop, WakeMode};
use runtime::cli::{DesignFlags, LawFlags, RtFlags, ScenarioFlags, UsageError};
use runtime::report::{LoopTime, ProcessReport, prepare_out_dir, write_histograms, write_json};

/// Flags of `run`.
#[derive(Debug, Args)]
pub struct RunCmd {
    #[command(flatten)]
    law: LawFlags,
    #[command(flatten)]
    design: DesignFlags,
    #[command(flatten)]
    scenario: ScenarioFlags,
    #[command(flatten)]
    rt: RtFlags,
    /// Samples to answer (0: until the plant stops or SIGINT/SIGTERM).
    #[arg(long, default_value_t = 100)]
    cycles: u64,
    /// How to wait for state samples: event (block), spin (busy-poll), hybrid (sleep until
    /// just before the sample is due, then poll; fall back to blocking).
    #[arg(long, value_enum, default_value = "hybrid")]
    wake: WakeMode,
    /// hybrid: wake this many µs before the next sample is due. It must cover the plant's
    /// rehearsal lead plus its wake-up lateness. Default: 800 µs, or a fifth of the period if
    /// that is shorter.
    #[arg(long)]
    hybrid_margin_us: Option<f64>,
    /// hybrid: poll at most this many µs past the due time before blocking.
    #[arg(long, default_value_t = 2000.0)]
    spin_limit_us: f64,
    /// Do not rehearse the law on the plant's rehearsal samples. By default the controller
    /// runs the coming step's computation once on the rehearsal (about --rehearsal-us before
    /// the sample; the law's state is left untouched), so the real step finds its code and
    /// data in the caches; it skips that when the previous step took more than a quarter of
    /// the time left until the next sample. With this flag, compute_ns is the cold cost.
    #[arg(long)]
    no_law_rehearsal: bool,
    /// Only check the command line (every flag and value, the design, and that --out is
    /// writable), then exit: 0 if it is valid, 2 with a one-line error if not. Touches no
    /// shared memory.
    #[arg(long)]
    check: bool,
    /// Directory for the results (created if needed); give the plant the same one.
    #[arg(long, default_value = "runs/last")]
    out: PathBuf,
    /// Seconds to wait for the plant to connect.
    #[arg(long, default_value_t = 30.0)]
    peer_timeout_s: f64,
    /// With --cycles 0: values kept for the interval logs.
    #[arg(long, default_value_t = 1_000_000)]
    capacity: usize,
}

fn us(flag: &str, v: f64) -> Result<u64, UsageError> {
    if !(v.is_finite() && v >= 0.0) {
        return Err(UsageError(format!(
            "--{flag} {v}: must be a number of µs >= 0"
        )));
    }
    Ok((v * 1e3) as u64)
}

impl RunCmd {
    /// Runs the controller.
    pub fn run(self) -> Result<()> {
        // from here on SIGINT/SIGTERM only set a flag: the run stops cleanly at any moment
        runtime::transport::install_termination_handler()?;
        // all user input is checked before shared memory is touched
        let d = self.design.design()?;
        let (kind, cfg) = self.law.config()?;
        let scenario = self.scenario.scenario().map_err(UsageError::from)?;
        self.rt.validate()?;
        let period_ms = self.design.model.period_ms;
        let period_ns = (period_ms * 1e6).round() as u64;
        let margin = match self.hybrid_margin_us {
            Some(v) => us("hybrid-margin-us", v)?,
            None => (period_ns / 5).min(800_000),
        };
        let spin = us("spin-limit-us", self.spin_limit_us)?;
        if !(self.peer_timeout_s.is_finite() && self.peer_timeout_s > 0.0) {
            return Err(UsageError(format!(
                "--peer-timeout-s {}: must be > 0",
                self.peer_timeout_s
            ))
            .into());
        }
        let mut law = laws::build(kind, &d, &cfg).map_err(UsageError::from)?;
        prepare_out_dir(&self.out).map_err(|e| UsageError(format!("{e:#}")))?;
        let capacity = if self.cycles > 0 {
            self.cycles as usize
        } else {
            self.capacity.max(1)
        };
        let lc = ControllerConfig {
            model: d.params.plant.model,
            omega0: d.params.plant.omega0,
            period_ns,
            scenario,
            cycles: self.cycles,
            wake: self.wake,
            hybrid_margin_ns: margin,
            spin_limit_ns: spin,
            capacity,
            law_rehearsal: !self.no_law_rehearsal,
        };
        if self.check {
            return Ok(());
        }

        let mut facts = runtime::report::rt_startup("controller", &self.rt.request());
        // warm the law's code and data once, then start from a clean state
        let _ = law.step(&common::Measurement {
            r: 0.0,
            y: 0.0,
            x: [0.0, 0.0],
        });
        law.reset();

        let ports =
            runtime::transport::ControllerPorts::new(&self.rt.domain).with_context(|| {
                format!(
                    "opening the controller's ports in domain {:?}",
                    self.rt.domain
                )
            })?;
        let cleaned = ports.startup_cleanup();
        let mut lp = ControllerLoop::new(lc, ports, law)?;
        let mut interrupted = runtime::report::await_peer(
            &mut facts,
            cleaned,
            "plant",
            &self.rt.domain,
            self.peer_timeout_s,
            |t, stop| lp.ports().wait_for_peer(t, stop),
        )?;
        let mut time = LoopTime::default();
        let mut loop_error = None;
        let mut watch = None;
        if !interrupted {
            lp.peer_seen();
            lp.ports().warm_up()?;
            let w = runtime::transport::PeerWatch::start(
                &self.rt.domain,
                "plant",
                Duration::from_millis(500),
            )?;
            lp.watch_plant(w.flag());
            watch = Some(w);
            runtime::rtalloc::enable_pool_for_this_thread();
            time = LoopTime::start("controller");
            match lp.run() {
                Ok(i) => interrupted = i,
                Err(e) => loop_error = Some(e),
            }
            time.stop();
            runtime::rtalloc::disable_pool_for_this_thread();
            lp.close();
        }

        let plant_died = watch.take().is_some_and(|w| w.peer_died());
        if plant_died {
            // what the dead plant left in the domain
            let _ = lp.ports().cleanup_dead_nodes();
        }

        // results, off the real-time path (also after a fatal loop error: nothing is lost)
        let out = &self.out;
        let hists = [
            &lp.hists.state_latency,
            &lp.hists.compute,
            &lp.hists.qp_sweeps,
        ];
        write_histograms(out, &hists)?;
        let c = lp.counters;
        let qp_sweeps = lp.hists.qp_sweeps.summary();
        let report = ProcessReport::new(
            facts,
            &[
                ("cycles", c.cycles),
                ("lost_samples", c.lost_samples),
                ("rejected_samples", c.rejected_samples),
                ("hybrid_fallbacks", c.hybrid_fallbacks),
                ("qp_limit_hits", c.qp_limit_hits),
                ("rehearsals", c.rehearsals),
                ("law_rehearsals", c.law_rehearsals),
                ("law_rehearsals_skipped", c.law_rehearsals_skipped),
            ],
            &[&lp.hists.state_latency, &lp.hists.compute],
            time,
            interrupted,
            serde_json::json!({
                "law": lp.law_name(),
                "model": d.params.plant.model.name(),
                "scenario": scenario.name(),
                "scenario_params": scenario,
                "period_ns": period_ns,
                "wake_mode": self.wake.name(),
                "hybrid_margin_ns": margin,
                "spin_limit_ns": spin,
                "law_rehearsal": !self.no_law_rehearsal,
                "design": d.report(),
                "limits": cfg.limits,
                "qp": { "sweeps": qp_sweeps, "limit_hits": c.qp_limit_hits, "max_iter": cfg.qp.max_iter, "tol": cfg.qp.tol },
                "error": loop_error.as_ref().map(|e| format!("{e:#}")),
                "plant_died": plant_died,
            }),
        );
        write_json(&out.join("controller.json"), &report)?;
        eprintln!(
            "controller-proc: {} samples answered, {} lost, {} rejected{}; results in {}",
            c.cycles,
            c.lost_samples,
            c.rejected_samples,
            if interrupted { " (interrupted)" } else { "" },
            out.display()
        );
        if let Some(e) = loop_error {
            return Err(e);
        }
        if plant_died {
            anyhow::bail!(
                "the plant process died after {} samples (its iceoryx2 node is dead: killed or crashed); its resources were cleaned up and the results are in {}",
                c.cycles,
                out.display()
            );
        }
        Ok(())
    }
}
