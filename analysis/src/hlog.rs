//! Reading the `.hlog` interval logs the runtime writes (every value of a run, ns, 3
//! significant digits).

use std::path::Path;

use anyhow::Result;
use hdrhistogram::Histogram;
use runfiles::hist::Summary;

/// An empty histogram with the runtime's range (1 ns .. 60 s, 3 digits).
pub fn empty() -> Histogram<u64> {
    Histogram::new_with_bounds(
        runfiles::hist::LOWEST_NS,
        runfiles::hist::HIGHEST_NS,
        runfiles::hist::SIGFIG,
    )
    .expect("valid bounds")
}

/// Adds every interval tagged `tag` (or untagged) of the interval log at `path`
/// ([`runfiles::hist::read_hlog_total`]); an error names the file.
pub fn read(path: &Path, tag: &str) -> Result<Histogram<u64>> {
    runfiles::hist::read_hlog_total(path, tag)
}

/// The summary of `h` (count, percentiles, max, mean; ns), as the runtime computes it.
pub fn summary(h: &Histogram<u64>) -> Summary {
    Summary::of(h)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_interval_log_written_by_the_runtime_reads_back_exactly() {
        let dir = std::env::temp_dir().join(format!("compare-hlog-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut h = runfiles::hist::Hist::new("compute_ns", 1000).unwrap();
        for v in [1200u64, 1300, 5000, 7, 250_000] {
            h.record(v);
        }
        h.close_interval(runfiles::monotonic_ns());
        h.record(900);
        let path = dir.join("compute_ns.hlog");
        h.write_hlog(&path).unwrap();
        let back = read(&path, "compute_ns").unwrap();
        assert_eq!(summary(&back), h.summary());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
