#!/usr/bin/env python3
"""Figures of one run of cas_sim (or of the distributed base station).

    tools/plot_results.py DIR [--out OUTDIR] [--dpi N] [--format png|pdf|svg] [--logy]

Reads the results folder DIR and writes into OUTDIR (default DIR/figures) the
equivalents of the figures of Sec. V of the paper:

  fig3_objective_<R>_<S>.png  the communication part E{lambda} (eq. 13) and the
                              sensing part (the bracket of eq. 14) around robot
                              R after step S, one per DIR/objective_<R>_<S>.csv
  fig4_trajectories.png       the true connectivity map (from DIR/field.csv and
                              P_TH) with the robots' trajectories
  fig5_error.png              the spatial average of the error bound and the
                              empirical error against the step
  final_map.png               the fused map beside the ground truth and the
                              per-cell bound at the end of the run (DIR/maps.csv)

metrics.csv, trajectories.csv and summary.json are required; field.csv,
maps.csv and objective_*.csv are optional (the figure is skipped, or drawn
without the map, with a note on stderr). The paths written go to stdout.

Exit status: 0 on success, 2 for bad input (missing folder, missing required
file, malformed file; the message names the file), 3 if matplotlib/numpy are
missing. Never a traceback for bad input.

Python is only used for figures: matplotlib and numpy from Debian
(apt-get install -y --no-install-recommends python3-matplotlib python3-numpy).
"""

import os
import sys

EXIT_BAD_INPUT = 2
EXIT_NO_DEPS = 3
SYSTEM_PYTHON = "/usr/bin/python3"


def ensure_plotting_modules():
    """Imports numpy and matplotlib; if this interpreter lacks them (e.g. a
    pyenv or venv python3 first on PATH), re-executes the script with Debian's
    /usr/bin/python3, which has python3-matplotlib. Exits 3 if none works."""
    try:
        import numpy  # noqa: F401
        import matplotlib  # noqa: F401
        return
    except ImportError as e:
        missing = str(e)
    here = os.path.realpath(sys.executable or "")
    if (os.access(SYSTEM_PYTHON, os.X_OK) and here != os.path.realpath(SYSTEM_PYTHON)
            and not os.environ.get("CAS_PLOT_REEXEC")):
        os.environ["CAS_PLOT_REEXEC"] = "1"
        try:
            os.execv(SYSTEM_PYTHON, [SYSTEM_PYTHON, os.path.abspath(sys.argv[0])] + sys.argv[1:])
        except OSError:
            pass
    sys.stderr.write(
        "error: %s: the plotting tools need numpy and matplotlib (%s); install them with\n"
        "  apt-get install -y --no-install-recommends python3-matplotlib python3-numpy\n"
        % (os.path.basename(sys.argv[0]), missing))
    sys.exit(EXIT_NO_DEPS)


ensure_plotting_modules()

import argparse  # noqa: E402
import glob  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import re  # noqa: E402
import tempfile  # noqa: E402
import warnings  # noqa: E402

# A log axis over an all-zero series (e.g. an empirical error of 0) is drawn
# empty; that is not worth a warning.
warnings.filterwarnings("ignore", message="Data has no positive values")

if not os.environ.get("MPLCONFIGDIR"):
    _home = os.path.expanduser("~")
    if not os.access(_home, os.W_OK):
        os.environ["MPLCONFIGDIR"] = tempfile.mkdtemp(prefix="mpl-")

import numpy as np  # noqa: E402
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib import patheffects  # noqa: E402
from matplotlib.colors import ListedColormap, BoundaryNorm  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Circle, Patch, Rectangle  # noqa: E402

# Okabe & Ito (2008), the colour-blind-safe qualitative palette.
OKABE_ITO = ["#0072B2", "#E69F00", "#009E73", "#CC79A7", "#56B4E9", "#D55E00", "#F0E442", "#000000"]
LINESTYLES = ["-", "--", "-.", ":"]
DISCONNECTED_COLOUR = "#3b3b3b"
CONNECTED_COLOUR = "#ececec"

STYLE = {
    "font.size": 9,
    "axes.titlesize": 10,
    "axes.labelsize": 9,
    "legend.fontsize": 8,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "figure.titlesize": 11,
    "axes.grid": False,
    "savefig.bbox": "tight",
    "savefig.pad_inches": 0.05,
}


class InputError(Exception):
    """Bad input: reported as 'error: <message>' with exit status 2."""


def note(msg):
    sys.stderr.write("note: %s\n" % msg)


def run_main(main):
    """Runs a figure tool's main() as the program (this one's and the others'):
    exits with its status; bad input (InputError) exits 2 with one line
    'error: <message>' and no traceback, an OSError 1, Ctrl-C 130."""
    try:
        sys.exit(main())
    except InputError as e:
        sys.stderr.write("error: %s\n" % e)
        sys.exit(EXIT_BAD_INPUT)
    except OSError as e:
        sys.stderr.write("error: %s\n" % e)
        sys.exit(1)
    except KeyboardInterrupt:
        sys.exit(130)


