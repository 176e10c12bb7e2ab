#!/usr/bin/env bash
# Recordings compare equal: every bundled scenario is run twice at the same time (all pairs
# at once, so the machine is busy), each run saving a `.rrd`, and Rerun's own check,
# `rerun rrd compare`, must accept every pair. A run with another seed must be refused by
# the same check, so the check cannot pass by comparing nothing.
#
#   .ci/recordings.sh TWIN RERUN
#
# TWIN: the twin binary (target/release/twin); RERUN: the `rerun` CLI of rerun-sdk 0.36
# (pip install 'rerun-sdk==0.36.*'). `rrd compare` ignores row and chunk ids and the
# `log_time` timeline, and skips a timeline named exactly `sim_time`; the `step` timeline
# (the simulation's step index, hence its time) is compared. The comparison is
# `--unordered`: Rerun's data model is unordered, and the SDK's forwarding thread interleaves
# the chunks logged whole (the static meshes) with the batched rows in an order that follows
# thread timing; the chunks themselves (cut by row count, see `FILE_BATCHING` in
# twin/src/viz/rerun_sink.rs) and every value in them must match.
set -euo pipefail
TWIN="${1:?usage: .ci/recordings.sh TWIN RERUN}"
RERUN="${2:?usage: .ci/recordings.sh TWIN RERUN}"
cd "$(dirname "${BASH_SOURCE[0]}")/.."
export RERUN_ANALYTICS=0

work="$(mktemp -d)"
[ -n "${KEEP_WORK:-}" ] && echo "recordings: work folder $work" || trap 'rm -rf "$work"' EXIT

scenarios=(assets/scenarios/*.toml)
pids=()
for s in "${scenarios[@]}"; do
  n="$(basename "$s" .toml)"
  for copy in a b; do
    "$TWIN" run "$s" --quiet --out "$work/$n/$copy" --rrd "$work/$n/$copy.rrd" \
      >"$work/$n.$copy.log" 2>&1 &
    pids+=($!)
  done
done
# The seed check's run, in the same crowd.
"$TWIN" run assets/scenarios/default.toml --quiet --set seed=2 --out "$work/seed2" \
  --rrd "$work/seed2.rrd" >"$work/seed2.log" 2>&1 &
pids+=($!)

failed=0
for p in "${pids[@]}"; do
  wait "$p" || failed=1
done
if [ "$failed" -ne 0 ]; then
  echo "recordings: a run failed; its log:" >&2
  for f in "$work"/*.log; do
    if grep -qi "error" "$f"; then
      echo "--- $f" >&2
      cat "$f" >&2
    fi
  done
  exit 1
fi

bad=0
for s in "${scenarios[@]}"; do
  n="$(basename "$s" .toml)"
  if "$RERUN" rrd compare --unordered "$work/$n/a.rrd" "$work/$n/b.rrd" >"$work/$n.compare" 2>&1; then
    echo "recordings: $n: the two runs' recordings compare equal"
  else
    echo "recordings: $n: the two runs' recordings differ:" >&2
    tail -n 5 "$work/$n.compare" >&2
    bad=1
  fi
done
# Distinct recording ids per run, so that a viewer shows two runs as two recordings.
recording_id() {
  "$RERUN" rrd print "$1" 2>/dev/null | grep -A 2 "^ *Recording,$" | grep -o -m 1 'rec_[0-9a-f]*'
}
id_a="$(recording_id "$work/default/a.rrd")"
id_b="$(recording_id "$work/default/b.rrd")"
if [ -z "$id_a" ] || [ "$id_a" = "$id_b" ]; then
  echo "recordings: the two runs of default have recording ids '$id_a' and '$id_b': not distinct" >&2
  bad=1
else
  echo "recordings: the two runs keep distinct recording ids ($id_a, $id_b)"
fi
if "$RERUN" rrd compare --unordered "$work/default/a.rrd" "$work/seed2.rrd" >"$work/seed2.compare" 2>&1; then
  echo "recordings: default with seed 1 and seed 2 compare equal: the check compares nothing" >&2
  bad=1
else
  echo "recordings: default with seed 1 and seed 2 differ, as they must"
fi
exit "$bad"
