#!/usr/bin/env bash
# The cost of DDS-Security: the paper scenario as the distributed system on
# this machine, plain and with --secure, alternately (so that a change in the
# machine's load hits both alike), every run on loopback:
#
#   bench/bench_security.sh [BUILD_DIR] [SCENARIO]
#   CAS_BENCH_REPS=N (default 3): runs of each kind; medians are reported
#
# Per kind: steps per second (the base station's steps_per_second: the
# lockstep only), discovery (base station start to every node ready), end to
# end (scripts/run_local.sh, first start to last exit; --secure includes
# making the PKI). Every run is checked byte for byte against cas_sim.
# Domains 30 and 31. Prints a Markdown table, then one JSON line.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
build=$(cd "${1:-$here/build}" && pwd)
scenario=${2:-$here/scenarios/paper.yaml}
reps=${CAS_BENCH_REPS:-3}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
export FASTRTPS_DEFAULT_PROFILES_FILE="$here/dds/profiles/loopback.xml"

. "$here/bench/lib.sh"  # median, jget, now

"$build/apps/cas_sim" --scenario "$scenario" --out "$tmp/sim" >/dev/null
: >"$tmp/plain"; : >"$tmp/secure"
for r in $(seq "$reps"); do
  for kind in plain secure; do
    out="$tmp/$kind-$r" flags=() domain=30
    [ "$kind" = plain ] || { flags=(--secure); domain=31; }
    t0=$(now)
    "$here/scripts/run_local.sh" "$scenario" --out "$out" --domain $domain "${flags[@]}" --build-dir "$build" \
      >/dev/null 2>"$tmp/err" || { cat "$tmp/err" >&2; echo "bench: a $kind run failed" >&2; exit 1; }
    t1=$(now)
    cmp -s "$out/trajectories.csv" "$tmp/sim/trajectories.csv" && cmp -s "$out/metrics.csv" "$tmp/sim/metrics.csv" ||
      { echo "bench: a $kind run differs from cas_sim" >&2; exit 1; }
    echo "$(jget "$out/summary.json" steps_per_second) $(jget "$out/summary.json" discovery_seconds) $t0 $t1" >>"$tmp/$kind"
    rm -rf "$out"
  done
done
echo "| $reps runs each, medians | steps/s | discovery (s) | end to end (s) |"
echo "|---|---|---|---|"
json="{\"reps\": $reps"
for kind in plain secure; do
  rate=$(awk '{print $1}' "$tmp/$kind" | median)
  disc=$(awk '{print $2}' "$tmp/$kind" | median)
  e2e=$(awk '{print $4 - $3}' "$tmp/$kind" | median)
  printf '| %s | %.0f | %.2f | %.2f |\n' "$kind" "$rate" "$disc" "$e2e"
  json+=$(printf ', "%s": {"steps_per_second": %.1f, "discovery_seconds": %.3f, "end_to_end_seconds": %.3f}' "$kind" "$rate" "$disc" "$e2e")
done
echo "$json}"
