#!/usr/bin/env bash
# Where a distributed paper run's wall time goes (scripts/run_local.sh, its
# Discovery Server, every process on loopback): medians of N runs of
#   - the script's own share: its start until the server starts (validation
#     with cas_sim --describe-json), the server's start-up, starting the
#     nodes, and from the last node's exit to its own (CAS_RUN_LOCAL_TIMES);
#   - the nodes: first node started to last node ended, the base station's
#     discovery (its start to every peer ready, summary.json) and its run;
#   - the start-up milestones of every node (CAS_DDS_TRACE: main entered,
#     participant enabled, peers found, ready), in ms from the first main.
# Each run is checked byte for byte against cas_sim.
#
#   bench/bench_launcher.sh [BUILD_DIR]        CAS_BENCH_REPS=N (default 9); extra run_local.sh flags in
#                                             CAS_BENCH_FLAGS (e.g. "--discovery simple")
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
build=$(cd "${1:-$here/build}" && pwd)
reps=${CAS_BENCH_REPS:-9}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
export FASTRTPS_DEFAULT_PROFILES_FILE="$here/dds/profiles/loopback.xml"
"$build/apps/cas_sim" --scenario "$here/scenarios/paper.yaml" --out "$tmp/sim" --quiet
for r in $(seq "$reps"); do
  mkdir -p "$tmp/trace$r"
  t0=$(date +%s.%N)
  # shellcheck disable=SC2086
  CAS_RUN_LOCAL_TIMES="$tmp/times" CAS_DDS_TRACE="$tmp/trace$r" "$here/scripts/run_local.sh" "$here/scenarios/paper.yaml" \
    --out "$tmp/dds$r" --domain 64 --build-dir "$build" ${CAS_BENCH_FLAGS:-} >/dev/null
  t1=$(date +%s.%N)
  echo "$t0 $t1" >>"$tmp/e2e"
  for f in metrics.csv trajectories.csv maps.csv scenario.yaml; do
    cmp -s "$tmp/dds$r/$f" "$tmp/sim/$f" || { echo "bench: the distributed run's $f differs from cas_sim's" >&2; exit 1; }
  done
done
python3 - "$tmp" "$reps" <<'PY'
import glob, json, statistics as st, sys
tmp, reps = sys.argv[1], int(sys.argv[2])
med = lambda v: st.median(v) * 1e3
e2e = [float(b) - float(a) for a, b in (l.split() for l in open(tmp + "/e2e"))]
ph = {k: [] for k in ("prelude", "server", "launch", "nodes", "after", "own")}
for line in open(tmp + "/times"):
    r = line.split()
    v = dict(zip(r[0::2], map(float, r[1::2])))
    ph["prelude"].append(v["ds"] - v["start"])
    ph["server"].append(v["ds_ready"] - v["ds"])
    ph["launch"].append(v["nodes"] - v["ds_ready"])
    ph["nodes"].append(v["ended"] - v["nodes"])
    ph["after"].append(v["exit"] - v["ended"])
    ph["own"].append(v["exit"] - v["start"] - (v["ended"] - v["nodes"]))
disc, wall = [], []
for r in range(1, reps + 1):
    s = json.load(open("%s/dds%d/summary.json" % (tmp, r)))
    disc.append(s["discovery_seconds"])
    wall.append(s["wall_seconds"])
print("end to end %.0f ms; the script's own share %.1f ms (prelude %.1f, Discovery Server start-up %.1f, "
      "starting the nodes %.1f, after the last exit %.1f); the nodes %.0f ms (base station: discovery %.0f ms, "
      "wall %.0f ms)" % (med(e2e), med(ph["own"]), med(ph["prelude"]), med(ph["server"]), med(ph["launch"]),
                         med(ph["after"]), med(ph["nodes"]), med(disc), med(wall)))
ups = {}
for r in range(1, reps + 1):
    ev = []
    for p in glob.glob("%s/trace%d/*.trace" % (tmp, r)):
        recs = [l.split() for l in open(p)]
        role = next(({"100": "emulator", "200": "base"}.get(x[2], "robot" + x[2]) for x in recs
                     if x[0].startswith("up_") and x[0] != "up_main"), "?")
        ev += [(int(x[3]), role, x[0][3:]) for x in recs if x[0].startswith("up_")]
    if not ev:
        continue
    t0 = min(t for t, _, _ in ev)
    for t, role, e in ev:
        ups.setdefault(role, {}).setdefault(e, []).append((t - t0) / 1e6)
for role in sorted(ups):
    print("  %-9s" % role + "  ".join("%s %.0f" % (e, st.median(ups[role][e]))
                                      for e in ("main", "enabled", "survey", "found", "ready") if e in ups[role]))
print(json.dumps({"reps": reps, "e2e_ms": round(med(e2e), 1), "own_ms": round(med(ph["own"]), 1),
                  "prelude_ms": round(med(ph["prelude"]), 1), "server_ms": round(med(ph["server"]), 1),
                  "launch_ms": round(med(ph["launch"]), 1), "after_ms": round(med(ph["after"]), 1),
                  "nodes_ms": round(med(ph["nodes"]), 1), "discovery_ms": round(med(disc), 1)}))
PY
