#!/usr/bin/env bash
# The cas CMake package (docs/package.md), from the outside:
#   tests/package/package_test.sh BUILD_DIR
# installs BUILD_DIR into a temporary prefix (then moves it, so nothing may
# depend on where it was installed), checks that no source or build path is
# compiled into an installed program, builds the ten-line consumer project
# (tests/package/consumer) against it with find_package(cas) and runs it,
# and runs the installed programs away from the source tree: cas_sim on an
# installed scenario (its results byte for byte the build tree's), and
# robot_agent with no profile given, which must read the prefix's
# share/cas/profiles/loopback.xml and no file of the source or build tree.
# The prefix is removed on every exit.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
src=$(cd "$here/../.." && pwd)
build=$(cd "$1" && pwd)
tmp=$(mktemp -d "${TMPDIR:-/tmp}/cas_package_XXXX")
trap 'rm -rf "$tmp"' EXIT
fail() { echo "package: $*" >&2; exit 1; }
cache() { sed -n "s/^$1:[A-Z]*=//p" "$build/CMakeCache.txt"; }

# --- install, and move the prefix -----------------------------------------------
cmake --install "$build" --prefix "$tmp/staged" >"$tmp/install.log" 2>&1 || { cat "$tmp/install.log" >&2; fail "install failed"; }
mv "$tmp/staged" "$tmp/prefix"
prefix=$tmp/prefix
config=$(find "$prefix" -name casConfig.cmake)
[ -n "$config" ] || fail "no casConfig.cmake under the prefix"
for f in "$(dirname "$config")/casConfigVersion.cmake" "$(dirname "$config")/casTargets.cmake" \
         include/cas/config.hpp include/cas/simulation.hpp share/cas/profiles/loopback.xml \
         share/cas/scenarios/paper.yaml share/cas/tools/plot_montecarlo.py bin/cas_sim bin/cas_channel; do
  case $f in /*) ;; *) f=$prefix/$f ;; esac
  [ -e "$f" ] || fail "not installed: ${f#"$prefix"/}"
done
dds=$(cache CAS_BUILD_DDS)
if [ "$dds" = ON ]; then
  for f in bin/robot_agent bin/channel_emulator bin/base_station include/cas_dds/participant.hpp include/cas_idl/cas.h; do
    [ -e "$prefix/$f" ] || fail "not installed: $f"
  done
fi

# --- nothing of the source or build tree compiled in or exported ---------------------
for exe in "$prefix"/bin/*; do
  if strings -a "$exe" | grep -F -e "$src" -e "$build" >"$tmp/paths"; then
    head -5 "$tmp/paths" >&2; fail "$(basename "$exe") holds a source or build path"
  fi
done
if grep -rlF -e "$src" -e "$build" "$(dirname "$config")" >"$tmp/paths"; then
  cat "$tmp/paths" >&2; fail "the package files name the source or build tree"
fi
echo "package: installed; no source path in $(ls "$prefix/bin" | wc -l) programs"

# --- a user's project: find_package(cas) -------------------------------------------
cxx=$(cache CMAKE_CXX_COMPILER)
launcher=$(cache CMAKE_CXX_COMPILER_LAUNCHER)
if ! { cmake -S "$here/consumer" -B "$tmp/consumer" -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_COMPILER="$cxx" \
         ${launcher:+-DCMAKE_CXX_COMPILER_LAUNCHER="$launcher"} -DCMAKE_PREFIX_PATH="$prefix" \
         -DCMAKE_FIND_USE_PACKAGE_REGISTRY=OFF &&
       cmake --build "$tmp/consumer"; } >"$tmp/consumer.log" 2>&1; then
  tail -n 40 "$tmp/consumer.log" >&2; fail "the consumer project did not build"
fi
found=$(sed -n 's/^cas_DIR:PATH=//p' "$tmp/consumer/CMakeCache.txt")
case $found in "$prefix"/*) ;; *) fail "the consumer found cas in '$found', not under the prefix" ;; esac
out=$("$tmp/consumer/consumer" "$prefix/share/cas/scenarios/paper.yaml") || fail "the consumer failed: $out"
echo "$out"
grep -q '^consumer: step 10 of 3 robots' <<<"$out" || fail "unexpected consumer output"
if [ "$dds" = ON ]; then
  out=$(CAS_DOMAIN=42 "$tmp/consumer/consumer_dds") || fail "consumer_dds failed: $out"
  [ "$out" = "consumer_dds: domain 42" ] || fail "unexpected consumer_dds output: $out"
  echo "$out"
fi

# --- the installed programs, away from the source tree ----------------------------------
mkdir "$tmp/run"
cd "$tmp/run"
clean_env=(env -u FASTRTPS_DEFAULT_PROFILES_FILE -u CAS_TOOLS_DIR -u CAS_DOMAIN)
scenario=$prefix/share/cas/scenarios/paper.yaml
"${clean_env[@]}" "$prefix/bin/cas_sim" --scenario "$scenario" --describe-json >describe.json || fail "cas_sim --describe-json failed"
python3 -c "import json,sys; d=json.load(open(sys.argv[1])); assert d['name']=='paper', d['name']" describe.json ||
  fail "cas_sim --describe-json: not the paper scenario"
"${clean_env[@]}" "$prefix/bin/cas_sim" --scenario "$scenario" --steps 30 --seed 4 --out installed --quiet || fail "installed cas_sim failed"
"$build/apps/cas_sim" --scenario "$src/scenarios/paper.yaml" --steps 30 --seed 4 --out built --quiet || fail "cas_sim failed"
for f in metrics.csv trajectories.csv; do cmp installed/$f built/$f || fail "$f: installed and built cas_sim differ"; done
echo "package: installed cas_sim == built cas_sim (30 steps)"

if [ "$dds" = ON ]; then
  # No peer answers: the robot gives up after 1 s of discovery (loopback only:
  # the installed loopback.xml, which is what this checks).
  node=("${clean_env[@]}" "$prefix/bin/robot_agent" --scenario "$scenario" --domain 215 --id 0 --discovery-timeout 1)
  if command -v strace >/dev/null; then
    strace -f -qq -e trace=open,openat,stat,newfstatat,access -o trace "${node[@]}" >robot.log 2>&1 || true
    grep -F "\"$prefix/share/cas/profiles/loopback.xml\"" trace >/dev/null ||
      { cat robot.log >&2; fail "robot_agent did not read the installed loopback.xml"; }
    if grep -F -e "\"$src/" -e "\"$build/" trace >"$tmp/paths"; then
      head -5 "$tmp/paths" >&2; fail "the installed robot_agent touched the source or build tree"
    fi
  else
    "${node[@]}" >robot.log 2>&1 || true
  fi
  grep -q 'cannot load Fast DDS XML profiles' robot.log 2>/dev/null && { cat robot.log >&2; fail "profiles not loaded"; }
  # A broken installed profile file must be the one that fails (no silent fallback).
  cp "$prefix/share/cas/profiles/loopback.xml" loopback.xml.good
  echo '<broken' >"$prefix/share/cas/profiles/loopback.xml"
  rc=0; "${node[@]}" >broken.log 2>&1 || rc=$?
  cp loopback.xml.good "$prefix/share/cas/profiles/loopback.xml"
  [ "$rc" -ne 0 ] || fail "robot_agent ran with a broken installed loopback.xml"
  grep -qF "$prefix/share/cas/profiles/loopback.xml" broken.log ||
    { cat broken.log >&2; fail "robot_agent's error does not name the installed loopback.xml"; }
  echo "package: installed robot_agent reads $prefix/share/cas/profiles/loopback.xml, nothing of the source tree"
fi
echo "package: PASS"
