#!/usr/bin/env bash
# End-to-end tests of the docker-compose deployment on a real Docker engine:
#
#   tests/docker/docker_e2e.sh BUILD_DIR CASE
#
#   setup      an engine (docker/engine.sh start: the running one, else a
#              private dockerd) and the image built from the repository
#              (docker/image.sh, cached layers reused); removes what an
#              earlier, killed run of this build dir left
#   paper      docker-compose up of docker/docker-compose.yml (3 robots,
#              multicast on the compose bridge): metrics.csv and
#              trajectories.csv copied out of the results volume equal
#              cas_sim's byte for byte; the image's cas_sim one-liner too
#   discovery  the same through the `discovery` profile (Fast DDS Discovery
#              Server, every node its client)
#   kill       a long run: the nodes turn healthy; robot_2 frozen (SIGSTOP)
#              turns unhealthy while the others stay healthy; robot_1 gets
#              `docker kill`; the run finishes and summary.json records both
#              losses
#   team8      docker/compose_for.sh on an 8-robot scenario, against cas_sim
#   secure     docker/compose_for.sh --secure with a fresh scripts/make_pki.sh
#              folder: every node runs with DDS-Security, against cas_sim
#   cleanup    removes every container, network and volume of this build
#              dir's runs, then docker/engine.sh stop (the private engine
#              stops when no other run holds it)
#
# Each case removes its compose project (containers, network, volume) on exit,
# also on failure or a signal. Compose projects are named cas-t<HASH>-<case>,
# HASH from BUILD_DIR; the image is $CAS_IMAGE (default cas-surveillance:test).
# Exit status: 0 pass, 1 fail, 2 usage, 77 skipped (no engine and not root).
set -euo pipefail
[ $# -eq 2 ] || { sed -n '2,28p' "$0" | sed 's/^# \{0,1\}//' >&2; exit 2; }
build=$(cd "$1" && pwd) case=$2
repo=$(cd "$(dirname "$0")/../.." && pwd)
here="$repo/tests/docker"
hash=$(printf '%s' "$build" | md5sum | cut -c1-8)
prefix="cas-t$hash"
lease="ctest-$hash"
export CAS_IMAGE=${CAS_IMAGE:-cas-surveillance:test}
cas_sim="$build/apps/cas_sim"

log() { echo "docker_e2e[$case]: $*" >&2; }
fail() { log "FAIL: $*"; exit 1; }

# Everything of one project (or of all this build dir's projects): containers,
# networks, volumes, found by compose's labels, so nothing else is touched.
remove_projects() {  # remove_projects PROJECT_REGEX
  local re=$1 ids
  ids=$(docker ps -aq --filter label=com.docker.compose.project | while read -r c; do
          p=$(docker inspect -f '{{index .Config.Labels "com.docker.compose.project"}}' "$c" 2>/dev/null || true)
          [[ "$p" =~ $re ]] && echo "$c"; done || true)
  [ -z "$ids" ] || docker rm -f $ids >/dev/null 2>&1 || true
  for kind in network volume; do
    docker "$kind" ls -q --filter label=com.docker.compose.project | while read -r n; do
      p=$(docker "$kind" inspect -f '{{index .Labels "com.docker.compose.project"}}' "$n" 2>/dev/null || true)
      [[ "$p" =~ $re ]] && docker "$kind" rm "$n" >/dev/null 2>&1 || true
    done
  done
}

use_engine() {
  local env
  env=$("$repo/docker/engine.sh" env 2>/dev/null) || { log "no Docker engine (the setup case starts one): skipped"; exit 77; }
  eval "$env"
}

case "$case" in
  setup)
    "$repo/docker/engine.sh" start --lease "$lease" --owner-pid "$PPID" || exit $?
    use_engine
    remove_projects "^$prefix-"
    "$repo/docker/image.sh" "$CAS_IMAGE"
    exit 0 ;;
  cleanup)
    if env=$("$repo/docker/engine.sh" env 2>/dev/null); then
      eval "$env"
      remove_projects "^$prefix-"
    fi
    "$repo/docker/engine.sh" stop --lease "$lease"
    exit 0 ;;
  paper|discovery|kill|team8|secure) ;;
  *) log "unknown case"; exit 2 ;;
