//! The types of the results files (`plant.json`, `controller.json`, `report.json`): written and
//! read through these, with `deny_unknown_fields` everywhere.

use common::Metrics;
use common::Scenario;
use common::laws::Limits;
use common::supervision::SupervisorEvent;
use common::wire::RejectionCounts;
use serde::{Deserialize, Serialize};

use crate::facts::ThreadActivity;
use crate::facts::TimerOverhead;
use crate::facts::{MachineInfo, RtGranted};
use crate::hist::Summary;

/// A value of each process.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct PerProcess<T> {
    /// The plant's.
    pub plant: T,
    /// The controller's.
    pub controller: T,
}

/// The plant's counters of a run (the vocabulary: README, "Metrics"). Each is a count of
/// events over the loop.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct PlantCounters {
    /// Cycles completed.
    pub cycles: u64,
    /// Torque sequence numbers never received within one controller's session (gaps), less
    /// those the controller said it skipped as stale (`TorqueSample::skipped`).
    pub lost_samples: u64,
    /// Torque sequence numbers left out because the controller skipped their states as stale
    /// after a stall (it answered a newer one).
    pub stale_skipped_by_controller: u64,
    /// Torque samples refused (wrong layout version, non-finite, from the future).
    pub rejected_samples: u64,
    /// Cycles whose torque did not arrive before the deadline.
    pub deadline_misses: u64,
    /// Cycles that applied the safe torque.
    pub safe_torque_cycles: u64,
    /// Cycles that started a period or more late (each one a stall: the plant re-phased).
    pub overruns: u64,
    /// Periods skipped after stalls: simulated with the torque held, their states never
    /// published (counted in `cycles` too; trace.csv's `skipped` rows). (Absent in files
    /// written before it existed: 0.)
    #[serde(default)]
    pub skipped_periods: u64,
    /// Torques that arrived after their cycle's deadline (discarded).
    pub late_torques: u64,
    /// Trace rows not kept because the trace was full.
    pub trace_rows_dropped: u64,
    /// Rehearsals sent.
    pub rehearsals: u64,
    /// Rehearsals whose echo did not come back before the cycle's instant.
    pub rehearsals_unanswered: u64,
    /// Times the controller was declared lost.
    pub controller_losses: u64,
    /// Times a controller took over (after a loss, or replacing a vanished one).
    pub takeovers: u64,
    /// Cycles that applied the safe state (controller lost).
    pub safe_state_cycles: u64,
    /// Cycles whose torque was clamped to the actuator limit.
    pub saturated_cycles: u64,
    /// Refusals received from a controller.
    pub refusals: u64,
    /// Supervision events not kept in the report (more than the plant keeps, 1024).
    pub events_dropped: u64,
    /// Rejected torques by reason (their sum is `rejected_samples`).
    pub rejected: RejectionCounts,
}

/// The controller's counters of a run. Each is a count of events over the loop.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct ControllerCounters {
    /// Samples answered.
    pub cycles: u64,
    /// State sequence numbers never received (gaps).
    pub lost_samples: u64,
    /// State samples refused (layout version, non-finite, duplicate or out of order).
    pub rejected_samples: u64,
    /// Hybrid wake-ups that fell back to blocking.
    pub hybrid_fallbacks: u64,
    /// Samples on which the QP hit its iteration limit.
    pub qp_limit_hits: u64,
    /// Rehearsals answered.
    pub rehearsals: u64,
    /// Rehearsals on which the law was rehearsed.
    pub law_rehearsals: u64,
    /// Rehearsals on which the law was not rehearsed because its previous step took more
    /// than a quarter of the time left until the next sample.
    pub law_rehearsals_skipped: u64,
    /// Plant incarnations served (sessions started).
    pub sessions: u64,
    /// Sessions that joined a running plant and resumed the law from its state and torque.
    pub resumes: u64,
    /// Resumes within a session: states answered while the plant had declared this controller
    /// lost (`FLAG_CONTROLLER_LOST`: it came back after a link cut or a stall longer than the
    /// loss time); the law was resumed from the state and the applied torque, as at a
    /// takeover. (Absent in files written before it existed: 0.)
    #[serde(default)]
    pub loss_resumes: u64,
    /// Valid states not answered because a newer one was already queued (after a stall).
    pub stale_skipped: u64,
    /// Plant processes found dead (killed or crashed) during the run, with no other plant
    /// process alive.
    pub plant_deaths: u64,
    /// Steps of the law whose torque (or torque change) was not a finite number: none of them
    /// was published (the plant missed that deadline and applied its safe torque), and the
    /// law was resumed from the next state and the applied torque each time, as at a takeover. A run with any ends with exit status 1.
    /// (Absent in files written before it existed: 0.)
    #[serde(default)]
    pub nonfinite_torques: u64,
    /// Plant processes that ended while a newer plant process was already alive (a fast
    /// restart): served on as a new session, neither an end of the run nor a death waited
    /// for. (Absent in files written before it existed: 0.)
    #[serde(default)]
    pub plant_replaced: u64,
    /// Stalls of the plant seen: states that said the plant had skipped periods before them
    /// (`StateSample::skipped_periods`). (Absent in files written before it existed: 0.)
    #[serde(default)]
    pub plant_stalls: u64,
    /// Periods the plant said it skipped, summed over `plant_stalls`; their sequence numbers
    /// are not counted in `lost_samples`. (Absent in files written before it existed: 0.)
    #[serde(default)]
    pub plant_skipped_periods: u64,
    /// Rejected samples by reason (their sum is `rejected_samples`).
    pub rejected: RejectionCounts,
}

