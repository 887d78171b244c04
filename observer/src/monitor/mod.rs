//! `pendulum-observe monitor`: a live terminal view of a running plant/controller pair.
//!
//! ```sh
//! pendulum-observe monitor --domain D      # D: the --domain given to both processes
//! ```
//!
//! It attaches to domain `D` (before, during or after the pair's run: it waits for the pair
//! up to `--wait-s`), redraws every `--refresh-ms` and leaves on `q`, `Esc` or `Ctrl-C` (or
//! SIGINT/SIGTERM, or SIGHUP when its terminal closes), restoring the terminal on every exit
//! path, a panic included, and removing its node from the domain (only a SIGKILL leaves it;
//! the next process in the domain removes a dead node). Leaving does
//! not stop or disturb the pair; neither does the pair leaving stop the monitor: it says so
//! and keeps the last data on screen until you quit.
//!
//! # What it costs the pair
//!
//! The monitor is a read-only [`runtime::transport::Tap`]: one more subscriber on the state
//! and the torque services, with no publisher, notifier or listener. It cannot send anything
//! into the loop or wake it; it polls every `--poll-ms` at SCHED_OTHER on any CPU. A slow or
//! stopped monitor never blocks the pair: past 128 unread samples per service it loses its
//! own oldest ones (counted as `states lost` / `torques lost`, on its screen only).
//!
//! It does cost the two publishers one thing, plainly: **attaching (and later leaving) makes
//! the plant's and the controller's next send update their connections** (iceoryx2 maps the
//! new subscriber's channel, or unmaps the departed one's, inside that `send`: a few system
//! calls and allocations on the real-time thread, once per publisher per attach or detach).
//! Every cycle after that costs what it costs without the monitor. To avoid even that, start
//! the monitor before the loop (it waits for the pair): the loop's set-up connects it.
//!
//! # What the screen shows
//!
//! Every time below is a CLOCK_MONOTONIC reading (both processes and the monitor on one
//! host share that clock) taken by the process that published the sample; "now" is the
//! monitor's own CLOCK_MONOTONIC when it draws. Only samples published within the last
//! `--window-s` seconds are kept and shown (at most 200 000 per series: at a 1 ms period
//! a window over 200 s shows the newest 200 000). Rehearsal samples (the plant's cache
//! warm-up exchange before each cycle) are counted, never plotted or timed.
//!
//! - **Header**: the domain; `plant: attached` while the state service has a publisher,
//!   `controller: attached` while the torque service has one (a SIGKILLed process counts as
//!   attached until its dead node is cleaned up, which the monitor does every second); the
//!   nominal period (ms) and the last cycle number k, from the newest state sample; the
//!   window. The second line says `waiting for the pair in domain D` until a plant or a
//!   controller appears, `live` while one is attached, and `the pair left domain D N s ago`
//!   once both have gone (the charts' time axis then ends at that moment).
//! - **θ (rad) and r**: the pendulum angle θ of each state sample, at the plant's publish
//!   time, and the reference r the law tracked, at the controller's publish time of each
//!   torque; x axis in seconds before now (−window … 0), said in the chart's title.
//! - **u (N·m)**: the torque u(k) the law commanded (before the plant's actuator limit), at
//!   the controller's publish time.
//! - **Counters** since the monitor attached: `states`, `torques` received (rehearsals
//!   excluded), `rehearsals` (warm-up states and their echoes), `states lost`, `torques
//!   lost` (gaps in the sequence numbers the monitor saw: *its* losses, not the loop's; states
//!   the controller skipped as stale are not counted as lost torques), `plant incarnations`
//!   (plant processes seen: more than 1 means a plant restarted); over the window: `max QP
//!   sweeps` (Hildreth iterations of the constrained law's QP in one cycle, 0 without a QP)
//!   and `QP limit hits` (cycles whose QP stopped at its iteration limit). `refusals` appears
//!   if the controller refused the plant (its design does not match).
//! - **Latency table**, over the window (CLOCK_MONOTONIC of the one host): `n` samples, the
//!   median `p50`, `p99` and `max` (nearest-rank percentiles: each figure is one measured
//!   value, the smallest with at least 50 % / 99 % of the values at or below it). Each of
//!   the three columns has one unit, named in its header: µs with three decimals (every ns),
//!   unless a figure of the column would have more than four digits before the point; then
//!   ms (rounded half up to the µs), then s. Rows:
//!   - `state latency`: the plant's state publish → the controller took the state;
//!   - `turnaround`: the controller took the state → it published the torque (the law's step
//!     plus its bookkeeping);
//!   - `compute`: inside the law's step, as the controller measured it;
//!   - `state→torque`: the state's publish → its torque's publish (the round trip short of
//!     the torque's transport and the plant's wake-up);
//!   - `|period error|`: |this state's publish − the previous state's − the period|, for
//!     consecutive states of one plant: the regularity of the states on the wire (the
//!     plant's own `period_jitter_ns` histogram measures its wake-ups, which come earlier
//!     and vary more).
//!
//!   The first four come from a torque and its own state (paired by sequence number); a
//!   torque whose state the monitor lost has none.
//!
//! **Any terminal size.** No figure is ever cut: every cell is sized from its formatted text.
//! When the terminal is too small, whole latency columns (`n`, then `p50`, then `p99`) and
//! whole panels (the u chart, the θ chart, the counters, the latency table) are left out, and
//! the header's last line says what and how large a terminal shows everything, e.g.
//! `terminal 60×20: θ chart, u chart and latency columns n/p50 hidden, needs 72×21`; header
//! segments wrap onto more lines rather than being clipped; each chart says its x axis in its
//! title (`x: s before now`). The rules are in the `layout` module; `tests/tests/monitor.rs`
//! resizes a live monitor to 80×24, 60×20 and 40×12 and compares every figure on screen with
//! the same window computed from the run's recording.
//!
//! The figures are the monitor's view of the wire; the processes' own histograms
//! (`plant.json`, `controller.json`, `report.json`) count every cycle and are the record.

