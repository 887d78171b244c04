//! `controller-proc run`: the controller process against a running `plant-proc`.

use std::path::PathBuf;
use std::time::Duration;

use crate::{ControllerConfig, ControllerLoop, WakeMode};
use anyhow::{Context, Result};
use clap::Args;
use common::laws;
use runtime::cli::{DesignFlags, LawFlags, RtFlags, ScenarioFlags, UsageError, bounded};
use runtime::report::{ControllerHistograms, ControllerInfo, ControllerReport, QpReport};
use runtime::results::write_histograms_into;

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
    /// Runs the controller through the one process shell ([`runtime::shell::run_process`]).
    pub fn run(self) -> Result<()> {
        runtime::shell::run_process(ControllerRun {
            cmd: self,
            checked: None,
        })
    }
}

/// What [`runtime::shell::Process::setup`] checked and built, for the later steps.
struct Checked {
    design: common::Design,
    law_cfg: laws::LawConfig,
    scenario: common::Scenario,
    period_ns: u64,
    margin: u64,
    spin: u64,
    radius: f64,
    /// The law and the loop's configuration, until [`runtime::shell::Process::open`] takes them.
    parts: Option<(Box<dyn laws::ControlLaw>, ControllerConfig)>,
}

/// The controller as a [`runtime::shell::Process`].
struct ControllerRun {
    cmd: RunCmd,
    checked: Option<Checked>,
}

impl ControllerRun {
    fn checked(&self) -> &Checked {
        self.checked.as_ref().expect("setup ran")
    }
}

impl runtime::shell::Process for ControllerRun {
    const NAME: &'static str = "controller";
    const PEER: &'static str = "plant";
    const PROGRAM: &'static str = "controller-proc";
    type Loop = ControllerLoop;
    type Exit = ();

    fn setup(&mut self) -> Result<runtime::shell::Setup> {
        let s = &self.cmd;
        // all user input is checked before shared memory is touched
        let d = s.design.design()?;
        let (kind, cfg) = s.law.config()?;
        let scenario = s.scenario.scenario().map_err(UsageError::from)?;
        s.rt.validate()?;
        let period_ms = s.design.model.period_ms;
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
            s.hybrid_margin_us,
            (period_ns / 5).min(800_000),
        )?;
        let spin = within_period("spin-limit-us", s.spin_limit_us, period_ns.min(2_000_000))?;
        bounded("peer-timeout-s", s.peer_timeout_s, 1e-3, 86_400.0, "s")?;
        bounded("rejoin-timeout-s", s.rejoin_timeout_s, 1e-3, 86_400.0, "s")?;
        let radius = s.design.check_stable(kind, &d)?;
        let growth = d.params.plant.omega0 * d.params.plant.ts;
        if d.params.plant.model == common::ModelKind::Inverted && growth > 0.5 {
            // stable on the linear model, but the real pendulum's unstable pole grows e^(w0 Ts)
            // per sample: measured offline, no default design settles within 10 s from here on
            eprintln!(
                "controller-proc: warning: at this period the inverted pendulum's unstable mode grows {:.1}x per sample (w0·Ts = {growth:.2} > 0.5); the loop is stable on the linear model but the nonlinear pendulum is not expected to settle (docs/SUPERVISION.md, section 1)",
                growth.exp()
            );
        }
        let law = laws::build(kind, &d, &cfg).map_err(UsageError::from)?;
        let capacity = if s.cycles > 0 {
            s.cycles
        } else {
            s.capacity.max(1) as u64
        };
        runtime::cli::check_run_memory(
            runtime::cli::run_memory_bytes(capacity, 0, 3, period_ns),
            s.cycles,
        )?;
        let capacity = capacity as usize;
        let lc = ControllerConfig {
            model: d.params.plant.model,
            omega0: d.params.plant.omega0,
            period_ns,
            scenario,
            cycles: s.cycles,
            wake: s.wake,
            hybrid_margin_ns: margin,
            spin_limit_ns: spin,
            capacity,
            incarnation: runtime::liveness::new_incarnation(),
            rejoin_timeout_ns: (s.rejoin_timeout_s * 1e9) as u64,
            law_rehearsal: !s.no_law_rehearsal,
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
        let setup = runtime::shell::Setup {
            rt: s.rt.clone(),
            out: s.out.clone(),
            check: s.check,
            peer_timeout_s: s.peer_timeout_s,
            sample_bytes: size_of::<common::wire::TorqueSample>(),
            need,
        };
        self.checked = Some(Checked {
            design: d,
            law_cfg: cfg,
            scenario,
            period_ns,
            margin,
            spin,
            radius,
            parts: Some((law, lc)),
        });
        Ok(setup)
    }

