#!/usr/bin/env bash
# Runs CMD and fails if DDS traffic left through a non-loopback interface.
#
#   dds/check_loopback.sh CMD [ARGS...]
#
# Two ways of looking, both reported:
#  * counters: /sys/class/net/IFACE/statistics/tx_packets of every interface
#    but lo, before and after CMD. They count everything the machine sends
#    (the kernel's IPv6 router solicitations, other programs), so on their own
#    they can only say "nothing at all left", and background traffic fails them.
#  * sniffer (rtps_sniff.py, needs python3 and root for a raw socket): counts
#    outgoing RTPS packets (UDP payload starting with "RTPS") separately from
#    other traffic. When it runs, the verdict is on RTPS packets alone.
# Without the sniffer the script also watches an idle window as long as CMD
# (at most 3 s) after it: a leak shows up as packets during CMD and none idle.
#
# Environment:
#   CAS_LOOPBACK_TOLERANCE  packets allowed per interface (default 0: strict);
#                           RTPS packets with the sniffer, all packets without
#   CAS_LOOPBACK_SNIFF      0 disables the sniffer (counters only)
#   CAS_LOOPBACK_ALL_IFACES 1 also watches virtual interfaces (veth, bridges)
#   CAS_LOOPBACK_BASELINE   0 skips the idle window, 1 forces it (default:
#                           only without the sniffer)
# Exit status: CMD's status if it failed, 3 if traffic left the loopback, 4 if
# the sniffer was requested but could not run, else 0. The report goes to
# stderr so that CMD's stdout stays machine-readable.
set -u

if [ $# -lt 1 ]; then
  echo "usage: $0 CMD [ARGS...]" >&2
  exit 2
fi
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
tolerance="${CAS_LOOPBACK_TOLERANCE:-0}"

# The interfaces that lead off the machine: those backed by a device (a NIC,
# virtio in a VM). Virtual ones that live inside it (veth pairs, docker and
# test bridges) carry other tests' containers and namespaces, whose DDS
# traffic stays on the machine; CAS_LOOPBACK_ALL_IFACES=1 watches them too.
ifaces=()
for d in /sys/class/net/*; do
  name="$(basename "$d")"
  [ "$name" = lo ] && continue
  [ -r "$d/statistics/tx_packets" ] || continue
  [ "${CAS_LOOPBACK_ALL_IFACES:-0}" = 1 ] || [ -e "$d/device" ] || continue
  ifaces+=("$name")
done

snapshot() {  # one tx_packets counter per interface, in ${ifaces[@]} order
  local i
  for i in "${ifaces[@]}"; do cat "/sys/class/net/$i/statistics/tx_packets"; done
}

# --- sniffer ---------------------------------------------------------------
sniff=0
sniff_pid=""
tmp="$(mktemp -d /tmp/check_loopback.XXXXXX)"
cleanup() {
  if [ -n "$sniff_pid" ]; then kill "$sniff_pid" 2>/dev/null; wait "$sniff_pid" 2>/dev/null; fi
  rm -rf "$tmp"
}
trap cleanup EXIT
if [ "${CAS_LOOPBACK_SNIFF:-1}" != 0 ] && [ ${#ifaces[@]} -gt 0 ] &&
   command -v python3 >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
  python3 "$here/rtps_sniff.py" "$tmp/ready" "$tmp/counts" "${ifaces[@]}" 2>"$tmp/sniff.err" &
  sniff_pid=$!
  for _ in $(seq 1 100); do  # up to 5 s for the sockets to be bound
    [ -e "$tmp/ready" ] && break
    kill -0 "$sniff_pid" 2>/dev/null || break
    sleep 0.05
  done
  if [ -e "$tmp/ready" ]; then
    sniff=1
  else
    echo "check_loopback: sniffer did not start ($(head -c 300 "$tmp/sniff.err")); counters only" >&2
    kill "$sniff_pid" 2>/dev/null
    wait "$sniff_pid" 2>/dev/null
    sniff_pid=""
  fi
fi
baseline="${CAS_LOOPBACK_BASELINE:-$((1 - sniff))}"

# --- run ---------------------------------------------------------------------
before=($(snapshot))
t0=$(date +%s.%N)
"$@"
rc=$?
t1=$(date +%s.%N)
after=($(snapshot))

declare -A rtps other
if [ "$sniff" = 1 ]; then
  kill -TERM "$sniff_pid" 2>/dev/null
  wait "$sniff_pid" 2>/dev/null
  sniff_pid=""
  while read -r name r o; do
    rtps[$name]=$r
    other[$name]=$o
  done < "$tmp/counts"
fi

window=0
if [ "$baseline" != 0 ] && [ ${#ifaces[@]} -gt 0 ]; then
  window=$(awk -v a="$t0" -v b="$t1" 'BEGIN { w = b - a; if (w > 3) w = 3; printf "%.2f", w }')
  idle_before=($(snapshot))
  sleep "$window"
  idle_after=($(snapshot))
fi

# --- verdict -----------------------------------------------------------------
leak=0
report=""
for k in "${!ifaces[@]}"; do
  name="${ifaces[k]}"
  delta=$(( after[k] - before[k] ))
  line="${name}: ${delta} tx packets during CMD"
  if [ "$sniff" = 1 ]; then
    line+=" (${rtps[$name]:-?} RTPS, ${other[$name]:-?} other)"
    judged="${rtps[$name]:-0}"
  else
    judged="$delta"
  fi
  if [ "$baseline" != 0 ]; then
    line+=", $(( idle_after[k] - idle_before[k] )) in an idle window of ${window} s"
  fi
  if [ "$judged" -gt "$tolerance" ]; then
    leak=1
    line+="  <-- over tolerance ${tolerance}"
  fi
  report+="  ${line}"$'\n'
done

duration=$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.2f", b - a }')
{
  echo "check_loopback: CMD exited ${rc} after ${duration} s;" \
       "$([ "$sniff" = 1 ] && echo "RTPS sniffer on" || echo "counters only");" \
       "non-loopback interfaces:"
  if [ ${#ifaces[@]} -eq 0 ]; then echo "  (none)"; else printf '%s' "$report"; fi
} >&2

if [ "$rc" -ne 0 ]; then
  echo "check_loopback: FAIL (command failed)" >&2
  exit "$rc"
fi
if [ "$leak" -ne 0 ]; then
  if [ "$sniff" = 1 ]; then
    echo "check_loopback: FAIL: RTPS packets left through a non-loopback interface" >&2
  else
    echo "check_loopback: FAIL: packets left through a non-loopback interface" \
         "(a DDS leak, or other traffic if the idle window also moved)" >&2
  fi
  exit 3
fi
echo "check_loopback: PASS (no DDS packet on any non-loopback interface)" >&2
exit 0
