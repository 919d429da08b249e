#!/usr/bin/env bash
# Runs a scenario as the distributed system on this machine: the channel
# emulator, the base station and one robot_agent per robot, each its own
# process, over Fast DDS on loopback (dds/profiles/loopback.xml).
#
#   scripts/run_local.sh SCENARIO [--out DIR] [--seed N] [--domain N]
#                        [--strategy NAME[:KEY=VALUE]...] [--set KEY=VALUE]...
#                        [--build-dir DIR] [--verbose]
#                        [--discovery server|simple] [--secure | --security PKI]
#                        [--restart-on-crash [--max-restarts N]]
#                        [-- NODE_FLAGS...]
#
# SCENARIO and the flags come in any order; everything after `--` is
# NODE_FLAGS. A bad value exits 2 with a message naming the flag given.
# --strategy NAME is planner.strategy (as cas_sim --strategy: one name, an
# entry NAME:KEY=VALUE also sets planner.NAME.KEY); --domain is the DDS
# domain id, 0..232 (default $CAS_DOMAIN, else a random one in 100..199).
#
# NODE_FLAGS are passed to every node. --secure: DDS-Security with a fresh
# PKI for the team (scripts/make_pki.sh in a temporary folder, removed at the
# end); --security PKI: with an existing make_pki.sh folder.
#
# Discovery (README, "Discovery"): by default the run has a Fast DDS
# Discovery Server of its own on 127.0.0.1 (a free port; log in
# DIR/logs/discovery_server.log), which keeps discovery linear in the team
# size; `--discovery simple` uses the profile's unicast discovery instead.
# A --discovery-server in NODE_FLAGS, or $CAS_DISCOVERY_SERVER, names a
# server the user runs, and none is started. A secure run (--secure,
# --security) uses unicast discovery: the run's server is not secure.
#
# --restart-on-crash: every node checkpoints to DIR/checkpoints, and a node
# killed by a signal is started again with its command line plus --resume
# (at most N times per node, default 3; each restart is logged). Peers
# then wait --peer-grace 10 for a restarted node unless NODE_FLAGS set it.
#
# Ends when its processes end: reports each process's real exit status, exits
# non-zero if any failed, stops the rest when the base station is done, and
# passes SIGINT/SIGTERM on. Leaves no process behind; after an abnormal exit
# it removes the shared-memory files of the run's own processes (never
# another's). Logs of each process go to DIR/logs/.
#
# CAS_RUN_LOCAL_TIMES=FILE: appends one line of this script's phases to FILE
# (bench/bench_launcher.sh reads it): its start, the Discovery Server's start,
# the server running, every node started, every node ended, its exit (epoch
# seconds).
t_start=$EPOCHREALTIME t_ds="" t_ds_ready="" t_nodes="" t_ended=""
set -uo pipefail
[ "${BASH_VERSINFO[0]}" -gt 5 ] || { [ "${BASH_VERSINFO[0]}" -eq 5 ] && [ "${BASH_VERSINFO[1]}" -ge 1 ]; } ||
  { echo "run_local.sh: needs bash 5.1 or newer (wait -n -p); this is $BASH_VERSION" >&2; exit 2; }

