//! `pendulum-observe serve`: a domain's sample streams live over the Foxglove WebSocket
//! protocol, for Foxglove and Lichtblick (Open connection → Foxglove WebSocket →
//! `ws://127.0.0.1:8765`).
//!
//! A read-only subscriber, like the recorder: a [`Tap`] polled every `--poll-ms` (torques
//! drained first, then states; states handed over before torques, see
//! [`recording::Pairer`]), and the same three channels as run.mcap, with the same topics, JSON
//! messages and generated JSON Schemas ([`recording::CHANNELS`]): what a client receives for
//! a cycle is byte for byte the message run.mcap holds for it. Each message's log time is the
//! sample's `publish_ns` (CLOCK_MONOTONIC) shifted to Unix time by one offset (CLOCK_REALTIME
//! − CLOCK_MONOTONIC) read when the server started, as in run.mcap.
//!
//! What it costs the loop: nothing it can wait on. The server runs in its own process,
//! SCHED_OTHER, on whatever CPU the scheduler gives it; the loop's publishers never wait for
//! a subscriber (a tap that falls more than [`runtime::transport::BUFFER`] samples behind
//! loses the oldest, counted as `states_lost`/`torques_lost`). Each client has a queue of
//! `--backlog` messages in the server; a client that reads slower than the loop publishes
//! (stalled, on a slow link) loses its oldest messages, and neither the server's poll nor the
//! loop waits for it. The WebSocket work runs on the `foxglove` crate's tokio runtime (threads
//! of this process), never in the real-time processes, whose dependency trees hold neither
//! (`tests/tests/ci.rs`).
//!
//! Security: it listens on the loopback address unless `--host` says otherwise, and it
//! advertises no capability (no client publishing, services, parameters or assets): a client
//! can only subscribe. Anyone who can reach the port sees the streams; there is no
//! authentication, so expose it (`--host 0.0.0.0`) only on a network you trust.

use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{Context as _, Result, bail};
use clap::Args;
use foxglove::{Context, PartialMetadata, RawChannel, Schema, WebSocketServer};
use recording::{CHANNELS, Pairer, RecorderCounters};
use runtime::cli::UsageError;
use runtime::transport::{Tap, termination_requested};

use crate::{PROGRAM, check_range};

/// Flags of `serve`.
#[derive(Debug, Args)]
pub struct ServeCmd {
    /// The domain of the pair to serve (as given to both processes).
    #[arg(long)]
    pub domain: String,
    /// The address to listen on. The default, the loopback address, lets only this host
    /// connect; 0.0.0.0 (or an interface's address) lets other hosts connect, with no
    /// authentication.
    #[arg(long, default_value = "127.0.0.1")]
    pub host: String,
    /// The TCP port (0: a free one, printed at the start).
    #[arg(long, default_value_t = 8765)]
    pub port: u16,
    /// Poll interval (ms, 1–1000). The subscriber buffer holds 128 samples per service: at a
    /// 1 ms period with rehearsals (two samples per cycle) that is 64 ms of slack.
    #[arg(long, default_value_t = 10)]
    pub poll_ms: u64,
    /// Give up with an error if no plant or controller has appeared in the domain after this
    /// long (s; 0, the default, waits forever).
    #[arg(long, default_value_t = 0)]
    pub wait_s: u64,
    /// Finish this long after the plant and the controller have both left (s). 0, the
    /// default, serves until SIGINT/SIGTERM: a pair that starts again in the domain is
    /// served again (a new plant incarnation).
    #[arg(long, default_value_t = 0)]
    pub linger_s: u64,
    /// Messages queued per client (1–1000000) before its oldest are dropped: a client that
    /// reads slower than the loop publishes loses its oldest messages, nobody waits for it.
    #[arg(long, default_value_t = 1024)]
    pub backlog: usize,
    /// Print the counts every N s (0: only at the end).
    #[arg(long, default_value_t = 0)]
    pub progress_s: u64,
}

/// What the server has sent: messages logged per channel (to every subscribed client).
#[derive(Debug, Default, Clone, Copy)]
struct Served {
    states: u64,
    torques: u64,
    timings: u64,
}

fn summary(s: &Served, c: &RecorderCounters, clients: usize) -> String {
    format!(
        "{} states, {} torques, {} timings served; {} rehearsals not served; lost {} states and {} torques; {} torques without their state; {} plant incarnation{}; {clients} client{} connected",
        s.states,
        s.torques,
        s.timings,
        c.rehearsals,
        c.states_lost,
        c.torques_lost,
        c.torques_unpaired,
        c.plant_incarnations,
        if c.plant_incarnations == 1 { "" } else { "s" },
        if clients == 1 { "" } else { "s" },
    )
}

/// The three channels in a context of their own (so that the server serves only them).
struct Channels {
    state: Arc<RawChannel>,
    torque: Arc<RawChannel>,
    timing: Arc<RawChannel>,
    /// CLOCK_REALTIME − CLOCK_MONOTONIC (ns) at the start: a sample's log time.
    offset_ns: i128,
    buf: Vec<u8>,
}

