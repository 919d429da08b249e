#!/usr/bin/env bash
# The live stream (--live, docs/watching.md) against the Foxglove reference
# client (@foxglove/ws-protocol from npm, tests/tools/check_live.js); skipped
# (77) without node and npm or when the install fails (offline):
#   tests/tools/test_live.sh BUILD_DIR
# - a client from step 1 (--live-wait) gets every channel's messages, the
#   bytes of run.mcap, and the time op up to the last step; also with the
#   subprotocol foxglove.sdk.v1;
# - a late joiner gets the latched messages (the static channels, the last
#   whole maps and the changes since, the metrics and log so far), then the
#   rest: the recording's messages from some point on, /metrics whole;
# - a stuck client (subscribed, never reading) is dropped once it is
#   --live-buffer-mb behind; the run neither slows (wall time against a run
#   without it) nor grows its memory past the bound; a client that leaves
#   mid-run and a hostile one (malformed messages: ignored, logged) change
#   nothing for the others;
# - the page at GET /, 404 elsewhere, no subprotocol refused, a port in use
#   and a bad address refused before any result is written; --no-record
#   streams without writing run.mcap.
# Every server binds 127.0.0.1 on a port the kernel picks (PORT 0).
set -euo pipefail
build=$(cd "$1" && pwd)
src=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
# shellcheck source=mcap_reader.sh
source "$src/tests/tools/mcap_reader.sh"
live_client_install "$build" || exit 77
work=$(mktemp -d "${TMPDIR:-/tmp}/cas_live_XXXX")
pids=()
cleanup() {
  rc=$?
  if [ $rc -eq 0 ]; then rm -rf "$work"; else echo "test_live: FAILED; files kept in $work" >&2; fi
  exec 2>/dev/null  # the shell's notes on the jobs killed here
  for p in "${pids[@]}"; do kill -9 "$p" || true; done
}
trap cleanup EXIT
fail() { echo "test_live: $*" >&2; exit 1; }
client() { node "$src/tests/tools/check_live.js" "$@"; }
export CAS_TOOLS_DIR=/nonexistent

# cas_sim NAME ARGS...: started in the background, its log in $work/NAME.log;
# sets $port once it serves and $sim to its pid.
start_sim() {
  local name=$1
  shift
  "$build/apps/cas_sim" --out "$work/$name" "$@" >"$work/$name.log" 2>&1 &
  sim=$!
  pids+=("$sim")
  port=$(live_port "$work/$name.log" "$sim") || { cat "$work/$name.log" >&2; fail "$name: cas_sim does not serve"; }
}
paper=(--scenario "$src/scenarios/paper.yaml")

# 1. From step 1: everything, byte for byte.
start_sim full "${paper[@]}" --live 127.0.0.1:0 --live-wait --pace 100
client listen "ws://127.0.0.1:$port/" "$work/full.json"
wait "$sim" || fail "full: cas_sim failed"
summary=$(client compare "$work/full.json" "$work/full/run.mcap" --complete)
echo "from step 1: $summary"
grep -q "live: 1 clients, 0 dropped" "$work/full.log" || fail "full: $(grep 'live:' "$work/full.log")"

# The same with the SDK's subprotocol, and --no-record: streamed, not written.
start_sim sdk "${paper[@]}" --steps 20 --live 127.0.0.1:0 --live-wait --pace 0 --no-record
client listen "ws://127.0.0.1:$port/" "$work/sdk.json" --subprotocol foxglove.sdk.v1
wait "$sim" || fail "sdk: cas_sim failed"
[ ! -e "$work/sdk/run.mcap" ] && [ ! -e "$work/sdk/run.mcap.part" ] || fail "--no-record --live wrote a recording"
"$build/apps/cas_sim" --quiet "${paper[@]}" --steps 20 --out "$work/sdk_ref"
client compare "$work/sdk.json" "$work/sdk_ref/run.mcap" --complete >/dev/null

# 2. A late joiner (after about half the run), beside a client from step 1
#    that leaves after 40 messages and a hostile one.
start_sim late "${paper[@]}" --live 127.0.0.1:0 --live-wait --pace 60
client hostile "ws://127.0.0.1:$port/" "$work/hostile.json" &
h=$!
client listen "ws://127.0.0.1:$port/" "$work/leaver.json" --drop-after 40 &
l=$!
sleep 1.3
client listen "ws://127.0.0.1:$port/" "$work/late.json"
wait "$h" "$l" || fail "late: a client failed"
wait "$sim" || fail "late: cas_sim failed"
summary=$(client compare "$work/late.json" "$work/late/run.mcap")
echo "late joiner: $summary"
python3 - "$work/late.json" "$work/hostile.json" <<'PY' || fail "late: the late joiner or the hostile client"
import json, sys
late, hostile = (json.load(open(p)) for p in sys.argv[1:])
robots = len(late["messages"]["/robots"])
assert 1 < robots < 150, f"the late joiner got {robots} /robots messages: not late"
warnings = [s for s in hostile["statuses"] if s["level"] == 1]
assert len(warnings) >= 6, f"{len(warnings)} warnings for the hostile client's malformed messages"
PY
client compare "$work/hostile.json" "$work/late/run.mcap" >/dev/null || fail "the hostile client's stream"
grep -q "ignored a client's message" "$work/late.log" || fail "late: malformed messages not logged"
grep -q "live: 3 clients" "$work/late.log" || fail "late: $(grep 'live:' "$work/late.log")"

