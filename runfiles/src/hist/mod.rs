//! Latency histograms: one [`Hist`] per metric, each with a fixed `&'static str` name (the
//! metric names of the vocabulary, e.g. `"wake_lateness"`, `"round_trip"`).
//!
//! All values are nanoseconds of `CLOCK_MONOTONIC` (`runtime::clock::now_ns`). Range
//! [`LOWEST_NS`]..=[`HIGHEST_NS`] (1 ns .. 60 s) at [`SIGFIG`] = 3 significant digits, i.e. a
//! value is stored with a relative error of at most 0.1 %.
//!
//! # Interval log without allocation in the loop
//!
//! The `.hlog` interval log needs one histogram per interval (e.g. per second of run time).
//! A ring of interval histograms would cost ~220 KiB each at this range and precision, so
//! instead every recorded value is also appended to a raw buffer preallocated (and
//! pre-faulted) at construction with the capacity the caller gives (the expected number of
//! records, e.g. one per cycle), and [`Hist::tick`] marks interval boundaries into a second
//! preallocated buffer. The interval histograms are built only after the loop, in
//! [`Hist::write_hlog`]. Both `record` and `tick` only write into memory that already exists;
//! values beyond the raw capacity still go into the whole-run histogram (and the `.hgrm` /
//! summary) but are missing from the interval log, which says so in a comment
//! ([`Hist::raw_dropped`]).

use std::path::Path;
use std::time::{Duration, SystemTime};

use anyhow::{Context, Result};
use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};

use crate::monotonic_ns as now_ns;

mod hgrm;
mod hlog;

pub use hgrm::{hgrm_of, percentile_rows};
pub use hlog::{LoggedInterval, hlog_set_bytes, read_hlog, read_hlog_total, write_hlog_set};

/// Smallest distinguishable value (ns).
pub const LOWEST_NS: u64 = 1;
/// Largest trackable value (ns) = 60 s; larger values are saturated to it and counted.
pub const HIGHEST_NS: u64 = 60_000_000_000;
/// Significant decimal digits kept for every value.
pub const SIGFIG: u8 = 3;
/// Default interval of the `.hlog` (ns): one second.
pub const DEFAULT_INTERVAL_NS: u64 = 1_000_000_000;

/// Percentile summary of one [`Hist`]; all values in ns (`CLOCK_MONOTONIC`), as stored by the
/// histogram (a percentile is the highest value equivalent to the recorded one at 3
/// significant digits).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct Summary {
    /// Number of recorded values.
    pub count: u64,
    /// Smallest recorded value (ns); 0 when empty.
    pub min: u64,
    /// Arithmetic mean (ns); 0 when empty.
    pub mean: f64,
    /// Median (ns).
    pub p50: u64,
    /// 90th percentile (ns).
    pub p90: u64,
    /// 99th percentile (ns).
    pub p99: u64,
    /// 99.9th percentile (ns).
    pub p999: u64,
    /// Largest recorded value (ns).
    pub max: u64,
}

#[derive(Debug, Clone, Copy)]
struct Mark {
    /// Number of raw values recorded before this boundary.
    end_index: usize,
    /// Time of the boundary (ns, CLOCK_MONOTONIC).
    end_ns: u64,
}

/// Writes one byte per 4 KiB page of `v`'s spare capacity, so the pages are resident before the
/// loop instead of being faulted in by the first `push` (a fresh allocation may be lazily mapped).
fn prefault<T>(v: &mut Vec<T>) {
    let spare = v.spare_capacity_mut();
    let bytes = std::mem::size_of_val(spare);
    let base = spare.as_mut_ptr().cast::<u8>();
    let mut off = 0;
    while off < bytes {
        // SAFETY: off < size of the spare capacity, which is allocated (uninitialised) memory.
        unsafe { std::ptr::write_volatile(base.add(off), 0) };
        off += 4096;
    }
}

/// One named latency histogram (whole run) plus the data for its interval log.
#[derive(Debug)]
pub struct Hist {
    name: &'static str,
    h: Histogram<u64>,
    raw: Vec<u64>,
    marks: Vec<Mark>,
    interval_ns: u64,
    start_ns: u64,
    start_wall: SystemTime,
    interval_start_ns: u64,
    saturated: u64,
    raw_dropped: u64,
    marks_dropped: u64,
}

