//! zenoh alone, measured the way zenoh's own `z_ping`/`z_pong` examples do: `--mode pong`
//! echoes every sample it receives on `<key>/ping` to `<key>/pong`; `--mode ping` publishes a
//! payload carrying a sequence number, blocks until the echo with that number arrives, and
//! records the round trip (std `Instant`, i.e. `CLOCK_MONOTONIC`) into an HdrHistogram, `--count`
//! times with `--interval-ms` between pings. It prints p50/p90/p99/max in µs and writes
//! `<out>.percentiles-us.txt` (HdrHistogram's percentile distribution, values in µs: not the
//! project's `.hgrm`, which is in ns with its `.hlog` beside it) and `<out>.json`.
//!
//! Publishers are declared as zenoh's perf examples declare them (`--publisher perf`, the
//! default): express (no batching), `CongestionControl::Block`, `Priority::RealTime`;
//! `--publisher plain` declares them as the iceoryx2 tunnel's carrier does (zenoh's defaults:
//! not express, `CongestionControl::Drop`, `Priority::Data`, reliable). `--lowlatency` sets
//! `transport/unicast/lowlatency = true` and `transport/unicast/qos/enabled = false` (the
//! low-latency transport requires QoS off) on top of `--config`.
//!
//! The subscriber uses zenoh's default handler (a FIFO channel) and a blocking receive, as
//! `z_ping` does; `pong` answers from the subscriber's callback, as `z_pong` does.

use std::fs;
use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::{Parser, ValueEnum};
use hdrhistogram::Histogram;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::{Config, Wait};

/// The sequence number that tells `pong` to stop.
const STOP: u64 = u64::MAX;

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Mode {
    Ping,
    Pong,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum PublisherKind {
    /// express, CongestionControl::Block, Priority::RealTime (zenoh's z_ping/z_pong)
    Perf,
    /// zenoh's defaults, as the iceoryx2 tunnel's carrier declares its publishers
    Plain,
}

#[derive(Parser, Debug)]
#[command(
    name = "zenoh-pingpong",
    about = "zenoh round trip in the style of z_ping/z_pong (zenoh 1.10.2, the tunnel's version)"
)]
struct Cli {
    /// ping (measures) or pong (echoes)
    #[arg(long, value_enum)]
    mode: Mode,
    /// zenoh configuration file (JSON5); zenoh's defaults without it
    #[arg(long, value_name = "FILE.json5")]
    config: Option<PathBuf>,
    /// pings measured (after --warmup pings that are not)
    #[arg(long, default_value_t = 1000)]
    count: u64,
    /// pings sent before the measured ones, not recorded
    #[arg(long, default_value_t = 50)]
    warmup: u64,
    /// pause between one echo and the next ping, ms (0: none)
    #[arg(long, default_value_t = 10.0)]
    interval_ms: f64,
    /// payload size in bytes (at least 8: the sequence number)
    #[arg(long, default_value_t = 64)]
    payload: usize,
    /// transport/unicast/lowlatency = true, transport/unicast/qos/enabled = false
    #[arg(long)]
    lowlatency: bool,
    /// how the publishers are declared
    #[arg(long, value_enum, default_value_t = PublisherKind::Perf)]
    publisher: PublisherKind,
    /// key expression prefix (<key>/ping, <key>/pong)
    #[arg(long, default_value = "pendulum-rt/pingpong")]
    key: String,
    /// ping: write <out>.percentiles-us.txt and <out>.json
    #[arg(long, value_name = "PATH")]
    out: Option<PathBuf>,
    /// ping: give up waiting for pong's first echo after this many seconds
    #[arg(long, default_value_t = 20.0)]
    connect_timeout_s: f64,
    /// ping: a ping without an echo within this many ms counts as lost
    #[arg(long, default_value_t = 1000)]
    timeout_ms: u64,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("zenoh-pingpong: error: {error}");
            ExitCode::from(1)
        }
    }
}

type Res<T> = Result<T, Box<dyn std::error::Error + Send + Sync>>;

fn config(cli: &Cli) -> Res<Config> {
    let mut config = match &cli.config {
        Some(path) => Config::from_file(path)?,
        None => Config::default(),
    };
    if cli.lowlatency {
        config.insert_json5("transport/unicast/lowlatency", "true")?;
        config.insert_json5("transport/unicast/qos/enabled", "false")?;
    }
    Ok(config)
}

