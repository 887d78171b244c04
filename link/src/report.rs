//! What a link measures for `link-<host>.json` (runtime::report::LinkReport, whose docs define
//! every field): its own time per sample and its CPU time.

use hdrhistogram::Histogram;
use runtime::report::LinkHop;

/// The link's own time per forwarded sample, CLOCK_MONOTONIC, ns (3 significant digits).
#[derive(Debug)]
pub struct Hops {
    /// From the sample taken from iceoryx2 to zenoh's `put` returned (encode + put).
    pub to_network: Histogram<u64>,
    /// From the zenoh callback's entry to iceoryx2's notify returned (decode + loan + send +
    /// notify).
    pub from_network: Histogram<u64>,
}

impl Hops {
    pub fn new() -> Self {
        let h = || Histogram::new_with_bounds(1, 60_000_000_000, 3).expect("valid bounds");
        Self {
            to_network: h(),
            from_network: h(),
        }
    }
}

/// Count and quantiles of one [`Hops`] histogram, ns (0 when empty).
pub fn quantiles(h: &Histogram<u64>) -> LinkHop {
    LinkHop {
        count: h.len(),
        p50: h.value_at_quantile(0.5),
        p99: h.value_at_quantile(0.99),
        max: h.max(),
    }
}

/// CPU time of this process so far (user + system, all threads), s.
pub fn cpu_seconds() -> f64 {
    let mut ru = std::mem::MaybeUninit::<libc::rusage>::zeroed();
    // SAFETY: getrusage writes one rusage into the valid, writable buffer.
    let rc = unsafe { libc::getrusage(libc::RUSAGE_SELF, ru.as_mut_ptr()) };
    if rc != 0 {
        return 0.0;
    }
    // SAFETY: initialised by the successful call above (and zeroed before).
    let ru = unsafe { ru.assume_init() };
    let tv = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    tv(ru.ru_utime) + tv(ru.ru_stime)
}
