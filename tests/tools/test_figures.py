#!/usr/bin/env python3
"""The drawn elements of tools/plot_results.py's figures, case by case
(issue 23, item 5): each case draws a results folder and checks the
matplotlib artists of the figure as drawn, not only that a PNG was written.

    /usr/bin/python3 tests/tools/test_figures.py [--sim CAS_SIM] [--tools DIR]

The defects it catches, and the checks:

  corner     a base station at a corner (0, 0): its star drawn whole, inside
             the axes (it was clipped to a quarter), and the "connected iff"
             label not over it (the label sat in the lower left corner);
  same_cell  two robots ending on one cell (one parked under the other's end
             marker, each way round): each robot's colour is seen, in at least
             MIN_VISIBLE_PX pixels of the rendered image, inside its own end
             marker (the one drawn last hid the other), and in every Fig. 4
             the base station's star seen (MIN_VISIBLE_PX of its face), also
             with robots on it;
  crowd      six robots ending on one cell (too many rings to nest: spread
             around it, each with a line to its true end): each robot's
             colour seen in its own end marker;
  contrast   every path (Fig. 4 and the final map's bound panel): at points
             every quarter cell along it, the most contrasting of the path's
             colours (its line and the strokes of its edge, composited by
             alpha over the cell) has a WCAG 2 contrast ratio of at least
             MIN_CONTRAST (4.5:1, WCAG's AA level for text; 1.4.11 asks 3:1
             for graphics) against the cell's colour (a white path on
             cividis' yellow has 1.19:1); and every marker of Fig. 4, the
             most contrasting of its face, edge and halo against the cell
             under it, at least MIN_MARKER_CONTRAST (3:1, 1.4.11);
  optimum    Fig. 3 with the optimum of a part on the window's corner cell:
             the X drawn whole inside its panel;
  and with --sim, real runs of cas_sim: scenarios/corner_base.yaml (base at
  (1, 1)), tests/tools/same_cell.yaml (two robots staying on one cell beside
  the base station) and a long run (the paper scenario, 150 steps, with its
  Fig. 3):
  the same checks, and Fig. 4 drawn over the channel map (field.csv; the
  distributed base station writes the same file, byte for byte, which
  tests/tools/distributed_rerun.sh checks).

Exit 0 if all pass, 1 if any fails (each failure printed with its numbers).
"""

import argparse
import math
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
MIN_CONTRAST = 4.5
MIN_MARKER_CONTRAST = 3.0  # WCAG 2.1 1.4.11, non-text contrast
MIN_VISIBLE_PX = 12  # at 100 dpi; a marker of 8 pt is about 90 pixels

failures = []


def check(ok, what):
    print("%s: %s" % ("ok" if ok else "FAIL", what), flush=True)
    if not ok:
        failures.append(what)


# ---------------------------------------------------------------------------
# Synthetic results folders


