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
study=(--scenario "$here/scenarios/paper.yaml" --runs 6 --steps 40 --strategy comm_aware,lawnmower
       --sweep 'robots.0.start_m=[1,1],[4, 4]' --jobs 2 --quiet)
"$sim" "${study[@]}" --out "$tmp/whole" 2>/dev/null || fail "the uninterrupted study failed"
kills=0
for delay in 0.2 0.5 0.8 1.1; do
  "$sim" "${study[@]}" --out "$tmp/killed" 2>/dev/null &
  pid=$!
  sleep "$delay"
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
[ "$kills" -ge 1 ] || fail "the study ended before any kill: make it longer"
echo "study_kill: PASS ($kills kills, then the same tables)"
