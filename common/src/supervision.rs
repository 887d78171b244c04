//! What the plant's supervisor reports: why a controller was declared lost and the events of
//! a run (docs/SUPERVISION.md). Plain data, kept in `plant.json`.

use serde::{Deserialize, Serialize};

/// Why the controller was declared lost.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(rename_all = "kebab-case")]
pub enum LossCause {
    /// No accepted torque for the loss time.
    Timeout,
    /// Its torque publisher is gone (it exited, or died and was cleaned up).
    Gone,
    /// It refused this plant.
    Refused,
}

impl LossCause {
    /// The wire code (1 timeout, 2 gone, 3 refused).
    pub fn code(self) -> u64 {
        match self {
            LossCause::Timeout => 1,
            LossCause::Gone => 2,
            LossCause::Refused => 3,
        }
    }

    /// The cause of a wire code (1 timeout, 2 gone, 3 refused).
    pub fn from_code(c: u64) -> Option<Self> {
        match c {
            1 => Some(LossCause::Timeout),
            2 => Some(LossCause::Gone),
            3 => Some(LossCause::Refused),
            _ => None,
        }
    }

    /// In words.
    pub fn what(self) -> &'static str {
        match self {
            LossCause::Timeout => "no accepted torque for the loss time",
            LossCause::Gone => "its torque publisher is gone (it exited or was killed)",
            LossCause::Refused => "it refused this plant",
        }
    }
}

/// A supervision event, kept for the report and handed to the printer thread.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(tag = "event", rename_all = "kebab-case")]
pub enum SupervisorEvent {
    /// The controller was declared lost at cycle `k`.
    Loss {
        /// Cycle.
        k: u64,
        /// CLOCK_MONOTONIC time of the declaration, ns.
        t_ns: u64,
        /// Why.
        cause: LossCause,
        /// Time since the last accepted torque was received, ns.
        since_accept_ns: u64,
    },
    /// A controller took over at cycle `k`.
    Takeover {
        /// Cycle.
        k: u64,
        /// CLOCK_MONOTONIC time, ns.
        t_ns: u64,
        /// |first applied torque − torque applied in the cycle before|, N·m.
        step: f64,
        /// The controller's incarnation.
        incarnation: u64,
    },
    /// The controller refused this plant.
    Refusal {
        /// Cycle.
        k: u64,
        /// [`crate::wire::Refusal::code`].
        reason: u32,
        /// The controller's model code.
        model: u32,
        /// The controller's period, ns.
        period_ns: u64,
        /// The controller's w0.
        omega0: f64,
    },
}

/// What the plant applies when the controller's answer misses its deadline while the controller
/// is not (yet) lost (`--safe-torque`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MissPolicy {
    /// Keep applying the last torque that was applied.
    Hold,
    /// Apply zero torque.
    Zero,
}

/// The safe state once the controller is lost (`--on-loss`; IEC 61800-5-2 vocabulary).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LossPolicy {
    /// Zero torque at once (safe torque off, STO).
    Zero,
    /// Keep applying the torque applied when the loss was declared.
    Hold,
    /// That torque ramped linearly to zero over `ramp_ns`, then zero (safe stop 1, SS1).
    Ramp,
}

/// The supervisor's settings (docs/SUPERVISION.md).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SupervisorConfig {
    /// The plant's period, ns (the ramp's time is cycles × period).
    pub period_ns: u64,
    /// No accepted torque for this long (ns, on the plant's CLOCK_MONOTONIC): the controller is
    /// lost, declared at the next miss.
    pub loss_ns: u64,
    /// A miss while the controller is not lost.
    pub on_miss: MissPolicy,
    /// The safe state once it is lost.
    pub on_loss: LossPolicy,
    /// [`LossPolicy::Ramp`]: time to bring the torque to zero, ns.
    pub ramp_ns: u64,
    /// Every applied torque is clamped to ±this, N·m.
    pub torque_limit: f64,
}

/// What the supervisor counted over a run (copied into the plant's report).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SupervisorCounts {
    /// Losses declared.
    pub controller_losses: u64,
    /// Controllers that took over (after a loss, or replacing one whose process ended).
    pub takeovers: u64,
    /// Cycles spent in the safe state (the controller lost).
    pub safe_state_cycles: u64,
    /// Deadlines missed while the controller was not lost.
    pub deadline_misses: u64,
    /// Cycles that applied the miss policy's torque (one per deadline miss).
    pub safe_torque_cycles: u64,
    /// Accepted torques clamped to the limit.
    pub saturated_cycles: u64,
    /// Largest |first applied torque of a takeover − the torque applied before|, N·m.
    pub takeover_step_max: f64,
    /// Largest time from the last accepted torque to a loss declaration, ns.
    pub loss_detect_ns_max: u64,
}

