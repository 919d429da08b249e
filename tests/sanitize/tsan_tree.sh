#!/usr/bin/env bash
# Configures and builds the ThreadSanitizer tree (CAS_SANITIZE=thread, -O1 -g,
# the main build's compiler and launcher): only the programs the `tsan` e2e
# cases run (the three nodes, cas_sim, dds_inject), so the label stays cheap.
#   tests/sanitize/tsan_tree.sh MAIN_BUILD_DIR [TREE]
# The compiler's output goes to TREE/build.log; the time taken is printed.
set -euo pipefail
src=$(cd "$(dirname "$0")/../.." && pwd)
main=$1
tree=${2:-$main/tsan-tree}
cache() { sed -n "s/^$1:[A-Z]*=//p" "$main/CMakeCache.txt"; }
cxx=${CAS_TSAN_CXX:-$(cache CMAKE_CXX_COMPILER)}
launcher=$(cache CMAKE_CXX_COMPILER_LAUNCHER)
mkdir -p "$tree"
log=$tree/build.log
start=$(date +%s)
# A unity build, as the sanitizer tree's (tests/sanitize/tree.sh).
if ! { cmake -S "$src" -B "$tree" -DCMAKE_BUILD_TYPE=Tsan -DCMAKE_CXX_COMPILER="$cxx" -DCMAKE_UNITY_BUILD=ON \
         ${launcher:+-DCMAKE_CXX_COMPILER_LAUNCHER="$launcher"} -DCMAKE_CXX_FLAGS_TSAN="-O1 -g" \
         -DCAS_SANITIZE=thread -DCAS_SANITIZE_TESTS=OFF -DCAS_BUILD_TESTS=OFF -DCAS_BUILD_BENCH=OFF -DCAS_INSTALL=OFF &&
       cmake --build "$tree" -j"$(nproc)" --target robot_agent channel_emulator base_station cas_sim dds_inject; } >"$log" 2>&1; then
  tail -n 40 "$log" >&2
  echo "tsan: the build failed; the full log is $log" >&2
  exit 1
fi
echo "tsan: built $tree in $(( $(date +%s) - start )) s"