def write_run(d, robots, ws=(20.0, 20.0), cell=0.5, bs=(0.0, 0.0), p_th=-58.0, bound=None, objective=None):
    """A results folder: `robots` is a list of lists of (x, y), one per step.
    The channel falls off with the distance from the base station; the
    error bound is `bound(x, y)` per cell (default 0.5: cividis' yellow)."""
    import numpy as np
    os.makedirs(d, exist_ok=True)
    steps = len(robots[0])
    nx, ny = int(round(ws[0] / cell)), int(round(ws[1] / cell))
    xs = (np.arange(nx) + 0.5) * cell
    ys = (np.arange(ny) + 0.5) * cell

    def power(x, y):
        return -45.0 - 20.0 * np.log10(1.0 + np.hypot(x - bs[0], y - bs[1]))

    with open(os.path.join(d, "trajectories.csv"), "w") as f:
        f.write("step,robot,x_m,y_m,connected,power_db\n")
        for k in range(steps):
            for r, path in enumerate(robots):
                x, y = path[k]
                p = power(x, y)
                f.write("%d,%d,%g,%g,%d,%.3f\n" % (k + 1, r, x, y, int(p > p_th), p))
    with open(os.path.join(d, "metrics.csv"), "w") as f:
        f.write("step,error_bound,empirical_error,robots_connected\n")
        for k in range(steps):
            f.write("%d,%g,%g,%d\n" % (k + 1, 0.5 - 0.01 * k, 0.05 - 0.001 * k, 1))
    with open(os.path.join(d, "field.csv"), "w") as f, open(os.path.join(d, "maps.csv"), "w") as g:
        f.write("x_m,y_m,power_db\n")
        g.write("x_m,y_m,truth,fused,error_bound\n")
        for j, y in enumerate(ys):
            for i, x in enumerate(xs):
                f.write("%g,%g,%.3f\n" % (x, y, power(x, y)))
                b = 0.5 if bound is None else bound(x, y)
                g.write("%g,%g,%d,%d,%g\n" % (x, y, (i * 7 + j * 3) % 11 == 0, 0, b))
    with open(os.path.join(d, "summary.json"), "w") as f:
        f.write('{"scenario": "test", "strategy": "comm_aware", "seed": 1, "robots": %d, '
                '"power_threshold_db": %g, "base_station_m": [%g, %g], "workspace_m": [%g, %g], '
                '"cell_m": %g}\n' % (len(robots), p_th, bs[0], bs[1], ws[0], ws[1], cell))
    if objective is not None:
        robot, step, cells = objective
        with open(os.path.join(d, "objective_%d_%d.csv" % (robot, step)), "w") as f:
            f.write("x_m,y_m,comm,sensing,current\n")
            for row in cells:
                f.write("%g,%g,%g,%g,%d\n" % row)


def draw(pr, d):
    """Runs plot_results' main on folder d, keeping the figures: {name: figure}."""
    figs = {}

    def keep(fig, outdir, name, args, written):
        figs[name] = fig

    saved = pr.save
    pr.save = keep
    try:
        pr.main([d, "--out", os.path.join(d, "figures")])
    finally:
        pr.save = saved
    for fig in figs.values():
        fig.canvas.draw()
    return figs


# ---------------------------------------------------------------------------
# What is drawn


def marker_lines(ax, marker):
    return [ln for ln in ax.get_lines() if ln.get_marker() == marker and len(ln.get_xdata()) > 0]


def marker_disk(fig, ax, line, i=0):
    """(centre x, y in pixels, radius in pixels) of the i-th marker of a Line2D."""
    x, y = line.get_xdata()[i], line.get_ydata()[i]
    cx, cy = ax.transData.transform((x, y))
    r = (0.5 * line.get_markersize() + 0.5 * line.get_markeredgewidth()) * fig.dpi / 72.0
    return cx, cy, r


def inside_axes(fig, ax, line, what, tol=0.5):
    bb = ax.get_window_extent()
    for i in range(len(line.get_xdata())):
        cx, cy, r = marker_disk(fig, ax, line, i)
        ok = (cx - r >= bb.x0 - tol and cx + r <= bb.x1 + tol and cy - r >= bb.y0 - tol and cy + r <= bb.y1 + tol)
        check(ok, "%s: marker %d drawn whole inside the axes (centre %.1f, %.1f px, radius %.1f px; axes x %.1f..%.1f, "
                  "y %.1f..%.1f)" % (what, i, cx, cy, r, bb.x0, bb.x1, bb.y0, bb.y1))


def find_text(fig, needle):
    from matplotlib.text import Text
    return [t for t in fig.findobj(Text) if needle in t.get_text() and t.get_visible()]


def luminance(rgb):
    """WCAG 2 relative luminance of an sRGB colour (components 0..1)."""
    def lin(c):
        return c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4
    r, g, b = (lin(c) for c in rgb[:3])
    return 0.2126 * r + 0.7152 * g + 0.0722 * b


def contrast(a, b):
    la, lb = luminance(a), luminance(b)
    hi, lo = max(la, lb), min(la, lb)
    return (hi + 0.05) / (lo + 0.05)


