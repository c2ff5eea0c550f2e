#!/usr/bin/env bash
# The same answers, byte for byte, whatever runs the simulations: study, optimize, trade and
# sweep of tests/mpi/ball.json by the plain code path (pdamp_local, and the plain build's pdamp
# when given) and by the MPI build under mpirun at 1, 2 and 4 ranks (4 oversubscribed on a
# small machine: correctness, not speed). Compared: the JSON on stdout with its wall-clock
# fields ("wall_seconds") taken out, and every file the command wrote, as they are.
# Usage: same_answers.sh "MPIRUN [FLAGS]" PDAMP_LOCAL PDAMP_MPI [PLAIN_PDAMP]
set -euo pipefail
read -r -a mpirun <<<"$1"
local_pdamp=$(realpath "$2") mpi_pdamp=$(realpath "$3") plain_pdamp=
if [ -n "${4:-}" ]; then
  if [ -x "$4" ]; then plain_pdamp=$(realpath "$4"); else echo "note: no plain build at $4; compared with pdamp_local"; fi
fi
here=$(cd "$(dirname "$0")" && pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cp "$here/ball.json" "$work/ball.json"

# Each command runs in a folder of its own with the same relative names, so the command lines
# that the outputs quote are the same too. The thread counts differ on purpose.
commands=(
  "study ../ball.json --vary clearance_normalized=1,2.5,4 --csv out.csv --json"
  "optimize ../ball.json --json"
  "trade ../ball.json --mass-ratios 0.05,0.03 --max-evals 3 --csv out.csv --json"
  "sweep ../ball.json --csv out.csv --json"
)
configs=(local np1 np2 np4)
[ -n "$plain_pdamp" ] && configs+=(plain)

run() {  # CONFIG COMMAND...
  local config=$1
  shift
  case $config in
    local) "$local_pdamp" "$@" --threads 2 ;;
    plain) "$plain_pdamp" "$@" --threads 1 ;;
    np1) "${mpirun[@]}" -np 1 "$mpi_pdamp" "$@" ;;
    np2) "${mpirun[@]}" -np 2 "$mpi_pdamp" "$@" --threads 1 ;;
    np4) "${mpirun[@]}" -np 4 "$mpi_pdamp" "$@" --threads 1 ;;
  esac
}

failed=0
for k in "${!commands[@]}"; do
  read -r -a cmd <<<"${commands[$k]}"
  for config in "${configs[@]}"; do
    dir="$work/$k-$config"
    mkdir "$dir"
    t0=$(date +%s%N)
    if ! (cd "$dir" && run "$config" "${cmd[@]}" >stdout.json 2>stderr.txt); then
      echo "FAIL: $config: pdamp ${cmd[*]} exited with an error:"
      cat "$dir/stderr.txt"
      failed=1
      continue
    fi
    printf '%-5s %-9s %6d ms\n' "$config" "${cmd[0]}" $((($(date +%s%N) - t0) / 1000000))
    # Wall-clock times are the only numbers allowed to differ.
    sed -E 's/"wall_seconds": *[-+0-9.eE]+,?//g' "$dir/stdout.json" >"$dir/answer.json"
    rm "$dir/stdout.json" "$dir/stderr.txt"
  done
  ref="$work/$k-local"
  [ -s "$ref/answer.json" ] || { echo "FAIL: pdamp ${cmd[*]}: no answer from the plain path"; failed=1; continue; }
  for config in "${configs[@]}"; do
    [ "$config" = local ] && continue
    dir="$work/$k-$config"
    [ -d "$dir" ] || continue
    if ! diff -r "$ref" "$dir" >"$work/diff.txt"; then
      echo "FAIL: pdamp ${cmd[*]}: $config differs from the plain run:"
      head -n 20 "$work/diff.txt"
      failed=1
    fi
  done
done
[ "$failed" = 0 ] && echo "same answers: ${configs[*]}"
exit "$failed"