    fn open(&mut self) -> Result<(ControllerLoop, runtime::transport::CleanupReport)> {
        let domain = self.cmd.rt.domain.clone();
        let (mut law, lc) = self
            .checked
            .as_mut()
            .and_then(|c| c.parts.take())
            .expect("setup ran");
        // warm the law's code and data once, then start from a clean state
        let _ = law.step(&common::Measurement {
            r: 0.0,
            y: 0.0,
            x: [0.0, 0.0],
        });
        law.reset();
        let ports = runtime::transport::ControllerPorts::new(&domain)
            .with_context(|| format!("opening the controller's ports in domain {domain:?}"))?;
        let cleaned = ports.startup_cleanup();
        Ok((ControllerLoop::new(lc, ports, law)?, cleaned))
    }

    fn signalled(end: &crate::RunEnd) -> bool {
        *end == crate::RunEnd::Signal
    }

    fn write_report(
        &mut self,
        lp: &mut ControllerLoop,
        facts: runtime::lifecycle::ProcessFacts,
        time: runtime::lifecycle::LoopTime,
        ended: &runtime::shell::Ended,
        results: &mut runtime::results::Results,
    ) -> Result<()> {
        let ck = self.checked();
        let s = &self.cmd;
        if ended
            .loop_error
            .as_ref()
            .is_some_and(|e| e.downcast_ref::<crate::ControllerError>().is_some())
        {
            // the refusal was sent to the plant: keep the ports a moment so it arrives
            std::thread::sleep(Duration::from_nanos(ck.period_ns.min(200_000_000)));
        }
        if lp.end() == crate::RunEnd::PlantSilent {
            eprintln!(
                "controller-proc: the plant is on another host (no plant process here) and sent nothing for --rejoin-timeout-s {}: taken as gone",
                s.rejoin_timeout_s
            );
        }
        if lp.end() == crate::RunEnd::PlantLeft {
            eprintln!(
                "controller-proc: the plant left (its process exited cleanly, or no publisher of its state is left on this host): ending"
            );
        }
        let c = lp.counters;
        let histograms = ControllerHistograms {
            state_latency_ns: lp.hists.state_latency.summary(),
            compute_ns: lp.hists.compute.summary(),
        };
        let info = ControllerInfo {
            law: lp.law_name().into(),
            model: ck.design.params.plant.model.name().into(),
            scenario: ck.scenario.name().into(),
            scenario_params: ck.scenario,
            period_ns: ck.period_ns,
            wake_mode: s.wake.name().into(),
            hybrid_margin_ns: ck.margin,
            spin_limit_ns: ck.spin,
            law_rehearsal: !s.no_law_rehearsal,
            design: serde_json::to_value(ck.design.report())?,
            limits: ck.law_cfg.limits,
            qp: QpReport {
                sweeps: lp.hists.qp_sweeps.summary(),
                limit_hits: c.qp_limit_hits,
                max_iter: ck.law_cfg.qp.max_iter,
                tol: ck.law_cfg.qp.tol,
            },
            error: ended.loop_error.as_ref().map(|e| format!("{e:#}")),
            incarnation: format!("{:016x}", lp.config().incarnation),
            closed_loop_spectral_radius: Some(ck.radius),
            allow_unstable: s.design.allow_unstable,
            session_first_seq: lp.session_first_seq,
            plant_died: lp.plant_died(),
            plant_on_this_host: ended.peer_on_this_host,
        };
        let report = ControllerReport::new(facts, c, histograms, time, ended.interrupted, info);
        results.write_json("controller.json", &report);
        Ok(())
    }

    fn write_data(&mut self, lp: &mut ControllerLoop, results: &mut runtime::results::Results) {
        let hists = [
            &lp.hists.state_latency,
            &lp.hists.compute,
            &lp.hists.qp_sweeps,
        ];
        write_histograms_into(results, &hists);
    }

    fn summary(&self, lp: &ControllerLoop, ended: &runtime::shell::Ended) {
        let c = lp.counters;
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
            if ended.interrupted {
                " (interrupted)"
            } else {
                ""
            },
            self.cmd.out.display()
        );
    }

    fn exit(&self, lp: &ControllerLoop, _ended: &runtime::shell::Ended) -> Result<()> {
        let c = lp.counters;
        let out = self.cmd.out.display();
        if c.nonfinite_torques > 0 {
            anyhow::bail!(
                "the law computed {} torques that were not finite numbers; none was sent (the plant applied its safe torque on each) and the law was resumed from the plant's state each time; results in {out}",
                c.nonfinite_torques,
            );
        }
        if lp.plant_died() {
            anyhow::bail!(
                "the plant process died after {} samples (its iceoryx2 node is dead: killed or crashed) and no new plant came within --rejoin-timeout-s {}; its resources were cleaned up and the results are in {out}",
                c.cycles,
                self.cmd.rejoin_timeout_s,
            );
        }
        Ok(())
    }
}
