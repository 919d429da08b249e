#!/usr/bin/env bash
# The reference MCAP reader for the tests (sourced): @mcap/core from npm,
# installed once into BUILD/npm (kept there; nothing is installed when it is
# present), and check_mcap.js run with it.
#   mcap_reader_install BUILD_DIR   # 0 once the reader is there; 1 without node/npm or when npm fails
#   mcap_check FILE [ARGS...]       # tests/tools/check_mcap.js FILE ARGS (after mcap_reader_install)
# The version is pinned so that every machine checks against the same reader.
mcap_reader_version=2.2.2
mcap_reader_install() {
  mcap_reader_dir="$1/npm"
  command -v node >/dev/null || { echo "mcap reader: no node (apt-get install nodejs npm)" >&2; return 1; }
  if [ ! -f "$mcap_reader_dir/node_modules/@mcap/core/package.json" ] ||
     ! grep -q "\"version\": \"$mcap_reader_version\"" "$mcap_reader_dir/node_modules/@mcap/core/package.json"; then
    command -v npm >/dev/null || { echo "mcap reader: no npm (apt-get install npm)" >&2; return 1; }
    mkdir -p "$mcap_reader_dir"
    # A lock, for test cases that install at the same time.
    ( flock 9
      [ -f "$mcap_reader_dir/node_modules/@mcap/core/package.json" ] &&
        grep -q "\"version\": \"$mcap_reader_version\"" "$mcap_reader_dir/node_modules/@mcap/core/package.json" ||
        npm install --prefix "$mcap_reader_dir" --no-audit --no-fund --silent "@mcap/core@$mcap_reader_version" >&2
    ) 9>"$mcap_reader_dir/.lock" || { echo "mcap reader: npm install @mcap/core failed" >&2; return 1; }
  fi
  export NODE_PATH="$mcap_reader_dir/node_modules"
}
mcap_check() {
  node "$(dirname "${BASH_SOURCE[0]}")/check_mcap.js" "$@"
}

# The live stream's reference client for the tests: @foxglove/ws-protocol and
# ws from npm, pinned, into BUILD/npm beside @mcap/core (which it needs too).
#   live_client_install BUILD_DIR   # 0 once all three are there
live_client_versions="@foxglove/ws-protocol@0.8.0 ws@8.18.0"
live_client_install() {
  mcap_reader_install "$1" || return 1
  local dir="$1/npm" missing=""
  for p in $live_client_versions; do
    local name=${p%@*} version=${p##*@}
    grep -qs "\"version\": \"$version\"" "$dir/node_modules/$name/package.json" || missing="$missing $p"
  done
  [ -z "$missing" ] && return 0
  ( flock 9
    npm install --prefix "$dir" --no-audit --no-fund --silent "@mcap/core@$mcap_reader_version" $live_client_versions >&2
  ) 9>"$dir/.lock" || { echo "live client: npm install$missing failed" >&2; return 1; }
}

# live_port LOG [PID]: the port a program serving --live logged in LOG
# ("live: ws://127.0.0.1:PORT/"), once it is there (10 s at most; sooner
# 1 if PID, given, has ended). Prints it.
live_port() {
  local p
  for _ in $(seq 1 200); do
    p=$(sed -n 's|.*live: ws://127.0.0.1:\([0-9]*\)/.*|\1|p' "$1" | head -1)
    [ -n "$p" ] && { echo "$p"; return 0; }
    [ -n "${2:-}" ] && ! kill -0 "$2" 2>/dev/null && return 1
    sleep 0.05
  done
  return 1
}
