//! `pendulum-link`: one host's end of the loop's network path (docs/TWO_HOSTS.md).
//!
//! On the plant's host (`--host plant`) it reads the plant's states from iceoryx2 and puts each
//! one on zenoh as `<prefix>/state`, and it writes every `<prefix>/torque` that arrives from
//! zenoh into iceoryx2 for the plant; on the controller's host (`--host controller`) the other
//! way round. The loop processes are unchanged: each sees its peer behind a bridge, as through
//! iceoryx2's zenoh tunnel (runtime::transport::bridge).
//!
//! One sample is one zenoh message, in the documented byte form of `common::linkwire` (88-byte
//! states, 96-byte torques, little-endian), on ordinary key expressions: any zenoh subscriber
//! (another language's binding, `z_sub`) can watch the loop. Publishers are declared express
//! (no batching), `CongestionControl::Block`, `Priority::RealTime` (`--congestion drop`: drop
//! when zenoh's queue is full, counted by zenoh only).
//!
//! Two paths, no hand-over between threads:
//! - iceoryx2 → zenoh: the main thread blocks in `ppoll` on the local service's event socket,
//!   takes every new sample and puts it (`put().wait()`);
//! - zenoh → iceoryx2: zenoh's receive thread runs the subscriber's callback, which decodes the
//!   payload and publishes and notifies on the local service (iceoryx2's thread-safe ports).
//!
//! A payload of another length or layout version is refused and counted, never forwarded.
//! At exit (SIGINT/SIGTERM) it prints one summary line and, with `--out DIR`, writes
//! `DIR/link-<host>.json` (runtime::report::LinkReport).

mod report;

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use anyhow::{Result, anyhow, bail};
use clap::{Parser, ValueEnum};
use common::linkwire;
use common::wire::{StateSample, TorqueSample};
use runtime::transport::bridge::{self, Inlet, Outlet};
use runtime::transport::{Payload, termination_requested, validate_domain};
use zenoh::qos::{CongestionControl, Priority};
use zenoh::{Config, Wait};

use report::{Hops, cpu_seconds, quantiles};
use runtime::report::LinkReport;

/// Which loop process runs on this host.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Host {
    /// plant-proc runs here: states go out, torques come in
    Plant,
    /// controller-proc runs here: torques go out, states come in
    Controller,
}

impl Host {
    fn name(self) -> &'static str {
        match self {
            Host::Plant => "plant",
            Host::Controller => "controller",
        }
    }
}

/// What zenoh does with a sample when its transmission queue is full.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Congestion {
    /// wait for room (nothing dropped; a cut link delays the sender)
    Block,
    /// drop the sample (counted by zenoh, not here)
    Drop,
}

#[derive(Parser, Debug)]
#[command(
    name = "pendulum-link",
    version,
    about = "One host's end of pendulum-rt's network path: iceoryx2 on this host, zenoh to the other",
    long_about = "One host's end of pendulum-rt's network path. On the plant's host it forwards \
the plant's states from iceoryx2 to zenoh (key <prefix>/state) and the torques from zenoh \
(<prefix>/torque) to iceoryx2; on the controller's host the other way round. Run one per host, \
beside plant-proc or controller-proc, with the same --domain; they find each other through zenoh \
(--listen on one, --connect on the other, or zenoh's scouting). Payloads: common::linkwire \
(88-byte states, 96-byte torques, little-endian; docs/TWO_HOSTS.md). Stops on SIGINT/SIGTERM."
)]
struct Cli {
    /// which loop process runs on this host
    #[arg(long, value_enum)]
    host: Host,
    /// the loop's domain (as given to plant-proc and controller-proc)
    #[arg(long)]
    domain: String,
    /// zenoh configuration file (JSON5, zenoh's own format); zenoh's defaults without it
    #[arg(long, value_name = "FILE.json5")]
    zenoh_config: Option<PathBuf>,
    /// listen on this zenoh endpoint, e.g. tcp/0.0.0.0:7447 (repeatable; added to the config's)
    #[arg(long, value_name = "ENDPOINT")]
    listen: Vec<String>,
    /// connect to this zenoh endpoint, e.g. tcp/192.0.2.7:7447 (repeatable; added to the config's)
    #[arg(long, value_name = "ENDPOINT")]
    connect: Vec<String>,
    /// zenoh's low-latency unicast transport (transport/unicast/lowlatency = true, qos off);
    /// both ends must agree
    #[arg(long)]
    lowlatency: bool,
    /// key expression prefix: <prefix>/state and <prefix>/torque
    #[arg(long, value_name = "KEYEXPR", default_value = "pendulum-rt/<domain>")]
    key_prefix: String,
    /// what zenoh does with a sample when its queue is full
    #[arg(long, value_enum, default_value_t = Congestion::Block)]
    congestion: Congestion,
    /// write DIR/link-<host>.json at exit (counts, CPU, the link's own hop times)
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
}

