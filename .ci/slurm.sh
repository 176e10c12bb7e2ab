#!/usr/bin/env bash
# The shipped Slurm script on a real Slurm: a one-node cluster on this machine (Debian's
# slurm-wlm and munge, no cgroups), then, following assets/cluster/slurm-array.sbatch's own
# header in a fresh copy of the checkout:
#   1. the smoke study as an array of 2 with `sbatch --wait`, merged by a dependent job
#      (`--dependency=afterok`), byte for byte equal to the unsharded sweep;
#   2. an array whose task 1 fails: `sbatch --wait` exits non-zero and the task's log says
#      why; task 1 resubmitted alone (`--array=1`) runs shard 1 of 2, and the merge completes
#      equal to the whole;
#   3. bad input: the script outside an array job, under Slurm without `--array`, a spec that
#      does not exist, shards of another spec at merge: a message and a non-zero exit.
# The daemons it starts are stopped by their process ids when it ends, also on failure.
#
#   .ci/slurm.sh TWIN        (as root; .ci/run installs slurm-wlm and munge when missing)
set -euo pipefail
TWIN="$(realpath "${1:?usage: .ci/slurm.sh TWIN}")"
cd "$(dirname "${BASH_SOURCE[0]}")/.."
repo="$(pwd)"

say() { echo "slurm: $*"; }
die() {
  echo "slurm: FAILED: $*" >&2
  exit 1
}
for tool in slurmctld slurmd sbatch munged; do
  command -v "$tool" >/dev/null 2>&1 || die "$tool is missing (apt-get install slurm-wlm munge)"
done

work="$(mktemp -d /tmp/sphere-twin-slurm.XXXXXX)"
chmod 755 "$work"
pids=()
started_munged=""
cleanup() {
  local rc=$?
  for p in "${pids[@]}"; do
    kill "$p" 2>/dev/null || true
  done
  for p in "${pids[@]}"; do
    wait "$p" 2>/dev/null || true
  done
  if [ -n "$started_munged" ]; then
    kill "$started_munged" 2>/dev/null || true
  fi
  if [ "$rc" -ne 0 ]; then
    for f in "$work"/slurmctld.log "$work"/slurmd.log; do
      [ -f "$f" ] && { echo "--- $f (last lines)" >&2; tail -n 20 "$f" >&2; }
    done
  fi
  rm -rf "$work"
  exit "$rc"
}
trap cleanup EXIT

# --- munge: reuse a running munged, else start one as the munge user.
if ! (munge -n | unmunge) >/dev/null 2>&1; then
  mkdir -p /run/munge /var/lib/munge /var/log/munge
  chown munge:munge /run/munge /var/lib/munge /var/log/munge
  [ -f /etc/munge/munge.key ] || die "/etc/munge/munge.key is missing (reinstall munge, or run mungekey as root)"
  runuser -u munge -- munged
  for _ in $(seq 50); do
    [ -f /run/munge/munged.pid ] && (munge -n | unmunge) >/dev/null 2>&1 && break
    sleep 0.1
  done
  started_munged="$(cat /run/munge/munged.pid)"
  say "started munged (pid $started_munged)"
fi
(munge -n | unmunge) >/dev/null 2>&1 || die "munge does not work"

