#!/usr/bin/env bash
# pendulum-rt: the plant and the controller on two simulated hosts, joined over zenoh by the
# project's link (pendulum-link, link/) or by iceoryx2's zenoh tunnel (iox2-link-tunnel-zenoh
# 0.10), and the merged report (docs/TWO_HOSTS.md).
#
#   sudo scripts/run_two_hosts.sh [--law L] [--cycles N] [--period-ms P] [--out DIR]
#                                 [--bridge link|tunnel] [--link PATH] [--link-flags "ARGS"]
#                                 [--netem "ARGS"] [--shaper auto|netem|relay]
#                                 [--cut-at-s S [--cut-s D]] [--tunnel PATH] [--tunnel-poll MS]
#                                 [--no-reactive] [--port N] [--tunnel-wrap "CMD"]
#                                 [--watch "CMD"] [other flags passed through]
#
# Host A runs plant-proc and its end of the bridge, host B controller-proc and the other end.
# Each host is its own mount namespace with a private /dev/shm and /tmp (no shared memory can
# leak between them); both are inside one private network namespace created here, where the
# two ends talk zenoh over TCP on that namespace's loopback only (A listens on
# tcp/127.0.0.1:PORT, B connects; multicast and gossip scouting off).
# --bridge link (the default): pendulum-link --host plant on A and --host controller on B
# (one zenoh message per sample, woken by the process's event; link/src/main.rs), built here
# from link/ into <target>/tools/zenoh-tunnel-build (where .ci/run builds it; a no-op once
# built) unless --link PATH names a binary;
# --link-flags "ARGS" go to both ends (e.g. "--lowlatency"; --congestion drop). Each end
# writes link-plant.json / link-controller.json (its counts, CPU share, own time per sample).
# --bridge tunnel: iceoryx2's tunnel on both hosts (--tunnel, --tunnel-poll, --no-reactive
# apply to it only).
# --netem "ARGS" (e.g. "delay 5ms 1ms") runs
# `tc qdisc add dev lo root netem ARGS` in that namespace: on the loopback every packet
# crosses it once, so both directions get it (a round trip gets it twice). A kernel without
# sch_netem (CONFIG_NET_SCH_NETEM unset) refuses that; then --shaper auto (the default) puts
# link-delay (tests/src/bin/link-delay.rs) between the two ends instead, a TCP relay delaying
# each direction by D ± J (uniform, in order) for ARGS "delay D [J]" (units us, ms, s); other
# netem ARGS (loss, rate, ...) then fail with one line. --shaper netem: tc only; --shaper
# relay: the relay even where netem exists. link.txt says which one ran.
# --cut-at-s S: S seconds after both hosts started, cut the link for --cut-s D seconds
# (default 1) by taking the network namespace's loopback down (`ip link set lo down`: every
# packet between the two ends is dropped, as with netem loss 100 %; TCP retransmits once it
# is up again). Choose S after the loop has started (the plant waits for its controller first).
# Defaults: --law ppid --period-ms 100 --cycles 100 --out runs/<UTC time>-two-hosts-<pid>
# (DIR must not be under /tmp or /dev/shm, which are private to each host), the tunnels
# `--reactive --poll MS --listener <the service their process writes>` (--tunnel-poll,
# default 10; --no-reactive: polling alone), the tunnel binary from --tunnel, else
# $IOX2_LINK_TUNNEL_ZENOH, else iox2-link-tunnel-zenoh on PATH, else where it is installed by
# `cargo install iceoryx2-integrations-zenoh-link-tunnel-cli --version 0.10.0 --root
# <target>/tools/zenoh-tunnel` (<target>/tools/zenoh-tunnel/bin/).
# --tunnel-wrap "CMD": each host's bridge end (link or tunnel) runs as `CMD <binary> <its
# flags>` (CMD split on spaces; {host} in it becomes A or B, {cpu} becomes 0 on A and 1 on B),
# e.g. --tunnel-wrap "chrt -f 70 taskset -c {cpu}" (SCHED_FIFO 70, A's end on CPU 0, B's on
# 1), or --tunnel-wrap "strace -f -tt -T -o DIR/strace-{host}.txt" (a timeline of its system
# calls). CMD must exec the binary (chrt, taskset, nice do) for the CPU share in link.txt to
# be the bridge's; under strace it is strace's own. The wrap's children (the bridge under
# strace or perf trace) get SIGTERM with it at the end. link.txt names the wrap. Default: none.
# --watch "CMD": a third host (its own mount namespace and private /dev/shm, the machine's /tmp,
# in the same network namespace) runs CMD from the repository's directory once both hosts have started,
# with {endpoint} in it replaced by A's zenoh endpoint (tcp/127.0.0.1:PORT) and {domain} by the
# domain; its output goes to watch.log, it gets SIGTERM once the plant has ended, and its exit
# status is the last line of watch.log. E.g. --watch "python3 scripts/watch_link.py --connect
# {endpoint} --domain {domain} --quiet" (zenoh's Python binding watching the loop; --bridge
# link only: the tunnel's payloads are not the documented ones).
# Flags that run.sh passes to one process or both are passed the same way (--model,
# --scenario, --plant, --wake, --domain, --priority, --controller-loss-ms, ...). Nothing is
# pinned: both hosts share this machine's CPUs. The controller blocks on the state's event
# (--wake event) unless --wake is given. The plant's rehearsal is off (--rehearsal-us 0)
# unless given: across the network its echo never comes back before the real state (with the
# tunnel both travel in one batch; with the link the round trip is far longer than the
# rehearsal's lead), so it only costs.
# DIR gets what a local run writes (plant.json, controller.json, trace.csv, report.txt,
# report.json, histograms) plus plant.log, controller.log, link-A.log and link-B.log (or
# tunnel-A.log, tunnel-B.log), link-plant.json and link-controller.json (the link's), and
# link.txt (the netem line, a ping of the network before the run, tc's qdisc counters after,
# each bridge end's CPU share over its life).
# Everything is torn down on every exit path (both hosts' processes, the network namespace).
# Needs root (ip netns, unshare --mount, mount, tc); without it: one line and exit status 2.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
cd "$here"
me=run_two_hosts.sh

