#!/bin/bash
# Screening-like windows on fig9-200: does the warm start, the coarse step or the early window
# shift the response curve's peak below the full-window one? (session 15, docs/benchmarks.md)
# A: warm start on the equivalent linear orbit (damping ratio as the search would give it),
#    20-period transient, 40-period window, 25 steps per contact: a bed's screening run.
# B: A at the scene's step (50 per contact). C: from rest, 50-period transient, 40-period window.
cd "$(dirname "$0")/../../.."  # the repository root
P=build/pdamp
N=12
run() { # name freq sets...
  local name=$1 f=$2; shift 2
  $P simulate bench/fig9-200.json --frequency $f --seed 5000 --set simulation.replicates=$N --threads 1 --json --force "$@" > docs/bench/session15/screen-$name-$f.json 2>docs/bench/session15/screen-$name-$f.err
  echo "$(date -u +%T) $name $f rc $?" >> docs/bench/session15/screen-log
}
for f in 9.7 9.85; do
  if [ $f = 9.7 ]; then z=0.0088; else z=0.027; fi
  run A $f --set simulation.start=orbit --set simulation.orbit_damping_ratio=$z --set simulation.steps_per_contact=25 --set simulation.periods=60 --set simulation.transient_periods=20
done
for f in 9.7 9.85; do
  run C $f --set simulation.periods=90 --set simulation.transient_periods=50
done
for f in 9.7 9.85; do
  if [ $f = 9.7 ]; then z=0.0088; else z=0.027; fi
  run B $f --set simulation.start=orbit --set simulation.orbit_damping_ratio=$z --set simulation.periods=60 --set simulation.transient_periods=20
done
