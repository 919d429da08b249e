#!/usr/bin/env bash
# Test of tools/animate.py (issue 23, item 4).
#   tests/tools/test_animate.sh BUILD_DIR
# Animates short runs of BUILD_DIR/apps/cas_sim (the paper scenario, 40 steps)
# and checks: an MP4 that ffprobe reads as H.264 with one frame per step; a
# GIF that Pillow reads with the frames --every K gives, its map changing
# from the first frame to the last; --max-frames keeps
# the count within it; a run without run.mcap animates (a note names it); the
# maps replayed from run.mcap's changes equal its whole maps and maps.csv; and
# bad input exits 2 naming the file (1 for an MP4 without ffmpeg or an
# unwritable output), without a traceback. Exit 0 passed, 1 failed, 77
# skipped (no python3 with matplotlib, or no cas_sim).
set -uo pipefail
build=${1:?usage: test_animate.sh BUILD_DIR}
root=$(cd "$(dirname "$0")/../.." && pwd)
anim="$root/tools/animate.py"
sim="$build/apps/cas_sim"

[ -x "$sim" ] || { echo "SKIP: $sim not built"; exit 77; }
have_ffmpeg=0; command -v ffmpeg >/dev/null && command -v ffprobe >/dev/null && have_ffmpeg=1

