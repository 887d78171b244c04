//! A lock-free, allocation-free mailbox through which a real-time loop hands rare events
//! (a controller lost, a takeover, a refusal) to a normal thread that prints them, so that the
//! loop itself never prints.
//!
//! [`EventRing`] is single-producer (the loop), single-consumer (the printer): a fixed array of
//! [`RING_SLOTS`] slots of four `u64` words and a head counter. [`EventRing::push`] writes the
//! slot, then publishes it by advancing the head with `Release`; [`EventRing::drain`] reads up
//! to the head with `Acquire`. A reader that falls more than [`RING_SLOTS`] events behind is
//! told how many it missed; events are rare (a few per run), so that needs a pathological
//! flood. The loop also keeps every event in its own report, so nothing is lost from the
//! results.

use std::sync::atomic::{AtomicU64, Ordering};

/// Slots of an [`EventRing`].
pub const RING_SLOTS: usize = 64;

/// One event: a kind code and three words whose meaning the kind defines.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RawEvent {
    /// What happened (defined by the user of the ring).
    pub kind: u64,
    /// First word (e.g. the cycle).
    pub a: u64,
    /// Second word (e.g. a CLOCK_MONOTONIC time, ns).
    pub b: u64,
    /// Third word (e.g. `f64::to_bits` of a value).
    pub c: u64,
}

/// The mailbox (see the module docs).
#[derive(Debug)]
pub struct EventRing {
    slots: [[AtomicU64; 4]; RING_SLOTS],
    head: AtomicU64,
}

impl Default for EventRing {
    fn default() -> Self {
        Self {
            slots: std::array::from_fn(|_| std::array::from_fn(|_| AtomicU64::new(0))),
            head: AtomicU64::new(0),
        }
    }
}

impl EventRing {
    /// Appends an event (producer side; wait-free, allocation-free, no system call).
    #[inline]
    pub fn push(&self, e: RawEvent) {
        let h = self.head.load(Ordering::Relaxed);
        let slot = &self.slots[(h % RING_SLOTS as u64) as usize];
        for (w, v) in slot.iter().zip([e.kind, e.a, e.b, e.c]) {
            w.store(v, Ordering::Relaxed);
        }
        self.head.store(h + 1, Ordering::Release);
    }

    /// Events pushed so far.
    pub fn pushed(&self) -> u64 {
        self.head.load(Ordering::Acquire)
    }

    /// Calls `f` for every event after `*seen` and advances `*seen`; returns how many events
    /// were overwritten before they could be read.
    pub fn drain(&self, seen: &mut u64, mut f: impl FnMut(RawEvent)) -> u64 {
        let head = self.head.load(Ordering::Acquire);
        let mut missed = 0;
        if head.saturating_sub(*seen) > RING_SLOTS as u64 {
            missed = head - *seen - RING_SLOTS as u64;
            *seen = head - RING_SLOTS as u64;
        }
        while *seen < head {
            let slot = &self.slots[(*seen % RING_SLOTS as u64) as usize];
            let w: [u64; 4] = std::array::from_fn(|i| slot[i].load(Ordering::Relaxed));
            // overwritten while we read it?
            if self.head.load(Ordering::Acquire) - *seen > RING_SLOTS as u64 {
                missed += 1;
            } else {
                f(RawEvent {
                    kind: w[0],
                    a: w[1],
                    b: w[2],
                    c: w[3],
                });
            }
            *seen += 1;
        }
        missed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn events_arrive_in_order_and_an_overrun_is_counted() {
        let r = EventRing::default();
        let mut seen = 0;
        for i in 0..3 {
            r.push(RawEvent {
                kind: 1,
                a: i,
                b: 0,
                c: 0,
            });
        }
        let mut got = Vec::new();
        assert_eq!(r.drain(&mut seen, |e| got.push(e.a)), 0);
        assert_eq!(got, [0, 1, 2]);
        for i in 0..(RING_SLOTS as u64 + 5) {
            r.push(RawEvent {
                kind: 2,
                a: i,
                b: 0,
                c: 0,
            });
        }
        let mut got = Vec::new();
        assert_eq!(r.drain(&mut seen, |e| got.push(e.a)), 5);
        assert_eq!(got.len(), RING_SLOTS);
        assert_eq!(got[0], 5);
    }
}
