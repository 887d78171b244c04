#!/usr/bin/env bash
# pendulum-rt: run every control law through the two-process loop and compare cost and tracking.
#
#   scripts/compare.sh [flags of `pendulum compare`]     (scripts/compare.sh --help lists them)
#
# Builds the binaries (release) and runs `pendulum compare` (the launcher, launcher/src/tools.rs)
# from the repository's root, so that relative paths (--out, the default runs/) are the
# repository's. Every run it makes is a `pendulum run`: the same launch, report and clean-up
# as scripts/run.sh.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
cd "$here"
echo "compare.sh: building (release) ..." >&2
cargo build --release -q -p plant-proc -p controller-proc -p observer -p analysis -p launcher
exec "${CARGO_TARGET_DIR:-$here/target}/release/pendulum" compare "$@"
