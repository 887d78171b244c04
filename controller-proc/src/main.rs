//! `controller-proc`: the controller process of pendulum-rt, plus the offline tools `design`
//! and `simulate`. See `--help` and [`controller_proc::cli`]. Comparing runs is
//! `pendulum-analyze compare` (the `analysis` crate), kept out of this binary.

use std::process::ExitCode;

use controller_proc::cli::{self, Cli};

#[global_allocator]
static ALLOC: runtime::rtalloc::RtAlloc = runtime::rtalloc::RtAlloc;

fn main() -> ExitCode {
    // iceoryx2's log messages as one line each, counted on the loop thread
    runtime::iox2log::install("controller-proc");
    let cli: Cli = runtime::cli::parse_or_exit("controller-proc");
    runtime::cli::exit_status("controller-proc", cli::run(cli))
}