def existing_folder(path, what):
    """`path`, if it is a folder; else InputError '<path>: no such <what> folder'."""
    if not os.path.isdir(path):
        raise InputError("%s: no such %s folder" % (path, what))
    return path


def check_dpi(parser, args):
    """--dpi in 20..1200, else the parser's usage error (exit 2)."""
    if not 20 <= args.dpi <= 1200:
        parser.error("--dpi must be in 20..1200")


# --------------------------------------------------------------------------
# Input


def metrics_has_column(path, name):
    """True if the CSV's header names `name` (False if unreadable: read_csv reports that)."""
    try:
        with open(path, "r", encoding="utf-8-sig", newline="") as f:
            return name in [h.strip() for h in f.readline().split(",")]
    except (OSError, UnicodeDecodeError):
        return False


def read_csv(path, required, integer=(), binary=()):
    """Reads a numeric CSV with a header; returns {column: float array} for the
    `required` columns (extra columns are allowed and ignored). Raises
    InputError naming the file (and the line) for anything malformed."""
    try:
        with open(path, "r", encoding="utf-8-sig", newline="") as f:
            text = f.read()
    except FileNotFoundError:
        raise InputError("%s: file not found" % path)
    except (OSError, UnicodeDecodeError) as e:
        raise InputError("%s: cannot read: %s" % (path, e))
    lines = text.splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    if not lines or not lines[0].strip():
        raise InputError("%s: empty file (expected the header %s)" % (path, ",".join(required)))
    header = [h.strip() for h in lines[0].split(",")]
    missing = [c for c in required if c not in header]
    if missing:
        raise InputError("%s: missing column%s %s (header is '%s'; expected %s)"
                         % (path, "s" if len(missing) > 1 else "", ", ".join("'%s'" % c for c in missing),
                            lines[0].strip(), ",".join(required)))
    body = lines[1:]
    if not body:
        raise InputError("%s: no data rows after the header" % path)
    ncomma = len(header) - 1
    for i, line in enumerate(body):
        if line.count(",") != ncomma:
            what = "an empty line" if not line.strip() else "%d fields" % (line.count(",") + 1)
            raise InputError("%s: line %d: expected %d fields, found %s" % (path, i + 2, len(header), what))
    cols = [header.index(c) for c in required]
    try:
        data = np.loadtxt(body, delimiter=",", usecols=cols, ndmin=2, dtype=float)
    except ValueError:
        data = None
    if data is None or data.shape != (len(body), len(cols)):
        # Slow path, to name the first bad line and column.
        for i, line in enumerate(body):
            fields = line.split(",")
            for c, k in zip(required, cols):
                try:
                    float(fields[k])
                except ValueError:
                    raise InputError("%s: line %d: column '%s': '%s' is not a number"
                                     % (path, i + 2, c, fields[k].strip()))
        raise InputError("%s: cannot parse as numbers" % path)
    out = {}
    for j, c in enumerate(required):
        v = data[:, j]
        bad = ~np.isfinite(v)
        if c in integer:
            bad |= v != np.round(v)
        if c in binary:
            bad |= (v != 0) & (v != 1)
        if bad.any():
            i = int(np.argmax(bad))
            kind = "0 or 1" if c in binary else ("an integer" if c in integer else "a finite number")
            raise InputError("%s: line %d: column '%s': %s is not %s" % (path, i + 2, c, body[i].split(",")[cols[j]].strip(), kind))
        out[c] = v
    return out


def read_summary(path):
    try:
        with open(path, "r", encoding="utf-8") as f:
            s = json.load(f)
    except FileNotFoundError:
        raise InputError("%s: file not found" % path)
    except (OSError, UnicodeDecodeError) as e:
        raise InputError("%s: cannot read: %s" % (path, e))
    except ValueError as e:
        raise InputError("%s: not valid JSON: %s" % (path, e))
    if not isinstance(s, dict):
        raise InputError("%s: expected a JSON object" % path)

    def number(key, positive=False):
        v = s.get(key)
        if v is None:
            return None
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or (positive and v <= 0):
            raise InputError("%s: '%s' must be a %snumber, found %s" % (path, key, "positive " if positive else "", json.dumps(v)))
        return float(v)

    def pair(key, positive=False):
        v = s.get(key)
        if v is None:
            return None
        ok = isinstance(v, list) and len(v) == 2 and all(
            isinstance(a, (int, float)) and not isinstance(a, bool) and math.isfinite(a) and (not positive or a > 0) for a in v)
        if not ok:
            raise InputError("%s: '%s' must be a list of two %snumbers, found %s" % (path, key, "positive " if positive else "", json.dumps(v)))
        return (float(v[0]), float(v[1]))

    s["_p_th"] = number("power_threshold_db")
    s["_cell"] = number("cell_m", positive=True)
    s["_bs"] = pair("base_station_m")
    s["_ws"] = pair("workspace_m", positive=True)
    s["_dmax"] = number("d_max_m", positive=True)
    return s


