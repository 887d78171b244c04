//! The one lifecycle both processes go through, from the RT set-up to the results:
//!
//! 1. the termination handler is installed and every user input checked (by the process);
//! 2. [`rt_startup`]: the RT request applied (each refusal a warning), the stack and the
//!    allocator pool pre-faulted, the timer overhead measured, start time and command line
//!    recorded;
//! 3. the ports are opened (by the process), then [`drive`]:
//!    1. waits for the peer ([`await_peer`]); a termination request here ends the run
//!       without a loop;
//!    2. starts the [`PeerWatch`] on the peer and hands its counters to the loop;
//!    3. warms the ports up, runs the process's own preparation (start time, probe, ...);
//!    4. runs the loop on a thread of its own ([`on_loop_thread`]), inside an [`RtSection`]:
//!       the allocator pool is on, the thread's system calls are limited to the allow-list of
//!       [`crate::seccomp`] (unless `--no-seccomp`), it carries the RT name and its activity
//!       is snapshotted, the loop is timed; the calling thread joins it;
//!    5. closes the loop's interval logs (on the calling thread);
//! 4. the process writes its results from the [`LoopOutcome`] **whatever the loop's result**
//!    (error, signal, dead peer), and only then returns the loop's error.
//!
//! The pairs (pool on/off, thread name set/restored, timer start/stop) are guards: they are
//! undone on every path out of the loop, a panic included.

use std::sync::Arc;
use std::time::Duration;

use anyhow::Result;

use crate::liveness::{PeerEvents, PeerWatch};

pub use runfiles::facts::{LoopTime, ProcessFacts};

/// The start-up both processes share, before their ports exist: applies the RT request,
/// prints each refused privilege as a warning, pre-faults the stack and the allocator pool,
/// and measures the timer overhead.
pub fn rt_startup(process: &'static str, req: &crate::rt::RtRequest) -> ProcessFacts {
    let start_time = crate::clock::utc_now();
    let rt = crate::rt::apply(req);
    for w in &rt.warnings {
        eprintln!("{process}-proc: warning: {w}");
    }
    if rt.mlock {
        crate::rt::prefault_stack();
    }
    crate::rtalloc::prefault_pool();
    let timer_overhead = crate::clock::timer_overhead(100_000);
    ProcessFacts {
        process,
        rt,
        timer_overhead,
        stale_nodes_cleaned: 0,
        cmdline: std::env::args().collect(),
        start_time,
        seccomp: true,
    }
}

/// Reports the start-up clean-up and waits for the peer with `wait` (the ports'
/// `wait_for_peer`). Returns `Ok(true)` if a termination request came first, `Ok(false)` once
/// the peer is there, and an error naming the domain when `timeout_s` passes.
pub fn await_peer(
    facts: &mut ProcessFacts,
    cleaned: crate::transport::CleanupReport,
    peer: &str,
    domain: &str,
    timeout_s: f64,
    wait: impl FnOnce(Duration, &dyn Fn() -> bool) -> Result<bool>,
) -> Result<bool> {
    let process = facts.process;
    facts.stale_nodes_cleaned = cleaned.cleaned;
    if cleaned.cleaned > 0 {
        eprintln!(
            "{process}-proc: removed {} dead node(s) of domain {domain:?}",
            cleaned.cleaned
        );
    }
    eprintln!("{process}-proc: waiting for the {peer} in domain {domain:?} ...");
    let stop = || crate::transport::termination_requested();
    let connected = wait(Duration::from_secs_f64(timeout_s), &stop)?;
    let interrupted = crate::transport::termination_requested();
    if !connected && !interrupted {
        anyhow::bail!("no {peer} connected to domain {domain:?} within {timeout_s} s");
    }
    Ok(interrupted)
}