tmp=$(mktemp -d "${TMPDIR:-/tmp}/test_animate.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
export MPLCONFIGDIR="$tmp/mplconfig"
. "$root/tests/tools/tools_lib.sh"
find_python
have_pil=0; "$py" -c 'import PIL' 2>/dev/null && have_pil=1
mp4_frames() { ffprobe -v error -count_frames -select_streams v:0 -show_entries stream=codec_name,nb_read_frames -of csv=p=0 "$1"; }
gif_frames() { "$py" -c 'import sys; from PIL import Image; im = Image.open(sys.argv[1]); print(im.format, im.n_frames)' "$1"; }

run sim 0 "$sim" --scenario "$root/scenarios/paper.yaml" --steps 40 --quiet --out "$tmp/run" || exit 1
[ -s "$tmp/run/run.mcap" ] || { fail "cas_sim wrote no run.mcap"; exit 1; }

if [ "$have_ffmpeg" -eq 1 ]; then
  if run mp4 0 "$py" "$anim" "$tmp/run"; then
    f="$tmp/run/animation.mp4"
    grep -qx "$f" "$tmp/mp4.out" || fail "mp4: the path not printed"
    got=$(mp4_frames "$f")
    [ "$got" = "h264,40" ] && pass "mp4: default DIR/animation.mp4, ffprobe: $got" || fail "mp4: ffprobe says '$got', expected h264,40"
    ls "$tmp/run"/*.part.* >/dev/null 2>&1 && fail "mp4: a .part file left"
  fi
  expect_status no_ffmpeg 1 ffmpeg env PATH=/nonexistent "$py" "$anim" "$tmp/run" --out "$tmp/x.mp4"
else
  echo "note: no ffmpeg/ffprobe: the MP4 cases skipped"
fi

if [ "$have_pil" -eq 1 ]; then
  # --every 7 on steps 1..40: 1, 8, 15, 22, 29, 36 and the last, 40.
  if run gif 0 "$py" "$anim" "$tmp/run" --format gif --every 7 --fps 5 --out "$tmp/out/a.gif"; then
    got=$(gif_frames "$tmp/out/a.gif")
    [ "$got" = "GIF 7" ] && pass "gif --every 7: Pillow reads $got frames" || fail "gif --every 7: Pillow reads '$got', expected GIF 7"
    # The map fills in: the last frame differs from the first in more than 2 %
    # of the pixels of the map's panel (the upper 60 % of the frame).
    changed=$("$py" -c '
import sys
from PIL import Image, ImageChops
im = Image.open(sys.argv[1])
first = im.convert("RGB"); im.seek(im.n_frames - 1); last = im.convert("RGB")
w, h = first.size
box = (0, 0, w, int(0.6 * h))
diff = ImageChops.difference(first.crop(box), last.crop(box)).convert("L").point(lambda v: 255 if v > 24 else 0)
print("%.1f" % (100.0 * diff.histogram()[255] / (box[2] * box[3])))' "$tmp/out/a.gif")
    "$py" -c 'import sys; sys.exit(0 if float(sys.argv[1]) > 2 else 1)' "$changed" &&
      pass "gif: the map panel changes from the first frame to the last ($changed % of its pixels)" ||
      fail "gif: the map panel barely changes ($changed % of its pixels)"
  fi
  # --max-frames 10: the smallest K within it is 5 (1, 6, ..., 36, and 40: 9 frames).
  if run maxframes 0 "$py" "$anim" "$tmp/run" --max-frames 10 --out "$tmp/b.gif"; then
    got=$(gif_frames "$tmp/b.gif")
    [ "$got" = "GIF 9" ] && pass "--max-frames 10: $got frames (every 5)" || fail "--max-frames 10: '$got', expected GIF 9"
  fi
  # No run.mcap: the connectivity map under the robots, with a note.
  mkdir -p "$tmp/norec"
  cp "$tmp/run"/{metrics.csv,trajectories.csv,summary.json,field.csv} "$tmp/norec/"
  if run norec 0 "$py" "$anim" "$tmp/norec" --format gif --every 10; then
    grep -q '^note:.*run.mcap' "$tmp/norec.err" && pass "no run.mcap: animated, with a note" || fail "no run.mcap: no note naming run.mcap"
    [ "$(gif_frames "$tmp/norec/animation.gif")" = "GIF 5" ] || fail "no run.mcap: not 5 frames"
  fi
else
  echo "note: no Pillow (python3-pil): the GIF cases skipped"
fi

# The maps replayed from the changes alone (only the first whole map kept)
# equal every later whole map, and the last step's equals maps.csv's bound.
if (cd "$root/tools" && "$py" - "$tmp/run" <<'PY'
import sys, os
import numpy as np
import animate
d = sys.argv[1]
ncol, whole, changes = animate.read_map_history(os.path.join(d, "run.mcap"), "bound")
first = min(whole)
replay = animate.MapReplay(ncol, {first: whole[first]}, changes)
for k in sorted(whole):
    assert np.array_equal(replay.at(k).ravel(), whole[k]), "step %d: the changes do not give the whole map" % k
m = np.genfromtxt(os.path.join(d, "maps.csv"), delimiter=",", names=True)
last = max(changes)
got = replay.at(last).ravel()
assert np.allclose(got, m["error_bound"], rtol=1e-6, atol=1e-7), "the last map differs from maps.csv"
print("%d whole maps, %d steps of changes" % (len(whole), len(changes)))
PY
) >"$tmp/replay.out" 2>&1; then pass "map replay: $(cat "$tmp/replay.out")"; else fail "map replay"; sed 's/^/    /' "$tmp/replay.out"; fi

# Bad input.
mkdir -p "$tmp/bad"
cp "$tmp/run"/{metrics.csv,summary.json,run.mcap} "$tmp/bad/"
expect_error missing_trajectories trajectories.csv "$py" "$anim" "$tmp/bad" --format gif
cp "$tmp/run/trajectories.csv" "$tmp/bad/"
head -c 5000 "$tmp/run/run.mcap" >"$tmp/bad/run.mcap"
expect_error truncated_mcap run.mcap "$py" "$anim" "$tmp/bad" --format gif
echo 'not json' >"$tmp/bad/summary.json"
expect_error bad_summary summary.json "$py" "$anim" "$tmp/bad" --format gif
expect_error missing_folder "$tmp/nowhere" "$py" "$anim" "$tmp/nowhere"
expect_error every_zero every "$py" "$anim" "$tmp/run" --every 0
expect_error too_many_frames max-frames "$py" "$anim" "$tmp/run" --every 1 --max-frames 5 --format gif
expect_status unwritable 1 /proc/nonexistent "$py" "$anim" "$tmp/run" --format gif --out /proc/nonexistent/x.gif
expect_error wrong_extension ".gif" "$py" "$anim" "$tmp/run" --format gif --out "$tmp/x.mp4"

if [ "$failures" -ne 0 ]; then echo "test_animate: $failures failure(s)"; exit 1; fi
echo "test_animate: all passed"