class Grid:
    """Cell centres on a regular grid, as an image."""

    def __init__(self, x, y, cell=None, path=""):
        ux, uy = np.unique(x), np.unique(y)
        if cell is None:
            d = np.concatenate([np.diff(ux), np.diff(uy)])
            d = d[d > 1e-9]
            cell = float(d.min()) if d.size else 1.0
        self.cell = cell
        self.x0, self.y0 = float(ux[0]), float(uy[0])
        fx, fy = (x - self.x0) / cell, (y - self.y0) / cell
        self.ix, self.iy = np.rint(fx).astype(int), np.rint(fy).astype(int)
        off = max(np.abs(fx - self.ix).max(), np.abs(fy - self.iy).max())
        if off > 1e-3:
            raise InputError("%s: the cell centres are not on a regular grid of spacing %g m" % (path, cell))
        self.nx, self.ny = int(self.ix.max()) + 1, int(self.iy.max()) + 1
        if self.nx * self.ny > 50_000_000:
            raise InputError("%s: grid of %d x %d cells is too large to draw" % (path, self.nx, self.ny))
        c = cell / 2
        self.extent = (self.x0 - c, self.x0 + (self.nx - 1) * cell + c, self.y0 - c, self.y0 + (self.ny - 1) * cell + c)

    def image(self, v, fill=np.nan):
        a = np.full((self.ny, self.nx), fill, dtype=float)
        a[self.iy, self.ix] = v
        return a


def check_unique(path, data, keys):
    """Raises InputError at the first row whose `keys` repeat an earlier row."""
    k = np.stack([data[c] for c in keys], axis=1)
    _, first = np.unique(k, axis=0, return_index=True)
    if len(first) != len(k):
        dup = np.setdiff1d(np.arange(len(k)), first)[0]
        raise InputError("%s: line %d: a second row for %s" % (
            path, dup + 2, ", ".join("%s %d" % (c, int(data[c][dup])) for c in keys)))


def robot_paths(traj):
    """{robot: (step, x, y, connected, power)} sorted by step."""
    out = {}
    for r in np.unique(traj["robot"]).astype(int):
        m = traj["robot"] == r
        o = np.argsort(traj["step"][m], kind="stable")
        out[r] = tuple(traj[k][m][o] for k in ("step", "x_m", "y_m", "connected", "power_db"))
    return out


def power_threshold(summary, traj, tpath):
    """P_TH from summary.json, else inferred from trajectories.csv (a row is
    connected iff power_db > P_TH). Notes any disagreement."""
    p = summary["_p_th"]
    conn = traj["connected"] == 1
    pw = traj["power_db"]
    if p is not None:
        bad = int(np.sum(conn != (pw > p)))
        if bad:
            note("%s: %d of %d rows disagree with P_TH = %g dB (connected should be power_db > P_TH)"
                 % (tpath, bad, len(pw), p))
        return p, "summary"
    if conn.any() and (~conn).any() and pw[~conn].max() < pw[conn].min():
        p = 0.5 * (pw[~conn].max() + pw[conn].min())
        note("summary.json has no power_threshold_db: P_TH = %.2f dB inferred from %s" % (p, tpath))
        return p, "inferred"
    return None, None


# --------------------------------------------------------------------------
# Figures


