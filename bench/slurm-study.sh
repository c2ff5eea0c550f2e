#!/bin/bash
# An example Slurm batch script: a two-field study of the paper's kind on 4 nodes, one pdamp
# rank per node, each running as many simulations at once as the cores Slurm gives it.
# Submit from the repository root with `sbatch bench/slurm-study.sh`; resubmitting after a
# time-out or a failure continues from the CSV (--resume) and recomputes nothing finished.
#SBATCH --job-name=pdamp-study
#SBATCH --nodes=4
#SBATCH --ntasks-per-node=1
#SBATCH --cpus-per-task=32
#SBATCH --time=04:00:00
#SBATCH --output=pdamp-study-%j.log
set -euo pipefail

csv=study-fig11.csv
resume=()
[ -f "$csv" ] && resume=(--resume)
# Each rank runs one thread per core of its CPU affinity (--cpus-per-task, named again for
# srun: Slurm 22.05 and later do not pass sbatch's on); --threads N sets it instead. Only
# rank 0 prints and writes the CSV; the CSV is appended point by point.
# --mpi=pmix: Debian's Open MPI starts under srun through PMIx (check `srun --mpi=list`).
# --kill-on-bad-exit=1: a rank that dies (a node lost) ends the whole step at once, as mpirun
# does; the CSV keeps every finished point for the resubmission.
srun --mpi=pmix --kill-on-bad-exit=1 --cpus-per-task="$SLURM_CPUS_PER_TASK" \
  ./build-mpi/pdamp study designs/parametric-baseline.json \
  --vary clearance_normalized=0.5:6:12 --vary contact.restitution=0.25,0.5,0.75,0.95 \
  --csv "$csv" "${resume[@]}" --plot study-fig11.svg
