#!/usr/bin/env bash
# One command from a fresh Debian 12 machine to results and figures:
# installs what is missing, builds, runs SCENARIO (default scenarios/paper.yaml)
# as the distributed system on this machine (one process per robot, the
# channel emulator and the base station, over Fast DDS on loopback), and draws
# the figures of the paper for it.
#   scripts/run.sh [SCENARIO] [--seed N] [--out DIR] [--set KEY=VALUE]...
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
scenario="$here/scenarios/paper.yaml"
if [ $# -gt 0 ] && [ "${1#-}" = "$1" ]; then scenario=$1; shift; fi
case "${1:-}" in -h|--help) sed -n '2,7p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;; esac
args=("$@")
out=""
for ((i = 0; i < ${#args[@]}; i++)); do [ "${args[$i]}" = --out ] && out=${args[$((i + 1))]:-}; done

"$here/scripts/install_deps.sh"
"$here/scripts/build.sh"
build=${CAS_BUILD_DIR:-$here/build}

sim_args=()
for ((i = 0; i < ${#args[@]}; i++)); do
  case "${args[$i]}" in --seed|--set) sim_args+=("${args[$i]}" "${args[$((i + 1))]}"); i=$((i + 1)) ;; esac
done
desc=$("$build/apps/cas_sim" --scenario "$scenario" "${sim_args[@]+"${sim_args[@]}"}" --describe-json)
[ -n "$out" ] || out="$here/$(sed -E 's/.*"out": "([^"]*)".*/\1/' <<<"$desc")"
steps=$(sed -E 's/.*"steps": ([0-9]+).*/\1/' <<<"$desc")

"$here/scripts/run_local.sh" "$scenario" --out "$out" --build-dir "$build" "${args[@]+"${args[@]}"}" | grep -v '^run_local.sh: .* results in' || true
[ -f "$out/summary.json" ] || { echo "run.sh: the distributed run wrote no summary" >&2; exit 1; }

# The true field (the base station never sees it) and the objective of Fig. 3,
# from cas_sim on the same scenario and seed: the same run, bit for bit.
"$build/apps/cas_channel" field --scenario "$scenario" "${sim_args[@]+"${sim_args[@]}"}" --out "$out/field.csv"
dump_step=$(( steps > 40 ? 40 : (steps > 2 ? steps / 2 : 1) ))
if [ "$steps" -gt 1 ]; then
  tmp=$(mktemp -d)
  "$build/apps/cas_sim" --scenario "$scenario" "${sim_args[@]+"${sim_args[@]}"}" --quiet --no-maps \
    --dump-objective "0:$dump_step" --out "$tmp"
  cmp -s "$tmp/trajectories.csv" "$out/trajectories.csv" ||
    echo "run.sh: warning: cas_sim and the distributed run differ" >&2
  cp "$tmp/objective_0_${dump_step}.csv" "$out/"
  rm -rf "$tmp"
fi
python3 "$here/tools/plot_results.py" "$out"
echo "run.sh: results in $out, figures in $out/figures"
