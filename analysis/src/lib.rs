//! `pendulum-analyze`: the offline analysis of pendulum-rt's runs, kept out of the real-time
//! binaries (its plotting pulls in plotters, image, png and ab_glyph).
//!
//! - `compare` puts the two-process runs of several laws side by side (`compare.json`,
//!   `compare.md`, plots);
//! - `scaling` (also `compare --scaling`) turns the criterion output of
//!   `common/benches/scaling.rs` into `SCALING.md` and its plot;
//! - `laws` prints the laws of [`common::LawKind::ALL`];
//! - `docs` regenerates the marked figure blocks of README.md and docs/ from the committed
//!   runs ([`docfigs`]; `--check` says which differ).
//!
//! Laws, their families and their colours come from [`common::LawKind`]: adding a law in
//! `common/src/laws.rs` needs no edit here.
//!
//! # Metrics (all read from the runs' `report.json` and interval logs)
//! Every time is CLOCK_MONOTONIC, in nanoseconds in the JSON, shown in ns/µs/ms in the tables:
//! - *compute time* (`compute_ns`): controller-side time inside the law's `step` for one
//!   sample, two `now()` calls around it (so it includes one timer read);
//! - *timer overhead*: median of 100 000 back-to-back `now()` pairs measured by the controller
//!   at start-up (`timer_overhead.controller.p50_ns` of each run);
//! - *net compute time* (`compute_net_ns`): compute time − timer overhead, floored at 0;
//! - *round trip* (`round_trip_ns`): plant's receive time of torque k − plant's publish time of
//!   state k (plant's clock);
//! - *state latency* (`state_latency_ns`): controller's receive time − plant's publish stamp;
//! - *wake lateness* (`wake_lateness_ns`): plant's actual wake-up − its scheduled absolute
//!   wake-up, per cycle;
//! - *probe wake lateness* (`probe_wake_lateness_ns`): the same for a thread of the plant
//!   process that does nothing else (a cyclictest-style probe at the same period, half a period
//!   out of phase): the machine's own floor;
//! - *ratio to ppid*: a law's percentile divided by `ppid`'s same percentile (same run set);
//! - *share of the period*: a compute percentile divided by the sample period, in %;
//! - tracking metrics (docs/CONTROL.md S7.4, from the plant's trace, e = r − y, sample time Ts):
//!   IAE = Ts·Σ|e|, max|e|, final e, 2 % settling time (s), t10 (s), effort = Ts·Σu², max|u|,
//!   Σ|Δu|;
//! - QP sweeps (constrained laws, [`common::LawKind::constrained`]): Hildreth dual sweeps per
//!   sample (a count), and the number of samples on which the sweeps stopped at the iteration
//!   limit.
//!
//! Distributions for the percentile plot and for the run-wide probe figure are rebuilt exactly
//! from the `.hlog` interval logs (every value of the run, 3 significant digits).
//!
//! # Modules
//! [`run`] is the only module that reads a `report.json`; [`cyclictest`] parses
//! `cyclictest -q`; [`compare`] checks the runs and gathers their distributions, and its
//! `json`, `markdown` and `verdict` write what `compare` reports (`figures` reads the traces of
//! Fig. 2/3); [`plot`] draws (`plot::palette` the colours, `plot::compare` the comparison's
//! figures); [`scaling`] (its data, tables and plot in three files) writes SCALING.md;
//! [`pairs`] and [`floor`] tabulate the K-pairs and cyclictest runs; [`docfigs`] regenerates
//! the docs' figure blocks; [`cli`] holds the subcommands.

pub mod cli;
pub mod compare;
pub mod cyclictest;
pub mod docfigs;
pub mod floor;
pub mod hlog;
pub mod pairs;
pub mod plot;
pub mod run;
pub mod scaling;

/// The program's name, as it prefixes its messages.
pub const PROGRAM: &str = "pendulum-analyze";
