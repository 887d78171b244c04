#!/usr/bin/env bash
# pendulum-rt: run the plant and the controller as two real-time processes and print the report.
#
#   scripts/run.sh [--law L] [--model M] [--scenario S] [--plant P] [--cycles N]
#                  [--period-ms P] [--wake W] [--out DIR] [other flags passed through]
#
# --plant-cpu N / --controller-cpu N move the two processes (defaults 0 and 1); --cpu is refused
# (it would say nothing about which process).
# Defaults: --law ppid --model inverted --scenario step --plant nonlinear --period-ms 100
# --cycles <10 s of periods, at least 10: 100 at 100 ms> --wake hybrid --out runs/<UTC time>.
# Without --law, ppid is used where its design is stable; at periods where the predictive PID
# cannot balance the pendulum (about 250 ms and more) run.sh says so and uses gpc. The plant
# exits 3 (and so does run.sh) when its run ended with the controller lost. The plant is pinned to CPU 0 and the
# controller to CPU 1, both SCHED_FIFO 80 when permitted (each process reports what it got;
# --priority 0 asks for none).
# Other flags go to the process that knows them (see `plant-proc --help`,
# `controller-proc run --help`); --model, --omega0, --period-ms, --cycles and --domain go to both.
# Ctrl-C (to run.sh alone or, as a terminal sends it, to its whole process group) stops both
# cleanly; the results are written, merged and printed either way, and run.sh exits 130
# (SIGTERM: 143; SIGHUP, a closed terminal: 129, its own lines then go to DIR/launcher.log).
# If run.sh itself dies (SIGKILL), the kernel sends each child a SIGTERM (PR_SET_PDEATHSIG,
# through PENDULUM_RT_LAUNCHER_PID): they stop and write their results (merge them with
# `controller-proc report --out DIR`). The run's domain is cleaned up on every exit path
# (controller-proc clean), a SIGKILLed child included. Every flag is
# checked first by the process that takes it (--check): a bad value stops here with one line
# naming it and exit status 2, before any shared memory is touched.
# Both processes hold the CPU latency target at 0 µs (/dev/cpu_dma_latency, as cyclictest does)
# unless --cpu-dma-latency-us N|off says otherwise.
# --cyclictest [--cyclictest-loops N]: cyclictest (Debian rt-tests) on the plant's CPU at the
# same period and priority, N loops (default: the run's cycles, at most 1000) immediately
# before and after the loop (DIR/cyclictest-before.json, -after.json), then
# `pendulum-analyze floor DIR`: the plant's wake lateness and the probe beside cyclictest's
# p50/p99/max, with the ratios (DIR/floor.md, DIR/floor.json).
# The recorder (`pendulum-observe record`, SCHED_OTHER, any CPU) records both sample streams
# to DIR/run.mcap (open it in Foxglove or PlotJuggler); it is started and subscribed before
# the loop, stopped after it (its log: DIR/recorder.log). --no-record runs without it.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
cd "$here"

law="" model=inverted scenario=step plant=nonlinear cycles="" period=100 wake=hybrid
# the domain gets a random part: its file names in /dev/shm cannot be guessed in advance
out="" domain="pendulum-$$-$(od -An -N4 -tx4 /dev/urandom | tr -d ' \n')" priority=80
plant_args=() ctrl_args=()
cyclictest=0 ct_loops="" record=1 plant_cpu_arg="" ctrl_cpu_arg=""
# the other flags go to plant-proc, controller-proc or both (route_flag)
source "$here/scripts/flags.sh"

