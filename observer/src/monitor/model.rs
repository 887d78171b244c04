//! [`Model`]: what the monitor knows about the pair, fed with the samples a tap receives and
//! cut to the window; [`Model::snapshot`] turns it into the figures one frame shows. No
//! terminal and no shared memory: tested with synthetic samples.

use common::wire::{FLAG_REFUSAL, StateSample, TorqueSample};
use recording::{Pairer, RecorderCounters, StateMsg};

use super::store::{Series, Summary, envelope, summarize};

/// The per-cycle timings of one torque and its state (ns).
#[derive(Debug, Clone, Copy)]
struct Timing {
    state_latency: u64,
    turnaround: u64,
    compute: u64,
    state_to_torque: u64,
}

/// The rows of the latency table, in order: label and what the row measures.
pub const LATENCY_ROWS: [&str; 5] = [
    "state latency",
    "turnaround",
    "compute",
    "state→torque",
    "|period error|",
];

/// The counters of the whole attachment (not windowed) and of the window.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// The pairer's counts (rehearsals, lost samples, plant incarnations).
    pub pairer: RecorderCounters,
    /// State samples received (rehearsals excluded).
    pub states: u64,
    /// Torque samples received (rehearsal echoes and refusals excluded).
    pub torques: u64,
    /// Refusals the controller sent (it would not drive this plant).
    pub refusals: u64,
    /// The most QP sweeps of one cycle in the window.
    pub qp_sweeps_max: u32,
    /// Cycles in the window whose QP stopped at its sweep limit.
    pub qp_limit_hits: u64,
}

/// One frame's figures (see [`Model::snapshot`]). Chart points are `(s, value)` with the
/// time in seconds relative to the snapshot's `now_ns` (≤ 0).
#[derive(Debug, Clone, Default)]
pub struct Snapshot {
    /// The window (s).
    pub window_s: f64,
    /// θ (rad) at the states' publish times.
    pub theta: Vec<(f64, f64)>,
    /// r, the law's reference, at the torques' publish times.
    pub r: Vec<(f64, f64)>,
    /// u (N·m), the commanded torque, at the torques' publish times.
    pub u: Vec<(f64, f64)>,
    /// The counters.
    pub counters: Counters,
    /// One [`Summary`] per [`LATENCY_ROWS`] row (ns), `None` without samples.
    pub latency: [Option<Summary>; 5],
    /// The newest state (period, cycle k).
    pub last_state: Option<StateMsg>,
}

/// The windowed store of a monitor: fed with the samples a tap receives, cut to the window,
/// turned into one frame's figures by [`Model::snapshot`].
#[derive(Debug)]
pub struct Model {
    window_ns: u64,
    pairer: Pairer,
    states: u64,
    torques: u64,
    refusals: u64,
    theta: Series<f64>,
    r: Series<f64>,
    u: Series<f64>,
    /// (sweeps, limit hit) per torque.
    qp: Series<(u32, bool)>,
    timing: Series<Timing>,
    /// |period error| (ns) per state that follows its predecessor in one plant incarnation.
    period_error: Series<u64>,
    /// The previous state: (incarnation, seq, publish_ns).
    prev: Option<(u64, u64, u64)>,
    last_state: Option<StateMsg>,
    scratch: Vec<u64>,
}

impl Model {
    /// An empty model keeping `window_ns` of history, at most `cap` samples per series.
    pub fn new(window_ns: u64, cap: usize) -> Self {
        Self {
            window_ns,
            pairer: Pairer::default(),
            states: 0,
            torques: 0,
            refusals: 0,
            theta: Series::new(cap),
            r: Series::new(cap),
            u: Series::new(cap),
            qp: Series::new(cap),
            timing: Series::new(cap),
            period_error: Series::new(cap),
            prev: None,
            last_state: None,
            scratch: Vec::new(),
        }
    }

