#!/usr/bin/env bash
# Measures the controller's wake-up modes against the bare iceoryx2 event ping-pong at the same
# period, on this machine, and prints a markdown table (the round-trip table of docs/MEASURED.md).
#   scripts/bench_wake.sh [--cycles N] [--period-ms P] [--law L] [--out DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
cycles=100 period=100 law=ppid out=""
need() { [ $# -ge 2 ] || { echo "bench_wake.sh: error: $1 needs a value" >&2; exit 2; }; }
while [ $# -gt 0 ]; do
  case "$1" in
    --cycles) need "$@"; cycles=$2; shift 2 ;;
    --period-ms) need "$@"; period=$2; shift 2 ;;
    --law) need "$@"; law=$2; shift 2 ;;
    --out) need "$@"; out=$2; shift 2 ;;
    -h|--help) sed -n '2,4p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "bench_wake.sh: error: unknown argument '$1'" >&2; exit 2 ;;
  esac
done
[ -n "$out" ] || out="runs/bench-wake-$(date -u +%Y%m%dT%H%M%SZ)"
mkdir -p "$out"
cargo build --release -q -p plant-proc -p controller-proc -p runtime --example event_pingpong
for w in hybrid event spin; do
  echo "bench_wake.sh: --wake $w ($cycles cycles at $period ms) ..." >&2
  scripts/run.sh --law "$law" --cycles "$cycles" --period-ms "$period" --wake "$w" --out "$out/$w" >/dev/null 2>&1
done
echo "bench_wake.sh: bare iceoryx2 event ping-pong ..." >&2
"${CARGO_TARGET_DIR:-target}/release/examples/event_pingpong" "$period" "$cycles" > "$out/bare_event_pingpong.json"
python3 - "$out" "$period" "$cycles" <<'PY'
import json, sys, os
out, period, cycles = sys.argv[1], sys.argv[2], sys.argv[3]
us = lambda v: f"{v/1000:.1f}"
bare = json.load(open(os.path.join(out, "bare_event_pingpong.json")))["round_trip_ns"]
print(f"Round trip (state k published → torque k received), {cycles} cycles at {period} ms, µs:\n")
print("| wake mode | p50 | p90 | p99 | max | controller loop CPU | deadline misses | plant wake lateness p99 | probe (machine floor) p99 |")
print("|---|---|---|---|---|---|---|---|---|")
for w in ["hybrid", "event", "spin"]:
    r = json.load(open(os.path.join(out, w, "report.json")))
    h = r["histograms"]
    rt = h["round_trip_ns"]
    print(f"| `{w}` | {us(rt['p50'])} | {us(rt['p90'])} | {us(rt['p99'])} | {us(rt['max'])} | {r['cpu_percent']['controller']:.2f} % | {r['deadline_misses']} | {us(h['wake_lateness_ns']['p99'])} | {us(h['probe_wake_lateness_ns']['p99'])} |")
print(f"| bare iceoryx2 event ping-pong | {us(bare['p50'])} | {us(bare['p90'])} | {us(bare['p99'])} | {us(bare['max'])} | — | — | — | — |")
PY
echo "results: $out" >&2
