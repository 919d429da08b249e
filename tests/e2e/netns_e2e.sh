#!/usr/bin/env bash
# Multi-host end-to-end test: the distributed system on a private network of
# Linux network namespaces, discovered through a Fast DDS Discovery Server on
# a network that carries no multicast.
#
#   tests/e2e/netns_e2e.sh BUILD_DIR [discovery|multicast]
#
# discovery (the default) is the case described below. multicast runs the
# same system on the same topology with multicast flooding on and no server:
# the nodes' own (SIMPLE, multicast) discovery with udp_only.xml, i.e. what
# docker/docker-compose.yml does by default on a docker bridge network.
#
# Topology (every namespace is made here and named cas<PID>-*; the host's own
# namespace and interfaces are never touched):
#
#   cas<PID>-br:   Linux bridge br0, one port per host below, multicast
#                  flooding off on every port (no multicast on this network)
#   cas<PID>-ds    10.203.0.1  fast-discovery-server -i 0 -p 11811
#   cas<PID>-base  10.203.0.2  base_station
#   cas<PID>-emu   10.203.0.3  channel_emulator
#   cas<PID>-rI    10.203.0.(10+I)  robot_agent --id I, one per robot
#
# Each host reaches the others only through its veth "eth0" on the bridge.
# The nodes use dds/profiles/udp_only.xml (UDPv4, no shared memory) plus
# --discovery-server 10.203.0.1:11811; the server uses discovery_server.xml.
#
# Checks: (1) without the server two hosts do not find each other, so the
# network really has no multicast discovery (dds_pingpong is the probe);
# (2) with it, paper.yaml (40 steps) runs and metrics.csv / trajectories.csv
# are byte-identical to cas_sim's with the same seed and steps; (3) no RTPS
# packet leaves through the host's interfaces (dds/check_loopback.sh around
# the run). About 5 s in all.
#
# CAS_NETNS_KEEP=1 keeps the logs and results of a passing run too.
# Exit status: 0 pass, 1 fail, 77 skipped (not root, or no `ip netns`, veth
# or bridge support). Every namespace (with its veths and bridge) and every
# process started in them are removed on exit, also on failure or Ctrl-C;
# each process has a private /dev/shm, so none can leave shared memory behind.
set -euo pipefail
# Discovery is configured by flags only: no inherited server list applies.
unset ROS_DISCOVERY_SERVER CAS_DISCOVERY_SERVER

skip() { echo "netns_e2e: SKIP: $*" >&2; exit 77; }
fail() { echo "netns_e2e: FAIL: $*" >&2; exit 1; }

[ $# -ge 1 ] || { echo "usage: $0 BUILD_DIR [discovery|multicast]" >&2; exit 2; }
mode=${2:-discovery}
case "$mode" in discovery|multicast) ;; *) echo "netns_e2e: unknown mode '$mode'" >&2; exit 2 ;; esac
build=$(cd "$1" 2>/dev/null && pwd) || { echo "netns_e2e: no build directory '$1'" >&2; exit 2; }
src=$(cd "$(dirname "$0")/../.." && pwd)
profile_nodes="$src/dds/profiles/udp_only.xml"
profile_server="$src/dds/profiles/discovery_server.xml"
scenario="$src/scenarios/paper.yaml"
seed=7
steps=40
domain=${CAS_NETNS_DOMAIN:-173}   # a domain no other test uses
subnet=10.203.0
ds_port=11811
prefix="${CAS_NETNS_PREFIX:-cas$$}"   # the inner run inherits it

# in_ns HOST CMD...: runs CMD in namespace $prefix-HOST with a private, empty
# /dev/shm (a tmpfs in a mount namespace of its own, gone with the process):
# whatever Fast DDS might put in shared memory can neither reach another
# host's processes nor stay behind in the machine's /dev/shm. Each step
# execs the next, so the PID of `in_ns ... &` is CMD's.
in_ns() {
  local ns=$1; shift
  ip netns exec "$prefix-$ns" unshare --mount --propagation private \
    sh -c 'mount -t tmpfs -o size=256m cas_shm /dev/shm && exec "$@"' sh "$@"
}

