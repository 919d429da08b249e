#!/usr/bin/env python3
"""An animation of one run, for slides: an MP4 (ffmpeg) or a GIF.

    tools/animate.py DIR [--out FILE] [--format mp4|gif] [--fps N] [--every K]
                         [--max-frames N] [--dpi N] [--map bound|probability|connectivity]

Reads the results folder DIR, as cas_sim or the distributed base station
writes it, and draws one frame per drawn step: above, the map filling in (the
per-cell error bound of the fused map at the base station, step by step,
from DIR/run.mcap: its whole maps and each step's /map/changes), the base
station, and the robots moving with their trails (filled: connected at that
step; open: not);
below, the error curves of metrics.csv with a cursor at the step.

metrics.csv, trajectories.csv and summary.json are required; run.mcap and
field.csv are optional. Without run.mcap (cas_sim --no-record) the CSV files
hold no per-step maps (maps.csv is the last step's), so the map panel shows
the true connectivity map (field.csv) under the robots instead, with a note.

Exit status: 0 written, 2 bad input (a missing folder or required file, a
malformed file: the message names it; bad arguments), 1 the output cannot be
written or ffmpeg is missing for an MP4, 3 numpy or matplotlib missing.
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.realpath(__file__)))
import plot_results as pr  # noqa: E402  (re-runs with /usr/bin/python3 if matplotlib is missing)
import mcap_read  # noqa: E402

import argparse  # noqa: E402
import base64  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import subprocess  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib import animation  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

InputError = pr.InputError

MAP_TOPICS = {"bound": ("/map/error_bound", "error_bound", "<f4"),
              "probability": ("/map/error_probability", "error_probability", "<f4")}


def parse_args(argv):
    p = argparse.ArgumentParser(description="An MP4 or GIF of one run: the map filling in, the robots, the error.")
    p.add_argument("dir", metavar="DIR", help="results folder (metrics.csv, trajectories.csv, summary.json, run.mcap)")
    p.add_argument("--out", metavar="FILE", help="output file (default DIR/animation.mp4, or .gif with --format gif)")
    p.add_argument("--format", choices=["mp4", "gif"],
                   help="mp4 (H.264, ffmpeg) or gif (Pillow); default from --out's extension, else mp4")
    p.add_argument("--fps", type=float, default=10.0, help="frames per second (default 10)")
    p.add_argument("--every", type=int, metavar="K",
                   help="draw every K-th step (and always the last); default: the smallest K that keeps "
                        "the frames within --max-frames")
    p.add_argument("--max-frames", type=int, default=300, metavar="N", help="at most N frames (default 300)")
    p.add_argument("--dpi", type=int, default=100, help="resolution (default 100: 640 x 720 pixels)")
    p.add_argument("--map", choices=["bound", "probability", "connectivity"], default="bound",
                   help="the map panel: the per-cell error bound (default), the exact error probability, "
                        "or the true connectivity map (no run.mcap needed)")
    a = p.parse_args(argv)
    pr.check_dpi(p, a)
    if not (math.isfinite(a.fps) and 0.1 <= a.fps <= 120):
        p.error("--fps must be in 0.1..120")
    if a.every is not None and a.every < 1:
        p.error("--every must be a positive integer")
    if a.max_frames < 1:
        p.error("--max-frames must be a positive integer")
    if a.format is None:
        a.format = "gif" if a.out and a.out.lower().endswith(".gif") else "mp4"
    if a.out and os.path.splitext(a.out)[1].lower() not in ("", "." + a.format):
        p.error("--out %s does not end in .%s (--format %s)" % (a.out, a.format, a.format))
    return a


def frame_steps(steps, every, max_frames):
    """The steps drawn: every K-th of `steps` (sorted) from the first, and the
    last. K is `every`, or the smallest that keeps the count <= max_frames."""
    n = len(steps)
    if every is None:
        every = max(1, math.ceil((n - 1) / max(1, max_frames - 1))) if n > 1 else 1
    idx = list(range(0, n, every))
    if idx[-1] != n - 1:
        idx.append(n - 1)
    if len(idx) > max_frames:
        raise InputError("--every %d draws %d frames, more than --max-frames %d" % (every, len(idx), max_frames))
    return [int(steps[i]) for i in idx], every


def grid_values(path, msg, field, dtype):
    """The values of a foxglove.Grid message's one field, as float64."""
    try:
        raw = base64.b64decode(msg["data"])
        ncol = int(msg["column_count"])
        names = [f["name"] for f in msg["fields"]]
    except (KeyError, TypeError, ValueError) as e:
        raise InputError("%s: a %s grid without its fields: %s" % (path, field, e))
    if field not in names:
        raise InputError("%s: a grid without the field %s" % (path, field))
    return np.frombuffer(raw, dtype=dtype).astype(float), ncol


