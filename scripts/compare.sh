#!/usr/bin/env bash
# pendulum-rt: run every control law through the two-process loop and compare cost and tracking.
#
#   scripts/compare.sh [--cycles N] [--period-ms P] [--model M] [--scenario S] [--out DIR]
#                      [--theta0 X] [--laws "L1 L2 ..."] [--figure-cycles N] [--no-figure-runs]
#                      [--no-cyclictest] [-- FLAGS for scripts/run.sh]
#
# Runs scripts/run.sh (plant on CPU 0, controller on CPU 1, SCHED_FIFO) once per law (every
# law `pendulum-analyze laws` prints; --laws picks some) on the same model, scenario and period, into
# DIR/runs/<law>/; then ppid and gpc once more on the paper's other scenario(s) (ramp/step, for
# Fig. 2 and Fig. 3; --figure-cycles, default enough for 10 s) into DIR/figure-runs/ (each run,
# if cyclictest (Debian rt-tests) is installed and --no-cyclictest is not given, with
# cyclictest on the plant's CPU before and after its loop: run.sh --cyclictest); then
# `pendulum-analyze compare`, which writes DIR/compare.json, DIR/compare.md and the plots
# (compute_percentiles, fig2_ramp, fig3_step; .svg and .png).
# Defaults: --cycles 60 --period-ms 100 --model inverted --scenario step --theta0 0
# --out runs/compare-<UTC timestamp> (about a minute in all). Logs: DIR/logs/.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
cd "$here"

cycles=60 period=100 model=inverted scenario=step out="" theta0=0
laws="" laws_given=0  # default: every law (pendulum-analyze laws, after the build below)
figure_cycles="" figure_runs=1 cyclictest=1
extra=()

usage() { sed -n '2,16p' "$0" | sed 's/^# \{0,1\}//'; }
die() { echo "compare.sh: error: $*" >&2; exit 2; }
need() { [ $# -ge 2 ] || die "$1 needs a value"; }
is_uint() { [[ "$1" =~ ^[0-9]+$ ]] && [ "$1" -gt 0 ]; }
is_num() { [[ "$1" =~ ^[0-9]*\.?[0-9]+([eE][-+]?[0-9]+)?$ ]]; }
is_real() { [[ "$1" =~ ^-?[0-9]*\.?[0-9]+([eE][-+]?[0-9]+)?$ ]]; }

while [ $# -gt 0 ]; do
  case "$1" in
    -h|--help) usage; exit 0 ;;
    --cycles) need "$@"; cycles=$2; shift 2 ;;
    --period-ms) need "$@"; period=$2; shift 2 ;;
    --model) need "$@"; model=$2; shift 2 ;;
    --scenario) need "$@"; scenario=$2; shift 2 ;;
    --out) need "$@"; out=$2; shift 2 ;;
    --theta0) need "$@"; theta0=$2; shift 2 ;;
    --laws) need "$@"; laws=$2; laws_given=1; shift 2 ;;
    --figure-cycles) need "$@"; figure_cycles=$2; shift 2 ;;
    --no-figure-runs) figure_runs=0; shift ;;
    --no-cyclictest) cyclictest=0; shift ;;
    --) shift; extra=("$@"); break ;;
    --*=*) flag=${1%%=*}; val=${1#*=}; set -- "$flag" "$val" "${@:2}" ;;
    *) die "unknown argument '$1' (see --help)" ;;
  esac
done

is_uint "$cycles" || die "--cycles $cycles: must be a whole number > 0"
is_num "$period" && awk -v p="$period" 'BEGIN { exit !(p > 0) }' || die "--period-ms $period: must be a number > 0"
case "$model" in paper|hanging|inverted) ;; *) die "--model $model: one of paper, hanging, inverted" ;; esac
case "$scenario" in step|ramp|square|sine) ;; *) die "--scenario $scenario: one of step, ramp, square, sine" ;; esac
is_real "$theta0" || die "--theta0 $theta0: must be a number (rad)"
[ "$laws_given" = 0 ] || [ -n "${laws// /}" ] || die "--laws: give at least one law"
if [ -z "$figure_cycles" ]; then
  figure_cycles=$(awk -v p="$period" 'BEGIN { c = int(10000 / p + 0.999999); if (c < 1) c = 1; print c }')
fi
is_uint "$figure_cycles" || die "--figure-cycles $figure_cycles: must be a whole number > 0"
[ -n "$out" ] || out="runs/compare-$(date -u +%Y%m%dT%H%M%SZ)"
[ ! -e "$out/runs" ] || die "--out $out: already holds runs/ (choose a new directory)"