def robot_style(i):
    return OKABE_ITO[i % len(OKABE_ITO)], LINESTYLES[(i // len(OKABE_ITO)) % len(LINESTYLES)]


def outline(width=2.5, colour="black"):
    return [patheffects.Stroke(linewidth=width, foreground=colour), patheffects.Normal()]


def casing(core_width):
    """Path effects that draw a line of width `core_width` (pt) with a black
    edge (0.7 pt each side) and a white one outside it (0.8 pt): whatever the
    colour of a cell under it, black or white has a WCAG contrast ratio of at
    least sqrt(1.05 / 0.05) = 4.58 against it (relative luminances 0 and 1),
    so a path stays visible on dark and light cells alike (a white line had
    1.19:1 on cividis' yellow)."""
    return [patheffects.Stroke(linewidth=core_width + 3.0, foreground="white"),
            patheffects.Stroke(linewidth=core_width + 1.4, foreground="black"),
            patheffects.Normal()]


def halo(edge_width):
    """Path effects for a marker whose edge is `edge_width` pt wide: a black
    ring just outside it (0.9 pt), under the marker's own face and edge, so a
    marker with a white edge (or face) stands out on light cells too (an
    orange end marker edged in white had 1.91:1 on a connected cell of Fig.
    4; a yellow one 1.1:1)."""
    return outline(edge_width + 1.8, "black")


def marker_radius_pt(line):
    """Half the drawn size of a Line2D's marker, its edge included, in points."""
    return 0.5 * line.get_markersize() + 0.5 * line.get_markeredgewidth()


def fit_markers(fig, ax, margin_pt=1.5):
    """Widens the axes limits until every marker drawn in `ax` (Line2D
    markers: the base station, the robots' start and end, Fig. 3's optimum)
    lies wholly inside them, so none is clipped at the edge of the map (a
    base station in a corner showed a quarter of its star). The limits grow
    only on the sides where a marker crosses them; the workspace keeps its
    frame (drawn by the caller). Aspect-equal axes change scale as the
    limits grow, so this iterates until nothing moves."""
    for _ in range(6):
        fig.draw_without_rendering()
        x0, x1 = ax.get_xlim()
        y0, y1 = ax.get_ylim()
        bb = ax.get_window_extent()
        pt = fig.dpi / 72.0  # pixels per point
        sx, sy = (x1 - x0) / bb.width, (y1 - y0) / bb.height  # data units per pixel
        nx0, nx1, ny0, ny1 = x0, x1, y0, y1
        for line in ax.get_lines():
            if line.get_marker() in (None, "", "None", " ") or not line.get_visible():
                continue
            x, y = (np.asarray(v, dtype=float) for v in line.get_data())
            if x.size == 0:
                continue
            r = (marker_radius_pt(line) + margin_pt) * pt
            nx0, nx1 = min(nx0, float(np.min(x)) - r * sx), max(nx1, float(np.max(x)) + r * sx)
            ny0, ny1 = min(ny0, float(np.min(y)) - r * sy), max(ny1, float(np.max(y)) + r * sy)
        if (nx0, nx1, ny0, ny1) == (x0, x1, y0, y1):
            return
        ax.set_xlim(nx0, nx1)
        ax.set_ylim(ny0, ny1)


def frame_workspace(ax, extent):
    """A thin frame around the workspace (x0, x1, y0, y1), for when
    fit_markers has widened the axes beyond it."""
    x0, x1, y0, y1 = extent
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ec="0.35", lw=0.8, zorder=2.5))


def nested_sizes(points, base_ms, ring_pt, near, max_nested=3):
    """Sizes (pt), zorder offsets and displacements (data units) for markers
    at `points` (a list of (x, y)), so that markers within `near` (data
    units: a marker's width) of each other do not hide one another. A group
    of up to `max_nested` nests as rings: the first (lowest id) largest and
    lowest, each next one `2 * ring_pt` smaller and above it. A larger group
    (a crowded team), whose rings would be too thin to see, is spread on a
    circle around the group's first point, side by side, the lowest id at
    the top and then clockwise; the caller draws a line from each moved
    marker to its true point. A lone marker keeps base_ms, unmoved."""
    n = len(points)
    group = list(range(n))
    for i in range(n):
        for j in range(i):
            if group[j] == j and math.hypot(points[i][0] - points[j][0], points[i][1] - points[j][1]) < near:
                group[i] = j
                break
    sizes, orders, moves = [base_ms] * n, [0.0] * n, [(0.0, 0.0)] * n
    for g in sorted(set(group)):
        members = [i for i in range(n) if group[i] == g]
        k = len(members)
        if k < 2:
            continue
        if k <= max_nested:
            for rank, i in enumerate(members):
                sizes[i] = base_ms + 2 * ring_pt * (k - 1 - rank)
                orders[i] = 0.01 * rank
            continue
        radius = max(near, 1.15 * near * k / (2 * math.pi))  # neighbours a marker and a bit apart
        cx, cy = points[g]
        for rank, i in enumerate(members):
            a = math.pi / 2 - 2 * math.pi * rank / k
            moves[i] = (cx + radius * math.cos(a) - points[i][0], cy + radius * math.sin(a) - points[i][1])
    return sizes, orders, moves


def run_label(summary):
    bits = []
    for k in ("scenario", "strategy"):
        if isinstance(summary.get(k), str):
            bits.append(summary[k])
    if isinstance(summary.get("seed"), int):
        bits.append("seed %d" % summary["seed"])
    return ", ".join(bits)


def with_label(title, summary):
    lab = run_label(summary)
    return "%s\n(%s)" % (title, lab) if lab else title


