//! The plant process: a simulated pendulum on an absolute-time schedule, exchanging state and
//! torque with the controller over iceoryx2 (see [`PlantLoop`]).
//!
//! # One cycle k (all times CLOCK_MONOTONIC, ns)
//! 1. Sleep until the absolute time t0 + k·P (`clock_nanosleep`, TIMER_ABSTIME). Record *wake
//!    lateness* = wake − (t0 + k·P) and *period jitter* = |wake − previous wake − P|.
//! 2. Publish state k (θ, θ̇, y and the model's identity) stamped with the publish time.
//! 3. Wait for torque k until publish + torque deadline: poll for up to `torque_spin_ns`, then
//!    block on the torque event (hrtimer-precise timeout). Torques for earlier cycles are counted
//!    as late and discarded; malformed ones as rejected. Record *torque latency* = receive −
//!    controller's publish stamp and *round trip* = receive − state publish.
//! 4. On a miss apply the safe torque (`hold`: the last applied torque; `zero`) and count it,
//!    unless the controller is now *lost* (below).
//! 5. Clamp the torque to the actuator limit (`torque_limit`, counted when it bites), log the
//!    trace row and advance the plant one period with the torque held.
//!
//! # Supervision
//! The plant declares its controller *lost* when no torque has been accepted for
//! `controller_loss_ns`, or at once on a miss when the controller's torque publisher is gone
//! (it exited, or it was killed and [`runtime::liveness::PeerWatch`] removed its dead node), or
//! when the controller refused this plant ([`common::wire::FLAG_REFUSAL`]). From then on it
//! applies the safe state [`OnLoss`] (`zero`: safe torque off; `hold`; `ramp`: the last torque
//! ramped to zero over `ramp_ns`, a safe stop 1) and keeps publishing its state, so that a new
//! controller can take over: the first accepted torque of a controller ends the loss (a
//! *takeover*; its step against the torque being applied is recorded). Short gaps below the
//! loss time apply `--safe-torque` as before. The loop never prints: it hands each event to a
//! printer thread through a lock-free [`runtime::events::EventRing`] and keeps it in
//! [`PlantLoop::events`] for the report.
//!
//! # Sessions
//! Every state sample carries this process's random incarnation and the torque applied over
//! the previous period. Torques must answer this incarnation; a torque from another controller
//! incarnation than the current one is accepted only once the current one is lost or gone
//! (a takeover), else rejected. Lost torques are counted within one controller's session.
//!
//! # Overruns and stalls: re-phasing
//! If a cycle wakes a whole period or more after its scheduled time (wake lateness ≥ P: the
//! process was stopped, a vCPU paused), it is counted as an overrun and the plant *re-phases*:
//! the cycles whose instants have passed (this one included) are *skipped*, and the loop sleeps
//! until the next instant of its original grid t0 + k·P after now and runs that cycle. Running
//! the missed cycles back to back instead would publish each state at the torque deadline's
//! edge (the controller's answer racing the next catch-up cycle) for as many cycles as the
//! stall lasted. A skipped period is simulated with the torque held (the last applied one: the
//! plant's physics stays on its time grid, t = k·Ts, whatever the wall clock did), gets a trace
//! row marked `skipped`, and is counted in `cycles` and in `skipped_periods`; its state is
//! never published. The first state after the stall carries the number of periods skipped
//! ([`StateSample::skipped_periods`]), so the controller counts the stall instead of lost
//! samples, and the plant expects the controller's next torque for that state (the skipped
//! sequence numbers are not lost torques either). The loss timer restarts at the re-phase: the
//! silence was the plant's own. The schedule itself is never shifted.

//! Every decision of the supervision (the loss, the safe state, the takeover, the clamp) is
//! made by the pure [`common::supervision::Supervisor`], which the loop steps once per cycle
//! and which is unit-tested on its own, table by table; `tests/tests/faults.rs` checks the
//! same behaviour through real processes.

