#!/usr/bin/env bash
# Shared by the end-to-end scripts (sourced, not run): the work folder, the
# cleanup of every process a case started, and small helpers. Expects
# $1 = BUILD_DIR, $2 = CASE; defines $build, $case_name, $src, $work.
set -euo pipefail
build=$(cd "$1" && pwd)
case_name=$2
src=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
# CAS_E2E_PROFILES: another loopback-only profile file to run the cases with.
export FASTRTPS_DEFAULT_PROFILES_FILE="${CAS_E2E_PROFILES:-$src/dds/profiles/loopback.xml}"
work=$(mktemp -d "${TMPDIR:-/tmp}/cas_e2e_${case_name}_XXXX")
pids=()
# The /dev/shm files before the case: a case must leave none of its own.
ls /dev/shm >"$work/.shm_before" 2>/dev/null || true
cleanup() {
  local rc=$?
  for p in "${pids[@]+"${pids[@]}"}"; do kill -9 "$p" 2>/dev/null || true; done
  for p in "${pids[@]+"${pids[@]}"}"; do wait "$p" 2>/dev/null || true; done
  # Only what this case left: other tests may be creating segments right now.
  "$src/dds/shm_clean.sh" --new-since "$work/.shm_before" >/dev/null 2>&1 || true
  if [ "$rc" -eq 0 ]; then rm -rf "$work"; else echo "e2e $case_name: FAILED (rc $rc); files kept in $work" >&2; fi
}
trap cleanup EXIT

fail() { echo "e2e $case_name: $*" >&2; exit 1; }
sim() { "$build/apps/cas_sim" "$@" >/dev/null; }
same() {  # same DIR_A DIR_B: metrics.csv, trajectories.csv and, where either has one, run.mcap and field.csv byte-identical
  cmp "$1/metrics.csv" "$2/metrics.csv" || fail "metrics.csv differs: $1 vs $2"
  cmp "$1/trajectories.csv" "$2/trajectories.csv" || fail "trajectories.csv differs: $1 vs $2"
  local f
  for f in run.mcap field.csv; do
    if [ -e "$1/$f" ] || [ -e "$2/$f" ]; then cmp "$1/$f" "$2/$f" || fail "$f differs: $1 vs $2"; fi
  done
  [ ! -e "$2/run.mcap.part" ] || fail "run.mcap.part left in $2"
}
json() { python3 -c "import json,sys; print(json.load(open(sys.argv[1]))$2)" "$1"; }
start() {  # start NAME CMD...: background process, log in $work/NAME.log
  local name=$1; shift
  "$@" 2>"$work/$name.log" >/dev/null &
  pids+=($!)
  eval "pid_$name=$!"
}
wait_pid() {  # wait_pid NAME: sets $rc to its exit status (in this shell: wait needs it)
  local v="pid_$1"
  rc=0
  wait "${!v}" || rc=$?
}
emu() { start emulator "$build/channel_emulator/channel_emulator" --scenario "$1" --domain "$2" "${@:3}"; }
base() { start base "$build/base_station/base_station" --scenario "$1" --domain "$2" --out "$3" "${@:4}"; }
robot() { start "robot_$3" "$build/robot_agent/robot_agent" --scenario "$1" --domain "$2" --id "$3" "${@:4}"; }
all_ok() {
  for n in "$@"; do
    wait_pid "$n"
    [ "$rc" -eq 0 ] || { cat "$work/$n.log" >&2; fail "$n exited with $rc"; }
  done
}
# clean_logs FILE...: no Fast DDS warning or error and no node error in a
# run that should have been clean. One Fast DDS 2.9 warning is not a loss:
# "Buffer is being invalidated, segment_size may be insufficient" is logged
# whenever a shared-memory buffer still queued in a port is recycled, e.g. the
# discovery announcements sent to the ports of participant ids nobody uses
# (eProsima/Fast-DDS#6206); real overflows show up as "overflows_count" at
# segment close, and lost or refused samples as node errors. Nor is
# "INCOMPATIBLE QOS ... Different Partitions": that is two runs on one
# domain not matching each other, as they must not. Nor are "No Reader
# accepts this message" and "Data received when NO readers are listening"
# in a node's log after the node logged that it ended the run: samples or
# heartbeats (a final command sent again, a writer's repair) that reach its
# readers as it shuts them down; nothing it still needed can be in them.
clean_logs() {
  local bad f
  bad=$(for f in "$@"; do
          sed 's/\x1b\[[0-9;]*m//g' "$f" |
            awk '/run finished|steps in .* results in|the run is over/ { ended = 1 }
                 ended && /No Reader accepts this message|Data received when NO readers are listening/ { next }
                 { print }'
        done | grep -E '(Warning|Error)\]| error: ' |
        grep -v -e 'Buffer is being invalidated, segment_size may be insufficient' \
                -e 'INCOMPATIBLE QOS (topic: [a-z0-9_]*): Different Partitions' || true)
  [ -z "$bad" ] || fail "warnings or errors in the logs: $(head -n 5 <<<"$bad")"
}
# no_leftovers: no process of the case's domain(s) and no shared memory left:
# no Fast DDS file in /dev/shm that is new since the case began and that no
# live process uses (those of tests running elsewhere at the same time are
# in use, so they do not count).
no_leftovers() {
  local d
  for d in "$@"; do
    if pgrep -f -- "--domain $d( |$)" >/dev/null; then fail "processes left on domain $d: $(pgrep -fa -- "--domain $d( |$)")"; fi
  done
  local left
  left=$("$src/dds/shm_clean.sh" --new-since "$work/.shm_before" --list)
  [ -z "$left" ] || fail "$(wc -l <<<"$left") shared-memory files left in /dev/shm: $(head -n 3 <<<"$left" | tr '\n' ' ')"
}
# team FILE N: the paper scenario with N robots on a ring of
# radius 12 m around the base station (outside the ~8 m connected radius).
team() {
  python3 - "$src/scenarios/paper.yaml" "$@" <<'PY'
import math, re, sys
src, out, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
text = open(src).read()
ring = "".join("  - start_m: [%.2f, %.2f]\n" % (15 + 12 * math.cos(2 * math.pi * i / n), 15 + 12 * math.sin(2 * math.pi * i / n))
               for i in range(n))
text = re.sub(r"robots:.*?\nmotion:", "robots:\n" + ring + "motion:", text, flags=re.S)
open(out, "w").write(text)
PY
}
