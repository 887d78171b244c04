#!/usr/bin/env bash
# pendulum-rt: one pair for N minutes (optionally under stress-ng): what a long run lost, missed and skipped.
#
#   scripts/soak.sh [flags of `pendulum soak`]     (scripts/soak.sh --help lists them)
#
# Builds the binaries (release) and runs `pendulum soak` (the launcher, launcher/src/tools.rs)
# from the repository's root, so that relative paths (--out, the default runs/) are the
# repository's. Every run it makes is a `pendulum run`: the same launch, report and clean-up
# as scripts/run.sh.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
cd "$here"
echo "soak.sh: building (release) ..." >&2
cargo build --release -q -p plant-proc -p controller-proc -p observer -p analysis -p launcher
exec "${CARGO_TARGET_DIR:-$here/target}/release/pendulum" soak "$@"
