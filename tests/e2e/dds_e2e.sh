#!/usr/bin/env bash
# End-to-end tests of the distributed system on localhost, one case per call:
#   tests/e2e/dds_e2e.sh BUILD_DIR CASE
# Every case runs on its own DDS domain, with the loopback-only profiles, and
# leaves no process behind. Cases: paper, corner, order_base_first,
# order_robots_first, order_emulator_last, kill_robot, interrupt, two_runs, malformed,
# undecodable, duplicate_id, discovery_timeout, bad_input, mcap, teardown_hang.
. "$(dirname "$0")/lib.sh"

paper=$src/scenarios/paper.yaml
corner=$src/scenarios/corner_base.yaml

# paper.yaml with 1000 steps (about 1.5 s distributed), in $work.
longer_paper() {
  local long="$work/long.yaml"
  sed -E 's/^steps: [0-9]+/steps: 1000/' "$paper" >"$long"
  grep -q '^steps: 1000' "$long" || fail "could not set steps in $long"
  echo "$long"
}

case "$case_name" in
  paper)  # distributed == cas_sim, bit for bit, and nothing leaves the loopback
    sim --scenario "$paper" --seed 1 --out "$work/sim"
    "$src/dds/check_loopback.sh" "$src/scripts/run_local.sh" "$paper" --seed 1 --domain 161 \
      --out "$work/dds" --build-dir "$build" >"$work/run.log" 2>&1 || { cat "$work/run.log" >&2; fail "run_local failed"; }
    same "$work/sim" "$work/dds"
    grep -q "PASS" "$work/run.log" || fail "loopback check did not pass"
    [ "$(json "$work/dds/summary.json" "['lost_robots']")" = "[]" ] || fail "robots lost"
    ;;
  shared)  # robots that share measurements read every robot's reports
    sim --scenario "$paper" --seed 2 --set assessment.share_measurements=true --out "$work/sim"
    "$src/scripts/run_local.sh" "$paper" --seed 2 --set assessment.share_measurements=true --domain 173 \
      --out "$work/dds" --build-dir "$build" >/dev/null
    same "$work/sim" "$work/dds"
    ;;
  horizon)  # the look-ahead planner, with shared measurements (it pools the others' poses)
    set_h=(--set planner.strategy=horizon --set planner.horizon.connect_weight=10 --set assessment.share_measurements=true)
    sim --scenario "$paper" --seed 3 "${set_h[@]}" --out "$work/sim"
    "$src/scripts/run_local.sh" "$paper" --seed 3 "${set_h[@]}" --domain 200 --out "$work/dds" \
      --build-dir "$build" >/dev/null
    same "$work/sim" "$work/dds"
    [ "$(json "$work/dds/summary.json" "['strategy']")" = horizon ] || fail "not the horizon planner"
    # ... and planning for the exact error probability instead of the bound.
    set_h+=(--set planner.horizon.objective=error_probability)
    sim --scenario "$paper" --seed 3 "${set_h[@]}" --out "$work/sim_exact"
    "$src/scripts/run_local.sh" "$paper" --seed 3 "${set_h[@]}" --domain 201 --out "$work/dds_exact" \
      --build-dir "$build" >/dev/null
    same "$work/sim_exact" "$work/dds_exact"
    cmp -s "$work/sim/trajectories.csv" "$work/sim_exact/trajectories.csv" && fail "the objective changed nothing"
    ;;
  corner)
    sim --scenario "$corner" --seed 11 --out "$work/sim"
    "$src/scripts/run_local.sh" "$corner" --seed 11 --domain 162 --out "$work/dds" --build-dir "$build" >/dev/null
    same "$work/sim" "$work/dds"
    ;;
  order_base_first|order_robots_first|order_emulator_last)
    d=$((163 + RANDOM % 3)); [ "$case_name" = order_base_first ] && d=163
    [ "$case_name" = order_robots_first ] && d=164; [ "$case_name" = order_emulator_last ] && d=165
    sim --scenario "$paper" --seed 5 --steps 60 --out "$work/sim"
    args=(--seed 5 --set steps=60)
    case "$case_name" in
      order_base_first)
        base "$paper" $d "$work/dds" "${args[@]}"; sleep 1
        emu "$paper" $d "${args[@]}"; sleep 0.5
        for i in 0 1 2; do robot "$paper" $d $i "${args[@]}"; done ;;
      order_robots_first)
        for i in 0 1 2; do robot "$paper" $d $i "${args[@]}"; done; sleep 1
        base "$paper" $d "$work/dds" "${args[@]}"; sleep 0.5
        emu "$paper" $d "${args[@]}" ;;
      order_emulator_last)
        robot "$paper" $d 2 "${args[@]}"; base "$paper" $d "$work/dds" "${args[@]}"
        robot "$paper" $d 0 "${args[@]}"; robot "$paper" $d 1 "${args[@]}"; sleep 1.5
        emu "$paper" $d "${args[@]}" ;;
    esac
    all_ok base emulator robot_0 robot_1 robot_2
    same "$work/sim" "$work/dds"
    ;;
  kill_robot)  # robot 1 killed mid-run: the run completes and records the loss
    d=166
    emu "$paper" $d; base "$paper" $d "$work/dds" --step-timeout 3
    robot "$paper" $d 0; robot "$paper" $d 2
    # Killed by its own test hook at step 40 (SIGKILL, as kill -9): a kill
    # from this script once metrics.csv showed step 40 raced the run, which
    # finishes its 150 steps in about 0.1 s after discovery, and sometimes
    # landed after the robot's last step (CI, stop 27).
    t0=$(date +%s)
    CAS_TEST_CRASH_AT=robot_1:step:40 robot "$paper" $d 1
    wait_pid base; t1=$(date +%s)
    [ "$rc" -eq 0 ] || { cat "$work/base.log" >&2; fail "base_station exited with $rc"; }
    wait_pid robot_1
    [ "$rc" -eq 137 ] || fail "robot 1 exited with $rc, not killed by its hook: $(tail -n 3 "$work/robot_1.log")"
    grep -q "CAS_TEST_CRASH_AT: robot_1 killing itself (SIGKILL) at step:40" "$work/robot_1.log" ||
      fail "robot 1 was not killed at step 40: $(tail -n 3 "$work/robot_1.log")"
    [ $((t1 - t0)) -le 30 ] || fail "the run took $((t1 - t0)) s after the kill"
    all_ok emulator robot_0 robot_2
    [ "$(json "$work/dds/summary.json" "['lost_robots']")" = "[1]" ] || fail "loss not recorded: $(cat "$work/dds/summary.json")"
    [ "$(json "$work/dds/summary.json" "['steps']")" = "150" ] || fail "run did not finish"
    [ "$(wc -l <"$work/dds/metrics.csv")" -eq 151 ] || fail "metrics.csv incomplete"
    lost=$(json "$work/dds/summary.json" "['per_robot'][1]['lost_at_step']")
    [ "$lost" -ge 40 ] && [ "$lost" -le 42 ] || fail "lost_at_step $lost, killed at step 40"
    grep -q "robot 1 lost" "$work/base.log" || fail "no loss message in the base station log"
    ;;
  teardown_hang)  # a node whose DDS teardown deadlocks (as Fast DDS 2.9's can) still exits with its outcome
    d=179
    sim --scenario "$paper" --seed 4 --steps 40 --out "$work/sim"
    args=(--seed 4 --set steps=40 --teardown-timeout 1)
    emu "$paper" $d "${args[@]}"; robot "$paper" $d 0 "${args[@]}"; robot "$paper" $d 2 "${args[@]}"
    CAS_TEST_HANG_IN_TEARDOWN=robot_1,base_station base "$paper" $d "$work/dds" "${args[@]}"
    CAS_TEST_HANG_IN_TEARDOWN=robot_1,base_station robot "$paper" $d 1 "${args[@]}"
    all_ok base emulator robot_0 robot_1 robot_2
    same "$work/sim" "$work/dds"
    for n in base robot_1; do
      grep -q "CAS_TEST_HANG_IN_TEARDOWN: .* blocks in its teardown" "$work/$n.log" || fail "$n did not block: $(tail -n 2 "$work/$n.log")"
      grep -q "teardown did not end within 1.0 s .*exiting with status 0" "$work/$n.log" ||
        fail "$n: no clear message: $(tail -n 2 "$work/$n.log")"
    done
    for n in emulator robot_0 robot_2; do
      if grep -q "teardown did not end" "$work/$n.log"; then fail "$n: a teardown that ended was reported stuck"; fi
    done
    ;;
  interrupt)  # Ctrl-C on run_local.sh: every process stops, no shared memory is left
    d=174
    rc=0 t0=$EPOCHREALTIME
    timeout -s INT 4 "$src/scripts/run_local.sh" "$paper" --domain $d --set steps=100000 --out "$work/dds" \
      --build-dir "$build" >/dev/null 2>"$work/run.log" || rc=$?
    took="run_local.sh exited $rc after $(awk -v a="$t0" -v b="$EPOCHREALTIME" 'BEGIN { printf "%.2f", b - a }') s"
    [ "$rc" -ne 0 ] || fail "run_local.sh exited 0 when interrupted"
    grep -q "interrupted" "$work/run.log" || fail "no message: $(cat "$work/run.log")"
    sleep 0.5
    if pgrep -f -- "--domain $d" >/dev/null; then
      # What the processes were doing, and whether they end on their own
      # (run_local.sh should have waited for them): for the diagnosis.
      left=$(ps -o pid,pgid,stat,etimes,args -p "$(pgrep -d, -f -- "--domain $d")" 2>&1)
      gone="still running 5 s later"
      for _ in $(seq 50); do pgrep -f -- "--domain $d" >/dev/null || { gone="gone within 5 s"; break; }; sleep 0.1; done
      fail "processes left ($took; $gone):"$'\n'"$left"
    fi
    # The run's own Discovery Server stops with it.
    port=$(sed -nE 's/.*UDPv4:\[127\.0\.0\.1\]:([0-9]+).*/\1/p' "$work/dds/logs/discovery_server.log")
    [ -n "$port" ] || fail "no discovery server was started: $(cat "$work/dds/logs/discovery_server.log")"
    if pgrep -f -- "fast-discovery-server .*-p $port " >/dev/null; then fail "the discovery server was left running"; fi
    no_leftovers $d
    ;;
  two_runs)  # two runs at once on two domains do not interfere
    sim --scenario "$paper" --seed 21 --out "$work/sim_a"
    sim --scenario "$corner" --seed 22 --out "$work/sim_b"
    "$src/scripts/run_local.sh" "$paper" --seed 21 --domain 167 --out "$work/a" --build-dir "$build" >/dev/null &
    pa=$!; pids+=($pa)
    "$src/scripts/run_local.sh" "$corner" --seed 22 --domain 168 --out "$work/b" --build-dir "$build" >/dev/null &
    pb=$!; pids+=($pb)
    wait $pa || fail "run a failed"
    wait $pb || fail "run b failed"
    same "$work/sim_a" "$work/a"
    same "$work/sim_b" "$work/b"
    ;;
  malformed)  # malformed samples are dropped and counted; the run is unchanged
    d=169
    # Injected while the run goes on: long enough for the injector's
    # discovery and a heartbeat's repair (see undecodable).
    long=$(longer_paper)
    sim --scenario "$long" --seed 3 --out "$work/sim"
    emu "$long" $d --seed 3; base "$long" $d "$work/dds" --seed 3
    for i in 0 1 2; do robot "$long" $d $i --seed 3; done
    "$build/dds/dds_inject" --domain $d --scenario "$long" --seed 3 --count 4 >"$work/inject.log" 2>&1 || { cat "$work/inject.log" >&2; fail "injector failed"; }
    all_ok base emulator robot_0 robot_1 robot_2
    same "$work/sim" "$work/dds"
    n=$(json "$work/dds/summary.json" "['rejected_messages']")
    [ "$n" -ge 20 ] || fail "base station counted $n rejected messages, expected >= 20"
    m=$(sed -nE 's/.*run finished: .* ([0-9]+) malformed.*/\1/p' "$work/emulator.log")
    [ "${m:-0}" -ge 12 ] || fail "channel emulator dropped ${m:-0} malformed maps, expected 12"
    # Logged at a bounded rate: a burst of 10, then one line a second.
    l=$(grep -c "dropped a malformed decision map" "$work/emulator.log" || true)
    [ "$l" -le 11 ] || fail "channel emulator logged $l lines for $m malformed maps"
    ;;
  undecodable)  # payloads that do not decode (bad CDR) are dropped and counted by every node; the run is unchanged
    d=24
    # The injector writes once its writers matched every node's readers, but
    # a reader that has not yet matched the injector's writer drops the first
    # send, which a heartbeat (100 ms) repairs: the 150 steps (0.2 s) could
    # end before that (seen once). 1000 steps (about 1.5 s) leave it time.
    long=$(longer_paper)
    sim --scenario "$long" --seed 6 --out "$work/sim"
    # The injector first: it writes once every node's readers matched it.
    start inject "$build/dds/dds_inject" --domain $d --scenario "$long" --seed 6 --count 4 --undecodable
    emu "$long" $d --seed 6; base "$long" $d "$work/dds" --seed 6
    for i in 0 1 2; do robot "$long" $d $i --seed 6; done
    all_ok inject base emulator robot_0 robot_1 robot_2
    same "$work/sim" "$work/dds"
    # Each node counts each bad sample it took, and a sample that stayed in a
    # reader's history would be counted again and again. Step commands: 4 at
    # each robot; the run's end: 4 at the emulator; transmissions (keyless,
    # decoded once; a keyed type is decoded twice, see cas_dds::
    # decode_failures): 4 at the base station; the base station's Hello: 1 to
    # 4 at every node (keep last 1: a reader that takes late finds only the
    # last one).
    within() { [ "${1:-0}" -ge "$2" ] && [ "${1:-0}" -le "$3" ] || fail "$4 counted ${1:-0} decode failures, expected $2 to $3"; }
    within "$(json "$work/dds/summary.json" "['decode_failures']")" 5 8 "base station"
    within "$(sed -nE 's/.*run finished: .* ([0-9]+) decode failures.*/\1/p' "$work/emulator.log")" 5 8 "channel emulator"
    for i in 0 1 2; do
      within "$(sed -nE 's/.*run finished after step [0-9]+ \(([0-9]+) decode failures.*/\1/p' "$work/robot_$i.log")" 5 8 "robot $i"
    done
    [ "$(json "$work/dds/summary.json" "['rejected_messages']")" = 0 ] || fail "undecodable samples counted as malformed"
    ;;
  duplicate_id)  # a second robot with the same id refuses to run
    d=170
    robot "$paper" $d 0 --discovery-timeout 20
    sleep 1
    rc=0; "$build/robot_agent/robot_agent" --scenario "$paper" --domain $d --id 0 2>"$work/dup.log" >/dev/null || rc=$?
    [ "$rc" -eq 3 ] || { cat "$work/dup.log" >&2; fail "duplicate exited with $rc, expected 3"; }
    grep -q "duplicate identity" "$work/dup.log" || fail "no clear message: $(cat "$work/dup.log")"
    sleep 0.5
    kill -0 "$pid_robot_0" 2>/dev/null || fail "the original robot 0 stopped too: $(cat "$work/robot_0.log")"
    # Robots run under SCHED_BATCH (policy 3 in /proc/PID/stat), every thread
    # of the process; --scheduling normal keeps the default (0); a typo exits 2.
    for task in /proc/"$pid_robot_0"/task/*; do
      [ "$(awk '{print $41}' "$task/stat")" = 3 ] || fail "robot 0's thread ${task##*/} is not SCHED_BATCH"
    done
    robot "$paper" $d 1 --scheduling normal --discovery-timeout 20
    sleep 0.5
    for task in /proc/"$pid_robot_1"/task/*; do
      [ "$(awk '{print $41}' "$task/stat")" = 0 ] || fail "robot 1 (--scheduling normal) has a thread of another policy"
    done
    rc=0; "$build/robot_agent/robot_agent" --scenario "$paper" --domain $d --id 2 --scheduling fast 2>"$work/sched.log" >/dev/null || rc=$?
    [ "$rc" -eq 2 ] || fail "--scheduling fast exited with $rc, expected 2"
    grep -q "scheduling" "$work/sched.log" || fail "no clear message: $(cat "$work/sched.log")"
    ;;
  discovery_timeout)  # a participant that never appears: clear message, non-zero exit
    d=171
    rc=0; "$build/base_station/base_station" --scenario "$paper" --domain $d --out "$work/x" --discovery-timeout 2 \
      2>"$work/base.log" >/dev/null || rc=$?
    [ "$rc" -eq 1 ] || fail "base_station exited with $rc"
    for who in "robot 0 (never seen)" "robot 1 (never seen)" "robot 2 (never seen)" "channel_emulator (never seen)"; do
      grep -qF "$who" "$work/base.log" || fail "timeout message does not name '$who': $(cat "$work/base.log")"
    done
    [ ! -e "$work/x" ] || fail "results folder created without a run"
    rc=0; "$build/robot_agent/robot_agent" --scenario "$paper" --domain $d --id 1 --discovery-timeout 2 \
      2>"$work/robot.log" >/dev/null || rc=$?
    [ "$rc" -eq 1 ] || fail "robot_agent exited with $rc"
    grep -q "channel_emulator" "$work/robot.log" || fail "message: $(cat "$work/robot.log")"
    ;;
  bad_input)  # bad scenario, id or flags: exit 2 with a message, nothing written
    d=172
    printf 'seed: 1\nsteps: 0\n' >"$work/bad.yaml"
    for exe in "channel_emulator/channel_emulator" "robot_agent/robot_agent --id 0" "base_station/base_station --out $work/o"; do
      rc=0; $build/$exe --scenario "$work/bad.yaml" --domain $d 2>"$work/err.log" >/dev/null || rc=$?
      [ "$rc" -eq 2 ] || fail "$exe: exit $rc on a bad scenario"
      grep -q "bad.yaml:2" "$work/err.log" || fail "$exe: message $(cat "$work/err.log")"
    done
    [ ! -e "$work/o" ] || fail "results written for a bad scenario"
    rc=0; "$build/robot_agent/robot_agent" --scenario "$paper" --domain $d --id 7 2>"$work/err.log" >/dev/null || rc=$?
    [ "$rc" -eq 2 ] || fail "robot id 7: exit $rc"
    grep -q "out of range" "$work/err.log" || fail "robot id 7: $(cat "$work/err.log")"
    rc=0; CAS_DOMAIN=banana "$build/robot_agent/robot_agent" --scenario "$paper" --id 0 2>"$work/err.log" >/dev/null || rc=$?
    [ "$rc" -eq 2 ] || fail "bad CAS_DOMAIN: exit $rc ($(cat "$work/err.log"))"
    rc=0; "$src/scripts/run_local.sh" "$paper" --domain $d --out "$work/o" --build-dir "$build" --discovery multicast \
      2>"$work/err.log" >/dev/null || rc=$?
    [ "$rc" -eq 2 ] || fail "run_local.sh --discovery multicast: exit $rc"
    grep -q "discovery must be 'server' or 'simple'" "$work/err.log" || fail "run_local.sh: $(cat "$work/err.log")"
    [ ! -e "$work/o" ] || fail "run_local.sh wrote results for a bad flag"
    ;;
  mcap)  # the recording: the distributed run's run.mcap is cas_sim's, both read by @mcap/core; --no-record
    sim --scenario "$paper" --seed 4 --out "$work/sim"
    "$src/scripts/run_local.sh" "$paper" --seed 4 --domain 176 --out "$work/dds" --build-dir "$build" \
      >"$work/run.log" 2>&1 || { cat "$work/run.log" >&2; fail "run_local failed"; }
    same "$work/sim" "$work/dds"  # run.mcap and field.csv too
    . "$src/tests/tools/mcap_reader.sh"
    if mcap_reader_install "$build"; then
      for d in sim dds; do
        mcap_check "$work/$d/run.mcap" --metrics "$work/$d/metrics.csv" --robots 3 >/dev/null || fail "$d/run.mcap: @mcap/core"
      done
    else
      echo "e2e mcap: no @mcap/core (npm): the reader check is skipped, the cmp was done" >&2
    fi
    # The nodes by hand: the base station with --no-record writes no recording.
    d=177
    emu "$paper" $d --set steps=5; base "$paper" $d "$work/none" --set steps=5 --no-record
    for i in 0 1 2; do robot "$paper" $d $i --set steps=5; done
    all_ok base emulator robot_0 robot_1 robot_2
    [ -s "$work/none/metrics.csv" ] || fail "--no-record: no metrics.csv"
    [ -z "$(find "$work/none" -name 'run.mcap*')" ] || fail "--no-record: a recording was written"
    no_leftovers 176 177
    ;;
  live)  # the base station's live stream (--live): the reference client gets the distributed run's recording, whole
    . "$src/tests/tools/mcap_reader.sh"
    live_client_install "$build" || { echo "e2e live: no @foxglove/ws-protocol (npm): skipped" >&2; exit 77; }
    export NODE_PATH="$build/npm/node_modules"
    d=178
    sim --scenario "$paper" --seed 5 --steps 40 --out "$work/sim"
    emu "$paper" $d --seed 5 --set steps=40
    base "$paper" $d "$work/dds" --seed 5 --set steps=40 --live 127.0.0.1:0 --live-wait --pace 40
    for i in 0 1 2; do robot "$paper" $d $i --seed 5 --set steps=40; done
    port=$(live_port "$work/base.log") || { cat "$work/base.log" >&2; fail "the base station does not serve"; }
    node "$src/tests/tools/check_live.js" listen "ws://127.0.0.1:$port/" "$work/live.json" || fail "the live client"
    all_ok base emulator robot_0 robot_1 robot_2
    clean_logs "$work"/*.log
    same "$work/sim" "$work/dds"
    node "$src/tests/tools/check_live.js" compare "$work/live.json" "$work/dds/run.mcap" --complete >/dev/null ||
      fail "the stream is not the recording"
    grep -q "live: ws://127.0.0.1:$port/" "$work/base.log" || fail "no live address logged"
    no_leftovers 178
    ;;
  *) fail "unknown case" ;;
esac
echo "e2e $case_name: ok"
