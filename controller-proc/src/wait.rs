//! Waiting for the next state in the three wake modes (`--wake event|spin|hybrid`).

use crate::*;

impl ControllerLoop {
    /// The next state sample and its receive time; `None` to stop.
    pub(crate) fn next_state(&mut self) -> Result<Option<(StateSample, u64)>> {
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
    pub(crate) fn poll_until(&mut self, until: u64) -> Result<Option<(StateSample, u64)>> {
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
    pub(crate) fn block(&mut self) -> Result<Option<(StateSample, u64)>> {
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
}
