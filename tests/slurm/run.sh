#!/bin/bash
# A single-node Slurm cluster on localhost runs a sharded jetsde ensemble as a job array and
# its merge as a dependent job; the merged output must equal an unsharded run byte for byte
# (issue 18). Usage: tests/slurm/run.sh PATH/TO/jetsde
#
# Installs Debian's slurm-wlm and munge if missing (root and apt-get needed), starts munged
# (unless one runs), slurmctld and slurmd with a minimal slurm.conf in a scratch directory,
# submits with the scripts `jetsde slurm` writes, waits with squeue (every wait has a time
# limit), checks each job's end state (scontrol, and the jobcomp log: sacct needs slurmdbd,
# which this cluster does not run), compares, and stops what it started.
# Exit status: 0 passed, 77 skipped (the reason is printed), anything else failed.
set -euo pipefail

BIN=$(readlink -f "${1:?usage: $0 PATH/TO/jetsde}")
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
W=$(mktemp -d /tmp/jetsde-slurm.XXXXXX)
STARTED_MUNGE=0

skip() { echo "SKIPPED: local Slurm test: $*"; exit 77; }
fail() { echo "FAILED: local Slurm test: $*"; for f in "$W"/slurmctld.log "$W"/slurmd.log "$W"/run/logs/*.log; do [ -f "$f" ] && { echo "--- $f"; tail -20 "$f"; }; done; exit 1; }

cleanup() {
    set +e
    [ -f "$W/slurmd.pid" ] && kill "$(cat "$W/slurmd.pid")" 2>/dev/null
    [ -f "$W/slurmctld.pid" ] && kill "$(cat "$W/slurmctld.pid")" 2>/dev/null
    sleep 1
    [ "$STARTED_MUNGE" = 1 ] && [ -f /run/munge/munged.pid ] && kill "$(cat /run/munge/munged.pid)" 2>/dev/null
    [ -n "${KEEP:-}" ] && echo "kept $W" || rm -rf "$W"
}
trap cleanup EXIT

[ "$(id -u)" = 0 ] || skip "needs root (to install the packages and start munged, slurmctld and slurmd)"
if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null || ! command -v munged >/dev/null; then
    command -v apt-get >/dev/null || skip "slurm-wlm and munge are not installed and there is no apt-get"
    echo "installing slurm-wlm and munge ..."
    timeout 300 apt-get update -qq >"$W/apt.log" 2>&1 || skip "apt-get update failed or timed out (see the log: $(tail -1 "$W/apt.log"))"
    DEBIAN_FRONTEND=noninteractive timeout 600 apt-get install -y -qq slurm-wlm munge >>"$W/apt.log" 2>&1 || skip "apt-get install slurm-wlm munge failed: $(tail -1 "$W/apt.log")"
fi

# munge: the default socket, started here unless a munged already answers.
if ! munge -n </dev/null >/dev/null 2>&1; then
    [ -f /etc/munge/munge.key ] || mungekey -c -f >/dev/null 2>&1 || skip "cannot create /etc/munge/munge.key"
    chown munge:munge /etc/munge/munge.key && chmod 400 /etc/munge/munge.key
    mkdir -p /run/munge /var/lib/munge /var/log/munge && chown munge:munge /run/munge /var/lib/munge /var/log/munge
    runuser -u munge -- /usr/sbin/munged || skip "munged does not start"
    STARTED_MUNGE=1
    for _ in $(seq 50); do munge -n </dev/null >/dev/null 2>&1 && break; sleep 0.2; done
    munge -n </dev/null >/dev/null 2>&1 || skip "munged started but does not answer"
fi

HOST=$(hostname -s)
CPUS=$(nproc)
mkdir -p "$W/state" "$W/spool"
cat >"$W/slurm.conf" <<CONF
ClusterName=jetsdetest
SlurmctldHost=$HOST
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/filetxt
JobCompLoc=$W/jobcomp.log
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
MinJobAge=3600
StateSaveLocation=$W/state
SlurmdSpoolDir=$W/spool
SlurmctldPidFile=$W/slurmctld.pid
SlurmdPidFile=$W/slurmd.pid
SlurmctldLogFile=$W/slurmctld.log
SlurmdLogFile=$W/slurmd.log
NodeName=$HOST CPUs=$CPUS State=UNKNOWN
PartitionName=debug Nodes=$HOST Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF="$W/slurm.conf"
/usr/sbin/slurmctld -f "$SLURM_CONF" || fail "slurmctld does not start"
/usr/sbin/slurmd -f "$SLURM_CONF" || fail "slurmd does not start"
echo "waiting for the node ..."
ok=0
for _ in $(seq 60); do
    if sinfo -h -N -o %t 2>/dev/null | grep -qE '^(idle|mix|alloc)'; then ok=1; break; fi
    sleep 1
done
[ "$ok" = 1 ] || fail "the node is not idle after 60 s: $(sinfo -h -N -o '%N %t %E' 2>&1)"

# The case II scene with the collector at 2 cm and a short late window (a few seconds).
sed -e 's/collector_distance_m = 0.16/collector_distance_m = 0.02/' -e 's/after_first_hit_s = 0.01/after_first_hit_s = 0.0005/' \
    "$ROOT/experiments/scenes/paper-case-2.toml" >"$W/short.toml"
printf '\n[outputs.impacts]\n' >>"$W/short.toml"
ARGS=(--dt 1e-7 --until 0.0025 --series --print-every 1e-4)
"$BIN" slurm "$W/short.toml" --trajectories 6 --shards 3 --cpus-per-task 1 --out "$W/run" -- "${ARGS[@]}" >/dev/null
grep -q '^#SBATCH --array=0-2$' "$W/run/array.sbatch" || fail "array.sbatch has no --array=0-2"
grep -q '^#SBATCH --cpus-per-task=1$' "$W/run/array.sbatch" || fail "array.sbatch has no --cpus-per-task=1"
out=$(timeout 30 "$W/run/submit.sh") || fail "submit.sh failed: $out"
echo "$out"
array=$(echo "$out" | sed -n 's/^array job \([0-9]*\).*/\1/p')
merge=$(echo "$out" | sed -n 's/.*merge job \([0-9]*\).*/\1/p')
[ -n "$array" ] && [ -n "$merge" ] || fail "no job ids in: $out"
grep -q "afterok" <(scontrol show job "$merge") || fail "the merge job has no afterok dependency"

echo "waiting for jobs $array (array) and $merge (merge) ..."
ok=0
for _ in $(seq 180); do
    if [ -z "$(squeue -h -j "$array,$merge" 2>/dev/null)" ]; then ok=1; break; fi
    sleep 1
done
[ "$ok" = 1 ] || fail "jobs still queued or running after 180 s: $(squeue -j "$array,$merge" 2>&1)"
for j in $(seq 0 2); do
    scontrol show job "${array}_$j" | grep -q 'JobState=COMPLETED' || fail "array task $j did not complete: $(scontrol show job "${array}_$j" | grep -o 'JobState=[A-Z]*')"
done
scontrol show job "$merge" | grep -q 'JobState=COMPLETED' || fail "the merge job did not complete: $(scontrol show job "$merge" | grep -o 'JobState=[A-Z]*')"
[ "$(grep -c 'JobState=COMPLETED' "$W/jobcomp.log")" -ge 4 ] || fail "the jobcomp log has fewer than 4 completed jobs"

"$BIN" --threads 2 ensemble "$W/short.toml" --trajectories 6 "${ARGS[@]}" --out "$W/full" >/dev/null
diff -r -x meta.json "$W/full" "$W/run/merged" >"$W/diff.txt" || fail "merged output differs from the unsharded run: $(head -5 "$W/diff.txt")"
grep -q '"shards"' "$W/run/merged/meta.json" || fail "the merged meta.json lists no shards"
n=$(find "$W/full" -type f ! -name meta.json | wc -l)
echo "PASSED: local Slurm test: the 3-task array and its merge equal the unsharded run ($n files, byte for byte)"