/// Summaries of the plant's histograms (ns; see the crate docs for each metric).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct PlantHistograms {
    /// Actual wake-up − scheduled absolute wake-up of the plant's loop thread.
    pub wake_lateness_ns: Summary,
    /// |interval between consecutive wake-ups − period|.
    pub period_jitter_ns: Summary,
    /// Plant's receive time of a torque − the controller's publish stamp.
    pub torque_latency_ns: Summary,
    /// Plant's receive time of torque k − its publish time of state k.
    pub round_trip_ns: Summary,
    /// Wake lateness of the probe thread (same period, half a period out of phase, doing
    /// nothing else); `null` when the run had `--no-probe`.
    pub probe_wake_lateness_ns: Option<Summary>,
}

/// Summaries of the controller's histograms (ns).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct ControllerHistograms {
    /// Controller's receive time of a state − the plant's publish stamp.
    pub state_latency_ns: Summary,
    /// Time inside the law's `step` for one sample, two `now()` calls around it (includes
    /// one timer read).
    pub compute_ns: Summary,
}

/// Summaries of all histograms of a run (ns), as in `report.json`: the plant's and the
/// controller's side by side.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct Histograms {
    /// See [`PlantHistograms::wake_lateness_ns`].
    pub wake_lateness_ns: Summary,
    /// See [`PlantHistograms::period_jitter_ns`].
    pub period_jitter_ns: Summary,
    /// See [`ControllerHistograms::state_latency_ns`].
    pub state_latency_ns: Summary,
    /// See [`ControllerHistograms::compute_ns`].
    pub compute_ns: Summary,
    /// See [`PlantHistograms::torque_latency_ns`].
    pub torque_latency_ns: Summary,
    /// See [`PlantHistograms::round_trip_ns`].
    pub round_trip_ns: Summary,
    /// See [`PlantHistograms::probe_wake_lateness_ns`].
    pub probe_wake_lateness_ns: Option<Summary>,
}

impl Histograms {
    /// The histogram names, in the order of the text report.
    pub const NAMES: [&'static str; 7] = [
        "wake_lateness_ns",
        "period_jitter_ns",
        "state_latency_ns",
        "compute_ns",
        "torque_latency_ns",
        "round_trip_ns",
        "probe_wake_lateness_ns",
    ];

    /// The summary of histogram `name` (one of [`Histograms::NAMES`]); `None` for an unknown
    /// name or a histogram the run did not have.
    pub fn get(&self, name: &str) -> Option<&Summary> {
        match name {
            "wake_lateness_ns" => Some(&self.wake_lateness_ns),
            "period_jitter_ns" => Some(&self.period_jitter_ns),
            "state_latency_ns" => Some(&self.state_latency_ns),
            "compute_ns" => Some(&self.compute_ns),
            "torque_latency_ns" => Some(&self.torque_latency_ns),
            "round_trip_ns" => Some(&self.round_trip_ns),
            "probe_wake_lateness_ns" => self.probe_wake_lateness_ns.as_ref(),
            _ => None,
        }
    }
}

