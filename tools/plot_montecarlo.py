#!/usr/bin/env python3
"""Monte Carlo figures: the detection error against time per strategy, or,
for a sweep, each metric against the swept key.

    tools/plot_montecarlo.py MC [MC ...] [--out FILE] [--dpi N] [--logy] [--x KEY]

A study without a sweep: reads the per-run metrics
MC/runs/<strategy>/seed-<N>/metrics.csv and draws, per strategy, the mean over
the runs of the spatially averaged error bound (top panel) and of the
empirical error (bottom panel) against the step, with a 95 % confidence band
(mean +- 1.96 sd / sqrt(n), sd over the n runs that have the step).
MC/aggregate.csv is optional: when present it is checked and gives the order
of the strategies. Writes FILE (default MC/montecarlo_error.png).

A sweep (`cas_sim --sweep`: aggregate.csv has a column per swept key after
its usual ones): draws the time-averaged bound, the final bound and the
connected fraction against the swept key KEY (--x, default the first), a line
per strategy (and per value of any other swept key) with the 95 % confidence
band of aggregate.csv; several MC folders are overlaid (a marker each).
Writes FILE (default MC/sweep.png of the first folder).

Colours: one per strategy in every figure (tools/strategy_style.py). FILE may
end in .png, .pdf or .svg; its path is printed.

Exit status: 0 on success, 2 for bad input (missing folder, no runs, a missing
or malformed metrics.csv, a malformed aggregate.csv, several folders that are
not sweeps of one key; the message names the file), 3 if matplotlib/numpy are
missing.
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.realpath(__file__)))
# Importing plot_results re-executes this script with /usr/bin/python3 if the
# current interpreter lacks matplotlib (see ensure_plotting_modules there).
import plot_results as pr  # noqa: E402
import strategy_style as ss  # noqa: E402

import argparse  # noqa: E402
import csv  # noqa: E402
import json  # noqa: E402
import re  # noqa: E402
import warnings  # noqa: E402

import numpy as np  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402

InputError = pr.InputError

AGGREGATE_COLUMNS = [
    "strategy", "runs", "final_error_bound_mean", "final_error_bound_ci95", "final_empirical_error_mean",
    "final_empirical_error_ci95", "time_averaged_error_bound_mean", "time_averaged_error_bound_ci95",
    "connected_fraction_mean", "connected_fraction_ci95"]
# The columns aggregate.csv always has; a sweep's keys follow them.
BASE_COLUMNS = [
    "strategy", "runs", "final_error_bound_mean", "final_error_bound_ci95", "final_empirical_error_mean",
    "final_empirical_error_ci95", "time_averaged_error_bound_mean", "time_averaged_error_bound_ci95",
    "time_averaged_empirical_error_mean", "time_averaged_empirical_error_ci95", "connected_fraction_mean",
    "connected_fraction_ci95"]
# One colour per strategy, defined once (tools/strategy_style.py); the names
# stay for the tools that import them.
STRATEGY_COLOURS = ss.STRATEGY_COLOURS
SPARE_COLOURS = ss.SPARE_COLOURS
STRATEGY_LINESTYLES = ss.STRATEGY_LINESTYLES


def read_aggregate_table(path):
    """(swept keys, rows) of aggregate.csv: the keys are the columns after BASE_COLUMNS."""
    try:
        with open(path, "r", encoding="utf-8-sig", newline="") as f:
            rows = list(csv.reader(f))
    except (OSError, UnicodeDecodeError) as e:
        raise InputError("%s: cannot read: %s" % (path, e))
    except csv.Error as e:
        raise InputError("%s: malformed CSV: %s" % (path, e))
    rows = [r for r in rows if any(c.strip() for c in r)]
    if not rows:
        raise InputError("%s: empty file" % path)
    header = [h.strip() for h in rows[0]]
    missing = [c for c in AGGREGATE_COLUMNS if c not in header]
    if missing:
        raise InputError("%s: missing column%s %s (header is '%s')"
                         % (path, "s" if len(missing) > 1 else "", ", ".join("'%s'" % c for c in missing), ",".join(rows[0])))
    keys = header[len(BASE_COLUMNS):] if header[:len(BASE_COLUMNS)] == BASE_COLUMNS else []
    out = []
    for i, r in enumerate(rows[1:]):
        if len(r) != len(header):
            raise InputError("%s: line %d: expected %d fields, found %d" % (path, i + 2, len(header), len(r)))
        rec = dict(zip(header, (c.strip() for c in r)))
        for c in AGGREGATE_COLUMNS[1:]:
            try:
                v = float(rec[c])
            except ValueError:
                raise InputError("%s: line %d: column '%s': '%s' is not a number" % (path, i + 2, c, rec[c]))
            rec[c] = v
        if rec["runs"] != int(rec["runs"]) or rec["runs"] < 0:
            raise InputError("%s: line %d: column 'runs': %s is not a count" % (path, i + 2, rec["runs"]))
        out.append(rec)
    return keys, out


def read_aggregate(path):
    """{strategy: row} of aggregate.csv (a study without a sweep: one row per strategy)."""
    return {rec["strategy"]: rec for rec in read_aggregate_table(path)[1]}


def find_runs(mc):
    runs_dir = os.path.join(mc, "runs")
    if not os.path.isdir(runs_dir):
        raise InputError("%s: no runs/ folder (expected runs/<strategy>/seed-<N>/metrics.csv)" % mc)
    found = {}
    for st in sorted(os.listdir(runs_dir)):
        sdir = os.path.join(runs_dir, st)
        if not os.path.isdir(sdir):
            continue
        seeds = []
        for name in os.listdir(sdir):
            m = re.fullmatch(r"seed-(\d+)", name)
            if m and os.path.isdir(os.path.join(sdir, name)):
                seeds.append((int(m.group(1)), os.path.join(sdir, name)))
            else:
                pr.note("%s: not a seed-<N> folder: ignored" % os.path.join(sdir, name))
        if seeds:
            found[st] = sorted(seeds)
        else:
            pr.note("%s: no seed-<N> runs: strategy ignored" % sdir)
    if not found:
        raise InputError("%s: no runs found (expected runs/<strategy>/seed-<N>/metrics.csv)" % runs_dir)
    return found


def stack(runs, path_of):
    """Per-step mean, 95 % half-width and count of error_bound and empirical_error."""
    series = []
    for seed, rdir in runs:
        p = os.path.join(rdir, "metrics.csv")
        m = pr.read_csv(p, ["step", "error_bound", "empirical_error"], integer=("step",))
        series.append((p, m))
    steps = np.unique(np.concatenate([m["step"] for _, m in series]))
    lengths = sorted({len(np.unique(m["step"])) for _, m in series})
    if len(lengths) > 1:
        pr.note("%s: runs cover different numbers of steps (%s): each step averages the runs that have it"
                % (path_of, ", ".join(map(str, lengths))))
    out = {}
    for key in ("error_bound", "empirical_error"):
        a = np.full((len(series), len(steps)), np.nan)
        for i, (_, m) in enumerate(series):
            a[i, np.searchsorted(steps, m["step"])] = m[key]
        n = np.sum(~np.isnan(a), axis=0)
        mean = np.nanmean(a, axis=0)
        with np.errstate(invalid="ignore", divide="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            sd = np.nanstd(a, axis=0, ddof=1) if len(series) > 1 else np.full(len(steps), np.nan)
            half = np.where(n > 1, 1.96 * sd / np.sqrt(n), np.nan)
        out[key] = (mean, half, n)
    return steps, out


def scenario_name(found):
    for runs in found.values():
        for _, rdir in runs:
            p = os.path.join(rdir, "summary.json")
            try:
                with open(p, "r", encoding="utf-8") as f:
                    s = json.load(f)
                if isinstance(s, dict) and isinstance(s.get("scenario"), str):
                    return s["scenario"]
            except (OSError, ValueError):
                pass
            return None
    return None


def parse_args(argv):
    p = argparse.ArgumentParser(description="Monte Carlo error curves, or a sweep's metrics (mean and 95 % CI).")
    p.add_argument("mc", metavar="MC", nargs="+",
                   help="Monte Carlo folder (runs/<strategy>/seed-<N>/metrics.csv, aggregate.csv); "
                        "several sweeps are overlaid")
    p.add_argument("--out", metavar="FILE", help="output file (default MC/montecarlo_error.png, MC/sweep.png)")
    p.add_argument("--dpi", type=int, default=100, help="resolution of raster output (default 100)")
    p.add_argument("--logy", action="store_true", help="logarithmic error axes")
    p.add_argument("--x", metavar="KEY", help="a sweep: the swept key on the x axis (default the first)")
    a = p.parse_args(argv)
    if not 20 <= a.dpi <= 1200:
        p.error("--dpi must be in 20..1200")
    return a


def output_path(out):
    fmt = os.path.splitext(out)[1].lower().lstrip(".")
    if fmt not in ("png", "pdf", "svg"):
        raise InputError("%s: the output must end in .png, .pdf or .svg" % out)
    odir = os.path.dirname(os.path.abspath(out))
    try:
        os.makedirs(odir, exist_ok=True)
    except OSError as e:
        raise InputError("%s: cannot create the output folder: %s" % (odir, e))
    return fmt


def number(text):
    try:
        return float(text)
    except ValueError:
        return None


def sweep_figure(folders, tables, args):
    """Each metric against the swept key: a line per (folder, strategy, other keys' values)."""
    x_key = args.x or tables[0][0][0]
    for mc, (keys, _) in zip(folders, tables):
        if x_key not in keys:
            raise InputError("%s: aggregate.csv sweeps %s, not '%s'" % (mc, ", ".join(keys), x_key))
    xs_text = []
    for _, rows in tables:
        for r in rows:
            if r[x_key] not in xs_text:
                xs_text.append(r[x_key])
    numeric = all(number(v) is not None for v in xs_text)
    position = {v: (number(v) if numeric else i) for i, v in enumerate(xs_text)}
    lines = {}  # (folder index, strategy, other values) -> [(x, row)]
    for f, (keys, rows) in enumerate(tables):
        others = [k for k in keys if k != x_key]
        for r in rows:
            rest = tuple("%s=%s" % (k, r[k]) for k in others)
            lines.setdefault((f, r["strategy"], rest), []).append((position[r[x_key]], r))
    panels = [("time_averaged_error_bound", "time-averaged error bound [–]"),
              ("final_error_bound", "final error bound [–]"),
              ("connected_fraction", "connected fraction [–]")]
    plt.rcParams.update(pr.STYLE)
    fig, axes = plt.subplots(len(panels), 1, figsize=(6.4, 8.0), sharex=True, constrained_layout=True)
    markers = ["o", "s", "^", "D", "v", "P"]
    variants = {}
    for key in sorted(lines, key=lambda k: (k[0], ss.order_key(k[1]), k[2])):
        f, strategy, rest = key
        pts = sorted(lines[key], key=lambda p: p[0])
        x = np.array([p[0] for p in pts], dtype=float)
        n = variants.setdefault((strategy, f), {}).setdefault(rest, len(variants[(strategy, f)]))
        ls = ss.styles([strategy])[strategy][1] if n == 0 else ss.VARIANT_LINESTYLES[n % len(ss.VARIANT_LINESTYLES)]
        label = strategy + (" (%s)" % ", ".join(rest) if rest else "") + \
            (" [%s]" % os.path.basename(os.path.normpath(folders[f])) if len(folders) > 1 else "")
        for ax, (metric, _) in zip(axes, panels):
            mean = np.array([p[1][metric + "_mean"] for p in pts])
            half = np.array([p[1][metric + "_ci95"] for p in pts])
            ax.plot(x, mean, color=ss.colour(strategy), ls=ls, marker=markers[f % len(markers)], ms=4, lw=1.6,
                    label=label)
            lo = mean - half
            if args.logy and metric != "connected_fraction":
                lo = np.maximum(lo, 1e-12)
            ax.fill_between(x, lo, mean + half, color=ss.colour(strategy), alpha=0.16, lw=0)
    for ax, (metric, ylabel) in zip(axes, panels):
        ax.set_ylabel(ylabel)
        if args.logy and metric != "connected_fraction":
            ax.set_yscale("log")
        if metric == "connected_fraction":
            ax.set_ylim(-0.02, 1.02)  # a fraction, whatever its band's width
        ax.grid(True, color="0.88", lw=0.6)
    axes[-1].set_xlabel(x_key)
    if not numeric:
        axes[-1].set_xticks(range(len(xs_text)))
        axes[-1].set_xticklabels(xs_text)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=min(2, len(labels)),
               frameon=False, title="strategy; shaded: 95 % confidence band of the mean (aggregate.csv)")
    runs = sorted({int(r["runs"]) for _, rows in tables for r in rows})
    fig.suptitle("Sweep of %s: mean and 95 %% CI over %s runs per point" % (x_key, "/".join(map(str, runs))))
    out = args.out or os.path.join(folders[0], "sweep.png")
    fmt = output_path(out)
    fig.savefig(out, dpi=args.dpi, format=fmt, bbox_inches="tight")
    plt.close(fig)
    print(out)
    return 0