    /// A state sample (feed a poll's states before its torques; see
    /// [`recording::Pairer`]).
    pub fn state(&mut self, s: &StateSample) {
        let Some(m) = self.pairer.state(s) else {
            return; // a rehearsal (counted)
        };
        self.states += 1;
        if let Some((inc, seq, publish)) = self.prev
            && inc == m.incarnation
            && m.seq == seq + 1
        {
            let err = m.publish_ns as i64 - publish as i64 - m.period_ns as i64;
            self.period_error.push(m.publish_ns, err.unsigned_abs());
        }
        self.prev = Some((m.incarnation, m.seq, m.publish_ns));
        self.theta.push(m.publish_ns, m.theta);
        self.last_state = Some(m);
    }

    /// A torque sample.
    pub fn torque(&mut self, t: &TorqueSample) {
        if t.flags & FLAG_REFUSAL != 0 {
            // not a torque: u, compute_ns and qp_sweeps carry the controller's design
            self.refusals += 1;
            return;
        }
        let Some((m, timing)) = self.pairer.torque(t) else {
            return; // a rehearsal echo (counted)
        };
        self.torques += 1;
        self.r.push(m.publish_ns, m.r);
        self.u.push(m.publish_ns, m.u);
        self.qp.push(m.publish_ns, (m.qp_sweeps, m.qp_limit_hit));
        if let Some(tm) = timing {
            self.timing.push(
                m.publish_ns,
                Timing {
                    state_latency: tm.state_latency_ns,
                    turnaround: tm.turnaround_ns,
                    compute: tm.compute_ns,
                    state_to_torque: tm.state_to_torque_ns,
                },
            );
        }
    }

    /// Drops every sample published before `now_ns − window`.
    pub fn evict(&mut self, now_ns: u64) {
        let cutoff = now_ns.saturating_sub(self.window_ns);
        self.theta.evict_before(cutoff);
        self.r.evict_before(cutoff);
        self.u.evict_before(cutoff);
        self.qp.evict_before(cutoff);
        self.timing.evict_before(cutoff);
        self.period_error.evict_before(cutoff);
    }

    /// Samples held, all series together (for tests and the memory bound).
    pub fn held(&self) -> usize {
        self.theta.len()
            + self.r.len()
            + self.u.len()
            + self.qp.len()
            + self.timing.len()
            + self.period_error.len()
    }

    fn summary_of(&mut self, f: impl Fn(&Timing) -> u64) -> Option<Summary> {
        self.scratch.clear();
        self.scratch.extend(self.timing.iter().map(|(_, t)| f(&t)));
        summarize(&mut self.scratch)
    }

    /// Evicts to `now_ns` and computes one frame: the chart points relative to `now_ns`
    /// (thinned to about `buckets` columns, see [`envelope`]), the counters and the latency
    /// percentiles of the window.
    pub fn snapshot(&mut self, now_ns: u64, buckets: usize) -> Snapshot {
        self.evict(now_ns);
        let rel = |s: &Series<f64>| {
            let pts: Vec<(f64, f64)> = s
                .iter()
                .map(|(t, v)| ((t as f64 - now_ns as f64) * 1e-9, v))
                .collect();
            envelope(&pts, buckets)
        };
        let (theta, r, u) = (rel(&self.theta), rel(&self.r), rel(&self.u));
        let latency = [
            self.summary_of(|t| t.state_latency),
            self.summary_of(|t| t.turnaround),
            self.summary_of(|t| t.compute),
            self.summary_of(|t| t.state_to_torque),
            {
                self.scratch.clear();
                self.scratch
                    .extend(self.period_error.iter().map(|(_, e)| e));
                summarize(&mut self.scratch)
            },
        ];
        let counters = Counters {
            pairer: self.pairer.counters(),
            states: self.states,
            torques: self.torques,
            refusals: self.refusals,
            qp_sweeps_max: self.qp.iter().map(|(_, (s, _))| s).max().unwrap_or(0),
            qp_limit_hits: self.qp.iter().filter(|&(_, (_, hit))| hit).count() as u64,
        };
        Snapshot {
            // a division, not `* 1e-9`: 60 000 000 000 ns is exactly 60.0 (× 1e-9 gives
            // 60.00000000000001, which the header and the chart labels would show)
            window_s: self.window_ns as f64 / 1e9,
            theta,
            r,
            u,
            counters,
            latency,
            last_state: self.last_state,
        }
    }
}

