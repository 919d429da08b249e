#!/usr/bin/env bash
# End-to-end tests of faults and of several runs on one DDS domain, one case
# per call:
#   tests/e2e/fault_e2e.sh BUILD_DIR CASE
# Cases:
#   two_runs_one_domain  two runs with different seeds started together on one
#                        domain: each finishes, byte-identical to its cas_sim
#   same_run_twice       the same scenario and seed twice on one domain: the
#                        second run's nodes all refuse (exit 3), the first is unchanged
#   pause                a robot stopped (SIGSTOP) past the liveliness lease and
#                        the grace time, then continued: it notices at once that
#                        it was declared lost, publishes nothing new, exits 1
#   lossy10, lossy30     10 % / 30 % of UDP datagrams dropped (Fast DDS test
#                        transport): reliable QoS repairs every sample
# Each runs with the loopback-only profiles and leaves nothing behind.
. "$(dirname "$0")/lib.sh"

paper=$src/scenarios/paper.yaml
run() {  # run NAME DOMAIN OUT ARGS...: scripts/run_local.sh in the background
  local name=$1 d=$2 out=$3; shift 3
  "$src/scripts/run_local.sh" "$paper" --domain "$d" --out "$out" --build-dir "$build" "$@" \
    >"$work/$name.out" 2>"$work/$name.err" &
  pids+=($!)
  eval "pid_$name=$!"
}

case "$case_name" in
  two_runs_one_domain)
    d=140
    sim --scenario "$paper" --seed 31 --out "$work/sim_a"
    sim --scenario "$paper" --seed 32 --out "$work/sim_b"
    # Unicast discovery: with a Discovery Server each (run_local.sh's
    # default) the two runs would never meet; here they share the domain.
    run a $d "$work/a" --seed 31 --discovery simple
    run b $d "$work/b" --seed 32 --discovery simple
    wait_pid a; [ "$rc" -eq 0 ] || { cat "$work/a.err" >&2; fail "run a exited with $rc"; }
    wait_pid b; [ "$rc" -eq 0 ] || { cat "$work/b.err" >&2; fail "run b exited with $rc"; }
    same "$work/sim_a" "$work/a"
    same "$work/sim_b" "$work/b"
    [ "$(json "$work/a/summary.json" "['run_id']")" != "$(json "$work/b/summary.json" "['run_id']")" ] || fail "same run id"
    clean_logs "$work"/a/logs/*.log "$work"/b/logs/*.log
    no_leftovers $d
    ;;
  same_run_twice)
    d=141
    # Run a is long enough to be alive while run b starts.
    sim --scenario "$paper" --seed 33 --set steps=3000 --out "$work/sim"
    run a $d "$work/a" --seed 33 --set steps=3000 --discovery simple
    # Every process of run b must be newer than its twin in run a.
    for _ in $(seq 200); do [ -f "$work/a/metrics.csv" ] && break; sleep 0.05; done
    run b $d "$work/b" --seed 33 --set steps=3000 --discovery simple
    wait_pid b
    [ "$rc" -ne 0 ] || fail "the second run exited 0"
    for n in channel_emulator base_station robot_0 robot_1 robot_2; do
      grep -q "$n failed (exit 3)" "$work/b.err" || fail "$n of run b did not refuse with exit 3: $(cat "$work/b.err")"
      grep -q "duplicate identity" "$work/b/logs/$n.log" || fail "$n of run b: no clear message"
    done
    [ ! -e "$work/b/metrics.csv" ] || fail "the refused run wrote results"
    wait_pid a; [ "$rc" -eq 0 ] || { cat "$work/a.err" >&2; fail "run a exited with $rc"; }
    same "$work/sim" "$work/a"
    no_leftovers $d
    ;;
  pause)
    d=142
    emu "$paper" $d --set steps=4000
    base "$paper" $d "$work/dds" --set steps=4000
    for i in 0 1 2; do robot "$paper" $d "$i" --set steps=4000; done
    for _ in $(seq 400); do
      [ -f "$work/dds/metrics.csv" ] && [ "$(wc -l <"$work/dds/metrics.csv")" -gt 50 ] && break
      sleep 0.05
    done
    kill -STOP "$pid_robot_1"
    for _ in $(seq 200); do grep -q "robot 1 lost" "$work/base.log" && break; sleep 0.05; done
    grep -q "robot 1 lost" "$work/base.log" || fail "the stopped robot was not declared lost"
    sleep 1
    kill -CONT "$pid_robot_1"
    t0=$(date +%s.%N)
    wait_pid robot_1
    t1=$(date +%s.%N)
    [ "$rc" -eq 1 ] || fail "the continued robot exited with $rc, expected 1: $(tail -n 3 "$work/robot_1.log")"
    grep -q "declared robot 1 lost" "$work/robot_1.log" || fail "no clear message: $(tail -n 3 "$work/robot_1.log")"
    lag=$(python3 -c "print(round($t1 - $t0, 2))")
    echo "e2e $case_name: the continued robot exited $lag s after SIGCONT" >&2
    python3 -c "import sys; sys.exit(0 if $lag <= 2.0 else 1)" || fail "it took $lag s to notice"
    all_ok base emulator robot_0 robot_2
    [ "$(json "$work/dds/summary.json" "['lost_robots']")" = "[1]" ] || fail "loss not recorded"
    [ "$(json "$work/dds/summary.json" "['rejected_messages']")" = "0" ] || fail "malformed messages reached the base station"
    # The step in progress when the robot was stopped may still reach the
    # base station after SIGCONT (a write cut short, or a sample the writer
    # repairs): its map and its link report, late. Nothing after that.
    late=$(json "$work/dds/summary.json" "['late_messages']")
    [ "$late" -le 2 ] || fail "$late late messages reached the base station: the continued robot published stale maps"
    no_leftovers $d
    ;;
  lossy10|lossy30)
    # Unicast discovery: Fast DDS 2.9's Discovery Server loses track of its
    # clients when 30 % of its datagrams are dropped (its database logs
    # "has no associated participant" and removes live peers).
    # A peer grace of 10 s: the Hello liveliness (1 s lease, asserted every
    # 250 ms) lapses whenever a second of assertions is dropped, which a
    # 40 s run at 30 % loss sees, and once a peer took longer than the
    # default 2 s to be heard again (robot 0 lost the base station at step
    # 36 and quit).
    pct=${case_name#lossy}
    d=$((143 + pct / 10))
    sim --scenario "$paper" --seed 8 --set steps=60 --out "$work/sim"
    t0=$SECONDS
    CAS_DDS_TEST_DROP_PERCENT=$pct \
      "$src/scripts/run_local.sh" "$paper" --seed 8 --set steps=60 --domain $d --out "$work/dds" --build-dir "$build" --discovery simple \
      -- --peer-grace 10 >"$work/run.log" 2>&1 || { cat "$work/run.log" >&2; tail -n 3 "$work"/dds/logs/*.log >&2; fail "run_local.sh failed"; }
    echo "e2e $case_name: 60 steps with $pct % of datagrams dropped in $((SECONDS - t0)) s" >&2
    grep -q "dropping $pct % of UDP datagrams" "$work/dds/logs/base_station.log" || fail "the test transport was not used"
    same "$work/sim" "$work/dds"
    no_leftovers $d
    ;;
  *) fail "unknown case" ;;
esac
echo "e2e $case_name: ok"
