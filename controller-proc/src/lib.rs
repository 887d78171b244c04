//! The controller process's real-time loop ([`ControllerLoop`]): wait for state k, step the
//! control law, publish torque k.
//!
//! # Wake-up modes ([`WakeMode`])
//! - `event`: block on the state event (an iceoryx2 notification through the kernel: one
//!   blocking wake-up, ~40 µs here, per sample).
//! - `spin`: poll the subscriber without pause (lowest latency, one full CPU).
//! - `hybrid` (default): the plant publishes every period, so the next sample is due at
//!   (last sample's publish stamp + P). Sleep until `hybrid_margin` before that instant
//!   (`clock_nanosleep`, absolute), then poll for at most `margin + spin_limit`; if nothing came,
//!   fall back to blocking on the event. The first sample is awaited by blocking.
//!
//! # Measured per sample (CLOCK_MONOTONIC, ns)
//! - *state latency* = receive time − the plant's publish stamp in the sample;
//! - *compute time* = time inside the law's `step` (two timestamps around it: it includes one
//!   timestamp's cost, reported beside it as the timer overhead).
//!
//! # Sessions
//! Every state sample carries the plant process's random *incarnation*. The controller serves
//! one plant incarnation at a time, a *session*: sequence numbers are tracked, and lost samples
//! counted, within it. A sample of another incarnation starts a new session only once the
//! session's plant is known to have ended (its process death or exit, seen by
//! [`runtime::liveness::PeerWatch`]) or has been silent for [`SESSION_SILENCE_PERIODS`]
//! periods (at least 1 s); otherwise it is rejected as foreign. A new session that joins a plant
//! already running (its first sample has seq > 0 or a non-zero applied torque) *resumes* the
//! law from that measurement and torque ([`ControlLaw::resume`]) instead of starting from
//! rest, so the takeover does not kick the pendulum. Within a session, a state flagged
//! [`common::wire::FLAG_CONTROLLER_LOST`] (the plant declared this controller lost, after a
//! link cut or a stall longer than its loss time, and applies its safe state) resumes the law
//! the same way (`loss_resumes`): coming back is a takeover too. A shorter gap (a few missed
//! deadlines, under the loss time) does not: the law keeps its past and corrects the error
//! that built up.
//!
//! # Plant stalls
//! A plant that stalled for a period or more re-phases to its schedule and skips the periods
//! that passed; its first state after that says how many
//! ([`common::wire::StateSample::skipped_periods`]). The controller counts the stall
//! (`plant_stalls`) and the periods (`plant_skipped_periods`), and does not count their
//! sequence numbers as lost samples. Its law never saw the skipped periods (the plant held its
//! torque through them), so the next answer resumes the law from the state and the held torque,
//! as after a loss (not counted in `loss_resumes`).
//!
//! # Which samples are used
//! After any stall the queue is drained and only the newest state is answered; the skipped
//! ones are counted (`stale_skipped`). A state older than or equal to the last answered one of
//! the session, one whose sequence number is further ahead than the time since the last one
//! allows, one stamped in the future, or malformed, is rejected and counted by reason
//! ([`common::wire::RejectionCounts`]).
//!
//! A sample from a plant with another model, w0 or period than this controller's design is a
//! configuration error: the controller sends the plant a refusal ([`FLAG_REFUSAL`]) saying
//! why, and the loop stops with [`ControllerError::Mismatch`].

mod answer;
pub mod cli;
mod peer;
mod wait;

use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

use anyhow::Result;
use common::wire::{
    FLAG_CONTROLLER_LOST, FLAG_QP_LIMIT_HIT, FLAG_REFUSAL, Refusal, Rejection, STAMP_SLACK_NS,
    StateSample, TorqueSample,
};
use common::{ControlLaw, ModelKind, Scenario};
use runtime::clock::{SleepOutcome, now_ns, sleep_until_ns};
use runtime::hist::Hist;
use runtime::liveness::PeerEvents;
use runtime::transport::ControllerPorts;

/// A session whose plant has sent nothing for this many periods (and at least 1 s) may be
/// replaced by a new plant incarnation even if its process was not seen to end.
pub const SESSION_SILENCE_PERIODS: u64 = 10;

/// Sequence numbers a session may advance beyond what the elapsed time explains (the plant
/// publishes exactly one state per period; the subscriber buffer holds 128 samples).
pub const SEQ_SLACK: u64 = runtime::transport::BUFFER as u64 + 2;

