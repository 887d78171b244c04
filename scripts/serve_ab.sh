#!/usr/bin/env bash
# pendulum-rt: the loop's figures with the live Foxglove server attached against without it.
#
#   scripts/serve_ab.sh table DIR     # tabulate DIR/serve-N and DIR/noserve-N (report.json)
#   scripts/serve_ab.sh run DIR [N]
#       N alternated pairs (default 3): scripts/run.sh --law gpc --period-ms 10 --cycles 1000
#       --no-record with `pendulum-observe serve` on the run's domain and a Foxglove client
#       (tests/js/foxglove_client.cjs, @foxglove/ws-protocol under node) subscribed to every
#       channel, then the same run without them; then the table.
# The table: per run, plant wake lateness and round trip p50/p99/max (µs), deadline misses,
# lost samples, the tracking (IAE, final error: a run whose pendulum fell is no result) and,
# with the server, the state messages the client received and the server's own last line
# (DIR/serve-N.server.log; the client's lines in DIR/serve-N.client.out.gz).
# Needs node and npm (the client's packages go to target/tools/node-foxglove, as the test's).
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
cmd=${1:-}; dir=${2:-}
[ -n "$cmd" ] && [ -n "$dir" ] || { sed -n '2,/^set -euo/p' "$0" | grep '^#' | sed 's/^# \{0,1\}//'; exit 2; }
if [ "$cmd" = run ]; then
  n=${3:-3}
  mods="${CARGO_TARGET_DIR:-$here/target}/tools/node-foxglove"
  if [ ! -f "$mods/node_modules/@foxglove/ws-protocol/package.json" ]; then
    npm install --no-audit --no-fund --prefix "$mods" @foxglove/ws-protocol@0.8.0 ws@8.23.4 >/dev/null
  fi
  (cd "$here" && cargo build --release -q -p observer -p launcher -p plant-proc -p controller-proc)
  obs="${CARGO_TARGET_DIR:-$here/target}/release/pendulum-observe"
  mkdir -p "$dir"
  for i in $(seq "$n"); do
    d="serveab-$$-$i"; out="$dir/serve-$i"; side="$dir/serve-$i"
    "$obs" serve --domain "$d" --port 8765 --linger-s 1 2>"$side.server.log" & srv=$!
    sleep 1
    NODE_PATH="$mods/node_modules" node "$here/tests/js/foxglove_client.cjs" ws://127.0.0.1:8765 \
      >"$side.client.out" 2>"$side.client.err" & cli=$!
    for _ in $(seq 50); do grep -q '^subscribed' "$side.client.out" && break; sleep 0.1; done
    grep -q '^subscribed' "$side.client.out" || { echo "the client did not subscribe" >&2; exit 1; }
    "$here/scripts/run.sh" --domain "$d" --law gpc --period-ms 10 --cycles 1000 --no-record --out "$out" >/dev/null
    wait "$srv"; wait "$cli" || true
    gzip -9f "$side.client.out"
    "$here/scripts/run.sh" --law gpc --period-ms 10 --cycles 1000 --no-record --out "$dir/noserve-$i" >/dev/null
  done
fi
python3 - "$dir" <<'PY'
import glob, gzip, json, os, sys
d = sys.argv[1]
print("| run | server | wake p50 | wake p99 | wake max | round trip p50 | round trip p99 | round trip max | misses | lost | IAE | final e | states the client received |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
rows = []
for side in ("serve", "noserve"):
    for run in sorted(p for p in glob.glob(os.path.join(d, side + "-*")) if os.path.isdir(p)):
        r = json.load(open(os.path.join(run, "report.json")))
        w, t, m = r["histograms"]["wake_lateness_ns"], r["histograms"]["round_trip_ns"], r["metrics"]
        us = lambda v: f"{v / 1000:.1f}"
        got = "—"
        c = run + ".client.out.gz"
        if os.path.exists(c):
            got = str(sum(1 for l in gzip.open(c, "rt") if l.startswith("message\t/pendulum/state\t")))
        print(f"| {os.path.basename(run)} | {'yes' if side == 'serve' else 'no'} | {us(w['p50'])} | "
              f"{us(w['p99'])} | {us(w['max'])} | {us(t['p50'])} | {us(t['p99'])} | {us(t['max'])} | "
              f"{r['deadline_misses']} | {r['lost_samples']} | {m['iae']:.4f} | {m['final_e']:.1e} | {got} |")
for run in sorted(p for p in glob.glob(os.path.join(d, "serve-*")) if os.path.isdir(p)):
    s = run + ".server.log"
    if os.path.exists(s):
        last = [l.strip() for l in open(s) if l.strip()][-1]
        print(f"\n{os.path.basename(run)}: `{last}`")
PY
