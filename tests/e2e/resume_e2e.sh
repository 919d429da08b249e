#!/usr/bin/env bash
# End-to-end tests of restarts with nothing lost (README, "Faults"): the paper
# run under scripts/run_local.sh --restart-on-crash, a node killed -9 and
# started again with --resume; the results must be byte-identical to
# cas_sim's. One case per call:
#   tests/e2e/resume_e2e.sh BUILD_DIR CASE
# Cases:
#   robot      robot 1 killed (SIGKILL, by the test hook CAS_TEST_CRASH_AT: a
#              kill from this script raced the run) at a step drawn from a
#              fixed seed
#   emulator   the channel emulator killed likewise
#   base       the base station killed likewise
#   twice      two kills in one run: robot 1, then the base station
#   shared     robot 1 killed in a run with assessment.share_measurements
#              (the restarted robot also needs the others' reports again)
#   torn       robot 1 and later the base station die halfway through writing
#              a checkpoint (CAS_TEST_CRASH_IN_CHECKPOINT): the torn
#              temporary files are never used, and are removed
#   kill_NODE_POINT  NODE (robot = robot 1, emulator, base) killed with
#              SIGKILL at a chosen point, deterministically (the test hook
#              CAS_TEST_CRASH_AT, not a race): `first`, `middle`, `last`
#              (steps 1, 75 and 150 of 150: a robot after its checkpoint of
#              the step, before its map went out; the emulator with robot 0's
#              map of the step in, not forwarded; the base station with the
#              step in its files, not in its checkpoint), `final` (the final
#              command in, or for the base station out, nothing recorded),
#              `finished` (the node's record of the end written, its goodbye
#              not said, or for the base station its results not written)
#              and `summary` (the base station after writing summary.json)
#   refused    checkpoints that must not be used: another run's, another
#              node's, a torn one, and --resume without --checkpoint-dir:
#              each refused with exit 2 and a message naming the file and why
# Each run checks metrics.csv and trajectories.csv against cas_sim, summary.json
# against cas_sim's (all but the wall-clock fields and the restarts record),
# the restarts record, clean logs, and that nothing is left: no process, no
# shared-memory file, no checkpoint or temporary file.
. "$(dirname "$0")/lib.sh"

paper=$src/scenarios/paper.yaml
seed=7
out=$work/dds
sets=()
[ "$case_name" = shared ] && sets=(--set assessment.share_measurements=true)
sim --scenario "$paper" --seed $seed "${sets[@]}" --out "$work/sim"