pub mod app;
mod cycle;
pub mod probe;
pub mod stalls;
mod torque;

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use anyhow::Result;
use common::wire::{
    FLAG_REFUSAL, Rejection, STAMP_SLACK_NS, StateSample, TorqueSample, WIRE_VERSION,
};
use common::{Plant, PlantKind, PlantParams};
use runtime::clock::now_ns;
use runtime::events::{EventRing, RawEvent};
use runtime::hist::Hist;
use runtime::transport::PlantPorts;

/// Torque applied when the controller's answer misses the deadline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SafeTorque {
    /// Keep applying the last torque that was applied.
    Hold,
    /// Apply zero torque.
    Zero,
}

impl SafeTorque {
    /// CLI name.
    pub fn name(self) -> &'static str {
        match self {
            SafeTorque::Hold => "hold",
            SafeTorque::Zero => "zero",
        }
    }
}

/// The safe state once the controller is lost (IEC 61800-5-2 vocabulary).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum OnLoss {
    /// Zero torque at once (safe torque off, STO).
    Zero,
    /// Keep applying the last torque (a pendulum held where it was, for a new controller).
    Hold,
    /// Ramp the last torque linearly to zero over `--ramp-ms`, then zero (safe stop 1, SS1).
    Ramp,
}

impl OnLoss {
    /// CLI name.
    pub fn name(self) -> &'static str {
        match self {
            OnLoss::Zero => "zero",
            OnLoss::Hold => "hold",
            OnLoss::Ramp => "ramp",
        }
    }
}

pub use common::supervision::{LossCause, SupervisorEvent};
use common::supervision::{LossPolicy, MissPolicy, Supervisor, SupervisorConfig};

/// Event kinds on the [`EventRing`].
pub mod event_kind {
    /// [`super::SupervisorEvent::Loss`]: a = k, b = t_ns, c = cause | since_accept_µs << 8.
    pub const LOSS: u64 = 1;
    /// [`super::SupervisorEvent::Takeover`]: a = k, b = t_ns, c = step.to_bits().
    pub const TAKEOVER: u64 = 2;
    /// [`super::SupervisorEvent::Refusal`]: a = reason | model << 32, b = period_ns,
    /// c = omega0.to_bits().
    pub const REFUSAL: u64 = 3;
}

/// The event as the four words of the [`EventRing`].
fn raw_event(e: &SupervisorEvent) -> RawEvent {
    match *e {
        SupervisorEvent::Loss {
            k,
            t_ns,
            cause,
            since_accept_ns,
        } => RawEvent {
            kind: event_kind::LOSS,
            a: k,
            b: t_ns,
            c: cause.code() | ((since_accept_ns / 1000) << 8),
        },
        SupervisorEvent::Takeover { k, t_ns, step, .. } => RawEvent {
            kind: event_kind::TAKEOVER,
            a: k,
            b: t_ns,
            c: step.to_bits(),
        },
        SupervisorEvent::Refusal {
            reason,
            model,
            period_ns,
            omega0,
            ..
        } => RawEvent {
            kind: event_kind::REFUSAL,
            a: u64::from(reason) | (u64::from(model) << 32),
            b: period_ns,
            c: omega0.to_bits(),
        },
    }
}

/// Supervision events kept for the report (the rest is counted in `events_dropped`).
pub const MAX_EVENTS: usize = 1024;

