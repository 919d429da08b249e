#!/usr/bin/env bash
# dds/shm_clean.sh on files of its own making: a scoped --list names only the
# new files no live process holds, and removes nothing; without --list the
# same files, and only those, are removed.
set -euo pipefail
src=$(cd "$(dirname "$0")/../.." && pwd)
clean=$src/dds/shm_clean.sh
tag=cas_test_$$
fail() { echo "shm_clean_test: $*" >&2; exit 1; }
snap=$(mktemp)
trap 'rm -f "$snap" /dev/shm/fastrtps_${tag}_*' EXIT
ls /dev/shm >"$snap"
: >"/dev/shm/fastrtps_${tag}_free"
: >"/dev/shm/fastrtps_${tag}_free_el"
: >"/dev/shm/fastrtps_${tag}_held"
exec 3<"/dev/shm/fastrtps_${tag}_held"  # this shell holds it: in use
listed=$("$clean" --new-since "$snap" --list | grep "$tag" | sort || true)
expected=$(printf '%s\n' "/dev/shm/fastrtps_${tag}_free" "/dev/shm/fastrtps_${tag}_free_el" | sort)
[ "$listed" = "$expected" ] || fail "--list gave '$listed', expected '$expected'"
[ -e "/dev/shm/fastrtps_${tag}_free" ] || fail "--list removed a file"
# An old file (in the snapshot) is out of scope.
ls /dev/shm >"$snap"
: >"/dev/shm/fastrtps_${tag}_new"
"$clean" --new-since "$snap" >/dev/null 2>&1
[ -e "/dev/shm/fastrtps_${tag}_free" ] || fail "a file older than the snapshot was removed"
[ ! -e "/dev/shm/fastrtps_${tag}_new" ] || fail "the new unused file was not removed"
[ -e "/dev/shm/fastrtps_${tag}_held" ] || fail "a file in use was removed"
rc=0; "$clean" --bogus 2>/dev/null || rc=$?
[ "$rc" -eq 2 ] || fail "an unknown argument gave exit $rc"
echo "shm_clean_test: ok"
