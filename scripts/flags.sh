# pendulum-rt: which process a flag of scripts/run.sh or scripts/run_two_hosts.sh goes to.
# Sourced by both (not run on its own). A script handles its own flags first (--law, --cycles,
# --out, ...); every other flag comes here: plant-proc's, both processes', or else
# controller-proc's. Keep these lists in step with the two binaries' --help.

# plant-proc only, taking a value / boolean
plant_value_flags=" --theta0 --theta-dot0 --torque-deadline-ms --safe-torque --torque-spin-us --rehearsal-us --start-delay-ms --progress-s --controller-loss-ms --on-loss --ramp-ms --torque-limit --plant "
plant_bool_flags=" --no-probe "
# both processes, taking a value / boolean
both_value_flags=" --omega0 --domain --priority --capacity --peer-timeout-s --cpu-dma-latency-us --config --model "
both_bool_flags=" --no-mlock --no-seccomp "
# controller-proc's booleans (any other value-taking flag goes to the controller)
ctrl_bool_flags=" --allow-unstable-observer --no-law-rehearsal --allow-unstable "

# route_flag FLAG [VALUE ...]: appends FLAG (and its value) to plant_args, ctrl_args or both,
# and sets route_n to the words taken (1 or 2). Returns 1 if FLAG needs a value and has none.
route_flag() {
  local flag=$1
  route_n=1
  if [[ "$plant_bool_flags" == *" $flag "* ]]; then plant_args+=("$flag")
  elif [[ "$both_bool_flags" == *" $flag "* ]]; then plant_args+=("$flag"); ctrl_args+=("$flag")
  elif [[ "$ctrl_bool_flags" == *" $flag "* ]]; then ctrl_args+=("$flag")
  else
    [ $# -ge 2 ] || return 1
    route_n=2
    if [[ "$plant_value_flags" == *" $flag "* ]]; then plant_args+=("$flag" "$2")
    elif [[ "$both_value_flags" == *" $flag "* ]]; then plant_args+=("$flag" "$2"); ctrl_args+=("$flag" "$2")
    else ctrl_args+=("$flag" "$2"); fi
  fi
}
