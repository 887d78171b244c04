//! The plant process's command line and its run: check the flags, set up, run the loop, write
//! the results.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::{Context, Result};
use clap::Parser;
use common::Metrics;
use plant_proc::probe::Probe;
use plant_proc::{PlantConfig, PlantLoop, Progress, SafeTorque, trace_csv};
use runtime::cli::{InitialFlags, ModelFlags, RtFlags, UsageError};
use runtime::report::{LoopTime, ProcessReport, prepare_out_dir, write_histograms, write_json};

/// The plant of pendulum-rt: simulates the pendulum on an absolute-time schedule, publishes
/// its state every period over iceoryx2 and applies the controller's torque (or a safe torque
/// when it misses the deadline). Writes trace.csv, plant.json and the plant's histograms to
/// --out; `controller-proc report --out DIR` merges both processes' results.
#[derive(Debug, Parser)]
#[command(version, about, long_about = None)]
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
    /// Torque applied on a missed deadline: hold the last torque, or zero.
    #[arg(long, value_enum, default_value = "hold")]
    safe_torque: SafeTorque,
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
    /// Print progress to stderr every this many seconds (0: never).
    #[arg(long, default_value_t = 0.0)]
    progress_s: f64,
    /// With --cycles 0: trace rows kept (the histograms count every cycle regardless).
    #[arg(long, default_value_t = 1_000_000)]
    capacity: usize,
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
    if !(cli.torque_spin_us.is_finite() && cli.torque_spin_us >= 0.0) {
        return Err(UsageError(format!(
            "--torque-spin-us {}: must be >= 0",
            cli.torque_spin_us
        )));
    }
    if !(cli.peer_timeout_s.is_finite() && cli.peer_timeout_s > 0.0) {
        return Err(UsageError(format!(
            "--peer-timeout-s {}: must be > 0",
            cli.peer_timeout_s
        )));
    }
    if !(cli.start_delay_ms.is_finite() && cli.start_delay_ms >= 0.0) {
        return Err(UsageError(format!(
            "--start-delay-ms {}: must be >= 0",
            cli.start_delay_ms
        )));
    }
    if !(cli.progress_s.is_finite() && cli.progress_s >= 0.0) {
        return Err(UsageError(format!(
            "--progress-s {}: must be >= 0",
            cli.progress_s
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
        cli.cycles as usize
    } else {
        cli.capacity.max(1)
    };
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
        capacity,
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

/// Runs the plant for the parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    // from here on SIGINT/SIGTERM only set a flag: the run stops cleanly at any moment
    runtime::transport::install_termination_handler()?;
    // everything the user can get wrong is checked before shared memory is touched
    let cfg = config(&cli)?;
    prepare_out_dir(&cli.out).map_err(|e| UsageError(format!("{e:#}")))?;
    if cli.check {
        return Ok(());
    }

    let mut facts = runtime::report::rt_startup("plant", &cli.rt.request());
    let ports = runtime::transport::PlantPorts::new(&cli.rt.domain)
        .with_context(|| format!("opening the plant's ports in domain {:?}", cli.rt.domain))?;
    let cleaned = ports.startup_cleanup();
    let progress = Arc::new(Progress::default());
    let mut lp = PlantLoop::new(cfg.clone(), ports, Arc::clone(&progress))?;
    let mut interrupted = runtime::report::await_peer(
        &mut facts,
        cleaned,
        "controller",
        &cli.rt.domain,
        cli.peer_timeout_s,
        |t, stop| lp.ports().wait_for_peer(t, stop),
    )?;

    let done = Arc::new(AtomicBool::new(false));
    let mut probe = None;
    let mut time = LoopTime::default();
    let mut watch = None;
    if !interrupted {
        // a killed controller leaves its ports registered: watch for its dead node (the plant
        // keeps running on the safe torque, as a real plant would; the report says why)
        watch = Some(runtime::transport::PeerWatch::start(
            &cli.rt.domain,
            "controller",
            std::time::Duration::from_millis(500),
        )?);
        let t0 = runtime::clock::now_ns() + (cli.start_delay_ms * 1e6) as u64;
        lp.ports().warm_up()?;
        lp.start_at(t0)?;
        if !cli.no_probe {
            probe = Some(Probe::start(
                cli.rt.request(),
                t0,
                cfg.period_ns,
                cfg.cycles,
                cfg.capacity,
            )?);
        }
        if cli.progress_s > 0.0 {
            progress_thread(
                Arc::clone(&progress),
                cli.progress_s,
                cfg.cycles,
                Arc::clone(&done),
            );
        }
        runtime::rtalloc::enable_pool_for_this_thread();
        time = LoopTime::start("plant");
        interrupted = lp.run()?;
        time.stop();
        runtime::rtalloc::disable_pool_for_this_thread();
        lp.close();
    }
    done.store(true, Ordering::Relaxed);
    let controller_died = watch.take().is_some_and(|w| w.peer_died());
    if controller_died {
        let _ = lp.ports().cleanup_dead_nodes();
    }
    let probe = probe.and_then(Probe::finish);

    // results, off the real-time path
    let out = &cli.out;
    std::fs::write(out.join("trace.csv"), trace_csv(&lp.trace))
        .with_context(|| format!("writing {}/trace.csv", out.display()))?;
    let mut hists: Vec<&runtime::hist::Hist> = lp.hist_list().to_vec();
    if let Some((h, _)) = &probe {
        hists.push(h);
    }
    write_histograms(out, &hists)?;
    let c = lp.counters;
    let records: Vec<common::Record> = lp.trace.iter().map(|r| r.rec).collect();
    let metrics = Metrics::from_records(&records, cfg.plant.ts);
    let report = ProcessReport::new(
        facts,
        &[
            ("cycles", c.cycles),
            ("lost_samples", c.lost_samples),
            ("rejected_samples", c.rejected_samples),
            ("deadline_misses", c.deadline_misses),
            ("safe_torque_cycles", c.safe_torque_cycles),
            ("overruns", c.overruns),
            ("late_torques", c.late_torques),
            ("trace_rows_dropped", c.trace_rows_dropped),
            ("rehearsals", c.rehearsals),
            ("rehearsals_unanswered", c.rehearsals_unanswered),
        ],
        &hists,
        time,
        interrupted,
        serde_json::json!({
            "model": cfg.plant.model.name(),
            "plant": cfg.kind.name(),
            "omega0": cfg.plant.omega0,
            "period_ns": cfg.period_ns,
            "torque_deadline_ns": cfg.torque_deadline_ns,
            "safe_torque": cfg.safe_torque,
            "rehearsal_ns": cfg.rehearsal_ns,
            "x0": cfg.x0,
            "metrics": metrics,
            "probe_rt": probe.as_ref().map(|(_, g)| g),
            "controller_died": controller_died,
        }),
    );
    write_json(&out.join("plant.json"), &report)?;
    if controller_died {
        eprintln!(
            "plant-proc: warning: the controller process died during the run (its iceoryx2 node is dead: killed or crashed); every cycle after that applied the safe torque and counts as a deadline miss"
        );
    }
    eprintln!(
        "plant-proc: {} cycles, {} deadline misses, {} lost, {} rejected, {} overruns{}; results in {}",
        c.cycles,
        c.deadline_misses,
        c.lost_samples,
        c.rejected_samples,
        c.overruns,
        if interrupted { " (interrupted)" } else { "" },
        out.display()
    );
    Ok(())
}