impl Summary {
    /// The summary of any histogram of ns values (all zero when it is empty).
    pub fn of(h: &Histogram<u64>) -> Self {
        if h.is_empty() {
            return Summary {
                count: 0,
                min: 0,
                mean: 0.0,
                p50: 0,
                p90: 0,
                p99: 0,
                p999: 0,
                max: 0,
            };
        }
        Summary {
            count: h.len(),
            min: h.min(),
            mean: h.mean(),
            p50: h.value_at_quantile(0.50),
            p90: h.value_at_quantile(0.90),
            p99: h.value_at_quantile(0.99),
            p999: h.value_at_quantile(0.999),
            max: h.max(),
        }
    }
}

impl Hist {
    /// Creates the histogram before the loop, with one-second intervals.
    ///
    /// `capacity` is the number of values kept for the interval log (e.g. the number of cycles
    /// planned, 8 bytes each); the interval start time is now. Allocates and pre-faults all
    /// memory.
    pub fn new(name: &'static str, capacity: usize) -> Result<Self> {
        Self::with_interval(name, capacity, DEFAULT_INTERVAL_NS)
    }

    /// As [`Hist::new`] with an interval length of `interval_ns` (> 0) for [`Hist::tick`].
    pub fn with_interval(name: &'static str, capacity: usize, interval_ns: u64) -> Result<Self> {
        anyhow::ensure!(interval_ns > 0, "histogram {name}: interval must be > 0 ns");
        let mut h = Histogram::<u64>::new_with_bounds(LOWEST_NS, HIGHEST_NS, SIGFIG)
            .with_context(|| format!("histogram {name}: creating 1 ns..60 s, 3 digits"))?;
        h.auto(false);
        h.reset(); // writes every counter: the pages are resident before the loop
        let mut raw: Vec<u64> = Vec::with_capacity(capacity);
        prefault(&mut raw);
        // Room for 1024 intervals; ticks beyond it merge into the last interval.
        let mut marks: Vec<Mark> = Vec::with_capacity(1024);
        prefault(&mut marks);
        let start_ns = now_ns();
        Ok(Self {
            name,
            h,
            raw,
            marks,
            interval_ns,
            start_ns,
            start_wall: SystemTime::now(),
            interval_start_ns: start_ns,
            saturated: 0,
            raw_dropped: 0,
            marks_dropped: 0,
        })
    }

    /// The histogram of a loop that runs `capacity` cycles (values kept) of `period_ns`: as
    /// [`Hist::new`], with room for one interval boundary per [`DEFAULT_INTERVAL_NS`] of the
    /// run plus 4. The one set-up both processes and the probe use.
    pub fn for_run(name: &'static str, capacity: usize, period_ns: u64) -> Result<Self> {
        let mut h = Self::new(name, capacity)?;
        let run_ns = (capacity as u64).saturating_mul(period_ns);
        h.reserve_intervals((run_ns / DEFAULT_INTERVAL_NS + 4) as usize);
        Ok(h)
    }

    /// Reserves room for `intervals` interval boundaries (default 1024). Call before the loop.
    pub fn reserve_intervals(&mut self, intervals: usize) {
        self.marks
            .reserve(intervals.saturating_sub(self.marks.len()));
        prefault(&mut self.marks);
    }

    /// Records one value in ns. Allocation-free and never panics: a value above
    /// [`HIGHEST_NS`] is recorded as [`HIGHEST_NS`] and counted in [`Hist::saturated`].
    #[inline]
    pub fn record(&mut self, v_ns: u64) {
        let v = if v_ns > HIGHEST_NS {
            self.saturated += 1;
            HIGHEST_NS
        } else {
            v_ns
        };
        self.h.saturating_record(v);
        if self.raw.len() < self.raw.capacity() {
            self.raw.push(v);
        } else {
            self.raw_dropped += 1;
        }
    }

    /// Closes the current interval of the interval log if at least one interval length has
    /// passed since it started; call it from the loop (e.g. once per cycle) with the current
    /// time. Allocation-free.
    #[inline]
    pub fn tick(&mut self, now_ns: u64) {
        if now_ns.saturating_sub(self.interval_start_ns) >= self.interval_ns {
            self.close_interval(now_ns);
        }
    }

