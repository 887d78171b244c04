//! The plant process's command line and its run: check the flags, set up, run the loop, write
//! the results.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use crate::probe::Probe;
use crate::stalls::{StallLog, StallWatch, WatchSettings};
use crate::{
    LossCause, OnLoss, PlantConfig, PlantLoop, Progress, SafeTorque, event_kind, trace_csv,
};
use anyhow::{Context, Result};
use clap::Parser;
use common::Metrics;
use runtime::cli::{InitialFlags, ModelFlags, RtFlags, UsageError, bounded};
use runtime::events::EventRing;
use runtime::report::{PlantHistograms, PlantInfo, PlantReport, SupervisorReport};
use runtime::results::write_histograms_into;
use runtime::results::{Need, Results};

/// The plant of pendulum-rt: simulates the pendulum on an absolute-time schedule, publishes
/// its state every period over iceoryx2 and applies the controller's torque (or a safe torque
/// when it misses the deadline), supervises the controller (declares it lost and applies a
/// safe state, lets a new controller take over) and clamps every torque to an actuator limit.
/// Writes trace.csv, plant.json and the plant's histograms to --out; `controller-proc report
/// --out DIR` merges both processes' results. Exit status: 0 when the run ended under
/// control, 3 when it ended with the controller lost, 2 for a bad flag or value, 1 for any
/// other failure.
#[derive(Debug, Parser)]
#[command(version, about, long_about = None, args_override_self = true, after_help = "Examples:\n  plant-proc --domain d1 --out runs/x & controller-proc run --domain d1 --out runs/x\n  plant-proc --period-ms 10 --cycles 1000 --on-loss ramp --ramp-ms 200 --out runs/y\n  plant-proc --config runs/x/config.toml --out runs/again   (rerun a run; or: scripts/run.sh, which starts both)")]
pub struct Cli {
    #[command(flatten)]
    model: ModelFlags,
    #[command(flatten)]
    initial: InitialFlags,
    #[command(flatten)]
    rt: RtFlags,
    /// Cycles to run (0: until SIGINT/SIGTERM).
    #[arg(long, default_value_t = 100)]
    cycles: u64,
    /// Only check the command line (every flag and value, and that --out is writable), then
    /// exit: 0 if it is valid, 2 with a one-line error if not. Touches no shared memory.
    #[arg(long)]
    check: bool,
    /// How long after publishing state k to wait for torque k, ms (default: half the period).
    #[arg(long)]
    torque_deadline_ms: Option<f64>,
    /// Torque applied on a missed deadline while the controller is not (yet) lost: hold the
    /// last torque, or zero.
    #[arg(long, value_enum, default_value = "hold")]
    safe_torque: SafeTorque,
    /// Declare the controller lost after this many ms without an accepted torque (it is also
    /// declared lost at once, on the next miss, when its torque publisher is gone or when it
    /// refused this plant). Default: 3 periods, at least 50 ms (this VM's hypervisor pauses a
    /// vCPU for up to ~25 ms now and then).
    #[arg(long)]
    controller_loss_ms: Option<f64>,
    /// The safe state once the controller is lost: zero (safe torque off), hold (keep the
    /// last torque), ramp (the last torque ramped to zero over --ramp-ms: safe stop 1). The
    /// plant keeps publishing its state so that a new controller can take over.
    #[arg(long, value_enum, default_value = "hold")]
    on_loss: OnLoss,
    /// --on-loss ramp: ms to bring the torque to zero.
    #[arg(long, default_value_t = 500.0)]
    ramp_ms: f64,
    /// Actuator limit, N·m: every torque is clamped to ±this before it is applied, and clamped
    /// cycles are counted. The default is above every law's peak in the paper's scenarios at
    /// 100 ms (32.3 N·m); at 1–20 ms the predictive PID's setpoint kick reaches it for a few
    /// cycles.
    #[arg(long, default_value_t = runtime::cli::DEFAULT_TORQUE_LIMIT)]
    torque_limit: f64,
    /// Poll for the torque this long (µs) before blocking on its event.
    #[arg(long, default_value_t = 1000.0)]
    torque_spin_us: f64,
    /// Rehearsal lead in µs (0: off): wake this long before each cycle and exchange a
    /// rehearsal with the controller so that the real sample finds warm caches (see
    /// FLAG_REHEARSAL in common::wire). At most a tenth of the period. Default: 500 µs, or a
    /// tenth of the period if that is shorter.
    #[arg(long)]
    rehearsal_us: Option<f64>,
    /// Directory for the results (created if needed).
    #[arg(long, default_value = "runs/last")]
    out: PathBuf,
    /// Seconds to wait for the controller to connect.
    #[arg(long, default_value_t = 30.0)]
    peer_timeout_s: f64,
    /// Delay between the controller connecting and cycle 0, ms.
    #[arg(long, default_value_t = 100.0)]
    start_delay_ms: f64,
    /// Do not run the wake-up probe (the machine's floor, measured beside the plant).
    #[arg(long)]
    no_probe: bool,
    /// Watch the machine for stalls (0: off): one thread per CPU of the plant's affinity set,
    /// pinned there at SCHED_FIFO --stall-priority, waking every this many µs; each wake-up at
    /// least --stall-threshold-us late is written with its time (ns after cycle 0) to
    /// stalls.json, so that a missed deadline can be matched with a pause of the machine.
    #[arg(long, default_value_t = 0.0)]
    stall_watch_us: f64,
    /// With --stall-watch-us: a wake-up at least this late is a stall, µs.
    #[arg(long, default_value_t = 1000.0)]
    stall_threshold_us: f64,
    /// With --stall-watch-us: the watch threads' SCHED_FIFO priority (1..=99; above the loop's,
    /// so that only the machine holds them back).
    #[arg(long, default_value_t = 99)]
    stall_priority: u8,
    /// Print progress to stderr every this many seconds (0: never).
    #[arg(long, default_value_t = 0.0)]
    progress_s: f64,
    /// With --cycles 0: trace rows kept (the histograms count every cycle regardless).
    #[arg(long, default_value_t = 1_000_000)]
    capacity: usize,
    /// Fault injection for tests: the loop fails with an error at this cycle (the results
    /// must still be written).
    #[arg(long, hide = true, default_value_t = 0)]
    inject_loop_error_at: u64,
}