/// How the controller waits for the next state sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum WakeMode {
    /// Block on the iceoryx2 state event.
    Event,
    /// Busy-poll the subscriber.
    Spin,
    /// Sleep until shortly before the sample is due, then poll; fall back to blocking.
    Hybrid,
}

impl WakeMode {
    /// CLI name.
    pub fn name(self) -> &'static str {
        match self {
            WakeMode::Event => "event",
            WakeMode::Spin => "spin",
            WakeMode::Hybrid => "hybrid",
        }
    }
}

/// A fatal run-time error of the loop.
#[derive(Debug, thiserror::Error)]
pub enum ControllerError {
    /// The plant does not run the model this controller was designed for.
    #[error(
        "the plant runs model {plant_model} (w0 = {plant_w0}, period {plant_period_ns} ns) but this \
         controller was designed for {model} (w0 = {w0}, period {period_ns} ns): start both with \
         the same --model, --omega0 and --period-ms"
    )]
    Mismatch {
        /// The first thing that differs (sent to the plant).
        reason: Refusal,
        /// Plant's model name.
        plant_model: String,
        /// Plant's w0.
        plant_w0: f64,
        /// Plant's period.
        plant_period_ns: u64,
        /// Our model.
        model: String,
        /// Our w0.
        w0: f64,
        /// Our period.
        period_ns: u64,
    },
}

/// What the loop needs, validated by the caller.
#[derive(Debug, Clone)]
pub struct ControllerConfig {
    /// The model the law was designed for.
    pub model: ModelKind,
    /// Its w0.
    pub omega0: f64,
    /// The period P = Ts, ns.
    pub period_ns: u64,
    /// Reference trajectory.
    pub scenario: Scenario,
    /// Samples to answer (0: until the plant leaves or SIGINT/SIGTERM).
    pub cycles: u64,
    /// Wake-up mode.
    pub wake: WakeMode,
    /// Hybrid: wake this long before the sample is due, ns.
    pub hybrid_margin_ns: u64,
    /// Hybrid: poll at most this long past the due time before blocking, ns.
    pub spin_limit_ns: u64,
    /// Values kept for the interval logs.
    pub capacity: usize,
    /// This process's incarnation ([`runtime::liveness::new_incarnation`]).
    pub incarnation: u64,
    /// How long to wait for a restarted plant after the session's plant died, ns; then stop.
    /// For a plant on another host (never seen in this host's node registry), the silence
    /// after which it is taken as gone ([`RunEnd::PlantSilent`]).
    pub rejoin_timeout_ns: u64,
    /// Rehearse the law on the plant's rehearsal samples ([`ControlLaw::rehearse`]): the same
    /// computation as the coming step, state untouched, to warm caches and TLB. Skipped when
    /// the previous step took more than a quarter of the time left until the next sample.
    pub law_rehearsal: bool,
    /// Fault injection for the tests only: the law's torque for the state of this sequence
    /// number is replaced by NaN, to exercise the refusal of non-finite torques. Set only from
    /// the environment variable [`FAULT_NONFINITE_TORQUE_ENV`] (no flag: a user cannot reach it
    /// by accident).
    pub fault_nonfinite_at: Option<u64>,
}

/// Names of the controller's histograms (their `.hgrm`/`.hlog` files): state latency, compute
/// time, QP sweeps per sample.
pub const HIST_NAMES: [&str; 3] = ["state_latency_ns", "compute_ns", "qp_sweeps"];

/// The environment variable that sets [`ControllerConfig::fault_nonfinite_at`] (a state
/// sequence number), read once before the loop.
pub const FAULT_NONFINITE_TORQUE_ENV: &str = "PENDULUM_RT_FAULT_NONFINITE_TORQUE_AT";

pub use runtime::report::ControllerCounters;

/// How waiting for a sample ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CycleEnd {
    /// A sample was answered.
    Done,
    /// SIGINT/SIGTERM, or the plant left: stop.
    Stop,
}

/// The controller's histograms.
#[derive(Debug)]
pub struct ControllerHists {
    /// Receive time − plant's publish stamp (ns).
    pub state_latency: Hist,
    /// Time inside the law's step (ns).
    pub compute: Hist,
    /// Hildreth sweeps per sample (a count, not ns; `cgpc` only).
    pub qp_sweeps: Hist,
}

impl ControllerHists {
    /// All three, mutable (for reserving, ticking and closing the interval logs).
    fn all_mut(&mut self) -> [&mut Hist; 3] {
        [
            &mut self.state_latency,
            &mut self.compute,
            &mut self.qp_sweeps,
        ]
    }
}

