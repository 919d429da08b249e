#!/usr/bin/env bash
# Runs a scenario as the distributed system on this machine: the channel
# emulator, the base station and one robot_agent per robot, each its own
# process, over Fast DDS on loopback (dds/profiles/loopback.xml).
#
#   scripts/run_local.sh SCENARIO [--out DIR] [--seed N] [--domain N]
#                        [--build-dir DIR] [--set KEY=VALUE]... [--verbose]
#                        [--restart-on-crash [--max-restarts N]]
#                        [-- NODE_FLAGS...]   (passed to every node)
#
# --restart-on-crash: every node checkpoints to DIR/checkpoints, and a node
# killed by a signal is started again with its command line plus --resume
# (at most N times per node, default 3; each restart is logged). Peers
# then wait --peer-grace 10 for a restarted node unless NODE_FLAGS set it.
#
# Ends when its processes end: reports each process's real exit status, exits
# non-zero if any failed, stops the rest when the base station is done, and
# passes SIGINT/SIGTERM on. Leaves no process behind; after an abnormal exit
# it removes the shared-memory files of the run's own processes (never
# another's). Logs of each process go to DIR/logs/.
set -uo pipefail

usage() { sed -n '2,20p' "$0" | sed 's/^# \{0,1\}//'; }
here=$(cd "$(dirname "$0")/.." && pwd)
[ $# -ge 1 ] || { usage >&2; exit 2; }
case "$1" in -h|--help) usage; exit 0 ;; esac
scenario=$1; shift
out="" seed="" domain="${CAS_DOMAIN:-}" build="${CAS_BUILD_DIR:-$here/build}" verbose=""
sets=() node_flags=() restart_on_crash=0 max_restarts=3
need() { [ $# -ge 2 ] || { echo "run_local.sh: $1 needs a value" >&2; exit 2; }; }
while [ $# -gt 0 ]; do
  case "$1" in
    --out) need "$@"; out=$2; shift 2 ;;
    --seed) need "$@"; seed=$2; shift 2 ;;
    --domain) need "$@"; domain=$2; shift 2 ;;
    --build-dir) need "$@"; build=$2; shift 2 ;;
    --set) need "$@"; sets+=(--set "$2"); shift 2 ;;
    --verbose) verbose=--verbose; shift ;;
    --restart-on-crash) restart_on_crash=1; shift ;;
    --max-restarts) need "$@"; max_restarts=$2; shift 2
      [[ "$max_restarts" =~ ^[0-9]+$ ]] || { echo "run_local.sh: --max-restarts takes a number" >&2; exit 2; } ;;
    --) shift; node_flags=("$@"); break ;;
    -h|--help) usage; exit 0 ;;
    *) echo "run_local.sh: unknown argument '$1'" >&2; usage >&2; exit 2 ;;
  esac
done
[ -f "$scenario" ] || { echo "run_local.sh: no scenario file '$scenario'" >&2; exit 2; }
for exe in apps/cas_sim channel_emulator/channel_emulator base_station/base_station robot_agent/robot_agent; do
  [ -x "$build/$exe" ] || { echo "run_local.sh: $build/$exe is missing: build first (scripts/test.sh or cmake --build $build)" >&2; exit 2; }
done

common=(--scenario "$scenario" "${sets[@]}")
[ -n "$seed" ] && common+=(--seed "$seed")
# One JSON line: name, seed, robots, default output folder (validates the scenario too).
desc=$("$build/apps/cas_sim" "${common[@]}" --describe) || exit 2
field() { sed -E "s/.*\"$1\": \"?([^\",}]*)\"?.*/\1/" <<<"$desc"; }
robots=$(field robots)
steps=$(field steps)
[ -n "$out" ] || out="$here/$(field out)"
[ -n "$domain" ] || domain=$(( (RANDOM % 100) + 100 ))
common+=(--domain "$domain" $verbose "${node_flags[@]}")
if [ "$restart_on_crash" -eq 1 ]; then
  common+=(--checkpoint-dir "$out/checkpoints")
  # A restart takes a process start and discovery (about 1 s here, more
  # under load): peers wait 10 s for it unless told otherwise.
  [[ " ${node_flags[*]} " == *" --peer-grace "* ]] || common+=(--peer-grace 10)
fi
export FASTRTPS_DEFAULT_PROFILES_FILE="${FASTRTPS_DEFAULT_PROFILES_FILE:-$here/dds/profiles/loopback.xml}"