def set_workspace_limits(ax, summary, grid=None, pts=None):
    if summary["_ws"] is not None:
        ax.set_xlim(0, summary["_ws"][0])
        ax.set_ylim(0, summary["_ws"][1])
    elif grid is not None:
        ax.set_xlim(grid.extent[0], grid.extent[1])
        ax.set_ylim(grid.extent[2], grid.extent[3])
    elif pts is not None:
        (x0, x1), (y0, y1) = pts
        pad = 0.05 * max(x1 - x0, y1 - y0, 1.0)
        ax.set_xlim(x0 - pad, x1 + pad)
        ax.set_ylim(y0 - pad, y1 + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def save(fig, outdir, name, args, written):
    path = os.path.join(outdir, "%s.%s" % (name, args.format))
    fig.savefig(path, dpi=args.dpi, format=args.format)
    plt.close(fig)
    written.append(path)
    print(path, flush=True)


def fig3_objective(path, robot, step, summary, paths, args, outdir, written):
    d = read_csv(path, ["x_m", "y_m", "comm", "sensing", "current"], binary=("current",))
    g = Grid(d["x_m"], d["y_m"], summary["_cell"], path)
    cur = np.flatnonzero(d["current"] == 1)
    if cur.size:
        here = (d["x_m"][cur[0]], d["y_m"][cur[0]])
    elif robot in paths and step in paths[robot][0]:
        k = int(np.flatnonzero(paths[robot][0] == step)[0])
        here = (paths[robot][1][k], paths[robot][2][k])
    else:
        here = None
        note("%s: no cell has current = 1 and trajectories.csv has no robot %d at step %d: robot not marked"
             % (path, robot, step))
    nxt = None
    if robot in paths and (step + 1) in paths[robot][0]:
        k = int(np.flatnonzero(paths[robot][0] == step + 1)[0])
        nxt = (paths[robot][1][k], paths[robot][2][k])

    d_max = args.d_max if args.d_max is not None else summary["_dmax"]
    fig, axes = plt.subplots(1, 2, figsize=(8.6, 4.1), constrained_layout=True)
    parts = [
        ("comm", "Communication part  $\\mathbb{E}\\{\\lambda_{i,k+1}\\}$ (eq. 13)",
         "probability of being connected [–]", "viridis", (0.0, 1.0)),
        ("sensing", "Sensing part  $\\int_\\mathcal{W} \\mathrm{KL}\\,dq - C_{i,k}$ (eq. 14)",
         "expected information gain [nat·m²]", "cividis", (None, None)),
    ]
    for ax, (key, title, unit, cmap, (lo, hi)) in zip(axes, parts):
        cm = plt.get_cmap(cmap).copy()
        cm.set_bad("#d9d9d9")
        im = ax.imshow(g.image(d[key]), origin="lower", extent=g.extent, cmap=cm, vmin=lo, vmax=hi,
                       interpolation="nearest")
        cb = fig.colorbar(im, ax=ax, shrink=0.82, pad=0.02)
        cb.set_label(unit)
        best = int(np.argmax(d[key]))
        if here is not None:
            ax.plot(*here, marker="o", ms=13, mfc="none", mec="white", mew=2.0, ls="none", zorder=5,
                    path_effects=outline(4.0))
        if nxt is not None:
            ax.plot(*nxt, marker="^", ms=7, mfc="#D55E00", mec="white", mew=1.0, ls="none", zorder=6)
        if here is not None and d_max:
            ax.add_patch(Circle(here, d_max, fill=False, ec="white", lw=1.2, ls="--", zorder=4))
        ax.plot(d["x_m"][best], d["y_m"][best], marker="X", ms=11, mfc="white", mec="black", mew=1.0,
                ls="none", zorder=7, gid="optimum")
        ax.set_title(title)
        ax.set_xlim(g.extent[0], g.extent[1])
        ax.set_ylim(g.extent[2], g.extent[3])
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
    # An optimum (or the robot) on the window's edge cell: widen each panel
    # so its markers are drawn whole (they were cut, or fell outside).
    for ax in axes:
        fit_markers(fig, ax)
    handles = [Line2D([], [], marker="X", ms=10, mfc="white", mec="black", ls="none", label="optimum of this part"),
               Line2D([], [], marker="o", ms=10, mfc="none", mec="black", mew=2.0, ls="none",
                      label="robot %d after step %d" % (robot, step))]
    if here is not None and d_max:
        handles.append(Line2D([], [], color="black", lw=1.2, ls="--", label="reach $d_{max}$ = %g m" % d_max))
    if nxt is not None:
        handles.append(Line2D([], [], marker="^", ms=7, mfc="#D55E00", mec="white", ls="none",
                              label="position chosen for step %d" % (step + 1)))
    fig.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=min(4, len(handles)),
               frameon=False)
    fig.suptitle(with_label("Objective of eq. (14) around robot %d after step %d" % (robot, step), summary))
    save(fig, outdir, "fig3_objective_%d_%d" % (robot, step), args, written)


