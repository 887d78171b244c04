//! The `.hgrm` percentile distribution, exactly as the Java `HistogramLogProcessor` prints it.

use std::fmt::Write as _;

use hdrhistogram::Histogram;

/// The percentile distribution of `h` as the Java `HistogramLogProcessor` prints it (its
/// `.hgrm` output, values unscaled, 3 decimals): the rows of [`percentile_rows`], then the mean,
/// standard deviation, maximum, total count, buckets and sub-buckets.
pub fn hgrm_of(h: &Histogram<u64>) -> String {
    let mut out = String::new();
    let _ = write!(
        out,
        "{:>12} {:>14} {:>10} {:>14}\n\n",
        "Value", "Percentile", "TotalCount", "1/(1-Percentile)"
    );
    for (value, percent, total) in percentile_rows(h) {
        let value = value as f64;
        let q = percent / 100.0;
        if percent != 100.0 {
            let _ = writeln!(
                out,
                "{:>12} {:>2} {:>10} {:>14}",
                java_fixed(value, 3),
                java_fixed(q, 12),
                total,
                java_fixed(1.0 / (1.0 - q), 2)
            );
        } else {
            let _ = writeln!(
                out,
                "{:>12} {:>2} {total:>10}",
                java_fixed(value, 3),
                java_fixed(q, 12)
            );
        }
    }
    let (mean, sd, max) = if h.is_empty() {
        (0.0, 0.0, 0.0)
    } else {
        let (mean, sd) = java_mean_sd(h);
        (mean, sd, h.max() as f64)
    };
    let (mean, sd, max) = (java_fixed(mean, 3), java_fixed(sd, 3), java_fixed(max, 3));
    let sub_buckets = (2 * 10u64.pow(u32::from(h.sigfig()))).next_power_of_two();
    let _ = writeln!(out, "#[Mean    = {mean:>12}, StdDeviation   = {sd:>12}]");
    let _ = writeln!(
        out,
        "#[Max     = {max:>12}, Total count    = {:>12}]",
        h.len()
    );
    let _ = writeln!(
        out,
        "#[Buckets = {:>12}, SubBuckets     = {sub_buckets:>12}]",
        h.buckets()
    );
    out
}

/// Mean and standard deviation of `h` as Java HdrHistogram's `getMean`/`getStdDeviation`
/// compute them: the median-equivalent value of each recorded bucket times its count, summed
/// in a double, divided by the total count once. (The Rust crate's `mean` divides every term
/// by the count before summing, which differs in the third decimal of the `.hgrm` footer.)
fn java_mean_sd(h: &Histogram<u64>) -> (f64, f64) {
    let n = h.len() as f64;
    let mut total = 0.0f64;
    for v in h.iter_recorded() {
        let m = h.median_equivalent(v.value_iterated_to());
        total += (m * v.count_at_value()) as f64;
    }
    let mean = total / n;
    let mut dev = 0.0f64;
    for v in h.iter_recorded() {
        let d = h.median_equivalent(v.value_iterated_to()) as f64 - mean;
        dev += d * d * v.count_at_value() as f64;
    }
    (mean, (dev / n).sqrt())
}

/// `x` with `decimals` digits after the point, rounded as Java's `String.format("%.Nf")` (which
/// the reference `HistogramLogProcessor` uses) rounds: the shortest decimal that reads back as
/// `x`, then half up. Rust's `{:.N}` rounds the exact binary value instead, which differs on
/// exact ties (0.9997802734375 → Java 0.999780273438, Rust 0.999780273437).
pub(super) fn java_fixed(x: f64, decimals: usize) -> String {
    if !x.is_finite() {
        return if x.is_nan() {
            "NaN".to_string()
        } else if x > 0.0 {
            "Infinity".to_string()
        } else {
            "-Infinity".to_string()
        };
    }
    let sci = format!("{:e}", x.abs());
    let (mantissa, exp) = sci.split_once('e').expect("{:e} has an exponent");
    let exp: i64 = exp.parse().expect("{:e}'s exponent is an integer");
    let digits: Vec<u8> = mantissa
        .bytes()
        .filter(u8::is_ascii_digit)
        .map(|b| b - b'0')
        .collect();
    // x = 0.d1d2d3… × 10^(exp + 1): keep the digits down to 10^-decimals
    let keep = exp + 1 + decimals as i64;
    let mut kept: Vec<u8> = (0..keep.max(0))
        .map(|i| digits.get(i as usize).copied().unwrap_or(0))
        .collect();
    let next = if keep < 0 {
        0
    } else {
        digits.get(keep as usize).copied().unwrap_or(0)
    };
    if next >= 5 {
        let mut i = kept.len();
        loop {
            if i == 0 {
                kept.insert(0, 1);
                break;
            }
            i -= 1;
            if kept[i] == 9 {
                kept[i] = 0;
            } else {
                kept[i] += 1;
                break;
            }
        }
    }
    while kept.len() <= decimals {
        kept.insert(0, 0);
    }
    let (int, frac) = kept.split_at(kept.len() - decimals);
    let text = |d: &[u8]| d.iter().map(|&d| char::from(b'0' + d)).collect::<String>();
    let mut s = String::new();
    if x.is_sign_negative() && kept.iter().any(|&d| d != 0) {
        s.push('-');
    }
    s.push_str(&text(int));
    if decimals > 0 {
        s.push('.');
        s.push_str(&text(frac));
    }
    s
}

/// The rows of the percentile distribution (`.hgrm`) of `h`, as the reference implementation
/// (Java HdrHistogram's `PercentileIterator` with 5 ticks per half distance, which
/// `HistogramLogProcessor` prints) computes them: (highest equivalent value, percentile level in
/// percent, total count up to the value). The levels are stepped in percent, as the reference
/// does; stepping in quantiles (`iter_quantiles`) accumulates a floating-point error
/// (0.30000000000000004) that, where n·q is a whole number, reports the next rank.
pub fn percentile_rows(h: &Histogram<u64>) -> Vec<(u64, f64, u64)> {
    let total = h.len();
    let vals: Vec<(u64, u64)> = h
        .iter_recorded()
        .map(|v| (v.value_iterated_to(), v.count_at_value()))
        .collect();
    let mut rows = Vec::new();
    if total == 0 || vals.is_empty() {
        return rows;
    }
    let (mut i, mut cum, mut fresh) = (0usize, 0u64, true);
    let (mut level, mut last) = (0.0f64, false);
    loop {
        // the reference's hasNext: values left, else one last row at 100 %
        if cum >= total {
            if last {
                break;
            }
            level = 100.0;
            last = true;
        }
        // its next(): the first recorded value whose cumulative percentage reaches the level
        loop {
            if fresh {
                cum += vals[i].1;
                fresh = false;
            }
            if 100.0 * cum as f64 / total as f64 >= level {
                rows.push((vals[i].0, level, cum));
                if !last {
                    let halvings = ((100.0 / (100.0 - level)).ln() / 2f64.ln()).trunc();
                    let ticks = 5 * 2f64.powf(halvings + 1.0) as i64;
                    level += 100.0 / ticks as f64;
                }
                break;
            }
            if i + 1 == vals.len() {
                return rows;
            }
            i += 1;
            fresh = true;
        }
    }
    rows
}