/// The controller's real-time loop; all memory is allocated in [`ControllerLoop::new`].
#[derive(Debug)]
pub struct ControllerLoop {
    cfg: ControllerConfig,
    ports: ControllerPorts,
    law: Box<dyn ControlLaw>,
    /// Histograms.
    pub hists: ControllerHists,
    /// Counters.
    pub counters: ControllerCounters,
    ts: f64,
    session: Option<Session>,
    last_publish_ns: Option<u64>,
    last_compute_ns: Option<u64>,
    peer_seen: bool,
    plant: Option<Arc<PeerEvents>>,
    deaths_seen: u64,
    leaves_seen: u64,
    replaced_seen: u64,
    /// When the session's plant was found dead (waiting for a restart), ns.
    died_at: Option<u64>,
    end: RunEnd,
    /// Sequence number of the first sample of the current session.
    pub session_first_seq: u64,
    /// States of the session skipped as stale since the last answer.
    skipped_since_answer: u64,
    /// A state of the session said the plant skipped periods (a stall) since the last
    /// answer: the next answer resumes the law.
    stall_since_answer: bool,
}

/// The plant incarnation being served.
#[derive(Debug, Clone, Copy)]
struct Session {
    plant: u64,
    last_seq: u64,
    last_recv_ns: u64,
    /// The watch's count of ended plant processes when the session started.
    ends_at_start: u64,
}

/// Why [`ControllerLoop::run`] returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunEnd {
    /// `cycles` samples were answered.
    Done,
    /// SIGINT/SIGTERM.
    Signal,
    /// The plant left the domain cleanly.
    PlantLeft,
    /// The plant died and no new plant came within the rejoin timeout.
    PlantDied,
    /// A plant on another host (no plant node was ever seen on this one: its samples came
    /// through a bridge) sent nothing for the rejoin timeout: the bridge's publisher stays,
    /// so silence is the only sign that it left or that its link is gone.
    PlantSilent,
}

impl ControllerLoop {
    /// Prepares the loop around a built law and open ports.
    pub fn new(
        cfg: ControllerConfig,
        ports: ControllerPorts,
        law: Box<dyn ControlLaw>,
    ) -> Result<Self> {
        let cap = cfg.capacity;
        let p = cfg.period_ns;
        let hists = ControllerHists {
            state_latency: Hist::for_run(HIST_NAMES[0], cap, p)?,
            compute: Hist::for_run(HIST_NAMES[1], cap, p)?,
            qp_sweeps: Hist::for_run(HIST_NAMES[2], cap, p)?,
        };
        let ts = cfg.period_ns as f64 / 1e9;
        ports.prepare_publish()?;
        Ok(Self {
            cfg,
            ports,
            law,
            hists,
            counters: ControllerCounters::default(),
            ts,
            session: None,
            last_publish_ns: None,
            last_compute_ns: None,
            peer_seen: false,
            plant: None,
            deaths_seen: 0,
            leaves_seen: 0,
            replaced_seen: 0,
            died_at: None,
            end: RunEnd::Done,
            session_first_seq: 0,
            skipped_since_answer: 0,
            stall_since_answer: false,
        })
    }

    /// The ports.
    pub fn ports(&self) -> &ControllerPorts {
        &self.ports
    }

    /// Answers samples until `cycles` are done, the plant leaves or dies for good, or a
    /// termination request.
    pub fn run(&mut self) -> Result<RunEnd> {
        while self.cfg.cycles == 0 || self.counters.cycles < self.cfg.cycles {
            runtime::seccomp::selftest_point(self.counters.cycles);
            if self.cycle()? == CycleEnd::Stop {
                if self.ports.termination_requested() {
                    self.end = RunEnd::Signal;
                }
                return Ok(self.end);
            }
        }
        Ok(RunEnd::Done)
    }

    /// Checks a real state sample against the session (nothing is committed): `Ok(true)` if it
    /// starts a new session, `Ok(false)` if it continues the current one.
    fn admit(&self, s: &StateSample, recv: u64) -> Result<bool, Rejection> {
        s.validate()?;
        if s.publish_ns > recv.saturating_add(STAMP_SLACK_NS) {
            return Err(Rejection::FutureStamp);
        }
        if s.incarnation == 0 {
            return Err(Rejection::Incarnation);
        }
        let Some(sess) = self.session else {
            return Ok(true);
        };
        if sess.plant == s.incarnation {
            if s.seq <= sess.last_seq {
                return Err(Rejection::OutOfOrder);
            }
            let elapsed = recv.saturating_sub(sess.last_recv_ns);
            let allowed = elapsed / self.cfg.period_ns.max(1) + SEQ_SLACK;
            if s.seq - sess.last_seq > allowed {
                return Err(Rejection::SequenceJump);
            }
            return Ok(false);
        }
        let ended = self
            .plant
            .as_ref()
            .is_some_and(|p| p.ends() != sess.ends_at_start);
        let silence = (SESSION_SILENCE_PERIODS * self.cfg.period_ns).max(1_000_000_000);
        if ended || recv.saturating_sub(sess.last_recv_ns) >= silence {
            Ok(true)
        } else {
            Err(Rejection::Incarnation)
        }
    }

