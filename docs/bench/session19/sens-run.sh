#!/bin/bash
# R's sensitivity to e and mu on fig9-200 at its reference top (9.8 Hz): model.md's window from rest,
# 4 seeds each (seed base 500), the scene's step (Verlet, 50 steps per contact).
cd /work/main
for cfg in "contact.restitution=0.65" "contact.restitution=0.81" "contact.friction=0.42" "contact.friction=0.62"; do
  tag=$(echo $cfg | tr '=' '-')
  nice -n 5 ./build/pdamp simulate bench/fig9-200.json --frequency 9.8 --set $cfg --set simulation.replicates=4 --seed 500 --threads 1 --force --json > docs/bench/session19/sens-$tag.json
done
