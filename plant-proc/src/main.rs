//! `plant-proc`: the plant process of pendulum-rt. See `--help`, [`app`] for the flags and the
//! run, and the crate docs of [`plant_proc`] for the cycle.

mod app;

use std::process::ExitCode;

#[global_allocator]
static ALLOC: runtime::rtalloc::RtAlloc = runtime::rtalloc::RtAlloc;

fn main() -> ExitCode {
    let cli: app::Cli = runtime::cli::parse_or_exit("plant-proc");
    runtime::cli::exit_status("plant-proc", app::run(cli))
}
