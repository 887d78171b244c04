#!/usr/bin/env bash
# pendulum-rt: zenoh alone between the two simulated hosts of scripts/run_two_hosts.sh, as a
# yardstick for the loop's tunnel (issue 22, docs/results/two-hosts/engine/README.md).
#
#   sudo scripts/zenoh_pingpong.sh [--count N] [--interval-ms MS] [--payload BYTES]
#                                  [--lowlatency] [--publisher perf|plain] [--warmup N]
#                                  [--port N] [--wrap "CMD"] [--out DIR]
#
# What it measures: the round trip of one zenoh sample and its echo between two processes on
# two "hosts", with the zenoh version and features of the tunnel (iox2-link-tunnel-zenoh 0.10
# uses zenoh 1.10.2): tests/zenoh-pingpong (z_ping/z_pong style) runs `--mode pong` on host A
# and `--mode ping` on host B. ping publishes a BYTES-byte payload carrying a sequence number,
# blocks until pong's echo of it arrives, records the round trip (CLOCK_MONOTONIC) in an
# HdrHistogram, waits MS, N times (after --warmup pings not recorded), and prints
# min/p50/p90/p99/p99.9/max in µs.
# The hosts are made as run_two_hosts.sh makes them: one private network namespace (loopback
# only), each host its own mount namespace with a private /dev/shm and /tmp; zenoh peer mode over
# TCP on that namespace's loopback, A listens on tcp/127.0.0.1:PORT, B connects to it, multicast
# and gossip scouting off (the tunnels' zenoh.json5, byte for byte but the port).
# --lowlatency: transport/unicast/lowlatency true and qos off, on both sides. --publisher perf
# (default): express, CongestionControl::Block, Priority::RealTime, as zenoh's perf examples;
# --publisher plain: zenoh's defaults, as the tunnel's carrier declares its publishers.
# --wrap "CMD": both processes run as `CMD zenoh-pingpong ...` ({host} -> A/B, {cpu} -> 0/1),
# e.g. "chrt -f 70 taskset -c {cpu}". Nothing is pinned or prioritised otherwise (SCHED_OTHER).
# Defaults: --count 1000 --interval-ms 10 --payload 64 --warmup 50 --port 7547
# --out runs/<UTC time>-zenoh-pingpong-<pid> (not under /tmp or /dev/shm).
# DIR gets ping.percentiles-us.txt (HdrHistogram's percentile distribution, µs), ping.json (the figures and settings), ping.log, pong.log,
# zenoh-A.json5, zenoh-B.json5, and run.txt (command, time, kernel, CPU, load average); each
# process's CPU share over its life is the last line of ping.log and pong.log.
# The binary is built if missing (nice -n 19, target/tools/zenoh-tunnel-build, where .ci/run
# builds the tunnel, so most of zenoh is reused); $ZENOH_PINGPONG names another one.
# Everything is torn down on every exit path. Needs root (ip netns, unshare --mount, mount).
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
cd "$here"
me=zenoh_pingpong.sh

count=1000 interval=10 payload=64 lowlatency=0 publisher=perf warmup=50 port=7547 wrap="" out=""
usage() { sed -n '2,/^set -euo/p' "$0" | grep '^#' | sed 's/^# \{0,1\}//'; }
need() { [ $# -ge 2 ] || { echo "$me: error: $1 needs a value" >&2; exit 2; }; }
while [ $# -gt 0 ]; do
  case "$1" in
    -h|--help) usage; exit 0 ;;
    --count) need "$@"; count=$2; shift 2 ;;
    --interval-ms) need "$@"; interval=$2; shift 2 ;;
    --payload) need "$@"; payload=$2; shift 2 ;;
    --lowlatency) lowlatency=1; shift ;;
    --publisher) need "$@"; publisher=$2; shift 2 ;;
    --warmup) need "$@"; warmup=$2; shift 2 ;;
    --port) need "$@"; port=$2; shift 2 ;;
    --wrap) need "$@"; wrap=$2; shift 2 ;;
    --out) need "$@"; out=$2; shift 2 ;;
    *) echo "$me: error: unknown flag $1 (--help)" >&2; exit 2 ;;
  esac
done
if [ "$(id -u)" != 0 ]; then
  echo "$me: error: needs root (ip netns, unshare --mount, mount): run it with sudo" >&2
  exit 2
fi
case "$publisher" in perf|plain) ;; *) echo "$me: error: --publisher $publisher: perf or plain" >&2; exit 2 ;; esac

tdir="${CARGO_TARGET_DIR:-$here/target}/tools/zenoh-tunnel-build"
bin=${ZENOH_PINGPONG:-$tdir/release/zenoh-pingpong}
if [ ! -x "$bin" ]; then
  echo "$me: building tests/zenoh-pingpong (nice -n 19, $tdir) ..." >&2
  nice -n 19 cargo build --release -q --manifest-path "$here/tests/zenoh-pingpong/Cargo.toml" --target-dir "$tdir"
