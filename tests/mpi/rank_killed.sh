#!/usr/bin/env bash
# A worker rank killed (SIGKILL) in the middle of a distributed study or optimisation: mpirun
# ends the job within seconds (nothing waits for the dead rank), the study's and the
# optimiser's checkpoints keep what had finished, and the same command with --resume on two
# ranks then ends with the answer of an uninterrupted run, byte for byte.
# Usage: rank_killed.sh "MPIRUN [FLAGS]" PDAMP_LOCAL PDAMP_MPI
set -euo pipefail
read -r -a mpirun <<<"$1"
local_pdamp=$(realpath "$2") mpi_pdamp=$(realpath "$3")
here=$(cd "$(dirname "$0")" && pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cp "$here/ball.json" "$work/ball.json"
cd "$work"
bound=30  # seconds from the kill to the end of the job
failed=0
fail() { echo "FAIL: $*"; failed=1; }

# The number of lines of FILE that start like RE (0 when it does not exist).
count() {
  local n=0
  [ -f "$2" ] && n=$(grep -c -- "$1" "$2" || true)
  echo "${n:-0}"
}

# Runs pdamp on 2 ranks in the background, waits until the file $1 has $2 lines matching $3,
# kills rank 1 and waits for the job to end. Sets killed_rc.
kill_worker_after() {
  local file=$1 lines=$2 re=$3
  shift 3
  "${mpirun[@]}" -np 2 "$mpi_pdamp" "$@" >killed.out 2>killed.err &
  local job=$! worker= i
  for ((i = 0; i < 600; ++i)); do
    [ "$(count "$re" "$file")" -ge "$lines" ] && break
    kill -0 "$job" 2>/dev/null || break
    sleep 0.1
  done
  for p in $(pgrep -P "$job"); do
    tr '\0' '\n' <"/proc/$p/environ" 2>/dev/null | grep -qx OMPI_COMM_WORLD_RANK=1 && worker=$p
  done
  if [ -z "$worker" ]; then
    fail "pdamp $*: no rank 1 to kill (did the run end before $lines lines of $file?)"
    wait "$job" || true
    killed_rc=0
    return
  fi
  kill -9 "$worker"
  local t0=$SECONDS
  while kill -0 "$job" 2>/dev/null && ((SECONDS - t0 < bound)); do sleep 0.1; done
  if kill -0 "$job" 2>/dev/null; then
    fail "pdamp $*: still running $bound s after rank 1 was killed"
    kill -9 "$job"
  fi
  killed_rc=0
  wait "$job" || killed_rc=$?
  echo "pdamp $*: rank 1 killed, job ended in $((SECONDS - t0)) s with exit code $killed_rc"
  [ "$killed_rc" -ne 0 ] || fail "pdamp $*: exit code 0 after a rank was killed"
}

# Study: every finished simulation is a line of the checkpoint beside the CSV, which is written
# only when the study finishes.
study=(study ../ball.json --set simulation.periods=100 --vary clearance_normalized=1:4:6 --csv out.csv)
mkdir ref-study run-study
(cd ref-study && "$local_pdamp" "${study[@]}" --threads 2 >/dev/null)
cd run-study
kill_worker_after out.csv.checkpoint 6 . "${study[@]}" --threads 1
kept=$(($(count . out.csv.checkpoint) - 1))  # less the header line
[ "$kept" -ge 5 ] || fail "study: $kept simulations kept in the checkpoint after the kill"
[ ! -f out.csv ] || fail "study: a CSV was written by the killed run"
"${mpirun[@]}" -np 2 "$mpi_pdamp" "${study[@]}" --threads 1 --resume >/dev/null 2>resume.err || fail "study --resume: $(cat resume.err)"
cmp -s out.csv ../ref-study/out.csv || fail "study: the resumed CSV is not the uninterrupted run's"
echo "study: $kept simulations kept; --resume on 2 ranks wrote the uninterrupted CSV"
cd ..

# Optimize: every finished simulation is a line of the checkpoint.
optimize=(optimize ../ball.json --set simulation.periods=100 --json --checkpoint ck.jsonl)
mkdir ref-opt run-opt
(cd ref-opt && "$local_pdamp" "${optimize[@]}" --threads 2 | sed -E 's/"wall_seconds": *[-+0-9.eE]+,?//g' >answer.json)
cd run-opt
kill_worker_after ck.jsonl 6 . "${optimize[@]}" --threads 1
kept=$(($(count . ck.jsonl) - 1))  # less the header line
[ "$kept" -ge 5 ] || fail "optimize: $kept simulations kept in the checkpoint after the kill"
"${mpirun[@]}" -np 2 "$mpi_pdamp" "${optimize[@]}" --threads 1 --resume 2>resume.err | sed -E 's/"wall_seconds": *[-+0-9.eE]+,?//g' >answer.json ||
  fail "optimize --resume: $(cat resume.err)"
cmp -s answer.json ../ref-opt/answer.json || fail "optimize: the resumed answer is not the uninterrupted run's"
grep -q "from the checkpoint" resume.err || fail "optimize --resume did not use the checkpoint: $(cat resume.err)"
echo "optimize: $kept simulations kept; --resume on 2 ranks gave the uninterrupted answer"
exit "$failed"
