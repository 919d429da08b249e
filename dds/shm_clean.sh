#!/usr/bin/env bash
# Removes Fast DDS shared-memory files that no live process uses.
#
# `fastdds shm clean` removes the segments and ports of processes that died by
# a signal, but not the ports of processes that exited cleanly while a killed
# peer still held a reference to them (the reference count in the port never
# drops, so the owner does not unlink it): after a test that SIGKILLs one
# node, every peer's /dev/shm/fastrtps_portNNNN stays behind. This script runs
# the official cleaner, then removes every remaining /dev/shm/fastrtps_* and
# sem.fastrtps_* file that belongs to no live process (from /proc/*/maps and
# /proc/*/fd).
#
# Only for tests and benchmarks: a process creating a segment at this very
# moment (between open and mmap) would lose it. Prints what it removed.
set -u
if command -v fastdds >/dev/null 2>&1; then
  fastdds shm clean >/dev/null 2>&1 || true
fi
shopt -s nullglob
files=(/dev/shm/fastrtps_* /dev/shm/sem.fastrtps_*)
[ ${#files[@]} -eq 0 ] && exit 0
# Every /dev/shm path a live process has mapped or open. A port's files form
# a group (fastrtps_portN, fastrtps_portN_el, sem.fastrtps_portN_mutex; a
# segment: fastrtps_X, fastrtps_X_el): the lock file is only open (flock), the
# semaphore only opened on demand, so a group is in use if any member is.
used="$( { cat /proc/[0-9]*/maps 2>/dev/null | awk '$6 ~ /^\/dev\/shm\// { print $6 }'
           for fd in /proc/[0-9]*/fd/*; do readlink "$fd" 2>/dev/null; done | grep '^/dev/shm/'
         } | sort -u)"
group_of() {  # /dev/shm/sem.fastrtps_port7411_mutex -> fastrtps_port7411
  local b="${1#/dev/shm/}"
  b="${b#sem.}"
  b="${b%_mutex}"
  b="${b%_el}"
  printf '%s' "$b"
}
busy_groups="$(while read -r u; do [ -n "$u" ] && group_of "$u" && echo; done <<<"$used" | sort -u)"
removed=0
for f in "${files[@]}"; do
  if ! grep -qxF "$(group_of "$f")" <<<"$busy_groups"; then
    rm -f -- "$f" && removed=$((removed + 1))
  fi
done
[ "$removed" -gt 0 ] && echo "shm_clean: removed $removed unused Fast DDS file(s) from /dev/shm" >&2
exit 0