/// What one cycle applies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Applied {
    /// The torque applied this cycle, N·m.
    pub u: f64,
    /// The torque applied the cycle before, N·m.
    pub prev_u: f64,
    /// A missed deadline (the controller not lost): trace.csv's `miss`.
    pub miss: bool,
    /// The controller is lost after this cycle's decision: trace.csv's `lost`.
    pub lost: bool,
    /// The accepted torque was clamped to the limit: trace.csv's `saturated`.
    pub saturated: bool,
    /// A loss or a takeover decided this cycle.
    pub event: Option<SupervisorEvent>,
}

/// The plant's supervisor, pure: it decides, cycle by cycle, the torque to apply from what
/// arrived (a torque, or nothing by the deadline) and the time, declares the controller lost,
/// applies the safe state, lets a new controller take over, and clamps every torque. No I/O,
/// no clock of its own (every time is an argument), no allocation: the plant's loop steps it
/// once per cycle (`plant-proc`'s `PlantLoop::cycle`), and the unit tests step it table by
/// table.
#[derive(Debug, Clone)]
pub struct Supervisor {
    cfg: SupervisorConfig,
    last_u: f64,
    last_accept_ns: u64,
    /// Since which cycle the controller is lost, and the torque applied then.
    lost: Option<(u64, f64)>,
    refused: bool,
    switched: bool,
    /// What it counted.
    pub counts: SupervisorCounts,
}

impl Supervisor {
    /// A supervisor before the first cycle; the loss timer starts at `t0_ns`.
    pub fn new(cfg: SupervisorConfig, t0_ns: u64) -> Self {
        Self {
            cfg,
            last_u: 0.0,
            last_accept_ns: t0_ns,
            lost: None,
            refused: false,
            switched: false,
            counts: SupervisorCounts::default(),
        }
    }

    /// Restarts the loss timer at `t0_ns` (the loop's start).
    pub fn start_at(&mut self, t0_ns: u64) {
        self.last_accept_ns = t0_ns;
    }

    /// The plant itself was silent until `now_ns` (a stall it re-phased from): the controller's
    /// loss timer restarts there.
    pub fn plant_was_silent_until(&mut self, now_ns: u64) {
        self.last_accept_ns = self.last_accept_ns.max(now_ns);
    }

    /// The torque applied last, N·m.
    pub fn last_u(&self) -> f64 {
        self.last_u
    }

    /// Whether the controller is lost.
    pub fn is_lost(&self) -> bool {
        self.lost.is_some()
    }

    /// The served controller refused this plant; true the first time (an event to report).
    pub fn refused(&mut self) -> bool {
        !std::mem::replace(&mut self.refused, true)
    }

    /// Another controller's torque is served from now on (a takeover once its first torque is
    /// applied: after a loss, or replacing a controller whose process ended).
    pub fn switch_controller(&mut self) {
        self.switched = self.lost.is_none();
        self.refused = false;
    }

    /// Cycle `k`: the controller's torque `u_cmd` arrived at `recv_ns` (from the controller
    /// of incarnation `incarnation`); it is clamped and applied.
    pub fn accept(&mut self, k: u64, u_cmd: f64, recv_ns: u64, incarnation: u64) -> Applied {
        let prev_u = self.last_u;
        self.last_accept_ns = recv_ns;
        let (u, saturated) = crate::sim::saturate(u_cmd, self.cfg.torque_limit);
        if saturated {
            self.counts.saturated_cycles += 1;
        }
        let mut event = None;
        if self.lost.take().is_some() || std::mem::take(&mut self.switched) {
            let step = (u - prev_u).abs();
            self.counts.takeovers += 1;
            self.counts.takeover_step_max = self.counts.takeover_step_max.max(step);
            event = Some(SupervisorEvent::Takeover {
                k,
                t_ns: recv_ns,
                step,
                incarnation,
            });
        }
        self.last_u = u;
        Applied {
            u,
            prev_u,
            miss: false,
            lost: false,
            saturated,
            event,
        }
    }

