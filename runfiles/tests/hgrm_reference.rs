//! The `.hgrm` files equal the reference: the Java HdrHistogram `HistogramLogProcessor`'s output
//! for the same interval log.
//!
//! Fixture: `data/compute_ns.hlog`, the controller's compute times of a committed 1000-cycle run
//! (`docs/results/runs/ppid`), and `data/compute_ns.java.hgrm`, made from it with Debian's
//! libhdrhistogram-java 2.1.11:
//! `java -cp /usr/share/java/hdrhistogram.jar org.HdrHistogram.HistogramLogProcessor -i
//! compute_ns.hlog -tag compute_ns -outputValueUnitRatio 1 -o compute_ns.java`.

use std::path::Path;

/// The rows that carry numbers: the percentile rows and the `#[Mean …]`, `#[Max …]`,
/// `#[Buckets …]` footer (the reference adds two header lines of its own before the columns).
fn rows(text: &str) -> Vec<String> {
    text.lines()
        .filter(|l| {
            let t = l.trim_start();
            t.starts_with(|c: char| c.is_ascii_digit())
                || t.starts_with("#[Mean")
                || t.starts_with("#[Max")
                || t.starts_with("#[Buckets")
        })
        .map(|l| l.trim_end().to_string())
        .collect()
}

#[test]
fn hgrm_rows_equal_the_java_histogram_log_processor_for_the_same_hlog() {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let h = runfiles::hist::read_hlog_total(&data.join("compute_ns.hlog"), "compute_ns").unwrap();
    assert_eq!(h.len(), 1000);
    let ours = rows(&runfiles::hist::hgrm_of(&h));
    let java = rows(&std::fs::read_to_string(data.join("compute_ns.java.hgrm")).unwrap());
    assert!(java.len() > 50, "reference rows: {}", java.len());
    for (i, (a, b)) in ours.iter().zip(&java).enumerate() {
        assert_eq!(a, b, "row {i} differs");
    }
    assert_eq!(ours.len(), java.len());
}

#[test]
fn the_p90_row_is_the_p90_of_the_report() {
    // where n·q is a whole number the row is that rank, as report.json's p90 (value_at_quantile)
    let mut h = hdrhistogram::Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3).unwrap();
    for v in 1..=10u64 {
        h.record(v * 1000).unwrap();
    }
    let rows = runfiles::hist::percentile_rows(&h);
    let at = |p: f64| rows.iter().find(|r| r.1 == p).map(|r| r.0);
    assert_eq!(at(30.0), Some(h.highest_equivalent(3000)), "{rows:?}");
    assert_eq!(
        at(90.0),
        Some(h.highest_equivalent(h.value_at_quantile(0.9)))
    );
    assert_eq!(rows.last().map(|r| (r.1, r.2)), Some((100.0, 10)));
}
