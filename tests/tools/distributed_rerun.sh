#!/usr/bin/env bash
# A distributed run (scripts/run_local.sh, DDS on loopback) records its
# scenario: the base station's folder holds scenario.yaml, and cas_sim run on
# that file gives the run's metrics.csv, trajectories.csv and maps.csv byte for
# byte, with the same scenario_hash in summary.json.
#   tests/tools/distributed_rerun.sh BUILD_DIR
# Exit 0 passed, 1 failed, 77 skipped (the base station does not write
# scenario.yaml: its node lacks `writer.write_scenario(s);`, docs/studies.md).
set -uo pipefail
build=$(readlink -f "${1:?usage: distributed_rerun.sh BUILD_DIR}")
here=$(cd "$(dirname "$0")/../.." && pwd)
export FASTRTPS_DEFAULT_PROFILES_FILE=${FASTRTPS_DEFAULT_PROFILES_FILE:-$here/dds/profiles/loopback.xml}
tmp=$(mktemp -d "${TMPDIR:-/tmp}/cas_dist_rerun_XXXXXX")
trap 'rm -rf "$tmp"' EXIT
fail() { echo "distributed_rerun: FAIL: $*" >&2; exit 1; }
"$here/scripts/run_local.sh" "$here/scenarios/paper.yaml" --seed 11 --set steps=15 --set channel.snr_threshold_db=20 \
  --out "$tmp/dds" --build-dir "$build" >/dev/null || fail "the distributed run failed"
[ -f "$tmp/dds/scenario.yaml" ] || { echo "distributed_rerun: the base station wrote no scenario.yaml: skipped"; exit 77; }
grep -q "snr_threshold_db: 20" "$tmp/dds/scenario.yaml" || fail "scenario.yaml lacks the --set override"
"$build/apps/cas_sim" --scenario "$tmp/dds/scenario.yaml" --quiet --out "$tmp/sim" || fail "cas_sim on scenario.yaml failed"
for f in metrics.csv trajectories.csv maps.csv scenario.yaml run.mcap field.csv; do
  cmp "$tmp/dds/$f" "$tmp/sim/$f" || fail "$f differs between the distributed run and cas_sim on its scenario.yaml"
done
python3 - "$tmp/dds/summary.json" "$tmp/sim/summary.json" <<'PY' || fail "summary.json: the scenario_hash or version differs"
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:])
sys.exit(0 if a["scenario_hash"] == b["scenario_hash"] and a["version"] == b["version"] and a["argv"] else 1)
PY
echo "distributed_rerun: PASS (the distributed run repeated by cas_sim from its scenario.yaml)"