/// Everything the loop needs, validated by the caller.
#[derive(Debug, Clone)]
pub struct PlantConfig {
    /// Model, w0 and Ts (Ts = period).
    pub plant: PlantParams,
    /// Linear or nonlinear simulation.
    pub kind: PlantKind,
    /// Initial state [θ0, θ̇0].
    pub x0: [f64; 2],
    /// Number of cycles (0: until SIGINT/SIGTERM).
    pub cycles: u64,
    /// Nominal period P, ns.
    pub period_ns: u64,
    /// How long after publishing state k the plant waits for torque k, ns.
    pub torque_deadline_ns: u64,
    /// What to apply on a miss.
    pub safe_torque: SafeTorque,
    /// How long to poll for the torque before blocking on its event, ns.
    pub torque_spin_ns: u64,
    /// Rehearsal lead, ns (0: none): wake this long before each cycle, exchange a rehearsal
    /// with the controller (see [`common::wire::FLAG_REHEARSAL`]), then publish the real state
    /// at the scheduled instant. Must be well below the period.
    pub rehearsal_ns: u64,
    /// Actuator limit, N·m: every applied torque is clamped to ±this.
    pub torque_limit: f64,
    /// Declare the controller lost after this long without an accepted torque, ns.
    pub controller_loss_ns: u64,
    /// The safe state once the controller is lost.
    pub on_loss: OnLoss,
    /// `ramp`: time to bring the torque to zero, ns.
    pub ramp_ns: u64,
    /// This process's incarnation ([`runtime::liveness::new_incarnation`]).
    pub incarnation: u64,
    /// Trace rows and histogram raw values kept (for `cycles = 0`, the bound of the run's
    /// trace; rows beyond are counted in `trace_rows_dropped`).
    pub capacity: usize,
    /// Fault injection for the lifecycle's tests: the loop fails with an error at this cycle
    /// (0: never). Set by the hidden flag `--inject-loop-error-at`.
    pub fail_at_cycle: u64,
}

/// Names of the plant loop's histograms (their `.hgrm`/`.hlog` files): wake lateness, period
/// jitter, torque latency, round trip. The probe's is [`probe::HIST_NAME`].
pub const HIST_NAMES: [&str; 4] = [
    "wake_lateness_ns",
    "period_jitter_ns",
    "torque_latency_ns",
    "round_trip_ns",
];

pub use runtime::trace::{TRACE_HEADER, TraceRow, trace_csv};

/// Live counters another thread may read (progress display); relaxed atomics, no lock.
#[derive(Debug, Default)]
pub struct Progress {
    /// Cycles completed.
    pub cycles: AtomicU64,
    /// Deadline misses so far.
    pub misses: AtomicU64,
}

pub use runtime::report::PlantCounters;

/// What a received torque is for the current cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Verdict {
    /// The answer for this cycle.
    Current,
    /// A rehearsal echo (for this plant incarnation).
    Rehearsal,
    /// Late, rejected (counted).
    Ignored,
}

/// How waiting for a torque ended.
#[derive(Debug, Clone, Copy)]
enum Waited {
    /// The torque of this cycle and its receive time.
    Got(TorqueSample, u64),
    /// The deadline passed.
    Missed,
    /// SIGINT/SIGTERM arrived.
    Stop,
}

/// How a cycle ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CycleEnd {
    /// The cycle completed; `next` is the next cycle to run (the cycle + 1, or further after
    /// a stall: the periods in between were skipped, see the module docs).
    Done {
        /// The next cycle number.
        next: u64,
    },
    /// SIGINT/SIGTERM arrived; stop the loop.
    Stop,
}

/// The plant's histograms (ns, CLOCK_MONOTONIC).
#[derive(Debug)]
pub struct PlantHists {
    /// Actual wake-up − scheduled absolute wake-up.
    pub wake_lateness: Hist,
    /// |interval between consecutive wake-ups − P|.
    pub period_jitter: Hist,
    /// Plant's receive time − controller's publish stamp.
    pub torque_latency: Hist,
    /// Plant's receive time of torque k − its publish time of state k.
    pub round_trip: Hist,
}

impl PlantHists {
    /// All four, mutable (for ticking and closing the interval logs).
    fn all_mut(&mut self) -> [&mut Hist; 4] {
        [
            &mut self.wake_lateness,
            &mut self.period_jitter,
            &mut self.torque_latency,
            &mut self.round_trip,
        ]
    }
}