fn ms_to_ns(flag: &str, ms: f64) -> Result<u64, UsageError> {
    if !(ms.is_finite() && ms > 0.0) {
        return Err(UsageError(format!(
            "--{flag} {ms}: must be a positive number of ms"
        )));
    }
    Ok((ms * 1e6).round() as u64)
}

fn config(cli: &Cli) -> Result<PlantConfig, UsageError> {
    let plant = cli.model.plant()?;
    let torque_limit = runtime::cli::torque_limit(cli.torque_limit)?;
    let ramp_ms = bounded("ramp-ms", cli.ramp_ms, 0.0, 3_600_000.0, "ms")?;
    let x0 = cli.initial.x0()?;
    cli.rt.validate()?;
    let period_ns = ms_to_ns("period-ms", cli.model.period_ms)?;
    let torque_deadline_ns = match cli.torque_deadline_ms {
        Some(ms) => ms_to_ns("torque-deadline-ms", ms)?,
        None => period_ns / 2,
    };
    if torque_deadline_ns >= period_ns {
        return Err(UsageError(format!(
            "--torque-deadline-ms {}: must be shorter than the period ({} ms)",
            torque_deadline_ns as f64 / 1e6,
            cli.model.period_ms
        )));
    }
    bounded(
        "torque-spin-us",
        cli.torque_spin_us,
        0.0,
        period_ns as f64 / 1e3,
        "µs (at most the period)",
    )?;
    bounded("peer-timeout-s", cli.peer_timeout_s, 1e-3, 86_400.0, "s")?;
    bounded("start-delay-ms", cli.start_delay_ms, 0.0, 60_000.0, "ms")?;
    bounded("progress-s", cli.progress_s, 0.0, 86_400.0, "s")?;
    let controller_loss_ns = match cli.controller_loss_ms {
        Some(ms) => {
            let max = 1000.0 * 86_400.0;
            (bounded("controller-loss-ms", ms, 0.0, max, "ms")? * 1e6).round() as u64
        }
        None => (3 * period_ns).max(50_000_000),
    };
    if controller_loss_ns < torque_deadline_ns {
        return Err(UsageError(format!(
            "--controller-loss-ms {}: must be at least the torque deadline ({} ms)",
            controller_loss_ns as f64 / 1e6,
            torque_deadline_ns as f64 / 1e6
        )));
    }
    let rehearsal_ns = match cli.rehearsal_us {
        None => (period_ns / 10).min(500_000),
        Some(us) if !(us.is_finite() && us >= 0.0) => {
            return Err(UsageError(format!("--rehearsal-us {us}: must be >= 0")));
        }
        Some(us) if (us * 1e3) as u64 > period_ns / 10 => {
            return Err(UsageError(format!(
                "--rehearsal-us {us}: must be at most a tenth of the period ({} µs)",
                period_ns / 10_000
            )));
        }
        Some(us) => (us * 1e3) as u64,
    };
    let capacity = if cli.cycles > 0 {
        cli.cycles
    } else {
        cli.capacity.max(1) as u64
    };
    // the trace, the four loop histograms and the probe's
    let row = std::mem::size_of::<crate::TraceRow>() as u64;
    runtime::cli::check_run_memory(
        runtime::cli::run_memory_bytes(capacity, row, 5, period_ns),
        cli.cycles,
    )?;
    let capacity = capacity as usize;
    Ok(PlantConfig {
        plant,
        kind: cli.initial.plant.into(),
        x0,
        cycles: cli.cycles,
        period_ns,
        torque_deadline_ns,
        safe_torque: cli.safe_torque,
        torque_spin_ns: (cli.torque_spin_us * 1e3) as u64,
        rehearsal_ns,
        torque_limit,
        controller_loss_ns,
        on_loss: cli.on_loss,
        ramp_ns: (ramp_ms * 1e6).round() as u64,
        incarnation: runtime::liveness::new_incarnation(),
        capacity,
        fail_at_cycle: cli.inject_loop_error_at,
    })
}