/// The real-time section of a loop thread, as a guard. [`RtSection::enter`] (on the loop
/// thread, just before the loop) opens the thread's activity file, builds the seccomp filter
/// when asked (it allocates: before the pool), switches the allocator pool on for the thread,
/// snapshots its activity, installs the filter, names the thread
/// [`crate::activity::rt_thread_name`] of the process and starts the wall and CPU clocks;
/// [`RtSection::finish`] (or the drop, on any other way out, a panic included) undoes what can
/// be undone in reverse order and measures (the filter stays: the thread ends with the loop).
/// The loop's wall and CPU time include the activity snapshots (two short `/proc` reads, a few
/// µs).
#[derive(Debug)]
pub struct RtSection {
    wall0: u64,
    cpu0: u64,
    window: Option<crate::activity::Window>,
    time: LoopTime,
    refused: Option<(&'static str, crate::seccomp::SeccompError)>,
}

impl RtSection {
    /// Enters the section (see the type's docs); `seccomp`: install the allow-list on the
    /// calling thread, for good (a failure is one warning on stderr, and the loop runs without).
    pub fn enter(process: &'static str, seccomp: bool) -> Self {
        let opened = crate::activity::Window::open();
        let filter = seccomp.then(|| crate::seccomp::LoopFilter::build(process, opened.fd()));
        let filter = match filter {
            Some(Err(e)) => {
                eprintln!("{process}-proc: warning: {e}: the loop runs without it");
                None
            }
            Some(Ok(f)) => Some(f),
            None => None,
        };
        // an installation failure is printed after the loop (a print here would count in the
        // loop's activity and show in its system-call trace)
        let mut refused = None;
        let seal = || {
            if let Some(f) = &filter {
                refused = f.install().err();
            }
        };
        // the clocks are read before the thread takes its RT name and after it gives it back:
        // the RT thread's system calls (as a tracer sees them by name) are the loop's own
        let cpu0 = crate::clock::thread_cpu_ns();
        let wall0 = crate::clock::now_ns();
        crate::rtalloc::enable_pool_for_this_thread();
        crate::iox2log::set_in_loop(true);
        let window = Some(opened.start_sealed(crate::activity::rt_thread_name(process), seal));
        let installed = filter.is_some() && refused.is_none();
        Self {
            wall0,
            cpu0,
            window,
            time: LoopTime {
                seccomp: installed,
                ..LoopTime::default()
            },
            refused: refused.map(|e| (process, e)),
        }
    }

    fn leave(&mut self) {
        let Some(window) = self.window.take() else {
            return;
        };
        self.time.activity = window.stop();
        crate::iox2log::set_in_loop(false);
        crate::rtalloc::disable_pool_for_this_thread();
        self.time.wall_ns = crate::clock::now_ns().saturating_sub(self.wall0);
        self.time.cpu_ns = crate::clock::thread_cpu_ns().saturating_sub(self.cpu0);
        if let Some((process, e)) = self.refused.take() {
            eprintln!("{process}-proc: warning: {e}: the loop ran without it");
        }
    }

