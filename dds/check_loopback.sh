#!/usr/bin/env bash
# Runs CMD and fails if any non-loopback interface transmitted a packet
# meanwhile: proof that DDS traffic stayed on the loopback / shared memory.
#
#   dds/check_loopback.sh CMD [ARGS...]
#
# Counters come from /sys/class/net/IFACE/statistics/tx_packets (no tcpdump
# needed). They count every packet the machine sends, not only DDS, so any
# other traffic during CMD also counts. To tell the two apart the script then
# watches an idle window of the same length (capped at 3 s) and reports both
# numbers: a leak shows up as packets during CMD and none while idle.
#
# Environment:
#   CAS_LOOPBACK_TOLERANCE  packets allowed per interface during CMD (default 0: strict)
#   CAS_LOOPBACK_BASELINE   0 skips the idle window (default 1)
# Exit status: CMD's own status if it failed, 3 if packets left the loopback,
# else 0. The report goes to stderr so CMD's stdout stays machine-readable.
set -u

if [ $# -lt 1 ]; then
  echo "usage: $0 CMD [ARGS...]" >&2
  exit 2
fi
tolerance="${CAS_LOOPBACK_TOLERANCE:-0}"
baseline="${CAS_LOOPBACK_BASELINE:-1}"

ifaces=()
for d in /sys/class/net/*; do
  name="$(basename "$d")"
  [ "$name" = lo ] && continue
  [ -r "$d/statistics/tx_packets" ] || continue
  ifaces+=("$name")
done

snapshot() {  # prints one tx_packets counter per interface, in ${ifaces[@]} order
  local i
  for i in "${ifaces[@]}"; do cat "/sys/class/net/$i/statistics/tx_packets"; done
}

before=($(snapshot))
t0=$(date +%s.%N)
"$@"
rc=$?
t1=$(date +%s.%N)
after=($(snapshot))

idle=()
window=0
if [ "$baseline" != 0 ] && [ ${#ifaces[@]} -gt 0 ]; then
  window=$(awk -v a="$t0" -v b="$t1" 'BEGIN { w = b - a; if (w > 3) w = 3; printf "%.2f", w }')
  idle_before=($(snapshot))
  sleep "$window"
  idle_after=($(snapshot))
fi

leak=0
report=""
for k in "${!ifaces[@]}"; do
  delta=$(( after[k] - before[k] ))
  line="${ifaces[k]}: ${delta} tx packets during CMD"
  if [ "$baseline" != 0 ]; then
    idle_delta=$(( idle_after[k] - idle_before[k] ))
    line+=", ${idle_delta} in an idle window of ${window} s"
  fi
  if [ "$delta" -gt "$tolerance" ]; then
    leak=1
    line+="  <-- over tolerance ${tolerance}"
  fi
  report+="  ${line}"$'\n'
done

duration=$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.2f", b - a }')
{
  echo "check_loopback: CMD exited ${rc} after ${duration} s; non-loopback interfaces:"
  if [ ${#ifaces[@]} -eq 0 ]; then echo "  (none)"; else printf '%s' "$report"; fi
} >&2

if [ "$rc" -ne 0 ]; then
  echo "check_loopback: FAIL (command failed)" >&2
  exit "$rc"
fi
if [ "$leak" -ne 0 ]; then
  echo "check_loopback: FAIL: packets left through a non-loopback interface" \
       "(a DDS leak, or other traffic if the idle window also moved)" >&2
  exit 3
fi
echo "check_loopback: PASS (no packet on any non-loopback interface)" >&2
exit 0
