//! [`Pairer`]: turns the two sample streams, as a tap receives them, into recorded messages,
//! pairs each torque with its state for the timing, and counts what was lost.

use common::wire::{StateSample, TorqueSample};

use super::counters::RecorderCounters;
use super::msgs::{StateMsg, TimingMsg, TorqueMsg};

/// Slots of the state ring that pairs a torque with its state (by `seq`).
const RING: usize = 512;

/// A recorded state, kept for pairing with its torque.
#[derive(Debug, Clone, Copy)]
struct RingEntry {
    seq: u64,
    incarnation: u64,
    publish_ns: u64,
    period_error_ns: i64,
}

/// Pairs states and torques (see the [recording docs](super)). Feed every state received before
/// the torques received in the same poll: a torque is published after its state, so draining
/// the torques first and the states second, then handing over states before torques, always
/// finds the state of a torque that was seen.
#[derive(Debug)]
pub struct Pairer {
    ring: Box<[Option<RingEntry>; RING]>,
    /// The last state: (incarnation, seq, publish_ns).
    last_state: Option<(u64, u64, u64)>,
    /// The last torque: (session, seq).
    last_torque: Option<(u64, u64)>,
    counters: RecorderCounters,
}

impl Default for Pairer {
    fn default() -> Self {
        Self {
            ring: Box::new([None; RING]),
            last_state: None,
            last_torque: None,
            counters: RecorderCounters::default(),
        }
    }
}

impl Pairer {
    /// The counts so far (the `*_lost`, `rehearsals`, `plant_incarnations` and
    /// `torques_unpaired` fields; the written-message counts are the writer's).
    pub fn counters(&self) -> RecorderCounters {
        self.counters
    }

    /// A state: its message, or `None` for a rehearsal (counted).
    pub fn state(&mut self, s: &StateSample) -> Option<StateMsg> {
        if s.is_rehearsal() {
            self.counters.rehearsals += 1;
            return None;
        }
        let mut period_error_ns = 0;
        match self.last_state {
            Some((inc, seq, publish)) if inc == s.incarnation => {
                if s.seq > seq + 1 {
                    self.counters.states_lost += s.seq - seq - 1;
                } else if s.seq == seq + 1 {
                    period_error_ns = s.publish_ns as i64 - publish as i64 - s.period_ns as i64;
                }
            }
            _ => {
                self.counters.plant_incarnations += 1;
                self.counters.states_missed_at_start += s.seq;
            }
        }
        self.last_state = Some((s.incarnation, s.seq, s.publish_ns));
        self.ring[(s.seq % RING as u64) as usize] = Some(RingEntry {
            seq: s.seq,
            incarnation: s.incarnation,
            publish_ns: s.publish_ns,
            period_error_ns,
        });
        Some(StateMsg::from(s))
    }

    /// A torque: its message and, if its state was seen, the cycle's timing; `None` for a
    /// rehearsal echo (counted).
    pub fn torque(&mut self, t: &TorqueSample) -> Option<(TorqueMsg, Option<TimingMsg>)> {
        if t.is_rehearsal() {
            self.counters.rehearsals += 1;
            return None;
        }
        if let Some((session, seq)) = self.last_torque
            && session == t.session
            && t.seq > seq + 1
        {
            self.counters.torques_lost += (t.seq - seq - 1).saturating_sub(u64::from(t.skipped));
        }
        self.last_torque = Some((t.session, t.seq));
        let timing = match self.ring[(t.seq % RING as u64) as usize] {
            Some(e) if e.seq == t.seq && e.incarnation == t.session => Some(TimingMsg {
                seq: t.seq,
                state_latency_ns: t.state_recv_ns.saturating_sub(e.publish_ns),
                turnaround_ns: t.publish_ns.saturating_sub(t.state_recv_ns),
                compute_ns: t.compute_ns,
                state_to_torque_ns: t.publish_ns.saturating_sub(e.publish_ns),
                period_error_ns: e.period_error_ns,
            }),
            _ => {
                self.counters.torques_unpaired += 1;
                None
            }
        };
        Some((TorqueMsg::from(t), timing))
    }
}
