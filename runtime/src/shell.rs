//! The one process shell: every step of a process's run, from its checked flags to its exit
//! status, written once in [`run_process`]; what differs between the plant and the controller
//! is a [`Process`] (its checks and files, its ports and loop, its report, its summary).
//!
//! The steps, in order (with the steps of [`crate::lifecycle`] they are):
//!
//! 1. the termination handler (SIGINT, SIGTERM and SIGHUP only set a flag from here on) (lifecycle step 1);
//! 2. [`Process::setup`]: every user input checked, nothing created yet (lifecycle step 1); then `--out`
//!    created and probed for writing;
//! 3. `--check`: the results' disk space checked as the reservation would, then exit 0;
//! 4. the results' disk space reserved ([`Results::reserve`]), `/dev/shm` checked for the
//!    segments this process maps, the SIGBUS handler installed: all before shared memory;
//! 5. the RT start-up ([`crate::lifecycle::rt_startup`]) (lifecycle step 2);
//! 6. [`Process::open`]: the ports and the loop (lifecycle step 3);
//! 7. [`crate::lifecycle::drive`]: the peer, its watch, the warm-up, [`Process::prepare`], the
//!    loop on its thread (lifecycle step 3.1–3.5); then [`Process::stopped`] on every way out of `drive`
//!    (the process's helper threads end there), and an error before the loop ends the run;
//! 8. the outcome unpacked ([`Ended`]), the watch on the peer read and dropped;
//! 9. the results, **whatever the loop's end** (lifecycle step 4): [`Process::write_report`] (its JSON
//!    first), the resolved settings (`config.<process>.toml`), [`Process::write_data`]
//!    (histograms, trace); each file is attempted and each failure is one line on stderr;
//! 10. [`Process::summary`] on stderr; then the loop's error if it failed
//!     ([`Process::loop_failed`]), else the results' failures as one error, else
//!     [`Process::exit`].

use std::path::PathBuf;

use anyhow::{Context, Result};

use crate::cli::{RtFlags, UsageError};
use crate::lifecycle::{LoopTime, ProcessFacts, RtLoop};
use crate::results::{Need, Results};

/// What a process tells the shell once its flags are checked ([`Process::setup`]).
#[derive(Debug)]
pub struct Setup {
    /// The real-time flags (CPU, priority, memory lock, seccomp, domain).
    pub rt: RtFlags,
    /// The results directory (`--out`).
    pub out: PathBuf,
    /// `--check`: stop after the checks.
    pub check: bool,
    /// Seconds to wait for the peer.
    pub peer_timeout_s: f64,
    /// Bytes of one sample this process publishes (for the `/dev/shm` check).
    pub sample_bytes: usize,
    /// Upper bounds of every results file it writes.
    pub need: Need,
}

/// How a run that reached its peer ended, for the report and the summary.
#[derive(Debug, Default)]
pub struct Ended {
    /// A termination request ended the run (before or during the loop).
    pub interrupted: bool,
    /// The loop failed with this error (the results are written all the same).
    pub loop_error: Option<anyhow::Error>,
    /// The watch saw the peer's process die (killed or crashed).
    pub peer_died: bool,
    /// When the watch last saw a peer process end (`CLOCK_MONOTONIC` ns; 0: never).
    pub peer_end_noticed_ns: u64,
    /// A peer process was seen in this host's registry (`false`: it ran behind a bridge).
    pub peer_on_this_host: bool,
}

/// What differs between the processes; [`run_process`] owns every step (module docs).
pub trait Process {
    /// `"plant"` or `"controller"` (the results' and the messages' name: `<NAME>-proc`).
    const NAME: &'static str;
    /// The peer's name, `"controller"` or `"plant"`.
    const PEER: &'static str;
    /// The program's name in messages (`"plant-proc"`, `"controller-proc"`).
    const PROGRAM: &'static str;
    /// The loop.
    type Loop: RtLoop;
    /// What a run that wrote its results returns (`Default`: the value after `--check`).
    type Exit: Default;

