#!/usr/bin/env bash
# Merges the shards of one array job of deploy/slurm/grasp20.sbatch into
# runs/<scenario>/slurm-<array job id>/merged. Submit it with the array job's id:
#   sbatch --dependency=afterok:$ARRAY_JOB --export=ALL,ARRAY_JOB=$ARRAY_JOB deploy/slurm/merge.sbatch
# (deploy/slurm/submit.sh does both submissions). `merge` refuses a missing or incomplete shard,
# naming it; MERGE_ARGS=--partial merges what exists and lists the rest in the report.
#SBATCH --job-name=partgrasp-merge
#SBATCH --cpus-per-task=1
#SBATCH --mem=2G
#SBATCH --time=00:20:00
#SBATCH --output=slurm-%x-%j.out
set -euo pipefail

: "${ARRAY_JOB:?set ARRAY_JOB to the array job id (sbatch --export=ALL,ARRAY_JOB=...)}"
scenario="${SCENARIO:-scenarios/grasp20.toml}"
partgrasp="${PARTGRASP:-target/release/partgrasp}"
runs="${RUNS:-runs}"
dir="$runs/$(basename "$scenario" .toml)/slurm-${ARRAY_JOB}"

# shellcheck disable=SC2086
exec "$partgrasp" merge "$dir"/shard-* --out "$dir/merged" ${MERGE_ARGS:-}
