#!/usr/bin/env bash
# pendulum-rt: the loop's figures under the launcher against the bash run.sh it replaced.
#
#   scripts/launcher_ab.sh table DIR       # tabulate DIR/bash-N and DIR/launcher-N (report.json)
#   scripts/launcher_ab.sh run DIR OLD_RUN_SH [N]
#       N alternated pairs (default 4): OLD_RUN_SH (a copy of the bash run.sh of commit
#       4949d46 with its flags.sh, pointed at this repository) then scripts/run.sh, each
#       --law gpc --period-ms 10 --cycles 1000 --no-record; then the table.
# The table: per run, plant wake lateness and round trip p50/p99/max (µs), deadline misses,
# lost samples and the tracking (IAE, final error): a run whose pendulum fell is no result.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
cmd=${1:-}; dir=${2:-}
[ -n "$cmd" ] && [ -n "$dir" ] || { sed -n '2,/^set -euo/p' "$0" | grep '^#' | sed 's/^# \{0,1\}//'; exit 2; }
if [ "$cmd" = run ]; then
  old=${3:?the old run.sh}; n=${4:-4}
  for i in $(seq "$n"); do
    "$old" --law gpc --period-ms 10 --cycles 1000 --no-record --out "$dir/bash-$i" >/dev/null
    "$here/scripts/run.sh" --law gpc --period-ms 10 --cycles 1000 --no-record --out "$dir/launcher-$i" >/dev/null
  done
fi
python3 - "$dir" <<'PY'
import glob, json, os, sys
d = sys.argv[1]
print("| run | wake p50 | wake p99 | wake max | round trip p50 | round trip p99 | misses | lost | IAE | final e |")
print("|---|---|---|---|---|---|---|---|---|---|")
for side in ("bash", "launcher"):
    for run in sorted(glob.glob(os.path.join(d, side + "-*"))):
        r = json.load(open(os.path.join(run, "report.json")))
        w, t, m = r["histograms"]["wake_lateness_ns"], r["histograms"]["round_trip_ns"], r["metrics"]
        us = lambda v: f"{v / 1000:.1f}"
        print(f"| {os.path.basename(run)} | {us(w['p50'])} | {us(w['p99'])} | {us(w['max'])} | "
              f"{us(t['p50'])} | {us(t['p99'])} | {r['deadline_misses']} | {r['lost_samples']} | "
              f"{m['iae']:.4f} | {m['final_e']:.1e} |")
PY