/// Exit status: 0 stopped by a signal after forwarding, 1 a failure while running, 2 a bad
/// flag or file (nothing touched yet).
fn main() -> ExitCode {
    let cli = Cli::parse();
    // everything the user gave is checked before any shared memory is touched
    let (prefix, config) = match check(&cli) {
        Ok(v) => v,
        Err(e) => {
            eprintln!("pendulum-link: error: {e:#}");
            return ExitCode::from(2);
        }
    };
    match run(&cli, &prefix, config) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("pendulum-link: error: {e:#}");
            ExitCode::from(1)
        }
    }
}

/// The flags and files, checked: the key prefix and zenoh's configuration.
fn check(cli: &Cli) -> Result<(String, Config)> {
    validate_domain(&cli.domain).map_err(|e| anyhow!("--domain {}: {e}", cli.domain))?;
    let prefix = key_prefix(cli)?;
    let config = zenoh_config(cli)?;
    if let Some(dir) = &cli.out
        && !dir.is_dir()
    {
        bail!("--out {}: not a directory", dir.display());
    }
    Ok((prefix, config))
}

/// The key prefix with `<domain>` filled in, checked as a zenoh key expression.
fn key_prefix(cli: &Cli) -> Result<String> {
    let p = cli.key_prefix.replace("<domain>", &cli.domain);
    zenoh::key_expr::KeyExpr::try_from(format!("{p}/state"))
        .map_err(|e| anyhow!("--key-prefix {p}: not a zenoh key expression: {e}"))?;
    Ok(p)
}

fn zenoh_config(cli: &Cli) -> Result<Config> {
    let mut config = match &cli.zenoh_config {
        Some(path) => Config::from_file(path)
            .map_err(|e| anyhow!("--zenoh-config {}: {e}", path.display()))?,
        None => Config::default(),
    };
    let add = |config: &mut Config, what: &str, flag: &str, endpoints: &[String]| -> Result<()> {
        if endpoints.is_empty() {
            return Ok(());
        }
        let key = format!("{what}/endpoints");
        let mut all: Vec<String> = config
            .get_json(&key)
            .ok()
            .and_then(|j| serde_json::from_str(&j).ok())
            .unwrap_or_default();
        all.extend(endpoints.iter().cloned());
        config
            .insert_json5(&key, &serde_json::to_string(&all)?)
            .map_err(|e| anyhow!("--{flag} {}: {e}", endpoints.join(" ")))
    };
    add(&mut config, "listen", "listen", &cli.listen)?;
    add(&mut config, "connect", "connect", &cli.connect)?;
    if cli.lowlatency {
        config
            .insert_json5("transport/unicast/lowlatency", "true")
            .and_then(|()| config.insert_json5("transport/unicast/qos/enabled", "false"))
            .map_err(|e| anyhow!("--lowlatency: {e}"))?;
    }
    Ok(config)
}

/// Counts shared by the two paths (relaxed atomics) and their hop times.
#[derive(Debug, Default)]
struct Counts {
    to_network: AtomicU64,
    from_network: AtomicU64,
    rejected_length: AtomicU64,
    rejected_version: AtomicU64,
    publish_errors: AtomicU64,
    put_errors: AtomicU64,
}