law=ppid cycles=100 period=100 out="" netem="" tunnel="" poll=10 reactive=1 port=7447
shaper=auto cut_at="" cut_s=1 tunnel_wrap="" bridge=link link="" link_flags="" watch=""
domain="two-$$-$(od -An -N3 -tx1 /dev/urandom | tr -d ' \n')"
plant_args=() ctrl_args=() rest=()
# the other flags (and their values) go to plant-proc, controller-proc or both: the launcher
# routes them from both processes' own flag definitions (`pendulum route`, below)

usage() { sed -n '2,/^set -euo/p' "$0" | grep '^#' | sed 's/^# \{0,1\}//'; }
need() { [ $# -ge 2 ] || { echo "$me: error: $1 needs a value" >&2; exit 2; }; }
while [ $# -gt 0 ]; do
  case "$1" in
    -h|--help) usage; exit 0 ;;
    --law) need "$@"; law=$2; shift 2 ;;
    --cycles) need "$@"; cycles=$2; shift 2 ;;
    --period-ms) need "$@"; period=$2; shift 2 ;;
    --out) need "$@"; out=$2; shift 2 ;;
    --netem) need "$@"; netem=$2; shift 2 ;;
    --shaper) need "$@"; shaper=$2; shift 2 ;;
    --cut-at-s) need "$@"; cut_at=$2; shift 2 ;;
    --cut-s) need "$@"; cut_s=$2; shift 2 ;;
    --bridge) need "$@"; bridge=$2; shift 2 ;;
    --link) need "$@"; link=$2; shift 2 ;;
    --link-flags) need "$@"; link_flags=$2; shift 2 ;;
    --tunnel) need "$@"; tunnel=$2; shift 2 ;;
    --tunnel-poll) need "$@"; poll=$2; shift 2 ;;
    --no-reactive) reactive=0; shift ;;
    --port) need "$@"; port=$2; shift 2 ;;
    --tunnel-wrap) need "$@"; tunnel_wrap=$2; shift 2 ;;
    --watch) need "$@"; watch=$2; shift 2 ;;
    --domain) need "$@"; domain=$2; shift 2 ;;
    *) rest+=("$1"); shift ;;
  esac