def over(colour, alpha, under):
    return tuple(alpha * c + (1 - alpha) * u for c, u in zip(colour[:3], under[:3]))


def path_colours(line):
    """The colours a path is drawn with: its own and those of its path
    effects' strokes (an edge), each with its alpha."""
    from matplotlib.colors import to_rgba
    alpha = line.get_alpha()
    alpha = 1.0 if alpha is None else alpha
    out = [(to_rgba(line.get_color()), alpha)]
    for pe in line.get_path_effects():
        fg = getattr(pe, "_gc", {}).get("foreground")
        if fg is not None:
            out.append((to_rgba(fg), pe._gc.get("alpha", alpha) if pe._gc.get("alpha") is not None else alpha))
    return out


def cell_colour(im, x, y):
    import numpy as np
    a = im.get_array()
    x0, x1, y0, y1 = im.get_extent()
    ny, nx = a.shape
    i = int(np.clip((x - x0) / (x1 - x0) * nx, 0, nx - 1))
    j = int(np.clip((y - y0) / (y1 - y0) * ny, 0, ny - 1))
    v = a[j, i]
    if np.ma.is_masked(v) or not np.isfinite(v):
        return None
    return im.cmap(im.norm(v))


def path_contrast(ax, what, cell):
    """Checks every multi-point line without markers in ax against the image under it."""
    import numpy as np
    ims = ax.get_images()
    if not ims:
        check(False, "%s: no map drawn under the paths" % what)
        return
    im = ims[0]
    lines = [ln for ln in ax.get_lines() if len(ln.get_xdata()) > 1 and ln.get_marker() in (None, "", "None")]
    check(bool(lines), "%s: %d paths drawn" % (what, len(lines)))
    worst = (np.inf, None)
    for ln in lines:
        x, y = np.asarray(ln.get_xdata(), float), np.asarray(ln.get_ydata(), float)
        cols = path_colours(ln)
        for k in range(len(x) - 1):
            n = max(1, int(np.ceil(np.hypot(x[k + 1] - x[k], y[k + 1] - y[k]) / (cell / 4))))
            for t in np.linspace(0, 1, n + 1):
                px, py = x[k] + t * (x[k + 1] - x[k]), y[k] + t * (y[k + 1] - y[k])
                c = cell_colour(im, px, py)
                if c is None:
                    continue
                best = max(contrast(over(col, a, c), c) for col, a in cols)
                if best < worst[0]:
                    worst = (best, (px, py, c))
    if worst[1] is not None:
        px, py, c = worst[1]
        check(worst[0] >= MIN_CONTRAST,
              "%s: paths' contrast against the cells they cross >= %.1f:1 (lowest %.2f:1 at (%.2f, %.2f) m on a cell "
              "of rgb %.2f %.2f %.2f)" % (what, MIN_CONTRAST, worst[0], px, py, c[0], c[1], c[2]))


def marker_contrast(ax, what):
    """Every marker (robots' start and end, the base station) against the
    cell under its centre: the most contrasting of its face, its edge and
    the strokes of its path effects (a halo) >= MIN_MARKER_CONTRAST."""
    from matplotlib.colors import to_rgba
    ims = ax.get_images()
    if not ims:
        return
    worst = None
    for ln in ax.get_lines():
        if ln.get_marker() in (None, "", "None") or len(ln.get_xdata()) == 0:
            continue
        cols = [to_rgba(ln.get_markerfacecolor()), to_rgba(ln.get_markeredgecolor())]
        cols += [to_rgba(pe._gc["foreground"]) for pe in ln.get_path_effects() if "foreground" in getattr(pe, "_gc", {})]
        for x, y in zip(ln.get_xdata(), ln.get_ydata()):
            c = cell_colour(ims[0], x, y)
            if c is None:
                continue
            best = max(contrast(col, c) for col in cols if col[3] > 0)
            if worst is None or best < worst[0]:
                worst = (best, x, y, ln.get_markerfacecolor())
    if worst is not None:
        check(worst[0] >= MIN_MARKER_CONTRAST,
              "%s: markers' contrast against the cell under them >= %.1f:1 (lowest %.2f:1, the marker of face %s "
              "at (%.2f, %.2f) m)" % (what, MIN_MARKER_CONTRAST, worst[0], worst[3], worst[1], worst[2]))


