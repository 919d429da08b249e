#!/usr/bin/env bash
# Test of the figure tools (tools/plot_results.py, tools/plot_montecarlo.py).
#   tests/tools/test_plots.sh BUILD_DIR
# Writes a small synthetic results folder and Monte Carlo folder into a temp
# dir, runs both tools, checks that every expected figure exists and is a PNG
# (< 200 KB), and that bad input exits 2 with a message naming the file and
# no traceback. If BUILD_DIR/apps/cas_sim exists and has --dump-objective, it
# also plots a short real run. Exit 0 on success, 1 on failure, 77 (skip) if
# no python3 with matplotlib and numpy is found.
set -uo pipefail

if [ $# -ne 1 ]; then
  echo "usage: $0 BUILD_DIR" >&2
  exit 1
fi
build=$1
root=$(cd "$(dirname "$0")/../.." && pwd)
plot_results="$root/tools/plot_results.py"
plot_mc="$root/tools/plot_montecarlo.py"

tmp=$(mktemp -d "${TMPDIR:-/tmp}/test_plots.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
export MPLCONFIGDIR="$tmp/mplconfig"
. "$root/tests/tools/tools_lib.sh"
find_python

# check_png FILE: exists, PNG magic bytes, under 200 KB.
check_png() {
  local f=$1 magic size
  if [ ! -s "$f" ]; then fail "$f missing or empty"; return; fi
  magic=$(head -c 8 "$f" | od -An -tx1 | tr -d ' \n')
  if [ "$magic" != "89504e470d0a1a0a" ]; then fail "$f is not a PNG (magic $magic)"; return; fi
  size=$(wc -c <"$f")
  if [ "$size" -ge 204800 ]; then fail "$f is $size bytes (>= 200 KB)"; return; fi
  pass "$(basename "$f") is a PNG of $size bytes"
}

# ---------------------------------------------------------------------------
# A synthetic run: 6 m x 6 m, 1 m cells, 2 robots, 5 steps, P_TH = -60 dB.
res="$tmp/run"
mkdir -p "$res"
cat >"$res/metrics.csv" <<'EOF'
step,error_bound,empirical_error,robots_connected
1,0.5,0.06,0
2,0.45,0.055,1
3,0.40,0.05,2
4,0.36,0.04,2
5,0.33,0.03,2
EOF
cat >"$res/trajectories.csv" <<'EOF'
step,robot,x_m,y_m,connected,power_db
1,0,0.5,0.5,0,-65.0
1,1,5.5,5.5,0,-63.0
2,0,1.5,1.5,1,-58.0
2,1,4.5,4.5,0,-61.0
3,0,2.5,1.5,1,-55.0
3,1,3.5,4.5,1,-57.0
4,0,2.5,2.5,1,-52.0
4,1,3.5,3.5,1,-51.0
5,0,2.5,3.5,1,-53.0
5,1,4.5,3.5,1,-56.0
EOF
cat >"$res/summary.json" <<'EOF'
{
  "seed": 1, "steps": 5, "strategy": "comm_aware", "robots": 2,
  "final_error_bound": 0.33, "final_empirical_error": 0.03, "connected_fraction": 0.7,
  "scenario": "synthetic", "power_threshold_db": -60.0,
  "base_station_m": [3.0, 3.0], "workspace_m": [6.0, 6.0], "cell_m": 1.0
}
EOF
# field.csv and maps.csv on the 6 x 6 grid (power falls off from the base station).
awk 'BEGIN {
  print "x_m,y_m,path_loss_db,shadowing_db,multipath_db,power_db" > "'"$res"'/field.csv"
  print "x_m,y_m,truth,fused,error_bound" > "'"$res"'/maps.csv"
  for (j = 0; j < 6; j++) for (i = 0; i < 6; i++) {
    x = i + 0.5; y = j + 0.5; d2 = (x - 3) ^ 2 + (y - 3) ^ 2
    pl = -50 - 1.2 * d2; sh = ((i * 7 + j * 3) % 5) - 2; mp = ((i + j) % 3) - 1
    printf "%g,%g,%g,%g,%g,%g\n", x, y, pl, sh, mp, pl + sh + mp > "'"$res"'/field.csv"
    t = ((i * 5 + j * 11) % 7 == 0); f = (d2 < 6) ? t : 0
    printf "%g,%g,%d,%d,%g\n", x, y, t, f, (d2 < 6) ? 0.05 : 0.5 > "'"$res"'/maps.csv"
  }
}'
cat >"$res/objective_0_3.csv" <<'EOF'
x_m,y_m,comm,sensing,current
1.5,0.5,0.2,4.0,0
2.5,0.5,0.3,5.0,0
3.5,0.5,0.4,4.5,0
1.5,1.5,0.5,3.0,0
2.5,1.5,0.7,2.0,1
3.5,1.5,0.8,3.5,0
1.5,2.5,0.6,2.5,0
2.5,2.5,0.9,2.2,0
3.5,2.5,0.95,3.0,0
EOF

if run results_full 0 "$py" "$plot_results" "$res" --out "$tmp/fig_full"; then
  for f in fig3_objective_0_3 fig4_trajectories fig5_error final_map; do
    check_png "$tmp/fig_full/$f.png"
    grep -q "$f.png" "$tmp/results_full.out" || fail "results_full: $f.png not printed on stdout"
  done
fi

# Default output folder DIR/figures, --logy, --dpi.
if run results_default 0 "$py" "$plot_results" "$res" --logy --dpi 80; then
  check_png "$res/figures/fig5_error.png"
fi

# The current metrics.csv columns, with the grid method's accuracy visible
# (a large team's crowded cells): Fig. 5 draws the band around the exact
# error probability.
hw="$tmp/halfwidth"
mkdir -p "$hw"
cp "$res/trajectories.csv" "$res/summary.json" "$hw/"
cat >"$hw/metrics.csv" <<'EOF'
step,error_bound,empirical_error,robots_connected,error_probability,error_probability_halfwidth
1,0.5,0.06,0,0.5,0
2,0.45,0.055,1,0.2,0.004
3,0.40,0.05,2,0.1,0.003
4,0.36,0.04,2,0.05,0.002
5,0.33,0.03,2,0.04,1e-12
EOF
if run results_halfwidth 0 "$py" "$plot_results" "$hw" --out "$tmp/fig_hw"; then
  check_png "$tmp/fig_hw/fig5_error.png"
  cmp -s "$tmp/fig_hw/fig5_error.png" "$tmp/fig_full/fig5_error.png" && fail "results_halfwidth: the same Fig. 5 as without the columns"
fi

# Only the required files: fig3 and final_map skipped with notes, fig4 without the map.
min="$tmp/minimal"
mkdir -p "$min"
cp "$res/metrics.csv" "$res/trajectories.csv" "$min/"
echo '{"seed": 2, "steps": 5, "strategy": "random", "robots": 2}' >"$min/summary.json"
if run results_minimal 0 "$py" "$plot_results" "$min" --out "$tmp/fig_min"; then
  check_png "$tmp/fig_min/fig4_trajectories.png"
  check_png "$tmp/fig_min/fig5_error.png"
  [ ! -e "$tmp/fig_min/final_map.png" ] || fail "results_minimal: final_map.png written without maps.csv"
  ls "$tmp/fig_min"/fig3_* >/dev/null 2>&1 && fail "results_minimal: fig3 written without objective_*.csv"
  grep -q '^note:.*maps.csv' "$tmp/results_minimal.err" || fail "results_minimal: no note about maps.csv"
  grep -q '^note:.*objective' "$tmp/results_minimal.err" || fail "results_minimal: no note about objective_*.csv"
fi

# Bad input: exit 2, a message naming the file, no traceback.
bad="$tmp/bad"
reset_bad() { rm -rf "$bad"; mkdir -p "$bad"; cp "$res"/*.csv "$res/summary.json" "$bad/"; }
reset_bad
printf 'step,error_bound,empirical_error\n1,0.5,0.1\n' >"$bad/metrics.csv"
expect_error bad_metrics_column metrics.csv "$py" "$plot_results" "$bad" --out "$tmp/fig_bad"
reset_bad
printf 'step,error_bound,empirical_error,robots_connected\n1,0.5,zero,1\n' >"$bad/metrics.csv"
expect_error bad_metrics_value metrics.csv "$py" "$plot_results" "$bad" --out "$tmp/fig_bad"
reset_bad
rm "$bad/trajectories.csv"
expect_error missing_trajectories trajectories.csv "$py" "$plot_results" "$bad" --out "$tmp/fig_bad"
reset_bad
echo '{"seed": 1,' >"$bad/summary.json"
expect_error bad_summary summary.json "$py" "$plot_results" "$bad" --out "$tmp/fig_bad"
reset_bad
printf 'x_m,y_m,truth,fused\n0.5,0.5,0,0\n' >"$bad/maps.csv"
expect_error bad_maps maps.csv "$py" "$plot_results" "$bad" --out "$tmp/fig_bad"
expect_error missing_folder "$tmp/nonexistent" "$py" "$plot_results" "$tmp/nonexistent"

# ---------------------------------------------------------------------------
# A synthetic Monte Carlo folder: 2 strategies, 3 and 2 seeds, 6 steps.
mc="$tmp/mc"
write_run() {  # strategy seed scale
  local d="$mc/runs/$1/seed-$2"
  mkdir -p "$d"
  awk -v s="$3" 'BEGIN {
    print "step,error_bound,empirical_error,robots_connected"
    for (k = 1; k <= 6; k++) printf "%d,%g,%g,%d\n", k, 0.5 * exp(-s * k / 6), 0.05 * exp(-s * k / 5), (k > 1) ? 3 : 0
  }' >"$d/metrics.csv"
  printf '{"seed": %d, "steps": 6, "strategy": "%s", "robots": 3, "scenario": "synthetic"}\n' "$2" "$1" >"$d/summary.json"
}
write_run comm_aware 1 1.0
write_run comm_aware 2 1.2
write_run comm_aware 3 0.9
write_run sensing_only 1 2.0
write_run sensing_only 2 2.3
cat >"$mc/aggregate.csv" <<'EOF'
strategy,runs,final_error_bound_mean,final_error_bound_ci95,final_empirical_error_mean,final_empirical_error_ci95,time_averaged_error_bound_mean,time_averaged_error_bound_ci95,connected_fraction_mean,connected_fraction_ci95
comm_aware,3,0.18,0.02,0.015,0.003,0.3,0.02,0.83,0.01
sensing_only,2,0.06,0.01,0.005,0.001,0.2,0.02,0.83,0.01
EOF
if run mc_default 0 "$py" "$plot_mc" "$mc"; then
  check_png "$mc/montecarlo_error.png"
  grep -q montecarlo_error.png "$tmp/mc_default.out" || fail "mc_default: path not printed"
fi
if run mc_out 0 "$py" "$plot_mc" "$mc" --out "$tmp/mc_fig/mc.png" --logy; then
  check_png "$tmp/mc_fig/mc.png"
fi
printf 'step,error_bound\n1,0.5\n' >"$mc/runs/sensing_only/seed-2/metrics.csv"
expect_error mc_bad_metrics "sensing_only/seed-2/metrics.csv" "$py" "$plot_mc" "$mc" --out "$tmp/mc_bad.png"
write_run sensing_only 2 2.3
echo 'strategy,runs' >"$mc/aggregate.csv"
expect_error mc_bad_aggregate aggregate.csv "$py" "$plot_mc" "$mc" --out "$tmp/mc_bad.png"
mkdir -p "$tmp/mc_empty"
expect_error mc_no_runs mc_empty "$py" "$plot_mc" "$tmp/mc_empty"

# ---------------------------------------------------------------------------
# The trade-off figure (tools/plot_tradeoff.py) from aggregate.csv files.
plot_tr="$root/tools/plot_tradeoff.py"
tr="$tmp/tr"
mkdir -p "$tr/a" "$tr/b"
for f in a b; do
  cat >"$tr/$f/aggregate.csv" <<'EOF2'
strategy,runs,final_error_bound_mean,final_error_bound_ci95,final_empirical_error_mean,final_empirical_error_ci95,time_averaged_error_bound_mean,time_averaged_error_bound_ci95,connected_fraction_mean,connected_fraction_ci95
comm_aware,3,0.35,0.02,0.04,0.003,0.36,0.02,0.96,0.03
lawnmower,3,0.012,0.001,0.001,0.001,0.11,0.004,0.31,0.03
horizon,3,0.006,0.001,0.002,0.001,0.10,0.002,0.36,0.02
horizon:connect_weight=30,3,0.23,0.01,0.03,0.002,0.26,0.01,0.93,0.01
horizon:connect_weight=3,3,0.012,0.003,0.003,0.001,0.107,0.003,0.49,0.02
EOF2
done
if run tradeoff_two 0 "$py" "$plot_tr" "$tr/a" "$tr/b"; then
  check_png "$tr/a/tradeoff.png"
  grep -q tradeoff.png "$tmp/tradeoff_two.out" || fail "tradeoff_two: path not printed"
fi
grep -v horizon "$tr/b/aggregate.csv" >"$tr/b/x" && mv "$tr/b/x" "$tr/b/aggregate.csv"
# Any set of strategies: without horizon rows the default draws points; a
# --curve NAME with no rows is an error.
run tradeoff_points 0 "$py" "$plot_tr" "$tr/b" --out "$tmp/tr_points.png" && check_png "$tmp/tr_points.png"
expect_error tradeoff_no_curve "b/aggregate.csv" "$py" "$plot_tr" "$tr/b" --curve horizon --out "$tmp/tr_bad.png"
expect_error tradeoff_missing "nowhere" "$py" "$plot_tr" "$tr/nowhere" --out "$tmp/tr_bad.png"
echo 'strategy,runs' >"$tr/b/aggregate.csv"
expect_error tradeoff_bad_aggregate "b/aggregate.csv" "$py" "$plot_tr" "$tr/b" --out "$tmp/tr_bad.png"

# ---------------------------------------------------------------------------
# One palette: every strategy's colour defined once (tools/strategy_style.py),
# six distinct colours, no colour literal left in the Monte Carlo figures.
if (cd "$root/tools" && "$py" - <<'PY'
import plot_montecarlo as pm, plot_tradeoff as pt, strategy_style as ss
assert pm.STRATEGY_COLOURS is ss.STRATEGY_COLOURS
known = ["comm_aware", "sensing_only", "comm_only", "lawnmower", "random", "horizon"]
assert len({ss.colour(s) for s in known}) == len(known), "two strategies share a colour"
assert ss.colour("horizon:connect_weight=30") == ss.colour("horizon@channel.xi_db=4") == ss.colour("horizon")
assert ss.colour("new_planner") == ss.colour("new_planner:k=1")
PY
); then pass "one palette"; else fail "one palette"; fi
for f in plot_montecarlo.py plot_tradeoff.py; do
  if grep -n "#[0-9A-Fa-f]\{6\}" "$root/tools/$f"; then fail "$f: a colour literal (use strategy_style)"; fi
done

# A sweep (cas_sim --sweep, if built): its figure, two sweeps overlaid, and a
# study without a sweep refused in an overlay.
sim="$build/apps/cas_sim"
if [ -x "$sim" ] && "$sim" --help 2>/dev/null | grep -- --sweep >/dev/null; then
  sw="$tmp/sweep"
  if run sweep_study 0 "$sim" --scenario "$root/scenarios/paper.yaml" --runs 2 --steps 4 --quiet \
       --strategy comm_aware,lawnmower --sweep channel.snr_threshold_db=16,19,22 --sweep 'robots.0.start_m=[1,1],[3,3]' \
       --out "$sw/a"; then
    check_png "$sw/a/sweep.png"
  fi
  run sweep_b 0 "$sim" --scenario "$root/scenarios/paper.yaml" --runs 3 --steps 4 --quiet \
    --strategy comm_aware --sweep channel.snr_threshold_db=16,22 --out "$sw/b" || true
  if run sweep_overlay 0 "$py" "$plot_mc" "$sw/a" "$sw/b" --out "$tmp/overlay.png"; then check_png "$tmp/overlay.png"; fi
  if run sweep_x 0 "$py" "$plot_mc" "$sw/a" --x robots.0.start_m --out "$tmp/sweep_x.png"; then check_png "$tmp/sweep_x.png"; fi
  expect_error sweep_x_bad "channel.xi_db" "$py" "$plot_mc" "$sw/a" --x channel.xi_db --out "$tmp/bad.png"
  "$sim" --scenario "$root/scenarios/paper.yaml" --runs 2 --steps 4 --quiet --out "$sw/plain" >/dev/null 2>&1
  expect_error sweep_overlay_plain "plain/aggregate.csv" "$py" "$plot_mc" "$sw/a" "$sw/plain" --out "$tmp/bad.png"
  if run tradeoff_sweep 0 "$py" "$plot_tr" "$sw/a" --curve comm_aware --out "$tmp/tr_sweep.png"; then
    check_png "$tmp/tr_sweep.png"
  fi
fi

# ---------------------------------------------------------------------------
# A short real run, if the simulator is built and can dump the objective.
sim="$build/apps/cas_sim"
if [ -x "$sim" ] && "$sim" --help 2>/dev/null | grep -- --dump-objective >/dev/null; then
  out="$tmp/sim"
  if "$sim" --scenario "$root/scenarios/paper.yaml" --steps 20 --dump-objective 0:10 --out "$out" \
       >"$tmp/sim.out" 2>"$tmp/sim.err"; then
    if run results_sim 0 "$py" "$plot_results" "$out"; then
      check_png "$out/figures/fig4_trajectories.png"
      check_png "$out/figures/fig5_error.png"
      if [ -e "$out/objective_0_10.csv" ]; then check_png "$out/figures/fig3_objective_0_10.png"
      else fail "cas_sim wrote no objective_0_10.csv"; fi
      if [ -e "$out/maps.csv" ]; then check_png "$out/figures/final_map.png"
      else echo "note: this cas_sim writes no maps.csv: final_map not checked"; fi
      [ -e "$out/field.csv" ] || echo "note: this cas_sim writes no field.csv: fig4 has no connectivity map"
    fi
  else
    fail "cas_sim failed"
    sed 's/^/    /' "$tmp/sim.err"
  fi
else
  echo "note: $sim not built or without --dump-objective: real-run check skipped"
fi

# ---------------------------------------------------------------------------
# The drawn elements, case by case (issue 23): a base station at a corner,
# two robots ending on one cell, the paths' contrast, Fig. 3's optimum on the
# window's edge; with cas_sim, corner_base.yaml and a long paper run.
fig_args=()
[ -x "$sim" ] && fig_args=(--sim "$sim")
if "$py" "$root/tests/tools/test_figures.py" "${fig_args[@]}" >"$tmp/figures.out" 2>"$tmp/figures.err"; then
  pass "test_figures.py: $(grep -c '^ok' "$tmp/figures.out") checks of the drawn elements"
else
  fail "test_figures.py"
  grep -v '^ok' "$tmp/figures.out" | sed 's/^/    /'
  grep -v '^note' "$tmp/figures.err" | sed 's/^/    /'
fi

if [ "$failures" -ne 0 ]; then
  echo "test_plots: $failures failure(s)"
  exit 1
fi
echo "test_plots: all passed"
