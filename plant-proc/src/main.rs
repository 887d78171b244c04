//! `plant-proc`: the plant process of pendulum-rt. See `--help`, [`plant_proc::app`] for the
//! flags and the run, and the crate docs of [`plant_proc`] for the cycle.
//!
//! Exit status: 0 when the run ended under control, 3 when it ended with the controller lost
//! (results written either way), 2 for a bad flag or value, 1 for any other failure.

use plant_proc::app;
use std::process::ExitCode;

#[global_allocator]
static ALLOC: runtime::rtalloc::RtAlloc = runtime::rtalloc::RtAlloc;

fn main() -> ExitCode {
    // iceoryx2's log messages as one line each, counted on the loop thread
    runtime::iox2log::install("plant-proc");
    let cli: app::Cli = runtime::cli::parse_or_exit("plant-proc");
    match app::run(cli) {
        // the run ended with the controller lost: the results are written, the status says so
        Ok(true) => ExitCode::from(3),
        Ok(false) => ExitCode::SUCCESS,
        Err(e) => runtime::cli::exit_status("plant-proc", Err(e)),
    }
}