def colour_pixels(fig, ax, colour, centre, radius_px):
    """Pixels of the rendered figure within radius_px of centre (data
    coordinates) whose colour is `colour` (within 12/255 per channel)."""
    import numpy as np
    from matplotlib.colors import to_rgba
    rgba = np.asarray(fig.canvas.buffer_rgba())[..., :3].astype(float) / 255.0
    h = rgba.shape[0]
    cx, cy = ax.transData.transform(centre)
    yy, xx = np.mgrid[0:h, 0:rgba.shape[1]]
    disk = (xx + 0.5 - cx) ** 2 + ((h - yy - 0.5) - cy) ** 2 <= radius_px * radius_px
    want = np.asarray(to_rgba(colour)[:3])
    return int(np.sum(disk & (np.abs(rgba - want).max(axis=2) < 12 / 255.0)))


def visible_star(fig, ax, what):
    """The base station's star: at least MIN_VISIBLE_PX of its face seen."""
    for s in marker_lines(ax, "*"):
        _, _, r = marker_disk(fig, ax, s)
        n = colour_pixels(fig, ax, s.get_markerfacecolor(), (s.get_xdata()[0], s.get_ydata()[0]), r)
        check(n >= MIN_VISIBLE_PX, "%s: %d pixels of the base station's star seen (at least %d wanted)"
                                   % (what, n, MIN_VISIBLE_PX))


def visible_end(fig, ax, robot_colour, end, what):
    """Counts the pixels of the robot's colour inside the end marker(s) at `end`."""
    lines = [ln for ln in marker_lines(ax, "o")
             if abs(ln.get_xdata()[-1] - end[0]) < 1e-9 and abs(ln.get_ydata()[-1] - end[1]) < 1e-9]
    r = max((0.5 * ln.get_markersize() + 0.5 * ln.get_markeredgewidth()) for ln in lines) * fig.dpi / 72.0
    n = colour_pixels(fig, ax, robot_colour, end, r)
    check(n >= MIN_VISIBLE_PX, "%s: %d pixels of its colour %s seen inside the end markers at (%g, %g) "
                               "(at least %d wanted)" % (what, n, robot_colour, end[0], end[1], MIN_VISIBLE_PX))


# ---------------------------------------------------------------------------
# Cases


def check_fig4(pr, figs, what, cell):
    fig = figs["fig4_trajectories"]
    ax = fig.axes[0]
    stars = marker_lines(ax, "*")
    check(len(stars) == 1, "%s: the base station's star drawn" % what)
    for s in stars:
        inside_axes(fig, ax, s, what + ": base station")
        sx, sy, sr = marker_disk(fig, ax, s)
        labels = find_text(fig, "connected iff")
        check(bool(labels), "%s: the 'connected iff' label drawn" % what)
        for t in labels:
            bb = t.get_window_extent()
            # The label's box (its frame too, if it has one) against the star's disk.
            patch = t.get_bbox_patch()
            if patch is not None:
                bb = patch.get_window_extent()
            nx, ny = min(max(sx, bb.x0), bb.x1), min(max(sy, bb.y0), bb.y1)
            d = ((nx - sx) ** 2 + (ny - sy) ** 2) ** 0.5
            check(d > sr, "%s: the 'connected iff' label (x %.0f..%.0f, y %.0f..%.0f px) clear of the star "
                          "(centre %.0f, %.0f px, radius %.1f px)" % (what, bb.x0, bb.x1, bb.y0, bb.y1, sx, sy, sr))
    for ln in marker_lines(ax, "o"):
        inside_axes(fig, ax, ln, what + ": a robot's start or end")
    path_contrast(ax, what + ": Fig. 4", cell)
    marker_contrast(ax, what + ": Fig. 4")
    visible_star(fig, ax, what)


