#!/usr/bin/env bash
# Installs what is missing (Debian packages), builds, and runs the whole test
# suite with ctest: unit tests, whole-run tests, the command lines, and the
# end-to-end tests of the distributed system on loopback.
#   scripts/test.sh [ctest arguments...]     e.g. scripts/test.sh -R Config
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
"$here/scripts/install_deps.sh"
"$here/scripts/build.sh"
build=${CAS_BUILD_DIR:-$here/build}
# Every DDS participant of the tests uses the loopback-only profiles.
export FASTRTPS_DEFAULT_PROFILES_FILE="$here/dds/profiles/loopback.xml"
cd "$build"
ctest --output-on-failure -j"$(nproc)" "$@"