usage() { sed -n '2,/^[^#]/{/^#/p}' "$0" | sed 's/^# \{0,1\}//'; }
# The checkout: the folder above this script's (without a subshell).
case $0 in */*) here=${0%/*} ;; *) here=. ;; esac
start_dir=$PWD
CDPATH='' cd -- "$here/.." || exit 2
here=$PWD
cd -- "$start_dir" || exit 2
[ $# -ge 1 ] || { usage >&2; exit 2; }
scenario="" out="" seed="" strategy="" build="${CAS_BUILD_DIR:-$here/build}" verbose="" discovery=server secure="" pki=""
domain="${CAS_DOMAIN:-}" domain_from=CAS_DOMAIN
discovery_given=0
sets=() node_flags=() restart_on_crash=0 max_restarts=3
# need FLAG [VALUE]: a value, and not the next flag (`--out --seed 3`).
need() { [ $# -ge 2 ] && [[ "$2" != --* ]] || { echo "run_local.sh: $1 needs a value" >&2; exit 2; }; }
while [ $# -gt 0 ]; do
  case "$1" in
    --out) need "$@"; out=$2; shift 2 ;;
    --seed) need "$@"; seed=$2; shift 2 ;;
    --strategy) need "$@"; strategy=$2; shift 2 ;;
    --domain) need "$@"; domain=$2; domain_from=--domain; shift 2 ;;
    --build-dir) need "$@"; build=$2; shift 2 ;;
    --set) need "$@"; sets+=(--set "$2"); shift 2 ;;
    --verbose) verbose=--verbose; shift ;;
    --discovery) need "$@"; discovery=$2; discovery_given=1; shift 2 ;;
    --secure) secure=1; shift ;;
    --security) need "$@"; pki=$2; shift 2 ;;
    --restart-on-crash) restart_on_crash=1; shift ;;
    --max-restarts) need "$@"; max_restarts=$2; shift 2
      [[ "$max_restarts" =~ ^[0-9]+$ ]] || { echo "run_local.sh: --max-restarts takes a number" >&2; exit 2; } ;;
    --) shift; node_flags=("$@"); break ;;
    -h|--help) usage; exit 0 ;;
    -*) echo "run_local.sh: unknown flag '$1'" >&2; usage >&2; exit 2 ;;
    *)
      [ -z "$scenario" ] ||
        { echo "run_local.sh: unknown argument '$1' (the scenario is '$scenario'; a flag's value?)" >&2; exit 2; }
      scenario=$1; shift ;;
  esac
done
[ -n "$scenario" ] || { echo "run_local.sh: no scenario given" >&2; usage >&2; exit 2; }
[ -f "$scenario" ] || { echo "run_local.sh: no scenario file '$scenario'" >&2; exit 2; }
if [ -n "$domain" ] && ! { [[ "$domain" =~ ^[0-9]{1,3}$ ]] && [ "$domain" -le 232 ]; }; then
  echo "run_local.sh: $domain_from: DDS domain '$domain' is not an id in 0..232" >&2
  exit 2
fi
case "$strategy" in
  *,*) echo "run_local.sh: --strategy $strategy: one strategy per run (a list is for cas_sim --runs)" >&2; exit 2 ;;
esac
case "$discovery" in
  server | simple) ;;
  *) echo "run_local.sh: --discovery must be 'server' or 'simple' (got '$discovery')" >&2; exit 2 ;;
esac
# The run's Discovery Server is not a secure participant, and secure nodes
# refuse it: a secure run uses unicast discovery (up to 32 robots).
if [ -n "$secure" ] || [ -n "$pki" ]; then
  if [ "$discovery_given" -eq 1 ] && [ "$discovery" = server ]; then
    echo "run_local.sh: --discovery server does not work with DDS-Security yet (the server is not a secure participant); use --discovery simple" >&2
    exit 2
  fi
  discovery=simple
fi
# A server of the user's own: the nodes are its clients already.
for f in "${node_flags[@]+"${node_flags[@]}"}"; do
  case "$f" in --discovery-server | --discovery-server=*) discovery=given ;; esac
done
[ "$discovery" = server ] && [ -n "${CAS_DISCOVERY_SERVER:-}" ] && discovery=given
ds_exe=""
if [ "$discovery" = server ]; then
  ds_exe=$(command -v fast-discovery-server) ||
    { echo "run_local.sh: fast-discovery-server not found (Debian: apt-get install fastdds-tools), or use --discovery simple" >&2; exit 2; }
fi
for exe in apps/cas_sim channel_emulator/channel_emulator base_station/base_station robot_agent/robot_agent; do
  [ -x "$build/$exe" ] || { echo "run_local.sh: $build/$exe is missing: build first (scripts/test.sh or cmake --build $build)" >&2; exit 2; }
done

[ -n "$domain" ] || domain=$(( (RANDOM % 100) + 100 ))
pki_tmp=""  # --secure: the temporary folder of the PKI, removed on exit
export FASTRTPS_DEFAULT_PROFILES_FILE="${FASTRTPS_DEFAULT_PROFILES_FILE:-$here/dds/profiles/loopback.xml}"
validated=0 out_made=""  # out_made: the folder made before the flags were validated
shm_list=""  # made by the first snapshot that finds a Fast DDS file in /dev/shm
pids=() names=() status=() cmds=() restarts=() ended_at=()
# nap SECONDS: sleeps without starting a process (`read -t` on a pipe that
# never delivers), for the short polls of the start and the clean-up.
exec {nap_fd}<> <(:)
nap() { read -r -t "$1" -u "$nap_fd" _; }
# The /dev/shm files the run's live processes map or hold open, added to
# $shm_list: after an abnormal exit these, and only these, may be removed.
# With no Fast DDS file in /dev/shm at all (the loopback profile uses no
# shared memory) there is nothing to record, and no process is started.
snapshot_shm() {
  local p maps=() fds=() any=(/dev/shm/fastrtps_* /dev/shm/sem.fastrtps_*)
  [ -e "${any[0]}" ] || [ -e "${any[1]}" ] || return 0
  [ -n "$shm_list" ] || shm_list=$(mktemp "${TMPDIR:-/tmp}/cas_run_shm_XXXXXX")
  for p in "${pids[@]}"; do
    [ -r "/proc/$p/maps" ] || continue
    maps+=("/proc/$p/maps")
    fds+=(/proc/"$p"/fd/*)
  done
  [ ${#maps[@]} -gt 0 ] || return 0
  # Two processes per snapshot, whatever the team size (the loopback profile
  # uses no shared memory; a user's profile may).
  { awk '$6 ~ /^\/dev\/shm\/(sem\.)?fastrtps_/ { print $6 }' "${maps[@]}" 2>/dev/null
    readlink "${fds[@]}" 2>/dev/null | grep '^/dev/shm/\(sem\.\)\{0,1\}fastrtps_'
  } | sort -u - "$shm_list" -o "$shm_list"
}
abnormal=0
cleanup() {
  local rc=$? p i
  # A second INT or TERM must not end the clean-up half way (its default
  # action would leave the nodes running): GNU timeout, for one, signals the
  # script and then its whole process group, so the script gets it twice.
  # The clean-up is bounded (3 s, then SIGKILL).
  trap - EXIT
  trap '' INT TERM
  for p in "${pids[@]}"; do kill -0 "$p" 2>/dev/null && { abnormal=1; kill -TERM "$p" 2>/dev/null; }; done
  # A node stops within a second of SIGTERM; then it is killed.
  for ((i = 0; i < 300; i++)); do
    alive=0
    for p in "${pids[@]}"; do kill -0 "$p" 2>/dev/null && alive=1; done
    [ "$alive" -eq 0 ] && break
    nap 0.01
  done
  for p in "${pids[@]}"; do kill -0 "$p" 2>/dev/null && kill -KILL "$p" 2>/dev/null; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null; done
  stop_discovery_server
  # Bad flags found after the folder for the early server's log was made.
  if [ "$validated" -eq 0 ] && [ -n "$out_made" ]; then
    rm -f "$out/logs/discovery_server.log"
    p=$out/logs
    while rmdir "$p" 2>/dev/null && [ "$p" != "$out_made" ]; do p=${p%/*}; done
  fi
  if [ "$abnormal" -ne 0 ] && [ -n "$shm_list" ]; then
    "$here/dds/shm_clean.sh" --only "$shm_list" >/dev/null 2>&1 || true
  fi
  [ -z "$shm_list" ] || rm -f "$shm_list"
  [ -z "$pki_tmp" ] || rm -rf "$pki_tmp"
  [ -z "${CAS_RUN_LOCAL_TIMES:-}" ] ||
    echo "start $t_start ds ${t_ds:-$t_start} ds_ready ${t_ds_ready:-$t_start} nodes ${t_nodes:-$t_start}" \
         "ended ${t_ended:-$EPOCHREALTIME} exit $EPOCHREALTIME" \
         "$(for i in "${!names[@]}"; do printf ' %s_ended %s' "${names[$i]}" "${ended_at[$i]:-0}"; done)" \
         >>"$CAS_RUN_LOCAL_TIMES"
  exit "$rc"
}
ds_pid=""
# SIGTERM ends the server at once (it only handles SIGINT, with a 0.1 s
# shutdown); it holds no shared memory and nothing of the run.
stop_discovery_server() {
  [ -n "$ds_pid" ] || return 0
  kill -TERM "$ds_pid" 2>/dev/null
  for ((i = 0; i < 250; i++)); do kill -0 "$ds_pid" 2>/dev/null || break; nap 0.002; done
  kill -KILL "$ds_pid" 2>/dev/null
  wait "$ds_pid" 2>/dev/null
  ds_pid=""
}

# The run's Discovery Server, on a port of the domain's own block that no
# participant takes (offsets 200-249 of 7400 + 250 x domain: participant
# ids up to 94), varied by this script's pid so that runs on one domain get
# a server each; a port in use makes the server exit at once, and the next
# is tried. The nodes start once it runs.
# ds_running: the server's log says it runs (read by the shell itself: this
# is polled every 2 ms while the server starts).
ds_running() {
  local line
  [ -r "$out/logs/discovery_server.log" ] || return 1
  while IFS= read -r line; do [[ "$line" == *"Server is running"* ]] && return 0; done <"$out/logs/discovery_server.log"
  return 1
}
ds_port=""
# launch_discovery_server K: starts the server on the K-th candidate port.
launch_discovery_server() {
  ds_port=$((7400 + 250 * domain + 200 + ($$ + $1) % 50))
  [ "$ds_port" -le 65535 ] || ds_port=$((49152 + (domain * 50 + ($$ + $1) % 50) % 16000))
  "$ds_exe" -i 0 -l 127.0.0.1 -p "$ds_port" -x "$here/dds/profiles/discovery_server_loopback.xml" \
    >"$out/logs/discovery_server.log" 2>&1 &
  ds_pid=$!
}
# start_discovery_server: waits for the server launched already (ds_early),
# else launches one, trying the next port while the last one failed.
start_discovery_server() {
  local k i
  for ((k = 0; k < 10; k++)); do
    [ "$k" -eq 0 ] && [ "$ds_early" -eq 1 ] || launch_discovery_server "$k"
    for ((i = 0; i < 1000; i++)); do
      ds_running && break
      kill -0 "$ds_pid" 2>/dev/null || break
      nap 0.002
    done
    if ds_running; then
      common+=(--discovery-server "127.0.0.1:$ds_port")
      return 0
    fi
    stop_discovery_server
  done
  echo "run_local.sh: could not start a discovery server on 127.0.0.1 (ports of domain $domain in use?):" >&2
  tail -n 5 "$out/logs/discovery_server.log" >&2
  exit 1
}
# With --out given, the run's Discovery Server starts now and comes up
# while cas_sim validates the flags (each takes 10-30 ms); bad flags remove
# the folder made for its log (cleanup).
ds_early=0
if [ "$discovery" = server ] && [ -n "$out" ]; then
  p=$out/logs  # out_made: the top-most of the folders mkdir -p makes here
  while [ -n "$p" ] && [ ! -d "$p" ]; do out_made=$p; [[ "$p" == */* ]] || break; p=${p%/*}; done
  mkdir -p "$out/logs" || exit 2
  trap cleanup EXIT
  trap 'echo "run_local.sh: interrupted" >&2; exit 130' INT TERM
  t_ds=$EPOCHREALTIME
  launch_discovery_server 0
  ds_early=1
fi

common=(--scenario "$scenario" "${sets[@]}")
[ -n "$seed" ] && common+=(--seed "$seed")
# One JSON line (--describe-json): name, seed, robots, default output folder
# (validates the scenario and the flags too). cas_sim's messages name the
# flag the user typed (--seed, --strategy, --set KEY); they are shown as this
# script's own.
describe=("$build/apps/cas_sim" "${common[@]}")
[ -z "$strategy" ] || describe+=(--strategy "$strategy")
# Its messages (stderr) come before the JSON line (stdout, written last).
desc=$("${describe[@]}" --describe-json 2>&1)
desc_rc=$?
msgs=$desc
if [ "$desc_rc" -eq 0 ]; then
  desc=${desc##*$'\n'}
  msgs=${msgs%"$desc"}
fi
[ -z "$msgs" ] || sed -E 's/^\[[0-9:.]+\] \[cas_sim\] [a-z]+: //; s/^/run_local.sh: /' <<<"${msgs%$'\n'}" >&2
[ "$desc_rc" -eq 0 ] || exit 2
validated=1
# The nodes take --strategy as the keys it sets, in cas_sim's order: the
# variant's planner.NAME.KEY, then planner.strategy.
if [ -n "$strategy" ]; then
  IFS=: read -r -a variant <<<"$strategy"
  for kv in "${variant[@]:1}"; do common+=(--set "planner.${variant[0]}.$kv"); done
  common+=(--set "planner.strategy=${variant[0]}")
fi
# field KEY: the value of KEY in $desc, into $value (no subshell: the
# script's own start-up counts in every run's wall time).
field() { [[ "$desc" =~ \"$1\":\ \"?([^\",}]*) ]] && value=${BASH_REMATCH[1]}; }
field robots && robots=$value
field steps && steps=$value
[ -n "$out" ] || { field out && out="$here/$value"; }
[ -z "$secure" ] || [ -z "$pki" ] || { echo "run_local.sh: --secure makes its own PKI; give it or --security PKI, not both" >&2; exit 2; }
if [ -n "$secure" ]; then
  pki_tmp=$(mktemp -d "${TMPDIR:-/tmp}/cas_pki_XXXXXX")
  trap 'rm -rf "$pki_tmp"' EXIT
  pki=$pki_tmp/pki
  "$here/scripts/make_pki.sh" "$pki" --robots "$robots" >/dev/null || exit 1
fi
[ -z "$pki" ] || common+=(--security "$pki")
common+=(--domain "$domain" $verbose "${node_flags[@]}")
if [ "$restart_on_crash" -eq 1 ]; then
  common+=(--checkpoint-dir "$out/checkpoints")
  # A restart takes a process start and discovery (about 1 s here, more
  # under load): peers wait 10 s for it unless told otherwise.
  [[ " ${node_flags[*]} " == *" --peer-grace "* ]] || common+=(--peer-grace 10)
fi
mkdir -p "$out/logs" || exit 2
trap cleanup EXIT
trap 'echo "run_local.sh: interrupted" >&2; exit 130' INT TERM
[ "$ds_early" -eq 1 ] || t_ds=$EPOCHREALTIME
[ "$discovery" = server ] && start_discovery_server
t_ds_ready=$EPOCHREALTIME

start() {  # start NAME CMD...
  local name=$1; shift
  "$@" 2>"$out/logs/$name.log" &
  pids+=($!)
  names+=("$name")
  status+=("")
  local cmd
  printf -v cmd '%q ' "$@"
  cmds+=("$cmd")
  restarts+=(0)
}
# restart IDX: the node again, with its command line plus --resume; its log goes on.
restart() {
  local idx=$1
  restarts[$idx]=$((restarts[$idx] + 1))
  echo "run_local.sh: ${names[$idx]} killed by signal $((status[$idx] - 128)); restarting it with --resume" \
       "(restart ${restarts[$idx]} of at most $max_restarts)" >&2
  echo "run_local.sh: restarted with --resume (restart ${restarts[$idx]})" >>"$out/logs/${names[$idx]}.log"
  eval "${cmds[$idx]} --resume" 2>>"$out/logs/${names[$idx]}.log" &
  pids[$idx]=$!
  status[$idx]=""
}
start channel_emulator "$build/channel_emulator/channel_emulator" "${common[@]}"
start base_station "$build/base_station/base_station" "${common[@]}" --out "$out"
for ((i = 0; i < robots; i++)); do
  start "robot_$i" "$build/robot_agent/robot_agent" "${common[@]}" --id "$i"
done
t_nodes=$EPOCHREALTIME

# The main loop sleeps in `wait -n` until a process ends or the ticker (a
# `sleep` child) does: no polling of /proc, whatever the team size. Each
# tick draws the progress line on a terminal, records the run's
# shared-memory files (every 5th tick) and runs the backstop.
declare -A index_of
for idx in "${!pids[@]}"; do index_of[${pids[$idx]}]=$idx; done
left=${#pids[@]}
tick_pid=""
ticks=0
base_done_at=""
# ended IDX RC: node IDX exited with RC.
ended() {
  local idx=$1 rc=$2
  ended_at[$idx]=$EPOCHREALTIME
  unset "index_of[${pids[$idx]}]"
  status[$idx]=$rc
  [ "$rc" -gt 128 ] && abnormal=1
  # --restart-on-crash: a node killed by a signal (not by SIGINT / SIGTERM)
  # runs again with --resume, even after the base station has ended: one
  # that had ended the run finds the record of it in its checkpoint and
  # exits 0 at once, one that had not is what the base station waited for.
  if [ "$rc" -gt 128 ] && [ "$rc" -ne 130 ] && [ "$rc" -ne 143 ] && [ "$restart_on_crash" -eq 1 ] &&
     [ "${restarts[$idx]}" -lt "$max_restarts" ]; then
    restart "$idx"
    index_of[${pids[$idx]}]=$idx
    return
  fi
  left=$((left - 1))
}
on_tick() {
  ticks=$((ticks + 1))
  # `wait -n` can miss a child that bash reaped while it ran another command
  # (bash 5.2: a job killed by a signal while the tick ran its pipelines was
  # reported "Killed" and never returned by `wait -n`; the node then looked
  # alive to this script). A node that is gone but not ended here is waited
  # for by its pid, which returns the status bash kept.
  local idx
  for idx in "${!pids[@]}"; do
    if [ -z "${status[$idx]}" ] && ! kill -0 "${pids[$idx]}" 2>/dev/null; then
      wait "${pids[$idx]}"
      ended "$idx" $?
    fi
  done
  if [ $((ticks % 5)) -eq 1 ]; then snapshot_shm; fi
  if [ -t 2 ] && [ -f "$out/metrics.csv" ] && [ -z "${status[1]}" ]; then
    last=$(tail -n 1 "$out/metrics.csv")
    IFS=, read -r k bound err conn _ <<<"$last"
    [ "$k" != step ] && printf '\r\033[Kstep %s/%s  connected %s/%s  bound %.4f  error %.4f' \
      "$k" "$steps" "$conn" "$robots" "$bound" "$err" >&2
  fi
  # Every node gives up on its own when the base station is gone; as a
  # backstop, whoever still runs 60 s after the base station ended is stopped.
  if [ -n "${status[1]}" ] && [ -z "$base_done_at" ]; then base_done_at=$SECONDS; fi
  if [ -n "$base_done_at" ] && [ $((SECONDS - base_done_at)) -gt 60 ]; then
    for idx in "${!pids[@]}"; do
      if [ -z "${status[$idx]}" ]; then
        echo "run_local.sh: ${names[$idx]} still running 60 s after the base station ended: stopping it" >&2
        kill -TERM "${pids[$idx]}" 2>/dev/null
      fi
    done
    base_done_at=$((SECONDS + 1000000))
  fi
}
snapshot_shm
while [ "$left" -gt 0 ]; do
  [ -n "$tick_pid" ] || { sleep 0.2 & tick_pid=$!; }
  finished=""
  wait -n -p finished
  rc=$?
  [ -n "$finished" ] || continue  # a signal: the trap has run
  if [ "$finished" = "$tick_pid" ]; then
    tick_pid=""
    on_tick
    continue
  fi
  if [ "$finished" = "$ds_pid" ]; then  # the discovery server died: the nodes time out
    echo "run_local.sh: the discovery server exited ($rc); see $out/logs/discovery_server.log" >&2
    ds_pid=""
    continue
  fi
  idx=${index_of[$finished]:-}
  [ -n "$idx" ] || continue
  ended "$idx" "$rc"
done
t_ended=$EPOCHREALTIME
[ -n "$tick_pid" ] && { kill "$tick_pid" 2>/dev/null; wait "$tick_pid" 2>/dev/null; }
[ -t 2 ] && printf '\r\033[K' >&2

failed=0
for idx in "${!pids[@]}"; do
  rc=${status[$idx]}
  if [ "$rc" -ne 0 ]; then
    how="exit $rc"
    [ "$rc" -gt 128 ] && how="killed by signal $((rc - 128))"
    echo "run_local.sh: ${names[$idx]} failed ($how); see $out/logs/${names[$idx]}.log" >&2
    failed=1
  fi
done
if [ "$failed" -ne 0 ]; then exit 1; fi
# Every node ended the run: what is left in the checkpoints folder is each
# node's record of that (a restart needs it no more), and the folder goes.
if [ "$restart_on_crash" -eq 1 ]; then
  rm -f "$out"/checkpoints/*.ckpt
  rmdir "$out/checkpoints" 2>/dev/null
fi
echo "run_local.sh: $robots robots on DDS domain $domain; results in $out"
