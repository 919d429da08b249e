#!/usr/bin/env bash
# A study on a real Slurm: a one-node cluster on localhost (munged, slurmctld,
# slurmd with private sockets, ports, state and spool folders), the study
# submitted with scripts/slurm/study.sbatch (an array job of shards and a merge
# job with --dependency=afterok), and the merged tables compared with the same
# study run on one machine: aggregate.csv and aggregate.md byte for byte,
# runs.csv but its wall_seconds column, montecarlo.json but wall_seconds, jobs
# and argv. Everything the test starts is stopped on exit, also on failure.
#   tests/tools/slurm_study.sh BUILD_DIR
# Exit 0 passed, 1 failed, 77 skipped (Slurm or munge not installed:
# scripts/install_deps.sh installs them).
set -uo pipefail
build=$(readlink -f "${1:?usage: slurm_study.sh BUILD_DIR}")
here=$(cd "$(dirname "$0")/../.." && pwd)
for exe in munged slurmctld slurmd sbatch squeue sinfo scontrol; do
  command -v "$exe" >/dev/null || { echo "slurm_study: $exe not installed: skipped (scripts/install_deps.sh)"; exit 77; }
done
[ -r /etc/munge/munge.key ] || { echo "slurm_study: no readable /etc/munge/munge.key: skipped"; exit 77; }

tmp=$(mktemp -d "${TMPDIR:-/tmp}/cas_slurm_XXXXXX")
fail() {
  echo "slurm_study: FAIL: $*" >&2
  for f in "$tmp"/slurmctld.log "$tmp"/slurmd.log "$tmp"/out/slurm-*.out; do
    [ -f "$f" ] && { echo "--- $f (last lines)" >&2; tail -n 15 "$f" >&2; }
  done
  exit 1
}
stop() {  # by the pids in the pid files only: slurmd, slurmctld, then munged
  for d in slurmd slurmctld munged; do
    local f="$tmp/$d.pid"
    [ -s "$f" ] || continue
    local pid
    pid=$(cat "$f")
    kill "$pid" 2>/dev/null || continue
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -9 "$pid" 2>/dev/null || true
  done
  rm -rf "$tmp"
}
trap stop EXIT
trap 'exit 130' INT TERM

# Ports of this run's own (two runs of the test do not collide).
base=$(( 20000 + ($$ % 2000) * 4 ))
host=$(hostname -s)
mkdir -p "$tmp/state" "$tmp/spool" "$tmp/out"
munged --socket="$tmp/munge.sock" --pid-file="$tmp/munged.pid" --log-file="$tmp/munged.log" \
  --seed-file="$tmp/munge.seed" --force || fail "munged did not start"
cat >"$tmp/slurm.conf" <<CONF
ClusterName=castest
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$base
SlurmdPort=$((base + 1))
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$tmp/munge.sock
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$tmp/state
SlurmdSpoolDir=$tmp/spool
SlurmctldPidFile=$tmp/slurmctld.pid
SlurmdPidFile=$tmp/slurmd.pid
SlurmctldLogFile=$tmp/slurmctld.log
SlurmdLogFile=$tmp/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
MpiDefault=none
SchedulerType=sched/backfill
NodeName=$host NodeAddr=127.0.0.1 CPUs=$(nproc) State=UNKNOWN
PartitionName=cas Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF=$tmp/slurm.conf
slurmctld -f "$SLURM_CONF" || fail "slurmctld did not start"
slurmd -f "$SLURM_CONF" || fail "slurmd did not start"
for i in $(seq 60); do
  state=$(sinfo -h -N -o %t 2>/dev/null | head -n 1)
  [ "$state" = idle ] && break
  [ "$i" = 60 ] && fail "the node is not idle after 30 s (sinfo: '$state')"
  sleep 0.5
done

study=(--scenario "$here/scenarios/paper.yaml" --runs 3 --steps 10 --strategy comm_aware,lawnmower
       --sweep channel.snr_threshold_db=16,22 --quiet)
export CAS_TOOLS_DIR=/nonexistent  # no figures: the tables are compared
t0=$(date +%s)
submitted=$(CAS_SIM="$build/apps/cas_sim" "$here/scripts/slurm/study.sbatch" 3 "$tmp/out" "${study[@]}") ||
  fail "study.sbatch did not submit: $submitted"
echo "$submitted"
merge=$(sed -E 's/.*merge job ([0-9]+).*/\1/' <<<"$submitted")
[[ "$merge" =~ ^[0-9]+$ ]] || fail "no merge job id in: $submitted"
for i in $(seq 240); do
  state=$(scontrol show job "$merge" 2>/dev/null | sed -nE 's/.*JobState=([A-Z_]+).*/\1/p')
  case "$state" in COMPLETED) break ;; FAILED|CANCELLED|TIMEOUT|NODE_FAIL|OUT_OF_MEMORY) fail "merge job $state" ;; esac
  [ "$i" = 240 ] && fail "the merge job did not complete in 120 s (state '$state')"
  sleep 0.5
done
echo "slurm_study: array and merge done in $(( $(date +%s) - t0 )) s"

"$build/apps/cas_sim" "${study[@]}" --out "$tmp/single" || fail "the single-machine study failed"
for f in aggregate.csv aggregate.md study.json scenario.yaml; do
  cmp "$tmp/single/$f" "$tmp/out/$f" || fail "$f differs between Slurm and one machine"
done
cmp <(sed 's/,[^,]*$//' "$tmp/single/runs.csv") <(sed 's/,[^,]*$//' "$tmp/out/runs.csv") ||
  fail "runs.csv differs (wall_seconds aside)"
python3 - "$tmp/single/montecarlo.json" "$tmp/out/montecarlo.json" <<'PY' || fail "montecarlo.json differs"
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:])
for j in (a, b):
    for k in ("wall_seconds", "jobs", "argv"):
        j.pop(k)
sys.exit(0 if a == b else 1)
PY
[ "$(ls -d "$tmp"/out/shard-* | wc -l)" = 3 ] || fail "expected 3 shard folders"
echo "slurm_study: PASS (3 shards on Slurm, merged = one machine)"
