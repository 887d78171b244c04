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
//! A sample from a plant with another model, w0 or period than this controller's design is a
//! configuration error: the loop stops with [`ControllerError::Mismatch`].

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::Result;
use common::wire::{FLAG_QP_LIMIT_HIT, StateSample, TorqueSample, WIRE_VERSION};
use common::{ControlLaw, ModelKind, Scenario};
use runtime::clock::{SleepOutcome, now_ns, sleep_until_ns};
use runtime::hist::Hist;
use runtime::transport::ControllerPorts;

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
    /// Rehearse the law on the plant's rehearsal samples ([`ControlLaw::rehearse`]): the same
    /// computation as the coming step, state untouched, to warm caches and TLB. Skipped when
    /// the previous step took more than a quarter of the time left until the next sample.
    pub law_rehearsal: bool,
}

/// Counters of a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ControllerCounters {
    /// Samples answered.
    pub cycles: u64,
    /// State sequence numbers never received (gaps).
    pub lost_samples: u64,
    /// State samples refused (layout version, non-finite, duplicate or out of order).
    pub rejected_samples: u64,
    /// Hybrid wake-ups that fell back to blocking.
    pub hybrid_fallbacks: u64,
    /// Samples on which the QP hit its iteration limit.
    pub qp_limit_hits: u64,
    /// Rehearsals answered.
    pub rehearsals: u64,
    /// Rehearsals on which the law was rehearsed.
    pub law_rehearsals: u64,
    /// Rehearsals on which the law was not rehearsed because its previous step took more
    /// than a quarter of the time left until the next sample.
    pub law_rehearsals_skipped: u64,
}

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
    last_seq: Option<u64>,
    last_publish_ns: Option<u64>,
    last_compute_ns: Option<u64>,
    peer_seen: bool,
    plant_dead: Option<Arc<AtomicBool>>,
}

impl ControllerLoop {
    /// Prepares the loop around a built law and open ports.
    pub fn new(
        cfg: ControllerConfig,
        ports: ControllerPorts,
        law: Box<dyn ControlLaw>,
    ) -> Result<Self> {
        let cap = cfg.capacity;
        let intervals = ((cap as u64).saturating_mul(cfg.period_ns) / 1_000_000_000 + 4) as usize;
        let mut hists = ControllerHists {
            state_latency: Hist::new("state_latency_ns", cap)?,
            compute: Hist::new("compute_ns", cap)?,
            qp_sweeps: Hist::new("qp_sweeps", cap)?,
        };
        for h in [
            &mut hists.state_latency,
            &mut hists.compute,
            &mut hists.qp_sweeps,
        ] {
            h.reserve_intervals(intervals);
        }
        let ts = cfg.period_ns as f64 / 1e9;
        ports.prepare_publish()?;
        Ok(Self {
            cfg,
            ports,
            law,
            hists,
            counters: ControllerCounters::default(),
            ts,
            last_seq: None,
            last_publish_ns: None,
            last_compute_ns: None,
            peer_seen: false,
            plant_dead: None,
        })
    }

    /// The ports.
    pub fn ports(&self) -> &ControllerPorts {
        &self.ports
    }

    /// Answers samples until `cycles` are done, the plant leaves, or a termination request.
    /// Returns true if it stopped on a signal.
    pub fn run(&mut self) -> Result<bool> {
        while self.cfg.cycles == 0 || self.counters.cycles < self.cfg.cycles {
            if self.cycle()? == CycleEnd::Stop {
                return Ok(self.ports.termination_requested());
            }
        }
        Ok(false)
    }