# --- a one-node cluster: this machine's CPUs and memory, no cgroups, its own ports.
host="$(hostname -s)"
cpus="$(nproc)"
mem_mb="$(awk '/MemTotal/ { print int($2 / 1024 * 0.9) }' /proc/meminfo)"
port=$((20000 + RANDOM % 20000))
mkdir -p "$work/state" "$work/spool"
export SLURM_CONF="$work/slurm.conf"
cat >"$SLURM_CONF" <<EOF
ClusterName=sphere-twin-ci
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$port
SlurmdPort=$((port + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/slurmctld.log
SlurmdLogFile=$work/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU_Memory
MpiDefault=none
ReturnToService=2
SlurmctldTimeout=30
SlurmdTimeout=30
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem_mb State=UNKNOWN
PartitionName=ci Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
slurmctld -D -i -f "$SLURM_CONF" >"$work/slurmctld.out" 2>&1 &
pids+=($!)
slurmd -D -f "$SLURM_CONF" -N "$host" >"$work/slurmd.out" 2>&1 &
pids+=($!)
say "started slurmctld (pid ${pids[0]}) and slurmd (pid ${pids[1]}) on $host: $cpus CPUs, $mem_mb MB, port $port"
for _ in $(seq 60); do
  state="$(sinfo -h -n "$host" -o %T 2>/dev/null || true)"
  [ "$state" = "idle" ] && break
  sleep 0.5
done
[ "$state" = "idle" ] || die "the node did not come up (state '$state')"

# --- a fresh copy of the checkout, as a user would have it (the twin binary is exported).
co="$work/checkout"
mkdir -p "$co"
cp -r "$repo/assets" "$repo/terrains" "$co/"
chmod -R a+rX "$work"
export TWIN
cd "$co"
sbatch_script=assets/cluster/slurm-array.sbatch
spec=assets/studies/smoke.toml

"$TWIN" sweep "$spec" --quiet --jobs "$cpus" --out "$work/whole" >/dev/null
same_as_whole() {
  # Byte for byte: the tidy table and the manifest (timings.csv holds wall times).
  for f in runs.csv sweep.json; do
    cmp "$1/$f" "$work/whole/$f" || die "$1/$f differs from the unsharded sweep's"
  done
}

# 1. The array with --wait, then the merge as a dependent job.
jid="$(sbatch --parsable --wait --array=0-1 "$sbatch_script" "$spec" 2)" ||
  die "the array job failed; its logs: $(ls slurm-*.log 2>/dev/null)"
jid="${jid%%;*}"
for i in 0 1; do
  [ -f "slurm-sphere-twin-sweep-${jid}_$i.log" ] || die "no log of array task $i in $(pwd)"
done
sbatch --parsable --wait --dependency=afterok:"$jid" --job-name=merge --output=merge-%j.log \
  --wrap "$TWIN merge out/cluster/smoke/shard_0 out/cluster/smoke/shard_1 --out out/cluster/smoke/merged" \
  >/dev/null || die "the dependent merge job failed: $(cat merge-*.log)"
same_as_whole out/cluster/smoke/merged
say "array of 2 (job $jid) and its dependent merge: equal to the unsharded sweep byte for byte"

# 2. A failed task is visible; resubmitted alone, it completes the merge.
cat >"$work/flaky-twin" <<EOF
#!/bin/bash
if [[ " \$* " == *" --shard 1/2 "* && ! -e "$work/repaired" ]]; then
  echo "flaky-twin: injected failure of shard 1/2" >&2
  exit 7
fi
exec "$TWIN" "\$@"
EOF
chmod +x "$work/flaky-twin"
export OUT_ROOT=out/flaky
if TWIN="$work/flaky-twin" sbatch --parsable --wait --array=0-1 "$sbatch_script" "$spec" 2 >"$work/jid" 2>&1; then
  die "an array with a failing task exited 0"
fi
fjid="$(head -n 1 "$work/jid")"
fjid="${fjid%%;*}"
grep -q "injected failure" "slurm-sphere-twin-sweep-${fjid}_1.log" ||
  die "the failed task's log does not say why: $(cat "slurm-sphere-twin-sweep-${fjid}_1.log")"
touch "$work/repaired"
TWIN="$work/flaky-twin" sbatch --parsable --wait --array=1 "$sbatch_script" "$spec" 2 >/dev/null ||
  die "the resubmitted task failed"
"$TWIN" merge out/flaky/smoke/shard_0 out/flaky/smoke/shard_1 --out out/flaky/smoke/merged >/dev/null
same_as_whole out/flaky/smoke/merged
say "a failed task: sbatch --wait non-zero, its log says why; resubmitted alone (--array=1) as shard 1 of 2, the merge equals the whole"
unset OUT_ROOT

# 3. Bad input.
expect_refused() { # description, log file or "-", a pattern the message has, command...
  local what="$1" log="$2" pattern="$3"
  shift 3
  local out rc=0
  out="$("$@" 2>&1)" || rc=$?
  [ "$rc" -ne 0 ] || die "$what: exit 0"
  if [ "$log" != "-" ]; then out="$(cat $log)"; fi
  echo "$out" | grep -q "$pattern" || die "$what: no clear message: $out"
  say "$what: refused (exit $rc): $(echo "$out" | grep -m1 -v '^$')"
}
expect_refused "the script outside Slurm" - "fix:" bash "$sbatch_script" "$spec" 2
expect_refused "under Slurm without --array" bad-1.log "fix:" \
  sbatch --wait --output=bad-1.log "$sbatch_script" "$spec" 2
expect_refused "a spec that does not exist" bad-2.log "missing.toml does not exist" \
  sbatch --wait --output=bad-2.log --array=0 "$sbatch_script" assets/studies/missing.toml 1
"$TWIN" sweep "$spec" --quiet --shard 1/2 --duration-secs 0.5 --out "$work/other" >/dev/null
expect_refused "shards of another spec at merge" - "spec_sha256" \
  "$TWIN" merge out/cluster/smoke/shard_0 "$work/other" --out "$work/refused"
[ ! -e "$work/refused" ] || die "the refused merge wrote $work/refused"
say "all Slurm checks passed"
