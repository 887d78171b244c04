//! The torque side of a cycle: the rehearsal state and its echo, the classification of a
//! received torque ([`Verdict`]) and the wait for torque k until its deadline.

use anyhow::Result;
use runtime::clock::now_ns;

use crate::*;

impl PlantLoop {
    /// A rehearsal state for cycle `k` (the plant's current state, flagged
    /// [`common::wire::FLAG_REHEARSAL`]).
    pub(crate) fn rehearsal_state(&self, k: u64) -> StateSample {
        let x = self.plant.state();
        let params = *self.plant.params();
        StateSample {
            seq: k,
            publish_ns: now_ns(),
            period_ns: self.cfg.period_ns,
            incarnation: self.cfg.incarnation,
            theta: x[0],
            theta_dot: x[1],
            y: self.plant.output(),
            omega0: params.omega0,
            u_applied: self.sup.last_u(),
            model: params.model.code(),
            layout_version: WIRE_VERSION,
            flags: common::wire::FLAG_REHEARSAL,
            skipped_periods: 0,
        }
    }

    /// Sends a rehearsal for cycle `k`, waits (polling) for its echo until `due`, then polls
    /// until `due` so that the real state is published at the scheduled instant.
    pub(crate) fn rehearse(&mut self, k: u64, due: u64) -> Result<()> {
        let r = self.rehearsal_state(k);
        self.ports.publish_state(&r)?;
        self.ports.prepare_publish()?;
        self.counters.rehearsals += 1;
        let mut answered = false;
        while now_ns() < due {
            if !answered && let Some(t) = self.ports.try_recv_torque()? {
                match self.classify(&t, k) {
                    Verdict::Rehearsal => {
                        answered |= t.seq == k && t.session == self.cfg.incarnation
                    }
                    // the state of cycle k is not published yet: k's torque cannot be current
                    Verdict::Current => self.reject(Rejection::FutureSequence),
                    Verdict::Ignored => {}
                }
            }
            std::hint::spin_loop();
        }
        if !answered {
            self.counters.rehearsals_unanswered += 1;
        }
        Ok(())
    }

    /// Classifies a received torque for cycle `k` and keeps the sequence accounting: rehearsal
    /// echoes are ignored, malformed torques and torques from the future are rejected, torques
    /// for earlier cycles are late, and skipped sequence numbers are lost.
    pub(crate) fn classify(&mut self, t: &TorqueSample, k: u64) -> Verdict {
        if t.is_rehearsal() {
            return Verdict::Rehearsal;
        }
        if let Err(r) = t.validate() {
            self.reject(r);
            return Verdict::Ignored;
        }
        if t.session != self.cfg.incarnation || t.incarnation == 0 {
            self.reject(Rejection::Incarnation);
            return Verdict::Ignored;
        }
        if t.flags & FLAG_REFUSAL != 0 {
            self.counters.refusals += 1;
            if self.sup.refused() {
                self.event(SupervisorEvent::Refusal {
                    k,
                    reason: t.refusal,
                    model: t.qp_sweeps,
                    period_ns: t.compute_ns,
                    omega0: t.u,
                });
            }
            return Verdict::Ignored;
        }
        if t.publish_ns > now_ns().saturating_add(STAMP_SLACK_NS) {
            self.reject(Rejection::FutureStamp);
            return Verdict::Ignored;
        }
        if t.seq > k {
            self.reject(Rejection::FutureSequence);
            return Verdict::Ignored;
        }
        let ends = self.peer.as_ref().map_or(0, |p| p.ends());
        match self.ctrl {
            Some((inc, expected, e0)) if inc == t.incarnation => {
                if t.seq >= expected {
                    // the states the controller skipped as stale are not lost torques
                    let gap = t.seq - expected;
                    let skipped = u64::from(t.skipped).min(gap);
                    self.counters.lost_samples += gap - skipped;
                    self.counters.stale_skipped_by_controller += skipped;
                    self.ctrl = Some((inc, t.seq + 1, e0));
                }
            }
            Some((_, _, e0)) => {
                // another controller: a takeover once ours is lost or its process has ended,
                // else a foreign torque
                if !self.sup.is_lost() && ends == e0 {
                    self.reject(Rejection::Incarnation);
                    return Verdict::Ignored;
                }
                self.sup.switch_controller();
                self.ctrl = Some((t.incarnation, t.seq + 1, ends));
            }
            None => self.ctrl = Some((t.incarnation, t.seq + 1, ends)),
        }
        if t.seq < k {
            self.counters.late_torques += 1;
            return Verdict::Ignored;
        }
        Verdict::Current
    }

    /// Waits for torque `k` until `published + deadline`; returns it with its receive time,
    /// `None` on a miss, or an error-free stop request as [`Waited::Stop`].
    pub(crate) fn await_torque(&mut self, k: u64, published: u64) -> Result<Waited> {
        let deadline = published + self.cfg.torque_deadline_ns;
        let spin_until = published + self.cfg.torque_spin_ns;
        loop {
            while let Some(t) = self.ports.try_recv_torque()? {
                let recv = now_ns();
                if self.classify(&t, k) == Verdict::Current {
                    return Ok(Waited::Got(t, recv));
                }
            }
            let now = now_ns();
            if now >= deadline {
                return Ok(Waited::Missed);
            }
            if now < spin_until {
                std::hint::spin_loop();
                continue;
            }
            self.ports
                .wait_torque_event(Duration::from_nanos(deadline - now))?;
            if self.ports.termination_requested() {
                // the cycle is abandoned: not a miss, not a trace row
                return Ok(Waited::Stop);
            }
        }
    }
}
