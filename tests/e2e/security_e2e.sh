#!/usr/bin/env bash
# End-to-end tests of DDS-Security (scripts/make_pki.sh, --security DIR,
# run_local.sh --secure) on localhost, one case per call:
#   tests/e2e/security_e2e.sh BUILD_DIR CASE
# Cases, each on its own domain in 20-39: secure_paper, rogue, insider,
# forged, bad_files. Loopback profiles only, as every e2e case.
. "$(dirname "$0")/lib.sh"

paper=$src/scenarios/paper.yaml
probe=$build/dds/dds_sec_probe
pki=$work/pki
run=(--seed 4 --set steps=60)  # the run of the rogue and insider cases
make_pki() { "$src/scripts/make_pki.sh" "$pki" "$paper" >/dev/null || fail "make_pki.sh failed"; }
secure_run() {  # secure_run DOMAIN: the nodes of a secure run, in the background
  emu "$paper" "$1" "${run[@]}" --security "$pki"
  base "$paper" "$1" "$work/dds" "${run[@]}" --security "$pki"
  for i in 0 1 2; do robot "$paper" "$1" $i "${run[@]}" --security "$pki"; done
}
# A secure run logs no warning or error, and each node says it is secure.
# One exception, and only after the node's last line (its run is over and
# every acknowledgement was awaited): Fast DDS 2.9 deletes a secure writer's
# (or reader's) crypto handle before its periodic heartbeat (acknack) stops,
# so one due at that moment is not sent ("Cannot find local writer ..." /
# "Cannot find local reader ..." from SECURITY and "Cannot encrypt HEARTBEAT
# submessage" / "Cannot encrypt ACKNACK submessage" from RTPS_WRITER /
# RTPS_READER). Nothing is left to repair by then. ("No key material yet", the handshake's own noise, is
# filtered out by cas_dds; see participant.cpp.)
secure_logs_ok() {
  local f
  mkdir -p "$work/filtered"
  for f in "$@"; do
    grep -q "DDS-Security: identity" "$f" || fail "$f: the node did not run secure"
    sed 's/\x1b\[[0-9;]*m//g' "$f" |
      awk '/\] info: (run finished|robot [0-9]+: run finished|[0-9]+ steps in )/ { over = 1 }
           !(over && /(Cannot find local (writer|reader)|Cannot encrypt (HEARTBEAT|ACKNACK) submessage)/)' >"$work/filtered/${f##*/}"
  done
  clean_logs "$work"/filtered/*
  rm -rf "$work/filtered"
}
# The base station's counters of refused input: malformed, late, undecodable.
counters() {
  python3 -c "import json,sys; s=json.load(open(sys.argv[1])); print(s['rejected_messages'], s['late_messages'], s['decode_failures'])" \
    "$work/dds/summary.json"
}
# exit_2_naming WHAT TEXT CMD...: CMD exits 2 and its message contains TEXT.
exit_2_naming() {
  local what=$1 text=$2; shift 2
  rc=0; "$@" >/dev/null 2>"$work/err.log" || rc=$?
  [ "$rc" -eq 2 ] || { cat "$work/err.log" >&2; fail "$what: exit $rc, expected 2"; }
  grep -qF -- "$text" "$work/err.log" || fail "$what: the message does not say '$text': $(cat "$work/err.log")"
}

case "$case_name" in
  secure_paper)  # run_local.sh --secure == cas_sim, bit for bit, nothing off the loopback
    sim --scenario "$paper" --seed 1 --out "$work/sim"
    mkdir "$work/tmp"
    TMPDIR=$work/tmp "$src/dds/check_loopback.sh" "$src/scripts/run_local.sh" "$paper" --seed 1 --domain 20 --secure \
      --out "$work/dds" --build-dir "$build" >"$work/run.log" 2>&1 || { cat "$work/run.log" >&2; fail "run_local --secure failed"; }
    same "$work/sim" "$work/dds"
    grep -q "PASS" "$work/run.log" || fail "loopback check did not pass"
    secure_logs_ok "$work"/dds/logs/*.log
    [ -z "$(ls -A "$work/tmp" | grep cas_pki_ || true)" ] || fail "run_local.sh --secure left its PKI in $work/tmp"
    no_leftovers 20
    ;;
  rogue)  # a participant without a certificate reads nothing and changes nothing
    d=21
    make_pki
    sim --scenario "$paper" "${run[@]}" --out "$work/sim"
    "$probe" --domain $d --scenario "$paper" "${run[@]}" --rogue --seconds 60 >"$work/rogue.out" 2>"$work/rogue.log" &
    pid_rogue=$!; pids+=("$pid_rogue")
    sleep 0.5  # the rogue listens from before the run's first announcement
    secure_run $d
    all_ok base emulator robot_0 robot_1 robot_2
    kill -TERM "$pid_rogue"
    wait_pid rogue
    [ "$rc" -eq 0 ] || { cat "$work/rogue.log" >&2; fail "the rogue probe exited with $rc"; }
    same "$work/sim" "$work/dds"
    [ "$(counters)" = "0 0 0" ] || fail "the base station refused input: $(counters)"
    report=$(cat "$work/rogue.out")
    read -r parts matched samples < <(python3 -c \
      "import json,sys; r=json.loads(sys.argv[1]); print(r['participants'], r['matched'], r['samples'])" "$report") ||
      fail "no report from the rogue probe: '$report'"
    # It did hear the run's participants announce themselves (SPDP is never
    # protected: it carries their identity tokens), so it was on the right
    # domain and ports; it matched none of their endpoints.
    [ "$parts" -ge 1 ] || fail "the rogue discovered no participant at all: it tested nothing"
    [ "$matched" -eq 0 ] || fail "the rogue matched $matched endpoints of the secure run"
    [ "$samples" -eq 0 ] || fail "the rogue received $samples samples"
    secure_logs_ok "$work"/base.log "$work"/emulator.log "$work"/robot_*.log
    no_leftovers $d
    ;;
  insider)  # robot 1's identity may not write robot 0's map, a step command or another's Hello
    d=22
    # Long enough (about 2 s) for the probe to finish its refusals and its
    # handshake and match the emulator: under a loaded machine a 60-step run
    # could end first (the probe then waits 20 s for a peer that is gone).
    run=(--seed 4 --set steps=600)
    make_pki
    sim --scenario "$paper" "${run[@]}" --out "$work/sim"
    # Robot 1's certificate, with robot 1's permissions, next to the run
    # (started first, so that it is there for all of it). Its own map topic
    # is allowed and must match the emulator (it authenticated and was
    # let in); everything else here is refused.
    "$probe" --domain $d --scenario "$paper" "${run[@]}" --security "$pki" --identity robot_1 \
      --write cas_decision_map_r0 --write cas_step_command --write cas_step_status --write cas_hello_robot_0 \
      --write cas_hello_base_0 --write cas_transmission --write cas_link_report --write cas_channel_survey \
      --read cas_link_report_r0 --read cas_decision_map_r0 --allowed-write cas_decision_map_r1 \
      >"$work/insider.out" 2>"$work/insider.log" &
    pid_insider=$!; pids+=("$pid_insider")
    secure_run $d
    wait_pid insider
    cat "$work/insider.out"
    [ "$rc" -eq 0 ] || { cat "$work/insider.log" >&2; fail "the insider probe exited with $rc"; }
    [ "$(grep -c '^refused ' "$work/insider.out")" -eq 10 ] || fail "not every forbidden endpoint was refused"
    grep -q "^matched write cas_decision_map_r1" "$work/insider.out" || fail "the allowed endpoint did not match"
    # Fast DDS says why, for each refused endpoint (in the probe's own log).
    plain=$(sed 's/\x1b\[[0-9;]*m//g' "$work/insider.log")
    while read -r verdict kind topic; do
      [ "$verdict" = refused ] || continue
      [ "$kind" = write ] && side=writer || side=reader
      grep -q "Error checking creation of local $side .*$topic topic not found in allow rule" <<<"$plain" ||
        fail "Fast DDS did not say why it refused to $kind $topic"
    done <"$work/insider.out"
    all_ok base emulator robot_0 robot_1 robot_2
    same "$work/sim" "$work/dds"
    [ "$(counters)" = "0 0 0" ] || fail "the base station refused input: $(counters)"
    secure_logs_ok "$work"/base.log "$work"/emulator.log "$work"/robot_*.log
    no_leftovers $d
    ;;
  forged)  # robot 1's identity with permissions of another CA that grant everything: the peers refuse it
    d=25
    # Long enough (about 2 s) for the nodes to finish the handshake with the
    # probe and refuse it; 60 steps could end first.
    run=(--seed 4 --set steps=600)
    make_pki
    sim --scenario "$paper" "${run[@]}" --out "$work/sim"
    "$src/scripts/make_pki.sh" "$work/evil" --robots 1 >/dev/null
    sed -E 's|<topics>.*</topics>|<topics><topic>*</topic></topics>|' "$pki/robot_1/permissions.xml" >"$work/forged.xml"
    cp "$pki/governance.xml" "$work/governance.xml"
    for f in forged governance; do  # Fast DDS verifies both against the permissions CA
      openssl smime -sign -text -in "$work/$f.xml" -out "$work/$f.p7s" -signer "$work/evil/ca.pem" \
        -inkey "$work/evil/ca.key" 2>/dev/null || fail "cannot sign $f.xml"
    done
    # Its own checks pass (it trusts the other CA for permissions), so it
    # creates these writers and writes on them; the peers verify its
    # permissions against their CA and never match it.
    "$probe" --domain $d --scenario "$paper" "${run[@]}" --security "$pki" --identity robot_1 \
      --permissions "$work/forged.p7s" --governance "$work/governance.p7s" --permissions-ca "$work/evil/ca.pem" --seconds 8 \
      --unmatched-write cas_step_command --unmatched-write cas_decision_map_r0 --unmatched-write cas_hello_base_0 \
      --unmatched-write cas_transmission >"$work/forged.out" 2>"$work/forged.log" &
    pid_forged=$!; pids+=("$pid_forged")
    sleep 0.5
    secure_run $d
    all_ok base emulator robot_0 robot_1 robot_2
    wait_pid forged
    cat "$work/forged.out"
    [ "$rc" -eq 0 ] || { cat "$work/forged.log" >&2; fail "a writer with forged permissions matched (probe exit $rc)"; }
    [ "$(grep -c '^unmatched ' "$work/forged.out")" -eq 4 ] || fail "the probe did not try every writer"
    same "$work/sim" "$work/dds"
    [ "$(counters)" = "0 0 0" ] || fail "the base station refused input: $(counters)"
    # A node that completes the authentication handshake with the probe then
    # refuses it with this error (for the probe's GUID prefix only); which
    # nodes get that far before the run ends depends on timing, so at least
    # one must say so. The only error allowed beyond secure_logs_ok's.
    prefix=$(sed -n 's/^participant //p' "$work/forged.out")
    [ -n "$prefix" ] || fail "the probe did not say who it is"
    refusal="Error validating remote permissions for $prefix|[0-9a-f.]* (Failed verification of the permissions file"
    mkdir "$work/refused"
    refusing=0
    for f in "$work"/base.log "$work"/emulator.log "$work"/robot_*.log; do
      ! grep -q "$refusal" "$f" || refusing=$((refusing + 1))
      sed 's/\x1b\[[0-9;]*m//g' "$f" | grep -v "$refusal" >"$work/refused/${f##*/}"
    done
    [ "$refusing" -ge 1 ] || fail "no node logged the refusal of the forged permissions"
    echo "forged: $refusing of 5 nodes logged the refusal"
    secure_logs_ok "$work"/refused/*.log
    no_leftovers $d
    ;;
  bad_files)  # missing or wrong files: exit 2 naming the file, before any DDS traffic
    d=23
    make_pki
    exe=("$build/robot_agent/robot_agent" --scenario "$paper" --domain $d --id 1 --discovery-timeout 2)
    exit_2_naming "no folder" "$work/nothing" "${exe[@]}" --security "$work/nothing"
    for f in ca.pem governance.p7s robot_1/cert.pem robot_1/key.pem robot_1/permissions.p7s; do
      mv "$pki/$f" "$pki/$f.away"
      exit_2_naming "without $f" "$pki/$f: missing" "${exe[@]}" --security "$pki"
      mv "$pki/$f.away" "$pki/$f"
    done
    # Robot 2's identity handed to robot 1: its certificate alone, then its whole folder.
    cp -r "$pki/robot_1" "$work/robot_1.saved"
    cp "$pki/robot_2/cert.pem" "$pki/robot_1/cert.pem"
    exit_2_naming "robot 2's certificate" "the certificate of 'robot_2', not of this node ('robot_1')" \
      "${exe[@]}" --security "$pki"
    cp "$pki/robot_2/"* "$pki/robot_1/"
    exit_2_naming "robot 2's folder" "the certificate of 'robot_2', not of this node ('robot_1')" \
      "${exe[@]}" --security "$pki"
    # Robot 1's certificate with robot 2's key, and with robot 2's permissions.
    cp "$work/robot_1.saved/"* "$pki/robot_1/"
    cp "$pki/robot_2/key.pem" "$pki/robot_1/key.pem"
    exit_2_naming "robot 2's key" "not the key of $pki/robot_1/cert.pem" "${exe[@]}" --security "$pki"
    cp "$work/robot_1.saved/"* "$pki/robot_1/"
    cp "$pki/robot_2/permissions.p7s" "$pki/robot_1/permissions.p7s"
    exit_2_naming "robot 2's permissions" "grants 'CN=robot_2,O=cas', not this node's certificate ('CN=robot_1,O=cas')" \
      "${exe[@]}" --security "$pki"
    # A certificate and permissions of another CA (a second make_pki.sh folder).
    cp "$work/robot_1.saved/"* "$pki/robot_1/"
    "$src/scripts/make_pki.sh" "$work/other" --robots 2 >/dev/null
    cp "$work/other/robot_1/cert.pem" "$work/other/robot_1/key.pem" "$pki/robot_1/"
    exit_2_naming "another CA's certificate" "not valid under $pki/ca.pem" "${exe[@]}" --security "$pki"
    cp "$work/robot_1.saved/"* "$pki/robot_1/"
    cp "$work/other/robot_1/permissions.p7s" "$pki/robot_1/"
    exit_2_naming "another CA's permissions" "its signature does not verify against $pki/ca.pem" "${exe[@]}" --security "$pki"
    # A PKI made for a smaller team: robot 2 has no identity in it, and the
    # emulator's permissions lack robot 2's topics (found when its endpoints
    # are enabled: Fast DDS refuses them).
    exit_2_naming "a PKI for 2 robots, robot 2" "$work/other/robot_2/cert.pem: missing" \
      "$build/robot_agent/robot_agent" --scenario "$paper" --domain $d --id 2 --security "$work/other"
    exit_2_naming "a PKI for 2 robots, the emulator" \
      "the permissions of channel_emulator do not allow: write cas_link_report_r2, read cas_decision_map_r2" \
      "$build/channel_emulator/channel_emulator" --scenario "$paper" --domain $d --security "$work/other" --discovery-timeout 2
    # $CAS_SECURITY is the flag's default.
    mv "$pki/ca.pem" "$pki/ca.pem.away"
    exit_2_naming "CAS_SECURITY without ca.pem" "$pki/ca.pem: missing" env CAS_SECURITY="$pki" "${exe[@]}"
    mv "$pki/ca.pem.away" "$pki/ca.pem"
    # make_pki.sh refuses to overwrite, and bad arguments.
    exit_2_naming "make_pki.sh over a PKI" "already holds a PKI" "$src/scripts/make_pki.sh" "$pki" "$paper"
    exit_2_naming "make_pki.sh --robots 0" "--robots" "$src/scripts/make_pki.sh" "$work/p2" --robots 0
    exit_2_naming "run_local.sh --secure --security" "not both" \
      "$src/scripts/run_local.sh" "$paper" --secure --security "$pki" --build-dir "$build" --domain $d
    no_leftovers $d
    ;;
  *) fail "unknown case" ;;
esac
echo "e2e $case_name: ok"
