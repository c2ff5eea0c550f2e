#!/usr/bin/env bash
# Scaling of the MPI build: one fixed study of the quick-start design (six clearances, runs
# shortened to 40 periods) at 1, 2 and 4 ranks of one thread each. Prints the wall time, the
# speed-up T1 / TN and the parallel efficiency T1 / (N TN) per rank count, and checks that every
# rank count wrote the same CSV byte for byte. Rank counts beyond the machine's cores are
# oversubscribed: they show that the answers hold, not speed. The wall time includes mpirun's
# start (about half a second).
# Usage: bench/scaling.sh [BUILD_DIR [RANKS...]]   (default: build-mpi 1 2 4)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=$(realpath "${1:-$root/build-mpi}")
[ $# -gt 0 ] && shift
ranks=("$@")
[ ${#ranks[@]} -gt 0 ] || ranks=(1 2 4)
pdamp=$build/pdamp
[ -x "$pdamp" ] || { echo "bench/scaling.sh: no $pdamp (cmake -S . -B build-mpi -DPDAMP_MPI=ON)" >&2; exit 2; }
mpirun=(mpirun --oversubscribe)
[ "$(id -u)" = 0 ] && mpirun+=(--allow-run-as-root)
study=(study "$root/designs/quickstart.json" --set simulation.periods=40 --set simulation.transient_periods=15
       --vary clearance_normalized=1:3.5:6 --threads 1 --csv study.csv)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

echo "pdamp ${study[*]}"
echo "machine: $(nproc) cores; load average before: $(cut -d' ' -f1-3 /proc/loadavg)"
printf '%6s %10s %9s %11s\n' ranks "wall [s]" speed-up efficiency
t1=
for n in "${ranks[@]}"; do
  mkdir "$work/$n"
  start=$(date +%s%N)
  if ! (cd "$work/$n" && "${mpirun[@]}" -np "$n" "$pdamp" "${study[@]}" >/dev/null 2>err.txt); then
    cat "$work/$n/err.txt" >&2
    exit 1
  fi
  ms=$((($(date +%s%N) - start) / 1000000))
  [ -n "$t1" ] || t1=$ms
  awk -v n="$n" -v t="$ms" -v t1="$t1" \
    'BEGIN { printf "%6d %10.1f %9.2f %10.0f%%\n", n, t / 1000, t1 / t, 100 * t1 / (n * t) }'
  cmp -s "$work/${ranks[0]}/study.csv" "$work/$n/study.csv" ||
    { echo "bench/scaling.sh: $n ranks wrote another CSV than ${ranks[0]}" >&2; exit 1; }
done
echo "load average after: $(cut -d' ' -f1-3 /proc/loadavg); the CSVs are the same at every rank count"