    /// Checks every user input before anything is created (a [`UsageError`] names the bad
    /// value).
    fn setup(&mut self) -> Result<Setup>;
    /// After the RT start-up: opens the ports and builds the loop; returns the start-up
    /// clean-up of the domain with it.
    fn open(&mut self) -> Result<(Self::Loop, crate::transport::CleanupReport)>;
    /// Just before the loop, after the warm-up (the plant fixes its start time here).
    fn prepare(&mut self, _lp: &mut Self::Loop) -> Result<()> {
        Ok(())
    }
    /// After `drive`, on every way out of it (its helper threads end here).
    fn stopped(&mut self, _lp: &mut Self::Loop) {}
    /// Whether the loop's normal end was a termination request.
    fn signalled(end: &<Self::Loop as RtLoop>::End) -> bool;
    /// Writes the process's JSON report into `results` (the first file written).
    fn write_report(
        &mut self,
        lp: &mut Self::Loop,
        facts: ProcessFacts,
        time: LoopTime,
        ended: &Ended,
        results: &mut Results,
    ) -> Result<()>;
    /// Writes the rest of its files (histograms, trace) into `results`.
    fn write_data(&mut self, lp: &mut Self::Loop, results: &mut Results);
    /// Prints the run's summary on stderr.
    fn summary(&self, lp: &Self::Loop, ended: &Ended);
    /// The error returned for a failed loop (its results written).
    fn loop_failed(&self, _lp: &Self::Loop, e: anyhow::Error) -> anyhow::Error {
        e
    }
    /// The run's result once every file was written.
    fn exit(&self, lp: &Self::Loop, ended: &Ended) -> Result<Self::Exit>;
}

/// Runs process `p` through every step of the module docs.
pub fn run_process<P: Process>(mut p: P) -> Result<P::Exit> {
    crate::transport::install_termination_handler()?;
    let setup = p.setup()?;
    crate::report::prepare_out_dir(&setup.out).map_err(|e| UsageError(format!("{e:#}")))?;
    if setup.check {
        // the same refusal as the reservation's, without creating the files
        crate::results::check_free(&setup.out, P::NAME, &setup.need)?;
        return Ok(P::Exit::default());
    }
    let mut results = Results::reserve(&setup.out, P::NAME, &setup.need)?;
    crate::shm::check_need(&setup.rt.domain, setup.sample_bytes)?;
    crate::shm::install_sigbus_handler(P::PROGRAM).context("installing the SIGBUS handler")?;

    let mut facts = crate::lifecycle::rt_startup(P::NAME, &setup.rt.request());
    facts.seccomp = !setup.rt.no_seccomp;
    let (mut lp, cleaned) = p.open()?;
    let outcome = crate::lifecycle::drive(
        &mut facts,
        &mut lp,
        cleaned,
        &setup.rt.domain,
        P::PEER,
        setup.peer_timeout_s,
        |lp| p.prepare(lp),
    );
    p.stopped(&mut lp);
    let mut outcome = outcome?;

    let mut ended = Ended {
        peer_on_this_host: true,
        ..Ended::default()
    };
    match outcome.end.take() {
        None => ended.interrupted = true,
        Some(Ok(end)) => ended.interrupted = P::signalled(&end),
        Some(Err(e)) => ended.loop_error = Some(e),
    }
    if let Some(w) = outcome.watch.take() {
        ended.peer_died = w.peer_died();
        ended.peer_end_noticed_ns = w
            .events()
            .last_end_ns
            .load(std::sync::atomic::Ordering::Relaxed);
        ended.peer_on_this_host = w.events().peer_found_here();
    }

    // results, off the real-time path, whatever the loop's end: the small JSON first, every
    // file attempted, each failure one line (crate::results)
    if let Err(e) = p.write_report(&mut lp, facts, outcome.time, &ended, &mut results) {
        results.failed(format!("{}.json: {e:#}", P::NAME));
    }
    crate::config::write_resolved_into(&mut results, P::NAME);
    p.write_data(&mut lp, &mut results);
    for f in results.failures() {
        eprintln!("{}: error: {f}", P::PROGRAM);
    }
    p.summary(&lp, &ended);
    if let Some(e) = ended.loop_error.take() {
        return Err(p.loop_failed(&lp, e));
    }
    results.finish()?;
    p.exit(&lp, &ended)
}