done

if [ "$(id -u)" != 0 ]; then
  echo "$me: error: needs root (ip netns, unshare --mount, mount, tc): run it with sudo" >&2
  exit 2
fi
for t in ip unshare mount; do
  command -v "$t" >/dev/null 2>&1 || { echo "$me: error: $t is not installed (Debian: apt-get install iproute2 util-linux)" >&2; exit 2; }
done
case "$bridge" in link|tunnel) ;; *) echo "$me: error: --bridge $bridge: must be link or tunnel" >&2; exit 2 ;; esac
if [ "$bridge" = tunnel ]; then
  [ -n "$tunnel" ] || tunnel=${IOX2_LINK_TUNNEL_ZENOH:-$(command -v iox2-link-tunnel-zenoh || true)}
  # where `cargo install --root <target>/tools/zenoh-tunnel` puts it
  installed="${CARGO_TARGET_DIR:-$here/target}/tools/zenoh-tunnel/bin/iox2-link-tunnel-zenoh"
  [ -n "$tunnel" ] || [ ! -x "$installed" ] || tunnel=$installed
  if [ -z "$tunnel" ] || [ ! -x "$tunnel" ]; then
    echo "$me: error: the tunnel binary iox2-link-tunnel-zenoh was not found (--tunnel PATH, or cargo install iceoryx2-integrations-zenoh-link-tunnel-cli --version 0.10.0)" >&2
    exit 2
  fi
  tunnel=$(realpath "$tunnel")
elif [ -n "$link" ]; then
  [ -x "$link" ] || { echo "$me: error: --link $link: not an executable file" >&2; exit 2; }
  link=$(realpath "$link")
fi
[[ "$poll" =~ ^[0-9]+$ ]] && [ "$poll" -gt 0 ] || { echo "$me: error: --tunnel-poll $poll: must be a whole number of ms > 0" >&2; exit 2; }
[[ "$port" =~ ^[0-9]+$ ]] && [ "$port" -gt 0 ] && [ "$port" -lt 65536 ] || { echo "$me: error: --port $port: not a TCP port" >&2; exit 2; }
case "$shaper" in auto|netem|relay) ;; *) echo "$me: error: --shaper $shaper: must be auto, netem or relay" >&2; exit 2 ;; esac
if [ -n "$netem" ] && [ "$shaper" != relay ] && ! command -v tc >/dev/null 2>&1; then
  echo "$me: error: --netem needs tc (Debian: apt-get install iproute2)" >&2; exit 2