def case_corner(pr, tmp):
    d = os.path.join(tmp, "corner")
    write_run(d, [[(0.25, 0.25), (1.25, 0.75), (2.25, 1.25)], [(9.75, 9.75), (7.75, 8.25), (5.75, 6.75)]],
              bs=(0.0, 0.0))
    check_fig4(pr, draw(pr, d), "corner (base at 0, 0)", 0.5)


def case_same_cell(pr, tmp):
    # Robot 0 parked at A, robot 1 ends on A (drawn after it); robot 3
    # parked at B, robot 2 ends on B (drawn before it).
    a, b = (5.25, 5.25), (12.75, 14.25)
    paths = [[a] * 4, [(9.25, 9.25), (8.25, 7.75), (6.75, 6.25), a],
             [(17.25, 17.25), (15.25, 16.25), (13.75, 15.25), b], [b] * 4]
    d = os.path.join(tmp, "same_cell")
    write_run(d, paths, bs=(10.0, 10.0))
    figs = draw(pr, d)
    fig = figs["fig4_trajectories"]
    for r, p in enumerate(paths):
        visible_end(fig, fig.axes[0], pr.robot_style(r)[0], p[-1], "same_cell: robot %d" % r)


def case_crowd(pr, tmp):
    # Six robots ending on one cell, from six directions: too many to nest,
    # so spread around it; each robot's colour seen in its own end marker
    # (found by its gid, end_<robot>, wherever it was moved to).
    c = (10.25, 10.25)
    paths = [[(c[0] + 8 * math.cos(a), c[1] + 8 * math.sin(a)), c] for a in [k * math.pi / 3 for k in range(6)]]
    d = os.path.join(tmp, "crowd")
    write_run(d, paths, bs=(2.0, 2.0))
    fig = draw(pr, d)["fig4_trajectories"]
    ax = fig.axes[0]
    by_gid = {ln.get_gid(): ln for ln in ax.get_lines()}
    for r in range(len(paths)):
        ln = by_gid.get("end_%d" % r)
        if ln is None:  # drawn without ids: the marker at the robot's end
            visible_end(fig, ax, pr.robot_style(r)[0], c, "crowd: robot %d" % r)
            continue
        _, _, rad = marker_disk(fig, ax, ln)
        n = colour_pixels(fig, ax, pr.robot_style(r)[0], (ln.get_xdata()[0], ln.get_ydata()[0]), rad)
        check(n >= MIN_VISIBLE_PX, "crowd: robot %d: %d pixels of its colour seen in its end marker at (%.2f, %.2f) "
                                   "(at least %d wanted)" % (r, n, ln.get_xdata()[0], ln.get_ydata()[0], MIN_VISIBLE_PX))
        moved = (ln.get_xdata()[0], ln.get_ydata()[0]) != c
        if moved:
            lead = by_gid.get("leader_%d" % r)
            check(lead is not None and (lead.get_xdata()[0], lead.get_ydata()[0]) == c,
                  "crowd: robot %d: moved out of the crowd, with a line to its true end" % r)


def case_contrast(pr, tmp):
    # Paths across the yellow (bound 0.5) and the dark (bound 0) cells; robot
    # 1 (orange) ends on a connected (light) cell of Fig. 4, next to the base.
    d = os.path.join(tmp, "contrast")
    write_run(d, [[(1.25 + k, 10.25) for k in range(18)], [(10.25, 18.25 - k) for k in range(8)] + [(10.25, 11.25)] * 10],
              bs=(10.0, 10.0), bound=lambda x, y: 0.0 if abs(x - 10) < 4 and abs(y - 10) < 4 else 0.5)
    figs = draw(pr, d)
    path_contrast(figs["final_map"].axes[2], "contrast: final map, bound panel", 0.5)
    path_contrast(figs["fig4_trajectories"].axes[0], "contrast: Fig. 4", 0.5)
    marker_contrast(figs["fig4_trajectories"].axes[0], "contrast: Fig. 4")


