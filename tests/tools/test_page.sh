#!/usr/bin/env bash
# The live page (GET / of --live, live/page.html) in a real browser: Debian's
# headless Chromium, driven over the DevTools protocol (check_page.js), in a
# network namespace of its own with only loopback (nothing can leave it):
#   tests/tools/test_page.sh BUILD_DIR [SCREENSHOT.png]
# The page is loaded during a paper run (--live-wait: the run starts once it
# subscribed); the test waits for the step counter to reach the last step
# with a curve point per step, a drawn map and the robots, saves a
# screenshot, then replays the run's run.mcap in the page. Skipped (77)
# without chromium, node/npm (the `ws` package) or unshare.
set -euo pipefail
build=$(cd "$1" && pwd)
shot=${2:-}
src=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
command -v chromium >/dev/null || { echo "SKIP: no chromium (apt-get install chromium)"; exit 77; }
command -v unshare >/dev/null || { echo "SKIP: no unshare"; exit 77; }
if [ "${CAS_PAGE_IN_NETNS:-}" != 1 ]; then
  unshare -n true 2>/dev/null || { echo "SKIP: cannot make a network namespace (unshare -n)"; exit 77; }
  # shellcheck source=mcap_reader.sh
  source "$src/tests/tools/mcap_reader.sh"
  live_client_install "$build" || exit 77
  exec env CAS_PAGE_IN_NETNS=1 NODE_PATH="$build/npm/node_modules" unshare -n "$0" "$@"
fi
ip link set lo up
# shellcheck source=mcap_reader.sh
source "$src/tests/tools/mcap_reader.sh"  # live_port
work=$(mktemp -d "${TMPDIR:-/tmp}/cas_page_XXXX")
pids=()
cleanup() {
  rc=$?
  if [ $rc -eq 0 ]; then rm -rf "$work"; else echo "test_page: FAILED; files kept in $work" >&2; fi
  exec 2>/dev/null
  for p in "${pids[@]}"; do kill -9 "$p" || true; done
}
trap cleanup EXIT
fail() { echo "test_page: $*" >&2; exit 1; }

CAS_TOOLS_DIR=/nonexistent "$build/apps/cas_sim" --scenario "$src/scenarios/paper.yaml" --out "$work/run" \
  --live 127.0.0.1:0 --live-wait --pace 60 >"$work/sim.log" 2>&1 &
sim=$!
pids+=("$sim")
port=$(live_port "$work/sim.log" "$sim") || { cat "$work/sim.log" >&2; fail "cas_sim does not serve"; }

chromium --headless=new --no-sandbox --disable-gpu --no-first-run --no-default-browser-check \
  --disable-background-networking --disable-component-update --disable-sync --disable-extensions \
  --disable-default-apps --metrics-recording-only --password-store=basic --use-mock-keychain \
  --window-size=1300,900 --remote-debugging-port=0 --user-data-dir="$work/chrome" \
  "http://127.0.0.1:$port/" >"$work/chrome.log" 2>&1 &
pids+=("$!")
# The live run to its last step, then the replay of its run.mcap in the page.
node "$src/tests/tools/check_page.js" "$work/chrome" "$work/page.png" 150 "$work/run/run.mcap" >"$work/page.json" ||
  { tail -5 "$work/chrome.log" >&2; fail "the page"; }
wait "$sim" || fail "cas_sim failed"
grep -q "live: 1 clients, 0 dropped" "$work/sim.log" || fail "$(grep 'live:' "$work/sim.log")"
python3 - "$work/page.json" "$work/page.png" <<'PY' || fail "the page's state or screenshot"
import json, struct, sys
out = json.load(open(sys.argv[1]))
state = out["live"]
assert out["replay"]["points"] == 150 and out["replay10"]["points"] == 10, out
png = open(sys.argv[2], "rb").read()
assert png[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
w, h = struct.unpack(">II", png[16:24])
assert w >= 800 and h >= 600, (w, h)
print(f"page: step {state['step']}/{state['steps']}, {state['points']} curve points, {state['robots']} robots, "
      f"map {state['mapInk']} px drawn; screenshot {w}x{h}")
PY
[ -z "$shot" ] || cp "$work/page.png" "$shot"
echo "test_page: the live page checked in headless Chromium"