fi
# "delay D [J]" in ms for the relay, or empty when ARGS say more than that
relay_delay=""
if [ -n "$netem" ]; then
  relay_delay=$(awk '
    function ms(t) { if (t ~ /^[0-9.]+us$/) return t / 1000; if (t ~ /^[0-9.]+ms$/) return t + 0;
                     if (t ~ /^[0-9.]+s$/) return t * 1000; return -1 }
    $1 == "delay" && (NF == 2 || NF == 3) { d = ms($2); j = NF == 3 ? ms($3) : 0
      if (d >= 0 && j >= 0 && j <= d) { printf "%g %g", d, j; exit } }' <<<"$netem")
  if [ "$shaper" = relay ] && [ -z "$relay_delay" ]; then
    echo "$me: error: --netem \"$netem\": the relay (--shaper relay) emulates only \"delay D [J]\" with J <= D (units us, ms, s)" >&2; exit 2
  fi
fi
if [ -n "$cut_at" ]; then
  [[ "$cut_at" =~ ^[0-9]+([.][0-9]+)?$ ]] || { echo "$me: error: --cut-at-s $cut_at: must be a number of seconds >= 0" >&2; exit 2; }
  [[ "$cut_s" =~ ^[0-9]+([.][0-9]+)?$ ]] && awk -v d="$cut_s" 'BEGIN { exit !(d > 0) }' || { echo "$me: error: --cut-s $cut_s: must be a number of seconds > 0" >&2; exit 2; }
fi

echo "$me: building (release) ..." >&2
cargo build --release -q -p plant-proc -p controller-proc -p launcher
if [ "$bridge" = link ] && [ -z "$link" ]; then
  # its own workspace (zenoh is not built by the main one); a cold build takes minutes
  ldir="${CARGO_TARGET_DIR:-$here/target}/tools/zenoh-tunnel-build"
  [ -x "$ldir/release/pendulum-link" ] || echo "$me: building pendulum-link (link/, $ldir; the first build compiles zenoh: minutes) ..." >&2
  cargo build --release -q --manifest-path "$here/link/Cargo.toml" --target-dir "$ldir"
  link=$(realpath "$ldir/release/pendulum-link")
fi
[ -z "$netem" ] || cargo build --release -q -p integration-tests --bin link-delay
bin="${CARGO_TARGET_DIR:-$here/target}/release"
bin=$(realpath "$bin")
relay_bin="$bin/link-delay" # runs in the network namespace only, where /tmp is the machine's
# each process's share of the other flags, NUL-separated; a flag no process has: one line, exit 2
routed=$(mktemp)
for side in plant controller; do
  "$bin/pendulum" route --to "$side" -- ${rest[@]+"${rest[@]}"} >"$routed" || { rm -f "$routed"; exit 2; }
  if [ "$side" = plant ]; then mapfile -d '' -t plant_args <"$routed"; else mapfile -d '' -t ctrl_args <"$routed"; fi
done
rm -f "$routed"

[ -n "$out" ] || out="runs/$(date -u +%Y%m%dT%H%M%SZ)-two-hosts-$$"
mkdir -p "$out"
out=$(realpath "$out")
case "$out/" in
  /tmp/*|/dev/shm/*) echo "$me: error: --out $out: /tmp and /dev/shm are private to each host here; choose a directory elsewhere (e.g. under the repository or /var/tmp)" >&2; exit 2 ;;
esac

work="$out/two-hosts"
rm -rf "$work"
mkdir -p "$work/A/config" "$work/B/config"
# each host mounts its own /tmp: binaries that live under /tmp (e.g. a CARGO_TARGET_DIR there)
# would vanish inside the hosts, so they are copied next to the hosts' configuration
case "$bin/" in
  /tmp/*|/dev/shm/*)
    mkdir -p "$work/bin"
    cp "$bin/plant-proc" "$bin/controller-proc" "$bin/pendulum" "$work/bin/"
    bin="$work/bin" ;;
esac
# the bridge's binary: itself, or its copy beside them when it lives under /tmp or /dev/shm
out_of_tmp() {
  case "$1" in
    /tmp/*|/dev/shm/*) mkdir -p "$work/bin"; cp "$1" "$work/bin/"; echo "$work/bin/$(basename "$1")" ;;
    *) echo "$1" ;;
  esac
}
[ -z "$tunnel" ] || tunnel=$(out_of_tmp "$tunnel")
[ -z "$link" ] || link=$(out_of_tmp "$link")

# each host's side is started by the launcher (`pendulum run --side`: it routes every flag to
# its process, holds it by pidfd and cleans the host's domain after), unpinned and without
# SCHED_FIFO as before (--no-pin --priority 0; a --priority in ARGS comes later and wins)
common=(--period-ms "$period" --cycles "$cycles" --domain "$domain" --out "$out" --law "$law" --no-pin --priority 0)
side_defaults=()
[[ " ${plant_args[*]-} " == *" --rehearsal-us "* ]] || side_defaults+=(--rehearsal-us 0)
# the controller takes a plant on another host as gone after --rejoin-timeout-s of silence
# (it never sees the plant's process): 2 s here unless given
[[ " ${ctrl_args[*]+"${ctrl_args[*]}"} " == *" --rejoin-timeout-s "* ]] || { side_defaults+=(--rejoin-timeout-s 2); ctrl_args+=(--rejoin-timeout-s 2); }
# the controller blocks on the state's event (--wake event) unless given: across the network a
# state arrives when the link delivers it, not at the plant's schedule, so hybrid's poll before
# the due time only spins (under SCHED_FIFO on 2 CPUs it starved the links: round trip p50 1.6
# ms against 0.6 ms blocking; docs/TWO_HOSTS.md, "The link against zenoh alone")
[[ " ${ctrl_args[*]+"${ctrl_args[*]}"} " == *" --wake "* || " ${ctrl_args[*]+"${ctrl_args[*]}"} " == *" --wake="* ]] || { side_defaults+=(--wake event); ctrl_args+=(--wake event); }
plant_cmd=("$bin/pendulum" run --side plant "${common[@]}" ${side_defaults[@]+"${side_defaults[@]}"} ${rest[@]+"${rest[@]}"})
ctrl_cmd=("$bin/pendulum" run --side controller "${common[@]}" ${side_defaults[@]+"${side_defaults[@]}"} ${rest[@]+"${rest[@]}"})
"${plant_cmd[@]}" --check || exit 2
"${ctrl_cmd[@]}" --check || exit 2

# the hosts' configuration: zenoh endpoints, and iceoryx2's config for each tunnel, read from
# ./config/iceoryx2.toml in its working directory (iceoryx2 0.10 has no variable for it)
scouting='scouting: { multicast: { enabled: false }, gossip: { enabled: false } }'
echo "{ mode: \"peer\", listen: { endpoints: [\"tcp/127.0.0.1:$port\"] }, $scouting }" >"$work/A/zenoh.json5"
# The processes build their iceoryx2 config in code (runtime/src/transport/config.rs): root
# path = their private directory (/tmp/pendulum-rt-<euid>/ without XDG_RUNTIME_DIR), prefix
# iox2.<domain>.; the tunnel must use the same two. The defaults are what the tunnel creates a
# mirror service with (a service the other host offers): at least what the processes ask for
# (runtime/src/transport/mod.rs: BUFFER, MAX_WRITERS, MAX_SUBSCRIBERS, MAX_LISTENERS,
# MAX_NODES), or the process's open fails with an Incompatible... error.
for h in A B; do
  cat >"$work/$h/config/iceoryx2.toml" <<EOF
[global]
root-path = "/tmp/pendulum-rt-0/"
prefix = "iox2.$domain."

[defaults.publish-subscribe]
max-publishers = 2
max-subscribers = 4
max-nodes = 8
subscriber-max-buffer-size = 128
publisher-history-size = 0
enable-safe-overflow = true

[defaults.event]
max-notifiers = 2
max-listeners = 4
max-nodes = 8
EOF
done

tunnel_flags=(--poll "$poll")
[ "$reactive" = 0 ] || tunnel_flags+=(--reactive)

# One host: private /dev/shm and /tmp, its tunnel in the background (woken by its process's
# writes with --listener), then its process in the foreground; the tunnel ends with it.
# $1 = A|B, $2 = the event service the process writes, $3 = its log, then the command.
host_script='
set -u
h=$1 wake=$2 log=$3; shift 3
mount -t tmpfs -o mode=1777 tmpfs /dev/shm
mount -t tmpfs -o mode=1777 tmpfs /tmp
mkdir -m 700 /tmp/pendulum-rt-0
unset XDG_RUNTIME_DIR
extra=()
[ "$REACTIVE" = 0 ] || extra=(--listener "$wake")
# the process first: its node creates the domain'"'"'s node-counter segment owner-only (0600);
# a tunnel first would leave iceoryx2'"'"'s world-writable one, which the process refuses
# (docs/SUPERVISION.md section 9); the tunnel starts once the segment is there
"$@" 2>"$log" &
pp=$!
for _ in $(seq 400); do
  ls /dev/shm/iox2."$DOMAIN".*global_mgmt >/dev/null 2>&1 && break
  kill -0 $pp 2>/dev/null || break
  sleep 0.025
done
wrap=()
if [ -n "$TUNNEL_WRAP" ]; then
  cpu=0; [ "$h" = A ] || cpu=1
  w=${TUNNEL_WRAP//\{host\}/$h}; w=${w//\{cpu\}/$cpu}
  read -r -a wrap <<<"$w"
fi
if [ "$BRIDGE" = link ]; then
  side=plant; [ "$h" = A ] || side=controller
  # shellcheck disable=SC2086 # LINK_FLAGS are the link'"'"'s words
  (cd "$WORK/$h" && exec ${wrap[@]+"${wrap[@]}"} "$LINK" --host $side --domain "$DOMAIN" --zenoh-config "$WORK/$h/zenoh.json5" --out "$OUT" $LINK_FLAGS) >"$OUT/link-$h.log" 2>&1 &
else
  (cd "$WORK/$h" && exec ${wrap[@]+"${wrap[@]}"} "$TUNNEL" --zenoh-config "$WORK/$h/zenoh.json5" $TUNNEL_FLAGS "${extra[@]}") >"$OUT/tunnel-$h.log" 2>&1 &
fi
tp=$!
trap "kill -TERM $pp 2>/dev/null" INT TERM
rc=0
while :; do wait $pp && { rc=0; break; } || rc=$?; kill -0 $pp 2>/dev/null || break; done
# CPU time of the tunnel (user + system, clock ticks) and its start (ticks since boot)
if [ -r /proc/$tp/stat ]; then
  echo "$(cut -d" " -f14,15,22 /proc/$tp/stat) $(getconf CLK_TCK) $(cut -d" " -f1 /proc/uptime)" >"$OUT/$BRIDGE-$h.cpu"
fi
# a --tunnel-wrap (strace, perf trace) may outlive its TERM while the tunnel runs: its children too
for c in $(cat /proc/$tp/task/*/children 2>/dev/null); do kill -TERM $c 2>/dev/null; done
kill -TERM $tp 2>/dev/null; wait $tp 2>/dev/null
exit $rc
'