    /// Waits for one valid state sample and answers it.
    pub fn cycle(&mut self) -> Result<CycleEnd> {
        loop {
            let Some((s, recv)) = self.next_state()? else {
                return Ok(CycleEnd::Stop);
            };
            if s.is_rehearsal() {
                self.echo_rehearsal(&s)?;
                continue;
            }
            if s.validate().is_err() {
                self.counters.rejected_samples += 1;
                continue;
            }
            if let Some(last) = self.last_seq
                && s.seq <= last
            {
                self.counters.rejected_samples += 1;
                continue;
            }
            self.check_plant(&s)?;
            let expected = self.last_seq.map_or(0, |l| l + 1);
            self.counters.lost_samples += s.seq.saturating_sub(expected);
            self.last_seq = Some(s.seq);
            self.last_publish_ns = Some(s.publish_ns);

            let m = self.measurement(&s);
            let t0 = now_ns();
            let a = self.law.step(&m);
            let t1 = now_ns();
            let r = m.r;
            let compute = t1.saturating_sub(t0);
            let torque = TorqueSample {
                seq: s.seq,
                state_recv_ns: recv,
                publish_ns: now_ns(),
                compute_ns: compute,
                u: a.u,
                r,
                du: a.du,
                qp_sweeps: a.qp_sweeps,
                flags: if a.qp_limit_hit { FLAG_QP_LIMIT_HIT } else { 0 },
                layout_version: WIRE_VERSION,
                _reserved: 0,
            };
            self.ports.publish_torque(&torque)?;
            // bookkeeping after the torque is out: it is not on the round trip
            self.hists
                .state_latency
                .record(recv.saturating_sub(s.publish_ns));
            self.last_compute_ns = Some(compute);
            // loan the next torque sample now, while idle
            self.ports.prepare_publish()?;
            self.hists.compute.record(compute);
            self.hists.qp_sweeps.record(u64::from(a.qp_sweeps));
            if a.qp_limit_hit {
                self.counters.qp_limit_hits += 1;
            }
            self.counters.cycles += 1;
            let now = now_ns();
            for h in [
                &mut self.hists.state_latency,
                &mut self.hists.compute,
                &mut self.hists.qp_sweeps,
            ] {
                h.tick(now);
            }
            return Ok(CycleEnd::Done);
        }
    }

    /// Answers a rehearsal at once (see `FLAG_REHEARSAL`), then rehearses the law on it
    /// ([`ControlLaw::rehearse`]: state untouched) when [`ControllerConfig::law_rehearsal`] is on
    /// and the previous step took at most a quarter of the time left until the next sample
    /// (so that a slow law, e.g. a large constrained QP, never delays the real sample).
    fn echo_rehearsal(&mut self, s: &StateSample) -> Result<()> {
        let t = TorqueSample {
            seq: s.seq,
            state_recv_ns: now_ns(),
            publish_ns: now_ns(),
            compute_ns: 0,
            u: 0.0,
            r: 0.0,
            du: 0.0,
            qp_sweeps: 0,
            flags: common::wire::FLAG_REHEARSAL,
            layout_version: WIRE_VERSION,
            _reserved: 0,
        };
        self.ports.publish_torque(&t)?;
        self.ports.prepare_publish()?;
        self.counters.rehearsals += 1;
        if self.cfg.law_rehearsal {
            let fits = match (self.last_publish_ns, self.last_compute_ns) {
                (Some(last), Some(c)) => {
                    let due = last.saturating_add(self.cfg.period_ns);
                    now_ns().saturating_add(c.saturating_mul(4)) <= due
                }
                _ => false,
            };
            if fits {
                let m = self.measurement(s);
                self.law.rehearse(&m);
                self.counters.law_rehearsals += 1;
            } else {
                self.counters.law_rehearsals_skipped += 1;
            }
        }
        Ok(())
    }

    /// What the law sees for state sample `s` (the reference at the sample's time, as the
    /// offline simulator computes it).
    #[inline]
    fn measurement(&self, s: &StateSample) -> common::Measurement {
        common::sim::measurement(
            &self.cfg.scenario,
            s.seq,
            self.ts,
            [s.theta, s.theta_dot],
            s.y,
        )
    }

