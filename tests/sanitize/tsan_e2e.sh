#!/usr/bin/env bash
# Runs one end-to-end case (tests/e2e/SCRIPT) on the ThreadSanitizer tree:
# every process's reports go to files of a temporary folder, and any report
# (a data race, a lock-order inversion, ...) that tsan.supp does not
# suppress fails the test, printed in full, whatever the case's own verdict.
#   tests/sanitize/tsan_e2e.sh TREE SCRIPT CASE
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
tree=$1 script=$2 case=$3
reports=$(mktemp -d "${TMPDIR:-/tmp}/cas_tsan_${case}_XXXX")
trap 'rm -rf "$reports"' EXIT
export TSAN_OPTIONS="log_path=$reports/tsan:suppressions=$here/tsan.supp:halt_on_error=0:second_deadlock_stack=1:history_size=4${CAS_TSAN_OPTIONS:+:$CAS_TSAN_OPTIONS}"
start=$(date +%s)
rc=0
"$here/../e2e/$script" "$tree" "$case" || rc=$?
found=0
for f in "$reports"/tsan.*; do
  [ -e "$f" ] || continue
  found=1
  echo "tsan: reports of one process ($f):" >&2
  cat "$f" >&2
done
echo "tsan: $script $case in $(( $(date +%s) - start )) s (case rc $rc)"
[ "$found" -eq 0 ] || { echo "tsan: ThreadSanitizer reported (above)" >&2; exit 1; }
exit "$rc"
