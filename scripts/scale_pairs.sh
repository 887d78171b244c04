#!/usr/bin/env bash
# pendulum-rt: how the cost of the loop grows with the number of loops on the machine.
#
#   scripts/scale_pairs.sh [--ks "1 2 4 8 16 32"] [--period-ms 10] [--cycles 1000]
#                          [--law ppid] [--out DIR] [--into FILE] [-- FLAGS for both processes]
#
# For each K, runs K independent plant/controller pairs at once, each in its own iceoryx2
# domain, pinned round-robin to the two CPUs (pair i: plant on CPU i mod 2, controller on the
# other), SCHED_FIFO 80, all holding the CPU latency target at 0; waits for all, merges each
# pair's report, then `pendulum-analyze pairs DIR` writes DIR/pairs.md, DIR/pairs.json and
# DIR/pairs.svg/.png: per K the deadline misses, lost samples, wake-up p99 and round-trip p99
# over all pairs (the pairs' interval logs added), the loop threads' CPU share, and the first
# K with a deadline miss (and the first whose misses exceed 0.1 % of its cycles). Defaults: --ks "1 2 4 8 16 32" --period-ms 10 --cycles 1000
# (10 s per K) --law ppid --out runs/pairs-<UTC time>. --into docs/SCALING.md also puts the table
# there (the section is replaced on the next --into, kept by scripts/scaling.sh).
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
cd "$here"

ks="1 2 4 8 16 32" period=10 cycles=1000 law=ppid out="" extra=() into=()
usage() { sed -n '2,15p' "$0" | sed 's/^# \{0,1\}//'; }
die() { echo "scale_pairs.sh: error: $*" >&2; exit 2; }
need() { [ $# -ge 2 ] || die "$1 needs a value"; }
while [ $# -gt 0 ]; do
  case "$1" in
    -h|--help) usage; exit 0 ;;
    --ks) need "$@"; ks=$2; shift 2 ;;
    --period-ms) need "$@"; period=$2; shift 2 ;;
    --cycles) need "$@"; cycles=$2; shift 2 ;;
    --law) need "$@"; law=$2; shift 2 ;;
    --out) need "$@"; out=$2; shift 2 ;;
    --into) need "$@"; into=(--into "$2"); shift 2 ;;
    --) shift; extra=("$@"); break ;;
    *) die "unknown argument '$1' (see --help)" ;;
  esac
done
for k in $ks; do [[ "$k" =~ ^[0-9]+$ ]] && [ "$k" -gt 0 ] && [ "$k" -le 64 ] || die "--ks: '$k' is not a whole number from 1 to 64"; done
[[ "$cycles" =~ ^[0-9]+$ ]] && [ "$cycles" -gt 0 ] || die "--cycles $cycles: must be a whole number > 0"
[ -n "$out" ] || out="runs/pairs-$(date -u +%Y%m%dT%H%M%SZ)"
[ ! -e "$out" ] || die "--out $out: already exists (choose a new directory)"

echo "scale_pairs.sh: building (release) ..." >&2
cargo build --release -q -p plant-proc -p controller-proc -p analysis
bin="${CARGO_TARGET_DIR:-$here/target}/release"
common=(--period-ms "$period" --cycles "$cycles" --priority 80 ${extra[@]+"${extra[@]}"})
"$bin/controller-proc" run --check --law "$law" --out "${TMPDIR:-/tmp}" "${common[@]}" || exit 2
"$bin/plant-proc" --check --out "${TMPDIR:-/tmp}" "${common[@]}" || exit 2
mkdir -p "$out"

tag="sp$$"
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  for d in "$out"/k*/p*; do
    [ -d "$d" ] && "$bin/controller-proc" clean --domain "$tag-$(basename "$(dirname "$d")")-$(basename "$d")" >/dev/null 2>&1 || true
  done
}
trap cleanup EXIT
trap 'echo "scale_pairs.sh: interrupted" >&2; exit 130' INT TERM

for k in $ks; do
  echo "scale_pairs.sh: K = $k pairs, $cycles cycles at $period ms ..." >&2
  pids=()
  for ((i = 0; i < k; i++)); do
    d="$out/k$k/p$i"; mkdir -p "$d"
    dom="$tag-k$k-p$i"
    pc=$(( i % 2 )); cc=$(( (i + 1) % 2 ))
    "$bin/controller-proc" run --domain "$dom" --out "$d" --cpu "$cc" --law "$law" "${common[@]}" \
      --peer-timeout-s 60 2>"$d/controller.log" &
    pids+=($!)
    "$bin/plant-proc" --domain "$dom" --out "$d" --cpu "$pc" "${common[@]}" --peer-timeout-s 60 \
      2>"$d/plant.log" &
    pids+=($!)
  done
  failed=0
  for p in "${pids[@]}"; do wait "$p" || failed=$((failed + 1)); done
  pids=()
  for ((i = 0; i < k; i++)); do
    d="$out/k$k/p$i"
    "$bin/controller-proc" report --out "$d" >/dev/null 2>"$d/report.log" || echo "scale_pairs.sh: warning: $d: no report (see its logs)" >&2
  done
  [ "$failed" = 0 ] || echo "scale_pairs.sh: warning: K = $k: $failed process(es) exited non-zero (see $out/k$k/p*/*.log)" >&2
done

"$bin/pendulum-analyze" pairs "$out" ${into[@]+"${into[@]}"}