ns="pendulum-$domain"
ns=${ns:0:60}
pids=()
teardown() {
  local p
  # what is left in the namespace (our hosts' processes only: the namespace is ours)
  if ip netns list 2>/dev/null | grep -q "^$ns\b"; then
    for p in $(ip netns pids "$ns" 2>/dev/null); do kill -TERM "$p" 2>/dev/null || true; done
    sleep 0.3
    for p in $(ip netns pids "$ns" 2>/dev/null); do kill -KILL "$p" 2>/dev/null || true; done
    ip netns del "$ns" 2>/dev/null || true
  fi
}
trap teardown EXIT
interrupted=0
stop() {
  interrupted=1
  echo "$me: stopping both hosts ..." >&2
  for p in ${pids[@]+"${pids[@]}"}; do kill -TERM "$p" 2>/dev/null || true; done
}
trap stop INT TERM

ip netns add "$ns"
ip -n "$ns" link set lo up
# the link's shaping: tc netem on the loopback, or the relay between the tunnels
b_port=$port used="none"
if [ -n "$netem" ]; then
  if [ "$shaper" != relay ]; then
    # shellcheck disable=SC2086 # ARGS are tc's words
    if err=$(ip netns exec "$ns" tc qdisc add dev lo root netem $netem 2>&1); then
      used="netem"
    elif [ "$shaper" = netem ] || [ -z "$relay_delay" ]; then
      echo "$me: error: --netem \"$netem\": tc qdisc add dev lo root netem failed: $err (a kernel without sch_netem, CONFIG_NET_SCH_NETEM, says \"qdisc kind is unknown\"; without it only \"delay D [J]\" can be emulated, by the relay)" >&2
      exit 2
    else
      echo "$me: the kernel refuses netem ($err): delaying with the user-space relay link-delay instead" >&2
    fi
  fi
  if [ "$used" = none ]; then
    read -r d_ms j_ms <<<"$relay_delay"
    b_port=$((port + 1))
    ip netns exec "$ns" "$relay_bin" --listen "127.0.0.1:$b_port" --connect "127.0.0.1:$port" \
      --delay-ms "$d_ms" --jitter-ms "$j_ms" 2>"$out/link-delay.log" &
    for _ in $(seq 50); do [ -s "$out/link-delay.log" ] && break; sleep 0.05; done
    grep -q "^link-delay: 127" "$out/link-delay.log" || { echo "$me: error: the relay did not start: $(cat "$out/link-delay.log")" >&2; exit 2; }
    used="relay"
  fi