    fn check_plant(&self, s: &StateSample) -> Result<(), ControllerError> {
        let ok = s.model == self.cfg.model.code()
            && s.period_ns == self.cfg.period_ns
            && s.omega0 == self.cfg.omega0;
        if ok {
            return Ok(());
        }
        Err(ControllerError::Mismatch {
            plant_model: ModelKind::from_code(s.model)
                .map_or_else(|| format!("#{}", s.model), |m| m.name().to_string()),
            plant_w0: s.omega0,
            plant_period_ns: s.period_ns,
            model: self.cfg.model.name().to_string(),
            w0: self.cfg.omega0,
            period_ns: self.cfg.period_ns,
        })
    }

    /// The next state sample and its receive time; `None` to stop.
    fn next_state(&mut self) -> Result<Option<(StateSample, u64)>> {
        if let Some(s) = self.ports.try_recv_state()? {
            return Ok(Some((s, now_ns())));
        }
        match self.cfg.wake {
            WakeMode::Spin => self.poll_until(u64::MAX),
            WakeMode::Event => self.block(),
            WakeMode::Hybrid => {
                let Some(last) = self.last_publish_ns else {
                    return self.block();
                };
                let due = last + self.cfg.period_ns;
                let wake_at = due.saturating_sub(self.cfg.hybrid_margin_ns);
                // (after a rehearsal echo the wake-up is usually already due: no system call)
                while now_ns() < wake_at && sleep_until_ns(wake_at) == SleepOutcome::Interrupted {
                    if self.ports.termination_requested() {
                        return Ok(None);
                    }
                }
                if let Some(got) = self.poll_until(due + self.cfg.spin_limit_ns)? {
                    return Ok(Some(got));
                }
                if self.ports.termination_requested() {
                    return Ok(None);
                }
                self.counters.hybrid_fallbacks += 1;
                self.block()
            }
        }
    }

    /// Polls until a sample arrives or `until` (CLOCK_MONOTONIC ns) passes.
    fn poll_until(&mut self, until: u64) -> Result<Option<(StateSample, u64)>> {
        let mut n = 0u32;
        loop {
            if let Some(s) = self.ports.try_recv_state()? {
                return Ok(Some((s, now_ns())));
            }
            n = n.wrapping_add(1);
            if n % 4096 == 0 {
                if self.ports.termination_requested() || self.plant_gone() {
                    return Ok(None);
                }
                if now_ns() >= until {
                    return Ok(None);
                }
            }
            std::hint::spin_loop();
        }
    }

    /// Blocks on the state event until a sample arrives, the plant leaves, or a signal.
    fn block(&mut self) -> Result<Option<(StateSample, u64)>> {
        loop {
            if let Some(s) = self.ports.try_recv_state()? {
                return Ok(Some((s, now_ns())));
            }
            if self.ports.termination_requested() || self.plant_gone() {
                return Ok(None);
            }
            self.ports.wait_state_event(Duration::from_millis(50))?;
        }
    }

    /// Stops the loop when `flag` becomes true: the flag of a [`runtime::transport::PeerWatch`]
    /// that looks for the plant's dead node (a plant killed or crashed leaves its ports
    /// registered, so `peer_connected` alone cannot tell).
    pub fn watch_plant(&mut self, flag: Arc<AtomicBool>) {
        self.plant_dead = Some(flag);
    }

    /// True once the plant's process was found dead ([`ControllerLoop::watch_plant`]).
    pub fn plant_died(&self) -> bool {
        self.plant_dead
            .as_ref()
            .is_some_and(|f| f.load(Ordering::Relaxed))
    }

    /// True once the plant, after having been connected, has disconnected or died.
    fn plant_gone(&mut self) -> bool {
        if self.plant_died() {
            return true;
        }
        let connected = self.ports.peer_connected();
        if connected {
            self.peer_seen = true;
        }
        self.peer_seen && !connected
    }

    /// Marks the plant as seen (call after `wait_for_peer` succeeded).
    pub fn peer_seen(&mut self) {
        self.peer_seen = true;
    }

    /// Finishes the interval logs; call after the loop.
    pub fn close(&mut self) {
        let now = now_ns();
        for h in [
            &mut self.hists.state_latency,
            &mut self.hists.compute,
            &mut self.hists.qp_sweeps,
        ] {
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
