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
# At the end: the time per label and the slowest tests (scripts/test_report.py),
# whatever the outcome, so that a slow or hanging case shows in CI's log.
report=$(mktemp -d "${TMPDIR:-/tmp}/cas_test_report_XXXX")
trap 'rm -rf "$report"' EXIT
rc=0
ctest --output-on-failure -j"$(nproc)" --output-junit "$report/junit.xml" "$@" || rc=$?
if ctest --show-only=json-v1 "$@" >"$report/tests.json" 2>/dev/null && [ -s "$report/junit.xml" ]; then
  python3 "$here/scripts/test_report.py" "$report/junit.xml" "$report/tests.json" || true
fi
exit "$rc"
