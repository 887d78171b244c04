#!/usr/bin/env bash
# pendulum-rt: run the plant and the controller as two real-time processes and print the report.
#
#   scripts/run.sh [any flag of `pendulum run`]
#
# Builds the binaries (release) and runs the launcher, `pendulum run` (launcher/), with every
# argument: `scripts/run.sh --help` shows its flags, which are every flag of plant-proc and
# of controller-proc run (each goes to the process that has it, or to both) plus the
# launcher's own (--config FILE.toml, --plant-cpu, --controller-cpu, --no-record,
# --cyclictest, --cyclictest-loops, --check). With no flags: the predictive PID (ppid) on the
# inverted pendulum, a step, 100 ms period, 10 s of cycles, the plant on CPU 0 and the
# controller on CPU 1 at SCHED_FIFO 80 when permitted, the recorder on, results in
# runs/<UTC time>-<law>-<pid>. Ctrl-C stops both cleanly, merges the report and exits 130.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
echo "run.sh: building (release) ..." >&2
cargo build --release -q --manifest-path "$here/Cargo.toml" \
  -p plant-proc -p controller-proc -p observer -p analysis -p launcher
# the default run directory is the repository's runs/, wherever run.sh is started from
export PENDULUM_RT_RUNS_DIR="${PENDULUM_RT_RUNS_DIR:-$here/runs}"
exec "${CARGO_TARGET_DIR:-$here/target}/release/pendulum" run "$@"