usage() { sed -n '2,/^set -euo/p' "$0" | grep '^#' | sed 's/^# \{0,1\}//'; }
need() { [ $# -ge 2 ] || { echo "run.sh: error: $1 needs a value" >&2; exit 2; }; }

orig_args=("$@")
while [ $# -gt 0 ]; do
  case "$1" in
    -h|--help) usage; exit 0 ;;
    --law) need "$@"; law=$2; shift 2 ;;
    --model) need "$@"; model=$2; shift 2 ;;
    --scenario) need "$@"; scenario=$2; shift 2 ;;
    --plant) need "$@"; plant=$2; shift 2 ;;
    --cycles) need "$@"; cycles=$2; shift 2 ;;
    --period-ms) need "$@"; period=$2; shift 2 ;;
    --wake) need "$@"; wake=$2; shift 2 ;;
    --out) need "$@"; out=$2; shift 2 ;;
    --domain) need "$@"; domain=$2; shift 2 ;;
    --priority) need "$@"; priority=$2; shift 2 ;;
    --plant-cpu) need "$@"; plant_cpu_arg=$2; shift 2 ;;
    --controller-cpu) need "$@"; ctrl_cpu_arg=$2; shift 2 ;;
    --cpu|--cpu=*) echo "run.sh: error: $1: run.sh pins both processes itself (the plant to CPU 0, the controller to CPU 1); give --plant-cpu N and --controller-cpu N" >&2; exit 2 ;;
    --cyclictest) cyclictest=1; shift ;;
    --no-record) record=0; shift ;;
    --cyclictest-loops) need "$@"; ct_loops=$2; cyclictest=1; shift 2 ;;
    --*=*) flag=${1%%=*}; val=${1#*=}; set -- "$flag" "$val" "${@:2}" ;;
    --*) route_flag "$@" || need "$@"; shift "$route_n" ;;
    *) echo "run.sh: error: unexpected argument '$1' (flags start with --; see --help)" >&2; exit 2 ;;
  esac
done
if [ -z "$cycles" ]; then
  cycles=$(awk -v p="$period" 'BEGIN { if (p + 0 <= 0) { print 100; exit } c = int(10000 / p + 0.5); print (c < 10 ? 10 : c) }')
fi

if [ "$cyclictest" = 1 ]; then
  command -v cyclictest >/dev/null 2>&1 || { echo "run.sh: error: --cyclictest: cyclictest is not installed (Debian: apt-get install rt-tests)" >&2; exit 2; }
  [ -n "$ct_loops" ] || ct_loops=$(( cycles > 1000 || cycles == 0 ? 1000 : cycles ))
  [[ "$ct_loops" =~ ^[0-9]+$ ]] && [ "$ct_loops" -gt 0 ] || { echo "run.sh: error: --cyclictest-loops $ct_loops: must be a whole number > 0" >&2; exit 2; }
fi

echo "run.sh: building (release) ..." >&2
packages=(-p plant-proc -p controller-proc)
[ "$cyclictest" = 0 ] || packages+=(-p analysis)
[ "$record" = 0 ] || packages+=(-p observer)
cargo build --release -q "${packages[@]}"
bin="${CARGO_TARGET_DIR:-$here/target}/release"

if [ -z "$law" ]; then
  law=ppid
  # the predictive PID is unstable at long periods: say so and use the GPC there
  if msg=$("$bin/controller-proc" run --check --law ppid --model "$model" --period-ms "$period" --out "${TMPDIR:-/tmp}" "${ctrl_args[@]}" 2>&1); then :; else
    if [[ "$msg" == *"NOT stable"* ]] && "$bin/controller-proc" run --check --law gpc --model "$model" --period-ms "$period" --out "${TMPDIR:-/tmp}" "${ctrl_args[@]}" >/dev/null 2>&1; then
      echo "run.sh: note: ${msg#controller-proc: error: }" >&2
      echo "run.sh: note: using --law gpc, which is stable here (pass --law ppid --allow-unstable to run ppid anyway)" >&2
      law=gpc
    fi
  fi
fi
[ -n "$out" ] || out="runs/$(date -u +%Y%m%dT%H%M%SZ)-$law-$$"

ncpu=$(nproc)
plant_cpu=0; ctrl_cpu=1
if [ "$ncpu" -lt 2 ] && [ -z "$ctrl_cpu_arg" ]; then
  echo "run.sh: warning: only $ncpu CPU: both processes share CPU 0" >&2; ctrl_cpu=0
fi
# each process checks its own CPU (--check below names a CPU that does not exist)
[ -z "$plant_cpu_arg" ] || plant_cpu=$plant_cpu_arg
[ -z "$ctrl_cpu_arg" ] || ctrl_cpu=$ctrl_cpu_arg
if [ "$plant_cpu" = "$ctrl_cpu" ] && [ "$ncpu" -ge 2 ]; then
  echo "run.sh: warning: the plant and the controller are both pinned to CPU $plant_cpu" >&2