mkdir -p "$out/logs" || exit 2
shm_list=$(mktemp "${TMPDIR:-/tmp}/cas_run_shm_XXXXXX")
pids=() names=() status=() cmds=() restarts=()
# The /dev/shm files the run's live processes map or hold open, added to
# $shm_list: after an abnormal exit these, and only these, may be removed.
snapshot_shm() {
  local p
  for p in "${pids[@]}"; do
    [ -r "/proc/$p/maps" ] || continue
    awk '$6 ~ /^\/dev\/shm\/(sem\.)?fastrtps_/ { print $6 }' "/proc/$p/maps" 2>/dev/null
    for fd in /proc/"$p"/fd/*; do readlink "$fd" 2>/dev/null; done | grep '^/dev/shm/\(sem\.\)\{0,1\}fastrtps_'
  done | sort -u >>"$shm_list"
  sort -u -o "$shm_list" "$shm_list"
}
abnormal=0
cleanup() {
  local rc=$? p
  trap - EXIT INT TERM
  for p in "${pids[@]}"; do kill -0 "$p" 2>/dev/null && { abnormal=1; kill -TERM "$p" 2>/dev/null; }; done
  # A node stops within a second of SIGTERM; then it is killed.
  for _ in $(seq 30); do
    alive=0
    for p in "${pids[@]}"; do kill -0 "$p" 2>/dev/null && alive=1; done
    [ "$alive" -eq 0 ] && break
    sleep 0.1
  done
  for p in "${pids[@]}"; do kill -0 "$p" 2>/dev/null && kill -KILL "$p" 2>/dev/null; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null; done
  if [ "$abnormal" -ne 0 ]; then
    "$here/dds/shm_clean.sh" --only "$shm_list" >/dev/null 2>&1 || true
  fi
  rm -f "$shm_list"
  exit "$rc"
}
trap cleanup EXIT
trap 'echo "run_local.sh: interrupted" >&2; exit 130' INT TERM

start() {  # start NAME CMD...
  local name=$1; shift
  "$@" 2>"$out/logs/$name.log" &
  pids+=($!)
  names+=("$name")
  status+=("")
  cmds+=("$(printf '%q ' "$@")")
  restarts+=(0)
}
# restart IDX: the node again, with its command line plus --resume; its log goes on.
restart() {
  local idx=$1
  restarts[$idx]=$((restarts[$idx] + 1))
  echo "run_local.sh: ${names[$idx]} killed by signal $((status[$idx] - 128)); restarting it with --resume" \
       "(restart ${restarts[$idx]} of at most $max_restarts)" >&2
  echo "run_local.sh: restarted with --resume (restart ${restarts[$idx]})" >>"$out/logs/${names[$idx]}.log"
  eval "${cmds[$idx]} --resume" 2>>"$out/logs/${names[$idx]}.log" &
  pids[$idx]=$!
  status[$idx]=""
}
start channel_emulator "$build/channel_emulator/channel_emulator" "${common[@]}"
start base_station "$build/base_station/base_station" "${common[@]}" --out "$out"
for ((i = 0; i < robots; i++)); do
  start "robot_$i" "$build/robot_agent/robot_agent" "${common[@]}" --id "$i"
done

# Reaps the processes that ended (their real exit status), draws a progress
# line on a terminal, and records the run's shared-memory files.
reap() {
  local idx rc st
  for idx in "${!pids[@]}"; do
    [ -z "${status[$idx]}" ] || continue
    # Still running (an exited child stays a zombie, state Z, until waited for).
    st=$(sed 's/.*) //' "/proc/${pids[$idx]}/stat" 2>/dev/null | cut -d' ' -f1)
    [ -n "$st" ] && [ "$st" != Z ] && continue
    wait "${pids[$idx]}"
    rc=$?
    status[$idx]=$rc
    [ "$rc" -gt 128 ] && abnormal=1
    if [ "$rc" -gt 128 ] && [ "$rc" -ne 130 ] && [ "$rc" -ne 143 ] && [ "$restart_on_crash" -eq 1 ] &&
       [ "${restarts[$idx]}" -lt "$max_restarts" ] && [ -z "$base_done_at" ]; then
      restart "$idx"
    fi
  done
}
running() {
  local idx n=0
  for idx in "${!pids[@]}"; do [ -z "${status[$idx]}" ] && n=$((n + 1)); done
  echo "$n"
}
ticks=0
base_done_at=""
while [ "$(running)" -gt 0 ]; do
  sleep 0.05
  ticks=$((ticks + 1))
  # The shared-memory files exist from each participant's start on.
  if [ $((ticks % 10)) -eq 1 ]; then snapshot_shm; fi
  reap
  if [ -t 2 ] && [ -f "$out/metrics.csv" ] && [ -z "${status[1]}" ]; then
    last=$(tail -n 1 "$out/metrics.csv")
    IFS=, read -r k bound err conn _ <<<"$last"
    [ "$k" != step ] && printf '\r\033[Kstep %s/%s  connected %s/%s  bound %.4f  error %.4f' \
      "$k" "$steps" "$conn" "$robots" "$bound" "$err" >&2
  fi
  # Every node gives up on its own when the base station is gone; as a
  # backstop, whoever still runs 60 s after the base station ended is stopped.
  if [ -n "${status[1]}" ] && [ -z "$base_done_at" ]; then base_done_at=$SECONDS; fi
  if [ -n "$base_done_at" ] && [ $((SECONDS - base_done_at)) -gt 60 ]; then
    for idx in "${!pids[@]}"; do
      if [ -z "${status[$idx]}" ]; then
        echo "run_local.sh: ${names[$idx]} still running 60 s after the base station ended: stopping it" >&2
        kill -TERM "${pids[$idx]}" 2>/dev/null
      fi
    done
    base_done_at=$((SECONDS + 1000000))
  fi
done
[ -t 2 ] && printf '\r\033[K' >&2
reap

failed=0
for idx in "${!pids[@]}"; do
  rc=${status[$idx]}
  if [ "$rc" -ne 0 ]; then
    how="exit $rc"
    [ "$rc" -gt 128 ] && how="killed by signal $((rc - 128))"
    echo "run_local.sh: ${names[$idx]} failed ($how); see $out/logs/${names[$idx]}.log" >&2
    failed=1
  fi
done
if [ "$failed" -ne 0 ]; then exit 1; fi
# Each node removed its checkpoint when the run ended normally.
[ "$restart_on_crash" -eq 1 ] && rmdir "$out/checkpoints" 2>/dev/null
echo "run_local.sh: $robots robots on DDS domain $domain; results in $out"
