#!/usr/bin/env bash
# The distributed system against cas_sim at several team sizes, in one run on
# this machine (the paper geometry: 30 m square, base station in the centre,
# the robots on a ring of radius 12 m; 3 robots = scenarios/paper.yaml):
#
#   bench/bench_teams.sh [BUILD_DIR] [SIZES...]     default sizes: 3 8 16 32 64
#   CAS_BENCH_REPS=N (default 3): repetitions per size; medians are reported
#   CAS_BENCH_DISCOVERY=server|simple (default server): run_local.sh --discovery
#
# Per size: cas_sim's whole process (wall), the distributed run end to end
# (scripts/run_local.sh: first process start to last exit, every process on
# loopback), its discovery (base station start to all nodes ready), its
# median step (command -> every outcome in) and the CPU time of all its
# processes; the distributed results are checked byte for byte against
# cas_sim's. Prints a Markdown table, then one JSON line per size.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
build=$(cd "${1:-$here/build}" && pwd)
shift || true
sizes=("$@")
[ ${#sizes[@]} -gt 0 ] || sizes=(3 8 16 32 64)
reps=${CAS_BENCH_REPS:-3}
discovery=${CAS_BENCH_DISCOVERY:-server}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
export FASTRTPS_DEFAULT_PROFILES_FILE="$here/dds/profiles/loopback.xml"

. "$here/bench/lib.sh"  # median, jget, now

echo "| robots | cas_sim (s) | distributed end to end (s) | discovery (s) | step, distributed (ms) | step, cas_sim (ms) | CPU, all processes (s) | target |"
echo "|---|---|---|---|---|---|---|---|"
for n in "${sizes[@]}"; do
  sc="$tmp/team$n.yaml"
  if [ "$n" -eq 3 ]; then
    cp "$here/scenarios/paper.yaml" "$sc"
  else
    python3 - "$here/scenarios/paper.yaml" "$sc" "$n" <<'PY'
import math, re, sys
src, out, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
ring = "".join("  - start_m: [%.2f, %.2f]\n" % (15 + 12 * math.cos(2 * math.pi * i / n), 15 + 12 * math.sin(2 * math.pi * i / n))
               for i in range(n))
open(out, "w").write(re.sub(r"robots:.*?\nmotion:", "robots:\n" + ring + "motion:", open(src).read(), flags=re.S))
PY
  fi
  : >"$tmp/sim" ; : >"$tmp/dds"
  for r in $(seq "$reps"); do
    t0=$(now)
    "$build/apps/cas_sim" --scenario "$sc" --out "$tmp/sim$n" >/dev/null
    t1=$(now)
    echo "$t0 $t1 $(jget "$tmp/sim$n/summary.json" wall_seconds)" >>"$tmp/sim"
  done
  for r in $(seq "$reps"); do
    out="$tmp/dds$n-$r"
    t0=$(now)
    /usr/bin/time -f "%U %S" -o "$tmp/cpu" "$here/scripts/run_local.sh" "$sc" --out "$out" --domain $((60 + r)) \
      --build-dir "$build" --discovery "$discovery" >/dev/null 2>"$tmp/err" || { cat "$tmp/err" >&2; echo "bench: the $n-robot run failed" >&2; exit 1; }
    t1=$(now)
    cmp -s "$out/trajectories.csv" "$tmp/sim$n/trajectories.csv" && cmp -s "$out/metrics.csv" "$tmp/sim$n/metrics.csv" ||
      { echo "bench: the distributed $n-robot run differs from cas_sim" >&2; exit 1; }
    [ "$(jget "$out/summary.json" lost_robots)" = "[]" ] || { echo "bench: robots lost at $n" >&2; exit 1; }
    echo "$t0 $t1 $(jget "$out/summary.json" discovery_seconds) $(jget "$out/summary.json" step_seconds_median) $(awk '{print $1 + $2}' "$tmp/cpu")" >>"$tmp/dds"
    rm -rf "$out"
  done
  steps=$(jget "$tmp/sim$n/summary.json" steps)
  sim_s=$(awk '{print $2 - $1}' "$tmp/sim" | median)
  sim_step_ms=$(awk -v n="$steps" '{print $3 / n * 1000}' "$tmp/sim" | median)
  e2e_s=$(awk '{print $2 - $1}' "$tmp/dds" | median)
  disc_s=$(awk '{print $3}' "$tmp/dds" | median)
  step_ms=$(awk '{print $4 * 1000}' "$tmp/dds" | median)
  cpu_s=$(awk '{print $5}' "$tmp/dds" | median)
  python3 - "$n" "$sim_s" "$e2e_s" "$disc_s" "$step_ms" "$sim_step_ms" "$cpu_s" "$reps" <<'PY'
import json, sys
n = int(sys.argv[1]); sim, e2e, disc, step, sim_step, cpu = map(float, sys.argv[2:8]); reps = int(sys.argv[8])
target = ""
if n == 3: target = "end to end <= 0.6 s: " + ("met" if e2e <= 0.6 else "missed")
if n == 32:
    t = 5 * sim + 3
    target = "<= 5 x cas_sim + 3 s = %.1f s: %s" % (t, "met" if e2e <= t else "missed")
print("| %d | %.2f | %.2f | %.2f | %.2f | %.2f | %.1f | %s |" % (n, sim, e2e, disc, step, sim_step, cpu, target))
json.dump({"robots": n, "reps": reps, "cas_sim_s": round(sim, 3), "distributed_s": round(e2e, 3),
           "discovery_s": round(disc, 3), "step_ms": round(step, 3), "cas_sim_step_ms": round(sim_step, 3),
           "cpu_s": round(cpu, 2)}, sys.stderr)
sys.stderr.write("\n")
PY
done
