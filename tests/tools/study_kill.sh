#!/usr/bin/env bash
# A study killed from outside (kill -9) at several moments, each time started
# again, ends with the tables of an uninterrupted study: aggregate.csv,
# aggregate.md, study.json and scenario.yaml byte for byte, runs.csv but its
# wall_seconds column.
#   tests/tools/study_kill.sh BUILD_DIR
set -uo pipefail
build=$(readlink -f "${1:?usage: study_kill.sh BUILD_DIR}")
here=$(cd "$(dirname "$0")/../.." && pwd)
sim=$build/apps/cas_sim
tmp=$(mktemp -d "${TMPDIR:-/tmp}/cas_study_kill_XXXXXX")
pid=""
cleanup() { [ -n "$pid" ] && kill -9 "$pid" 2>/dev/null; rm -rf "$tmp"; }
trap cleanup EXIT
fail() { echo "study_kill: FAIL: $*" >&2; exit 1; }
export CAS_TOOLS_DIR=/nonexistent
study=(--scenario "$here/scenarios/paper.yaml" --runs 10 --steps 60 --strategy comm_aware,lawnmower
       --sweep 'robots.0.start_m=[1,1],[4, 4]' --jobs 2 --quiet)
"$sim" "${study[@]}" --out "$tmp/whole" 2>/dev/null || fail "the uninterrupted study failed"
# Each kill lands once a few more runs are complete than at the last one (a
# run's summary.json is its last file): mid-study whatever the machine's
# speed, never a race against the clock.
done_runs() { find "$tmp/killed/runs" -name summary.json 2>/dev/null | wc -l; }
kills=0 target=0
for _ in 1 2 3 4; do
  target=$((target + 6))
  "$sim" "${study[@]}" --out "$tmp/killed" 2>/dev/null &
  pid=$!
  for _ in $(seq 3000); do [ "$(done_runs)" -ge "$target" ] && break; kill -0 "$pid" 2>/dev/null || break; sleep 0.005; done
  if kill -9 "$pid" 2>/dev/null; then kills=$((kills + 1)); fi
  wait "$pid" 2>/dev/null
  pid=""
done
"$sim" "${study[@]}" --out "$tmp/killed" 2>/dev/null || fail "the resumed study failed"
for f in aggregate.csv aggregate.md study.json scenario.yaml; do
  cmp "$tmp/whole/$f" "$tmp/killed/$f" || fail "$f differs after $kills kills"
done
cmp <(sed 's/,[^,]*$//' "$tmp/whole/runs.csv") <(sed 's/,[^,]*$//' "$tmp/killed/runs.csv") ||
  fail "runs.csv differs (wall_seconds aside) after $kills kills"
[ "$kills" -ge 3 ] || fail "only $kills of 4 kills landed before the study ended"
[ "$(done_runs)" -eq 40 ] || fail "$(done_runs) of 40 runs in the resumed study"
echo "study_kill: PASS ($kills kills, then the same tables)"
