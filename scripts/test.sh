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
# A slot more than the cores: the tree builds (sanitize_build, then tsan_build)
# and docker_setup's image build hold two slots for most of the run, and the
# end-to-end cases (one at a time) and unit tests use the cores they leave
# while waiting (docs/testing.md).
ctest --output-on-failure -j"$(( $(nproc) + 1 ))" --output-junit "$report/junit.xml" "$@" || rc=$?
if ctest --show-only=json-v1 "$@" >"$report/tests.json" 2>/dev/null && [ -s "$report/junit.xml" ]; then
  python3 "$here/scripts/test_report.py" "$report/junit.xml" "$report/tests.json" || true
fi
exit "$rc"
