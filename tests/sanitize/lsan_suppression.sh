#!/usr/bin/env bash
# Checks that the LeakSanitizer suppressions of tests/sanitize/lsan.supp are
# in force where the sanitizer tests run: a program that leaks what glibc's
# pthread_getattr_np allocates (the attribute never destroyed) fails under
# AddressSanitizer without the suppressions and passes with them, and a leak
# of the program's own still fails with them.
#   tests/sanitize/lsan_suppression.sh
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
cxx=${CAS_SANITIZE_CXX:-clang++-14}
command -v "$cxx" >/dev/null || { echo "lsan_suppression: $cxx not found (scripts/install_deps.sh installs clang-14)" >&2; exit 1; }
work=$(mktemp -d "${TMPDIR:-/tmp}/cas_lsan_XXXX")
trap 'rm -rf "$work"' EXIT
cat >"$work/leak.cpp" <<'CPP'
#include <pthread.h>
#include <cstdlib>
#include <cstring>
static void* volatile keep;
int main(int argc, char**) {
  pthread_attr_t attr;
  pthread_getattr_np(pthread_self(), &attr);  // never destroyed: its CPU set leaks
  std::memset(&attr, 0, sizeof attr);         // no pointer to it left
  if (argc > 1) { keep = std::malloc(48); keep = nullptr; }  // a leak of our own
  return 0;
}
CPP
"$cxx" -g -O0 -fsanitize=address "$work/leak.cpp" -o "$work/leak"
unset LSAN_OPTIONS
. "$here/env.sh"
run() { "$work/leak" "$@" >"$work/out" 2>&1 && echo 0 || echo 1; }
with=$(run)
own=$(run own)
without=$(LSAN_OPTIONS= run)
echo "lsan_suppression: glibc's block without the suppressions: $([ "$without" = 1 ] && echo reported || echo not reported);" \
  "with them: $([ "$with" = 1 ] && echo reported || echo suppressed); a leak of our own with them: $([ "$own" = 1 ] && echo reported || echo missed)"
[ "$without" = 1 ] || { echo "lsan_suppression: the leak was not found even without suppressions: the check proves nothing" >&2; exit 1; }
[ "$with" = 0 ] || { cat "$work/out" >&2; echo "lsan_suppression: the suppression is not in force" >&2; exit 1; }
[ "$own" = 1 ] || { echo "lsan_suppression: a real leak was suppressed too" >&2; exit 1; }