fn run(cli: &Cli) -> Res<()> {
    if cli.payload < 8 {
        return Err("--payload must be at least 8 bytes (the sequence number)".into());
    }
    let session = zenoh::open(config(cli)?).wait()?;
    let (send_key, recv_key) = match cli.mode {
        Mode::Ping => (format!("{}/ping", cli.key), format!("{}/pong", cli.key)),
        Mode::Pong => (format!("{}/pong", cli.key), format!("{}/ping", cli.key)),
    };
    let builder = session.declare_publisher(send_key);
    let publisher = match cli.publisher {
        PublisherKind::Perf => builder
            .express(true)
            .congestion_control(CongestionControl::Block)
            .priority(Priority::RealTime)
            .wait()?,
        PublisherKind::Plain => builder.wait()?,
    };
    match cli.mode {
        Mode::Pong => pong(&session, publisher, &recv_key),
        Mode::Ping => ping(cli, &session, &publisher, &recv_key),
    }
}

fn seq_of(bytes: &[u8]) -> Option<u64> {
    bytes
        .get(..8)
        .map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")))
}

fn pong(
    session: &zenoh::Session,
    publisher: zenoh::pubsub::Publisher<'static>,
    key: &str,
) -> Res<()> {
    let (stop_tx, stop_rx) = std::sync::mpsc::channel::<()>();
    let _subscriber = session
        .declare_subscriber(key.to_owned())
        .callback(move |sample| {
            let bytes = sample.payload().to_bytes();
            let stop = seq_of(&bytes) == Some(STOP);
            if let Err(error) = publisher.put(sample.payload().clone()).wait() {
                eprintln!("zenoh-pingpong: pong: put failed: {error}");
            }
            if stop {
                let _ = stop_tx.send(());
            }
        })
        .wait()?;
    eprintln!("zenoh-pingpong: pong ready (zid {})", session.zid());
    let _ = stop_rx.recv();
    eprintln!("zenoh-pingpong: pong stopped by ping; {}", cpu_share());
    Ok(())
}

fn ping(
    cli: &Cli,
    session: &zenoh::Session,
    publisher: &zenoh::pubsub::Publisher<'_>,
    key: &str,
) -> Res<()> {
    let subscriber = session.declare_subscriber(key.to_owned()).wait()?;
    let mut data = vec![0u8; cli.payload];
    for (i, b) in data.iter_mut().enumerate().skip(8) {
        *b = (i % 10) as u8;
    }
    let timeout = Duration::from_millis(cli.timeout_ms);

    // Until pong answers: the sessions may still be connecting and declaring.
    let started = Instant::now();
    let mut probe = 0u64;
    loop {
        data[..8].copy_from_slice(&(STOP - 1 - probe).to_le_bytes());
        publisher.put(data.clone()).wait()?;
        if let Some(sample) = subscriber.recv_timeout(Duration::from_millis(100))? {
            if seq_of(&sample.payload().to_bytes()) == Some(STOP - 1 - probe) {
                break;
            }
        }
        probe += 1;
        if started.elapsed().as_secs_f64() > cli.connect_timeout_s {
            return Err(format!("no echo from pong within {} s", cli.connect_timeout_s).into());
        }
    }
    let connect_ms = started.elapsed().as_secs_f64() * 1e3;
    // drop late echoes of the probes
    while subscriber.try_recv()?.is_some() {}
    eprintln!("zenoh-pingpong: pong answered after {connect_ms:.1} ms ({probe} probes unanswered)");

    let pause = Duration::from_secs_f64(cli.interval_ms / 1e3);
    let mut hist = Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3)?;
    let mut lost = 0u64;
    let mut stray = 0u64;
    let t_start = Instant::now();
    for seq in 0..cli.warmup + cli.count {
        data[..8].copy_from_slice(&seq.to_le_bytes());
        let sent = Instant::now();
        publisher.put(data.clone()).wait()?;
        let rtt = loop {
            let left = timeout.saturating_sub(sent.elapsed());
            match subscriber.recv_timeout(left)? {
                Some(sample) if seq_of(&sample.payload().to_bytes()) == Some(seq) => {
                    break Some(sent.elapsed());
                }
                Some(_) => stray += 1,
                None => break None,
            }
        };
        match rtt {
            Some(rtt) if seq >= cli.warmup => {
                hist.saturating_record(rtt.as_nanos().max(1) as u64);
            }
            Some(_) => {}
            None => lost += 1,
        }
        if !pause.is_zero() {
            std::thread::sleep(pause);
        }
    }
    let wall_s = t_start.elapsed().as_secs_f64();
    data[..8].copy_from_slice(&STOP.to_le_bytes());
    publisher.put(data.clone()).wait()?;
    let _ = subscriber.recv_timeout(Duration::from_millis(500));

    let us = |q: f64| hist.value_at_quantile(q) as f64 / 1e3;
    println!(
        "zenoh-pingpong: {} pings of {} B, {} ms apart, publisher {:?}, lowlatency {}: round trip µs: min {:.1} p50 {:.1} p90 {:.1} p99 {:.1} p99.9 {:.1} max {:.1} mean {:.1}; lost {lost}, stray {stray}",
        hist.len(),
        cli.payload,
        cli.interval_ms,
        cli.publisher,
        cli.lowlatency,
        hist.min() as f64 / 1e3,
        us(0.5),
        us(0.9),
        us(0.99),
        us(0.999),
        hist.max() as f64 / 1e3,
        hist.mean() / 1e3,
    );
    if let Some(out) = &cli.out {
        write_hgrm(&hist, &out.with_extension("percentiles-us.txt"))?;
        let json = format!(
            concat!(
                "{{\n  \"tool\": \"zenoh-pingpong\",\n  \"zenoh\": \"1.10.2\",\n",
                "  \"count\": {},\n  \"warmup\": {},\n  \"payload_bytes\": {},\n  \"interval_ms\": {},\n",
                "  \"publisher\": \"{}\",\n  \"lowlatency\": {},\n  \"config\": {},\n",
                "  \"lost\": {},\n  \"stray\": {},\n  \"connect_ms\": {:.3},\n  \"wall_s\": {:.3},\n",
                "  \"round_trip_us\": {{ \"min\": {:.3}, \"p50\": {:.3}, \"p90\": {:.3}, \"p99\": {:.3}, \"p99_9\": {:.3}, \"max\": {:.3}, \"mean\": {:.3} }}\n}}\n"
            ),
            hist.len(),
            cli.warmup,
            cli.payload,
            cli.interval_ms,
            match cli.publisher {
                PublisherKind::Perf => "perf (express, Block, RealTime)",
                PublisherKind::Plain => "plain (zenoh defaults, as the tunnel)",
            },
            cli.lowlatency,
            cli.config
                .as_ref()
                .map(|p| format!("\"{}\"", p.display()))
                .unwrap_or_else(|| "null".into()),
            lost,
            stray,
            connect_ms,
            wall_s,
            hist.min() as f64 / 1e3,
            us(0.5),
            us(0.9),
            us(0.99),
            us(0.999),
            hist.max() as f64 / 1e3,
            hist.mean() / 1e3,
        );
        fs::write(out.with_extension("json"), json)?;
    }
    eprintln!("zenoh-pingpong: ping {}", cpu_share());
    if lost > 0 {
        return Err(format!("{lost} pings got no echo within {} ms", cli.timeout_ms).into());
    }
    Ok(())
}

