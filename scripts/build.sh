#!/usr/bin/env bash
# Configures and builds the project (Release) into ${CAS_BUILD_DIR:-build}.
# The compiler's output goes to BUILD/build.log; on failure its tail is shown.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
build=${CAS_BUILD_DIR:-$here/build}
mkdir -p "$build"
log="$build/build.log"
echo "build.sh: building into $build (log: $log)" >&2
if ! { cmake -S "$here" -B "$build" -DCMAKE_BUILD_TYPE=Release && cmake --build "$build" -j"$(nproc)"; } >"$log" 2>&1; then
  tail -n 40 "$log" >&2
  echo "build.sh: the build failed; the full log is $log" >&2
  exit 1
fi
