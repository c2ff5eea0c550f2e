#!/bin/bash
# usage: ab.sh "variants" seeds_from seeds_to
for s in $(seq $2 $3); do for b in $1; do /tmp/pdamp-$b bench --scene baseline-16 --solver default --seeds 1 --seed-base $s --threads 2 --json 2>/dev/null | python3 -c "
import json,sys
d=json.load(sys.stdin);r=d['scenes'][0]['rows'][0];e=r['evaluations'][0];print('$b',$s,round(e['ratio'],4),round(e['wall_seconds'],3),round(e['cpu_seconds'],3),e['particle_steps'],e['runs'])"; done; done
