#!/usr/bin/env bash
# pendulum-rt: measure how one control step's cost grows with the horizons, and write
# docs/SCALING.md with docs/img/scaling.svg and .png.
#
#   scripts/scaling.sh [--warm-up-time S] [--measurement-time S] [--filter REGEX] [--out DIR]
#                      [--no-bench]
#
# Runs the criterion bench common/benches/scaling.rs (every law, Np in {10,20,50,100,200} x
# Nc in {3,5,10,20,50}, Nc <= Np; cgpc with active and inactive constraints; about 6 minutes
# with the defaults --warm-up-time 0.3 --measurement-time 1), then
# `pendulum-analyze scaling` turns criterion's estimates
# (TARGET/criterion/scaling-<model>-<law>/np<Np>_nc<Nc>/new/estimates.json) and the bench's
# side file (TARGET/criterion/scaling_meta.json) into DIR/SCALING.md and DIR/img/scaling.*.
# Defaults: --out docs. --filter runs only the benchmarks matching REGEX (criterion's filter);
# --no-bench only regenerates the document from the last bench run.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
cd "$here"

warm=0.3 meas=1 filter="" out=docs bench=1
usage() { sed -n '2,15p' "$0" | sed 's/^# \{0,1\}//'; }
die() { echo "scaling.sh: error: $*" >&2; exit 2; }
need() { [ $# -ge 2 ] || die "$1 needs a value"; }
is_pos() { [[ "$1" =~ ^[0-9]*\.?[0-9]+$ ]] && awk -v v="$1" 'BEGIN { exit !(v > 0) }'; }

while [ $# -gt 0 ]; do
  case "$1" in
    -h|--help) usage; exit 0 ;;
    --warm-up-time) need "$@"; warm=$2; shift 2 ;;
    --measurement-time) need "$@"; meas=$2; shift 2 ;;
    --filter) need "$@"; filter=$2; shift 2 ;;
    --out) need "$@"; out=$2; shift 2 ;;
    --no-bench) bench=0; shift ;;
    --*=*) flag=${1%%=*}; val=${1#*=}; set -- "$flag" "$val" "${@:2}" ;;
    *) die "unknown argument '$1' (see --help)" ;;
  esac
done
is_pos "$warm" || die "--warm-up-time $warm: must be a number of seconds > 0"
is_pos "$meas" || die "--measurement-time $meas: must be a number of seconds > 0"

target="${CARGO_TARGET_DIR:-$here/target}"
crit="$target/criterion"
meta="$crit/scaling_meta.json"
mkdir -p "$crit"

if [ "$bench" = 1 ]; then
  echo "scaling.sh: running the scaling bench (warm-up ${warm} s, measurement ${meas} s per point) ..." >&2
  args=(--warm-up-time "$warm" --measurement-time "$meas" --noplot)
  [ -z "$filter" ] || args+=("$filter")
  SCALING_META="$meta" CRITERION_HOME="$crit" \
    cargo bench -q -p common --bench scaling -- "${args[@]}" >&2
fi

echo "scaling.sh: writing $out/SCALING.md ..." >&2
cargo build --release -q -p analysis
cmd="scripts/scaling.sh --warm-up-time $warm --measurement-time $meas"
[ -z "$filter" ] || cmd="$cmd --filter '$filter'"
"$target/release/pendulum-analyze" compare --scaling "$crit" --scaling-meta "$meta" \
  --out "$out" --img-dir "$out/img" --command "$cmd"
