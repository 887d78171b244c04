//! The `.hlog` interval log (HdrHistogram interval log format 1.3): writing a set of
//! [`Hist`]s and reading a log back.

use std::io::Write as _;
use std::path::Path;
use std::time::{SystemTime, UNIX_EPOCH};

use anyhow::{Context, Result};
use hdrhistogram::Histogram;
use hdrhistogram::serialization::V2DeflateSerializer;
use hdrhistogram::serialization::interval_log::{IntervalLogWriterBuilder, Tag};

use super::{HIGHEST_NS, Hist, LOWEST_NS, SIGFIG};
use crate::monotonic_ns as now_ns;

/// Writes the interval logs of several histograms into one `.hlog` file (HdrHistogram interval
/// log format 1.3, V2 deflate-compressed, base64), one line per interval; with more than one
/// histogram each line is tagged with the histogram's name (`Tag=<name>,start,…`), a single
/// histogram's lines are untagged (`start,duration,max,histogram`, which the Java
/// `HistogramLogProcessor -i FILE` reads without `-tag`). The header names the histograms and
/// their unit (ns for names ending in `_ns`, counts otherwise). Start times are seconds since
/// the `#[StartTime]` header (the wall-clock time at which the earliest histogram was created);
/// the max column is in ns. Values beyond the raw capacity are noted in a comment.
pub fn write_hlog_set(path: &Path, hists: &[&Hist]) -> Result<()> {
    let buf = hlog_set_bytes(hists)?;
    let mut f = std::fs::File::create(path)
        .with_context(|| format!("creating interval log {}", path.display()))?;
    f.write_all(&buf)
        .with_context(|| format!("writing interval log {}", path.display()))?;
    Ok(())
}

/// The interval log of `hists` as [`write_hlog_set`] writes it, in memory.
pub fn hlog_set_bytes(hists: &[&Hist]) -> Result<Vec<u8>> {
    let base = hists
        .iter()
        .min_by_key(|h| h.start_ns)
        .map(|h| (h.start_ns, h.start_wall))
        .unwrap_or_else(|| (now_ns(), SystemTime::now()));
    let start_s = base
        .1
        .duration_since(UNIX_EPOCH)
        .unwrap_or_default()
        .as_secs_f64();

    let mut buf: Vec<u8> = Vec::new();
    let unit = if hists.iter().all(|h| h.name.ends_with("_ns")) {
        "values in ns (CLOCK_MONOTONIC)"
    } else {
        "values are counts (not ns), e.g. QP sweeps per sample"
    };
    let names: Vec<&str> = hists.iter().map(|h| h.name).collect();
    writeln!(
        buf,
        "#pendulum-rt interval log of {}; {unit}",
        names.join(", ")
    )?;
    for h in hists {
        if h.raw_dropped > 0 {
            writeln!(
                buf,
                "#{}: {} values beyond the raw capacity are missing from the intervals",
                h.name, h.raw_dropped
            )?;
        }
        if h.saturated > 0 {
            writeln!(
                buf,
                "#{}: {} values above {} ns were saturated",
                h.name, h.saturated, HIGHEST_NS
            )?;
        }
    }
    writeln!(buf, "#[Histogram log format version 1.3]")?;
    writeln!(buf, "#[StartTime: {start_s:.3} (seconds since epoch)]")?;
    writeln!(
        buf,
        "\"StartTimestamp\",\"Interval_Length\",\"Interval_Max\",\"Interval_Compressed_Histogram\""
    )?;

    let mut serializer = V2DeflateSerializer::new();
    {
        let mut writer = IntervalLogWriterBuilder::new()
            .begin_log_with(&mut buf, &mut serializer)
            .context("starting the interval log")?;
        // one histogram per file (what the processes write): untagged lines, which
        // HistogramLogProcessor -i FILE reads without -tag; several: each tagged with its name
        let tagged = hists.len() > 1;
        for h in hists {
            let tag = tagged.then(|| Tag::new(h.name)).flatten();
            for (start, duration, ih) in h.intervals(base.0)? {
                writer
                    .write_histogram(&ih, start, duration, tag)
                    .map_err(|e| anyhow::anyhow!("{e}"))
                    .with_context(|| format!("serializing an interval of {}", h.name))?;
            }
        }
    }
    Ok(buf)
}

/// One interval of an `.hlog` file, as read back by [`read_hlog`].
#[derive(Debug, Clone)]
pub struct LoggedInterval {
    /// Its tag (the metric name), if the line has one.
    pub tag: Option<String>,
    /// Start, seconds after the log's start time.
    pub start_s: f64,
    /// Length, seconds.
    pub length_s: f64,
    /// The interval's histogram.
    pub histogram: Histogram<u64>,
}

/// Reads every interval of the HdrHistogram interval log at `path` (the format
/// [`Hist::write_hlog`] writes, and the Java tools read), with hdrhistogram's own
/// `IntervalLogIterator` and the `base64` crate. A malformed line is an error naming the file
/// and the entry.
pub fn read_hlog(path: &Path) -> Result<Vec<LoggedInterval>> {
    use base64::Engine as _;
    use hdrhistogram::serialization::Deserializer;
    use hdrhistogram::serialization::interval_log::{IntervalLogIterator, LogEntry};
    let bytes = std::fs::read(path)
        .with_context(|| format!("reading the interval log {}", path.display()))?;
    let mut de = Deserializer::new();
    let mut out = Vec::new();
    for (n, entry) in IntervalLogIterator::new(&bytes).enumerate() {
        let entry = entry.map_err(|e| {
            anyhow::anyhow!(
                "{}: entry {}: not an interval log line: {e:?}",
                path.display(),
                n + 1
            )
        })?;
        let LogEntry::Interval(ih) = entry else {
            continue;
        };
        let raw = base64::engine::general_purpose::STANDARD
            .decode(ih.encoded_histogram())
            .with_context(|| format!("{}: entry {}: base64", path.display(), n + 1))?;
        let histogram: Histogram<u64> = de.deserialize(&mut raw.as_slice()).map_err(|e| {
            anyhow::anyhow!("{}: entry {}: histogram: {e:?}", path.display(), n + 1)
        })?;
        out.push(LoggedInterval {
            tag: ih.tag().map(|t| t.as_str().to_string()),
            start_s: ih.start_timestamp().as_secs_f64(),
            length_s: ih.duration().as_secs_f64(),
            histogram,
        });
    }
    Ok(out)
}

/// The sum of the intervals of `path` tagged `tag` (or untagged), with the runtime's range.
pub fn read_hlog_total(path: &Path, tag: &str) -> Result<Histogram<u64>> {
    let mut total = Histogram::<u64>::new_with_bounds(LOWEST_NS, HIGHEST_NS, SIGFIG)
        .context("histogram bounds")?;
    for i in read_hlog(path)? {
        if i.tag.as_deref().is_none_or(|t| t == tag) {
            total
                .add(&i.histogram)
                .map_err(|e| anyhow::anyhow!("{}: adding an interval: {e:?}", path.display()))?;
        }
    }
    Ok(total)
}
