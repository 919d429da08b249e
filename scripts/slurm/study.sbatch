#!/bin/bash
# A cas_sim study on a Slurm cluster: an array job of K shards, and a merge
# job that starts once every shard has succeeded (--dependency=afterok).
#
#   scripts/slurm/study.sbatch K OUT CAS_SIM_ARGS...
#
# run on the login node, submits both jobs, e.g.
#
#   scripts/slurm/study.sbatch 8 results/snr --scenario scenarios/paper.yaml --runs 50 \
#       --strategy comm_aware,lawnmower --sweep channel.snr_threshold_db=14,18,22
#
# Array task I runs `cas_sim CAS_SIM_ARGS --shard auto/K --out OUT/shard-I
# --jobs $SLURM_CPUS_PER_TASK` (a requeued task runs only the runs it is
# missing); the merge job `cas_sim merge --out OUT OUT/shard-0 ... OUT/shard-<K-1>`
# writes the same tables as the study run on one machine. The study is
# validated before anything is submitted (exit 2 naming what is wrong).
# Environment: CAS_SIM (the program; default cas_sim on PATH, else
# build/apps/cas_sim), CAS_SBATCH_ARGS (more sbatch options for both jobs, e.g.
# "--partition=short --time=2:00:00"; the cores of a task: --cpus-per-task).
# Each job's log: OUT/slurm-<job>_<task>.out and OUT/slurm-<job>-merge.out.
#SBATCH --job-name=cas-study
#SBATCH --cpus-per-task=1
set -euo pipefail

usage() { echo "usage: study.sbatch K OUT CAS_SIM_ARGS... (see the header)" >&2; exit 2; }
[ $# -ge 3 ] || usage
shards=$1 out=$2
shift 2
[[ "$shards" =~ ^[1-9][0-9]*$ ]] || { echo "study.sbatch: K must be a positive integer (got '$shards')" >&2; exit 2; }

case "${CAS_STUDY_ROLE:-submit}" in
  submit)
    cas_sim=${CAS_SIM:-$(command -v cas_sim || echo build/apps/cas_sim)}
    [ -x "$cas_sim" ] || { echo "study.sbatch: $cas_sim is not a program: set CAS_SIM" >&2; exit 2; }
    cas_sim=$(readlink -f "$cas_sim")
    # The whole study is resolved (every point, strategy and key) before any job exists.
    "$cas_sim" "$@" --shard "0/$shards" --describe >/dev/null || exit 2
    mkdir -p "$out"
    # shellcheck disable=SC2086 # CAS_SBATCH_ARGS is a list of options
    array=$(sbatch --parsable ${CAS_SBATCH_ARGS:-} --array="0-$((shards - 1))" --output="$out/slurm-%A_%a.out" \
      --export="ALL,CAS_STUDY_ROLE=shard,CAS_SIM=$cas_sim" "$0" "$shards" "$out" "$@")
    array=${array%%;*}
    # shellcheck disable=SC2086
    merge=$(sbatch --parsable ${CAS_SBATCH_ARGS:-} --job-name=cas-study-merge --dependency="afterok:$array" \
      --kill-on-invalid-dep=yes --output="$out/slurm-%j-merge.out" \
      --export="ALL,CAS_STUDY_ROLE=merge,CAS_SIM=$cas_sim" "$0" "$shards" "$out" "$@")
    merge=${merge%%;*}
    echo "study.sbatch: array job $array ($shards shards), merge job $merge; results in $out"
    ;;
  shard)
    : "${SLURM_ARRAY_TASK_ID:?study.sbatch: a shard runs as a task of the array job}"
    exec "$CAS_SIM" "$@" --shard "auto/$shards" --out "$out/shard-$SLURM_ARRAY_TASK_ID" \
      --jobs "${SLURM_CPUS_PER_TASK:-1}"
    ;;
  merge)
    dirs=()
    for ((i = 0; i < shards; i++)); do dirs+=("$out/shard-$i"); done
    exec "$CAS_SIM" merge --out "$out" "${dirs[@]}"
    ;;
  *) echo "study.sbatch: CAS_STUDY_ROLE must be submit, shard or merge" >&2; exit 2 ;;
esac
