//! One cycle k of the plant's loop ([`PlantLoop::cycle`], the steps of the crate docs) and the
//! periods a stall skipped ([`PlantLoop::skip_periods`]).

use anyhow::Result;
use common::sim::Record;
use runtime::clock::{SleepOutcome, now_ns, sleep_until_ns};

use crate::*;

impl PlantLoop {
    /// One cycle k (see the module docs); after a stall, the cycle the plant re-phased to
    /// (`CycleEnd::Done::next` says which comes next).
    pub fn cycle(&mut self, k: u64) -> Result<CycleEnd> {
        let p = self.cfg.period_ns;
        let mut k = k;
        // periods skipped before this cycle (a stall), for its state
        let mut skipped = 0u64;
        let (due, wake) = loop {
            let due = self.t0 + k * p;
            // the wake-up is scheduled `rehearsal_ns` before the cycle's instant
            let sched = due - self.cfg.rehearsal_ns;
            loop {
                match sleep_until_ns(sched) {
                    SleepOutcome::Reached => break,
                    SleepOutcome::Interrupted if self.ports.termination_requested() => {
                        return Ok(CycleEnd::Stop);
                    }
                    SleepOutcome::Interrupted => {}
                }
            }
            if self.ports.termination_requested() {
                return Ok(CycleEnd::Stop);
            }
            let wake = now_ns();
            let lateness = wake.saturating_sub(sched);
            self.hists.wake_lateness.record(lateness);
            if lateness < p {
                break (due, wake);
            }
            // a stall: skip this cycle and every one whose instant has passed, and re-phase
            // to the next instant of the grid after now (module docs)
            self.counters.overruns += 1;
            let mut n = lateness / p + 1;
            if self.cfg.cycles > 0 {
                n = n.min(self.cfg.cycles - k);
            }
            self.skip_periods(k, n);
            k += n;
            skipped += n;
            // jitter across a re-phase is not the loop's: the next one is measured afresh
            self.prev_wake = None;
            if self.cfg.cycles > 0 && k >= self.cfg.cycles {
                return Ok(CycleEnd::Done { next: k });
            }
        };
        if skipped > 0 {
            // the silence was the plant's own: the controller's loss timer restarts, and its
            // next torque answers the state published now
            self.sup.plant_was_silent_until(wake);
            if let Some((inc, expected, e0)) = self.ctrl {
                self.ctrl = Some((inc, expected.max(k), e0));
            }
        }
        if let Some(prev) = self.prev_wake {
            self.hists
                .period_jitter
                .record((wake.saturating_sub(prev)).abs_diff(p));
        }
        self.prev_wake = Some(wake);

        let x = self.plant.state();
        let y = self.plant.output();
        let params = *self.plant.params();
        if self.cfg.rehearsal_ns > 0 {
            self.rehearse(k, due)?;
        }
        let mut state = StateSample {
            seq: k,
            publish_ns: 0,
            period_ns: p,
            incarnation: self.cfg.incarnation,
            theta: x[0],
            theta_dot: x[1],
            y,
            omega0: params.omega0,
            u_applied: self.sup.last_u(),
            model: params.model.code(),
            layout_version: WIRE_VERSION,
            flags: if self.sup.is_lost() {
                common::wire::FLAG_CONTROLLER_LOST
            } else {
                0
            },
            skipped_periods: skipped.min(u64::from(u32::MAX)) as u32,
        };
        state.publish_ns = now_ns();
        self.ports.publish_state(&state)?;
        let answer = match self.await_torque(k, state.publish_ns)? {
            Waited::Got(t, recv) => Some((t, recv)),
            Waited::Missed => None,
            Waited::Stop => return Ok(CycleEnd::Stop),
        };

        let (applied, rec_r, du, sweeps, limit) = match answer {
            Some((t, recv)) => {
                self.hists
                    .torque_latency
                    .record(recv.saturating_sub(t.publish_ns));
                self.hists
                    .round_trip
                    .record(recv.saturating_sub(state.publish_ns));
                self.last_r = t.r;
                let a = self.sup.accept(k, t.u, recv, t.incarnation);
                let du = if a.saturated { a.u - a.prev_u } else { t.du };
                (
                    a,
                    t.r,
                    du,
                    t.qp_sweeps,
                    t.flags & common::wire::FLAG_QP_LIMIT_HIT != 0,
                )
            }
            None => {
                let (ports, serving) = (&self.ports, self.ctrl.is_some());
                let a = self
                    .sup
                    .miss(k, now_ns(), || serving && !ports.peer_publishing());
                if a.miss {
                    self.progress.misses.fetch_add(1, Ordering::Relaxed);
                }
                // `miss` in the trace is a missed deadline only (counted in deadline_misses);
                // a cycle of the safe state (the controller lost) is a `lost` row instead
                (a, self.last_r, a.u - a.prev_u, 0, false)
            }
        };
        if let Some(e) = applied.event {
            self.event(e);
        }
        let c = self.sup.counts;
        self.counters.controller_losses = c.controller_losses;
        self.counters.takeovers = c.takeovers;
        self.counters.safe_state_cycles = c.safe_state_cycles;
        self.counters.deadline_misses = c.deadline_misses;
        self.counters.safe_torque_cycles = c.safe_torque_cycles;
        self.counters.saturated_cycles = c.saturated_cycles;
        let u = applied.u;
        let row = TraceRow {
            rec: Record {
                k,
                t: k as f64 * params.ts,
                r: rec_r,
                y,
                u,
                du,
                theta: x[0],
                theta_dot: x[1],
                qp_sweeps: sweeps,
                qp_limit_hit: limit,
            },
            miss: applied.miss,
            lost: applied.lost,
            saturated: applied.saturated,
            skipped: false,
        };
        if self.trace.len() < self.trace.capacity() {
            self.trace.push(row);
        } else {
            self.counters.trace_rows_dropped += 1;
        }
        self.plant.advance(u);
        // loan the next state sample now, while idle, so the next publish only writes and sends
        self.ports.prepare_publish()?;
        self.counters.cycles += 1;
        self.progress
            .cycles
            .store(self.counters.cycles, Ordering::Relaxed);
        let now = now_ns();
        for h in self.hists.all_mut() {
            h.tick(now);
        }
        Ok(CycleEnd::Done { next: k + 1 })
    }

    /// Simulates the `n` periods from cycle `k` on that a stall skipped (module docs): the
    /// torque held, a trace row each (`skipped`, in the trace's reserved capacity: no
    /// allocation), counted in `cycles` and `skipped_periods`. No state is published.
    pub(crate) fn skip_periods(&mut self, k: u64, n: u64) {
        let ts = self.plant.params().ts;
        let u = self.sup.last_u();
        let lost = self.sup.is_lost();
        for j in k..k + n {
            let x = self.plant.state();
            let row = TraceRow {
                rec: Record {
                    k: j,
                    t: j as f64 * ts,
                    r: self.last_r,
                    y: self.plant.output(),
                    u,
                    du: 0.0,
                    theta: x[0],
                    theta_dot: x[1],
                    qp_sweeps: 0,
                    qp_limit_hit: false,
                },
                miss: false,
                lost,
                saturated: false,
                skipped: true,
            };
            if self.trace.len() < self.trace.capacity() {
                self.trace.push(row);
            } else {
                self.counters.trace_rows_dropped += 1;
            }
            self.plant.advance(u);
            self.counters.cycles += 1;
        }
        self.counters.skipped_periods += n;
        self.progress
            .cycles
            .store(self.counters.cycles, Ordering::Relaxed);
    }
}