/// The plant's real-time loop. Everything is allocated in [`PlantLoop::new`]; a cycle
/// allocates nothing of its own, prints nothing and does no file I/O.
#[derive(Debug)]
pub struct PlantLoop {
    cfg: PlantConfig,
    ports: PlantPorts,
    plant: Plant,
    /// Histograms.
    pub hists: PlantHists,
    /// Counters.
    pub counters: PlantCounters,
    /// Trace, preallocated to `capacity`.
    pub trace: Vec<TraceRow>,
    progress: Arc<Progress>,
    t0: u64,
    prev_wake: Option<u64>,
    last_r: f64,
    /// The controller being served: (incarnation, next expected torque seq, the watch's count
    /// of ended controller processes when it started).
    ctrl: Option<(u64, u64, u64)>,
    peer: Option<Arc<runtime::liveness::PeerEvents>>,
    /// The supervisor (pure, [`common::supervision::Supervisor`]): the loss decision, the
    /// safe state, takeovers and the clamp.
    sup: Supervisor,
    /// Supervision events of the run (preallocated to [`MAX_EVENTS`]).
    pub events: Vec<SupervisorEvent>,
    ring: Arc<EventRing>,
}

impl PlantLoop {
    /// Prepares the loop (allocates the trace and the histograms). `ports` must already exist.
    pub fn new(
        cfg: PlantConfig,
        ports: PlantPorts,
        progress: Arc<Progress>,
        ring: Arc<EventRing>,
    ) -> Result<Self> {
        let cap = cfg.capacity;
        let mut trace = Vec::with_capacity(cap);
        // touch the trace memory now so the loop never page-faults on it
        trace.resize(cap, TraceRow::default());
        trace.clear();
        let p = cfg.period_ns;
        let [wake, jitter, torque, round_trip] = HIST_NAMES;
        let hists = PlantHists {
            wake_lateness: Hist::for_run(wake, cap, p)?,
            period_jitter: Hist::for_run(jitter, cap, p)?,
            torque_latency: Hist::for_run(torque, cap, p)?,
            round_trip: Hist::for_run(round_trip, cap, p)?,
        };
        let plant = Plant::new(cfg.plant, cfg.kind, cfg.x0);
        let sup = Supervisor::new(
            SupervisorConfig {
                period_ns: p,
                loss_ns: cfg.controller_loss_ns,
                on_miss: match cfg.safe_torque {
                    SafeTorque::Hold => MissPolicy::Hold,
                    SafeTorque::Zero => MissPolicy::Zero,
                },
                on_loss: match cfg.on_loss {
                    OnLoss::Zero => LossPolicy::Zero,
                    OnLoss::Hold => LossPolicy::Hold,
                    OnLoss::Ramp => LossPolicy::Ramp,
                },
                ramp_ns: cfg.ramp_ns,
                torque_limit: cfg.torque_limit,
            },
            0,
        );
        Ok(Self {
            cfg,
            ports,
            plant,
            hists,
            counters: PlantCounters::default(),
            trace,
            progress,
            t0: 0,
            prev_wake: None,
            last_r: 0.0,
            ctrl: None,
            peer: None,
            sup,
            events: Vec::with_capacity(MAX_EVENTS),
            ring,
        })
    }

    /// The ports (e.g. to wait for the peer before starting).
    pub fn ports(&self) -> &PlantPorts {
        &self.ports
    }

    /// Fixes the absolute start time t0 (cycle k is due at t0 + k·P).
    pub fn start_at(&mut self, t0_ns: u64) -> Result<()> {
        self.t0 = t0_ns;
        self.sup.start_at(t0_ns);
        Ok(self.ports.prepare_publish()?)
    }

    /// Gives the loop the controller's liveness counters ([`runtime::liveness::PeerWatch`]).
    pub fn watch_controller(&mut self, events: Arc<runtime::liveness::PeerEvents>) {
        self.peer = Some(events);
    }

    /// True while the controller is lost (the run ends with exit status 3 if it still is).
    pub fn controller_lost(&self) -> bool {
        self.sup.is_lost()
    }

    /// What the supervisor counted (takeover steps, loss detection times, …).
    pub fn supervisor_counts(&self) -> common::supervision::SupervisorCounts {
        self.sup.counts
    }

