#!/usr/bin/env bash
# Reruns every command behind docs/REPRODUCTION.md and prints the numbers it quotes.
# Usage: scripts/reproduction.sh            (builds controller-proc in release if needed)
set -euo pipefail
case "${1:-}" in
  -h|--help) sed -n '2,3p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
  "") ;;
  *) echo "reproduction.sh: error: unexpected argument '$1' (it takes none; see --help)" >&2; exit 2 ;;
esac
cd "$(dirname "$0")/.."
cargo build --release -q -p controller-proc
B="${CARGO_TARGET_DIR:-target}/release/controller-proc"
TYPO=(--ap 0.9689,0.0099,-0.6185,0.9689 --bp 0.005,0.099)

run() { # run "what" args...
  local what=$1; shift
  echo "## $what"
  echo "\$ controller-proc $*"
  "$B" "$@"
  echo
}
pick() { # pick "what" python-expression args...
  local what=$1 expr=$2; shift 2
  echo "## $what"
  echo "\$ controller-proc $* --json   → $expr"
  "$B" "$@" --json | python3 -c "import json,sys; d=json.load(sys.stdin); print($expr)"
  echo
}

pick "1. Ap, Bp of the paper model (eq. 47)" "d['ap'], d['bp']" design --model paper
pick "2. F with the correct Ap: rows 1, 2, 10" "d['f'][0], d['f'][1], d['f'][9]" design --model paper
pick "3. F with Ap(1,2) typed 0.0099: all rows" "d['f']" design --model paper "${TYPO[@]}"
pick "4. Ky, Kmpc (correct model, r = 0.9)" "d['ky'], d['kmpc']" design --model paper
pick "4b. Ky, Kmpc (typo model, r = 0.9)" "d['ky'], d['kmpc']" design --model paper "${TYPO[@]}"
for r in 0.0049 1e-4 0; do
  pick "4c. Ky at r = $r (upper end of what any r gives)" "d['ky']" design --model paper --r "$r"
done
pick "5. eigenvalues of A - B K with the printed K_GPC" "d['closed_loop_eigenvalues']" \
  design --model paper --kmpc=-365.3934,-365.3934,22.6716 "${TYPO[@]}"
pick "6. observer poles of the printed L_ob" "d['observer_poles']" \
  design --model paper --observer-gain=-205.7602,-17.6418 --allow-unstable-observer
pick "6b. L for 10 x the discrete plant poles (naive10)" "d['l_ob'], d['observer_poles']" \
  design --model paper --observer-poles naive10 --allow-unstable-observer
pick "6c. L for cont10 (the product's default)" "d['l_ob'], d['observer_poles']" design --model paper
for m in paper hanging inverted; do
  pick "7. printed K_GPCpid as PID beta on model $m: ppid loop spectral radius" \
    "d['ppid_spectral_radius']" design --model "$m" --pid-beta=-418.3310,149.7301,26.1517
done
for m in paper hanging inverted; do
  pick "8. M = 0 predictive PID on model $m: beta, [kp ki kd], gamma, ppid spectral radius" \
    "d['pid_beta'], d['pid_kp_ki_kd'], d['gamma_eq'], d['ppid_spectral_radius']" design --model "$m"
done
pick "9. paper model: eigenvalues of A - B Kmpc (one at exactly 1)" "d['closed_loop_eigenvalues']" design --model paper
for law in gpc gpc-state ppid; do
  run "10. inverted, step, theta0 = 0.2 (linear plant), law $law: tracking metrics" \
    simulate --law "$law" --model inverted --scenario step --theta0 0.2 --plant linear --cycles 100
done
