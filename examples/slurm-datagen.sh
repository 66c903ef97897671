#!/usr/bin/env bash
# Generate a large training split as a Slurm job array, then merge it.
#
#   sbatch --array=0-31 examples/slurm-datagen.sh           # 32 shards, one task each
#   sbatch --dependency=afterok:<array job id> --wrap \
#     "aureole datagen --split train --train-ids 0-9999 --merge --out /scratch/$USER/floor36"
#
# Every task writes floor36-train.shard-<i>-of-32.safetensors into the shared directory; the
# merge checks that all 32 are there and writes floor36-train.safetensors, byte for byte what a
# single `aureole datagen --split train --train-ids 0-9999` writes. Tasks are independent and
# deterministic, so a failed task is simply resubmitted (`sbatch --array=<i> ...`).
#SBATCH --job-name=aureole-datagen
#SBATCH --cpus-per-task=2
#SBATCH --mem=4G
#SBATCH --time=01:00:00
set -euo pipefail
aureole datagen --split train --train-ids 0-9999 \
  --shard "${SLURM_ARRAY_TASK_ID}/${SLURM_ARRAY_TASK_COUNT}" \
  --out "/scratch/${USER}/floor36"