fn progress_thread(p: Arc<Progress>, every_s: f64, total: u64, done: Arc<AtomicBool>) {
    let _ = std::thread::Builder::new()
        .name("progress".into())
        .spawn(move || {
            let _ = runtime::rt::block_termination_signals();
            // it prints: never at the loop's SCHED_FIFO priority, which it inherited
            let _ = runtime::rt::make_this_thread_normal();
            let step = Duration::from_millis(100);
            let mut waited = Duration::ZERO;
            while !done.load(Ordering::Relaxed) {
                std::thread::sleep(step);
                waited += step;
                if waited.as_secs_f64() >= every_s {
                    waited = Duration::ZERO;
                    let c = p.cycles.load(Ordering::Relaxed);
                    let m = p.misses.load(Ordering::Relaxed);
                    if total > 0 {
                        eprintln!(
                            "plant-proc: cycle {c}/{total} ({:.0} %), {m} deadline misses",
                            100.0 * c as f64 / total as f64
                        );
                    } else {
                        eprintln!("plant-proc: cycle {c}, {m} deadline misses");
                    }
                }
            }
        });
}

/// Prints the loop's supervision events as they happen (a normal thread: the loop never
/// prints). Stops when `done` is set, after a last drain.
fn event_printer(
    ring: Arc<EventRing>,
    plant_line: String,
    t0: Arc<std::sync::atomic::AtomicU64>,
    done: Arc<AtomicBool>,
    cfg_line: String,
) -> std::thread::JoinHandle<()> {
    std::thread::Builder::new()
        .name("events".into())
        .spawn(move || {
            let _ = runtime::rt::block_termination_signals();
            let _ = runtime::rt::make_this_thread_normal();
            let mut seen = 0;
            loop {
                let last = done.load(Ordering::Acquire);
                let t0 = t0.load(Ordering::Relaxed);
                let missed = ring.drain(&mut seen, |e| {
                    let t = |ns: u64| ns.saturating_sub(t0) as f64 / 1e9;
                    match e.kind {
                        event_kind::LOSS => {
                            let cause = LossCause::from_code(e.c & 0xff).map_or("?", |c| c.what());
                            eprintln!(
                                "plant-proc: warning: controller lost at cycle {} (t = {:.3} s): {cause}; {:.1} ms since the last accepted torque; applying the safe state: {cfg_line}",
                                e.a,
                                t(e.b),
                                (e.c >> 8) as f64 / 1e3
                            );
                        }
                        event_kind::TAKEOVER => eprintln!(
                            "plant-proc: a controller took over at cycle {} (t = {:.3} s); torque step {:.4} N·m",
                            e.a,
                            t(e.b),
                            f64::from_bits(e.c)
                        ),
                        event_kind::REFUSAL => {
                            let reason = common::wire::Refusal::from_code((e.a & 0xffff_ffff) as u32);
                            let model = common::ModelKind::from_code((e.a >> 32) as u32)
                                .map_or("?", |m| m.name());
                            eprintln!(
                                "plant-proc: the controller refused this plant ({} differs): it was designed for model {model}, w0 = {} rad/s, period {} ms; this plant runs {plant_line}; start both with the same --model, --omega0 and --period-ms",
                                reason.map_or("its design", |r| r.what()),
                                f64::from_bits(e.c),
                                e.b as f64 / 1e6,
                            );
                        }
                        _ => {}
                    }
                });
                if missed > 0 {
                    eprintln!("plant-proc: {missed} supervision events not shown (see plant.json)");
                }
                if last {
                    return;
                }
                std::thread::sleep(Duration::from_millis(20));
            }
        })
        .expect("spawning the event printer")
}