/// This process's CPU time (user + system, all threads) over its life, from /proc/self/stat.
fn cpu_share() -> String {
    let stat = fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let uptime = fs::read_to_string("/proc/uptime").unwrap_or_default();
    // the fields after the command name (which may hold spaces) start at field 3
    let rest: Vec<&str> = stat
        .rsplit_once(')')
        .map(|(_, r)| r.split_whitespace().collect())
        .unwrap_or_default();
    let field = |n: usize| rest.get(n - 3).and_then(|v| v.parse::<f64>().ok());
    let up = uptime
        .split_whitespace()
        .next()
        .and_then(|v| v.parse::<f64>().ok());
    // clock ticks: 100 on Linux x86-64 (USER_HZ)
    match (field(14), field(15), field(22), up) {
        (Some(ut), Some(st), Some(start), Some(up)) => {
            let cpu = (ut + st) / 100.0;
            let life = up - start / 100.0;
            format!(
                "CPU {cpu:.2} s in {life:.1} s, {:.1} % of one CPU",
                100.0 * cpu / life.max(1e-9)
            )
        }
        _ => "CPU share unknown".into(),
    }
}

/// HdrHistogram's percentile distribution text (the `.hgrm` that HistogramLogProcessor and the
/// plotter read), values in µs (nanosecond histogram, output unit ratio 1000).
fn write_hgrm(hist: &Histogram<u64>, path: &std::path::Path) -> Res<()> {
    let mut f = fs::File::create(path)?;
    writeln!(
        f,
        "{:>12} {:>14} {:>10} {:>14}\n",
        "Value", "Percentile", "TotalCount", "1/(1-Percentile)"
    )?;
    let mut total = 0u64;
    for v in hist.iter_quantiles(5) {
        total += v.count_since_last_iteration();
        let q = v.quantile_iterated_to();
        let inv = if q < 1.0 {
            format!("{:14.2}", 1.0 / (1.0 - q))
        } else {
            String::new()
        };
        writeln!(
            f,
            "{:12.3} {:2.12} {:10} {}",
            v.value_iterated_to() as f64 / 1e3,
            q,
            total,
            inv
        )?;
    }
    let mean = hist.mean() / 1e3;
    let sd = hist.stdev() / 1e3;
    writeln!(f, "#[Mean    = {mean:12.3}, StdDeviation   = {sd:12.3}]")?;
    writeln!(
        f,
        "#[Max     = {:12.3}, Total count    = {:12}]",
        hist.max() as f64 / 1e3,
        hist.len()
    )?;
    Ok(())
}
