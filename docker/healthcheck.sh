#!/bin/sh
# The image's HEALTHCHECK (installed as /opt/cas/bin/cas-healthcheck).
# A DDS node (base_station, channel_emulator, robot_agent) is PID 1 of its
# container and touches $CAS_HEARTBEAT about once a second from its main loop
# (--heartbeat, default $CAS_HEARTBEAT): healthy iff that file is at most
# $CAS_HEARTBEAT_MAX_AGE seconds old. A node that has not written it yet is
# unhealthy (the start period covers the scenario load). Any other PID 1
# (cas_sim, fast-discovery-server, a shell) is healthy while it runs.
file=${CAS_HEARTBEAT:-/tmp/cas.heartbeat}
max_age=${CAS_HEARTBEAT_MAX_AGE:-10}
read -r pid1 </proc/1/comm
case "$pid1" in
  base_station|channel_emulator|robot_agent) ;;
  *) exit 0 ;;
esac
[ -f "$file" ] || { echo "$pid1: no heartbeat file $file yet"; exit 1; }
age=$(( $(date +%s) - $(stat -c %Y "$file") ))
[ "$age" -le "$max_age" ] || { echo "$pid1: stuck: last heartbeat ${age} s ago (limit ${max_age} s)"; exit 1; }
echo "$pid1: heartbeat ${age} s ago"