/// What the plant's supervisor did (docs/SUPERVISION.md).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct SupervisorReport {
    /// Times the controller was declared lost.
    pub controller_losses: u64,
    /// Times a controller took over.
    pub takeovers: u64,
    /// Largest |first applied torque − torque applied the cycle before| at a takeover, N·m.
    pub takeover_torque_step_max: f64,
    /// Largest time from the last accepted torque to the loss declaration, ms.
    pub loss_detect_ms_max: f64,
    /// Cycles that applied the safe state.
    pub safe_state_cycles: u64,
    /// Cycles whose torque was clamped to the actuator limit.
    pub saturated_cycles: u64,
    /// The actuator limit, N·m (`--torque-limit`).
    pub torque_limit: f64,
    /// The safe state: `zero`, `hold` or `ramp` (`--on-loss`).
    pub on_loss: String,
    /// The loss time, ms (`--controller-loss-ms`).
    pub controller_loss_ms: f64,
    /// The ramp time of `--on-loss ramp`, ms.
    pub ramp_ms: f64,
    /// Whether the run ended with the controller lost (exit status 3).
    pub ended_lost: bool,
    /// When the plant's watch last saw a controller process end, CLOCK_MONOTONIC ns (0:
    /// never).
    pub controller_end_noticed_ns: u64,
    /// Refusals received from a controller.
    pub refusals: u64,
    /// The events, in order (at most 1024 kept; see the `events_dropped` counter).
    pub events: Vec<SupervisorEvent>,
}

/// What the QP of `cgpc` did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct QpReport {
    /// Hildreth dual sweeps per sample (a count, not ns).
    pub sweeps: Summary,
    /// Samples on which the sweeps stopped at the iteration limit.
    pub limit_hits: u64,
    /// The iteration limit.
    pub max_iter: u32,
    /// The convergence tolerance.
    pub tol: f64,
}

/// The plant's facts of a run besides its measurements.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct PlantInfo {
    /// Model name (`inverted`, ...).
    pub model: String,
    /// Plant kind (`linear` or `nonlinear`).
    pub plant: String,
    /// w0, rad/s.
    pub omega0: f64,
    /// Sample period, ns.
    pub period_ns: u64,
    /// Time after the state's publication by which the torque must arrive, ns.
    pub torque_deadline_ns: u64,
    /// Torque applied on a miss (`hold` or `zero`).
    pub safe_torque: String,
    /// How long before each wake-up the rehearsal sample is sent, ns (0: none).
    pub rehearsal_ns: u64,
    /// Initial state [θ, θ̇] (rad, rad/s).
    pub x0: [f64; 2],
    /// Tracking metrics from the plant's trace (docs/CONTROL.md S7.4).
    pub metrics: Metrics,
    /// The probe thread's RT set-up as granted; `null` without a probe.
    pub probe_rt: Option<RtGranted>,
    /// Whether a controller process died (killed or crashed) during the run.
    pub controller_died: bool,
    /// This plant's incarnation (16 hex digits).
    pub incarnation: String,
    /// What the supervisor did.
    pub supervisor: SupervisorReport,
    /// Whether the controller's process was seen on this host (its iceoryx2 node in this
    /// host's registry, by the peer watch). `false`: it ran on another host behind a bridge
    /// (iceoryx2's zenoh tunnel), and `torque_latency_ns` subtracts the two hosts' clocks.
    /// Absent from files written before it existed: `true` (every such run was on one host).
    #[serde(default = "on_one_host")]
    pub controller_on_this_host: bool,
}