#[cfg(test)]
mod tests {
    use common::wire::{FLAG_QP_LIMIT_HIT, FLAG_REHEARSAL, WIRE_VERSION};

    use super::*;

    const P: u64 = 10_000_000; // 10 ms

    fn state(seq: u64, publish_ns: u64) -> StateSample {
        StateSample {
            seq,
            publish_ns,
            period_ns: P,
            incarnation: 7,
            theta: seq as f64 * 0.01,
            theta_dot: 0.0,
            y: 0.0,
            omega0: 2.5,
            u_applied: 0.0,
            model: 0,
            layout_version: WIRE_VERSION,
            flags: 0,
            skipped_periods: 0,
        }
    }

    /// The torque answering `s`: received `lat` ns after its publish, sent `turn` ns later.
    fn torque(s: &StateSample, lat: u64, turn: u64, compute: u64, flags: u32) -> TorqueSample {
        TorqueSample {
            state_recv_ns: s.publish_ns + lat,
            publish_ns: s.publish_ns + lat + turn,
            compute_ns: compute,
            u: -(s.seq as f64),
            r: 0.5,
            qp_sweeps: s.seq as u32 % 5,
            ..TorqueSample::reply(s, 9, flags)
        }
    }

    /// 100 cycles at 10 ms starting at 1 s; cycle k's state is published 1000·k ns late (so
    /// the period error is 1000 ns for every state after the first), its latency is
    /// 1000 + k ns, its turnaround 10 000 + k ns, its compute k ns.
    fn feed(m: &mut Model, ks: std::ops::Range<u64>) {
        for k in ks {
            let s = state(k, 1_000_000_000 + k * P + 1000 * k);
            m.state(&s);
            let flags = if k == 42 { FLAG_QP_LIMIT_HIT } else { 0 };
            m.torque(&torque(&s, 1000 + k, 10_000 + k, k, flags));
        }
    }

    #[test]
    fn a_window_of_known_cycles_gives_exact_figures() {
        let mut m = Model::new(10_000_000_000, 1000);
        // a rehearsal and its echo before cycle 0: counted, not plotted
        let mut r = state(0, 999_000_000);
        r.flags = FLAG_REHEARSAL;
        m.state(&r);
        m.torque(&torque(&r, 1, 1, 1, FLAG_REHEARSAL));
        feed(&mut m, 0..100);
        let now = 1_000_000_000 + 100 * P;
        let s = m.snapshot(now, 1000);
        assert_eq!(s.counters.states, 100);
        assert_eq!(s.counters.torques, 100);
        assert_eq!(s.counters.pairer.rehearsals, 2);
        assert_eq!(s.counters.pairer.states_lost, 0);
        assert_eq!(s.counters.pairer.plant_incarnations, 1);
        assert_eq!(s.counters.qp_sweeps_max, 4);
        assert_eq!(s.counters.qp_limit_hits, 1);
        assert_eq!(s.theta.len(), 100);
        assert_eq!(s.last_state.map(|l| l.seq), Some(99));
        // latency 1000 + k for k in 0..100: nearest rank 50 → k = 49, rank 99 → k = 98
        let sum = |row: usize| s.latency[row].expect("samples");
        assert_eq!(
            sum(0),
            Summary {
                n: 100,
                p50: 1049,
                p99: 1098,
                max: 1099
            }
        );
        assert_eq!(
            (sum(1).p50, sum(1).p99, sum(1).max),
            (10_049, 10_098, 10_099)
        );
        assert_eq!((sum(2).p50, sum(2).p99, sum(2).max), (49, 98, 99));
        assert_eq!((sum(3).p50, sum(3).max), (11_098, 11_198));
        // the first state has no predecessor: 99 period errors, all 1000 ns
        assert_eq!(
            sum(4),
            Summary {
                n: 99,
                p50: 1000,
                p99: 1000,
                max: 1000
            }
        );
        // time relative to now: the last θ point (k = 99, published 10 ms − 99 µs before now)
        let (t, v) = *s.theta.last().unwrap();
        assert!((v - 0.99).abs() < 1e-12);
        assert!(t < 0.0 && t > -0.01, "{t}");
    }