esac

use_engine
[ -x "$cas_sim" ] || fail "$cas_sim not built"
docker image inspect "$CAS_IMAGE" >/dev/null 2>&1 || fail "no image $CAS_IMAGE (the setup case builds it)"
project="$prefix-$case"
tmp=$(mktemp -d "${TMPDIR:-/tmp}/cas_docker_${case}_XXXX")
compose_file="$repo/docker/docker-compose.yml"
dc() { docker-compose -p "$project" -f "$compose_file" ${override:+-f "$override"} ${profile:+--profile "$profile"} "$@"; }
override="" profile=""
cleanup() {
  local rc=$?
  if [ "$rc" -ne 0 ] && [ -n "${project:-}" ]; then
    dc ps -a >&2 2>/dev/null || true
    dc logs --no-color --tail 30 >&2 2>/dev/null || true
  fi
  dc down -v --remove-orphans -t 2 >/dev/null 2>&1 || true
  remove_projects "^$project\$"
  rm -rf "$tmp"
  exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

# A /24 of 172.28.0.0/16 per case and build dir (compose refuses overlapping
# subnets), and a DDS domain of its own.
n=$(( (16#${hash:0:4} + $(printf '%s' "$case" | cksum | cut -d' ' -f1)) % 200 + 20 ))
export CAS_SUBNET="172.28.$n.0/24" CAS_IP_RANGE="172.28.$n.128/25" CAS_DISCOVERY_IP="172.28.$n.2"
export CAS_DOMAIN=$(( 210 + n % 20 )) CAS_RUN=run CAS_ARGS="" CAS_DISCOVERY_SERVER=""
unset CAS_SCENARIO CAS_RESULTS CAS_USER

# Container ids, looked up once after `up` (docker-compose is slow to start).
declare -A cid=()
collect_ids() {
  local id s
  while read -r id s; do cid[$s]=$id; done < <(docker ps -a --filter "label=com.docker.compose.project=$project" \
    --format '{{.ID}} {{.Label "com.docker.compose.service"}}')
}
container() { [ -n "${cid[$1]:-}" ] || cid[$1]=$(dc ps -q "$1"); echo "${cid[$1]}"; }
wait_exit() {  # wait_exit SERVICE TIMEOUT_S: the container's exit code
  local c; c=$(container "$1")
  timeout "$2" docker wait "$c" || fail "$1 still running after $2 s"
}
exit_code() { docker inspect -f '{{.State.ExitCode}}' "$(container "$1")"; }
health() { docker inspect -f '{{if .State.Health}}{{.State.Health.Status}}{{else}}none{{end}}' "$(container "$1")"; }
results_out() {  # copies /results/$CAS_RUN out of the base station's volume into $tmp/docker
  docker cp "$(container base_station):/results/$CAS_RUN" "$tmp/docker" || fail "no results in the volume"
  python3 -c 'import json, sys; s = json.load(open(sys.argv[1]))
print("docker_e2e: base station: all ready after %.2f s, whole run %.2f s" % (s.get("discovery_seconds", 0), s["wall_seconds"]), file=sys.stderr)' \
    "$tmp/docker/summary.json" || fail "no summary.json"
}
same_as_cas_sim() {  # same_as_cas_sim SCENARIO [cas_sim flags...]
  local scenario=$1; shift
  "$cas_sim" --scenario "$scenario" --out "$tmp/ref" --quiet --no-maps "$@" || fail "cas_sim failed"
  for f in metrics.csv trajectories.csv; do
    cmp "$tmp/ref/$f" "$tmp/docker/$f" || fail "$f differs from cas_sim's"
  done
  log "metrics.csv and trajectories.csv ($(wc -l <"$tmp/docker/trajectories.csv") lines) equal cas_sim's"
}
nodes_exit_ok() {  # every service but the discovery server exited with 0
  local s code
  for s in $(dc config --services); do
    [ "$s" = discovery ] && continue
    code=$(exit_code "$s"); [ "$code" = 0 ] || fail "$s exited with $code"
  done
}
run_compose() {  # run_compose: up, wait for the base station, time it
  local t0 t1
  t0=$(date +%s.%N)
  dc up -d --no-build >/dev/null 2>"$tmp/up.log" || { cat "$tmp/up.log" >&2; fail "docker-compose up failed"; }
  collect_ids
  local code; code=$(wait_exit base_station 240)
  t1=$(date +%s.%N)
  for s in $(dc config --services); do [ "$s" = discovery ] || timeout 60 docker wait "$(container "$s")" >/dev/null; done
  log "up -> base station exit: $(printf '%.1f' "$(echo "$t1 - $t0" | bc)") s (exit $code)"
  [ "$code" = 0 ] || fail "base_station exited with $code"
}

case "$case" in
  paper)
    run_compose
    nodes_exit_ok
    results_out
    same_as_cas_sim "$repo/scenarios/paper.yaml"
    # The single-process simulator as a one-liner of the image.
    docker run --name "$project-sim" --label "com.docker.compose.project=$project" --network none "$CAS_IMAGE" \
      cas_sim --scenario /opt/cas/scenarios/paper.yaml --quiet >/dev/null || fail "docker run IMAGE cas_sim failed"
    docker cp "$project-sim:/results/results/paper-1/metrics.csv" "$tmp/sim_metrics.csv"
    cmp "$tmp/ref/metrics.csv" "$tmp/sim_metrics.csv" || fail "the image's cas_sim differs from the host's"
    log "docker run IMAGE cas_sim --scenario /opt/cas/scenarios/paper.yaml: same metrics.csv"
    ;;
  discovery)
    export CAS_DISCOVERY_SERVER="$CAS_DISCOVERY_IP:11811"
    profile=discovery
    run_compose
    nodes_exit_ok
    for s in base_station channel_emulator robot_0; do
      dc logs --no-color "$s" >"$tmp/$s.log" 2>&1
      grep -q "client of discovery server id 0 at $CAS_DISCOVERY_IP:11811" "$tmp/$s.log" ||
        fail "$s did not run as a Discovery Server client"
    done
    results_out
    same_as_cas_sim "$repo/scenarios/paper.yaml"
    ;;
  kill)
    steps=${CAS_KILL_STEPS:-20000}
    export CAS_ARGS="--set steps=$steps"
    # Faster health checks than the image's, for the test's time.
    override="$tmp/health.yml"
    {
      echo "services:"
      for s in base_station channel_emulator robot_0 robot_1 robot_2; do
        printf '  %s:\n    environment: {CAS_HEARTBEAT_MAX_AGE: "3"}\n' "$s"
        printf '    healthcheck: {test: ["CMD", "cas-healthcheck"], interval: 1s, timeout: 2s, retries: 2, start_period: 30s}\n'
      done
    } >"$override"
    dc up -d --no-build >/dev/null 2>"$tmp/up.log" || { cat "$tmp/up.log" >&2; fail "docker-compose up failed"; }
    collect_ids
    wait_health() {  # wait_health SERVICE STATUS TIMEOUT_S
      local end=$(( $(date +%s) + $3 ))
      while [ "$(date +%s)" -le "$end" ]; do [ "$(health "$1")" = "$2" ] && return 0; sleep 0.2; done
      fail "$1 not $2 within $3 s (now $(health "$1"))"
    }
    for s in base_station channel_emulator robot_0 robot_1 robot_2; do wait_health "$s" healthy 40; done
    log "every node healthy"
    # Healthy is alive, not yet running steps: wait until the run started.
    end=$(( $(date +%s) + 60 ))
    until docker logs "$(container base_station)" 2>&1 | grep "ready after" >/dev/null; do
      [ "$(date +%s)" -le "$end" ] || fail "the run did not start within 60 s"
      sleep 0.2
    done
    sleep 1
    [ "$(docker inspect -f '{{.State.Running}}' "$(container base_station)")" = true ] ||
      fail "the run ended before the faults: raise CAS_KILL_STEPS"
    docker kill "$(container robot_1)" >/dev/null
    log "robot_1 killed"
    pid=$(docker inspect -f '{{.State.Pid}}' "$(container robot_2)")
    if [ -r "/proc/$pid/comm" ] && [ "$(cat "/proc/$pid/comm")" = robot_agent ]; then
      kill -STOP "$pid"
      wait_health robot_2 unhealthy 20
      for s in base_station channel_emulator robot_0; do [ "$(health "$s")" = healthy ] || fail "$s not healthy"; done
      log "robot_2 frozen: unhealthy ($(docker inspect -f '{{json .State.Health.Log}}' "$(container robot_2)" | python3 -c 'import json, sys; print(json.load(sys.stdin)[-1]["Output"].strip())')), the others healthy"
      docker kill "$(container robot_2)" >/dev/null
      lost_expected="[1,2]"
    else
      log "note: the engine's processes are not visible here: the frozen-node health check is not tested"
      lost_expected="[1]"
    fi
    code=$(wait_exit base_station 240)
    [ "$code" = 0 ] || fail "base_station exited with $code after the kill"
    for s in channel_emulator robot_0; do c=$(timeout 60 docker wait "$(container "$s")"); [ "$c" = 0 ] || fail "$s exited with $c"; done
    results_out
    python3 - "$tmp/docker/summary.json" "$lost_expected" "$steps" <<'EOF' || fail "summary.json does not record the loss"
import json, sys
s = json.load(open(sys.argv[1]))
lost = json.loads(sys.argv[2])
assert s["lost_robots"] == lost, f"lost_robots {s['lost_robots']} != {lost}"
at = {r["robot"]: r["lost_at_step"] for r in s["per_robot"]}
assert at[0] is None, f"robot 0 lost at {at[0]}"
for r in lost:
    assert at[r] is not None and 1 <= at[r] < int(sys.argv[3]), f"robot {r} lost_at_step {at[r]}"
assert s["steps"] == int(sys.argv[3])
print(f"docker_e2e[kill]: lost_robots {s['lost_robots']}, lost_at_step {[at[r] for r in lost]} of {s['steps']}", file=sys.stderr)
EOF
    [ "$(wc -l <"$tmp/docker/metrics.csv")" -eq $((steps + 1)) ] || fail "metrics.csv does not have $steps steps"
    ;;
  secure)
    "$repo/scripts/make_pki.sh" "$tmp/pki" "$repo/scenarios/paper.yaml" >/dev/null || fail "make_pki.sh failed"
    # The containers run as uid 10001; the keys are their owner's only.
    if [ "$(id -u)" -eq 0 ]; then chown -R 10001:10001 "$tmp/pki"; else chmod -R a+rX "$tmp/pki"; fi
    compose_file="$tmp/compose.yml"
    "$repo/docker/compose_for.sh" "$repo/scenarios/paper.yaml" --secure "$tmp/pki" >"$compose_file"
    run_compose
    nodes_exit_ok
    for s in base_station channel_emulator robot_0 robot_1 robot_2; do
      dc logs --no-color "$s" 2>&1 | grep "DDS-Security: identity $s" >/dev/null || fail "$s did not run with DDS-Security"
    done
    results_out
    same_as_cas_sim "$repo/scenarios/paper.yaml"
    ;;
  team8)
    scenario="$here/eight_robots.yaml"
    compose_file="$tmp/compose.yml"
    "$repo/docker/compose_for.sh" "$scenario" >"$compose_file"
    [ "$(dc config --services | grep -c '^robot_')" -eq 8 ] || fail "compose_for.sh did not write 8 robot services"
    run_compose
    nodes_exit_ok
    results_out
    same_as_cas_sim "$scenario"
    ;;
esac
log "pass"