def read_map_history(path, kind):
    """From run.mcap: (ncol, {step: whole map}, {step: (cells, values)}) of
    the map `kind` (bound or probability). The map at step k is the last
    whole map at or before k with the later steps' changes applied in order
    (docs/watching.md)."""
    topic, field, dtype = MAP_TOPICS[kind]
    change_key = "error_bound" if kind == "bound" else "error_probability"
    whole, changes, ncol = {}, {}, None
    try:
        for t, log_ns, data in mcap_read.read_messages(path, {topic, "/map/changes"}):
            msg = json.loads(data)
            if t == topic:
                v, ncol = grid_values(path, msg, field, dtype)
                whole[int(msg.get("timestamp", {}).get("sec", log_ns // 1_000_000_000))] = v
            else:
                cells = np.frombuffer(base64.b64decode(msg["cells"]), dtype="<u4")
                vals = np.frombuffer(base64.b64decode(msg[change_key]), dtype="<f4").astype(float)
                if len(cells) != len(vals):
                    raise InputError("%s: /map/changes at step %s: %d cells but %d values"
                                     % (path, msg.get("step"), len(cells), len(vals)))
                changes[int(msg["step"])] = (cells, vals)
    except mcap_read.McapError as e:
        raise InputError("%s: %s" % (path, e))
    except (ValueError, KeyError, TypeError) as e:
        raise InputError("%s: a malformed message: %s" % (path, e))
    if not whole:
        raise InputError("%s: no %s messages (a recording without maps?)" % (path, topic))
    return ncol, whole, changes


class MapReplay:
    """Steps a map through a run: at(k) for increasing k gives the map at k."""

    def __init__(self, ncol, whole, changes):
        self.ncol, self.whole, self.changes = ncol, whole, changes
        first = min(whole)
        self.k, self.v = first, whole[first].copy()

    def at(self, k):
        while self.k < k:
            self.k += 1
            if self.k in self.whole:
                self.v = self.whole[self.k].copy()
            elif self.k in self.changes:
                cells, vals = self.changes[self.k]
                self.v[cells] = vals
        return self.v.reshape(-1, self.ncol)


def load(args):
    d = pr.existing_folder(args.dir, "results")
    mpath, tpath, spath = (os.path.join(d, n) for n in ("metrics.csv", "trajectories.csv", "summary.json"))
    columns = ["step", "error_bound", "empirical_error", "robots_connected"]
    if pr.metrics_has_column(mpath, "error_probability"):
        columns.append("error_probability")
    metrics = pr.read_csv(mpath, columns, integer=("step", "robots_connected"))
    pr.check_unique(mpath, metrics, ["step"])
    traj = pr.read_csv(tpath, ["step", "robot", "x_m", "y_m", "connected", "power_db"],
                       integer=("step", "robot"), binary=("connected",))
    pr.check_unique(tpath, traj, ["robot", "step"])
    summary = pr.read_summary(spath)
    p_th, _ = pr.power_threshold(summary, traj, tpath)
    replay = None
    if args.map != "connectivity":
        rpath = os.path.join(d, "run.mcap")
        if os.path.exists(rpath):
            replay = MapReplay(*read_map_history(rpath, args.map))
        else:
            pr.note("%s: not found (cas_sim --no-record?): the CSV files hold no per-step maps, so the map panel "
                    "shows the true connectivity map instead of the map filling in" % rpath)
            args.map = "connectivity"
    field = None
    fpath = os.path.join(d, "field.csv")
    if args.map == "connectivity":
        if not os.path.exists(fpath):
            pr.note("%s: not found: the robots drawn on a white background" % fpath)
        elif p_th is None:
            pr.note("no power_threshold_db in summary.json and none inferred: the robots drawn on a white background")
        else:
            f = pr.read_csv(fpath, ["x_m", "y_m", "power_db"])
            g = pr.Grid(f["x_m"], f["y_m"], summary["_cell"], fpath)
            field = (g, g.image((f["power_db"] > p_th).astype(float)))
    return metrics, traj, summary, p_th, field, replay


def extent_of(summary, field, ncol, nrow):
    if summary["_cell"] is not None:
        c = summary["_cell"]
        return (0.0, ncol * c, 0.0, nrow * c)
    if field is not None:
        return field[0].extent
    ws = summary["_ws"] or (ncol, nrow)
    return (0.0, ws[0], 0.0, ws[1])


def animate(args):
    metrics, traj, summary, p_th, field, replay = load(args)
    o = np.argsort(metrics["step"], kind="stable")
    st = metrics["step"][o].astype(int)
    frames, every = frame_steps(st, args.every, args.max_frames)
    paths = pr.robot_paths(traj)

    plt.rcParams.update(pr.STYLE)
    plt.rcParams["savefig.bbox"] = None  # every frame the same size (ffmpeg needs it)
    fig = plt.figure(figsize=(6.4, 7.2), dpi=args.dpi)
    gs = fig.add_gridspec(2, 2, height_ratios=[3.0, 1.0], width_ratios=[1.0, 0.035], hspace=0.32, wspace=0.05,
                          left=0.11, right=0.89, top=0.91, bottom=0.08)
    ax, cax, axe = fig.add_subplot(gs[0, 0]), fig.add_subplot(gs[0, 1]), fig.add_subplot(gs[1, :])

    # The map.
    if replay is not None:
        first = replay.at(frames[0])
        cm = plt.get_cmap("cividis").copy()
        im = ax.imshow(first, origin="lower", extent=extent_of(summary, field, first.shape[1], first.shape[0]),
                       cmap=cm, vmin=0.0, vmax=0.5, interpolation="nearest")
        cb = fig.colorbar(im, cax=cax)
        cb.set_label("error bound $\\pi_{e,b}(q)$ [–]" if args.map == "bound"
                     else "error probability of the fused decision [–]")
    else:
        im = None
        if field is not None:
            from matplotlib.colors import ListedColormap, BoundaryNorm
            ax.imshow(field[1], origin="lower", extent=field[0].extent,
                      cmap=ListedColormap([pr.DISCONNECTED_COLOUR, pr.CONNECTED_COLOUR]),
                      norm=BoundaryNorm([-0.5, 0.5, 1.5], 2), interpolation="nearest")
        cax.set_axis_off()
    bs = summary["_bs"]
    if bs is not None:
        # Black, edged in white: cividis' yellow would hide Fig. 4's yellow star.
        ax.plot(*bs, marker="*", ms=15, mfc="black", mec="white", mew=1.2, ls="none", zorder=5,
                path_effects=pr.halo(1.2))
    pr.set_workspace_limits(ax, summary, field[0] if field else None,
                            ((traj["x_m"].min(), traj["x_m"].max()), (traj["y_m"].min(), traj["y_m"].max())))
    trails, dots = [], []
    for i, (r, _) in enumerate(sorted(paths.items())):
        colour, ls = pr.robot_style(i)
        trails.append(ax.plot([], [], color=colour, ls=ls, lw=1.4, zorder=4, path_effects=pr.casing(1.4))[0])
        dots.append(ax.plot([], [], marker="o", ms=8, mfc=colour, mec="white", mew=1.2, ls="none", zorder=6,
                            path_effects=pr.halo(2.0))[0])
    pr.fit_markers(fig, ax)
    handles = [Line2D([], [], marker="o", ms=7, mfc="black", mec="white", ls="none", label="connected"),
               Line2D([], [], marker="o", ms=7, mfc="white", mec="black", mew=1.5, ls="none", label="not connected")]
    if bs is not None:
        handles.append(Line2D([], [], marker="*", ms=11, mfc="black", mec="white", ls="none", label="base station"))
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=len(handles), frameon=False,
              fontsize=7, handletextpad=0.3, columnspacing=1.0)
    ax.set_xlabel("")
    what = {"bound": "Per-cell error bound at the base station", "probability": "Error probability at the base station",
            "connectivity": "Robots on the true connectivity map"}[args.map]
    fig.suptitle(pr.with_label(what, summary), fontsize=10)

    # The error curves, with a cursor.
    axe.plot(st, metrics["error_bound"][o], color=pr.OKABE_ITO[0], lw=1.5, label="error bound (average)")
    if "error_probability" in metrics:
        axe.plot(st, metrics["error_probability"][o], color=pr.OKABE_ITO[1], lw=1.5, ls="-.",
                 label="error probability")
    axe.plot(st, metrics["empirical_error"][o], color=pr.OKABE_ITO[5], lw=1.3, ls="--", label="empirical error")
    axe.set_xlim(st.min() - (st.min() == st.max()), st.max() + (st.min() == st.max()))
    axe.set_ylim(bottom=0)
    axe.set_xlabel("time step k")
    axe.set_ylabel("error [–]")
    axe.grid(True, color="0.88", lw=0.6)
    axe.legend(loc="center right", frameon=False, fontsize=7)
    cursor = axe.axvline(frames[0], color="black", lw=1.0)
    point = axe.plot([], [], marker="o", ms=5, color=pr.OKABE_ITO[0], ls="none")[0]
    label = ax.text(0.0, 1.01, "", transform=ax.transAxes, ha="left", va="bottom", fontsize=9)
    bound_at = dict(zip(st, metrics["error_bound"][o]))
    conn_at = dict(zip(st, metrics["robots_connected"][o].astype(int)))
    n_rob = len(paths)

    def draw(k):
        if im is not None:
            im.set_data(replay.at(k))
        for (r, (ps, x, y, c, _)), trail, dot in zip(sorted(paths.items()), trails, dots):
            m = ps <= k
            trail.set_data(x[m], y[m])
            if m.any():
                j = int(np.flatnonzero(m)[-1])
                dot.set_data([x[j]], [y[j]])
                dot.set_markerfacecolor(trail.get_color() if c[j] else "white")
                dot.set_markeredgecolor("white" if c[j] else trail.get_color())
                dot.set_markeredgewidth(1.2 if c[j] else 2.0)
            else:
                dot.set_data([], [])
        cursor.set_xdata([k, k])
        point.set_data([k], [bound_at[k]])
        label.set_text("step %d of %d   %d of %d robots connected   bound %.3f"
                       % (k, int(st.max()), conn_at[k], n_rob, bound_at[k]))

    out = args.out or os.path.join(args.dir, "animation." + args.format)
    if os.path.dirname(out):
        os.makedirs(os.path.dirname(out), exist_ok=True)
    if args.format == "mp4":
        if not animation.writers.is_available("ffmpeg"):
            raise OSError("ffmpeg not found: an MP4 needs it (apt-get install -y --no-install-recommends ffmpeg), "
                          "or use --format gif")
        # H.264 in yuv420p, what every player and slide program opens; it
        # needs even dimensions (6.4 x 7.2 in at an odd dpi has odd ones), so
        # ffmpeg's scale filter rounds them down to even.
        writer = animation.FFMpegWriter(fps=args.fps, codec="libx264", bitrate=-1,
                                        extra_args=["-pix_fmt", "yuv420p", "-vf", "scale=trunc(iw/2)*2:trunc(ih/2)*2",
                                                    "-crf", "23", "-preset", "medium"],
                                        metadata={"title": what, "comment": pr.run_label(summary)})
    else:
        writer = animation.PillowWriter(fps=args.fps)
    root, ext = os.path.splitext(out)
    tmp = root + ".part" + (ext or "." + args.format)  # the writers go by the extension
    try:
        open(tmp, "wb").close()  # an unwritable output fails here, before any drawing
    except OSError as e:
        raise OSError("%s: cannot write the animation: %s" % (tmp, e.strerror or e))
    t0 = time.monotonic()
    try:
        with writer.saving(fig, tmp, args.dpi):
            for k in frames:
                draw(k)
                writer.grab_frame()
    except subprocess.CalledProcessError as e:
        raise OSError("%s: ffmpeg failed (exit status %d): see its messages above" % (tmp, e.returncode))
    finally:
        if sys.exc_info()[0] is not None and os.path.exists(tmp):
            os.remove(tmp)
    os.replace(tmp, out if ext else out + "." + args.format)
    plt.close(fig)
    pr.note("%d frames (every %d step%s of %d) in %.1f s" % (len(frames), every, "" if every == 1 else "s",
                                                           len(st), time.monotonic() - t0))
    print(out if ext else out + "." + args.format, flush=True)
    return 0


def main(argv=None):
    args = parse_args(argv)
    return animate(args)


if __name__ == "__main__":
    pr.run_main(main)
