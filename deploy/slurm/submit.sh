#!/usr/bin/env bash
# Submits a scenario as a sharded array job and its merge, which starts once every task succeeded.
#   deploy/slurm/submit.sh [SCENARIO [SHARDS]]      # default scenarios/grasp20.toml over 8 shards
# Extra sbatch options (partition, account) go in SBATCH_ARGS; run options in PARTGRASP_ARGS.
set -euo pipefail
cd "$(dirname "$0")/../.."
scenario="${1:-scenarios/grasp20.toml}"
shards="${2:-8}"
export SCENARIO="$scenario"
# shellcheck disable=SC2086
array=$(sbatch --parsable ${SBATCH_ARGS:-} --array="0-$((shards - 1))" deploy/slurm/grasp20.sbatch)
array="${array%%;*}"
# shellcheck disable=SC2086
merge=$(sbatch --parsable ${SBATCH_ARGS:-} --dependency="afterok:$array" \
  --export="ALL,ARRAY_JOB=$array" deploy/slurm/merge.sbatch)
echo "array job $array ($shards shards), merge job ${merge%%;*}"
echo "merged run: ${RUNS:-runs}/$(basename "$scenario" .toml)/slurm-$array/merged"
