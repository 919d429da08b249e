#!/usr/bin/env bash
# The MCAP recordings (run.mcap) read by the reference reader, @mcap/core from
# npm (installed once into BUILD/npm; skipped, 77, without node and npm or
# when the install fails, e.g. offline):
#   tests/tools/test_mcap.sh BUILD_DIR
# cas_sim's paper and corner_base runs, 64 robots, a study's runs with
# --record-runs, each checked by check_mcap.js (records, CRCs, summary and
# index, the counts per channel and /metrics against metrics.csv); and
# --no-record, a study without --record-runs: no run.mcap.
set -euo pipefail
build=$(cd "$1" && pwd)
src=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
# shellcheck source=mcap_reader.sh
source "$src/tests/tools/mcap_reader.sh"
mcap_reader_install "$build" || exit 77
work=$(mktemp -d "${TMPDIR:-/tmp}/cas_mcap_XXXX")
trap 'rc=$?; if [ $rc -eq 0 ]; then rm -rf "$work"; else echo "test_mcap: FAILED; files kept in $work" >&2; fi' EXIT
fail() { echo "test_mcap: $*" >&2; exit 1; }
sim() { "$build/apps/cas_sim" --quiet "$@"; }

sim --scenario "$src/scenarios/paper.yaml" --out "$work/paper"
mcap_check "$work/paper/run.mcap" --metrics "$work/paper/metrics.csv" --robots 3 >"$work/paper.counts"
echo "paper: $(cat "$work/paper.counts"), $(stat -c %s "$work/paper/run.mcap") bytes"
ls "$work/paper" | grep -q 'run.mcap.part' && fail "a .part file is left"

sim --scenario "$src/scenarios/corner_base.yaml" --seed 3 --steps 40 --strategy lawnmower --out "$work/corner"
mcap_check "$work/corner/run.mcap" --metrics "$work/corner/metrics.csv" >/dev/null

# 64 robots (the loader's maximum) on the paper's workspace, on a ring.
python3 - "$src/scenarios/paper.yaml" "$work/team64.yaml" 64 <<'PY'
import math, re, sys
src, out, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
ring = "".join("  - start_m: [%.2f, %.2f]\n" % (15 + 12 * math.cos(2 * math.pi * i / n), 15 + 12 * math.sin(2 * math.pi * i / n))
               for i in range(n))
open(out, "w").write(re.sub(r"robots:.*?\nmotion:", "robots:\n" + ring + "motion:", open(src).read(), flags=re.S))
PY
sim --scenario "$work/team64.yaml" --steps 30 --out "$work/team64"
mcap_check "$work/team64/run.mcap" --metrics "$work/team64/metrics.csv" --robots 64 >/dev/null
echo "64 robots, 30 steps: $(stat -c %s "$work/team64/run.mcap") bytes"

# The same run twice: the same bytes.
sim --scenario "$src/scenarios/paper.yaml" --out "$work/paper2"
cmp "$work/paper/run.mcap" "$work/paper2/run.mcap" || fail "the same run recorded twice differs"

sim --scenario "$src/scenarios/paper.yaml" --steps 5 --no-record --out "$work/none"
[ ! -e "$work/none/run.mcap" ] && [ ! -e "$work/none/run.mcap.part" ] || fail "--no-record wrote a recording"

# A study: each run's recording with --record-runs, the single run's bytes.
sim --scenario "$src/scenarios/paper.yaml" --runs 2 --steps 20 --strategy comm_aware,lawnmower --record-runs --jobs 2 \
  --out "$work/mc"
n=0
for f in "$work"/mc/runs/*/seed-*/run.mcap; do
  mcap_check "$f" --metrics "$(dirname "$f")/metrics.csv" --robots 3 >/dev/null
  n=$((n + 1))
done
[ "$n" -eq 4 ] || fail "$n recordings in the study, expected 4"
sim --scenario "$src/scenarios/paper.yaml" --steps 20 --seed 2 --strategy lawnmower --out "$work/single"
cmp "$work/single/run.mcap" "$work/mc/runs/lawnmower/seed-2/run.mcap" || fail "a study's recording differs from its single run's"
sim --scenario "$src/scenarios/paper.yaml" --runs 1 --steps 5 --out "$work/mc_plain"
[ -z "$(find "$work/mc_plain" -name 'run.mcap*')" ] || fail "a study without --record-runs wrote recordings"
echo "test_mcap: all recordings read by @mcap/core"
