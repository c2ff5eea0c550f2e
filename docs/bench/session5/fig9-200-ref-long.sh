#!/bin/bash
# fig9-200 long-transient reference points: Verlet at 100 steps per contact, 8 seeds, 100 + 150 periods.
cd /tmp/f9ref
for f in 9.75 9.80 9.70 9.85 9.65 9.90; do
  /tmp/pdamp-ref simulate /work/main/bench/fig9-200.json --force --seed 1000 --frequency $f \
    --set simulation.replicates=8 --set simulation.periods=250 --set simulation.transient_periods=100 \
    --set simulation.steps_per_contact=100 --set simulation.integrator=verlet --set simulation.batches=30 \
    --threads 2 --json > f$f.json.part 2> f$f.err && mv f$f.json.part f$f.json
  date >> done.log; echo $f >> done.log
done