fi
echo "{ mode: \"peer\", connect: { endpoints: [\"tcp/127.0.0.1:$b_port\"] }, $scouting }" >"$work/B/zenoh.json5"
{
  echo "netem: ${netem:-none}"
  case "$used" in
    netem) echo "shaper: tc qdisc netem $netem on lo (both directions)" ;;
    relay) echo "shaper: link-delay relay 127.0.0.1:$b_port -> 127.0.0.1:$port, delay ${relay_delay% *} ms ± ${relay_delay#* } ms uniform, each direction (the kernel has no netem, or --shaper relay)" ;;
    *) echo "shaper: none" ;;
  esac
  if [ "$bridge" = link ]; then
    echo "link: $link${link_flags:+ $link_flags} (pendulum-link; A --host plant, B --host controller)"
  else
    echo "tunnel: $tunnel ${tunnel_flags[*]} (reactive=$reactive)"
  fi
  [ -z "$tunnel_wrap" ] || echo "tunnel wrap: $tunnel_wrap"
  echo "zenoh: A listens on tcp/127.0.0.1:$port, B connects to tcp/127.0.0.1:$b_port, on the loopback of network namespace $ns"
  [ -z "$cut_at" ] || echo "link cut: loopback down $cut_at s after the hosts started, up $cut_s s later"
} >"$out/link.txt"
if command -v ping >/dev/null 2>&1; then
  ip netns exec "$ns" ping -n -q -c 20 -i 0.05 127.0.0.1 2>&1 | tail -n 2 >>"$out/link.txt" || true
