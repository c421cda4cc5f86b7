#!/usr/bin/env bash
# A sweep as a Slurm job array: each array task runs one shard (the runs whose index is
# K mod N), into the same output folder; run the sweep once more without --shard afterwards
# (every run is then complete, nothing runs again) to write the tables and plots.
#   sbatch --array=0-7 scenarios/sweeps/slurm.sbatch scenarios/sweeps/latency.yaml out/sweep-latency
# (TACOOD_BIN=path/to/tacood for another build than target/release/tacood; results/sweep_slurm/
# runs it on a single-node Slurm).
#SBATCH --job-name=tacood-sweep
#SBATCH --cpus-per-task=2
#SBATCH --time=02:00:00
set -euo pipefail
sweep=$1
out=$2
exec "${TACOOD_BIN:-target/release/tacood}" sweep "$sweep" --out "$out" --quiet \
  --shard "${SLURM_ARRAY_TASK_ID}/${SLURM_ARRAY_TASK_COUNT}"