def main(argv=None):
    args = parse_args(argv)
    for mc in args.mc:
        if not os.path.isdir(mc):
            raise InputError("%s: no such Monte Carlo folder" % mc)
    tables = []
    for mc in args.mc:
        apath = os.path.join(mc, "aggregate.csv")
        tables.append(read_aggregate_table(apath) if os.path.exists(apath) else ([], []))
    sweeps = [bool(keys) for keys, _ in tables]
    if any(sweeps):
        if not all(sweeps):
            bad = [mc for mc, s in zip(args.mc, sweeps) if not s][0]
            raise InputError("%s: not a sweep (its aggregate.csv has no swept key columns): "
                             "only sweeps are overlaid" % os.path.join(bad, "aggregate.csv"))
        return sweep_figure(args.mc, tables, args)
    if len(args.mc) > 1:
        raise InputError("%s: several folders are overlaid only for sweeps (cas_sim --sweep)" % args.mc[1])
    mc = args.mc[0]
    found = find_runs(mc)
    apath = os.path.join(mc, "aggregate.csv")
    order = sorted(found, key=ss.order_key)
    if os.path.exists(apath):
        agg = read_aggregate(apath)
        for st, rec in agg.items():
            if st not in found:
                pr.note("%s: strategy '%s' has no runs under runs/" % (apath, st))
            elif int(rec["runs"]) != len(found[st]):
                pr.note("%s: '%s' has runs = %d but runs/%s holds %d" % (apath, st, int(rec["runs"]), st, len(found[st])))
        order = [s for s in agg if s in found] + [s for s in order if s not in agg]
    else:
        pr.note("%s: not found: strategies in name order" % apath)

    out = args.out or os.path.join(mc, "montecarlo_error.png")
    fmt = output_path(out)

    data = {st: stack(found[st], os.path.join(mc, "runs", st)) for st in order}

    plt.rcParams.update(pr.STYLE)
    fig, axes = plt.subplots(2, 1, figsize=(6.4, 6.4), sharex=True, constrained_layout=True)
    style = ss.styles(order)
    panels = [("error_bound", "error bound $\\pi_{k,\\mathrm{ave}}$ [–]",
               "Spatial average of the Bhattacharyya bound"),
              ("empirical_error", "empirical error [–]", "Empirical error (misclassified fraction of cells)")]
    single = []
    for st in order:
        colour, ls = style[st]
        steps, series = data[st]
        for ax, (key, _, _) in zip(axes, panels):
            mean, half, n = series[key]
            ax.plot(steps, mean, color=colour, ls=ls, lw=1.7, label="%s (n = %d)" % (st, int(n.max())))
            ok = ~np.isnan(half)
            if ok.any():
                lo, hi = mean - half, mean + half
                if args.logy:
                    lo = np.maximum(lo, 1e-12)
                ax.fill_between(steps, lo, hi, where=ok, color=colour, alpha=0.22, lw=0)
        if int(series["error_bound"][2].max()) < 2:
            single.append(st)
    if single:
        pr.note("%s: a single run: no confidence band" % ", ".join(single))
    for ax, (_, ylabel, title) in zip(axes, panels):
        if args.logy:
            ax.set_yscale("log")
        else:
            ax.set_ylim(bottom=0)
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        ax.grid(True, color="0.88", lw=0.6)
    smin = min(d[0].min() for d in data.values())
    smax = max(d[0].max() for d in data.values())
    axes[1].set_xlim(smin - (smin == smax), smax + (smin == smax))
    axes[1].set_xlabel("time step k")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=min(3, len(order)),
               frameon=False, title="strategy (runs); shaded: 95 % confidence band of the mean")
    sc = scenario_name(found)
    fig.suptitle("Monte Carlo: detection error at the base station, mean and 95 % CI"
                 + ("\n(scenario %s)" % sc if sc else ""))
    fig.savefig(out, dpi=args.dpi, format=fmt)
    plt.close(fig)
    print(out)
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except InputError as e:
        sys.stderr.write("error: %s\n" % e)
        sys.exit(pr.EXIT_BAD_INPUT)
    except OSError as e:
        sys.stderr.write("error: %s\n" % e)
        sys.exit(1)
    except KeyboardInterrupt:
        sys.exit(130)