mod keys;
mod layout;
mod model;
mod store;
mod view;

use std::io::IsTerminal;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::Args;
use ratatui::DefaultTerminal;
use runtime::cli::UsageError;
use runtime::transport::{Tap, termination_requested};

use crate::check_range;
use keys::{Input, Keyboard};

pub use layout::{Plan, Unit, hidden_message, plan};
pub use model::{Counters, LATENCY_ROWS, Model, Snapshot};
pub use store::{MAX_PER_SERIES, Series, Summary, envelope, summarize};
pub use view::{Header, Presence};

/// Flags of `monitor`.
#[derive(Debug, Args)]
pub struct MonitorCmd {
    /// The domain of the pair to watch (as given to both processes).
    #[arg(long)]
    pub domain: String,
    /// Seconds of history shown in the charts and used for the latency percentiles and the
    /// QP figures (1–600); older samples are dropped, and at most 200 000 are kept per
    /// series (at a 1 ms period: 200 s).
    #[arg(long, default_value_t = 10, value_name = "S")]
    pub window_s: u64,
    /// Redraw the screen every this many ms (50–5000).
    #[arg(long, default_value_t = 250, value_name = "MS")]
    pub refresh_ms: u64,
    /// Read the samples and the keyboard every this many ms (1–1000). The monitor's buffer
    /// holds 128 samples per service: at a 1 ms period with rehearsals (two samples per
    /// cycle) that is 64 ms of slack before it loses (and counts) samples.
    #[arg(long, default_value_t = 10, value_name = "MS")]
    pub poll_ms: u64,
    /// Give up with an error if neither a plant nor a controller has appeared in the domain
    /// after this long (s; 0 waits forever).
    #[arg(long, default_value_t = 30, value_name = "S")]
    pub wait_s: u64,
}

/// What ends the loop besides a key (SIGINT, SIGTERM, SIGHUP), and SIGWINCH's flag.
struct Flags {
    stop: Box<dyn Fn() -> bool>,
    resized: Arc<AtomicBool>,
}

/// Restores the terminal when dropped (every return and unwind; ratatui's panic hook
/// restores it before the panic message too).
struct TerminalGuard(DefaultTerminal);

impl TerminalGuard {
    fn new() -> Result<Self> {
        match ratatui::try_init() {
            Ok(t) => Ok(Self(t)),
            Err(e) => {
                ratatui::restore();
                Err(e).context("setting up the terminal (raw mode, alternate screen)")
            }
        }
    }
}

impl Drop for TerminalGuard {
    fn drop(&mut self) {
        let _ = self.0.show_cursor();
        ratatui::restore();
    }
}

impl std::fmt::Debug for TerminalGuard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("TerminalGuard")
    }
}

impl MonitorCmd {
    /// Checks every flag (before any shared memory is touched).
    pub fn check(&self) -> Result<()> {
        crate::check_domain(&self.domain)?;
        check_range("--window-s", self.window_s, 1, 600)?;
        check_range("--refresh-ms", self.refresh_ms, 50, 5000)?;
        check_range("--poll-ms", self.poll_ms, 1, 1000)?;
        Ok(())
    }