    /// Leaves the section and returns what it measured.
    pub fn finish(mut self) -> LoopTime {
        self.leave();
        self.time
    }
}

impl Drop for RtSection {
    fn drop(&mut self) {
        self.leave();
    }
}

/// A process's real-time loop, as [`drive`] sees it.
pub trait RtLoop {
    /// How the loop ended when it returned normally.
    type End;
    /// Waits up to `timeout` for the peer's ports; `Ok(false)` when `stop()` became true or the
    /// time passed.
    fn wait_for_peer(&self, timeout: Duration, stop: &dyn Fn() -> bool) -> Result<bool>;
    /// Gives the loop the peer's liveness counters.
    fn watch_peer(&mut self, events: Arc<PeerEvents>);
    /// Touches the ports once so that the loop's first cycle is not the first use.
    fn warm_up(&mut self) -> Result<()>;
    /// Runs the loop.
    fn run(&mut self) -> Result<Self::End>;
    /// Finishes the interval logs (after the loop, off the RT path).
    fn close(&mut self);
}

/// What [`drive`] hands back once the peer was waited for.
#[derive(Debug)]
pub struct LoopOutcome<E> {
    /// The loop's result; `None` when a termination request came before the peer (the loop
    /// did not run).
    pub end: Option<Result<E>>,
    /// The loop's timing (zero when it did not run).
    pub time: LoopTime,
    /// The watch on the peer (`None` when the loop did not run); drop it after reading it.
    pub watch: Option<PeerWatch>,
}

impl<E> LoopOutcome<E> {
    /// Whether the run stopped before the loop (a termination request while waiting).
    pub fn interrupted_before_loop(&self) -> bool {
        self.end.is_none()
    }
}

/// Steps 3.1 to 3.5 of the lifecycle (module docs). `prepare` runs after the warm-up, just
/// before the loop (the plant fixes its start time and starts its probe there). An error
/// before the loop (no peer within `timeout_s`, the watch or the warm-up failing) is returned
/// as `Err`; once the loop has run, its error is in [`LoopOutcome::end`] and the results can
/// still be written.
pub fn drive<L: RtLoop>(
    facts: &mut ProcessFacts,
    lp: &mut L,
    cleaned: crate::transport::CleanupReport,
    domain: &str,
    peer: &'static str,
    timeout_s: f64,
    prepare: impl FnOnce(&mut L) -> Result<()>,
) -> Result<LoopOutcome<L::End>> {
    let interrupted = await_peer(facts, cleaned, peer, domain, timeout_s, |t, stop| {
        lp.wait_for_peer(t, stop)
    })?;
    if interrupted {
        return Ok(LoopOutcome {
            end: None,
            time: LoopTime::default(),
            watch: None,
        });
    }
    // the peer's end (exit or death) is signalled by the kernel to the watch, which also
    // removes a dead peer's ports
    let watch = PeerWatch::start(domain, peer)?;
    lp.watch_peer(watch.events());
    lp.warm_up()?;
    prepare(lp)?;
    if let Some(k) = crate::seccomp::arm_selftest_from_env().map_err(anyhow::Error::msg)? {
        eprintln!(
            "{}-proc: warning: {}: the loop will make a forbidden getpid at cycle {k} (a test of the seccomp filter)",
            facts.process,
            crate::seccomp::SELFTEST_ENV
        );
    }
    // a SIGBUS from here on is told as one in the loop (crate::shm)
    crate::shm::entering_loop();
    let logged_before = crate::iox2log::loop_messages();
    let (end, time) = on_loop_thread(facts.process, facts.seccomp, facts.rt.mlock, || lp.run())?;
    let logged = crate::iox2log::loop_messages() - logged_before;
    if logged > 0 {
        eprintln!(
            "{}-proc: note: iceoryx2 logged {logged} messages on the loop thread during the loop (counted there, not printed: crate::iox2log)",
            facts.process
        );
    }
    lp.close();
    Ok(LoopOutcome {
        end: Some(end),
        time,
        watch: Some(watch),
    })
}

/// Moves a value that is not `Send` to the loop thread and back ([`on_loop_thread`]).
struct Lent<T>(T);

// SAFETY: a `Lent` crosses threads only in `on_loop_thread`, which hands it to one scoped
// thread and blocks in `join` until that thread has ended: the value is only ever used by one
// thread at a time, and spawn and join order every access before and after. What makes the
// loop `!Send` is iceoryx2's single-threaded `Rc` reference counts and our `Cell`s; no other
// thread holds a clone of those `Rc`s (the peer watch builds its own node on its own thread,
// the printer, progress and probe threads share only `Arc`s of atomics), and iceoryx2 keeps no
// thread-local state, so nothing observes the move.
unsafe impl<T> Send for Lent<T> {}

/// Stack of the loop thread: 8 MiB, as the main thread that ran the loop before. Under
/// `mlockall(MCL_FUTURE)` the whole stack is locked and resident from the start.
pub const LOOP_STACK_BYTES: usize = 8 << 20;

/// Runs `body` (the loop) on a thread of its own, inside an [`RtSection`], and returns its
/// result and timing once the thread has ended.
///
/// The thread is spawned after the set-up and joined here, so that the seccomp filter it
/// installs for good ends with it ([`crate::seccomp`]); it inherits the calling thread's CPU
/// affinity, scheduling policy and priority, and pre-faults its stack when memory is locked.
/// SIGINT and SIGTERM are blocked in the calling thread while the loop runs, and unblocked in
/// the loop thread, so that they interrupt the loop's sleeps and waits as they did when the
/// loop ran on the main thread ([`crate::rt::block_termination_signals`]). A panic of the loop
/// is resumed here.
pub fn on_loop_thread<T>(
    process: &'static str,
    seccomp: bool,
    mlock: bool,
    body: impl FnOnce() -> T,
) -> Result<(T, LoopTime)> {
    let body = Lent(body);
    crate::rt::block_termination_signals()?;
    let joined = std::thread::scope(|s| {
        std::thread::Builder::new()
            .name(format!("{process}-loop"))
            .stack_size(LOOP_STACK_BYTES)
            .spawn_scoped(s, move || {
                let body = body;
                let _ = crate::rt::unblock_termination_signals();
                if mlock {
                    crate::rt::prefault_stack();
                }
                let section = RtSection::enter(process, seccomp);
                let out = (body.0)();
                let time = section.finish();
                Lent((out, time))
            })
            .map(|h| h.join())
    });
    let _ = crate::rt::unblock_termination_signals();
    match joined {
        Err(e) => Err(anyhow::Error::new(e).context("spawning the loop thread")),
        Ok(Err(panic)) => std::panic::resume_unwind(panic),
        Ok(Ok(Lent(v))) => Ok(v),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rt_section_restores_the_thread_name_and_pool_on_a_panic() {
        let before = crate::activity::thread_name_string();
        let r = std::panic::catch_unwind(|| {
            let _s = RtSection::enter("plant", false);
            assert!(crate::rtalloc::pool_enabled_for_this_thread());
            panic!("loop failed");
        });
        assert!(r.is_err());
        assert!(!crate::rtalloc::pool_enabled_for_this_thread());
        assert_eq!(crate::activity::thread_name_string(), before);
    }

    #[test]
    fn rt_section_measures_the_time_inside() {
        let s = RtSection::enter("controller", false);
        std::thread::sleep(Duration::from_millis(20));
        let t = s.finish();
        assert!(t.wall_ns >= 20_000_000, "{t:?}");
        assert!(!crate::rtalloc::pool_enabled_for_this_thread());
    }
}