def fig4_trajectories(field_path, summary, traj, paths, p_th, args, outdir, written):
    fig, ax = plt.subplots(figsize=(6.0, 5.6), constrained_layout=True)
    grid = None
    handles = []
    if field_path is not None and p_th is not None:
        f = read_csv(field_path, ["x_m", "y_m", "power_db"])
        grid = Grid(f["x_m"], f["y_m"], summary["_cell"], field_path)
        conn = grid.image((f["power_db"] > p_th).astype(float))
        cm = ListedColormap([DISCONNECTED_COLOUR, CONNECTED_COLOUR])
        cm.set_bad("white")
        ax.imshow(conn, origin="lower", extent=grid.extent, cmap=cm, norm=BoundaryNorm([-0.5, 0.5, 1.5], 2),
                  interpolation="nearest")
        frac = float(np.mean(f["power_db"] > p_th))
        handles += [Patch(fc=CONNECTED_COLOUR, ec="0.5", label="connected (%.0f %%)" % (100 * frac)),
                    Patch(fc=DISCONNECTED_COLOUR, ec="0.5", label="not connected")]
    bs = summary["_bs"]
    if bs is not None:
        ax.plot(*bs, marker="*", ms=16, mfc="#F0E442", mec="black", mew=1.0, ls="none", zorder=3.5,
                gid="base_station")
        handles.append(Line2D([], [], marker="*", ms=13, mfc="#F0E442", mec="black", ls="none", label="base station"))
    many = len(paths) > 10
    xs, ys = traj["x_m"], traj["y_m"]
    set_workspace_limits(ax, summary, grid, ((xs.min(), xs.max()), (ys.min(), ys.max())))
    # End markers that fall on one another (a robot parked where another
    # ended) nest as rings, the lowest id outermost, so each stays visible.
    fig.draw_without_rendering()
    bb = ax.get_window_extent()
    near = 8.0 * fig.dpi / 72.0 * (ax.get_xlim()[1] - ax.get_xlim()[0]) / bb.width  # one marker width
    robots = sorted(paths.items())
    end_ms, end_z, end_moves = nested_sizes([(p[1][-1], p[2][-1]) for _, p in robots], 8.0, 4.0, near)
    for i, (r, (st, x, y, c, _)) in enumerate(robots):
        colour, ls = robot_style(i)
        frac = 100.0 * float(np.mean(c))
        ax.plot(x, y, color=colour, ls=ls, lw=1.6, zorder=3, path_effects=casing(1.6), gid="path_%d" % r)
        ax.plot(x[0], y[0], marker="o", ms=8, mfc="white", mec=colour, mew=2.0, ls="none", zorder=4,
                gid="start_%d" % r, path_effects=halo(2.0))
        ex, ey = x[-1] + end_moves[i][0], y[-1] + end_moves[i][1]
        if end_moves[i] != (0.0, 0.0):  # spread out of a crowd: a line to where it ended
            ax.plot([x[-1], ex], [y[-1], ey], color="black", lw=0.6, zorder=4.5, path_effects=casing(0.6),
                    gid="leader_%d" % r)
        ax.plot(ex, ey, marker="o", ms=end_ms[i], mfc=colour, mec="white", mew=1.0, ls="none",
                zorder=5 + end_z[i], gid="end_%d" % r, path_effects=halo(1.0))
        if many:
            ax.annotate(str(r), (ex, ey), xytext=(4, 4), textcoords="offset points", fontsize=7,
                        color="black", path_effects=outline(2.0, "white"), zorder=6)
        else:
            handles.append(Line2D([], [], color=colour, ls=ls, lw=1.6,
                                  label="robot %d (connected %.0f %%)" % (r, frac)))
    if many:
        handles.append(Line2D([], [], color="black", lw=1.6, label="%d robots (id at the end)" % len(paths)))
    handles += [Line2D([], [], marker="o", ms=7, mfc="white", mec="black", mew=1.5, ls="none", label="start"),
                Line2D([], [], marker="o", ms=7, mfc="black", mec="white", ls="none", label="end")]
    if len(set(end_ms)) > 1:
        handles.append(Line2D([], [], marker="o", ms=11, mfc="#777777", mec="white", ls="none",
                              label="ends on one cell: nested"))
    if any(m != (0.0, 0.0) for m in end_moves):
        handles.append(Line2D([], [], color="black", lw=0.6, path_effects=casing(0.6),
                              label="ends in a crowd: spread, line to the end"))
    frame_workspace(ax, (*ax.get_xlim(), *ax.get_ylim()))
    fit_markers(fig, ax)
    title = "Trajectories on the true connectivity map"
    if grid is None:
        title = "Trajectories (no connectivity map)"
    ax.set_title(with_label(title, summary))
    # The threshold goes with the legend, below the axes, where it can cover
    # neither the base station nor a robot (inside, at a corner, it hid the
    # star of a base station there).
    legend_title = None
    if p_th is not None and grid is not None:
        legend_title = "connected iff $P_{dB}(q) > P_{TH}$ = %.4g dB" % p_th
    fig.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=3, frameon=False,
               title=legend_title, title_fontsize=8)
    save(fig, outdir, "fig4_trajectories", args, written)


