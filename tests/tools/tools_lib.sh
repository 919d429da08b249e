# Helpers of the figure tools' tests (test_plots.sh, test_animate.sh), sourced
# after `tmp` is set: the python3 that has matplotlib, pass/fail counting,
# and running a tool with its status and error message checked.

# find_python: sets py to the first of $PYTHON, /usr/bin/python3, python3
# that imports matplotlib and numpy; exits 77 (skip) if none does.
find_python() {
  py=""
  local cand
  for cand in "${PYTHON:-}" /usr/bin/python3 python3; do
    [ -n "$cand" ] || continue
    if "$cand" -c 'import matplotlib, numpy' >/dev/null 2>&1; then py=$cand; return; fi
  done
  echo "SKIP: no python3 with matplotlib and numpy" \
       "(apt-get install -y --no-install-recommends python3-matplotlib python3-numpy)"
  exit 77
}

failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
pass() { echo "ok: $*"; }

# run NAME EXPECTED_STATUS CMD...: runs CMD, output in $tmp/NAME.{out,err};
# fails (returns 1) on another status or a traceback on stderr.
run() {
  local name=$1 want=$2 rc
  shift 2
  "$@" >"$tmp/$name.out" 2>"$tmp/$name.err"
  rc=$?
  if [ "$rc" -ne "$want" ]; then
    fail "$name: exit status $rc, expected $want"
    sed 's/^/    /' "$tmp/$name.err"
    return 1
  fi
  if grep -q Traceback "$tmp/$name.err"; then
    fail "$name: traceback on stderr"
    sed 's/^/    /' "$tmp/$name.err"
    return 1
  fi
  return 0
}

# expect_status NAME STATUS TEXT CMD...: exits STATUS with an 'error:' line
# (the tools' own, or argparse's 'PROG: error:') containing TEXT.
expect_status() {
  local name=$1 want=$2 text=$3
  shift 3
  run "$name" "$want" "$@" || return
  if grep -E '(^|: )error:' "$tmp/$name.err" | grep -- "$text" >/dev/null; then
    pass "$name: exit $want, $(grep -E '(^|: )error:' "$tmp/$name.err" | head -1)"
  else
    fail "$name: no error message naming $text"
    sed 's/^/    /' "$tmp/$name.err"
  fi
}

# expect_error NAME FILE_NAME CMD...: bad input, exit 2 and an 'error:' naming FILE_NAME.
expect_error() {
  local name=$1 file=$2
  shift 2
  expect_status "$name" 2 "$file" "$@"
}