start_run() {  # start_run DOMAIN [ENV=VALUE...]: the run in the background
  local d=$1; shift
  env "$@" "$src/scripts/run_local.sh" "$paper" --seed $seed "${sets[@]}" --domain "$d" --out "$out" --build-dir "$build" \
    --restart-on-crash -- --peer-grace 10 >"$work/run.out" 2>"$work/run.err" &
  pids+=($!)
  run_pid=$!
}
rows() { [ -f "$out/metrics.csv" ] && wc -l <"$out/metrics.csv" || echo 0; }
# A step in [20, 120] drawn from a fixed seed per case.
pick() { python3 -c "import random; print(random.Random('$1').randint(20, 120))"; }
finish() {  # finish DOMAIN NODE...: the run ends well, results identical, nothing left
  local d=$1; shift
  wait "$run_pid" || { cat "$work/run.err" >&2; tail -n 5 "$out"/logs/*.log >&2; fail "run_local.sh failed"; }
  same "$work/sim" "$out"
  python3 - "$work/sim/summary.json" "$out/summary.json" "$@" <<'PY' || fail "summary.json differs from cas_sim's or the restarts record is wrong"
import json, sys
sim, dds, nodes = json.load(open(sys.argv[1])), json.load(open(sys.argv[2])), sys.argv[3:]
wall = {"wall_seconds", "argv", "discovery_seconds", "steps_per_second", "step_seconds_median", "domain", "run_id",
        "restarts", "checkpoints", "decode_failures"}
if dds.get("decode_failures", 0) != 0:
    print("decode failures:", dds["decode_failures"], file=sys.stderr)
    sys.exit(1)
a = {k: v for k, v in sim.items() if k not in wall}
b = {k: v for k, v in dds.items() if k not in wall}
if a != b:
    print("differs:", {k: (a.get(k), b.get(k)) for k in set(a) | set(b) if a.get(k) != b.get(k)}, file=sys.stderr)
    sys.exit(1)
r = dds["restarts"]
got = sorted(n["node"] for n in r["nodes"] for _ in range(n["count"]))
print("restarts:", json.dumps(r), file=sys.stderr)
if got != sorted(nodes) or r["count"] != len(nodes):
    print("expected restarts of", nodes, "got", got, file=sys.stderr)
    sys.exit(1)
PY
  [ "$(json "$out/summary.json" "['rejected_messages']")" = 0 ] || fail "rejected messages"
  [ "$(json "$out/summary.json" "['late_messages']")" = 0 ] || fail "late messages"
  # The peers of a killed process find its shared-memory port dead and
  # remove it: three Fast DDS warnings that name that port, expected after a
  # kill -9 and no loss of the live processes' data (that would show as a
  # node error, and in the byte-for-byte comparison above). Anything else fails.
  # And a restarted node may take its dead predecessor's participant id and
  # ports: until the peers drop the dead one's readers (its lease), their
  # writers' samples and heartbeats to those readers reach the new process,
  # which has no such reader and says so. Allowed in a restarted node's log
  # after its restart only (clean_logs allows them after a node ended).
  local f
  mkdir -p "$work/filtered"
  for f in "$out"/logs/*.log; do
    grep -v -E 'SHM Port [0-9]+ failure: the port is marked as not ok!|Existing Port [0-9]+ \([0-9a-f]+\) NOT Healthy|Port [0-9]+ \([0-9a-f]+\) Removed' "$f" |
      awk '/^run_local.sh: restarted with --resume/ { restarted = 1 }
           restarted && /No Reader accepts this message|Data received when NO readers are listening/ { next }
           { print }' >"$work/filtered/$(basename "$f")" || true
  done
  clean_logs "$work"/filtered/*.log
  [ ! -e "$out/checkpoints" ] || fail "checkpoints left: $(ls -la "$out/checkpoints")"
  [ -z "$(find "$work" -name '*.tmp.*')" ] || fail "temporary files left: $(find "$work" -name '*.tmp.*')"
  no_leftovers "$d"
}

case "$case_name" in
  robot|shared)
    d=40; [ "$case_name" = shared ] && d=45
    start_run $d CAS_TEST_CRASH_AT="robot_1:step:$(pick "$case_name")"
    finish $d robot_1
    ;;
  emulator)
    d=41
    start_run $d CAS_TEST_CRASH_AT="channel_emulator:step:$(pick emulator)"
    finish $d channel_emulator
    ;;
  base)
    d=42
    start_run $d CAS_TEST_CRASH_AT="base_station:step:$(pick base)"
    finish $d base_station
    ;;
  twice)
    d=43
    s1=$(pick twice)
    start_run $d CAS_TEST_CRASH_AT="robot_1:step:$s1,base_station:step:$((s1 + 15))"
    finish $d robot_1 base_station
    ;;
  torn)
    d=44
    s1=$(pick torn)
    start_run $d CAS_TEST_CRASH_IN_CHECKPOINT="robot_1:$s1,base_station:$((s1 + 20))"
    finish $d robot_1 base_station
    grep -q "removed .*robot_1.ckpt.tmp.*cut short (never used)" "$out/logs/robot_1.log" ||
      fail "robot 1 did not find its torn temporary file"
    grep -q "removed .*base_station.ckpt.tmp.*cut short (never used)" "$out/logs/base_station.log" ||
      fail "the base station did not find its torn temporary file"
    grep -q "resuming from checkpoint .*robot_1.ckpt (after step $((s1 - 1)))" "$out/logs/robot_1.log" ||
      fail "robot 1 did not resume from the checkpoint before the torn one"
    ;;
  refused)
    d=46
    ck=$work/ck
    # A short run whose robot 0 dies halfway through its checkpoint of step 5
    # leaves that robot's checkpoint of step 4 (and a torn temporary file).
    CAS_TEST_CRASH_IN_CHECKPOINT=robot_0:5 "$src/scripts/run_local.sh" "$paper" --seed $seed --set steps=10 \
      --domain $d --out "$out" --build-dir "$build" -- --checkpoint-dir "$ck" >"$work/run.out" 2>&1 || true
    [ -f "$ck/robot_0.ckpt" ] || fail "no checkpoint left by the crashed robot: $(ls -la "$ck")"
    refuse() {  # refuse WHY ARGS...: robot_agent ARGS exits 2 saying WHY
      local why=$1 rc=0; shift
      "$build/robot_agent/robot_agent" --scenario "$paper" --domain $d --set steps=10 "$@" 2>"$work/refused.log" || rc=$?
      [ "$rc" -eq 2 ] || fail "exit $rc, expected 2, for $*: $(tail -n 2 "$work/refused.log")"
      grep -q -- "$why" "$work/refused.log" || fail "no clear message ($why) for $*: $(tail -n 2 "$work/refused.log")"
    }
    refuse "checkpoint $ck/robot_0.ckpt refused: it is of run .*, not of this run" \
      --seed 8 --id 0 --checkpoint-dir "$ck" --resume
    cp "$ck/robot_0.ckpt" "$ck/robot_2.ckpt"
    refuse "checkpoint $ck/robot_2.ckpt refused: it is the checkpoint of robot_0, not of robot_2" \
      --seed $seed --id 2 --checkpoint-dir "$ck" --resume
    head -c 40 "$ck/robot_0.ckpt" >"$ck/torn" && mv "$ck/torn" "$ck/robot_0.ckpt"
    refuse "checkpoint $ck/robot_0.ckpt refused: .*(torn or truncated)" --seed $seed --id 0 --checkpoint-dir "$ck" --resume
    refuse "--resume needs --checkpoint-dir" --seed $seed --id 0 --resume
    # The refused robots wrote nothing and removed nothing but the torn temporary file.
    [ -z "$(find "$ck" -name '*.tmp.*')" ] || fail "temporary file left: $(ls "$ck")"
    no_leftovers $d
    ;;
  kill_*)
    rest=${case_name#kill_}
    who=${rest%%_*} point=${rest#*_}
    case "$who" in
      robot) node=robot_1 ;;
      emulator) node=channel_emulator ;;
      base) node=base_station ;;
      *) fail "unknown node in $case_name" ;;
    esac
    case "$point" in
      first) at=step:1 ;;
      middle) at=step:75 ;;
      last) at=step:150 ;;
      final | finished | summary) at=$point ;;
      *) fail "unknown point in $case_name" ;;
    esac
    # One domain per case: 60 + its place in this list.
    cases=(robot_first robot_middle robot_last robot_final robot_finished
           emulator_first emulator_middle emulator_last emulator_final emulator_finished
           base_first base_middle base_last base_final base_finished base_summary)
    d=""
    for i in "${!cases[@]}"; do [ "${cases[$i]}" = "$rest" ] && d=$((60 + i)); done
    [ -n "$d" ] || fail "unknown case $case_name"
    start_run $d CAS_TEST_CRASH_AT="$node:$at"
    finish $d "$node"
    grep -q "CAS_TEST_CRASH_AT: $node killing itself (SIGKILL) at $at" "$out/logs/$node.log" ||
      fail "$node was not killed at $at: $(tail -n 3 "$out/logs/$node.log")"
    grep -q "run_local.sh: restarted with --resume" "$out/logs/$node.log" || fail "$node was not restarted"
    ;;
  *) fail "unknown case" ;;
esac
echo "e2e $case_name: ok"
