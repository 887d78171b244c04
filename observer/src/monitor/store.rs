//! The monitor's pure parts: a time window of samples ([`Series`]), the percentiles over it
//! ([`summarize`]) and the thinning of a series for a chart ([`envelope`]). No terminal, no
//! shared memory: everything here is tested with known inputs.

use std::collections::VecDeque;

/// The most samples one [`Series`] keeps, whatever the window: at a 1 ms period that is
/// 200 s of one sample per cycle (a longer `--window-s` then shows the newest 200 000).
pub const MAX_PER_SERIES: usize = 200_000;

/// Samples `(t_ns, value)` in arrival order (`t_ns` a CLOCK_MONOTONIC time), bounded twice:
/// [`Series::evict_before`] drops those older than a cut-off, and [`Series::push`] drops the
/// oldest once `cap` are held.
#[derive(Debug, Clone)]
pub struct Series<T> {
    buf: VecDeque<(u64, T)>,
    cap: usize,
}

impl<T: Copy> Series<T> {
    /// An empty series holding at most `cap` samples (at least 1).
    pub fn new(cap: usize) -> Self {
        Self {
            buf: VecDeque::new(),
            cap: cap.max(1),
        }
    }

    /// Appends a sample, dropping the oldest if the series is full.
    pub fn push(&mut self, t_ns: u64, v: T) {
        if self.buf.len() == self.cap {
            self.buf.pop_front();
        }
        self.buf.push_back((t_ns, v));
    }

    /// Drops the samples from the front whose time is before `cutoff_ns` (the samples of one
    /// publisher arrive in time order, so the front is the oldest).
    pub fn evict_before(&mut self, cutoff_ns: u64) {
        while self.buf.front().is_some_and(|&(t, _)| t < cutoff_ns) {
            self.buf.pop_front();
        }
    }

    /// Samples held.
    pub fn len(&self) -> usize {
        self.buf.len()
    }

    /// True when no sample is held.
    pub fn is_empty(&self) -> bool {
        self.buf.is_empty()
    }

    /// The samples, oldest first.
    pub fn iter(&self) -> impl DoubleEndedIterator<Item = (u64, T)> + ExactSizeIterator + '_ {
        self.buf.iter().copied()
    }
}

/// Nearest-rank percentiles of a set of values: the p-th percentile is the smallest value
/// such that at least p % of the values are less than or equal to it (the value at rank
/// ⌈p/100 · n⌉ in ascending order), so every figure is one of the measured values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Summary {
    /// Number of values.
    pub n: usize,
    /// Median (nearest rank).
    pub p50: u64,
    /// 99th percentile (nearest rank).
    pub p99: u64,
    /// Largest value.
    pub max: u64,
}

/// The 0-based index of the nearest-rank `num/den` quantile of `n > 0` sorted values.
fn rank_index(n: usize, num: usize, den: usize) -> usize {
    (n * num).div_ceil(den).max(1) - 1
}

/// The [`Summary`] of `values` (reordered in place, in O(n)); `None` when empty.
pub fn summarize(values: &mut [u64]) -> Option<Summary> {
    let n = values.len();
    if n == 0 {
        return None;
    }
    let max = values.iter().copied().max().expect("not empty");
    let i99 = rank_index(n, 99, 100);
    let (_, &mut p99, _) = values.select_nth_unstable(i99);
    // everything before i99 is <= p99, and the median's index is at most i99
    let i50 = rank_index(n, 50, 100);
    let (_, &mut p50, _) = values[..=i99].select_nth_unstable(i50);
    Some(Summary { n, p50, p99, max })
}

