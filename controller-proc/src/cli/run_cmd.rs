//! `controller-proc run`: the controller process against a running `plant-proc`.

use std::path::PathBuf;
use std::time::Duration;

use crate::{ControllerConfig, ControllerLoop, WakeMode};
use anyhow::{Context, Result};
use clap::Args;
use common::laws;
use runtime::cli::{DesignFlags, LawFlags, RtFlags, ScenarioFlags, UsageError, bounded};
use runtime::report::{
    ControllerHistograms, ControllerInfo, ControllerReport, QpReport, prepare_out_dir,
    write_histograms_into,
};

/// Flags of `run`.
#[derive(Debug, Args)]
pub struct RunCmd {
    #[command(flatten)]
    pub law: LawFlags,
    #[command(flatten)]
    pub design: DesignFlags,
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
    /// hybrid: poll at most this many µs past the due time before blocking (at most the
    /// period). Default: 2000 µs, or the period if that is shorter.
    #[arg(long)]
    spin_limit_us: Option<f64>,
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
    /// Seconds to wait for the plant to connect (0 < s <= 86400).
    #[arg(long, default_value_t = 30.0)]
    peer_timeout_s: f64,
    /// Seconds to wait for a restarted plant after the plant died (killed or crashed); a new
    /// plant incarnation within this time is served as a new session, else the controller
    /// exits with status 1 (0 < s <= 86400). For a plant on another host (behind iceoryx2's
    /// zenoh tunnel: no plant process on this host), the silence after which the controller
    /// takes it as gone and ends (status 0, said on stderr).
    #[arg(long, default_value_t = 5.0)]
    rejoin_timeout_s: f64,
    /// With --cycles 0: values kept for the interval logs.
    #[arg(long, default_value_t = 1_000_000)]
    capacity: usize,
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
        let period_us = period_ns as f64 / 1e3;
        // a µs flag of at most the period, or its default (ns)
        let within_period = |flag: &str, v: Option<f64>, default_ns: u64| match v {
            Some(v) => bounded(flag, v, 0.0, period_us, "µs (at most the period)")
                .map(|v| (v * 1e3) as u64),
            None => Ok(default_ns),
        };
        let margin = within_period(
            "hybrid-margin-us",
            self.hybrid_margin_us,
            (period_ns / 5).min(800_000),
        )?;
        let spin = within_period(
            "spin-limit-us",
            self.spin_limit_us,
            period_ns.min(2_000_000),
        )?;
        bounded("peer-timeout-s", self.peer_timeout_s, 1e-3, 86_400.0, "s")?;
        bounded(
            "rejoin-timeout-s",
            self.rejoin_timeout_s,
            1e-3,
            86_400.0,
            "s",
        )?;
        let radius = self.design.check_stable(kind, &d)?;
        let growth = d.params.plant.omega0 * d.params.plant.ts;
        if d.params.plant.model == common::ModelKind::Inverted && growth > 0.5 {
            // stable on the linear model, but the real pendulum's unstable pole grows e^(w0 Ts)
            // per sample: measured offline, no default design settles within 10 s from here on
            eprintln!(
                "controller-proc: warning: at this period the inverted pendulum's unstable mode grows {:.1}x per sample (w0·Ts = {growth:.2} > 0.5); the loop is stable on the linear model but the nonlinear pendulum is not expected to settle (docs/SUPERVISION.md, section 1)",
                growth.exp()
            );
        }
        let mut law = laws::build(kind, &d, &cfg).map_err(UsageError::from)?;
        prepare_out_dir(&self.out).map_err(|e| UsageError(format!("{e:#}")))?;
        let capacity = if self.cycles > 0 {
            self.cycles
        } else {
            self.capacity.max(1) as u64
        };
        runtime::cli::check_run_memory(
            runtime::cli::run_memory_bytes(capacity, 0, 3, period_ns),
            self.cycles,
        )?;
        let capacity = capacity as usize;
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
            incarnation: runtime::liveness::new_incarnation(),
            rejoin_timeout_ns: (self.rejoin_timeout_s * 1e9) as u64,
            law_rehearsal: !self.no_law_rehearsal,
            fault_nonfinite_at: std::env::var(crate::FAULT_NONFINITE_TORQUE_ENV)
                .ok()
                .and_then(|v| v.parse().ok()),
        };
        let run_s = capacity as f64 * period_ns as f64 / 1e9;
        // controller.json holds the whole design (its matrices grow with the horizon: MBs at
        // a 1 ms period): twice its compact size for the pretty printing's indentation
        let design_bytes = serde_json::to_vec(&d.report()).map_or(0, |v| v.len() as u64);
        let need = runtime::results::Need::new()
            .file(
                "controller.json",
                runtime::results::JSON_BYTES + 4 * design_bytes,
            )
            .file("config.controller.toml", runtime::results::CONFIG_BYTES)
            .histograms(&crate::HIST_NAMES, run_s);
        if self.check {
            // the same refusal as the reservation's, without creating the files
            runtime::results::check_free(&self.out, "controller", &need)?;
            return Ok(());
        }
        // the results' disk space, reserved before shared memory is touched (runtime::results)
        let mut results = runtime::results::Results::reserve(&self.out, "controller", &need)?;
        // /dev/shm must hold every segment this process maps, before one is touched; a SIGBUS
        // that still comes (set-up or loop) is one line
        runtime::shm::check_need(&self.rt.domain, size_of::<common::wire::TorqueSample>())?;
        runtime::shm::install_sigbus_handler("controller-proc")
            .context("installing the SIGBUS handler")?;

        let mut facts = runtime::lifecycle::rt_startup("controller", &self.rt.request());
        facts.seccomp = !self.rt.no_seccomp;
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
        let mut outcome = runtime::lifecycle::drive(
            &mut facts,
            &mut lp,
            cleaned,
            &self.rt.domain,
            "plant",
            self.peer_timeout_s,
            |_| Ok(()),
        )?;
        let (interrupted, loop_error) = match outcome.end.take() {
            None => (true, None),
            Some(Ok(end)) => (end == crate::RunEnd::Signal, None),
            Some(Err(e)) => (false, Some(e)),
        };
        if loop_error
            .as_ref()
            .is_some_and(|e| e.downcast_ref::<crate::ControllerError>().is_some())
        {
            // the refusal was sent to the plant: keep the ports a moment so it arrives
            std::thread::sleep(Duration::from_nanos(period_ns.min(200_000_000)));
        }
        let watch = outcome.watch.take();
        // a plant process seen in this host's registry (none: it ran behind a bridge)
        let plant_on_this_host = watch.as_ref().is_none_or(|w| w.events().peer_found_here());
        drop(watch);
        let plant_died = lp.plant_died();
        if lp.end() == crate::RunEnd::PlantSilent {
            eprintln!(
                "controller-proc: the plant is on another host (no plant process here) and sent nothing for --rejoin-timeout-s {}: taken as gone",
                self.rejoin_timeout_s
            );
        }
        if lp.end() == crate::RunEnd::PlantLeft {
            eprintln!(
                "controller-proc: the plant left (its process exited cleanly, or no publisher of its state is left on this host): ending"
            );
        }

        // results, off the real-time path (also after a fatal loop error: nothing is lost)
        let out = &self.out;
        let hists = [
            &lp.hists.state_latency,
            &lp.hists.compute,
            &lp.hists.qp_sweeps,
        ];
        let c = lp.counters;
        let histograms = ControllerHistograms {
            state_latency_ns: lp.hists.state_latency.summary(),
            compute_ns: lp.hists.compute.summary(),
        };
        let info = ControllerInfo {
            law: lp.law_name().into(),
            model: d.params.plant.model.name().into(),
            scenario: scenario.name().into(),
            scenario_params: scenario,
            period_ns,
            wake_mode: self.wake.name().into(),
            hybrid_margin_ns: margin,
            spin_limit_ns: spin,
            law_rehearsal: !self.no_law_rehearsal,
            design: serde_json::to_value(d.report())?,
            limits: cfg.limits,
            qp: QpReport {
                sweeps: lp.hists.qp_sweeps.summary(),
                limit_hits: c.qp_limit_hits,
                max_iter: cfg.qp.max_iter,
                tol: cfg.qp.tol,
            },
            error: loop_error.as_ref().map(|e| format!("{e:#}")),
            incarnation: format!("{:016x}", lp.config().incarnation),
            closed_loop_spectral_radius: Some(radius),
            allow_unstable: self.design.allow_unstable,
            session_first_seq: lp.session_first_seq,
            plant_died,
            plant_on_this_host,
        };
        let report = ControllerReport::new(facts, c, histograms, outcome.time, interrupted, info);
        // the small JSON first, every file attempted, each failure one line (runtime::results)
        results.write_json("controller.json", &report);
        runtime::config::write_resolved_into(&mut results, "controller");
        write_histograms_into(&mut results, &hists);
        for f in results.failures() {
            eprintln!("controller-proc: error: {f}");
        }
        eprintln!(
            "controller-proc: {} samples answered in {} session{}, {} lost, {} rejected, {} stale skipped, {} law resumes on return after a loss, {} plant stalls ({} periods skipped), {} plant deaths, {} plants replaced by a restart{}; results in {}",
            c.cycles,
            c.sessions,
            if c.sessions == 1 { "" } else { "s" },
            c.lost_samples,
            c.rejected_samples,
            c.stale_skipped,
            c.loss_resumes,
            c.plant_stalls,
            c.plant_skipped_periods,
            c.plant_deaths,
            c.plant_replaced,
            if interrupted { " (interrupted)" } else { "" },
            out.display()
        );
        if let Some(e) = loop_error {
            return Err(e);
        }
        results.finish()?;
        if c.nonfinite_torques > 0 {
            anyhow::bail!(
                "the law computed {} torques that were not finite numbers; none was sent (the plant applied its safe torque on each) and the law was resumed from the plant's state each time; results in {}",
                c.nonfinite_torques,
                out.display()
            );
        }
        if plant_died {
            anyhow::bail!(
                "the plant process died after {} samples (its iceoryx2 node is dead: killed or crashed) and no new plant came within --rejoin-timeout-s {}; its resources were cleaned up and the results are in {}",
                c.cycles,
                self.rejoin_timeout_s,
                out.display()
            );
        }
        Ok(())
    }
}