fi
if [ "$wake" = spin ] && [ "$priority" != 0 ]; then
  echo "run.sh: warning: --wake spin holds CPU $ctrl_cpu at SCHED_FIFO $priority; the kernel's RT throttling stalls it for tens of ms now and then (README, 'Results')" >&2
fi
progress=0
if awk -v c="$cycles" -v p="$period" 'BEGIN { exit !(c == 0 || c * p > 10000) }'; then progress=5; fi

common_args=(--model "$model" --period-ms "$period" --cycles "$cycles" --domain "$domain" --out "$out")
# --priority 0: do not ask for SCHED_FIFO at all (both run SCHED_OTHER)
[ "$priority" = 0 ] || common_args+=(--priority "$priority")

ctrl_cmd=("$bin/controller-proc" run "${common_args[@]}" --cpu "$ctrl_cpu" --law "$law" --scenario "$scenario" --wake "$wake" "${ctrl_args[@]}")
plant_cmd=("$bin/plant-proc" "${common_args[@]}" --cpu "$plant_cpu" --plant "$plant" --progress-s "$progress" "${plant_args[@]}")
# every flag and value checked by the process that takes it, before anything starts
"${ctrl_cmd[@]}" --check || exit 2
"${plant_cmd[@]}" --check || exit 2
rec_cmd=("$bin/pendulum-observe" record --domain "$domain" --out "$out/run.mcap" --run-dir "$out" --expect-cycles "$cycles")