/// Thins `points` (in x order) for a chart of about `buckets` columns: the points are cut
/// into `buckets` runs of consecutive points and each run keeps its lowest and its highest
/// point, in their order, so that no spike disappears. At most `2 · buckets` points are
/// returned; fewer points than that come back unchanged.
pub fn envelope(points: &[(f64, f64)], buckets: usize) -> Vec<(f64, f64)> {
    let buckets = buckets.max(1);
    if points.len() <= 2 * buckets {
        return points.to_vec();
    }
    let run = points.len().div_ceil(buckets);
    let mut out = Vec::with_capacity(2 * buckets);
    for chunk in points.chunks(run) {
        let (mut lo, mut hi) = (0, 0);
        for (i, p) in chunk.iter().enumerate() {
            if p.1 < chunk[lo].1 {
                lo = i;
            }
            if p.1 > chunk[hi].1 {
                hi = i;
            }
        }
        let (a, b) = if lo <= hi { (lo, hi) } else { (hi, lo) };
        out.push(chunk[a]);
        if b != a {
            out.push(chunk[b]);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 1..=n in a scrambled order (a fixed permutation: 7919 is prime and does not divide n).
    fn scrambled(n: u64) -> Vec<u64> {
        (0..n).map(|i| (i * 7919) % n + 1).collect()
    }

    #[test]
    fn percentiles_of_known_sets_are_exact() {
        let mut v = scrambled(100);
        assert_eq!(
            summarize(&mut v),
            Some(Summary {
                n: 100,
                p50: 50,
                p99: 99,
                max: 100
            })
        );
        let mut v = scrambled(1000);
        assert_eq!(
            summarize(&mut v),
            Some(Summary {
                n: 1000,
                p50: 500,
                p99: 990,
                max: 1000
            })
        );
        // rank ⌈0.5·3⌉ = 2 and ⌈0.99·3⌉ = 3
        assert_eq!(
            summarize(&mut [30, 10, 20]),
            Some(Summary {
                n: 3,
                p50: 20,
                p99: 30,
                max: 30
            })
        );
        // one outlier in 200: above the 99th percentile (rank 198), so only max shows it
        let mut v: Vec<u64> = (0..200)
            .map(|i| if i == 77 { 1_000_000 } else { 5 })
            .collect();
        assert_eq!(
            summarize(&mut v),
            Some(Summary {
                n: 200,
                p50: 5,
                p99: 5,
                max: 1_000_000
            })
        );
        // three in 200: rank 198 is one of them
        let mut v: Vec<u64> = (0..200)
            .map(|i| if i % 67 == 0 { 900 } else { 5 })
            .collect();
        assert_eq!(summarize(&mut v).map(|s| (s.p50, s.p99)), Some((5, 900)));
        assert_eq!(
            summarize(&mut [42]),
            Some(Summary {
                n: 1,
                p50: 42,
                p99: 42,
                max: 42
            })
        );
        assert_eq!(summarize(&mut []), None);
    }

    #[test]
    fn a_series_evicts_by_time_and_by_count() {
        let mut s = Series::new(1000);
        for t in 0..10u64 {
            s.push(t * 100, t as f64);
        }
        s.evict_before(450);
        let kept: Vec<u64> = s.iter().map(|(t, _)| t).collect();
        assert_eq!(kept, [500, 600, 700, 800, 900]);
        s.evict_before(450); // nothing more
        assert_eq!(s.len(), 5);
        s.evict_before(10_000);
        assert!(s.is_empty());

        let mut s = Series::new(3);
        for t in 0..5u64 {
            s.push(t, t);
        }
        let kept: Vec<u64> = s.iter().map(|(_, v)| v).collect();
        assert_eq!(kept, [2, 3, 4]);
    }

    #[test]
    fn the_envelope_keeps_every_extreme_and_bounds_the_points() {
        let few: Vec<(f64, f64)> = (0..10).map(|i| (i as f64, 0.0)).collect();
        assert_eq!(envelope(&few, 5), few);

        let mut pts: Vec<(f64, f64)> = (0..10_000).map(|i| (i as f64, (i % 7) as f64)).collect();
        pts[4321].1 = 100.0;
        pts[8765].1 = -50.0;
        let e = envelope(&pts, 100);
        assert!(e.len() <= 200, "{} points", e.len());
        assert!(e.contains(&(4321.0, 100.0)));
        assert!(e.contains(&(8765.0, -50.0)));
        // still in x order
        assert!(e.windows(2).all(|w| w[0].0 < w[1].0));
        // a flat run keeps a single point
        let flat = vec![(0.0, 1.0); 1000];
        assert_eq!(envelope(&flat, 10).len(), 10);
    }
}