fi

export BRIDGE="$bridge" LINK="$link" LINK_FLAGS="$link_flags"
export WORK="$work" OUT="$out" DOMAIN="$domain" TUNNEL="$tunnel" TUNNEL_FLAGS="${tunnel_flags[*]}" REACTIVE="$reactive" TUNNEL_WRAP="$tunnel_wrap"
enter=(ip netns exec "$ns" unshare --mount --propagation private -- bash -c "$host_script" host)
"${enter[@]}" A pendulum/state "$out/plant.log" "${plant_cmd[@]}" &
a_pid=$!
pids+=("$a_pid")
"${enter[@]}" B pendulum/torque "$out/controller.log" "${ctrl_cmd[@]}" &
b_pid=$!
pids+=("$b_pid")
if [ -n "$watch" ]; then
  w=${watch//\{endpoint\}/tcp/127.0.0.1:$port}; w=${w//\{domain\}/$domain}
  echo "watch: $w (a third host)" >>"$out/link.txt"
  # its own /dev/shm (no shared memory with either host); the machine's /tmp stays visible, so
  # that CMD may name files there (the repository or a target directory under /tmp)
  ip netns exec "$ns" unshare --mount --propagation private -- bash -c '
    mount -t tmpfs -o mode=1777 tmpfs /dev/shm
    cd "$1" && eval "$2"; echo "watch exit status $?"' watch "$here" "$w" >"$out/watch.log" 2>&1 &
  watch_pid=$!
fi
if [ -n "$cut_at" ]; then
  (
    sleep "$cut_at"
    ip -n "$ns" link set lo down && echo "link cut: down at $(date -u +%H:%M:%S.%N)" >>"$out/link.txt"
    sleep "$cut_s"
    ip -n "$ns" link set lo up && echo "link cut: up at $(date -u +%H:%M:%S.%N)" >>"$out/link.txt"
  ) &
  cut_pid=$!
fi

rc=0 crc=0
while :; do wait "$a_pid" && { rc=0; break; } || rc=$?; kill -0 "$a_pid" 2>/dev/null || break; done
# the controller ends once it has answered its cycles, or after --rejoin-timeout-s without a
# state (it cannot see the plant's process leave across the tunnel: docs/TWO_HOSTS.md); give
# it that long and a little more, then ask it
rejoin=2
for ((i = 0; i < ${#ctrl_args[@]}; i++)); do
  [ "${ctrl_args[$i]}" = --rejoin-timeout-s ] && rejoin=${ctrl_args[$((i + 1))]}
done
wait_ds=$(awk -v r="$rejoin" 'BEGIN { printf "%d", (r + 3) * 10 }')
for _ in $(seq "$wait_ds"); do kill -0 "$b_pid" 2>/dev/null || break; sleep 0.1 || true; done
kill -TERM "$b_pid" 2>/dev/null || true
while :; do wait "$b_pid" && { crc=0; break; } || crc=$?; kill -0 "$b_pid" 2>/dev/null || break; done
trap - INT TERM
[ -z "${cut_pid:-}" ] || { kill "$cut_pid" 2>/dev/null || true; wait "$cut_pid" 2>/dev/null || true; }
if [ -n "${watch_pid:-}" ]; then
  # the watcher's own process (the child of the namespace's bash): TERM, then wait for its summary
  # (ip netns exec and unshare exec: $watch_pid is the bash that runs CMD and then the echo)
  for c in $(cat /proc/$watch_pid/task/*/children 2>/dev/null); do kill -TERM "$c" 2>/dev/null || true; done
  for _ in $(seq 50); do kill -0 "$watch_pid" 2>/dev/null || break; sleep 0.1; done
  kill -TERM "$watch_pid" 2>/dev/null || true; wait "$watch_pid" 2>/dev/null || true
fi
if [ "$used" = netem ]; then
  { echo "tc -s qdisc show dev lo:"; ip netns exec "$ns" tc -s qdisc show dev lo; } >>"$out/link.txt" 2>&1 || true
fi
# each tunnel's CPU share over its life: (utime + stime) / (uptime − start time)
for h in A B; do
  [ -f "$out/$bridge-$h.cpu" ] || continue
  awk -v h="$h" -v b="$bridge" '{ cpu = ($1 + $2) / $4; life = $5 - $3 / $4; if (life > 0) printf "%s %s: %.2f s CPU in %.1f s, %.1f %% of one CPU\n", b, h, cpu, life, 100 * cpu / life }' "$out/$bridge-$h.cpu" >>"$out/link.txt"
done
teardown

sed 's/^/plant: /' "$out/plant.log" | tail -n 5 >&2 || true
sed 's/^/controller: /' "$out/controller.log" | tail -n 3 >&2 || true
if [ -f "$out/plant.json" ] && [ -f "$out/controller.json" ]; then
  "$bin/controller-proc" report --out "$out"
fi
echo "results: $out"
if [ "$interrupted" -eq 1 ]; then
  echo "$me: interrupted; the results above are of the cycles that ran" >&2
  exit 130
fi
if [ "$rc" -ne 0 ] || [ "$crc" -ne 0 ]; then
  echo "$me: plant exited $rc, controller exited $crc (see $out/plant.log, $out/controller.log, $out/$bridge-*.log)" >&2
  exit $(( rc != 0 ? rc : crc ))
fi