/// Runs the plant for the parsed command line through the one process shell
/// ([`runtime::shell::run_process`]). `Ok(true)`: the run ended with the controller lost (exit
/// status 3). Once the loop has run, the results are written whatever its end (a loop error
/// included), then the error is returned.
pub fn run(cli: Cli) -> Result<bool> {
    runtime::shell::run_process(PlantRun {
        cli,
        cfg: None,
        progress: Arc::new(Progress::default()),
        ring: Arc::new(EventRing::default()),
        t0: Arc::new(std::sync::atomic::AtomicU64::new(0)),
        printer: None,
        printer_done: Arc::new(AtomicBool::new(false)),
        done: Arc::new(AtomicBool::new(false)),
        probe: None,
        probe_result: None,
        watch: None,
        watch_settings: None,
        stall_log: None,
    })
}

/// The plant as a [`runtime::shell::Process`]: its flags, its loop and its helper threads (the
/// event printer, the progress line, the wake probe).
struct PlantRun {
    cli: Cli,
    /// The checked configuration ([`runtime::shell::Process::setup`]).
    cfg: Option<PlantConfig>,
    progress: Arc<Progress>,
    ring: Arc<EventRing>,
    /// The loop's start time, for the event printer (CLOCK_MONOTONIC ns; 0 until it starts).
    t0: Arc<std::sync::atomic::AtomicU64>,
    printer: Option<std::thread::JoinHandle<()>>,
    printer_done: Arc<AtomicBool>,
    /// Ends the progress thread.
    done: Arc<AtomicBool>,
    probe: Option<Probe>,
    probe_result: Option<(runtime::hist::Hist, runtime::RtGranted)>,
    /// The stall watch's checked settings and CPUs (`--stall-watch-us`; `None`: off).
    watch_settings: Option<(WatchSettings, Vec<usize>)>,
    watch: Option<StallWatch>,
    stall_log: Option<StallLog>,
}

impl PlantRun {
    fn cfg(&self) -> &PlantConfig {
        self.cfg.as_ref().expect("setup ran")
    }
}

impl runtime::shell::Process for PlantRun {
    const NAME: &'static str = "plant";
    const PEER: &'static str = "controller";
    const PROGRAM: &'static str = "plant-proc";
    type Loop = PlantLoop;
    type Exit = bool;

    fn setup(&mut self) -> Result<runtime::shell::Setup> {
        let cfg = config(&self.cli)?;
        self.watch_settings = crate::stalls::from_flags(
            self.cli.stall_watch_us,
            self.cli.stall_threshold_us,
            self.cli.stall_priority,
        )?;
        let mut need = results_need(&cfg, !self.cli.no_probe);
        if let Some((_, cpus)) = &self.watch_settings {
            need = need.file(
                "stalls.json",
                runtime::results::JSON_BYTES
                    + (crate::stalls::MAX_STALLS_PER_CPU * 96 * cpus.len()) as u64,
            );
        }
        self.cfg = Some(cfg);
        Ok(runtime::shell::Setup {
            rt: self.cli.rt.clone(),
            out: self.cli.out.clone(),
            check: self.cli.check,
            peer_timeout_s: self.cli.peer_timeout_s,
            sample_bytes: size_of::<common::wire::StateSample>(),
            need,
        })
    }

