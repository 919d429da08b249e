#!/usr/bin/env bash
# Runs one libFuzzer target of the sanitizer tree for a bounded time from its
# committed seed corpus (fuzz/corpus/TARGET, read only: new inputs go to a
# temporary folder). Fails on any crash, leak, timeout or sanitizer finding;
# prints the executions reached.
#   tests/sanitize/fuzz.sh TREE TARGET SECONDS
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
src=$(cd "$here/../.." && pwd)
# Shorter allocation stacks and a smaller quarantine: 1.5x the executions per
# second on these allocation-heavy targets (a crash reproduces with full stacks).
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:halt_on_error=1:abort_on_error=1:malloc_context_size=2:quarantine_size_mb=16}
. "$here/env.sh"
tree=$1 target=$2 seconds=$3
work=$(mktemp -d "${TMPDIR:-/tmp}/cas_fuzz_${target}_XXXX")
trap 'rm -rf "$work"' EXIT
cd "$work"  # crash-* files land here, and are shown below
rc=0
"$tree/fuzz/$target" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -max_len=65536 -print_final_stats=1 \
  "$work" "$src/fuzz/corpus/$target" >"$work/log" 2>&1 || rc=$?
grep -E "stat::number_of_executed_units|stat::peak_rss_mb" "$work/log" || true
if [ "$rc" -ne 0 ]; then
  tail -n 60 "$work/log" >&2
  for f in "$work"/crash-* "$work"/leak-* "$work"/timeout-* "$work"/oom-*; do
    [ -e "$f" ] && { echo "fuzz $target: reproducer $(basename "$f") (base64):" >&2; base64 -w0 "$f" >&2; echo >&2; }
  done
  exit 1
fi
