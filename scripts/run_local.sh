#!/usr/bin/env bash
# Runs a scenario as the distributed system on this machine: the channel
# emulator, the base station and one robot_agent per robot, each its own
# process, over Fast DDS on loopback (dds/profiles/loopback.xml).
#
#   scripts/run_local.sh SCENARIO [--out DIR] [--seed N] [--domain N]
#                        [--build-dir DIR] [--set KEY=VALUE]... [--verbose]
#
# Waits for every process, prints where the results are, exits non-zero if any
# process failed, and leaves no process or shared-memory segment behind (also
# on Ctrl-C). Logs of each process go to DIR/logs/.
set -euo pipefail

usage() { sed -n '2,11p' "$0" | sed 's/^# \{0,1\}//'; }
here=$(cd "$(dirname "$0")/.." && pwd)
[ $# -ge 1 ] || { usage >&2; exit 2; }
case "$1" in -h|--help) usage; exit 0 ;; esac
scenario=$1; shift
out="" seed="" domain="${CAS_DOMAIN:-}" build="${CAS_BUILD_DIR:-$here/build}" verbose=""
sets=()
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out=$2; shift 2 ;;
    --seed) seed=$2; shift 2 ;;
    --domain) domain=$2; shift 2 ;;
    --build-dir) build=$2; shift 2 ;;
    --set) sets+=(--set "$2"); shift 2 ;;
    --verbose) verbose=--verbose; shift ;;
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
[ -n "$out" ] || out="$here/$(field out)"
[ -n "$domain" ] || domain=$(( (RANDOM % 100) + 100 ))
common+=(--domain "$domain" $verbose)
export FASTRTPS_DEFAULT_PROFILES_FILE="${FASTRTPS_DEFAULT_PROFILES_FILE:-$here/dds/profiles/loopback.xml}"

mkdir -p "$out/logs"
pids=()
cleanup() {
  local rc=$?
  trap - EXIT INT TERM
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null || true; done
  "$here/dds/shm_clean.sh" >/dev/null 2>&1 || true
  exit "$rc"
}
trap cleanup EXIT
trap 'echo "run_local.sh: interrupted" >&2; exit 130' INT TERM

"$build/channel_emulator/channel_emulator" "${common[@]}" 2>"$out/logs/channel_emulator.log" &
pids+=($!)
names=(channel_emulator)
"$build/base_station/base_station" "${common[@]}" --out "$out" 2>"$out/logs/base_station.log" &
pids+=($!)
names+=(base_station)
for ((i = 0; i < robots; i++)); do
  "$build/robot_agent/robot_agent" "${common[@]}" --id "$i" 2>"$out/logs/robot_$i.log" &
  pids+=($!)
  names+=("robot_$i")
done

# A progress line on a terminal while the base station runs.
steps=$(field steps)
if [ -t 2 ]; then
  base_pid=${pids[1]}
  while kill -0 "$base_pid" 2>/dev/null; do
    if [ -f "$out/metrics.csv" ]; then
      last=$(tail -n 1 "$out/metrics.csv")
      IFS=, read -r k bound err conn <<<"$last"
      [ "$k" != step ] && printf '\r\033[Kstep %s/%s  connected %s/%s  bound %.4f  error %.4f' \
        "$k" "$steps" "$conn" "$robots" "$bound" "$err" >&2
    fi
    sleep 0.2
  done
  printf '\r\033[K' >&2
fi

failed=0
for idx in "${!pids[@]}"; do
  if ! wait "${pids[$idx]}"; then
    rc=$?
    echo "run_local.sh: ${names[$idx]} failed (exit $rc); see $out/logs/${names[$idx]}.log" >&2
    failed=1
  fi
done
pids=()
if [ "$failed" -ne 0 ]; then exit 1; fi
echo "run_local.sh: $robots robots on DDS domain $domain; results in $out"