    /// Closes the current interval unconditionally (e.g. at the end of the loop).
    /// Allocation-free.
    pub fn close_interval(&mut self, now_ns: u64) {
        let mark = Mark {
            end_index: self.raw.len(),
            end_ns: now_ns,
        };
        if self.marks.len() < self.marks.capacity() {
            self.marks.push(mark);
        } else if let Some(last) = self.marks.last_mut() {
            // Out of room: extend the last interval instead of allocating.
            *last = mark;
            self.marks_dropped += 1;
        }
        self.interval_start_ns = now_ns;
    }

    /// The metric name given at construction.
    pub fn name(&self) -> &'static str {
        self.name
    }

    /// Number of recorded values.
    pub fn count(&self) -> u64 {
        self.h.len()
    }

    /// Number of values above [`HIGHEST_NS`] that were recorded as [`HIGHEST_NS`].
    pub fn saturated(&self) -> u64 {
        self.saturated
    }

    /// Number of values that did not fit the raw capacity (missing from the interval log only).
    pub fn raw_dropped(&self) -> u64 {
        self.raw_dropped
    }

    /// Number of interval boundaries that were merged into the previous interval for lack of
    /// room (see [`Hist::reserve_intervals`]).
    pub fn marks_dropped(&self) -> u64 {
        self.marks_dropped
    }

    /// The whole-run histogram.
    pub fn histogram(&self) -> &Histogram<u64> {
        &self.h
    }

    /// Percentile summary of the whole run.
    pub fn summary(&self) -> Summary {
        Summary::of(&self.h)
    }

    /// The percentile distribution in the text format HdrHistogram's
    /// `outputPercentileDistribution` / `HistogramLogProcessor` print (`.hgrm`), with values in
    /// ns (unit ratio 1), 5 percentile ticks per half distance:
    ///
    /// ```text
    ///        Value     Percentile TotalCount 1/(1-Percentile)
    ///
    ///     1000.000 0.000000000000          1           1.00
    ///     ...
    ///  1000447.000 1.000000000000      10000
    /// #[Mean    =   500500.000, StdDeviation   =   288675.000]
    /// #[Max     =  1000447.000, Total count    =        10000]
    /// #[Buckets =           26, SubBuckets     =         2048]
    /// ```
    pub fn hgrm_string(&self) -> String {
        hgrm_of(&self.h)
    }

    /// Writes [`Hist::hgrm_string`] to `path`.
    pub fn write_hgrm(&self, path: &Path) -> Result<()> {
        std::fs::write(path, self.hgrm_string())
            .with_context(|| format!("writing histogram {} to {}", self.name, path.display()))
    }

    /// Writes the interval log of this histogram to `path` (see [`write_hlog_set`]).
    pub fn write_hlog(&self, path: &Path) -> Result<()> {
        write_hlog_set(path, &[self])
    }

    /// Builds this histogram's interval histograms: (start offset from `base_ns`, duration,
    /// histogram). An interval still open is closed at the current time. Allocates.
    fn intervals(&self, base_ns: u64) -> Result<Vec<(Duration, Duration, Histogram<u64>)>> {
        let mut marks = self.marks.clone();
        if marks.last().map_or(0, |m| m.end_index) < self.raw.len() {
            marks.push(Mark {
                end_index: self.raw.len(),
                end_ns: now_ns().max(self.interval_start_ns),
            });
        }
        let mut scratch = Histogram::<u64>::new_with_bounds(LOWEST_NS, HIGHEST_NS, SIGFIG)
            .with_context(|| format!("histogram {}: interval histogram", self.name))?;
        let mut out = Vec::with_capacity(marks.len());
        let (mut begin_index, mut begin_ns) = (0usize, self.start_ns);
        for m in marks {
            scratch.reset();
            for &v in &self.raw[begin_index..m.end_index] {
                scratch.saturating_record(v);
            }
            out.push((
                Duration::from_nanos(begin_ns.saturating_sub(base_ns)),
                Duration::from_nanos(m.end_ns.saturating_sub(begin_ns)),
                scratch.clone(),
            ));
            begin_index = m.end_index;
            begin_ns = m.end_ns;
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::hgrm::java_fixed;
    use super::*;

    #[test]
    fn java_fixed_rounds_the_shortest_decimal_half_up_as_java_does() {
        assert_eq!(java_fixed(0.9997802734375, 12), "0.999780273438");
        assert_eq!(java_fixed(0.5, 12), "0.500000000000");
        assert_eq!(java_fixed(1.0, 12), "1.000000000000");
        assert_eq!(java_fixed(4551.111, 2), "4551.11");
        assert_eq!(java_fixed(0.125, 2), "0.13");
        assert_eq!(java_fixed(9.995, 2), "10.00");
        assert_eq!(java_fixed(15863.0, 3), "15863.000");
        assert_eq!(java_fixed(0.0, 3), "0.000");
        assert_eq!(java_fixed(0.0004, 3), "0.000");
        assert_eq!(java_fixed(0.0005, 3), "0.001");
        assert_eq!(java_fixed(-2.5, 0), "-3");
        assert_eq!(java_fixed(123456789.0, 0), "123456789");
        assert_eq!(java_fixed(f64::INFINITY, 2), "Infinity");
    }

    #[test]
    fn a_one_metric_hlog_is_untagged_and_its_header_names_the_unit() {
        let dir = std::env::temp_dir().join(format!("hlog-unit-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut ns = Hist::new("compute_ns", 10).unwrap();
        let mut sweeps = Hist::new("qp_sweeps", 10).unwrap();
        for v in [100, 200, 300] {
            ns.record(v);
            sweeps.record(v / 100);
        }
        ns.write_hlog(&dir.join("a.hlog")).unwrap();
        sweeps.write_hlog(&dir.join("b.hlog")).unwrap();
        write_hlog_set(&dir.join("c.hlog"), &[&ns, &sweeps]).unwrap();
        let text = |f: &str| std::fs::read_to_string(dir.join(f)).unwrap();
        let data = |t: &str| {
            t.lines()
                .filter(|l| !l.starts_with('#') && !l.starts_with('"'))
                .map(str::to_string)
                .collect::<Vec<_>>()
        };
        let (a, b, c) = (text("a.hlog"), text("b.hlog"), text("c.hlog"));
        assert!(
            a.starts_with("#pendulum-rt interval log of compute_ns; values in ns"),
            "{a}"
        );
        assert!(b.contains("values are counts (not ns)"), "{b}");
        assert!(!data(&a).is_empty() && data(&a).iter().all(|l| !l.starts_with("Tag=")));
        assert!(data(&c).iter().all(|l| l.starts_with("Tag=")), "{c}");
        // and it reads back whole, untagged or tagged
        assert_eq!(
            read_hlog_total(&dir.join("a.hlog"), "compute_ns")
                .unwrap()
                .len(),
            3
        );
        assert_eq!(
            read_hlog_total(&dir.join("c.hlog"), "qp_sweeps")
                .unwrap()
                .len(),
            3
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn saturates_and_counts() {
        let mut h = Hist::new("t", 10).unwrap();
        h.record(u64::MAX);
        h.record(0);
        h.record(5);
        assert_eq!(h.count(), 3);
        assert_eq!(h.saturated(), 1);
        assert!(h.summary().max >= HIGHEST_NS);
        assert_eq!(h.summary().min, 0);
    }

    #[test]
    fn raw_overflow_keeps_whole_run() {
        let mut h = Hist::new("t", 2).unwrap();
        for v in 1..=5 {
            h.record(v);
        }
        assert_eq!(h.count(), 5);
        assert_eq!(h.raw_dropped(), 3);
    }

    #[test]
    fn intervals_split_at_ticks() {
        let mut h = Hist::with_interval("t", 100, 10).unwrap();
        let t0 = h.start_ns;
        h.record(1);
        h.tick(t0 + 5); // not yet
        h.record(2);
        h.tick(t0 + 10); // closes [1,2]
        h.record(3);
        h.close_interval(t0 + 12);
        let iv = h.intervals(t0).unwrap();
        assert_eq!(iv.len(), 2);
        assert_eq!(iv[0].2.len(), 2);
        assert_eq!(iv[1].2.len(), 1);
        assert_eq!(iv[0].1, Duration::from_nanos(10));
        assert_eq!(iv[1].0, Duration::from_nanos(10));
    }
}
