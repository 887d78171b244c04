//! Parsing the output of `cyclictest -q` (Debian rt-tests): the machine's wake-up latency
//! measured by the standard tool, shown beside the project's own probe.

use serde::Serialize;
use serde_json::{Value, json};

/// One cyclictest thread's summary line, as numbers (absent fields: the line lacked them).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Thread {
    /// Thread number (`T:`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub thread: Option<f64>,
    /// Real-time priority (`P:`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub priority: Option<f64>,
    /// Wake-up interval (`I:`), µs.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub interval_us: Option<f64>,
    /// Cycles run (`C:`), a count.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cycles: Option<f64>,
    /// Smallest wake-up latency (`Min:`), µs (CLOCK_MONOTONIC, cyclictest's default).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min_us: Option<f64>,
    /// Latency of the last cycle (`Act:`), µs.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub last_us: Option<f64>,
    /// Mean latency (`Avg:`), µs.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub avg_us: Option<f64>,
    /// Largest latency (`Max:`), µs.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_us: Option<f64>,
}

/// Parsed `cyclictest -q` output: one [`Thread`] per `T:` line.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Cyclictest {
    /// The threads, in the order of the output.
    pub threads: Vec<Thread>,
}

impl Cyclictest {
    /// compare.json's `cyclictest` object: what the tool measures and the threads.
    pub fn json(&self) -> Value {
        json!({ "tool": "cyclictest -q (rt-tests); wake-up latency in µs", "threads": self.threads })
    }
}

/// Parses every thread's line `T: 0 (pid) P:80 I:100000 C: 60 Min: 30 Act: 40 Avg: 45 Max: 100`
/// (times in µs); other lines are ignored, and so are fields that are not numbers.
pub fn parse(text: &str) -> Cyclictest {
    let mut threads = Vec::new();
    for line in text.lines().filter(|l| l.trim_start().starts_with("T:")) {
        let mut t = Thread::default();
        let toks: Vec<&str> = line.split_whitespace().collect();
        for (i, tok) in toks.iter().enumerate() {
            let Some((key, inline)) = tok.split_once(':') else {
                continue;
            };
            let val = if inline.is_empty() {
                toks.get(i + 1).copied().unwrap_or("")
            } else {
                inline
            };
            let Ok(v) = val.parse::<f64>() else {
                continue;
            };
            let field = match key {
                "T" => &mut t.thread,
                "P" => &mut t.priority,
                "I" => &mut t.interval_us,
                "C" => &mut t.cycles,
                "Min" => &mut t.min_us,
                "Act" => &mut t.last_us,
                "Avg" => &mut t.avg_us,
                "Max" => &mut t.max_us,
                _ => continue,
            };
            *field = Some(v);
        }
        threads.push(t);
    }
    Cyclictest { threads }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cyclictest_quiet_output_is_parsed_per_thread() {
        let text = "# /dev/cpu_dma_latency set to 0us\n\
            T: 0 (15075) P:80 I:100000 C:     20 Min:     38 Act:   44 Avg:   48 Max:      86\n\
            T: 1 (15076) P:80 I:100500 C:     20 Min:     25 Act:   29 Avg:   35 Max:      48\n";
        let c = parse(text);
        assert_eq!(c.threads.len(), 2);
        assert_eq!(c.threads[0].max_us, Some(86.0));
        assert_eq!(c.threads[1].interval_us, Some(100500.0));
        assert_eq!(c.threads[1].cycles, Some(20.0));
        let v = c.json();
        assert_eq!(v["threads"][0]["max_us"], json!(86.0));
    }

    #[test]
    fn one_sample_line_gives_every_field() {
        let c = parse(
            "T: 0 ( 4242) P:80 I:100000 C:   1000 Min:     41 Act:   52 Avg:   55 Max:     210",
        );
        let t = &c.threads[0];
        assert_eq!(
            (t.thread, t.priority, t.interval_us, t.cycles),
            (Some(0.0), Some(80.0), Some(100000.0), Some(1000.0))
        );
        assert_eq!(
            (t.min_us, t.last_us, t.avg_us, t.max_us),
            (Some(41.0), Some(52.0), Some(55.0), Some(210.0))
        );
        assert!(parse("no thread lines here\n").threads.is_empty());
    }
}
