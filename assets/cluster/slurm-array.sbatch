#!/bin/bash
# A sphere-twin sweep as a Slurm job array: one array task per shard, merged at the end.
#
#   sbatch --array=0-7 assets/cluster/slurm-array.sbatch assets/studies/gaussian_roughness.toml
#   # when all tasks are done (or as a dependent job: sbatch --dependency=afterok:JOBID ...):
#   twin merge out/cluster/gaussian_roughness/shard_* --out out/cluster/gaussian_roughness/merged
#
# Each task runs `twin sweep SPEC --shard i/n` into its own folder on the shared file
# system; a task that is preempted or fails can simply be resubmitted (the runs already in
# its folder are skipped). The shard count is the array's size.
#SBATCH --job-name=sphere-twin-sweep
#SBATCH --cpus-per-task=4
#SBATCH --mem=2G
#SBATCH --time=01:00:00
#SBATCH --output=out/cluster/slurm-%A_%a.log
set -euo pipefail

SPEC="${1:?usage: sbatch --array=0-N slurm-array.sbatch SPEC.toml}"
NAME="$(basename "$SPEC" .toml)"
SHARDS="${SLURM_ARRAY_TASK_COUNT:?run as an array job: sbatch --array=0-N}"
INDEX="${SLURM_ARRAY_TASK_ID:?run as an array job: sbatch --array=0-N}"
# The twin binary: built once on the login node with `cargo build --release -p twin`.
TWIN="${TWIN:-target/release/twin}"

mkdir -p "out/cluster/$NAME"
"$TWIN" sweep "$SPEC" \
  --shard "$INDEX/$SHARDS" \
  --jobs "${SLURM_CPUS_PER_TASK:-1}" \
  --quiet \
  --out "out/cluster/$NAME/shard_$INDEX"
