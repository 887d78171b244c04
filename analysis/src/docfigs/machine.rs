//! The generators of the machine beside the loop: `floor` (the plant's and the probe's wake-up
//! against cyclictest's, pooled over a comparison), `wake-modes` (`scripts/bench_wake.sh`'s
//! runs) and `pairs` (`scripts/scale_pairs.sh`'s K pairs).

use std::path::Path;

use anyhow::{Context, Result, bail};
use runfiles::hist::Summary;

use super::runs::run_dirs;
use super::{about, comparison_runs, human, rehearsal_of, ticked};
use crate::run::Run;

/// `v (v / c)`, or `v` alone when there is no cyclictest figure.
fn against(v: u64, c: Option<u64>) -> String {
    match c {
        Some(c) if c > 0 => format!("{} ({:.2})", human(v), v as f64 / 1e3 / c as f64),
        _ => human(v),
    }
}

/// The `floor DIR…` table (see the module docs).
pub fn floor_table(root: &Path, dirs: &[String]) -> Result<String> {
    let mut s = String::from(
        "| comparison | period | law rehearsal | runs, cycles | cyclictest p50 / p99 / max | plant wake p50 (÷ cyclictest) | plant wake p99 (÷ cyclictest) | plant wake max | probe p50 (÷ cyclictest) | probe p99 (÷ cyclictest) | probe max |\n|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut every = Vec::new();
    let mut cyclictest_cmds = Vec::new();
    for dir in dirs {
        let runs = comparison_runs(root, dir)?;
        // cyclictest before and after every loop, its histograms added (1 µs buckets)
        let mut pooled = crate::floor::Buckets::default();
        let mut files = 0;
        for r in &runs {
            for when in ["before", "after"] {
                let p = r.dir().join(format!("cyclictest-{when}.json"));
                if p.is_file() {
                    let cmd = crate::floor::read_json(&p, &mut pooled)?;
                    // the same command but for where it wrote its JSON
                    let cmd: Vec<&str> = cmd
                        .split_whitespace()
                        .map(|w| {
                            if w.starts_with("--json=") {
                                "--json=<run>/cyclictest-{before,after}.json"
                            } else {
                                w
                            }
                        })
                        .collect();
                    cyclictest_cmds.push(cmd.join(" "));
                    files += 1;
                }
            }
        }
        let (ct50, ct99) = if files == 2 * runs.len() {
            (pooled.percentile_us(0.5), pooled.percentile_us(0.99))
        } else if files == 0 {
            (None, None)
        } else {
            bail!("{dir}: cyclictest ran beside some of its runs only ({files} files)");
        };
        let cyc = match (ct50, ct99) {
            (Some(a), Some(b)) => format!("{a} / {b} / {} µs", pooled.max_us),
            _ => "— (not run)".to_string(),
        };
        let cmp = crate::compare::Comparison::new(runs.clone(), None)?;
        let (Some(w), Some((p, _))) = (cmp.wake_all, cmp.probe_all.as_ref()) else {
            bail!("{dir}: a run without the plant's or the probe's wake-up log");
        };
        let fallen = runs.iter().filter(|r| r.fell()).count();
        let cycles: u64 = runs.iter().map(|r| r.report().cycles).sum();
        s.push_str(&format!(
            "| `{dir}` | {} | {} | {}{}, {cycles} | {cyc} | {} | {} | {} | {} | {} | {} |\n",
            human(runs[0].period_ns()),
            rehearsal_of(&runs),
            runs.len(),
            if fallen > 0 {
                format!(" ({fallen} **fell**: its wake-ups are the machine's all the same)")
            } else {
                String::new()
            },
            against(w.p50, ct50),
            against(w.p99, ct99),
            human(w.max),
            against(p.p50, ct50),
            against(p.p99, ct99),
            human(p.max),
        ));
        every.extend(runs);
    }
    cyclictest_cmds.sort();
    cyclictest_cmds.dedup();
    let ct = if cyclictest_cmds.is_empty() {
        String::new()
    } else {
        format!(
            " cyclictest: {}.",
            cyclictest_cmds
                .iter()
                .map(|c| format!("`{c}`"))
                .collect::<Vec<_>>()
                .join(", ")
        )
    };
    s.push('\n');
    s.push_str(&about(
        &format!(
            "{} (the plant's `wake_lateness_ns.hlog` and the probe's \
             `probe_wake_lateness_ns.hlog` of every run added; cyclictest's \
             `cyclictest-before.json` and `cyclictest-after.json` of every run added, 1 µs \
             buckets; ÷ = ours / cyclictest's same percentile)",
            ticked(dirs)
        ),
        &every,
    ));
    if !ct.is_empty() {
        s.pop();
        s.push_str(&ct);
        s.push('\n');
    }
    Ok(s)
}

/// The round trip of `bare_event_pingpong.json` (`runtime/examples/event_pingpong.rs`), ns.
#[derive(Debug, serde::Deserialize)]
struct Bare {
    period_ms: f64,
    round_trip_ns: BareRt,
}

#[derive(Debug, serde::Deserialize)]
struct BareRt {
    p50: u64,
    p90: u64,
    p99: u64,
    max: u64,
}

fn us1(ns: u64) -> String {
    format!("{:.1}", ns as f64 / 1e3)
}

/// The `wake-modes DIR…` table (see the module docs).
pub fn wake_modes_table(root: &Path, dirs: &[String]) -> Result<String> {
    let mut s = String::from(
        "| runs | period | wake mode | round trip p50 µs | p90 µs | p99 µs | max µs | controller loop CPU | deadline misses | plant wake p99 µs | probe p99 µs | pendulum |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut every = Vec::new();
    for dir in dirs {
        let base = root.join(dir);
        let mut found = 0;
        for mode in ["hybrid", "event", "spin"] {
            let d = base.join(mode);
            if !d.join("report.json").is_file() {
                continue;
            }
            found += 1;
            let r = Run::load(&d)?;
            let h = &r.report().histograms;
            let probe = h
                .probe_wake_lateness_ns
                .map_or("—".to_string(), |p: Summary| us1(p.p99));
            s.push_str(&format!(
                "| `{dir}/{mode}` | {} | `{}` | {} | {} | {} | {} | {:.2} % | {} | {} | {probe} | {} |\n",
                human(r.period_ns()),
                r.report().wake_mode,
                us1(h.round_trip_ns.p50),
                us1(h.round_trip_ns.p90),
                us1(h.round_trip_ns.p99),
                us1(h.round_trip_ns.max),
                r.report().cpu_percent.controller,
                r.report().deadline_misses,
                us1(h.wake_lateness_ns.p99),
                if r.fell() {
                    "**fell**: no result"
                } else {
                    "held"
                },
            ));
            every.push(r);
        }
        if found == 0 {
            bail!("{dir}: no hybrid/, event/ or spin/ run");
        }
        let bare = base.join("bare_event_pingpong.json");
        if bare.is_file() {
            let text = std::fs::read_to_string(&bare)
                .with_context(|| format!("reading {}", bare.display()))?;
            let b: Bare = serde_json::from_str(&text)
                .with_context(|| format!("parsing {}", bare.display()))?;
            s.push_str(&format!(
                "| `{dir}/bare_event_pingpong.json` | {} | bare iceoryx2 event ping-pong | {} | {} | {} | {} | — | — | — | — | — |\n",
                human((b.period_ms * 1e6) as u64),
                us1(b.round_trip_ns.p50),
                us1(b.round_trip_ns.p90),
                us1(b.round_trip_ns.p99),
                us1(b.round_trip_ns.max),
            ));
        }
    }
    s.push('\n');
    s.push_str(&about(
        &format!(
            "{} (`scripts/bench_wake.sh`: each `<mode>/report.json`, `round_trip_ns`: state k \
             published → torque k received, the plant's clock; `bare_event_pingpong.json`: \
             `runtime/examples/event_pingpong.rs`, two processes blocking on iceoryx2 events)",
            ticked(dirs)
        ),
        &every,
    ));
    Ok(s)
}

/// The `pairs DIR` table (see the module docs): `pendulum-analyze pairs`' own.
pub fn pairs_table(root: &Path, dir: &str) -> Result<String> {
    let levels = crate::pairs::levels(&root.join(dir))?;
    let mut s = crate::pairs::markdown(&levels, Path::new(dir));
    let mut dirs = Vec::new();
    run_dirs(&root.join(dir), &mut dirs)?;
    let runs: Vec<Run> = dirs.iter().map(|d| Run::load(d)).collect::<Result<_>>()?;
    s.push('\n');
    s.push_str(&about(
        &format!(
            "the {} run directories of `{dir}` (`k<K>/p<i>/report.json` and their interval logs)",
            runs.len()
        ),
        &runs,
    ));
    Ok(s)
}

/// A tunnel's CPU share from its `tunnel-X.cpu` (`utime stime starttime HZ uptime`: the
/// clock ticks of its user and system time and of its start, the ticks per second, and the
/// machine's uptime in s when it was read, at the tunnel's end), in %.
pub(super) fn tunnel_cpu(path: &Path) -> Result<f64> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let v: Vec<f64> = text
        .split_whitespace()
        .map(str::parse)
        .collect::<Result<_, _>>()
        .with_context(|| format!("{}: not five numbers", path.display()))?;
    let [utime, stime, start, hz, uptime] = v[..] else {
        bail!("{}: not five numbers", path.display());
    };
    let life = uptime - start / hz;
    if hz <= 0.0 || life <= 0.0 {
        bail!("{}: no lifetime", path.display());
    }
    Ok(100.0 * (utime + stime) / hz / life)
}

/// The relay's lateness per direction (`->; <-`) from a run's `link-delay.log` ("—" when the
/// run had no relay): the "written after their due time by at most X ms" of each closed
/// connection, the largest per direction.
fn relay_late(log: &Path) -> Result<String> {
    if !log.is_file() {
        return Ok("—".into());
    }
    let text =
        std::fs::read_to_string(log).with_context(|| format!("reading {}", log.display()))?;
    let mut late = [None::<f64>; 2];
    for l in text.lines() {
        let dir = if l.contains(" -> closed:") {
            0
        } else if l.contains(" <- closed:") {
            1
        } else {
            continue;
        };
        let ms = l
            .split("by at most ")
            .nth(1)
            .and_then(|r| r.split(" ms").next())
            .and_then(|v| v.parse::<f64>().ok())
            .with_context(|| format!("{}: no lateness in {l:?}", log.display()))?;
        late[dir] = Some(late[dir].map_or(ms, |m: f64| m.max(ms)));
    }
    let f = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{v:.1} ms"));
    Ok(format!("{}; {}", f(late[0]), f(late[1])))
}

/// The `tunnels DIR` table (see the module docs).
pub fn tunnels_table(root: &Path, dir: &str) -> Result<String> {
    let path = root.join(dir);
    let mut dirs: Vec<_> = std::fs::read_dir(&path)
        .with_context(|| format!("reading {}", path.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("report.json").is_file() && p.join("tunnel-A.cpu").is_file())
        .collect();
    dirs.sort();
    if dirs.is_empty() {
        bail!("{}: no run directory with tunnel-A.cpu", path.display());
    }
    let mut s = String::from(
        "| run | period | cycles | deadline misses | lost | round trip p50 / p99 / max | round trip min | tunnel CPU A; B | relay late at most ->; <- | final e | 2 % settling | pendulum |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut runs = Vec::new();
    for d in &dirs {
        let r = Run::load(d)?;
        let rt = r.report().histograms.round_trip_ns;
        let m = &r.report().metrics;
        s.push_str(&format!(
            "| `{}` | {} | {} | {} | {} | {} / {} / {} | {} | {:.1} %; {:.1} % | {} | {:.1e} | {} | {} |\n",
            d.file_name().unwrap_or_default().to_string_lossy(),
            human(r.period_ns()),
            r.report().cycles,
            r.report().deadline_misses,
            r.report().lost_samples,
            human(rt.p50),
            human(rt.p99),
            human(rt.max),
            human(rt.min),
            tunnel_cpu(&d.join("tunnel-A.cpu"))?,
            tunnel_cpu(&d.join("tunnel-B.cpu"))?,
            relay_late(&d.join("link-delay.log"))?,
            m.final_e,
            m.settling_time_2pct
                .map_or("never".to_string(), |t| format!("{t:.2} s")),
            if r.fell() {
                "**fell**: no result"
            } else {
                "held"
            },
        ));
        runs.push(r);
    }
    s.push('\n');
    s.push_str(&about(
        &format!(
            "the {} two-host run directories of `{dir}` (each run's `report.json`, \
             `round_trip_ns`: the plant's own clock; tunnel CPU = (utime + stime) / lifetime of \
             each tunnel process, from its `tunnel-A.cpu` (host A, the plant's) and \
             `tunnel-B.cpu` (host B, the controller's); relay late = how long after its due \
             time the `link-delay` relay wrote a chunk, at most, per direction, from its \
             `link-delay.log` (— without the relay))",
            runs.len()
        ),
        &runs,
    ));
    Ok(s)
}
