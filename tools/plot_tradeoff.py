#!/usr/bin/env python3
"""The error/connectivity trade-off: time-averaged error bound against the
connected fraction, one panel per Monte Carlo study.

    tools/plot_tradeoff.py MC [MC ...] [--out FILE] [--dpi N] [--curve NAME]

Reads MC/aggregate.csv of each study (as `cas_sim --runs` writes it). Every
strategy is a point at (connected fraction, time-averaged bound) with its
95 % confidence interval in both directions; the variants of the strategy
NAME (default horizon: the rows `horizon` and `horizon:KEY=VALUE...`) are
joined as a curve, in order of the value of their first setting (`horizon`
alone sorts as 0), each point labelled with that value. The panel title is
the scenario of the study (from a run's summary.json) or the folder name.
Writes FILE (default MC/tradeoff.png of the first study; .png, .pdf or .svg)
and prints its path.

Exit status: 0 on success, 2 for bad input (a missing folder or
aggregate.csv, a malformed aggregate.csv, no curve rows; the message names
the file), 1 if the output cannot be written, 3 if matplotlib/numpy are
missing.
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.realpath(__file__)))
import plot_results as pr  # noqa: E402  (re-runs with /usr/bin/python3 if matplotlib is missing)
import plot_montecarlo as pm  # noqa: E402

import argparse  # noqa: E402
import glob  # noqa: E402
import json  # noqa: E402

import matplotlib.pyplot as plt  # noqa: E402

InputError = pr.InputError
CURVE_COLOUR = "#D55E00"


def parse_args(argv):
    p = argparse.ArgumentParser(description="Time-averaged error bound against connected fraction.")
    p.add_argument("mc", nargs="+", help="Monte Carlo folders (each with aggregate.csv)")
    p.add_argument("--out", help="output file (.png, .pdf, .svg); default MC/tradeoff.png")
    p.add_argument("--dpi", type=int, default=100)
    p.add_argument("--curve", default="horizon", help="the strategy whose variants form the curve")
    a = p.parse_args(argv)
    if a.dpi <= 0:
        p.error("--dpi must be positive")
    return a


def knob(label, curve):
    """(setting name, value) of a curve row: 'horizon:connect_weight=30' -> ('connect_weight', 30.0)."""
    if label == curve:
        return None, 0.0
    first = label[len(curve) + 1:].split(":")[0]
    key, _, value = first.partition("=")
    try:
        return key, float(value)
    except ValueError:
        return key, float("nan")


def scenario_title(mc):
    for p in sorted(glob.glob(os.path.join(mc, "runs", "*", "seed-*", "summary.json")))[:1]:
        try:
            with open(p, encoding="utf-8") as f:
                name = json.load(f).get("scenario")
            if isinstance(name, str) and name:
                return name
        except (OSError, ValueError):
            pass
    return os.path.basename(os.path.normpath(mc))


def panel(ax, mc, curve):
    pr.existing_folder(mc, "Monte Carlo")
    apath = os.path.join(mc, "aggregate.csv")
    if not os.path.exists(apath):
        raise InputError("%s: file not found (run cas_sim --runs N first)" % apath)
    agg = pm.read_aggregate(apath)
    rows = [r for s, r in agg.items() if s == curve or s.startswith(curve + ":")]
    if not rows:
        raise InputError("%s: no rows of '%s' or '%s:KEY=VALUE' to draw as the curve" % (apath, curve, curve))
    spare = iter(pm.SPARE_COLOURS * 10)
    for st, r in agg.items():
        if r in rows:
            continue
        colour = pm.STRATEGY_COLOURS.get(st) or next(spare)
        ax.errorbar(r["connected_fraction_mean"], r["time_averaged_error_bound_mean"],
                    xerr=r["connected_fraction_ci95"], yerr=r["time_averaged_error_bound_ci95"],
                    fmt="o", ms=6, color=colour, capsize=3, lw=1.2, label=st)
    rows.sort(key=lambda r: knob(r["strategy"], curve)[1])
    key = next((k for k in (knob(r["strategy"], curve)[0] for r in rows) if k), "setting")
    x = [r["connected_fraction_mean"] for r in rows]
    y = [r["time_averaged_error_bound_mean"] for r in rows]
    ax.errorbar(x, y, xerr=[r["connected_fraction_ci95"] for r in rows],
                yerr=[r["time_averaged_error_bound_ci95"] for r in rows], fmt="-s", ms=4, color=CURVE_COLOUR,
                capsize=2, lw=1.5, label="%s, %s swept" % (curve, key))
    for r in rows:
        ax.annotate("%g" % knob(r["strategy"], curve)[1], (r["connected_fraction_mean"],
                    r["time_averaged_error_bound_mean"]), textcoords="offset points", xytext=(5, -11),
                    fontsize=7, color=CURVE_COLOUR)
    ax.set_xlim(0, 1.02)
    ax.set_ylim(bottom=0)
    ax.set_xlabel("connected fraction of robot-steps [–]")
    ax.set_ylabel("time-averaged error bound [–]")
    n = sorted({int(r["runs"]) for r in agg.values()})
    ax.set_title("%s (%s runs each)" % (scenario_title(mc), "/".join(map(str, n))))
    ax.grid(True, color="0.88", lw=0.6)


def main(argv=None):
    args = parse_args(argv)
    out = args.out or os.path.join(args.mc[0], "tradeoff.png")
    fmt = os.path.splitext(out)[1].lower().lstrip(".")
    if fmt not in ("png", "pdf", "svg"):
        raise InputError("%s: the output must end in .png, .pdf or .svg" % out)
    plt.rcParams.update(pr.STYLE)
    fig, axes = plt.subplots(1, len(args.mc), figsize=(5.2 * len(args.mc), 4.6), constrained_layout=True,
                             squeeze=False)
    for ax, mc in zip(axes[0], args.mc):
        panel(ax, mc, args.curve)
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=min(6, len(labels)),
               frameon=False, title="mean and 95 % confidence interval of the mean, both axes")
    fig.suptitle("Error at the base station against link reliability: better is down and to the right")
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    fig.savefig(out, dpi=args.dpi, format=fmt, bbox_inches="tight")
    plt.close(fig)
    print(out)
    return 0


if __name__ == "__main__":
    pr.run_main(main)