    /// Cycle `k`: no torque by the deadline, seen at `now_ns`. `publisher_gone` is asked only
    /// when needed (the controller not lost and not refused): whether the served controller's
    /// torque publisher is gone. Declares the loss (refused, gone, or no accepted torque for
    /// the loss time), then applies the safe state, or the miss policy's torque.
    pub fn miss(&mut self, k: u64, now_ns: u64, publisher_gone: impl FnOnce() -> bool) -> Applied {
        let prev_u = self.last_u;
        let mut event = None;
        if self.lost.is_none() {
            let since = now_ns.saturating_sub(self.last_accept_ns);
            let cause = if self.refused {
                Some(LossCause::Refused)
            } else if publisher_gone() {
                Some(LossCause::Gone)
            } else if since >= self.cfg.loss_ns {
                Some(LossCause::Timeout)
            } else {
                None
            };
            if let Some(cause) = cause {
                self.lost = Some((k, prev_u));
                self.counts.controller_losses += 1;
                self.counts.loss_detect_ns_max = self.counts.loss_detect_ns_max.max(since);
                event = Some(SupervisorEvent::Loss {
                    k,
                    t_ns: now_ns,
                    cause,
                    since_accept_ns: since,
                });
            }
        }
        let miss = self.lost.is_none();
        let u = match self.lost {
            Some((k_lost, u0)) => {
                self.counts.safe_state_cycles += 1;
                match self.cfg.on_loss {
                    LossPolicy::Zero => 0.0,
                    LossPolicy::Hold => u0,
                    LossPolicy::Ramp => {
                        let t = (k - k_lost) as f64 * self.cfg.period_ns as f64;
                        let left = 1.0 - t / self.cfg.ramp_ns.max(1) as f64;
                        u0 * left.max(0.0)
                    }
                }
            }
            None => {
                self.counts.deadline_misses += 1;
                self.counts.safe_torque_cycles += 1;
                match self.cfg.on_miss {
                    MissPolicy::Hold => prev_u,
                    MissPolicy::Zero => 0.0,
                }
            }
        };
        self.last_u = u;
        Applied {
            u,
            prev_u,
            miss,
            lost: !miss,
            saturated: false,
            event,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn cfg(on_miss: MissPolicy, on_loss: LossPolicy) -> SupervisorConfig {
        SupervisorConfig {
            period_ns: 10 * MS,
            loss_ns: 50 * MS,
            on_miss,
            on_loss,
            ramp_ns: 40 * MS,
            torque_limit: 2.0,
        }
    }

    /// Steps `s` through cycles 0.. with `answers` (Some(u): a torque at the cycle's instant +
    /// 1 ms; None: a miss seen at + 5 ms); returns what each cycle applied.
    fn steps(s: &mut Supervisor, answers: &[Option<f64>]) -> Vec<Applied> {
        answers
            .iter()
            .enumerate()
            .map(|(k, a)| {
                let t = k as u64 * 10 * MS;
                match a {
                    Some(u) => s.accept(k as u64, *u, t + MS, 7),
                    None => s.miss(k as u64, t + 5 * MS, || false),
                }
            })
            .collect()
    }

    #[test]
    fn a_miss_before_the_loss_time_applies_the_miss_policy_and_is_no_loss() {
        for (policy, want) in [(MissPolicy::Hold, 1.5), (MissPolicy::Zero, 0.0)] {
            let mut s = Supervisor::new(cfg(policy, LossPolicy::Hold), 0);
            let a = steps(&mut s, &[Some(1.5), None, None, Some(1.0)]);
            assert_eq!([a[1].u, a[2].u], [want, want], "{policy:?}");
            assert!(a[1].miss && !a[1].lost && a[1].event.is_none());
            assert_eq!(a[3].u, 1.0);
            assert!(a[3].event.is_none(), "a miss is not a loss: no takeover");
            assert_eq!(s.counts.deadline_misses, 2);
            assert_eq!(s.counts.safe_torque_cycles, 2);
            assert_eq!(s.counts.controller_losses, 0);
        }
    }

    #[test]
    fn silence_for_the_loss_time_is_a_loss_at_the_next_miss_then_the_safe_state() {
        // accepted at 1 ms; misses seen at 15, 25, 35, 45, 55 ms: 55 − 1 ≥ 50 → loss at k = 5
        let answers = [
            Some(1.2),
            None,
            None,
            None,
            None,
            None,
            None,
            None,
            None,
            None,
            None,
        ];
        for (policy, want) in [
            (LossPolicy::Zero, vec![0.0; 6]),
            (LossPolicy::Hold, vec![1.2; 6]),
            // ramp over 40 ms = 4 periods: 1.2 × (1, 0.75, 0.5, 0.25, 0, 0)
            (LossPolicy::Ramp, vec![1.2, 0.9, 0.6, 0.3, 0.0, 0.0]),
        ] {
            let mut s = Supervisor::new(cfg(MissPolicy::Hold, policy), 0);
            let a = steps(&mut s, &answers);
            assert!(a[1..5].iter().all(|x| x.miss && !x.lost), "{policy:?}");
            let Some(SupervisorEvent::Loss {
                k,
                cause,
                since_accept_ns,
                ..
            }) = a[5].event
            else {
                panic!("{policy:?}: no loss at k = 5: {:?}", a[5]);
            };
            assert_eq!(
                (k, cause, since_accept_ns),
                (5, LossCause::Timeout, 54 * MS)
            );
            let got: Vec<f64> = a[5..].iter().map(|x| x.u).collect();
            for (g, w) in got.iter().zip(&want) {
                assert!((g - w).abs() < 1e-12, "{policy:?}: {got:?} vs {want:?}");
            }
            assert!(a[5..].iter().all(|x| x.lost && !x.miss));
            assert_eq!(s.counts.controller_losses, 1, "declared once");
            assert_eq!(s.counts.safe_state_cycles, 6);
            assert_eq!(s.counts.deadline_misses, 4, "no miss counted while lost");
            assert_eq!(s.counts.loss_detect_ns_max, 54 * MS);
        }
    }

    #[test]
    fn a_gone_publisher_or_a_refusal_is_a_loss_at_once() {
        let mut s = Supervisor::new(cfg(MissPolicy::Hold, LossPolicy::Zero), 0);
        s.accept(0, 1.0, MS, 7);
        let a = s.miss(1, 15 * MS, || true);
        assert!(matches!(
            a.event,
            Some(SupervisorEvent::Loss {
                cause: LossCause::Gone,
                ..
            })
        ));
        assert_eq!(a.u, 0.0);
        let mut s = Supervisor::new(cfg(MissPolicy::Hold, LossPolicy::Hold), 0);
        s.accept(0, 1.0, MS, 7);
        assert!(s.refused(), "the first refusal is an event");
        assert!(!s.refused(), "and only the first");
        let mut asked = false;
        let a = s.miss(1, 15 * MS, || {
            asked = true;
            false
        });
        assert!(matches!(
            a.event,
            Some(SupervisorEvent::Loss {
                cause: LossCause::Refused,
                ..
            })
        ));
        assert!(!asked, "a refusal decides without asking for the publisher");
        assert_eq!(a.u, 1.0);
    }

    #[test]
    fn a_torque_after_a_loss_is_a_takeover_with_its_step() {
        let mut s = Supervisor::new(cfg(MissPolicy::Hold, LossPolicy::Hold), 0);
        s.accept(0, 1.0, MS, 7);
        let a = s.miss(1, 60 * MS, || false);
        assert!(a.lost);
        let t = s.accept(2, 1.25, 71 * MS, 9);
        let Some(SupervisorEvent::Takeover {
            k,
            step,
            incarnation,
            ..
        }) = t.event
        else {
            panic!("no takeover: {t:?}");
        };
        assert_eq!((k, incarnation), (2, 9));
        assert!((step - 0.25).abs() < 1e-12);
        assert!(!s.is_lost() && !t.lost);
        assert_eq!(s.counts.takeovers, 1);
        assert!((s.counts.takeover_step_max - 0.25).abs() < 1e-12);
        // the next torque is an ordinary one
        assert!(s.accept(3, 1.3, 81 * MS, 9).event.is_none());
    }

    #[test]
    fn a_replacing_controller_takes_over_without_a_loss() {
        let mut s = Supervisor::new(cfg(MissPolicy::Hold, LossPolicy::Hold), 0);
        s.accept(0, 1.0, MS, 7);
        s.switch_controller();
        let a = s.accept(1, 0.5, 11 * MS, 8);
        assert!(matches!(a.event, Some(SupervisorEvent::Takeover { .. })));
        assert_eq!(s.counts.controller_losses, 0);
        assert_eq!(s.counts.takeovers, 1);
        // a switch while lost is the loss's takeover, counted once
        let _ = s.miss(2, 80 * MS, || false);
        s.switch_controller();
        assert!(s.accept(3, 0.4, 91 * MS, 9).event.is_some());
        assert_eq!(s.counts.takeovers, 2);
    }

    #[test]
    fn every_torque_is_clamped_and_clamps_are_counted() {
        let mut s = Supervisor::new(cfg(MissPolicy::Hold, LossPolicy::Hold), 0);
        let a = steps(&mut s, &[Some(3.0), Some(-2.5), Some(1.0)]);
        assert_eq!([a[0].u, a[1].u, a[2].u], [2.0, -2.0, 1.0]);
        assert_eq!(
            [a[0].saturated, a[1].saturated, a[2].saturated],
            [true, true, false]
        );
        assert_eq!(s.counts.saturated_cycles, 2);
        // a held torque is the clamped one
        assert_eq!(s.miss(3, 35 * MS, || false).u, 1.0);
    }

    #[test]
    fn the_plants_own_stall_restarts_the_loss_timer() {
        let mut s = Supervisor::new(cfg(MissPolicy::Hold, LossPolicy::Hold), 0);
        s.accept(0, 1.0, MS, 7);
        // the plant stalled 2 s: its first miss after the stall is not a loss
        s.plant_was_silent_until(2_000 * MS);
        let a = s.miss(200, 2_005 * MS, || false);
        assert!(a.miss && a.event.is_none());
        // but silence for the loss time after it is
        assert!(s.miss(206, 2_055 * MS, || false).lost);
    }
}