/// What one host forwards: the sample type read locally and the one written locally.
trait Side {
    type Out: Payload;
    type In: Payload;
    const OUT_KEY: &'static str;
    const IN_KEY: &'static str;
    fn encode(v: &Self::Out) -> Vec<u8>;
    fn decode(b: &[u8]) -> Result<Self::In, linkwire::LinkDecodeError>;
}

struct PlantSide;
impl Side for PlantSide {
    type Out = StateSample;
    type In = TorqueSample;
    const OUT_KEY: &'static str = "state";
    const IN_KEY: &'static str = "torque";
    fn encode(v: &StateSample) -> Vec<u8> {
        linkwire::encode_state(v).to_vec()
    }
    fn decode(b: &[u8]) -> Result<TorqueSample, linkwire::LinkDecodeError> {
        linkwire::decode_torque(b)
    }
}

struct ControllerSide;
impl Side for ControllerSide {
    type Out = TorqueSample;
    type In = StateSample;
    const OUT_KEY: &'static str = "torque";
    const IN_KEY: &'static str = "state";
    fn encode(v: &TorqueSample) -> Vec<u8> {
        linkwire::encode_torque(v).to_vec()
    }
    fn decode(b: &[u8]) -> Result<StateSample, linkwire::LinkDecodeError> {
        linkwire::decode_state(b)
    }
}

fn run(cli: &Cli, prefix: &str, config: Config) -> Result<()> {
    match cli.host {
        Host::Plant => {
            let (inlet, outlet, node) = bridge::plant_host(&cli.domain)?;
            forward::<PlantSide>(cli, prefix, config, inlet, outlet, node)
        }
        Host::Controller => {
            let (inlet, outlet, node) = bridge::controller_host(&cli.domain)?;
            forward::<ControllerSide>(cli, prefix, config, inlet, outlet, node)
        }
    }
}