# --- the inner run (re-invoked under check_loopback.sh, see below) -----------
# Starts every role in its namespace and waits for all of them. Needs the
# namespaces made by the outer invocation; runs as a child so that
# check_loopback.sh can watch exactly the run.
if [ "${CAS_NETNS_INNER:-}" = 1 ]; then
  work=$CAS_NETNS_WORK
  robots=$CAS_NETNS_ROBOTS
  ds=(--discovery-server "$subnet.1:$ds_port")
  [ "$mode" = discovery ] || ds=(--discovery-server '')
  common=(--scenario "$scenario" --seed "$seed" --set "steps=$steps" --domain "$domain"
          --profiles "$profile_nodes" --discovery-timeout 20 "${ds[@]}")
  pids=() names=()
  start() {  # start NAMESPACE NAME CMD...: background, capped at 60 s
    local ns=$1 name=$2; shift 2
    in_ns "$ns" timeout -k 2 60 "$@" >"$work/logs/$name.out" 2>"$work/logs/$name.log" &
    pids+=($!) names+=("$name")
  }
  start emu channel_emulator "$build/channel_emulator/channel_emulator" "${common[@]}"
  start base base_station "$build/base_station/base_station" "${common[@]}" --out "$work/dds"
  for ((i = 0; i < robots; i++)); do
    start "r$i" "robot_$i" "$build/robot_agent/robot_agent" "${common[@]}" --id "$i"
  done
  failed=0
  for idx in "${!pids[@]}"; do
    rc=0
    wait "${pids[$idx]}" || rc=$?
    if [ "$rc" -ne 0 ]; then
      echo "netns_e2e: ${names[$idx]} exited with $rc:" >&2
      tail -n 20 "$work/logs/${names[$idx]}.log" >&2
      failed=1
    fi
  done
  exit "$failed"
fi

# --- preconditions ------------------------------------------------------------
[ "$(id -u)" -eq 0 ] || skip "needs root (network namespaces)"
command -v ip >/dev/null 2>&1 || skip "no 'ip' command (iproute2)"
ip netns list >/dev/null 2>&1 || skip "'ip netns' is not available"
command -v bridge >/dev/null 2>&1 || skip "no 'bridge' command (iproute2)"
server_exe=$(command -v fast-discovery-server || true)
[ -n "$server_exe" ] || fail "fast-discovery-server not found (Debian: apt-get install fastdds-tools)"
for exe in apps/cas_sim channel_emulator/channel_emulator base_station/base_station robot_agent/robot_agent \
           dds/dds_pingpong; do
  [ -x "$build/$exe" ] || fail "$build/$exe is missing: build first"
done

# remove_namespaces NS...: kills every process inside them (ours by
# construction: nodes, server, probes), then deletes them; deleting a
# namespace destroys its veth ends (and so their peers) and the bridge.
remove_namespaces() {
  local ns p alive
  for _ in $(seq 20); do
    alive=""
    for ns in "$@"; do alive+=$(ip netns pids "$ns" 2>/dev/null || true); done
    [ -z "$alive" ] && break
    for ns in "$@"; do
      for p in $(ip netns pids "$ns" 2>/dev/null || true); do kill -9 "$p" 2>/dev/null || true; done
    done
    sleep 0.1
  done
  for ns in "$@"; do ip netns del "$ns" 2>/dev/null || true; done
}