def fig5_error(metrics, summary, args, outdir, written):
    o = np.argsort(metrics["step"], kind="stable")
    st = metrics["step"][o]
    fig, (ax, axc) = plt.subplots(2, 1, figsize=(6.4, 5.0), sharex=True, constrained_layout=True,
                                  gridspec_kw={"height_ratios": [3.2, 1]})
    ax.plot(st, metrics["error_bound"][o], color=OKABE_ITO[0], lw=1.8,
            label="Bhattacharyya bound, spatial average $\\pi_{k,\\mathrm{ave}}$")
    if "error_probability" in metrics:
        ax.plot(st, metrics["error_probability"][o], color=OKABE_ITO[1], lw=1.8, ls="-.",
                label="exact error probability of the fused decision, spatial average")
        hw = metrics.get("error_probability_halfwidth")
        if hw is not None and float(np.max(hw[o])) > 1e-6:  # the grid method's accuracy, where visible
            p = metrics["error_probability"][o]
            ax.fill_between(st, np.maximum(p - hw[o], 0.0), p + hw[o], color=OKABE_ITO[1], alpha=0.25, lw=0,
                            label="its accuracy (± error_probability_halfwidth)")
    ax.plot(st, metrics["empirical_error"][o], color=OKABE_ITO[5], lw=1.6, ls="--",
            label="empirical error (misclassified fraction of cells)")
    if args.logy:
        ax.set_yscale("log")
    else:
        ax.set_ylim(bottom=0)
    ax.set_ylabel("probability of detection error [–]")
    ax.grid(True, which="major", color="0.88", lw=0.6)
    ax.legend(loc="best", frameon=False)
    ax.set_title(with_label("Spatial average of the detection error at the base station", summary))
    axc.step(st, metrics["robots_connected"][o], where="mid", color=OKABE_ITO[2], lw=1.4)
    n = summary.get("robots")
    top = n if isinstance(n, int) and n > 0 else max(1, int(metrics["robots_connected"].max()))
    axc.set_ylim(-0.2, top + 0.4)
    axc.yaxis.get_major_locator().set_params(integer=True)
    axc.set_ylabel("robots\nconnected")
    axc.set_xlabel("time step k")
    axc.grid(True, color="0.88", lw=0.6)
    axc.set_xlim(st.min() - (st.min() == st.max()), st.max() + (st.min() == st.max()))
    save(fig, outdir, "fig5_error", args, written)


def final_map(maps_path, summary, paths, args, outdir, written):
    m = read_csv(maps_path, ["x_m", "y_m", "truth", "fused", "error_bound"], binary=("truth", "fused"))
    g = Grid(m["x_m"], m["y_m"], summary["_cell"], maps_path)
    truth, fused = m["truth"], m["fused"]
    fig, axes = plt.subplots(1, 3, figsize=(11.5, 4.2), constrained_layout=True)
    two = ListedColormap(["#f7f7f7", "#0072B2"])
    two.set_bad("white")
    ax = axes[0]
    ax.imshow(g.image(truth), origin="lower", extent=g.extent, cmap=two, vmin=0, vmax=1, interpolation="nearest")
    ax.set_title("Ground truth (%d targets)" % int(truth.sum()))
    # Fused map, coloured by its agreement with the truth.
    cat = np.where(fused == 1, np.where(truth == 1, 1, 2), np.where(truth == 1, 3, 0))
    four = ListedColormap(["#f7f7f7", "#0072B2", "#CC79A7", "#D55E00"])
    four.set_bad("white")
    ax = axes[1]
    ax.imshow(g.image(cat), origin="lower", extent=g.extent, cmap=four, norm=BoundaryNorm([-0.5, 0.5, 1.5, 2.5, 3.5], 4),
              interpolation="nearest")
    wrong = int(np.sum(fused != truth))
    ax.set_title("Fused map at the base station\n(%d of %d cells wrong, %.2f %%)" % (wrong, len(truth), 100.0 * wrong / len(truth)))
    ax.legend(handles=[Patch(fc="#0072B2", label="target, detected"), Patch(fc="#D55E00", label="target, missed"),
                       Patch(fc="#CC79A7", label="false alarm"), Patch(fc="#f7f7f7", ec="0.6", label="no target")],
              loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2, frameon=False)
    ax = axes[2]
    cm = plt.get_cmap("cividis").copy()
    cm.set_bad("white")
    im = ax.imshow(g.image(m["error_bound"]), origin="lower", extent=g.extent, cmap=cm, vmin=0,
                   vmax=max(0.5, float(m["error_bound"].max())), interpolation="nearest")
    cb = fig.colorbar(im, ax=ax, shrink=0.8, pad=0.02)
    cb.set_label("error bound $\\pi_{e,b}(q)$ [–]")
    ax.set_title("Per-cell Bhattacharyya bound\n(mean %.3f)" % float(m["error_bound"].mean()))
    for r, (st, x, y, c, _) in sorted(paths.items()):
        ax.plot(x, y, color="black", lw=0.8, path_effects=casing(0.8), gid="path_%d" % r)
    for ax in axes:
        set_workspace_limits(ax, summary, g)
    for ax in axes[1:]:
        ax.set_ylabel("")
    axes[0].legend(handles=[Patch(fc="#0072B2", label="target"), Patch(fc="#f7f7f7", ec="0.6", label="no target")],
                   loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2, frameon=False)
    axes[2].text(0.5, -0.16, "robot trajectories: black, edged in white", transform=axes[2].transAxes, ha="center", va="top", fontsize=8)
    steps = int(max(p[0].max() for p in paths.values())) if paths else None
    fig.suptitle(with_label("Target maps at the end of the run" + (" (step %d)" % steps if steps else ""), summary))
    save(fig, outdir, "final_map", args, written)


