//! The answer to one state: a session's start, a refusal, the law's step and the torque sent,
//! the rehearsal's echo, and the checks of the plant's model and period.

use crate::*;

impl ControllerLoop {
    /// Starts a session for the plant incarnation of `s` (first sample of it).
    pub(crate) fn start_session(&mut self, s: &StateSample, recv: u64) -> Result<()> {
        if let Err(e) = self.check_plant(s) {
            self.refuse(s, &e)?;
            return Err(e.into());
        }
        let ends = self.plant.as_ref().map_or(0, |p| p.ends());
        self.session = Some(Session {
            plant: s.incarnation,
            last_seq: s.seq,
            last_recv_ns: recv,
            ends_at_start: ends,
        });
        // the end of the previous plant belongs to the previous session
        self.sync_plant_events();
        self.died_at = None;
        self.session_first_seq = s.seq;
        self.counters.sessions += 1;
        if s.seq > 0 || s.u_applied != 0.0 {
            // a running plant: take over from its state and the torque it is applying
            let m = self.measurement(s);
            self.law.resume(&m, s.u_applied);
            self.counters.resumes += 1;
        } else {
            self.law.reset();
        }
        Ok(())
    }

    /// Tells the plant why it is refused ([`FLAG_REFUSAL`]); best effort.
    pub(crate) fn refuse(&mut self, s: &StateSample, e: &ControllerError) -> Result<()> {
        let ControllerError::Mismatch { reason, .. } = e;
        let t = TorqueSample {
            state_recv_ns: now_ns(),
            publish_ns: now_ns(),
            compute_ns: self.cfg.period_ns,
            u: self.cfg.omega0,
            qp_sweeps: self.cfg.model.code(),
            refusal: reason.code(),
            ..TorqueSample::reply(s, self.cfg.incarnation, FLAG_REFUSAL)
        };
        Ok(self.ports.publish_torque(&t)?)
    }

    /// Steps the law on `s` and publishes its torque.
    pub(crate) fn answer(&mut self, s: &StateSample, recv: u64, new_session: bool) -> Result<()> {
        if new_session {
            self.start_session(s, recv)?;
            self.skipped_since_answer = 0;
        }
        let skipped =
            std::mem::take(&mut self.skipped_since_answer).min(u64::from(u32::MAX)) as u32;
        self.last_publish_ns = Some(s.publish_ns);

        let m = self.measurement(s);
        let stalled = std::mem::take(&mut self.stall_since_answer);
        if !new_session && s.flags & FLAG_CONTROLLER_LOST != 0 {
            // The plant declared this controller lost (a link cut, a stall longer than its loss
            // time) and applies its safe state: coming back is a takeover, and the law's past is
            // stale. Take it from the state and the torque being applied, as a new controller
            // does, so that the return does not kick.
            self.law.resume(&m, s.u_applied);
            self.counters.loss_resumes += 1;
        } else if !new_session && stalled {
            // The plant stalled and skipped periods with its torque held: the law never saw
            // them, so its past is stale in the same way; resume it from the state and the
            // held torque (counted in `plant_stalls`).
            self.law.resume(&m, s.u_applied);
        }
        let t0 = now_ns();
        let mut a = self.law.step(&m);
        let t1 = now_ns();
        if self.cfg.fault_nonfinite_at == Some(s.seq) {
            a.u = f64::NAN;
        }
        let r = m.r;
        let compute = t1.saturating_sub(t0);
        if !(a.u.is_finite() && a.du.is_finite()) {
            // never published: the plant misses this deadline and applies its safe torque; the
            // law's state is unusable from here, so it is taken again from this state and the
            // torque the plant applies, as at a takeover (run_cmd reports the count and exits 1)
            self.counters.nonfinite_torques += 1;
            self.law.resume(&m, s.u_applied);
            return Ok(());
        }
        let flags = if a.qp_limit_hit { FLAG_QP_LIMIT_HIT } else { 0 };
        let torque = TorqueSample {
            state_recv_ns: recv,
            publish_ns: now_ns(),
            compute_ns: compute,
            u: a.u,
            r,
            du: a.du,
            qp_sweeps: a.qp_sweeps,
            skipped,
            ..TorqueSample::reply(s, self.cfg.incarnation, flags)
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
        for h in self.hists.all_mut() {
            h.tick(now);
        }
        Ok(())
    }

    /// Answers a rehearsal at once (see `FLAG_REHEARSAL`), then rehearses the law on it
    /// ([`ControlLaw::rehearse`]: state untouched) when [`ControllerConfig::law_rehearsal`] is on
    /// and the previous step took at most a quarter of the time left until the next sample
    /// (so that a slow law, e.g. a large constrained QP, never delays the real sample).
    pub(crate) fn echo_rehearsal(&mut self, s: &StateSample) -> Result<()> {
        let t = TorqueSample {
            state_recv_ns: now_ns(),
            publish_ns: now_ns(),
            ..TorqueSample::reply(s, self.cfg.incarnation, common::wire::FLAG_REHEARSAL)
        };
        self.ports.publish_torque(&t)?;
        self.ports.prepare_publish()?;
        self.counters.rehearsals += 1;
        // the law is rehearsed only on a rehearsal of the plant it serves
        let same_session = self.session.is_some_and(|x| x.plant == s.incarnation);
        if self.cfg.law_rehearsal {
            let fits = same_session
                && match (self.last_publish_ns, self.last_compute_ns) {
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
    pub(crate) fn measurement(&self, s: &StateSample) -> common::Measurement {
        common::sim::measurement(
            &self.cfg.scenario,
            s.seq,
            self.ts,
            [s.theta, s.theta_dot],
            s.y,
        )
    }

    pub(crate) fn check_plant(&self, s: &StateSample) -> Result<(), ControllerError> {
        let reason = if s.model != self.cfg.model.code() {
            Refusal::Model
        } else if s.omega0 != self.cfg.omega0 {
            Refusal::Omega0
        } else if s.period_ns != self.cfg.period_ns {
            Refusal::Period
        } else {
            return Ok(());
        };
        Err(ControllerError::Mismatch {
            reason,
            plant_model: ModelKind::from_code(s.model)
                .map_or_else(|| format!("#{}", s.model), |m| m.name().to_string()),
            plant_w0: s.omega0,
            plant_period_ns: s.period_ns,
            model: self.cfg.model.name().to_string(),
            w0: self.cfg.omega0,
            period_ns: self.cfg.period_ns,
        })
    }
}