    fn open(&mut self) -> Result<(PlantLoop, runtime::transport::CleanupReport)> {
        let cfg = self.cfg().clone();
        let ports =
            runtime::transport::PlantPorts::new(&self.cli.rt.domain).with_context(|| {
                format!(
                    "opening the plant's ports in domain {:?}",
                    self.cli.rt.domain
                )
            })?;
        let cleaned = ports.startup_cleanup();
        let lp = PlantLoop::new(
            cfg.clone(),
            ports,
            Arc::clone(&self.progress),
            Arc::clone(&self.ring),
        )?;
        let on_loss_line = match cfg.on_loss {
            OnLoss::Ramp => format!("ramp to zero over {} ms (--on-loss ramp)", self.cli.ramp_ms),
            other => format!("{} (--on-loss {})", other.name(), other.name()),
        };
        self.printer = Some(event_printer(
            Arc::clone(&self.ring),
            format!(
                "model {}, w0 = {} rad/s, period {} ms",
                cfg.plant.model.name(),
                cfg.plant.omega0,
                cfg.period_ns as f64 / 1e6
            ),
            Arc::clone(&self.t0),
            Arc::clone(&self.printer_done),
            on_loss_line,
        ));
        Ok((lp, cleaned))
    }

    fn prepare(&mut self, lp: &mut PlantLoop) -> Result<()> {
        let cfg = self.cfg().clone();
        let t0 = runtime::clock::now_ns() + (self.cli.start_delay_ms * 1e6) as u64;
        self.t0.store(t0, Ordering::Relaxed);
        lp.start_at(t0)?;
        if !self.cli.no_probe {
            self.probe = Some(Probe::start(
                self.cli.rt.request(),
                t0,
                cfg.period_ns,
                cfg.cycles,
                cfg.capacity,
            )?);
        }
        if let Some((settings, cpus)) = &self.watch_settings {
            self.watch = Some(StallWatch::start(cpus, *settings, t0)?);
        }
        if self.cli.progress_s > 0.0 {
            progress_thread(
                Arc::clone(&self.progress),
                self.cli.progress_s,
                cfg.cycles,
                Arc::clone(&self.done),
            );
        }
        Ok(())
    }

    fn stopped(&mut self, _lp: &mut PlantLoop) {
        self.done.store(true, Ordering::Relaxed);
        self.printer_done.store(true, Ordering::Release);
        if let Some(p) = self.printer.take() {
            let _ = p.join();
        }
        self.probe_result = self.probe.take().and_then(Probe::finish);
        self.stall_log = self.watch.take().map(StallWatch::finish);
    }

    fn signalled(end: &bool) -> bool {
        *end
    }

    fn write_report(
        &mut self,
        lp: &mut PlantLoop,
        facts: runtime::lifecycle::ProcessFacts,
        time: runtime::lifecycle::LoopTime,
        ended: &runtime::shell::Ended,
        results: &mut Results,
    ) -> Result<()> {
        let cfg = self.cfg();
        let probe = &self.probe_result;
        let c = lp.counters;
        let records: Vec<common::Record> = lp.trace.iter().map(|r| r.rec).collect();
        let metrics = Metrics::from_records(&records, cfg.plant.ts);
        let h = &lp.hists;
        let histograms = PlantHistograms {
            wake_lateness_ns: h.wake_lateness.summary(),
            period_jitter_ns: h.period_jitter.summary(),
            torque_latency_ns: h.torque_latency.summary(),
            round_trip_ns: h.round_trip.summary(),
            probe_wake_lateness_ns: probe.as_ref().map(|(h, _)| h.summary()),
        };
        let info = PlantInfo {
            model: cfg.plant.model.name().into(),
            plant: cfg.kind.name().into(),
            omega0: cfg.plant.omega0,
            period_ns: cfg.period_ns,
            torque_deadline_ns: cfg.torque_deadline_ns,
            safe_torque: cfg.safe_torque.name().into(),
            rehearsal_ns: cfg.rehearsal_ns,
            x0: cfg.x0,
            metrics,
            probe_rt: probe.as_ref().map(|(_, g)| g.clone()),
            controller_died: ended.peer_died,
            incarnation: format!("{:016x}", cfg.incarnation),
            supervisor: SupervisorReport {
                controller_losses: c.controller_losses,
                takeovers: c.takeovers,
                takeover_torque_step_max: lp.supervisor_counts().takeover_step_max,
                loss_detect_ms_max: lp.supervisor_counts().loss_detect_ns_max as f64 / 1e6,
                safe_state_cycles: c.safe_state_cycles,
                saturated_cycles: c.saturated_cycles,
                torque_limit: cfg.torque_limit,
                on_loss: cfg.on_loss.name().into(),
                controller_loss_ms: cfg.controller_loss_ns as f64 / 1e6,
                ramp_ms: cfg.ramp_ns as f64 / 1e6,
                ended_lost: lp.controller_lost(),
                controller_end_noticed_ns: ended.peer_end_noticed_ns,
                refusals: c.refusals,
                events: lp.events.clone(),
            },
            controller_on_this_host: ended.peer_on_this_host,
        };
        let report = PlantReport::new(facts, c, histograms, time, ended.interrupted, info);
        results.write_json("plant.json", &report);
        Ok(())
    }

