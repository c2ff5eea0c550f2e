#!/bin/bash
# f start zeta T W reps
f=$1; st=$2; z=$3; T=$4; W=$5; n=$6
P=$(python3 -c "print($T+$W)")
pdamp simulate bench/baseline-16.json --frequency $f --seed 7 --set simulation.replicates=$n --set simulation.periods=$P --set simulation.transient_periods=$T --set simulation.start=$st --set simulation.orbit_damping_ratio=$z --threads 2 --json | python3 -c "
import json,sys; d=json.load(sys.stdin); print('$f $st z=$z T=$T W=$W n=$n sigma=%.5f mm +- %.5f'%(d['sigma_x']*1e3, d['sigma_x_stderr']*1e3))"