    #[test]
    fn samples_older_than_the_window_are_evicted_and_figures_follow() {
        // a 0.5 s window over 1 s of cycles: only the last 50 remain
        let mut m = Model::new(500_000_000, 1000);
        feed(&mut m, 0..100);
        let now = 1_000_000_000 + 100 * P;
        let s = m.snapshot(now, 1000);
        // states published at 1 s + k·10 ms + k µs >= now − 0.5 s = 1.5 s: k >= 50 (k = 50 is
        // 50 µs late, so inside)
        assert_eq!(s.theta.len(), 50);
        assert_eq!(s.latency[2].unwrap().n, 50);
        assert_eq!(s.latency[2].unwrap().p50, 74); // compute k for k in 50..100
        assert_eq!(s.counters.qp_limit_hits, 0, "cycle 42 left the window");
        // the counters of the whole attachment stay
        assert_eq!(s.counters.states, 100);
        // long after: nothing held
        m.evict(now + 10_000_000_000);
        assert_eq!(m.held(), 0);
        let s = m.snapshot(now + 10_000_000_000, 1000);
        assert!(s.latency.iter().all(Option::is_none));
        assert!(s.theta.is_empty());
    }

    #[test]
    fn the_cap_bounds_every_series() {
        let mut m = Model::new(u64::MAX, 10);
        feed(&mut m, 0..100);
        assert_eq!(m.held(), 6 * 10);
    }

    #[test]
    fn a_window_of_whole_seconds_is_shown_whole() {
        for s in [1_u64, 7, 10, 60, 600] {
            let mut m = Model::new(s * 1_000_000_000, 10);
            let w = m.snapshot(0, 10).window_s;
            assert_eq!(w.to_string(), s.to_string());
            assert_eq!((-w / 2.0).to_string(), format!("-{}", s as f64 / 2.0));
        }
    }

    #[test]
    fn gaps_and_restarts_are_counted_and_break_the_period_error() {
        let mut m = Model::new(10_000_000_000, 1000);
        feed(&mut m, 0..10);
        feed(&mut m, 15..20); // 5 states and 5 torques lost
        let mut s = state(0, 2_000_000_000);
        s.incarnation = 8; // a restarted plant
        m.state(&s);
        let snap = m.snapshot(2_000_000_000, 1000);
        assert_eq!(snap.counters.pairer.states_lost, 5);
        assert_eq!(snap.counters.pairer.torques_lost, 5);
        assert_eq!(snap.counters.pairer.plant_incarnations, 2);
        // 9 consecutive pairs in 0..10, 4 in 15..20, none across the gap or the restart
        assert_eq!(snap.latency[4].unwrap().n, 13);
    }

    #[test]
    fn a_refusal_is_counted_and_not_plotted() {
        let mut m = Model::new(10_000_000_000, 1000);
        let s = state(0, 1_000_000_000);
        m.state(&s);
        m.torque(&torque(&s, 1, 1, 1, FLAG_REFUSAL));
        let snap = m.snapshot(1_000_000_000, 1000);
        assert_eq!((snap.counters.refusals, snap.counters.torques), (1, 0));
        assert!(snap.u.is_empty());
    }
}
