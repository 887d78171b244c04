#!/usr/bin/env bash
# pendulum-rt soak: run one plant + controller pair for N minutes (optionally under stress-ng)
# and print what a long run lost, rejected, missed and skipped, with the wake-up and round-trip
# tails beside the wake-up probe's (the machine's own floor, measured in the same run).
#
#   scripts/soak.sh --minutes N [--load] [--period-ms P] [--out DIR] [run.sh flags ...]
#
# --load runs stress-ng on both CPUs for the whole run (cpu, io and vm workers: 2 cpu, 1 io,
# 1 vm of 512 MB); it is installed with apt-get when missing (as root). Defaults: --minutes 10,
# --period-ms 100, --out runs/soak-<UTC time>[-load]. Other flags go to scripts/run.sh.
# Every deadline miss is checked against the probe: a miss is "explained" when the probe's
# worst wake-up in the same second (or the one before) was at least 1 ms late, i.e. the
# machine itself stalled then (hypervisor pause, RT throttling, a load spike).
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
cd "$here"

minutes=10 load=0 period=100 out="" pass=()
usage() { sed -n '2,/^set -euo/p' "$0" | grep '^#' | sed 's/^# \{0,1\}//'; }
need() { [ $# -ge 2 ] || { echo "soak.sh: error: $1 needs a value" >&2; exit 2; }; }
while [ $# -gt 0 ]; do
  case "$1" in
    -h|--help) usage; exit 0 ;;
    --minutes) need "$@"; minutes=$2; shift 2 ;;
    --load) load=1; shift ;;
    --period-ms) need "$@"; period=$2; shift 2 ;;
    --out) need "$@"; out=$2; shift 2 ;;
    *) pass+=("$1"); shift ;;
  esac
done
if ! awk -v m="$minutes" 'BEGIN { exit !(m > 0 && m <= 1440) }'; then
  echo "soak.sh: error: --minutes $minutes: must be a number of minutes in (0, 1440]" >&2; exit 2
fi
cycles=$(awk -v m="$minutes" -v p="$period" 'BEGIN { c = int(m * 60000 / p); print (c < 1 ? 1 : c) }')
[ -n "$out" ] || out="runs/soak-$(date -u +%Y%m%dT%H%M%SZ)$([ "$load" = 1 ] && echo -load)"

stress_pid=""
cleanup() { [ -z "$stress_pid" ] || kill "$stress_pid" 2>/dev/null || true; }
trap cleanup EXIT
if [ "$load" = 1 ]; then
  if ! command -v stress-ng >/dev/null 2>&1; then
    echo "soak.sh: installing stress-ng (Debian package) ..." >&2
    sudo=""; [ "$(id -u)" -eq 0 ] || sudo="sudo"
    $sudo apt-get update -qq && DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends stress-ng >/dev/null
  fi
  secs=$(awk -v m="$minutes" 'BEGIN { print int(m * 60) + 60 }')
  stress-ng --cpu 2 --io 1 --vm 1 --vm-bytes 512M --timeout "${secs}s" --quiet &
  stress_pid=$!
  echo "soak.sh: stress-ng running (pid $stress_pid): 2 cpu, 1 io, 1 vm (512 MB) workers" >&2
fi

echo "soak.sh: $minutes min = $cycles cycles at $period ms$([ "$load" = 1 ] && echo ' under load') -> $out" >&2
rc=0
scripts/run.sh --period-ms "$period" --cycles "$cycles" --out "$out" "${pass[@]}" || rc=$?
cleanup; stress_pid=""

python3 - "$out" "$load" <<'EOF'
import json, sys, os
out, load = sys.argv[1], sys.argv[2] == "1"
r = json.load(open(os.path.join(out, "report.json")))
h = r["histograms"]
def us(name, q):
    v = h.get(name, {}).get(q)
    return "-" if v is None else f"{v / 1e3:.1f}"
period_ns = r["period_ns"]
# misses from the trace, by second of the run
text = open(os.path.join(out, "trace.csv")).read().splitlines()
head = text[0].split(",")
ik, im = head.index("k"), head.index("miss")
miss_s = [int(int(l.split(",")[ik]) * period_ns // 1_000_000_000) for l in text[1:] if l.split(",")[im] == "1"]
# the probe's worst wake-up per interval (1 s) from its .hlog (Interval_Max is plain text)
probe_max = {}
hlog = os.path.join(out, "probe_wake_lateness_ns.hlog")
if os.path.exists(hlog):
    start = None
    for l in open(hlog):
        if l.startswith("#") or l.startswith('"'):
            continue
        f = l.strip().split(",")
        if f and f[0].startswith("Tag="):
            f = f[1:]
        if len(f) < 4:
            continue
        t0, mx = float(f[0]), float(f[2])
        start = t0 if start is None else start
        probe_max[int(t0 - start)] = mx  # ns
explained = sum(1 for s in miss_s if max(probe_max.get(s, 0), probe_max.get(s - 1, 0)) >= 1e6)
sup = r.get("supervisor") or {}
print(f"soak: {r['cycles']} cycles at {period_ns / 1e6:g} ms{' under stress-ng' if load else ''}: "
      f"lost {r['lost_samples']} | rejected {r['rejected_samples']} | deadline misses {r['deadline_misses']} "
      f"({explained} explained by a probe stall >= 1 ms in the same second) | overruns {r['overruns']} | "
      f"stale skipped {r.get('stale_skipped')} | controller losses {sup.get('controller_losses')}")
print(f"soak: wake lateness p99/max {us('wake_lateness_ns', 'p99')}/{us('wake_lateness_ns', 'max')} µs | "
      f"probe p99/max {us('probe_wake_lateness_ns', 'p99')}/{us('probe_wake_lateness_ns', 'max')} µs | "
      f"round trip p50/p99/max {us('round_trip_ns', 'p50')}/{us('round_trip_ns', 'p99')}/{us('round_trip_ns', 'max')} µs")
m = r.get("metrics") or {}
print(f"soak: tracking final e {m.get('final_e')} | max|e| {m.get('max_abs_e')} (the pendulum {'stayed up' if abs(m.get('final_e', 1)) < 0.02 else 'FELL or did not settle'})")
EOF
exit $rc