# 3. A stuck client on a run that streams ~24 MB (cells of 0.1 m): dropped
#    once 8 MiB behind; the run's wall time and peak memory against the
#    same run without it.
big=("${paper[@]}" --set workspace.cell_m=0.1 --steps 120 --pace 0 --live-buffer-mb 8)
measure() {  # NAME [stuck]: the run, with a stuck client or none; "wall_seconds max_rss_kB" into $work/NAME.result
  local name=$1
  /usr/bin/time -f "%M" -o "$work/$name.rss" "$build/apps/cas_sim" --out "$work/$name" "${big[@]}" \
    --live 127.0.0.1:0 --live-wait >"$work/$name.log" 2>&1 &
  sim=$!
  pids+=("$sim")
  port=$(live_port "$work/$name.log" "$sim") || fail "$name: no live address"
  if [ "${2:-}" = stuck ]; then
    node "$src/tests/tools/check_live.js" stuck "ws://127.0.0.1:$port/" &  # not through client(): $! is node
    pids+=("$!")
    sleep 0.3
    client listen "ws://127.0.0.1:$port/" "$work/$name.json" >/dev/null &  # a reader beside it, to the end
  else
    client listen "ws://127.0.0.1:$port/" "$work/$name.json" &
  fi
  local c=$!
  wait "$sim" || fail "$name: cas_sim failed"
  wait "$c" || fail "$name: the reading client failed"
  python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['wall_seconds'], open(sys.argv[2]).read().strip())" \
    "$work/$name/summary.json" "$work/$name.rss" >"$work/$name.result"
}
measure plain
measure stuck stuck
read -r plain_s plain_kb <"$work/plain.result"
read -r stuck_s stuck_kb <"$work/stuck.result"
grep -q "dropped a client: too slow" "$work/stuck.log" || fail "the stuck client was not dropped: $(grep 'live:' "$work/stuck.log")"
client compare "$work/stuck.json" "$work/stuck/run.mcap" >/dev/null || fail "the reader beside the stuck client"
echo "stuck client: run ${stuck_s} s / ${stuck_kb} kB against ${plain_s} s / ${plain_kb} kB without it"
python3 - "$plain_s" "$stuck_s" "$plain_kb" "$stuck_kb" <<'PY' || fail "the stuck client slowed the run or grew its memory"
import sys
plain_s, stuck_s, plain_kb, stuck_kb = map(float, sys.argv[1:])
# A second's grace for a loaded machine; the memory bound: the client's
# 8 MiB plus one keyframe's frames in flight (3 maps of 90 000 cells) and slack.
assert stuck_s <= 1.5 * plain_s + 1.0, (plain_s, stuck_s)
assert stuck_kb <= plain_kb + 24 * 1024, (plain_kb, stuck_kb)
PY

# 4. The page, 404 elsewhere, a client without the subprotocol refused.
start_sim page "${paper[@]}" --steps 5 --live 127.0.0.1:0 --live-wait
python3 - "$port" <<'PY' || fail "the HTTP side"
import http.client, sys
port = int(sys.argv[1])
def get(path, headers={}):
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    c.request("GET", path, headers=headers)
    r = c.getresponse()
    return r.status, r.getheader("Content-Type") or "", r.read()
status, ctype, body = get("/")
assert status == 200 and ctype.startswith("text/html") and b"<html" in body.lower(), (status, ctype, body[:80])
assert b"http://" not in body and b"https://" not in body, "the page fetches from outside"
assert get("/nothing")[0] == 404
status, _, body = get("/", {"Connection": "Upgrade", "Upgrade": "websocket", "Sec-WebSocket-Version": "13",
                            "Sec-WebSocket-Key": "dGhlIHNhbXBsZSBub25jZQ=="})
assert status == 400 and b"foxglove.websocket.v1" in body, (status, body)
PY
client listen "ws://127.0.0.1:$port/" "$work/page.json" >/dev/null
wait "$sim" || fail "page: cas_sim failed"

# 5. Refused before anything is written: a port in use, a bad address, a study.
python3 -c "import socket,time; s=socket.socket(); s.bind(('127.0.0.1',0)); s.listen(); print(s.getsockname()[1], flush=True); time.sleep(30)" \
  >"$work/busy.port" &
pids+=("$!")
for _ in $(seq 1 100); do [ -s "$work/busy.port" ] && break; sleep 0.05; done
busy=$(cat "$work/busy.port")
set +e
"$build/apps/cas_sim" "${paper[@]}" --live "127.0.0.1:$busy" --out "$work/busy" >"$work/busy.log" 2>&1
rc_busy=$?
"$build/apps/cas_sim" "${paper[@]}" --live 127.0.0.1:99999 --out "$work/bad" >"$work/bad.log" 2>&1
rc_bad=$?
"$build/apps/cas_sim" "${paper[@]}" --runs 2 --live 0 --out "$work/study" >"$work/study.log" 2>&1
rc_study=$?
"$build/apps/cas_sim" "${paper[@]}" --live-wait --out "$work/nolive" >"$work/nolive.log" 2>&1
rc_nolive=$?
set -e
[ $rc_busy -eq 1 ] && grep -q "127.0.0.1:$busy: cannot listen" "$work/busy.log" && [ ! -e "$work/busy" ] ||
  fail "a port in use: exit $rc_busy, $(cat "$work/busy.log")"
[ $rc_bad -eq 2 ] && grep -q "port must be a number from 0 to 65535" "$work/bad.log" || fail "a bad port: exit $rc_bad"
[ $rc_study -eq 2 ] && grep -q "streams a single run" "$work/study.log" || fail "--live with --runs: exit $rc_study"
[ $rc_nolive -eq 2 ] && grep -q "need --live" "$work/nolive.log" || fail "--live-wait alone: exit $rc_nolive"
echo "test_live: the stream checked with @foxglove/ws-protocol"
