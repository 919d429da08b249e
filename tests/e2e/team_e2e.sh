#!/usr/bin/env bash
# End-to-end tests of the distributed system at other team sizes than the
# shipped three robots, one case per call:
#   tests/e2e/team_e2e.sh BUILD_DIR CASE
# Cases: team1, team4_corners, team8_shared, large, order8_robots_first,
# order8_base_first, order8_emulator_last, team32, team64, load, kill16.
# run_local.sh gives each run its own Discovery Server (the default); the
# order8 cases start the nodes by hand with the profile's unicast discovery.
# Each runs on its own DDS domain with the loopback-only profiles, compares
# with cas_sim byte for byte where the run is deterministic, and checks that
# the logs hold no Fast DDS warning and nothing is left behind.
. "$(dirname "$0")/lib.sh"

run() {  # run DOMAIN OUT SCENARIO [ARGS...]: scripts/run_local.sh, timed
  local d=$1 out=$2 sc=$3; shift 3
  local t0=$SECONDS
  "$src/scripts/run_local.sh" "$sc" --domain "$d" --out "$out" --build-dir "$build" "$@" >"$work/run.log" 2>&1 ||
    { cat "$work/run.log" >&2; tail -n 3 "$out"/logs/*.log >&2; fail "run_local.sh failed"; }
  echo "e2e $case_name: run_local.sh took $((SECONDS - t0)) s" >&2
  clean_logs "$out"/logs/*.log
}
check_same() {  # check_same DOMAIN SCENARIO [ARGS...]: cas_sim == distributed
  local d=$1 sc=$2; shift 2
  sim --scenario "$sc" "$@" --out "$work/sim"
  run "$d" "$work/dds" "$sc" "$@"
  same "$work/sim" "$work/dds"
  [ "$(json "$work/dds/summary.json" "['lost_robots']")" = "[]" ] || fail "robots lost: $(cat "$work/dds/summary.json")"
  no_leftovers "$d"
}

case "$case_name" in
  team1)
    team "$work/t.yaml" 1
    check_same 120 "$work/t.yaml" --seed 4
    ;;
  team4_corners)  # a fourth robot: the first size that broke
    python3 - "$src/scenarios/paper.yaml" "$work/t.yaml" <<'PY'
import re, sys
text = open(sys.argv[1]).read()
corners = "".join("  - start_m: [%g, %g]\n" % c for c in [(1, 1), (29, 1), (1, 29), (29, 29)])
open(sys.argv[2], "w").write(re.sub(r"robots:.*?\nmotion:", "robots:\n" + corners + "motion:", text, flags=re.S))
PY
    check_same 121 "$work/t.yaml" --seed 2
    ;;
  team8_shared)
    team "$work/t.yaml" 8
    check_same 122 "$work/t.yaml" --seed 3 --set assessment.share_measurements=true
    ;;
  large)  # 16 robots, 10^6 cells, maps that grow large
    check_same 123 "$src/scenarios/large.yaml" --set steps=40
    ;;
  order8_robots_first|order8_base_first|order8_emulator_last)
    team "$work/t.yaml" 8
    d=124; [ "$case_name" = order8_base_first ] && d=125; [ "$case_name" = order8_emulator_last ] && d=126
    args=(--seed 5 --set steps=60)
    sim --scenario "$work/t.yaml" "${args[@]}" --out "$work/sim"
    robots() { for i in 0 1 2 3 4 5 6 7; do robot "$work/t.yaml" $d $i "${args[@]}"; done; }
    case "$case_name" in
      order8_robots_first) robots; sleep 1.5; base "$work/t.yaml" $d "$work/dds" "${args[@]}"; sleep 0.5; emu "$work/t.yaml" $d "${args[@]}" ;;
      order8_base_first) base "$work/t.yaml" $d "$work/dds" "${args[@]}"; sleep 1; emu "$work/t.yaml" $d "${args[@]}"; sleep 0.5; robots ;;
      order8_emulator_last) robots; base "$work/t.yaml" $d "$work/dds" "${args[@]}"; sleep 2; emu "$work/t.yaml" $d "${args[@]}" ;;
    esac
    all_ok base emulator robot_0 robot_1 robot_2 robot_3 robot_4 robot_5 robot_6 robot_7
    same "$work/sim" "$work/dds"
    clean_logs "$work"/*.log
    no_leftovers $d
    ;;
  team32)
    team "$work/t.yaml" 32
    check_same 127 "$work/t.yaml" --seed 6
    ;;
  team64)
    team "$work/t.yaml" 64
    check_same 128 "$work/t.yaml" --seed 7 --set steps=60
    ;;
  load)  # busy but alive is not lost: large.yaml while both cores are loaded
    burn() { local end=$((SECONDS + 90)); while [ $SECONDS -lt $end ]; do :; done; }
    burn & pids+=($!)
    burn & pids+=($!)
    check_same 129 "$src/scenarios/large.yaml" --set steps=40
    ;;
  kill16)  # kill -9 of one robot of 16: noticed within lease + grace, recorded
    d=130
    team "$work/t.yaml" 16
    emu "$work/t.yaml" $d --set steps=100000
    base "$work/t.yaml" $d "$work/dds" --set steps=100000
    for i in $(seq 0 15); do robot "$work/t.yaml" $d "$i" --set steps=100000; done
    for _ in $(seq 600); do
      [ -f "$work/dds/metrics.csv" ] && [ "$(wc -l <"$work/dds/metrics.csv")" -gt 30 ] && break
      sleep 0.05
    done
    [ "$(wc -l <"$work/dds/metrics.csv")" -gt 30 ] || fail "the run did not start: $(tail -n 3 "$work/base.log")"
    kill -9 "$pid_robot_5"
    t0=$(date +%s.%N)
    for _ in $(seq 200); do grep -q "robot 5 lost" "$work/base.log" && break; sleep 0.05; done
    t1=$(date +%s.%N)
    grep -q "robot 5 lost" "$work/base.log" || fail "robot 5 not declared lost: $(tail -n 3 "$work/base.log")"
    lag=$(python3 -c "print(round($t1 - $t0, 2))")
    echo "e2e $case_name: the kill was noticed after $lag s (liveliness lease 1 s + grace 2 s)" >&2
    python3 -c "import sys; sys.exit(0 if $lag <= 4.0 else 1)" || fail "the kill was noticed after $lag s, documented: 3 s"
    grep "robot 5 lost" "$work/base.log" | grep "no liveliness" >/dev/null || fail "loss reason: $(grep 'robot 5 lost' "$work/base.log")"
    sleep 1
    # The others run on: stop the run cleanly and check the summary.
    kill -TERM "$pid_base"; wait_pid base
    [ "$rc" -eq 130 ] || fail "base_station exited with $rc on SIGTERM"
    for i in $(seq 0 15); do [ "$i" -eq 5 ] && continue; kill -0 "$(eval echo \$pid_robot_$i)" 2>/dev/null || fail "robot $i stopped"; done
    ;;
  *) fail "unknown case" ;;
esac
echo "e2e $case_name: ok"