echo "compare.sh: building (release) ..." >&2
cargo build --release -q -p plant-proc -p controller-proc -p analysis
bin="${CARGO_TARGET_DIR:-$here/target}/release"

# the laws: common::LawKind::ALL, as the analysis prints them (a new law is accepted as it is)
all_laws=" $("$bin/pendulum-analyze" laws | tr '\n' ' ')"
[ "$all_laws" != " " ] || die "pendulum-analyze laws printed no law"
[ "$laws_given" = 1 ] || laws="${all_laws# }"
for l in $laws; do [[ "$all_laws" == *" $l "* ]] || die "--laws: unknown law '$l' (laws:$all_laws)"; done
mkdir -p "$out/runs" "$out/logs" || die "--out $out: cannot create it"

# the paper's other scenario(s), for Fig. 2 (ramp) and Fig. 3 (step)
fig_scenarios=""
if [ "$figure_runs" = 1 ]; then
  for s in ramp step; do [ "$s" = "$scenario" ] || fig_scenarios="$fig_scenarios $s"; done
fi
n_laws=$(wc -w <<<"$laws"); n_fig=$(( $(wc -w <<<"$fig_scenarios") * 2 ))
total=$(( n_laws + n_fig ))

# the source the binaries are built from (run.sh rebuilds before every run: if someone edits
# the tree during the comparison, the runs may not share one build)
source_id() {
  if git rev-parse --git-dir >/dev/null 2>&1; then
    echo "$(git rev-parse --short HEAD 2>/dev/null || echo none) $( (git diff HEAD -- . ':!docs' ':!runs' 2>/dev/null || true) | cksum | cut -d' ' -f1)"
  else
    echo "no-git"
  fi
}
src0=$(source_id)

# the outside anchor: cyclictest before and after each law's loop (run.sh --cyclictest)
ct_flag=()
if [ "$cyclictest" = 1 ]; then
  if command -v cyclictest >/dev/null 2>&1; then
    ct_flag=(--cyclictest)
  else
    echo "compare.sh: note: cyclictest (Debian rt-tests) is not installed: no outside anchor beside the probe" >&2
  fi
fi
echo "$src0" >"$out/logs/source.txt"

# one run of scripts/run.sh; $1 = progress label, $2 = run directory, rest = flags
one_run() {
  local label=$1 dir=$2; shift 2
  local src
  src=$(source_id)
  if [ "$src" != "$src0" ]; then
    echo "compare.sh: warning: the source changed since the first run ($src0 -> $src): the runs may not share one build" >&2
    echo "$(basename "$dir"): $src" >>"$out/logs/source.txt"
  fi
  local log="$out/logs/$(basename "$dir").log"
  echo "compare.sh: $label ..." >&2
  local t0=$SECONDS
  if ! scripts/run.sh --model "$model" --period-ms "$period" --theta0 "$theta0" --out "$dir" "$@" \
      ${ct_flag[@]+"${ct_flag[@]}"} \
      ${extra[@]+"${extra[@]}"} >"$log" 2>&1; then
    echo "compare.sh: error: the run failed; last lines of $log:" >&2
    tail -n 15 "$log" >&2
    exit 1
  fi
  local line
  line=$(grep -E '^cycles [0-9]+ \| lost' "$dir/report.txt" 2>/dev/null || true)
  echo "compare.sh:   done in $(( SECONDS - t0 )) s: ${line:-see $log}" >&2
}

i=0
for law in $laws; do
  i=$((i + 1))
  one_run "[$i/$total] $law ($scenario, $cycles cycles at $period ms)" "$out/runs/$law" \
    --law "$law" --scenario "$scenario" --cycles "$cycles"
done

fig_args=()
for s in $fig_scenarios; do
  for law in ppid gpc; do
    i=$((i + 1))
    one_run "[$i/$total] $law ($s, $figure_cycles cycles, for the figure)" "$out/figure-runs/$s-$law" \
      --law "$law" --scenario "$s" --cycles "$figure_cycles"
    fig_args+=(--figure-run "$out/figure-runs/$s-$law")
  done
done

echo "compare.sh: comparing ..." >&2
run_dirs=()
for law in $laws; do run_dirs+=("$out/runs/$law"); done
"$bin/pendulum-analyze" compare --out "$out" "${run_dirs[@]}" ${fig_args[@]+"${fig_args[@]}"} \
  >"$out/logs/compare.log"
echo "compare.sh: results in $out (compare.md, compare.json, compute_percentiles.svg, fig2_ramp.svg, fig3_step.svg)" >&2
cat "$out/compare.md"