fn forward<S: Side>(
    cli: &Cli,
    prefix: &str,
    config: Config,
    inlet: Inlet<S::Out>,
    outlet: Outlet<S::In>,
    node: bridge::LinkNode,
) -> Result<()> {
    let started = std::time::Instant::now();
    let cpu_start = cpu_seconds();
    let session = zenoh::open(config)
        .wait()
        .map_err(|e| anyhow!("opening the zenoh session: {e}"))?;
    let out_key = format!("{prefix}/{}", S::OUT_KEY);
    let in_key = format!("{prefix}/{}", S::IN_KEY);
    let publisher = session
        .declare_publisher(out_key.clone())
        .express(true)
        .congestion_control(match cli.congestion {
            Congestion::Block => CongestionControl::Block,
            Congestion::Drop => CongestionControl::Drop,
        })
        .priority(Priority::RealTime)
        .wait()
        .map_err(|e| anyhow!("declaring the zenoh publisher {out_key}: {e}"))?;

    let counts = Arc::new(Counts::default());
    let hops = Arc::new(Mutex::new(Hops::new()));
    let first_error: Arc<Mutex<Option<String>>> = Arc::default();
    let outlet = Arc::new(Mutex::new(outlet));
    let subscriber = {
        let (counts, hops, first_error, outlet) = (
            Arc::clone(&counts),
            Arc::clone(&hops),
            Arc::clone(&first_error),
            Arc::clone(&outlet),
        );
        session
            .declare_subscriber(in_key.clone())
            .callback(move |sample| {
                let t0 = runtime::clock::now_ns();
                let bytes = sample.payload().to_bytes();
                match S::decode(&bytes) {
                    Ok(v) => {
                        let sent = outlet.lock().map_err(|_| ()).and_then(|o| {
                            o.publish(&v).map_err(|e| note(&first_error, e.to_string()))
                        });
                        match sent {
                            Ok(()) => {
                                counts.from_network.fetch_add(1, Ordering::Relaxed);
                                let dt = runtime::clock::now_ns().saturating_sub(t0);
                                if let Ok(mut h) = hops.lock() {
                                    h.from_network.saturating_record(dt);
                                }
                            }
                            Err(()) => {
                                counts.publish_errors.fetch_add(1, Ordering::Relaxed);
                            }
                        }
                    }
                    Err(e) => {
                        let c = match e {
                            linkwire::LinkDecodeError::Length { .. } => &counts.rejected_length,
                            linkwire::LinkDecodeError::Version(_) => &counts.rejected_version,
                        };
                        c.fetch_add(1, Ordering::Relaxed);
                        note(
                            &first_error,
                            format!("a payload on {}: {e}", sample.key_expr()),
                        );
                    }
                }
            })
            .wait()
            .map_err(|e| anyhow!("declaring the zenoh subscriber {in_key}: {e}"))?
    };
    eprintln!(
        "pendulum-link: {} host, domain {}: {} -> zenoh {out_key}; zenoh {in_key} -> {} (zid {})",
        cli.host.name(),
        cli.domain,
        inlet.service(),
        outlet.lock().map(|o| o.service()).unwrap_or("?"),
        session.zid()
    );

    let mut failure = None;
    while !termination_requested() {
        if let Err(e) = inlet.wait(Duration::from_millis(100)) {
            failure = Some(anyhow!(e).context("waiting for the local process's samples"));
            break;
        }
        loop {
            let v = match inlet.try_recv() {
                Ok(Some(v)) => v,
                Ok(None) => break,
                Err(e) => {
                    failure = Some(anyhow!(e).context("reading the local process's samples"));
                    break;
                }
            };
            let t0 = runtime::clock::now_ns();
            match publisher.put(S::encode(&v)).wait() {
                Ok(()) => {
                    counts.to_network.fetch_add(1, Ordering::Relaxed);
                    if let Ok(mut h) = hops.lock() {
                        h.to_network
                            .saturating_record(runtime::clock::now_ns().saturating_sub(t0));
                    }
                }
                Err(e) => {
                    counts.put_errors.fetch_add(1, Ordering::Relaxed);
                    note(&first_error, format!("zenoh put on {out_key}: {e}"));
                }
            }
        }
        if failure.is_some() {
            break;
        }
    }

    // the callback holds the outlet: undeclare it first, then the ports, then the node
    let _ = subscriber.undeclare().wait();
    let _ = publisher.undeclare().wait();
    let zid = session.zid().to_string();
    let _ = session.close().wait();
    drop(outlet);
    drop(inlet);
    drop(node);

    let wall_s = started.elapsed().as_secs_f64();
    let cpu_s = cpu_seconds() - cpu_start;
    let hops = hops.lock().map_err(|_| anyhow!("hop times poisoned"))?;
    let first_error = first_error.lock().ok().and_then(|e| e.clone());
    let c = |a: &AtomicU64| a.load(Ordering::Relaxed);
    let report = LinkReport {
        host: cli.host.name().into(),
        domain: cli.domain.clone(),
        zid,
        out_key,
        in_key,
        congestion: format!("{:?}", cli.congestion).to_lowercase(),
        lowlatency: cli.lowlatency,
        to_network: c(&counts.to_network),
        from_network: c(&counts.from_network),
        rejected_length: c(&counts.rejected_length),
        rejected_version: c(&counts.rejected_version),
        publish_errors: c(&counts.publish_errors),
        put_errors: c(&counts.put_errors),
        first_error,
        wall_s,
        cpu_s,
        cpu_percent: if wall_s > 0.0 {
            100.0 * cpu_s / wall_s
        } else {
            0.0
        },
        to_network_ns: quantiles(&hops.to_network),
        from_network_ns: quantiles(&hops.from_network),
    };
    eprintln!("pendulum-link: {}", report.summary());
    if let Some(dir) = &cli.out {
        runtime::report::write_json(&LinkReport::path(dir, cli.host.name()), &report)?;
    }
    match failure {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

/// Keeps the first error message (later ones are counted only).
fn note(first: &Mutex<Option<String>>, msg: String) {
    if let Ok(mut f) = first.lock()
        && f.is_none()
    {
        eprintln!("pendulum-link: {msg} (later ones are counted only)");
        *f = Some(msg);
    }
}
