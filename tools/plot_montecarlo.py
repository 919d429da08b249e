#!/usr/bin/env python3
"""Monte Carlo figure: the detection error against time per strategy.

    tools/plot_montecarlo.py MC [--out FILE] [--dpi N] [--logy]

Reads the per-run metrics MC/runs/<strategy>/seed-<N>/metrics.csv and draws,
per strategy, the mean over the runs of the spatially averaged error bound
(top panel) and of the empirical error (bottom panel) against the step, with
a 95 % confidence band (mean +- 1.96 sd / sqrt(n), sd over the n runs that
have the step). MC/aggregate.csv is optional: when present it is checked and
gives the order of the strategies. Writes FILE (default MC/montecarlo_error.png;
.png, .pdf or .svg) and prints its path.

Exit status: 0 on success, 2 for bad input (missing folder, no runs, a missing
or malformed metrics.csv, a malformed aggregate.csv; the message names the
file), 3 if matplotlib/numpy are missing.
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.realpath(__file__)))
# Importing plot_results re-executes this script with /usr/bin/python3 if the
# current interpreter lacks matplotlib (see ensure_plotting_modules there).
import plot_results as pr  # noqa: E402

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
# The same colour for a strategy in every figure (Okabe-Ito).
STRATEGY_COLOURS = {
    "comm_aware": "#0072B2", "sensing_only": "#E69F00", "comm_only": "#009E73",
    "lawnmower": "#CC79A7", "random": "#555555",
}
SPARE_COLOURS = ["#56B4E9", "#D55E00", "#F0E442", "#000000"]
STRATEGY_LINESTYLES = {"comm_aware": "-", "sensing_only": "--", "comm_only": "-.", "lawnmower": ":", "random": "-"}


def read_aggregate(path):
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
    out = {}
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
        out[rec["strategy"]] = rec
    return out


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
    p = argparse.ArgumentParser(description="Monte Carlo error curves (mean and 95 % CI per strategy).")
    p.add_argument("mc", metavar="MC", help="Monte Carlo folder (runs/<strategy>/seed-<N>/metrics.csv, aggregate.csv)")
    p.add_argument("--out", metavar="FILE", help="output file (default MC/montecarlo_error.png)")
    p.add_argument("--dpi", type=int, default=100, help="resolution of raster output (default 100)")
    p.add_argument("--logy", action="store_true", help="logarithmic error axes")
    a = p.parse_args(argv)
    pr.check_dpi(p, a)
    return a


def main(argv=None):
    args = parse_args(argv)
    mc = pr.existing_folder(args.mc, "Monte Carlo")
    found = find_runs(mc)
    apath = os.path.join(mc, "aggregate.csv")
    order = sorted(found, key=lambda s: (list(STRATEGY_COLOURS).index(s) if s in STRATEGY_COLOURS else 99, s))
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
    fmt = os.path.splitext(out)[1].lower().lstrip(".")
    if fmt not in ("png", "pdf", "svg"):
        raise InputError("%s: the output must end in .png, .pdf or .svg" % out)
    odir = os.path.dirname(os.path.abspath(out))
    try:
        os.makedirs(odir, exist_ok=True)
    except OSError as e:
        raise InputError("%s: cannot create the output folder: %s" % (odir, e))

    data = {st: stack(found[st], os.path.join(mc, "runs", st)) for st in order}

    plt.rcParams.update(pr.STYLE)
    fig, axes = plt.subplots(2, 1, figsize=(6.4, 6.4), sharex=True, constrained_layout=True)
    spare = iter(SPARE_COLOURS * 10)
    panels = [("error_bound", "error bound $\\pi_{k,\\mathrm{ave}}$ [–]",
               "Spatial average of the Bhattacharyya bound"),
              ("empirical_error", "empirical error [–]", "Empirical error (misclassified fraction of cells)")]
    single = []
    for st in order:
        colour = STRATEGY_COLOURS.get(st) or next(spare)
        ls = STRATEGY_LINESTYLES.get(st, "-")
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
    pr.run_main(main)
