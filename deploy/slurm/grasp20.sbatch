#!/usr/bin/env bash
# One shard of a partgrasp scenario per Slurm array task (grasp20 by default): every task runs the
# episodes of its place in the array into runs/<scenario>/slurm-<array job id>/shard-<task id>, and
# deploy/slurm/merge.sbatch, submitted with --dependency=afterok:<array job id>, merges them.
# `partgrasp run` reads its shard from SLURM_ARRAY_TASK_ID, _MIN, _STEP and _COUNT itself, so the
# shard count is the array's size: change --array (here or on the sbatch command line) and nothing else.
# A requeued task (node failure, preemption) resumes its directory: --resume-if-exists.
# Run from the repository root on a shared filesystem (deploy/slurm/README.md).
#SBATCH --job-name=partgrasp-shard
#SBATCH --array=0-7
#SBATCH --cpus-per-task=2
#SBATCH --mem=4G
#SBATCH --time=01:00:00
#SBATCH --requeue
#SBATCH --output=slurm-%x-%A_%a.out
set -euo pipefail

scenario="${SCENARIO:-scenarios/grasp20.toml}"
partgrasp="${PARTGRASP:-target/release/partgrasp}"
runs="${RUNS:-runs}"
name="$(basename "$scenario" .toml)"
out="$runs/$name/slurm-${SLURM_ARRAY_JOB_ID}/shard-${SLURM_ARRAY_TASK_ID}"

# PARTGRASP_ARGS: further `run` options for every shard (e.g. "--segmenter oracle --engine both").
# shellcheck disable=SC2086
exec "$partgrasp" run "$scenario" --out "$out" --resume-if-exists --quiet \
  --threads "${SLURM_CPUS_PER_TASK:-1}" ${PARTGRASP_ARGS:-}
