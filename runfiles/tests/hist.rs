//! `hist::Hist`: summary of known values, the `.hgrm` text and the `.hlog` interval log.

use runfiles::hist::{HIGHEST_NS, Hist};

fn temp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("runtime-hist-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// 1..=1000 ns: below 2048, so stored exactly at 3 significant digits.
fn known() -> Hist {
    let mut h = Hist::new("round_trip", 2000).unwrap();
    for v in 1..=1000 {
        h.record(v);
    }
    h
}

#[test]
fn summary_matches_known_values() {
    let s = known().summary();
    assert_eq!(s.count, 1000);
    assert_eq!(s.min, 1);
    assert_eq!(s.max, 1000);
    assert!((s.mean - 500.5).abs() < 1e-9, "{s:?}");
    assert_eq!(s.p50, 500);
    assert_eq!(s.p90, 900);
    assert_eq!(s.p99, 990);
    assert_eq!(s.p999, 999);
    let j = serde_json::to_string(&s).unwrap();
    assert_eq!(
        serde_json::from_str::<runfiles::hist::Summary>(&j).unwrap(),
        s
    );
}

#[test]
fn large_values_saturate() {
    let mut h = Hist::new("x", 10).unwrap();
    h.record(HIGHEST_NS + 1);
    h.record(u64::MAX);
    h.record(HIGHEST_NS);
    assert_eq!(h.saturated(), 2);
    assert_eq!(h.count(), 3);
    assert_eq!(
        h.summary().max,
        h.histogram().highest_equivalent(HIGHEST_NS)
    );
}

#[test]
fn hgrm_parses_and_counts_all_records() {
    let h = known();
    let path = temp("known.hgrm");
    h.write_hgrm(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split_whitespace().collect();
    assert_eq!(
        header,
        ["Value", "Percentile", "TotalCount", "1/(1-Percentile)"]
    );
    assert_eq!(lines.next(), Some(""));
    let mut rows = Vec::new();
    let mut footer = Vec::new();
    for l in lines {
        if l.starts_with("#[") {
            footer.push(l);
            continue;
        }
        let f: Vec<&str> = l.split_whitespace().collect();
        let value: f64 = f[0].parse().unwrap();
        let pct: f64 = f[1].parse().unwrap();
        let count: u64 = f[2].parse().unwrap();
        rows.push((value, pct, count));
        if pct < 1.0 {
            let inv: f64 = f[3].parse().unwrap();
            assert!((inv - 1.0 / (1.0 - pct)).abs() < 0.01 * inv.max(1.0));
        } else {
            assert_eq!(f.len(), 3, "the 100% line has no 1/(1-p)");
        }
    }
    assert!(rows.len() > 20);
    assert!(
        rows.windows(2)
            .all(|w| w[0].0 <= w[1].0 && w[0].1 <= w[1].1 && w[0].2 <= w[1].2)
    );
    let last = rows.last().unwrap();
    assert_eq!(last.2, 1000, "last line's TotalCount");
    assert_eq!(last.1, 1.0);
    assert_eq!(last.0, 1000.0);
    assert_eq!(footer.len(), 3, "{footer:?}");
    assert!(
        footer[0].starts_with("#[Mean    =      500.500, StdDeviation   ="),
        "{}",
        footer[0]
    );
    assert!(
        footer[1].ends_with("Total count    =         1000]"),
        "{}",
        footer[1]
    );
    assert!(
        footer[2].contains("SubBuckets     =         2048"),
        "{}",
        footer[2]
    );
}

#[test]
fn hlog_written_and_readable() {
    let mut a = Hist::with_interval("state_latency", 100, 1_000).unwrap();
    let mut b = Hist::with_interval("round_trip", 100, 1_000).unwrap();
    let t0 = runfiles::monotonic_ns();
    for i in 0..30u64 {
        a.record(100 + i);
        b.record(1_000 + i);
        if i % 10 == 9 {
            a.close_interval(t0 + i * 1_000);
            b.close_interval(t0 + i * 1_000);
        }
    }
    let path = temp("run.hlog");
    runfiles::hist::write_hlog_set(&path, &[&a, &b]).unwrap();
    let single = temp("one.hlog");
    a.write_hlog(&single).unwrap();
    assert!(std::fs::metadata(&single).unwrap().len() > 0);

    let bytes = std::fs::read(&path).unwrap();
    assert!(!bytes.is_empty());
    let text = String::from_utf8(bytes.clone()).unwrap();
    assert!(text.contains("#[StartTime: "), "{text}");
    assert!(text.contains("Tag=state_latency,"), "{text}");
    let mut totals = std::collections::HashMap::new();
    let mut n = 0;
    for i in runfiles::hist::read_hlog(&path).unwrap() {
        *totals.entry(i.tag).or_insert(0) += i.histogram.len();
        n += 1;
    }
    assert_eq!(n, 6, "3 intervals per histogram:\n{text}");
    assert_eq!(totals[&Some("state_latency".to_string())], 30);
    assert_eq!(totals[&Some("round_trip".to_string())], 30);
}

#[test]
fn a_malformed_interval_log_is_an_error_naming_the_file() {
    let dir = std::env::temp_dir().join(format!("hist-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bad.hlog");
    std::fs::write(
        &path,
        "#[StartTime: 1.0 (seconds since epoch)]\nTag=x,0.000,1.000,5.0,!!!not-base64\n",
    )
    .unwrap();
    let e = format!("{:#}", runfiles::hist::read_hlog(&path).unwrap_err());
    assert!(e.contains("bad.hlog"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