# Leftovers of an earlier run that was SIGKILLed (e.g. a ctest timeout),
# which no trap could clean: namespaces cas<PID>-* whose PID is gone.
stale=()
for ns in $(ip netns list 2>/dev/null | awk '{print $1}' | grep -E '^cas[0-9]+-(br|ds|base|emu|r[0-9]+)$' || true); do
  owner=${ns#cas}; owner=${owner%%-*}
  kill -0 "$owner" 2>/dev/null || stale+=("$ns")
done
if [ ${#stale[@]} -gt 0 ]; then
  echo "netns_e2e: removing namespaces of a dead earlier run: ${stale[*]}" >&2
  remove_namespaces "${stale[@]}"
fi

work=$(mktemp -d "${TMPDIR:-/tmp}/cas_netns_XXXX")
mkdir -p "$work/logs"
namespaces=()
server_pid=""
run_pid=""

cleanup() {
  local rc=$?
  trap - EXIT INT TERM
  # The run under check_loopback.sh is its own process group (setsid): this
  # stops check_loopback, its sniffer and the inner script together.
  if [ -n "$run_pid" ]; then kill -TERM -- "-$run_pid" 2>/dev/null || true; fi
  # The server shuts down cleanly on SIGINT; give it a moment before SIGKILL.
  if [ -n "$server_pid" ] && kill -INT "$server_pid" 2>/dev/null; then
    for _ in $(seq 20); do kill -0 "$server_pid" 2>/dev/null || break; sleep 0.05; done
  fi
  remove_namespaces "${namespaces[@]+"${namespaces[@]}"}"
  if [ -n "$run_pid" ]; then wait "$run_pid" 2>/dev/null || true; fi
  if [ -n "$server_pid" ]; then wait "$server_pid" 2>/dev/null || true; fi
  # Nothing to clean in /dev/shm: shared memory is off in both profiles, and
  # every process had a private /dev/shm anyway (in_ns), gone with it. (Not
  # dds/shm_clean.sh: other tests may be using the machine's /dev/shm now.)
  local left
  left=$(ip netns list 2>/dev/null | awk '{print $1}' | grep "^$prefix-" || true)
  [ -z "$left" ] || echo "netns_e2e: warning: namespaces left: $left" >&2
  if [ "$rc" -eq 77 ] || { [ "$rc" -eq 0 ] && [ "${CAS_NETNS_KEEP:-0}" != 1 ]; }; then rm -rf "$work"
  elif [ "$rc" -eq 0 ]; then echo "netns_e2e: logs and results kept in $work" >&2
  else echo "netns_e2e: FAILED (rc $rc); logs kept in $work/logs" >&2; fi
  exit "$rc"
}
trap cleanup EXIT
trap 'echo "netns_e2e: interrupted" >&2; exit 130' INT TERM

# --- the network ---------------------------------------------------------------
t_setup=$(date +%s.%N)
ip netns add "$prefix-br" 2>"$work/logs/setup.log" || skip "cannot create a network namespace: $(cat "$work/logs/setup.log")"
namespaces+=("$prefix-br")
ip -n "$prefix-br" link add br0 type bridge 2>"$work/logs/setup.log" ||
  skip "no bridge support: $(cat "$work/logs/setup.log")"
# No snooping: all multicast is "unregistered" and is then dropped on every
# port whose mcast_flood is off (set per port below).
ip -n "$prefix-br" link set br0 type bridge mcast_snooping 0
ip -n "$prefix-br" link set lo up
ip -n "$prefix-br" link set br0 up

# add_host SHORTNAME ADDRESS: a namespace with eth0 = ADDRESS/24 on the bridge.
add_host() {
  local ns="$prefix-$1" addr=$2
  ip netns add "$ns"
  namespaces+=("$ns")
  # Both ends are created inside our namespaces: the veth never exists in the
  # host's namespace, not even for a moment.
  ip -n "$prefix-br" link add "p-$1" type veth peer name eth0 netns "$ns" 2>"$work/logs/setup.log" ||
    skip "no veth support: $(cat "$work/logs/setup.log")"
  ip -n "$prefix-br" link set "p-$1" master br0
  [ "$mode" = multicast ] || bridge -n "$prefix-br" link set dev "p-$1" mcast_flood off
  ip -n "$prefix-br" link set "p-$1" up
  ip -n "$ns" link set lo up
  ip -n "$ns" addr add "$addr/24" dev eth0
  ip -n "$ns" link set eth0 up
}

desc=$("$build/apps/cas_sim" --scenario "$scenario" --seed "$seed" --set "steps=$steps" --describe-json) ||
  fail "cas_sim --describe-json failed"
robots=$(sed -E 's/.*"robots": ([0-9]+).*/\1/' <<<"$desc")
[[ "$robots" =~ ^[0-9]+$ ]] || fail "cannot read the robot count from: $desc"
add_host ds "$subnet.1"
add_host base "$subnet.2"
add_host emu "$subnet.3"
for ((i = 0; i < robots; i++)); do add_host "r$i" "$subnet.$((10 + i))"; done
# Links come up asynchronously: wait until every eth0 and bridge port is UP
# (no STP on br0, so an UP port forwards at once).
hosts=(ds base emu)
for ((i = 0; i < robots; i++)); do hosts+=("r$i"); done
for h in "${hosts[@]}"; do
  ok=0
  for _ in $(seq 50); do
    if ip -n "$prefix-$h" -o link show eth0 | grep "state UP" >/dev/null &&
       ip -n "$prefix-br" -o link show "p-$h" | grep "state UP" >/dev/null; then ok=1; break; fi
    sleep 0.1
  done
  [ "$ok" = 1 ] || fail "the link of $h did not come up"
done
t_net=$(date +%s.%N)

# --- (1) no multicast: simple discovery must not work here ----------------------
t_nomcast=$t_net
if [ "$mode" = discovery ]; then
# A ping-pong pair with the nodes' profile but its default (multicast)
# discovery must not match within 2 s. (With multicast flooding on, it
# matches in ~0.1 s: this is what makes the run below a test of the server.)
in_ns emu timeout -k 2 10 "$build/dds/dds_pingpong" --role pong --domain "$domain" \
  --profiles "$profile_nodes" --timeout-ms 2000 >/dev/null 2>"$work/logs/nomcast_pong.log" &
nomcast_pong=$!
# (In the background + wait, here and below: bash runs the INT/TERM trap
# only once a foreground command returns, but interrupts a wait at once.)
in_ns base timeout -k 2 10 "$build/dds/dds_pingpong" --role ping --domain "$domain" \
  --profiles "$profile_nodes" --timeout-ms 2000 --samples 1 --warmup 0 \
  >/dev/null 2>"$work/logs/nomcast_ping.log" &
rc=0
wait $! || rc=$?
wait "$nomcast_pong" 2>/dev/null || true
[ "$rc" -ne 0 ] && grep -q "no pong matched" "$work/logs/nomcast_ping.log" ||
  fail "without a discovery server two hosts still discovered each other (multicast not blocked?): rc $rc, $(tail -n 3 "$work/logs/nomcast_ping.log")"
t_nomcast=$(date +%s.%N)
fi

# --- (2) the run, through the discovery server (or multicast) ---------------------
if [ "$mode" = discovery ]; then
  in_ns ds "$server_exe" -i 0 -l "$subnet.1" -p "$ds_port" -x "$profile_server" \
    >"$work/logs/discovery_server.log" 2>&1 &
  server_pid=$!
fi
"$build/apps/cas_sim" --scenario "$scenario" --seed "$seed" --set "steps=$steps" --out "$work/sim" >/dev/null ||
  fail "cas_sim failed"

t_run=$(date +%s.%N)
CAS_NETNS_INNER=1 CAS_NETNS_WORK="$work" CAS_NETNS_ROBOTS="$robots" CAS_NETNS_PREFIX="$prefix" \
  setsid "$src/dds/check_loopback.sh" "$0" "$build" "$mode" >"$work/logs/run.log" 2>&1 &
run_pid=$!
rc=0
wait "$run_pid" || rc=$?
run_pid=""
t_done=$(date +%s.%N)
case "$rc" in
  0) ;;
  3) cat "$work/logs/run.log" >&2; fail "RTPS packets left through the host's interfaces" ;;
  *) cat "$work/logs/run.log" >&2; fail "the distributed run failed (exit $rc)" ;;