def check_fig3(figs, what):
    names = [n for n in figs if n.startswith("fig3_")]
    check(bool(names), "%s: a Fig. 3 drawn" % what)
    for n in names:
        fig = figs[n]
        for k, ax in enumerate([a for a in fig.axes if a.get_images()]):
            xs = marker_lines(ax, "X")
            check(len(xs) == 1, "%s: %s panel %d: its optimum marked" % (what, n, k))
            for ln in xs:
                inside_axes(fig, ax, ln, "%s: %s panel %d: optimum" % (what, n, k))


def case_optimum(pr, tmp):
    # A 31 x 31 window (cells of 0.5 m, about 10 px in its panel) in the
    # workspace's corner; the communication optimum on the corner cell
    # (0.25, 0.25), the sensing optimum on the opposite one.
    cells = []
    for j in range(31):
        for i in range(31):
            x, y = 0.25 + 0.5 * i, 0.25 + 0.5 * j
            cells.append((x, y, 1.0 - 0.01 * (i + j), 1.0 + i + j, int(i == 15 and j == 15)))
    d = os.path.join(tmp, "optimum")
    write_run(d, [[(1.25, 1.25), (0.75, 0.75)]], bs=(5.0, 5.0), objective=(0, 1, cells))
    check_fig3(draw(pr, d), "optimum")


def case_sim(pr, tmp, sim, root):
    for name, scenario, extra in (("corner_base", "scenarios/corner_base.yaml", []),
                                  ("same_cell.yaml", "tests/tools/same_cell.yaml", []),
                                  ("paper (long run)", "scenarios/paper.yaml", ["--dump-objective", "0:40"])):
        d = os.path.join(tmp, "sim_" + os.path.basename(scenario).split(".")[0])
        r = subprocess.run([sim, "--scenario", os.path.join(root, scenario), "--quiet", "--out", d] + extra,
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        check(r.returncode == 0, "cas_sim %s ran (%s)" % (scenario, r.stderr.strip()[-200:]))
        if r.returncode:
            continue
        check(os.path.exists(os.path.join(d, "field.csv")), "%s: field.csv written" % name)
        figs = draw(pr, d)
        ax = figs["fig4_trajectories"].axes[0]
        check(bool(ax.get_images()), "%s: Fig. 4 drawn over the channel map" % name)
        check_fig4(pr, figs, name, 0.5)
        if "same_cell" in scenario:
            traj = pr.read_csv(os.path.join(d, "trajectories.csv"), ["step", "robot", "x_m", "y_m"])
            ends = {r: (x, y) for s_, r, x, y in sorted(zip(traj["step"], traj["robot"], traj["x_m"], traj["y_m"]))}
            check(len(set(ends.values())) == 1, "%s: both robots end on one cell (%s)" % (name, ends))
            fig = figs["fig4_trajectories"]
            for r, e in sorted(ends.items()):
                visible_end(fig, fig.axes[0], pr.robot_style(int(r))[0], e, "%s: robot %d" % (name, r))
        path_contrast(figs["final_map"].axes[2], name + ": final map, bound panel", 0.5)
        if extra:
            check_fig3(figs, name)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--sim", help="cas_sim, for the real-run cases")
    p.add_argument("--tools", default=os.path.join(HERE, "..", "..", "tools"), help="the folder of plot_results.py")
    a = p.parse_args()
    sys.path.insert(0, os.path.abspath(a.tools))
    import plot_results as pr  # noqa: E402
    import matplotlib.pyplot as plt
    plt.rcParams.update(pr.STYLE)
    root = os.path.abspath(os.path.join(HERE, "..", ".."))
    with tempfile.TemporaryDirectory(prefix="test_figures.") as tmp:
        for case in (case_corner, case_same_cell, case_crowd, case_contrast, case_optimum):
            case(pr, tmp)
            plt.close("all")
        if a.sim and os.access(a.sim, os.X_OK):
            case_sim(pr, tmp, a.sim, root)
        else:
            print("note: no cas_sim: the real-run cases skipped")
    if failures:
        print("test_figures: %d failure(s)" % len(failures))
        return 1
    print("test_figures: all passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
