//! `link DIR`: the loop across `pendulum-link` beside zenoh alone, from a directory of
//! `scripts/zenoh_pingpong.sh` runs (`zenoh-<setting>-<round>/ping.json`) and
//! `scripts/run_two_hosts.sh` runs (`loop-…-<round>/report.json` with the link's reports).

use std::path::Path;

use anyhow::{Context, Result, bail};
use serde_json::Value;

use super::{about, human};
use crate::run::Run;

/// A bridge (`link`, `tunnel`), a setting (`default`, `fifo`, ...) and a period (ns).
type Setup = (&'static str, String, u64);

/// One zenoh ping-pong run: its directory name, round, setting and figures (µs).
struct Ping {
    name: String,
    lowlatency: bool,
    interval_ms: f64,
    count: u64,
    lost: u64,
    p50_us: f64,
    p99_us: f64,
    max_us: f64,
    time: String,
}

fn ping(dir: &Path) -> Result<Ping> {
    let path = dir.join("ping.json");
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let v: Value =
        serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    let num = |k: &str| {
        v["round_trip_us"][k]
            .as_f64()
            .with_context(|| format!("{}: no round_trip_us.{k}", path.display()))
    };
    let time = std::fs::read_to_string(dir.join("run.txt"))
        .ok()
        .and_then(|t| {
            t.lines()
                .find_map(|l| l.strip_prefix("time: ").map(str::to_string))
        })
        .unwrap_or_else(|| "not recorded".into());
    let name = dir
        .file_name()
        .unwrap_or_default()
        .to_string_lossy()
        .into_owned();
    Ok(Ping {
        name,
        lowlatency: v["lowlatency"].as_bool().unwrap_or(false),
        interval_ms: v["interval_ms"].as_f64().unwrap_or(0.0),
        count: v["count"].as_u64().unwrap_or(0),
        lost: v["lost"].as_u64().unwrap_or(0),
        p50_us: num("p50")?,
        p99_us: num("p99")?,
        max_us: num("max")?,
        time,
    })
}

/// The cycles of a run's trace.csv whose torque missed its deadline, with the periods the
/// plant skipped on that cycle (a stall it re-phased after).
fn misses(dir: &Path) -> Result<Vec<(u64, u64)>> {
    let t = runfiles::trace::Table::read(&dir.join("trace.csv"))?;
    let (k, miss, skipped) = (t.col("k")?, t.col("miss")?, t.col("skipped")?);
    Ok(t.rows
        .iter()
        .filter(|r| r[miss] != 0.0)
        .map(|r| (r[k] as u64, r[skipped] as u64))
        .collect())
}

/// One stall of the plant's stall watch (`stalls.json`, written with `--stall-watch-us`): CPU
/// `cpu` ran nothing of the guest's from `at_ns` to `at_ns + late_ns` (ns after cycle 0).
struct Stall {
    cpu: u64,
    at_ns: i64,
    late_ns: i64,
}

/// The watch of a run: its threshold (ns) and its stalls; `None` when the run had no watch.
fn stalls(dir: &Path) -> Result<Option<(u64, Vec<Stall>)>> {
    let path = dir.join("stalls.json");
    if !path.exists() {
        return Ok(None);
    }
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let v: Value =
        serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    let bad = || anyhow::anyhow!("{}: not a stall watch's log", path.display());
    let threshold = v["threshold_ns"].as_u64().ok_or_else(bad)?;
    let dropped: u64 = v["cpus"]
        .as_array()
        .ok_or_else(bad)?
        .iter()
        .map(|c| c["dropped"].as_u64().unwrap_or(0))
        .sum();
    if dropped > 0 {
        bail!(
            "{}: {dropped} stalls were not kept (more than the watch holds): the misses cannot be matched",
            path.display()
        );
    }
    let list = v["stalls"]
        .as_array()
        .ok_or_else(bad)?
        .iter()
        .map(|s| {
            Some(Stall {
                cpu: s["cpu"].as_u64()?,
                at_ns: s["at_ns"].as_i64()?,
                late_ns: s["late_ns"].as_i64()?,
            })
        })
        .collect::<Option<Vec<_>>>()
        .ok_or_else(bad)?;
    Ok(Some((threshold, list)))
}

/// What the stall watch saw during missed cycle `k`: the longest stall that overlaps the
/// cycle's torque window (from its scheduled wake-up `k·period` to `deadline` after it; ns, 0
/// when none), and the stalls, each as "CPU c stalled L ms from +S ms" (S after the scheduled
/// wake-up), or that none was seen.
fn stalls_in_cycle(
    k: u64,
    period_ns: u64,
    deadline_ns: u64,
    threshold_ns: u64,
    stalls: &[Stall],
) -> (i64, String) {
    let from = (k * period_ns) as i64;
    let to = from + deadline_ns as i64;
    let inside: Vec<&Stall> = stalls
        .iter()
        .filter(|s| s.at_ns < to && s.at_ns + s.late_ns > from)
        .collect();
    let longest = inside.iter().map(|s| s.late_ns).max().unwrap_or(0);
    let seen: Vec<String> = inside
        .iter()
        .map(|s| {
            format!(
                "CPU {} stalled {:.2} ms from {:+.2} ms",
                s.cpu,
                s.late_ns as f64 / 1e6,
                (s.at_ns - from) as f64 / 1e6
            )
        })
        .collect();
    let text = if seen.is_empty() {
        format!("no stall of {} seen", human(threshold_ns))
    } else {
        seen.join(", ")
    };
    (longest, text)
}

/// The two tables and the verdict (module docs).
pub fn link_table(root: &Path, dir: &str) -> Result<String> {
    let path = root.join(dir);
    let mut dirs: Vec<_> = std::fs::read_dir(&path)
        .with_context(|| format!("reading {}", path.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    dirs.sort();
    let pings: Vec<Ping> = dirs
        .iter()
        .filter(|d| d.join("ping.json").is_file())
        .map(|d| ping(d))
        .collect::<Result<_>>()?;
    // the loop's runs across either bridge: the link's (its reports) or the tunnel's (its CPU
    // files)
    let loops: Vec<&std::path::PathBuf> = dirs
        .iter()
        .filter(|d| {
            d.join("report.json").is_file()
                && (d.join("link-plant.json").is_file() || d.join("tunnel-A.cpu").is_file())
        })
        .collect();
    if pings.is_empty() || loops.is_empty() {
        bail!(
            "{}: needs zenoh ping-pong runs (ping.json) and two-host runs across the link (report.json, link-plant.json)",
            path.display()
        );
    }
    let mut s = String::from(
        "zenoh alone (`scripts/zenoh_pingpong.sh`: 64-byte pings from host B to host A and back, one per interval):\n\n\
         | run | time (UTC) | interval | lowlatency | pings | lost | round trip p50 / p99 / max |\n|---|---|---|---|---|---|---|\n",
    );
    for p in &pings {
        s.push_str(&format!(
            "| `{}` | {} | {} ms | {} | {} | {} | {:.0} / {:.0} / {:.0} µs |\n",
            p.name,
            p.time,
            p.interval_ms,
            if p.lowlatency { "on" } else { "off" },
            p.count,
            p.lost,
            p.p50_us,
            p.p99_us,
            p.max_us
        ));
    }
    s.push_str(
        "\nThe loop across the link (`scripts/run_two_hosts.sh`, `--bridge link`) or the tunnel (`--bridge tunnel`), each run beside the ping-pong run of its name (`loop-X` or `tunnel-X` beside `zenoh-X`: the same interval as the period, the same zenoh transport, run just before it):\n\n\
         | run | bridge | period | cycles | deadline misses | lost | rejected | round trip p50 / p99 / max | p50 ÷ zenoh p50 | bridge CPU, plant host; controller host | plant wake-probe lateness max | pendulum |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut runs = Vec::new();
    // (bridge, setting) -> the ratios of the runs that held, in the table's order
    let mut ratios: Vec<((&'static str, String), Vec<f64>)> = Vec::new();
    let mut listed = Vec::new();
    // the longest stall in each missed cycle's window, over the runs with a stall watch
    let mut watched: Vec<i64> = Vec::new();
    // over every cycle of the watched runs that held: (cycles, cycles with a stall inside
    // their window), the rate a miss would meet one by chance
    let mut base = (0u64, 0u64);
    // (bridge, setting, period) -> (runs without a miss, runs)
    let mut clean: Vec<(Setup, (usize, usize))> = Vec::new();
    for d in loops {
        let r = Run::load(d)?;
        let rep = r.report();
        let name = d
            .file_name()
            .unwrap_or_default()
            .to_string_lossy()
            .into_owned();
        let lowlatency = rep.links.iter().any(|l| l.lowlatency);
        // its partner: `zenoh-<the same words>` (loop-10ms-fifo-2 -> zenoh-10ms-fifo-2), which
        // must have pinged at the loop's period with the same zenoh transport
        let partner = format!(
            "zenoh-{}",
            name.split_once('-').map_or("", |(_, rest)| rest)
        );
        let tunnel = d.join("tunnel-A.cpu").is_file();
        let zenoh = pings
            .iter()
            .find(|p| p.name == partner)
            .with_context(|| format!("{name}: no ping-pong run {partner} beside it"))?;
        let period_ms = r.period_ns() as f64 / 1e6;
        if zenoh.lowlatency != lowlatency || (zenoh.interval_ms - period_ms).abs() > 1e-9 {
            bail!(
                "{name} (period {period_ms} ms, lowlatency {lowlatency}) is not the set-up of {partner} (interval {} ms, lowlatency {})",
                zenoh.interval_ms,
                zenoh.lowlatency
            );
        }
        let rt = rep.histograms.round_trip_ns;
        let ratio = rt.p50 as f64 / 1e3 / zenoh.p50_us;
        let cpu = |host: &str| -> Result<String> {
            if tunnel {
                let file = if host == "plant" {
                    "tunnel-A.cpu"
                } else {
                    "tunnel-B.cpu"
                };
                return Ok(format!(
                    "{:.1} %",
                    super::machine::tunnel_cpu(&d.join(file))?
                ));
            }
            Ok(rep
                .links
                .iter()
                .find(|l| l.host == host)
                .map_or("—".to_string(), |l| format!("{:.1} %", l.cpu_percent)))
        };
        let fell = r.fell();
        let bridge = if tunnel { "tunnel" } else { "link" };
        // the setting: the name's word before the round (loop-10ms-fifo-2 -> fifo)
        let setting = name.rsplit('-').nth(1).unwrap_or_default().to_string();
        if !fell {
            match ratios
                .iter_mut()
                .find(|(k, _)| k.0 == bridge && k.1 == setting)
            {
                Some((_, v)) => v.push(ratio),
                None => ratios.push(((bridge, setting.clone()), vec![ratio])),
            }
        }
        let m = misses(d)?;
        let key = (bridge, setting.clone(), r.period_ns());
        let i = match clean.iter().position(|(k, _)| *k == key) {
            Some(i) => i,
            None => {
                clean.push((key, (0, 0)));
                clean.len() - 1
            }
        };
        clean[i].1.0 += usize::from(m.is_empty());
        clean[i].1.1 += 1;
        let watch = stalls(d)?;
        if let (Some((threshold, list)), false) = (&watch, fell) {
            for k in 0..rep.cycles {
                let (longest, _) =
                    stalls_in_cycle(k, r.period_ns(), rep.torque_deadline_ns, *threshold, list);
                base.0 += 1;
                base.1 += u64::from(longest > 0);
            }
        }
        if !m.is_empty() {
            let deadline = rep.torque_deadline_ns;
            let notes: Vec<Option<String>> = m
                .iter()
                .map(|(k, _)| {
                    watch.as_ref().map(|(threshold, list)| {
                        let (longest, text) =
                            stalls_in_cycle(*k, r.period_ns(), deadline, *threshold, list);
                        if !fell {
                            watched.push(longest);
                        }
                        text
                    })
                })
                .collect();
            listed.push((name.clone(), m, notes, fell));
        }
        s.push_str(&format!(
            "| `{name}` | {} | {} | {} | {} | {} | {} | {} / {} / {} | {ratio:.2} (`{}`) | {}; {} | {} | {} |\n",
            bridge,
            human(r.period_ns()),
            rep.cycles,
            rep.deadline_misses,
            rep.lost_samples,
            rep.rejected_samples,
            human(rt.p50),
            human(rt.p99),
            human(rt.max),
            zenoh.name,
            cpu("plant")?,
            cpu("controller")?,
            rep.histograms
                .probe_wake_lateness_ns
                .map_or("not probed".to_string(), |p| human(p.max)),
            if fell { "**fell**: no result" } else { "held" },
        ));
        runs.push(r);
    }
    let ranges: Vec<String> = ratios
        .iter()
        .map(|((bridge, setting), v)| {
            let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = v.iter().copied().fold(0.0, f64::max);
            format!("{bridge} `{setting}` {lo:.2}–{hi:.2} ({} runs)", v.len())
        })
        .collect();
    s.push_str(&format!(
        "\nRound trip p50 ÷ zenoh's p50, over the runs that held (goal: at most 2): {}.\n",
        ranges.join("; ")
    ));
    let shortest = clean.iter().map(|((_, _, p), _)| *p).min().unwrap_or(0);
    let at_shortest: Vec<String> = clean
        .iter()
        .filter(|((_, _, p), _)| *p == shortest)
        .map(|((bridge, setting, _), (ok, n))| format!("{bridge} `{setting}` {ok} of {n}"))
        .collect();
    s.push_str(&format!(
        "Runs at {} without a missed deadline: {}.\n",
        human(shortest),
        at_shortest.join("; ")
    ));
    if !watched.is_empty() {
        let with: Vec<i64> = watched.iter().copied().filter(|&l| l > 0).collect();
        let range = if with.is_empty() {
            String::new()
        } else {
            format!(
                " (the longest stall in each of them: {}–{})",
                human(*with.iter().min().unwrap_or(&0) as u64),
                human(*with.iter().max().unwrap_or(&0) as u64)
            )
        };
        s.push_str(&format!(
            "Missed cycles in the runs with the stall watch that held: {}; with a stall of the machine inside their torque window: {}{range}; of all {} cycles of those runs, {} ({:.1} %) had one.\n",
            watched.len(),
            with.len(),
            base.0,
            base.1,
            100.0 * base.1 as f64 / base.0.max(1) as f64
        ));
    }
    if listed.is_empty() {
        s.push_str("No cycle of any run missed its deadline.\n");
    } else {
        for (name, m, notes, fell) in &listed {
            if *fell {
                // its misses are no result either: counted, not listed
                s.push_str(&format!(
                    "`{name}` missed {} deadlines, from cycle {} on; its pendulum fell.\n",
                    m.len(),
                    m[0].0
                ));
                continue;
            }
            let cycles: Vec<String> = m
                .iter()
                .zip(notes)
                .map(|((k, skipped), note)| {
                    let mut why = Vec::new();
                    if *skipped > 0 {
                        why.push(format!("the plant skipped {skipped} periods: a stall"));
                    }
                    why.extend(note.iter().map(|n| format!("stall watch: {n}")));
                    if why.is_empty() {
                        k.to_string()
                    } else {
                        format!("{k} ({})", why.join("; "))
                    }
                })
                .collect();
            s.push_str(&format!(
                "`{name}` missed at cycle {}.\n",
                cycles.join(", ")
            ));
        }
    }
    s.push('\n');
    s.push_str(&about(
        &format!(
            "the {} ping-pong runs (`ping.json`, `run.txt`) and the {} two-host runs of `{dir}` \
             (each run's `report.json`: `round_trip_ns` is the plant's own clock; bridge CPU = \
             `links[].cpu_percent` for the link, the process's user + system time over its \
             life, and from `tunnel-A.cpu`/`tunnel-B.cpu` for the tunnel, the same measure; \
             misses from `trace.csv`, the stalls in their cycles from `stalls.json` where the run \
             has one, `--stall-watch-us`); a run `loop-X` or `tunnel-X` is paired with the ping-pong run \
             `zenoh-X` (checked: its interval is the loop's period, its zenoh transport the \
             link's)",
            pings.len(),
            runs.len()
        ),
        &runs,
    ));
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stall(cpu: u64, at_ms: f64, late_ms: f64) -> Stall {
        Stall {
            cpu,
            at_ns: (at_ms * 1e6) as i64,
            late_ns: (late_ms * 1e6) as i64,
        }
    }

    #[test]
    fn a_stall_counts_for_a_cycle_only_where_it_overlaps_the_torque_window() {
        // cycle 3 at 10 ms: its window is [30 ms, 35 ms)
        let (p, d, thr) = (10_000_000, 5_000_000, 1_000_000);
        let stalls = [
            stall(0, 20.0, 9.9), // ends before 30 ms: not inside
            stall(1, 29.0, 1.5), // began before, still on at 30 ms: inside
            stall(0, 33.0, 1.2), // inside
            stall(1, 35.0, 6.0), // begins at the deadline: not inside
        ];
        let (longest, text) = stalls_in_cycle(3, p, d, thr, &stalls);
        assert_eq!(longest, 1_500_000);
        assert_eq!(
            text,
            "CPU 1 stalled 1.50 ms from -1.00 ms, CPU 0 stalled 1.20 ms from +3.00 ms"
        );
        let (none, text) = stalls_in_cycle(5, p, d, thr, &stalls);
        assert_eq!(none, 0);
        assert!(text.starts_with("no stall of "), "{text}");
    }

    #[test]
    fn a_watch_that_dropped_stalls_is_refused_and_no_file_is_no_watch() {
        let dir =
            std::env::temp_dir().join(format!("pendulum-rt-link-stalls-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        assert!(stalls(&dir).unwrap().is_none());
        let json = |dropped: u64| {
            format!(
                r#"{{"interval_ns":1000000,"threshold_ns":1000000,"priority":99,
                "cpus":[{{"cpu":0,"wakes":10,"late_max_ns":2000000,"dropped":{dropped}}}],
                "stalls":[{{"cpu":0,"at_ns":-5,"late_ns":2000000}}]}}"#
            )
        };
        std::fs::write(dir.join("stalls.json"), json(0)).unwrap();
        let (thr, list) = stalls(&dir).unwrap().unwrap();
        assert_eq!((thr, list.len(), list[0].at_ns), (1_000_000, 1, -5));
        std::fs::write(dir.join("stalls.json"), json(3)).unwrap();
        let e = stalls(&dir).err().expect("refused");
        assert!(format!("{e:#}").contains("3 stalls were not kept"), "{e:#}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
