#!/usr/bin/env bash
# Removes Fast DDS shared-memory files that no live process uses.
#
#   dds/shm_clean.sh               every unused /dev/shm/fastrtps_* file (tests only)
#   dds/shm_clean.sh --only LIST   only the unused files named in LIST (one path
#                                  per line): what scripts/run_local.sh recorded
#                                  of its own processes, so that another user's
#                                  or another run's files are never touched
#   dds/shm_clean.sh --new-since SNAPSHOT
#                                  only unused files not named in SNAPSHOT (the
#                                  output of `ls /dev/shm` taken when a test
#                                  began): what the test's processes left
#   ... --list                     (after any form) print the files it would
#                                  remove, one per line, and remove nothing
# The tests use the scoped forms: other tests, runs or users may be creating
# segments in /dev/shm at the same moment.
#
# Why it is needed: a process killed by a signal leaves its segment and port
# files behind, and peers that exit cleanly afterwards leave theirs too (the
# reference count in a port never drops to zero, so its owner does not unlink
# it). A file is in use if any live process maps it or holds it open (from
# /proc/*/maps and /proc/*/fd); a port's files form a group (fastrtps_portN,
# fastrtps_portN_el, sem.fastrtps_portN_mutex; a segment: fastrtps_X,
# fastrtps_X_el), in use if any member is. `fastdds shm clean` is not used:
# it removes every unused segment of the machine.
#
# A process creating a segment at this very moment (between open and mmap)
# could lose it: run it only when the processes of interest have ended.
# Prints what it removed.
set -u
only="" since="" list=0
for a in "$@"; do [ "$a" = --list ] && list=1; done
args=()
for a in "$@"; do [ "$a" = --list ] || args+=("$a"); done
set -- "${args[@]+"${args[@]}"}"
case "${1:-}" in
  --only) only=${2:?"--only needs a file"}; [ -r "$only" ] || { echo "shm_clean: cannot read $only" >&2; exit 2; } ;;
  --new-since) since=${2:?"--new-since needs a file"}; [ -r "$since" ] || { echo "shm_clean: cannot read $since" >&2; exit 2; } ;;
  "") ;;
  *) echo "shm_clean: unknown argument '$1' (usage: shm_clean.sh [--only LIST | --new-since SNAPSHOT])" >&2; exit 2 ;;
esac
shopt -s nullglob
group_of() {  # /dev/shm/sem.fastrtps_port7411_mutex -> fastrtps_port7411
  local b="${1#/dev/shm/}"
  b="${b#sem.}"
  b="${b%_mutex}"
  b="${b%_el}"
  printf '%s' "$b"
}
files=(/dev/shm/fastrtps_* /dev/shm/sem.fastrtps_*)
[ ${#files[@]} -eq 0 ] && exit 0
if [ -n "$only" ]; then
  wanted="$(while read -r f; do [ -n "$f" ] && group_of "$f" && echo; done <"$only" | sort -u)"
  [ -z "$wanted" ] && exit 0
fi
used="$( { cat /proc/[0-9]*/maps 2>/dev/null | awk '$6 ~ /^\/dev\/shm\// { print $6 }'
           for fd in /proc/[0-9]*/fd/*; do readlink "$fd" 2>/dev/null; done | grep '^/dev/shm/'
         } | sort -u)"
busy_groups="$(while read -r u; do [ -n "$u" ] && group_of "$u" && echo; done <<<"$used" | sort -u)"
removed=0
for f in "${files[@]}"; do
  g=$(group_of "$f")
  if [ -n "$only" ] && ! grep -qxF "$g" <<<"$wanted"; then continue; fi
  if [ -n "$since" ] && grep -qxF "${f#/dev/shm/}" "$since"; then continue; fi
  if ! grep -qxF "$g" <<<"$busy_groups"; then
    if [ "$list" -eq 1 ]; then echo "$f"; else rm -f -- "$f" && removed=$((removed + 1)); fi
  fi
done
[ "$removed" -gt 0 ] && echo "shm_clean: removed $removed unused Fast DDS file(s) from /dev/shm" >&2
exit 0
