#!/usr/bin/env bash
# Configures and builds the sanitizer tree: clang, AddressSanitizer +
# UndefinedBehaviorSanitizer (CAS_SANITIZE) and the libFuzzer targets
# (CAS_FUZZ), without the benchmarks, into TREE (default MAIN_BUILD/sanitize-tree).
#   tests/sanitize/tree.sh MAIN_BUILD_DIR [TREE]
# The compiler's output goes to TREE/build.log; the time taken is printed.
set -euo pipefail
src=$(cd "$(dirname "$0")/../.." && pwd)
main=$1
tree=${2:-$main/sanitize-tree}
cxx=${CAS_SANITIZE_CXX:-clang++-14}
command -v "$cxx" >/dev/null || { echo "sanitize: $cxx not found (scripts/install_deps.sh installs clang-14)" >&2; exit 1; }
mkdir -p "$tree"
log=$tree/build.log
start=$(date +%s)
# -O1: the sanitizers' usual level; no NDEBUG, so assertions stay on.
# A unity build (CMake joins each target's sources into a few translation
# units): the headers (Eigen, Fast DDS, GoogleTest) are parsed once per
# batch instead of once per file, about 7 instead of 9.5 minutes on 2 cores;
# the findings still name the original files and lines.
if ! { cmake -S "$src" -B "$tree" -DCMAKE_BUILD_TYPE=Sanitize -DCMAKE_CXX_COMPILER="$cxx" -DCMAKE_UNITY_BUILD=ON \
         -DCMAKE_CXX_FLAGS_SANITIZE="-O1 -g" -DCAS_SANITIZE=ON -DCAS_FUZZ=ON -DCAS_SANITIZE_TESTS=OFF \
         -DCAS_BUILD_BENCH=OFF &&
       cmake --build "$tree" -j"$(nproc)"; } >"$log" 2>&1; then
  tail -n 40 "$log" >&2
  echo "sanitize: the build failed; the full log is $log" >&2
  exit 1
fi
echo "sanitize: built $tree in $(( $(date +%s) - start )) s"