esac
if [ "$mode" = discovery ]; then
  kill -0 "$server_pid" 2>/dev/null || fail "the discovery server died: $(cat "$work/logs/discovery_server.log")"
  grep -q "Participant Type:   SERVER" "$work/logs/discovery_server.log" ||
    fail "fast-discovery-server did not start as a SERVER: $(cat "$work/logs/discovery_server.log")"
  for n in base_station channel_emulator robot_0; do
    grep -q "discovery: client of discovery server id 0 at $subnet.1:$ds_port" "$work/logs/$n.log" ||
      fail "$n did not run as a discovery client: $(head -n 3 "$work/logs/$n.log")"
  done
elif grep -q "discovery: client" "$work/logs/base_station.log"; then
  fail "multicast mode, but the base station ran as a discovery client"
fi

for f in metrics.csv trajectories.csv; do
  [ -f "$work/dds/$f" ] || fail "no $f from the distributed run"
  cmp "$work/sim/$f" "$work/dds/$f" || fail "$f differs from cas_sim's"
done
[ "$(wc -l <"$work/dds/metrics.csv")" -eq $((steps + 1)) ] || fail "metrics.csv does not have $steps steps"

el() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.2f", b - a }'; }
discovery_s() { sed -nE 's/.*"discovery_seconds": *([0-9.]+).*/\1/p' "$work/dds/summary.json" | awk '{ printf "%.2f", $1 }'; }
if [ "$mode" = discovery ]; then
  how="no-multicast check $(el "$t_net" "$t_nomcast") s; $robots robots, $steps steps through the discovery server"
else
  how="$robots robots, $steps steps with multicast discovery"
fi
echo "netns_e2e ($mode): network of $((robots + 3)) hosts in $(el "$t_setup" "$t_net") s; $how" \
  "in $(el "$t_run" "$t_done") s (base station: all ready after $(discovery_s) s); results identical to cas_sim;" \
  "$(grep -h "check_loopback: PASS" "$work/logs/run.log" || echo "loopback check: see log")"
echo "netns_e2e ($mode): ok"