/// The controller's facts of a run besides its measurements.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct ControllerInfo {
    /// Law name (`common::LawKind::name`).
    pub law: String,
    /// Model name the law was designed for.
    pub model: String,
    /// Scenario name.
    pub scenario: String,
    /// The reference trajectory.
    pub scenario_params: Scenario,
    /// Sample period, ns.
    pub period_ns: u64,
    /// Wake-up mode (`event`, `hybrid`, `spin`).
    pub wake_mode: String,
    /// Hybrid mode: how long before the expected sample the loop stops sleeping, ns.
    pub hybrid_margin_ns: u64,
    /// Longest busy-wait for one sample, ns.
    pub spin_limit_ns: u64,
    /// Whether the law's step was rehearsed on the rehearsal samples.
    pub law_rehearsal: bool,
    /// The design, as `controller-proc design --json` prints it.
    #[cfg_attr(
        feature = "schema",
        schemars(with = "serde_json::Map<String, serde_json::Value>")
    )]
    pub design: serde_json::Value,
    /// Amplitude and rate limits of `cgpc`.
    pub limits: Limits,
    /// What the QP did.
    pub qp: QpReport,
    /// The loop's fatal error, if it ended on one.
    pub error: Option<String>,
    /// This controller's incarnation (16 hex digits).
    pub incarnation: String,
    /// Spectral radius of the law's closed loop on the linear model; `null` in files of
    /// schema 1 that did not record it.
    pub closed_loop_spectral_radius: Option<f64>,
    /// Whether `--allow-unstable` was given.
    pub allow_unstable: bool,
    /// The first state sequence number of the last session.
    pub session_first_seq: u64,
    /// Whether the plant process died (killed or crashed) during the run.
    pub plant_died: bool,
    /// Whether the plant's process was seen on this host (as
    /// [`PlantInfo::controller_on_this_host`]); `false`: `state_latency_ns` subtracts the two
    /// hosts' clocks. Absent from older files: `true`.
    #[serde(default = "on_one_host")]
    pub plant_on_this_host: bool,
}

/// What one process measured, written by it as `plant.json` or `controller.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct ProcessReport<C, H, I> {
    /// The layout version ([`super::SCHEMA_VERSION`]; 1 for a file read through [`super::upgrade`]).
    pub schema_version: u32,
    /// The program that wrote it ([`super::TOOL_VERSION`]; empty for schema 1).
    pub tool_version: String,
    /// The writing process's command line (argv; empty for schema 1).
    pub cmdline: Vec<String>,
    /// When the process started, UTC, RFC 3339 (empty for schema 1).
    pub start_time: String,
    /// When it wrote this file, UTC, RFC 3339 (empty for schema 1).
    pub end_time: String,
    /// `"plant"` or `"controller"`.
    pub process: String,
    /// Real-time set-up as granted (read back from the kernel).
    pub rt: RtGranted,
    /// Cost of one timestamp, measured at start-up.
    pub timer_overhead: TimerOverhead,
    /// Dead nodes of the domain cleaned at start-up.
    pub stale_nodes_cleaned: u64,
    /// Event counters.
    pub counters: C,
    /// Histogram summaries (ns).
    pub histograms: H,
    /// Wall time of the loop, s (CLOCK_MONOTONIC).
    pub loop_wall_s: f64,
    /// CPU time of the loop thread over the loop, s (CLOCK_THREAD_CPUTIME_ID).
    pub loop_cpu_s: f64,
    /// 100·loop_cpu_s/loop_wall_s.
    pub loop_cpu_percent: f64,
    /// What the kernel counted for the loop thread over the loop: read/write system calls and
    /// bytes, page faults, context switches (see [`crate::facts::ThreadActivity`]); `null`
    /// where `/proc/thread-self/io` is unavailable or the loop did not run.
    pub loop_thread: Option<ThreadActivity>,
    /// Whether the loop ended on SIGINT/SIGTERM.
    pub interrupted: bool,
    /// Process-specific facts.
    pub info: I,
}

/// `plant.json`.
pub type PlantReport = ProcessReport<PlantCounters, PlantHistograms, PlantInfo>;
/// `controller.json`.
pub type ControllerReport = ProcessReport<ControllerCounters, ControllerHistograms, ControllerInfo>;

/// The two process reports embedded in `report.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct Processes {
    /// `plant.json`.
    pub plant: PlantReport,
    /// `controller.json`.
    pub controller: ControllerReport,
}