fi
bin=$(realpath "$bin")

[ -n "$out" ] || out="runs/$(date -u +%Y%m%dT%H%M%SZ)-zenoh-pingpong-$$"
mkdir -p "$out"
out=$(realpath "$out")
case "$out/" in
  /tmp/*|/dev/shm/*) echo "$me: error: --out $out: /tmp and /dev/shm are private to each host; choose another directory" >&2; exit 2 ;;
esac
case "$bin" in
  /tmp/*|/dev/shm/*) cp "$bin" "$out/zenoh-pingpong"; bin="$out/zenoh-pingpong" ;;
esac

scouting='scouting: { multicast: { enabled: false }, gossip: { enabled: false } }'
echo "{ mode: \"peer\", listen: { endpoints: [\"tcp/127.0.0.1:$port\"] }, $scouting }" >"$out/zenoh-A.json5"
echo "{ mode: \"peer\", connect: { endpoints: [\"tcp/127.0.0.1:$port\"] }, $scouting }" >"$out/zenoh-B.json5"

flags=(--payload "$payload" --publisher "$publisher")
[ "$lowlatency" = 0 ] || flags+=(--lowlatency)

# One host: private /dev/shm and /tmp, then the command; its CPU share on exit.
host_script='
set -u
h=$1 log=$2; shift 2
mount -t tmpfs -o mode=1777 tmpfs /dev/shm
mount -t tmpfs -o mode=1777 tmpfs /tmp
wrap=()
if [ -n "$WRAP" ]; then
  cpu=0; [ "$h" = A ] || cpu=1
  w=${WRAP//\{host\}/$h}; w=${w//\{cpu\}/$cpu}
  read -r -a wrap <<<"$w"
fi
(exec ${wrap[@]+"${wrap[@]}"} "$@") 2>"$log" &
p=$!
trap "kill -TERM $p 2>/dev/null" INT TERM
rc=0
while :; do wait $p && { rc=0; break; } || rc=$?; kill -0 $p 2>/dev/null || break; done
exit $rc
'

ns="pendulum-zpp-$$"
teardown() {
  local p
  if ip netns list 2>/dev/null | grep -q "^$ns\b"; then
    for p in $(ip netns pids "$ns" 2>/dev/null); do kill -TERM "$p" 2>/dev/null || true; done
    sleep 0.3
    for p in $(ip netns pids "$ns" 2>/dev/null); do kill -KILL "$p" 2>/dev/null || true; done
    ip netns del "$ns" 2>/dev/null || true
  fi
}
trap teardown EXIT
trap 'echo "$me: interrupted" >&2; exit 130' INT TERM

ip netns add "$ns"
ip -n "$ns" link set lo up
export WRAP="$wrap"
enter=(ip netns exec "$ns" unshare --mount --propagation private -- bash -c "$host_script" host)
t0=$(date -u +%Y-%m-%dT%H:%M:%SZ)
"${enter[@]}" A "$out/pong.log" "$bin" --mode pong --config "$out/zenoh-A.json5" "${flags[@]}" &
a_pid=$!
sleep 0.5
rc=0
"${enter[@]}" B "$out/ping.log" "$bin" --mode ping --config "$out/zenoh-B.json5" "${flags[@]}" \
  --count "$count" --warmup "$warmup" --interval-ms "$interval" --out "$out/ping" >"$out/ping.txt" || rc=$?
for _ in $(seq 30); do kill -0 "$a_pid" 2>/dev/null || break; sleep 0.1; done
kill -TERM "$a_pid" 2>/dev/null || true
wait "$a_pid" 2>/dev/null || true
t1=$(date -u +%Y-%m-%dT%H:%M:%SZ)
{
  echo "command: scripts/zenoh_pingpong.sh --count $count --interval-ms $interval --payload $payload --publisher $publisher --warmup $warmup --port $port$([ "$lowlatency" = 0 ] || echo " --lowlatency")${wrap:+ --wrap \"$wrap\"}"
  echo "time: $t0 .. $t1"
  echo "kernel: $(uname -r)"
  echo "cpu: $(grep -m1 'model name' /proc/cpuinfo | sed 's/.*: //') ($(nproc) CPUs)"
  echo "load average at the end: $(cut -d' ' -f1-3 /proc/loadavg)"
  echo "binary: $bin"
  echo "zenoh: A (pong) listens on tcp/127.0.0.1:$port, B (ping) connects, network namespace $ns"
} >"$out/run.txt"
teardown
cat "$out/ping.txt"
cat "$out/ping.log" >&2
echo "results: $out"
exit $rc
