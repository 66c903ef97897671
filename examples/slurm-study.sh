#!/usr/bin/env bash
# A physical study over many scenes as a Slurm job array, then the merge.
#
#   sbatch --array=0-15 examples/slurm-study.sh            # 16 shards of scenes 2000-2191
#   sbatch --dependency=afterok:<array job id> --wrap \
#     "aureole study merge --out /scratch/$USER/e10-big /scratch/$USER/e10-big-shards/*"
#
# Each task runs its block of scenes (every replicate and budget) and writes records.csv,
# timings.csv, previews.json and shard.json into its own directory. The merge checks that the
# 16 directories are one split of one run and writes the whole study: records.csv byte for byte
# what a single `aureole study e10 --scenes 2000-2191` writes, then summary, tables, figures.
# A failed task is simply resubmitted (`sbatch --array=<i> ...`): tasks are deterministic.
#SBATCH --job-name=aureole-e10
#SBATCH --cpus-per-task=4
#SBATCH --mem=4G
#SBATCH --time=02:00:00
set -euo pipefail
aureole study e10 --scenes 2000-2191 \
  --shard "${SLURM_ARRAY_TASK_ID}/${SLURM_ARRAY_TASK_COUNT}" \
  --out "/scratch/${USER}/e10-big-shards/${SLURM_ARRAY_TASK_ID}" --force