    fn event(&mut self, e: SupervisorEvent) {
        self.ring.push(raw_event(&e));
        if self.events.len() < self.events.capacity() {
            self.events.push(e);
        } else {
            self.counters.events_dropped += 1;
        }
    }

    #[inline]
    fn reject(&mut self, r: Rejection) {
        self.counters.rejected.add(r);
        self.counters.rejected_samples += 1;
    }

    /// Runs cycles until `cycles` are done (0: forever) or a termination request.
    /// Returns true if it stopped on a signal.
    pub fn run(&mut self) -> Result<bool> {
        let mut k = 0u64;
        while self.cfg.cycles == 0 || k < self.cfg.cycles {
            if k > 0 && k == self.cfg.fail_at_cycle {
                anyhow::bail!("injected loop error at cycle {k} (--inject-loop-error-at)");
            }
            runtime::seccomp::selftest_point(k);
            match self.cycle(k)? {
                CycleEnd::Stop => return Ok(true),
                CycleEnd::Done { next } => k = next,
            }
        }
        Ok(false)
    }

    /// Finishes the histograms' interval logs; call after the loop.
    pub fn close(&mut self) {
        let now = now_ns();
        for h in self.hists.all_mut() {
            h.close_interval(now);
        }
    }

    /// The histograms in report order.
    pub fn hist_list(&self) -> [&Hist; 4] {
        [
            &self.hists.wake_lateness,
            &self.hists.period_jitter,
            &self.hists.torque_latency,
            &self.hists.round_trip,
        ]
    }

    /// The configuration.
    pub fn config(&self) -> &PlantConfig {
        &self.cfg
    }
}

/// How often the plant repeats its hello (a rehearsal of cycle 0) to a controller behind a
/// bridge ([`PlantLoop`]'s `wait_for_peer`).
pub const HELLO_INTERVAL: Duration = Duration::from_millis(20);

impl runtime::lifecycle::RtLoop for PlantLoop {
    type End = bool;

    /// The controller's ports, and, when no controller node is alive in this domain on this
    /// host, its answer: through a bridge (iceoryx2's zenoh tunnel, docs/TWO_HOSTS.md) the
    /// ports the services count are the bridge's, which exist before (and without) a
    /// controller at the other end, so the plant sends a rehearsal of cycle 0 every
    /// [`HELLO_INTERVAL`] until one is echoed for this incarnation.
    fn wait_for_peer(&self, timeout: Duration, stop: &dyn Fn() -> bool) -> Result<bool> {
        let start = std::time::Instant::now();
        if !self.ports.wait_for_peer(timeout, stop)? {
            return Ok(false);
        }
        let local = runtime::transport::live_nodes(self.ports.domain())?
            .iter()
            .any(|(name, _)| name == "controller");
        if local {
            return Ok(true);
        }
        loop {
            self.ports.publish_state(&self.rehearsal_state(0))?;
            let until = now_ns() + HELLO_INTERVAL.as_nanos() as u64;
            while now_ns() < until {
                while let Some(t) = self.ports.try_recv_torque()? {
                    if t.is_rehearsal() && t.session == self.cfg.incarnation {
                        return Ok(true);
                    }
                }
                let left = Duration::from_nanos(until.saturating_sub(now_ns()));
                self.ports.wait_torque_event(left)?;
                if stop() || self.ports.termination_requested() {
                    return Ok(false);
                }
            }
            if start.elapsed() >= timeout {
                return Ok(false);
            }
        }
    }

    fn watch_peer(&mut self, events: Arc<runtime::liveness::PeerEvents>) {
        self.watch_controller(events);
    }

    fn warm_up(&mut self) -> Result<()> {
        Ok(self.ports.warm_up()?)
    }

    /// `Ok(true)`: it stopped on a signal.
    fn run(&mut self) -> Result<bool> {
        PlantLoop::run(self)
    }

    fn close(&mut self) {
        PlantLoop::close(self);
    }
}