# cyclictest on the plant's CPU at the run's period and priority; $1 = before|after
run_cyclictest() {
  local when=$1 interval_us hist_us laptop=()
  interval_us=$(awk -v p="$period" 'BEGIN { printf "%d", p * 1000 }')
  hist_us=$(( interval_us < 100000 ? 100000 : interval_us ))
  # the same latency target as the processes: cyclictest holds 0 unless --laptop
  for ((i = 0; i < ${#plant_args[@]}; i++)); do
    [ "${plant_args[$i]}" = --cpu-dma-latency-us ] && [ "${plant_args[$((i + 1))]:-}" = off ] && laptop=(--laptop)
  done
  echo "run.sh: cyclictest $when the loop: -m -p $priority -a $plant_cpu -i $interval_us -l $ct_loops ..." >&2
  if ! cyclictest -m -p "$priority" -a "$plant_cpu" -t1 -i "$interval_us" -l "$ct_loops" -q -h "$hist_us" \
      ${laptop[@]+"${laptop[@]}"} --json="$out/cyclictest-$when.json" 2>&1 |
      grep -v '^[0-9]' >"$out/cyclictest-$when.txt"; then
    echo "run.sh: warning: cyclictest $when the loop failed (see $out/cyclictest-$when.txt)" >&2
  fi
}

interrupted=0 signal=0
mkdir -p "$out"
# the command line of this run, one argument per line (the processes' own are in their JSON)
printf '%s\n' "$0" "${orig_args[@]+"${orig_args[@]}"}" >"$out/cmdline"
[ "$cyclictest" = 0 ] || run_cyclictest before
clean_domain() { "$bin/controller-proc" clean --domain "$domain" >/dev/null 2>&1 || true; }
trap clean_domain EXIT
# from here on a signal only asks both processes to stop: run.sh itself waits for their
# results, merges them and exits 130
# $1: the signal's number (the exit status is 128 + it)
stop() {
  interrupted=1
  [ "$signal" -ne 0 ] || signal=$1
  # a closed terminal (SIGHUP): whatever run.sh prints from here goes to the run directory
  [ "$1" -ne 1 ] || exec >>"$out/launcher.log" 2>&1
  echo "run.sh: stopping both processes ..." >&2
  kill -TERM ${plant_pid:+"$plant_pid"} ${ctrl_pid:+"$ctrl_pid"} 2>/dev/null || true
}
plant_pid="" ctrl_pid=""
trap 'stop 2' INT
trap 'stop 15' TERM
trap 'stop 1' HUP
rec_pid=""
if [ "$record" = 1 ]; then
  rm -f "$out/run.mcap"
  PENDULUM_RT_LAUNCHER_PID=$$ "${rec_cmd[@]}" 2>"$out/recorder.log" &
  rec_pid=$!
  # the file appears once the recorder is subscribed: then the loop's set-up connects it
  for _ in $(seq 200); do
    [ -s "$out/run.mcap" ] && break
    kill -0 "$rec_pid" 2>/dev/null || break
    sleep 0.05
  done
  if [ ! -s "$out/run.mcap" ]; then
    echo "run.sh: error: the recorder did not start (see $out/recorder.log; --no-record runs without it):" >&2
    cat "$out/recorder.log" >&2
    kill -TERM "$rec_pid" 2>/dev/null || true
    exit 1
  fi
fi
# the log copies ignore the terminal's signals and keep writing the file when the terminal is
# gone: they end when the processes' stderr closes. Each process follows run.sh's death
# (PENDULUM_RT_LAUNCHER_PID: the kernel sends it SIGTERM if run.sh dies).
PENDULUM_RT_LAUNCHER_PID=$$ "${ctrl_cmd[@]}" 2> >(trap '' INT TERM HUP; exec tee --output-error=warn "$out/controller.log" >&2) &
ctrl_pid=$!
PENDULUM_RT_LAUNCHER_PID=$$ "${plant_cmd[@]}" 2> >(trap '' INT TERM HUP; exec tee --output-error=warn "$out/plant.log" >&2) &
plant_pid=$!

rc=0 crc=0 ctrl_done=0
# if the controller fails (e.g. it refuses the plant's model), stop the plant instead of
# letting it wait for a torque that never comes
while kill -0 "$plant_pid" 2>/dev/null; do
  if [ "$ctrl_done" -eq 0 ] && ! kill -0 "$ctrl_pid" 2>/dev/null; then
    wait "$ctrl_pid" || crc=$?
    ctrl_done=1
    [ "$crc" -eq 0 ] || kill -TERM "$plant_pid" 2>/dev/null || true
  fi
  sleep 0.2 || true
done
# `wait` returns early when a trapped signal arrives: wait until the process is really gone
rc=0
while :; do
  wait "$plant_pid" && { rc=0; break; } || rc=$?
  kill -0 "$plant_pid" 2>/dev/null || break
done
if [ "$ctrl_done" -eq 0 ]; then
  # the controller stops by itself once the plant has gone; give it a moment, then ask it to
  for _ in $(seq 50); do kill -0 "$ctrl_pid" 2>/dev/null || break; sleep 0.1 || true; done
  kill -TERM "$ctrl_pid" 2>/dev/null || true
  while :; do
    wait "$ctrl_pid" && { crc=0; break; } || crc=$?
    kill -0 "$ctrl_pid" 2>/dev/null || break
  done
fi
# both are gone: the recorder writes what is left, its metadata and summary, and exits
rec_rc=0
if [ -n "$rec_pid" ]; then
  kill -TERM "$rec_pid" 2>/dev/null || true
  wait "$rec_pid" || rec_rc=$?
  tail -n 1 "$out/recorder.log" | sed 's/^/run.sh: /' >&2
  [ "$rec_rc" -eq 0 ] || echo "run.sh: warning: the recorder exited $rec_rc (see $out/recorder.log)" >&2
fi
# their stderr copies end now
wait 2>/dev/null || true
trap - INT TERM HUP

if [ -s "$out/plant.json" ] && [ -s "$out/controller.json" ]; then
  "$bin/controller-proc" report --out "$out"
fi
if [ "$cyclictest" = 1 ] && [ "$interrupted" -eq 0 ] && [ -f "$out/report.json" ]; then
  run_cyclictest after
  "$bin/pendulum-analyze" floor "$out" || echo "run.sh: warning: pendulum-analyze floor failed" >&2
fi
echo "results: $out"
if [ "$interrupted" -eq 1 ]; then
  echo "run.sh: interrupted; the results above are of the cycles that ran" >&2
  exit $(( 128 + signal ))
fi
if [ "$rc" -ne 0 ] || [ "$crc" -ne 0 ]; then
  echo "run.sh: plant exited $rc, controller exited $crc (see $out/plant.log, $out/controller.log)" >&2
  exit $(( rc != 0 ? rc : crc ))
fi