    /// Runs the monitor until a quit key, a signal, or `--wait-s` without a pair.
    pub fn run(self) -> Result<()> {
        self.check()?;
        if !std::io::stdout().is_terminal() {
            return Err(UsageError(
                "monitor draws on a terminal: its standard output is not one (to record a run, use `pendulum-observe record`)"
                    .into(),
            )
            .into());
        }
        runtime::transport::install_termination_handler()?;
        // a closed terminal (SIGHUP) ends the monitor the same way, its node removed; a
        // resized one (SIGWINCH) is redrawn at once
        let (hangup, resized) = (
            Arc::new(AtomicBool::new(false)),
            Arc::new(AtomicBool::new(false)),
        );
        for (sig, flag) in [
            (signal_hook::consts::SIGHUP, &hangup),
            (signal_hook::consts::SIGWINCH, &resized),
        ] {
            signal_hook::flag::register(sig, Arc::clone(flag))
                .context("installing the SIGHUP/SIGWINCH handlers")?;
        }
        let flags = Flags {
            stop: Box::new(move || termination_requested() || hangup.load(Ordering::Relaxed)),
            resized,
        };
        let mut keys = Keyboard::open().context("opening the terminal (/dev/tty) for the keys")?;
        let tap = Tap::new(&self.domain, "monitor")?;
        let mut term = TerminalGuard::new()?;
        let result = self.watch(&tap, &mut term.0, &mut keys, &flags);
        drop(term);
        drop(tap);
        result
    }

    fn watch(
        &self,
        tap: &Tap,
        term: &mut DefaultTerminal,
        keys: &mut Keyboard,
        flags: &Flags,
    ) -> Result<()> {
        let mut model = Model::new(self.window_s * 1_000_000_000, MAX_PER_SERIES);
        let poll = Duration::from_millis(self.poll_ms);
        let refresh = Duration::from_millis(self.refresh_ms);
        let start = Instant::now();
        let mut last_cleanup = start;
        let mut next_draw = start;
        let mut seen = false;
        // when both left: the monitor's clock then (ns) and the instant
        let mut left: Option<(u64, Instant)> = None;
        let mut torques = Vec::with_capacity(2 * runtime::transport::BUFFER);
        loop {
            // torques first, then states; states fed before torques (see Pairer)
            torques.clear();
            while let Some(t) = tap.try_recv_torque()? {
                torques.push(t);
            }
            while let Some(s) = tap.try_recv_state()? {
                model.state(&s);
            }
            for t in &torques {
                model.torque(t);
            }
            if (flags.stop)() {
                return Ok(());
            }
            let now = Instant::now();
            let (plant, controller) = (tap.plant_publishing(), tap.controller_publishing());
            if plant || controller {
                seen = true;
                left = None;
            } else if seen {
                left.get_or_insert((runtime::clock::now_ns(), now));
            } else if self.wait_s > 0
                && now.duration_since(start) >= Duration::from_secs(self.wait_s)
            {
                bail!(
                    "no plant or controller appeared in domain {} within --wait-s {} s",
                    self.domain,
                    self.wait_s
                );
            }
            // a SIGKILLed process's ports stay listed until its node is cleaned up
            if now.duration_since(last_cleanup) >= Duration::from_secs(1) {
                tap.cleanup_dead_nodes();
                last_cleanup = now;
            }
            // the view's "now": frozen at the departure, so the last data stays
            let view_now = left.map_or_else(runtime::clock::now_ns, |(ns, _)| ns);
            model.evict(view_now);
            if now >= next_draw {
                let presence = match (seen, left) {
                    (false, _) => Presence::Waiting {
                        for_s: now.duration_since(start).as_secs(),
                        limit_s: self.wait_s,
                    },
                    (true, None) => Presence::Live,
                    (true, Some((_, at))) => Presence::Left {
                        ago_s: now.duration_since(at).as_secs(),
                    },
                };
                let header = Header {
                    domain: &self.domain,
                    plant,
                    controller,
                    presence,
                    refresh_ms: self.refresh_ms,
                };
                let drawn = term.size().and_then(|size| {
                    let snap = model.snapshot(view_now, view::buckets(size.width));
                    term.draw(|f| view::draw(f, &header, &snap)).map(|_| ())
                });
                if let Err(e) = drawn {
                    if (flags.stop)() {
                        return Ok(()); // the terminal hung up
                    }
                    return Err(e).context("drawing");
                }
                next_draw = now + refresh;
            }
            // the poll interval doubles as the wait for a key
            let timeout = poll.min(next_draw.saturating_duration_since(Instant::now()));
            match keys.wait(timeout) {
                Input::Quit | Input::Hangup => return Ok(()),
                Input::Nothing => {}
            }
            if flags.resized.swap(false, Ordering::Relaxed) {
                next_draw = Instant::now();
            }
        }
    }
}
