#!/bin/bash
# A sphere-twin sweep as a Slurm job array: one array task per shard, merged at the end.
# From the repository root (a checkout with the README's build, `target/release/twin`):
#
#   sbatch --array=0-7 assets/cluster/slurm-array.sbatch assets/studies/gaussian_roughness.toml 8
#   # then, as a job that starts when every task succeeded (JOBID: what sbatch printed):
#   sbatch --dependency=afterok:JOBID --wrap \
#     "target/release/twin merge out/cluster/gaussian_roughness/shard_* --out out/cluster/gaussian_roughness/merged"
#
# Arguments: the sweep spec and the shard count, given explicitly (not read from the array's
# size) so that one task resubmitted alone (`sbatch --array=3 ... SPEC 8`) still runs shard 3
# of 8. A task that is preempted or fails can simply be resubmitted: the runs already in its
# folder are skipped.
#
# Logs: `slurm-sphere-twin-sweep-JOBID_TASK.log` in the folder sbatch is run from (it exists
# before the job starts; Slurm opens the log before the script runs). A failed task exits
# non-zero, its log says why, and `sbatch --wait` returns the highest exit code of the tasks.
#
# CPUs: one per task by default; ask for more with `sbatch --cpus-per-task=4 ...`; the sweep
# runs that many runs at once. Environment (exported by sbatch from the submitting shell):
#   TWIN      the twin binary (default: target/release/twin, from `cargo build --release -p twin`)
#   OUT_ROOT  where the shard folders go (default: out/cluster); one folder per spec name
#SBATCH --job-name=sphere-twin-sweep
#SBATCH --cpus-per-task=1
#SBATCH --mem=2G
#SBATCH --time=01:00:00
#SBATCH --output=slurm-%x-%A_%a.log
set -euo pipefail

usage="usage: sbatch --array=0-N assets/cluster/slurm-array.sbatch SPEC.toml SHARDS (SHARDS = N+1)"
fail() {
  echo "slurm-array.sbatch: $1" >&2
  echo "  fix: $2" >&2
  exit 2
}

[ $# -eq 2 ] || fail "expected 2 arguments (the spec and the shard count), got $#" "$usage"
SPEC="$1"
SHARDS="$2"
INDEX="${SLURM_ARRAY_TASK_ID:-}"
[ -n "$INDEX" ] || fail "not an array task (SLURM_ARRAY_TASK_ID is not set)" \
  "submit it as an array job: $usage"
[[ "$SHARDS" =~ ^[1-9][0-9]*$ ]] || fail "the shard count '$SHARDS' is not a positive integer" "$usage"
[ "$INDEX" -lt "$SHARDS" ] || fail "array task $INDEX is not a shard of $SHARDS (shards 0 to $((SHARDS - 1)))" \
  "give the array 0-$((SHARDS - 1)), or a larger shard count"
[ -f "$SPEC" ] || fail "the spec $SPEC does not exist (looked in $(pwd))" \
  "give the spec's path from the folder sbatch is run in, e.g. assets/studies/smoke.toml"

TWIN="${TWIN:-target/release/twin}"
[ -x "$TWIN" ] || fail "the twin binary $TWIN does not exist or is not executable (looked in $(pwd))" \
  "build it with 'cargo build --release -p twin' in the checkout, or export TWIN=/path/to/twin before sbatch"

NAME="$(basename "$SPEC" .toml)"
OUT="${OUT_ROOT:-out/cluster}/$NAME/shard_$INDEX"
mkdir -p "$(dirname "$OUT")"
echo "slurm-array.sbatch: shard $INDEX of $SHARDS of $SPEC on ${SLURM_CPUS_PER_TASK:-1} CPUs into $OUT"
"$TWIN" sweep "$SPEC" \
  --shard "$INDEX/$SHARDS" \
  --jobs "${SLURM_CPUS_PER_TASK:-1}" \
  --quiet \
  --out "$OUT"
