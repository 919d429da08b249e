#!/usr/bin/env bash
# Test of scripts/run_local.sh's command line (issue 20, part 5): SCENARIO and
# the flags in any order, --strategy, and errors that name the flag the user
# typed (no "[cas_sim]" prefix, no "--set planner.strategy" for --strategy).
#   tests/tools/test_run_local.sh BUILD_DIR
# Runs no DDS: the three node programs are stand-ins in a temporary build
# folder that record their command lines and exit 0; apps/cas_sim is the real
# one (run_local.sh validates with cas_sim --describe). A second or two.
# Exit 0 on success, 1 on failure, 77 (skip) without BUILD_DIR/apps/cas_sim
# or without bash 5.1.
set -uo pipefail

if [ $# -ne 1 ]; then
  echo "usage: $0 BUILD_DIR" >&2
  exit 1
fi
build=$(cd "$1" && pwd)
root=$(cd "$(dirname "$0")/../.." && pwd)
run_local="$root/scripts/run_local.sh"
paper="$root/scenarios/paper.yaml"
[ -x "$build/apps/cas_sim" ] || { echo "SKIP: $build/apps/cas_sim is not built"; exit 77; }
{ [ "${BASH_VERSINFO[0]}" -gt 5 ] || { [ "${BASH_VERSINFO[0]}" -eq 5 ] && [ "${BASH_VERSINFO[1]}" -ge 1 ]; }; } ||
  { echo "SKIP: run_local.sh needs bash 5.1"; exit 77; }

tmp=$(mktemp -d "${TMPDIR:-/tmp}/test_run_local.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
unset CAS_DOMAIN CAS_BUILD_DIR CAS_DISCOVERY_SERVER

# The stand-in build folder: real cas_sim, recording nodes.
fake="$tmp/build"
mkdir -p "$fake/apps" "$fake/channel_emulator" "$fake/base_station" "$fake/robot_agent"
ln -s "$build/apps/cas_sim" "$fake/apps/cas_sim"
for exe in channel_emulator/channel_emulator base_station/base_station robot_agent/robot_agent; do
  printf '#!/bin/sh\necho "$(basename "$0") $*" >>"%s/calls.log"\n' "$tmp" >"$fake/$exe"
  chmod +x "$fake/$exe"
done

failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
pass() { echo "ok: $*"; }

# run NAME EXPECTED_STATUS ARGS...: run_local.sh ARGS, output in $tmp/NAME.{out,err},
# the nodes' command lines in $tmp/NAME.calls.
run() {
  local name=$1 want=$2 rc
  shift 2
  rm -f "$tmp/calls.log"
  "$run_local" "$@" >"$tmp/$name.out" 2>"$tmp/$name.err" </dev/null
  rc=$?
  mv "$tmp/calls.log" "$tmp/$name.calls" 2>/dev/null || : >"$tmp/$name.calls"
  if [ "$rc" -ne "$want" ]; then
    fail "$name: exit status $rc, expected $want"
    sed 's/^/    /' "$tmp/$name.err"
    return 1
  fi
  return 0
}
# has NAME FILE TEXT: FILE ($tmp/NAME.FILE) holds TEXT (a fixed string).
has() { grep -qF -- "$3" "$tmp/$1.$2" || { fail "$1: no '$3' in $2:"; sed 's/^/    /' "$tmp/$1.$2"; }; }
lacks() { ! grep -qF -- "$3" "$tmp/$1.$2" || { fail "$1: '$3' in $2:"; sed 's/^/    /' "$tmp/$1.$2"; }; }
# nodes NAME N: N node command lines (the emulator, the base station, the robots).
nodes() {
  local n
  n=$(wc -l <"$tmp/$1.calls")
  [ "$n" -eq "$2" ] || fail "$1: $n nodes started, expected $2"
}

# --- Flags in any order ----------------------------------------------------
run domain_first 0 --domain 152 "$paper" --build-dir "$fake" --discovery simple --out "$tmp/o1" &&
  { nodes domain_first 5; has domain_first calls "--domain 152"; has domain_first out "DDS domain 152"
    has domain_first calls "--out $tmp/o1"; pass "--domain 152 SCENARIO"; }
run scenario_between 0 --build-dir "$fake" --seed 7 "$paper" --out "$tmp/o2" --discovery simple --domain 153 &&
  { nodes scenario_between 5; has scenario_between calls "--seed 7"; has scenario_between calls "--domain 153"
    pass "SCENARIO between the flags"; }
run scenario_last 0 --build-dir "$fake" --discovery simple --out "$tmp/o3" --domain 154 "$paper" -- --stall-timeout 9 &&
  { nodes scenario_last 5; has scenario_last calls "--stall-timeout 9"; pass "SCENARIO last, then NODE_FLAGS"; }
run scenario_first 0 "$paper" --domain 155 --build-dir "$fake" --discovery simple --out "$tmp/o4" &&
  { nodes scenario_first 5; has scenario_first calls "--domain 155"; pass "SCENARIO first (as before)"; }

# --- --strategy: the nodes get the keys it sets ----------------------------
run strategy 0 --strategy horizon "$paper" --domain 156 --build-dir "$fake" --discovery simple --out "$tmp/o5" &&
  { nodes strategy 5; has strategy calls "--set planner.strategy=horizon"; pass "--strategy horizon"; }
run strategy_variant 0 "$paper" --strategy horizon:steps=2 --domain 157 --build-dir "$fake" --discovery simple \
  --out "$tmp/o6" &&
  { has strategy_variant calls "--set planner.horizon.steps=2 --set planner.strategy=horizon"
    pass "--strategy NAME:KEY=VALUE"; }

# --- Errors name the flag ----------------------------------------------------
# expect_error NAME TEXT ARGS...: exit 2, TEXT in the message, which is
# run_local.sh's own, no node started, no results folder.
expect_error() {
  local name=$1 text=$2
  shift 2
  run "$name" 2 "$@" --build-dir "$fake" --discovery simple --out "$tmp/bad_$name" || return
  has "$name" err "$text"
  lacks "$name" err "[cas_sim]"
  [ "$(head -n 1 "$tmp/$name.err" | cut -c1-14)" = "run_local.sh: " ] ||
    fail "$name: the first line is not run_local.sh's: $(head -n 1 "$tmp/$name.err")"
  nodes "$name" 0
  [ ! -e "$tmp/bad_$name" ] || fail "$name: a results folder was made"
  pass "$name: $(head -n 1 "$tmp/$name.err")"
}
expect_error strategy_typo "run_local.sh: --strategy lawnmover: key 'planner.strategy': unknown strategy 'lawnmover'" \
  "$paper" --strategy lawnmover
lacks strategy_typo err "--set planner.strategy"
expect_error strategy_key "run_local.sh: --strategy horizon:nosuchkey=1:" "$paper" --strategy horizon:nosuchkey=1
expect_error strategy_list "run_local.sh: --strategy comm_aware,lawnmower: one strategy per run" \
  "$paper" --strategy comm_aware,lawnmower
expect_error bad_seed "run_local.sh: --seed abc: expected an integer" --seed abc "$paper"
expect_error bad_set "run_local.sh: --set steps: key 'steps': must be at least 1" "$paper" --set steps=0
expect_error bad_set_key "run_local.sh: --set nosuchkey" --set nosuchkey=1 "$paper"
expect_error bad_domain "run_local.sh: --domain: DDS domain '999' is not an id in 0..232" --domain 999 "$paper"
expect_error domain_not_number "run_local.sh: --domain: DDS domain 'x' is not an id" "$paper" --domain x
expect_error domain_no_value "run_local.sh: --domain needs a value" "$paper" --domain
expect_error out_then_flag "run_local.sh: --out needs a value" "$paper" --out --seed 3
expect_error unknown_flag "run_local.sh: unknown flag '--domian'" --domian 152 "$paper"
expect_error two_scenarios "run_local.sh: unknown argument '152'" "$paper" 152
expect_error no_scenario "run_local.sh: no scenario given" --domain 152
expect_error missing_scenario "run_local.sh: no scenario file '$tmp/none.yaml'" --domain 152 "$tmp/none.yaml"
rc=0; CAS_DOMAIN=500 "$run_local" "$paper" --build-dir "$fake" --discovery simple --out "$tmp/bad_env" \
  >/dev/null 2>"$tmp/env.err" || rc=$?
{ [ "$rc" -eq 2 ] && grep -qF "run_local.sh: CAS_DOMAIN: DDS domain '500'" "$tmp/env.err"; } &&
  pass "a bad \$CAS_DOMAIN is named" || fail "CAS_DOMAIN=500: exit $rc, $(cat "$tmp/env.err")"

# --- Help, anywhere ------------------------------------------------------------
run help 0 --domain 152 --help && { has help out "scripts/run_local.sh SCENARIO"; has help out "--strategy NAME"
  pass "--help after a flag"; }

if [ "$failures" -ne 0 ]; then
  echo "test_run_local: $failures failure(s)"
  exit 1
fi
echo "test_run_local: ok"
