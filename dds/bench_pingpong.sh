#!/usr/bin/env bash
# Loopback round-trip benchmark: starts `dds_pingpong --role pong` and
# `--role ping` as two separate processes on one DDS domain, under
# check_loopback.sh (fails if a packet leaves through an external interface),
# and prints ping's JSON result on stdout.
#
#   dds/bench_pingpong.sh [--build-dir DIR] [dds_pingpong options...]
#   e.g. dds/bench_pingpong.sh --build-dir build-dds --samples 5000 --size 2048
#
# The binary is $DDS_PINGPONG if set, else DIR/dds/dds_pingpong (DIR defaults
# to the repo's build/). Domain: --domain N, else $CAS_DOMAIN, else 42.
#
# With 2+ CPUs and taskset available, pong runs on CPU 0 and ping on CPU 1
# (CAS_BENCH_PIN=0 disables): the scheduler otherwise moves the two busy
# processes between cores and the median varies between ~115 and ~155 us on a
# 2-core machine; pinned, it is stable. Sharing one core costs ~+25 us.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
build_dir="$here/../build"
if [ "${1:-}" = "--build-dir" ]; then
  build_dir="$2"
  shift 2
fi
bin="${DDS_PINGPONG:-$build_dir/dds/dds_pingpong}"
if [ ! -x "$bin" ]; then
  echo "bench_pingpong: no executable at $bin (build target dds_pingpong, or set DDS_PINGPONG)" >&2
  exit 2
fi

args=("$@")
have_domain=0
for a in "${args[@]+"${args[@]}"}"; do [ "$a" = --domain ] && have_domain=1; done
if [ "$have_domain" = 0 ]; then args+=(--domain "${CAS_DOMAIN:-42}"); fi

if [ "${CAS_BENCH_PAIR:-0}" = 1 ]; then
  # Inner run (under check_loopback.sh): the two processes.
  pong_pid=""
  # Only the pong this script started, by pid, if ping fails early.
  trap '[ -n "$pong_pid" ] && kill "$pong_pid" 2>/dev/null || true' EXIT
  pin_pong=()
  pin_ping=()
  if [ "${CAS_BENCH_PIN:-1}" != 0 ] && command -v taskset >/dev/null 2>&1 &&
     [ "$(nproc)" -ge 2 ]; then
    pin_pong=(taskset -c 0)
    pin_ping=(taskset -c 1)
  fi
  "${pin_pong[@]+"${pin_pong[@]}"}" "$bin" --role pong "${args[@]}" &
  pong_pid=$!
  rc=0
  "${pin_ping[@]+"${pin_ping[@]}"}" "$bin" --role ping "${args[@]}" || rc=$?
  prc=0
  wait "$pong_pid" || prc=$?
  pong_pid=""
  [ "$rc" -ne 0 ] && exit "$rc"
  exit "$prc"
fi

rc=0
shm_before=$(mktemp); ls /dev/shm >"$shm_before" 2>/dev/null || true
CAS_BENCH_PAIR=1 DDS_PINGPONG="$bin" "$here/check_loopback.sh" "${BASH_SOURCE[0]}" "${args[@]}" || rc=$?
# Files of processes that died by a signal stay in /dev/shm otherwise; the
# cleaner removes only files that no live process holds.
"$here/shm_clean.sh" --new-since "$shm_before"
rm -f "$shm_before"
exit "$rc"