/// `report.json`: the two processes' results merged, with the run-wide figures first.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(schemars::JsonSchema))]
#[serde(deny_unknown_fields)]
pub struct Report {
    /// The layout version ([`super::SCHEMA_VERSION`]; 1 for a file read through [`super::upgrade`]).
    pub schema_version: u32,
    /// The program that merged it ([`super::TOOL_VERSION`]; empty for schema 1).
    pub tool_version: String,
    /// The merging command's command line (argv; empty for schema 1); each process's own is
    /// in `processes`.
    pub cmdline: Vec<String>,
    /// The earlier of the two processes' start times, UTC, RFC 3339 (empty for schema 1).
    pub start_time: String,
    /// The later of the two processes' end times, UTC, RFC 3339 (empty for schema 1).
    pub end_time: String,
    /// Keys a file of an older schema did not have, filled by [`super::upgrade`] with 0, `false`,
    /// -1 (timer slack), empty or `null`; never written by this build.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub not_recorded: Vec<String>,
    /// The histograms that subtract a time stamp of one host from one of the other
    /// (`state_latency_ns`, `torque_latency_ns`) when the plant and the controller ran on two
    /// hosts: two `CLOCK_MONOTONIC`s share no epoch, so these are not latencies there (here,
    /// between simulated hosts on one machine, the clock is the same). Empty on one host.
    /// `round_trip_ns` is measured by the plant alone and stays exact.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub two_clock_metrics: Vec<String>,
    /// Plant cycles completed.
    pub cycles: u64,
    /// Samples the controller answered.
    pub controller_cycles: u64,
    /// Samples lost, both directions (sequence gaps).
    pub lost_samples: u64,
    /// Samples rejected, both directions.
    pub rejected_samples: u64,
    /// Cycles whose torque did not arrive before the deadline.
    pub deadline_misses: u64,
    /// Cycles that applied the safe torque.
    pub safe_torque_cycles: u64,
    /// Plant cycles that started a period or more late.
    pub overruns: u64,
    /// Periods the plant skipped after stalls (see `PlantCounters::skipped_periods`).
    #[serde(default)]
    pub skipped_periods: u64,
    /// Plant stalls the controller saw, and the periods they skipped by its count (see
    /// `ControllerCounters::plant_stalls`).
    #[serde(default)]
    pub plant_stalls: u64,
    /// Plant processes that ended while a newer one was already alive (a fast restart; see
    /// `ControllerCounters::plant_replaced`).
    #[serde(default)]
    pub plant_replaced: u64,
    /// Torques that arrived after their deadline.
    pub late_torques: u64,
    /// What the plant's supervisor did.
    pub supervisor: SupervisorReport,
    /// Plant incarnations the controller served.
    pub sessions: u64,
    /// States the controller skipped as stale.
    pub stale_skipped: u64,
    /// Times the controller resumed its law within a session because the plant had declared
    /// it lost (see `ControllerCounters::loss_resumes`).
    #[serde(default)]
    pub loss_resumes: u64,
    /// Torques the controller computed but did not send because they were not finite (see
    /// `ControllerCounters::nonfinite_torques`).
    #[serde(default)]
    pub nonfinite_torques: u64,
    /// Rejected samples by reason, per receiving process.
    pub rejected: PerProcess<RejectionCounts>,
    /// Law name.
    pub law: String,
    /// Model name.
    pub model: String,
    /// Plant kind.
    pub plant: String,
    /// Scenario name.
    pub scenario: String,
    /// Sample period, ns.
    pub period_ns: u64,
    /// The torque deadline after the state's publication, ns.
    pub torque_deadline_ns: u64,
    /// The controller's wake-up mode.
    pub wake_mode: String,
    /// RT set-up as granted.
    pub rt: PerProcess<RtGranted>,
    /// Cost of one timestamp.
    pub timer_overhead: PerProcess<TimerOverhead>,
    /// All histogram summaries (ns).
    pub histograms: Histograms,
    /// `compute_ns` with the controller's timer overhead (p50 of a `now()` pair) subtracted
    /// from every value, floored at 0 (ns).
    pub compute_net_ns: Summary,
    /// 100·loop CPU time / loop wall time, per process.
    pub cpu_percent: PerProcess<f64>,
    /// The kernel's counts for each loop thread.
    pub rt_thread: PerProcess<Option<ThreadActivity>>,
    /// Tracking metrics (the plant's).
    pub metrics: Metrics,
    /// What the QP did (the controller's).
    pub qp: QpReport,
    /// Whether either loop ended on SIGINT/SIGTERM.
    pub interrupted: bool,
    /// The two ends of the network link between the plant's and the controller's host, when
    /// they ran across `pendulum-link` (`link-plant.json`, `link-controller.json`); empty on
    /// one host and across iceoryx2's tunnel.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub links: Vec<super::LinkReport>,
    /// The machine.
    pub machine: MachineInfo,
    /// The two process reports.
    pub processes: Processes,
}

/// The default of the host-locality flags of files written before they existed.
fn on_one_host() -> bool {
    true
}