    #[inline]
    fn reject(&mut self, r: Rejection) {
        self.counters.rejected.add(r);
        self.counters.rejected_samples += 1;
    }

    /// Waits for state samples and answers the newest valid one (see the module docs).
    pub fn cycle(&mut self) -> Result<CycleEnd> {
        loop {
            let Some(first) = self.next_state()? else {
                return Ok(CycleEnd::Stop);
            };
            // drain the queue: the newest real state and the newest rehearsal win
            let mut real: Option<(StateSample, u64, bool)> = None;
            let mut reh: Option<StateSample> = None;
            let mut item = Some(first);
            while let Some((s, recv)) = item {
                if s.is_rehearsal() {
                    if s.validate().is_ok() && reh.is_none_or(|r| s.seq >= r.seq) {
                        reh = Some(s);
                    }
                } else {
                    match self.admit(&s, recv) {
                        Ok(new) => {
                            if s.skipped_periods > 0 {
                                // the plant stalled and re-phased: the periods it skipped were
                                // never published
                                self.counters.plant_stalls += 1;
                                self.counters.plant_skipped_periods += u64::from(s.skipped_periods);
                            }
                            if !new && let Some(sess) = &mut self.session {
                                self.stall_since_answer |= s.skipped_periods > 0;
                                // seen: gaps are lost (less the periods the plant skipped),
                                // the state is the session's newest
                                let gap = s.seq - sess.last_seq - 1;
                                self.counters.lost_samples +=
                                    gap - gap.min(u64::from(s.skipped_periods));
                                sess.last_seq = s.seq;
                                sess.last_recv_ns = recv;
                            }
                            let newer = real.is_none_or(|(p, _, _)| {
                                p.incarnation != s.incarnation || s.seq > p.seq
                            });
                            if !newer {
                                self.reject(Rejection::OutOfOrder);
                            } else if let Some((old, _, _)) = real.replace((s, recv, new)) {
                                self.counters.stale_skipped += 1;
                                if old.incarnation == s.incarnation {
                                    self.skipped_since_answer += 1;
                                }
                            }
                        }
                        Err(r) => self.reject(r),
                    }
                }
                item = self.ports.try_recv_state()?.map(|s| (s, now_ns()));
            }
            match (real, reh) {
                (Some((s, _, _)), Some(h)) if h.incarnation == s.incarnation && h.seq > s.seq => {
                    // the plant has moved on to the next cycle: its state is stale
                    self.counters.stale_skipped += 1;
                    self.skipped_since_answer += 1;
                    self.echo_rehearsal(&h)?;
                }
                (Some((s, recv, new)), _) => {
                    self.answer(&s, recv, new)?;
                    return Ok(CycleEnd::Done);
                }
                (None, Some(h)) => self.echo_rehearsal(&h)?,
                (None, None) => {}
            }
        }
    }

    /// Finishes the interval logs; call after the loop.
    pub fn close(&mut self) {
        let now = now_ns();
        for h in self.hists.all_mut() {
            h.close_interval(now);
        }
    }

    /// The law's name.
    pub fn law_name(&self) -> &'static str {
        self.law.kind().name()
    }

    /// The configuration.
    pub fn config(&self) -> &ControllerConfig {
        &self.cfg
    }
}

impl runtime::lifecycle::RtLoop for ControllerLoop {
    type End = RunEnd;

    fn wait_for_peer(&self, timeout: Duration, stop: &dyn Fn() -> bool) -> Result<bool> {
        Ok(self.ports.wait_for_peer(timeout, stop)?)
    }

    fn watch_peer(&mut self, events: Arc<PeerEvents>) {
        self.watch_plant(events);
    }

    fn warm_up(&mut self) -> Result<()> {
        self.peer_seen();
        Ok(self.ports.warm_up()?)
    }

    fn run(&mut self) -> Result<RunEnd> {
        ControllerLoop::run(self)
    }

    fn close(&mut self) {
        ControllerLoop::close(self);
    }
}