impl Channels {
    fn new(ctx: &Arc<Context>) -> Result<Self> {
        let build = |i: usize| -> Result<Arc<RawChannel>> {
            let c = &CHANNELS[i];
            ctx.channel_builder(c.topic)
                .message_encoding("json")
                .schema(Schema::new(
                    c.schema_name,
                    "jsonschema",
                    c.schema().into_bytes(),
                ))
                .build_raw()
                .with_context(|| format!("creating the channel {}", c.topic))
        };
        Ok(Self {
            state: build(0)?,
            torque: build(1)?,
            timing: build(2)?,
            offset_ns: i128::from(runtime::clock::realtime_ns())
                - i128::from(runtime::clock::now_ns()),
            buf: Vec::with_capacity(1024),
        })
    }

    fn log<T: serde::Serialize>(&mut self, which: u8, stamp_ns: u64, msg: &T) -> Result<()> {
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, msg)?;
        let t = (i128::from(stamp_ns) + self.offset_ns).clamp(0, i128::from(u64::MAX)) as u64;
        let ch = match which {
            0 => &self.state,
            1 => &self.torque,
            _ => &self.timing,
        };
        ch.log_with_meta(&self.buf, PartialMetadata { log_time: Some(t) });
        Ok(())
    }
}

impl ServeCmd {
    /// Checks every flag (before any shared memory is touched or any port is opened).
    pub fn check(&self) -> Result<()> {
        crate::check_domain(&self.domain)?;
        check_range("--poll-ms", self.poll_ms, 1, 1000)?;
        check_range("--backlog", self.backlog as u64, 1, 1_000_000)?;
        if self.host.parse::<std::net::IpAddr>().is_err() {
            return Err(UsageError(format!(
                "--host {}: not an IP address (127.0.0.1, 0.0.0.0, ::1, …)",
                self.host
            ))
            .into());
        }
        Ok(())
    }

    /// Serves until a signal, or `--linger-s` after the pair has left.
    pub fn run(self) -> Result<()> {
        self.check()?;
        runtime::transport::install_termination_handler()?;
        let ctx = Context::new();
        let mut channels = Channels::new(&ctx)?;
        // the port first: a port in use fails before any shared memory is touched
        let server = WebSocketServer::new()
            .name(format!(
                "pendulum-rt {PROGRAM} serve, domain {}",
                self.domain
            ))
            .bind(self.host.clone(), self.port)
            .message_backlog_size(self.backlog)
            .context(&ctx)
            .start_blocking()
            .map_err(|e| {
                UsageError(format!(
                    "--host {} --port {}: cannot listen: {e}",
                    self.host, self.port
                ))
            })?;
        let tap = Tap::new(&self.domain, "server")?;
        say!(
            "{PROGRAM} serve: domain {} on ws://{}:{} (Foxglove WebSocket protocol, read-only; Ctrl-C ends)",
            self.domain,
            self.host,
            server.port()
        );
        let mut pairer = Pairer::default();
        let mut served = Served::default();
        let poll = Duration::from_millis(self.poll_ms);
        let start = Instant::now();
        let (mut last_progress, mut last_cleanup) = (start, start);
        let mut seen = false;
        let mut left_at: Option<Instant> = None;
        let mut torques = Vec::with_capacity(2 * runtime::transport::BUFFER);
        let failure = loop {
            let stop = termination_requested();
            torques.clear();
            while let Some(t) = tap.try_recv_torque()? {
                torques.push(t);
            }
            while let Some(s) = tap.try_recv_state()? {
                if let Some(m) = pairer.state(&s) {
                    channels.log(0, s.publish_ns, &m)?;
                    served.states += 1;
                }
            }
            for t in &torques {
                if let Some((m, timing)) = pairer.torque(t) {
                    channels.log(1, t.publish_ns, &m)?;
                    served.torques += 1;
                    if let Some(timing) = timing {
                        channels.log(2, t.publish_ns, &timing)?;
                        served.timings += 1;
                    }
                }
            }
            if stop {
                break None;
            }
            let now = Instant::now();
            if tap.plant_publishing() || tap.controller_publishing() {
                seen = true;
                left_at = None;
            } else if seen {
                let t = *left_at.get_or_insert(now);
                if self.linger_s > 0 && now.duration_since(t) >= Duration::from_secs(self.linger_s)
                {
                    break None;
                }
            } else if self.wait_s > 0
                && now.duration_since(start) >= Duration::from_secs(self.wait_s)
            {
                break Some(format!(
                    "no plant or controller appeared in domain {} within --wait-s {} s",
                    self.domain, self.wait_s
                ));
            }
            if now.duration_since(last_cleanup) >= Duration::from_secs(1) {
                tap.cleanup_dead_nodes();
                last_cleanup = now;
            }
            if self.progress_s > 0
                && now.duration_since(last_progress) >= Duration::from_secs(self.progress_s)
            {
                say!(
                    "{PROGRAM} serve: {}",
                    summary(&served, &pairer.counters(), server.client_count())
                );
                last_progress = now;
            }
            std::thread::sleep(poll);
        };
        let clients = server.client_count();
        drop(tap);
        server.stop().wait_blocking();
        say!(
            "{PROGRAM} serve: {}",
            summary(&served, &pairer.counters(), clients)
        );
        match failure {
            None => Ok(()),
            Some(f) => bail!("{f}"),
        }
    }
}