# --------------------------------------------------------------------------


def parse_args(argv):
    p = argparse.ArgumentParser(
        description="Figures (paper Figs. 3-5 and the final maps) of one cas_sim results folder.")
    p.add_argument("dir", metavar="DIR", help="results folder (metrics.csv, trajectories.csv, summary.json, ...)")
    p.add_argument("--out", metavar="OUTDIR", help="output folder (default DIR/figures)")
    p.add_argument("--dpi", type=int, default=100, help="resolution of raster figures (default 100)")
    p.add_argument("--format", default="png", choices=["png", "pdf", "svg"], help="file format (default png)")
    p.add_argument("--logy", action="store_true", help="logarithmic error axis in fig5")
    p.add_argument("--d-max", type=float, metavar="M",
                   help="draw the reach of one move (d_max, m) around the robot in fig3 "
                        "(default: summary.json d_max_m if present, else not drawn)")
    a = p.parse_args(argv)
    check_dpi(p, a)
    if a.d_max is not None and not (math.isfinite(a.d_max) and a.d_max > 0):
        p.error("--d-max must be a positive number")
    return a


def main(argv=None):
    args = parse_args(argv)
    d = existing_folder(args.dir, "results")
    mpath, tpath, spath = (os.path.join(d, n) for n in ("metrics.csv", "trajectories.csv", "summary.json"))
    columns = ["step", "error_bound", "empirical_error", "robots_connected"]
    if metrics_has_column(mpath, "error_probability"):  # results written before the column existed lack it
        columns.append("error_probability")
    if metrics_has_column(mpath, "error_probability_halfwidth"):
        columns.append("error_probability_halfwidth")
    metrics = read_csv(mpath, columns, integer=("step", "robots_connected"))
    traj = read_csv(tpath, ["step", "robot", "x_m", "y_m", "connected", "power_db"],
                    integer=("step", "robot"), binary=("connected",))
    check_unique(mpath, metrics, ["step"])
    check_unique(tpath, traj, ["robot", "step"])
    summary = read_summary(spath)
    paths = robot_paths(traj)
    p_th, _ = power_threshold(summary, traj, tpath)

    outdir = args.out or os.path.join(d, "figures")
    try:
        os.makedirs(outdir, exist_ok=True)
    except OSError as e:
        raise InputError("%s: cannot create the output folder: %s" % (outdir, e))
    if not os.access(outdir, os.W_OK):
        raise InputError("%s: output folder is not writable" % outdir)

    plt.rcParams.update(STYLE)
    written = []

    objectives = []
    for f in sorted(glob.glob(os.path.join(d, "objective_*.csv"))):
        mt = re.fullmatch(r"objective_(\d+)_(\d+)\.csv", os.path.basename(f))
        if mt:
            objectives.append((int(mt.group(1)), int(mt.group(2)), f))
        else:
            note("%s: name is not objective_<ROBOT>_<STEP>.csv: ignored" % f)
    if not objectives:
        note("%s: no objective_<R>_<S>.csv (run cas_sim --dump-objective R:S): fig3 skipped" % d)
    for r, s, f in sorted(objectives):
        fig3_objective(f, r, s, summary, paths, args, outdir, written)

    fpath = os.path.join(d, "field.csv")
    if not os.path.exists(fpath):
        note("%s: not found: fig4 drawn without the connectivity map" % fpath)
        fpath = None
    elif p_th is None:
        note("no power_threshold_db in summary.json and it cannot be inferred from trajectories.csv: "
             "fig4 drawn without the connectivity map")
        fpath = None
    if summary["_bs"] is None:
        note("%s: no base_station_m: base station not marked in fig4" % spath)
    fig4_trajectories(fpath, summary, traj, paths, p_th, args, outdir, written)

    fig5_error(metrics, summary, args, outdir, written)

    mapath = os.path.join(d, "maps.csv")
    if os.path.exists(mapath):
        final_map(mapath, summary, paths, args, outdir, written)
    else:
        note("%s: not found: final_map skipped" % mapath)

    return 0


if __name__ == "__main__":
    run_main(main)
