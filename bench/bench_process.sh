#!/usr/bin/env bash
# The whole cas_sim process on a scenario, as a user's shell meets it: spawn,
# dynamic linking, the scenario load, the field, the run, the outputs and
# their fsyncs, exit. Medians of N runs (each into a fresh folder); with a
# second build folder, both builds interleaved run by run (the machine's speed
# drifts: compare in one session), their outputs compared with cmp (every
# file but summary.json, whose wall_seconds and version differ), and the
# ratio of the medians.
#
#   bench/bench_process.sh [BUILD_DIR [BASE_BUILD_DIR]]
#   CAS_BENCH_REPS=N (default 21), CAS_BENCH_SCENARIO=FILE (default scenarios/paper.yaml),
#   CAS_BENCH_ARGS="--set channel.snr_threshold_db=6" (more cas_sim flags, split at spaces)
#
# Prints one line per build (wall median, quartiles, CPU median) and one JSON
# line.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
build=$(cd "${1:-$here/build}" && pwd)
base=""
[ $# -lt 2 ] || base=$(cd "$2" && pwd)
reps=${CAS_BENCH_REPS:-21}
scenario=${CAS_BENCH_SCENARIO:-$here/scenarios/paper.yaml}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
python3 - "$reps" "$scenario" "$tmp" "$build" $base <<'PY'
import filecmp, json, os, resource, shutil, statistics, subprocess, sys, time
reps, scenario, tmp, builds = int(sys.argv[1]), sys.argv[2], sys.argv[3], sys.argv[4:]
wall = {b: [] for b in builds}
cpu = {b: [] for b in builds}
for r in range(reps):
    for b in builds:
        out = os.path.join(tmp, "out%d" % builds.index(b))
        shutil.rmtree(out, ignore_errors=True)
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run([b + "/apps/cas_sim", "--scenario", scenario, "--out", out, "--quiet"] +
                       os.environ.get("CAS_BENCH_ARGS", "").split(), check=True,
                       stdout=subprocess.DEVNULL)
        wall[b].append(time.perf_counter() - t0)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu[b].append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
same = None
if len(builds) == 2:
    a, b = (os.path.join(tmp, "out%d" % i) for i in (0, 1))
    names = sorted(set(os.listdir(a)) | set(os.listdir(b)))
    same = all(n in os.listdir(a) and n in os.listdir(b) and filecmp.cmp(os.path.join(a, n), os.path.join(b, n), False)
               for n in names if n != "summary.json")
q = lambda v, f: sorted(v)[int(f * (len(v) - 1))]
res = {"scenario": os.path.basename(scenario), "reps": reps}
for i, b in enumerate(builds):
    m, c = statistics.median(wall[b]), statistics.median(cpu[b])
    print("%s: whole process %.1f ms median (quartiles %.1f-%.1f), CPU %.1f ms" %
          (b, m * 1e3, q(wall[b], 0.25) * 1e3, q(wall[b], 0.75) * 1e3, c * 1e3))
    res["wall_ms" if i == 0 else "base_wall_ms"] = round(m * 1e3, 2)
    res["cpu_ms" if i == 0 else "base_cpu_ms"] = round(c * 1e3, 2)
if len(builds) == 2:
    res["ratio"] = round(res["base_wall_ms"] / res["wall_ms"], 2)
    res["outputs_identical"] = same
    print("ratio base/new %.2f; outputs identical (all but summary.json): %s" % (res["ratio"], same))
print(json.dumps(res))
PY