    fn write_data(&mut self, lp: &mut PlantLoop, results: &mut Results) {
        let mut hists: Vec<&runtime::hist::Hist> = lp.hist_list().to_vec();
        if let Some((h, _)) = &self.probe_result {
            hists.push(h);
        }
        write_histograms_into(results, &hists);
        results.write("trace.csv", trace_csv(&lp.trace).as_bytes());
        if let Some(log) = &self.stall_log {
            results.write_json("stalls.json", log);
        }
    }

    fn summary(&self, lp: &PlantLoop, ended: &runtime::shell::Ended) {
        let c = lp.counters;
        if lp.controller_lost() {
            eprintln!(
                "plant-proc: warning: the run ended with the controller lost: {} cycles applied the safe state ({}); exit status 3",
                c.safe_state_cycles,
                self.cfg().on_loss.name()
            );
        }
        eprintln!(
            "plant-proc: {} cycles, {} deadline misses, {} lost, {} rejected, {} overruns ({} periods skipped), {} controller losses, {} takeovers, {} saturated{}; results in {}",
            c.cycles,
            c.deadline_misses,
            c.lost_samples,
            c.rejected_samples,
            c.overruns,
            c.skipped_periods,
            c.controller_losses,
            c.takeovers,
            c.saturated_cycles,
            if ended.interrupted {
                " (interrupted)"
            } else {
                ""
            },
            self.cli.out.display()
        );
        if let Some(log) = &self.stall_log {
            eprintln!("plant-proc: {}", log.summary());
        }
    }

    fn loop_failed(&self, lp: &PlantLoop, e: anyhow::Error) -> anyhow::Error {
        e.context(format!(
            "the plant's loop failed after {} cycles (its results are in {})",
            lp.counters.cycles,
            self.cli.out.display()
        ))
    }

    fn exit(&self, lp: &PlantLoop, _ended: &runtime::shell::Ended) -> Result<bool> {
        Ok(lp.controller_lost())
    }
}

/// Upper bounds of every file the plant writes (see [`runtime::results`]): its JSON report
/// with up to [`crate::MAX_EVENTS`] supervision events, its resolved config, the
/// histograms' `.hgrm`/`.hlog` (the probe's too unless `--no-probe`), and the trace.
fn results_need(cfg: &PlantConfig, probe: bool) -> Need {
    use runtime::results::{CONFIG_BYTES, JSON_BYTES};
    let run_s = cfg.capacity as f64 * cfg.period_ns as f64 / 1e9;
    let mut hists = crate::HIST_NAMES.to_vec();
    if probe {
        hists.push(crate::probe::HIST_NAME);
    }
    let columns = crate::TRACE_HEADER.split(',').count() as u64;
    Need::new()
        .file("plant.json", JSON_BYTES + crate::MAX_EVENTS as u64 * 256)
        .file("config.plant.toml", CONFIG_BYTES)
        .histograms(&hists, run_s)
        .csv("trace.csv", cfg.capacity as u64, columns)
}
