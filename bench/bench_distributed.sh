#!/usr/bin/env bash
# The distributed system's cost, measured in one run on this machine:
#   1. raw Fast DDS round trip of a DecisionMap-sized sample (2 KB) between two
#      processes (dds/bench_pingpong.sh);
#   2. the in-process compute of paper.yaml per step (cas_sim, median of 5);
#   3. the distributed paper run (scripts/run_local.sh, median of 5): wall time
#      from the first process start to the last exit, and the step time.
# Prints one JSON object, with overhead_rtts = (distributed step time -
# in-process step time) / round trip.
#   bench/bench_distributed.sh [BUILD_DIR]
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
build=$(cd "${1:-$here/build}" && pwd)
scenario="$here/scenarios/paper.yaml"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
export FASTRTPS_DEFAULT_PROFILES_FILE="$here/dds/profiles/loopback.xml"

. "$here/bench/lib.sh"  # median, jget, now

rtt_us=$("$here/dds/bench_pingpong.sh" --build-dir "$build" --samples 2000 --size 2048 --domain 190 2>/dev/null |
  python3 -c "import json,sys; print(json.load(sys.stdin)['rtt_median_us'])")

for i in 1 2 3 4 5; do
  "$build/apps/cas_sim" --scenario "$scenario" --out "$tmp/sim$i" >/dev/null
  jget "$tmp/sim$i/summary.json" wall_seconds
done | median >"$tmp/sim_wall"
steps=$(jget "$tmp/sim1/summary.json" steps)

for i in 1 2 3 4 5; do
  t0=$(date +%s.%N)
  "$here/scripts/run_local.sh" "$scenario" --out "$tmp/dds$i" --domain $((191 + i)) --build-dir "$build" >/dev/null
  t1=$(date +%s.%N)
  cmp -s "$tmp/dds$i/trajectories.csv" "$tmp/sim1/trajectories.csv" || { echo "bench: distributed run differs from cas_sim" >&2; exit 1; }
  echo "$t0 $t1 $(jget "$tmp/dds$i/summary.json" step_seconds_median) $(jget "$tmp/dds$i/summary.json" steps_per_second)" >>"$tmp/dds"
done
total_s=$(awk '{print $2 - $1}' "$tmp/dds" | median)
step_s=$(awk '{print $3}' "$tmp/dds" | median)
rate=$(awk '{print $4}' "$tmp/dds" | median)
sim_step_s=$(awk -v w="$(cat "$tmp/sim_wall")" -v n="$steps" 'BEGIN {print w / n}')
python3 - "$rtt_us" "$sim_step_s" "$step_s" "$rate" "$total_s" "$steps" <<'PY'
import json, sys
rtt_us, sim_step, step, rate, total, steps = map(float, sys.argv[1:])
print(json.dumps({
    "pingpong_rtt_median_us": rtt_us,
    "inprocess_step_ms": round(sim_step * 1e3, 4),
    "distributed_step_median_ms": round(step * 1e3, 4),
    "distributed_steps_per_second": round(rate, 1),
    "overhead_rtts_per_step": round((step - sim_step) * 1e6 / rtt_us, 2),
    "distributed_run_wall_s": round(total, 3),
    "steps": int(steps),
}))
PY
