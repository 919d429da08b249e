#!/usr/bin/env python3
"""The error/connectivity trade-off: time-averaged error bound against the
connected fraction, one panel per Monte Carlo study.

    tools/plot_tradeoff.py MC [MC ...] [--out FILE] [--dpi N] [--curve NAME]

Reads MC/aggregate.csv of each study (as `cas_sim --runs` writes it), with
any set of strategies. Every strategy is a point at (connected fraction,
time-averaged bound) with its 95 % confidence interval in both directions, in
its colour of every figure (tools/strategy_style.py); the variants of the
strategy NAME (default horizon: the rows `horizon` and `horizon:KEY=VALUE...`)
are joined as a curve, in order of the value of their first setting (`horizon`
alone sorts as 0), each point labelled with that value. A study without rows
of the default curve is drawn as points; one without rows of a NAME given
with --curve is an error. The panel title is
the scenario of the study (from a run's summary.json) or the folder name.
Writes FILE (default MC/tradeoff.png of the first study; .png, .pdf or .svg)
and prints its path.

Exit status: 0 on success, 2 for bad input (a missing folder or
aggregate.csv, a malformed aggregate.csv, no rows of --curve NAME; the message names
the file), 1 if the output cannot be written, 3 if matplotlib/numpy are
missing.
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.realpath(__file__)))
import plot_results as pr  # noqa: E402  (re-runs with /usr/bin/python3 if matplotlib is missing)
import plot_montecarlo as pm  # noqa: E402
import strategy_style as ss  # noqa: E402

import argparse  # noqa: E402
import glob  # noqa: E402
import json  # noqa: E402

import matplotlib.pyplot as plt  # noqa: E402

InputError = pr.InputError


def parse_args(argv):
    p = argparse.ArgumentParser(description="Time-averaged error bound against connected fraction.")
    p.add_argument("mc", nargs="+", help="Monte Carlo folders (each with aggregate.csv)")
    p.add_argument("--out", help="output file (.png, .pdf, .svg); default MC/tradeoff.png")
    p.add_argument("--dpi", type=int, default=100)
    p.add_argument("--curve", help="the strategy whose variants form the curve (default horizon, when it is there)")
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


def curve_line(ax, rows, curve):
    rows.sort(key=lambda r: knob(r["strategy"], curve)[1])
    key = next((k for k in (knob(r["strategy"], curve)[0] for r in rows) if k), "setting")
    x = [r["connected_fraction_mean"] for r in rows]
    y = [r["time_averaged_error_bound_mean"] for r in rows]
    ax.errorbar(x, y, xerr=[r["connected_fraction_ci95"] for r in rows],
                yerr=[r["time_averaged_error_bound_ci95"] for r in rows], fmt="-s", ms=4, color=ss.colour(curve),
                capsize=2, lw=1.5, label="%s, %s swept" % (curve, key))
    for r in rows:
        ax.annotate("%g" % knob(r["strategy"], curve)[1], (r["connected_fraction_mean"],
                    r["time_averaged_error_bound_mean"]), textcoords="offset points", xytext=(5, -11),
                    fontsize=7, color=ss.colour(curve))


def panel(ax, mc, curve, required):
    if not os.path.isdir(mc):
        raise InputError("%s: no such Monte Carlo folder" % mc)
    apath = os.path.join(mc, "aggregate.csv")
    if not os.path.exists(apath):
        raise InputError("%s: file not found (run cas_sim --runs N first)" % apath)
    keys, table = pm.read_aggregate_table(apath)
    # A sweep's rows are labelled by their point: comm_aware@KEY=VALUE.
    agg = {r["strategy"] + "".join("@%s=%s" % (k, r[k]) for k in keys): r for r in table}
    rows = [r for s, r in agg.items() if s == curve or s.startswith(curve + ":") or s.startswith(curve + "@")]
    if not rows and required:
        raise InputError("%s: no rows of '%s' or '%s:KEY=VALUE' to draw as the curve" % (apath, curve, curve))
    markers = ["o", "D", "v", "^", "P", "X", "<", ">"]
    variant = {}
    for st, r in sorted(agg.items(), key=lambda kv: ss.order_key(kv[0])):
        if r in rows:
            continue
        n = variant.get(ss.strategy_of(st), 0)  # variants of one strategy: its colour, a marker each
        variant[ss.strategy_of(st)] = n + 1
        ax.errorbar(r["connected_fraction_mean"], r["time_averaged_error_bound_mean"],
                    xerr=r["connected_fraction_ci95"], yerr=r["time_averaged_error_bound_ci95"],
                    fmt=markers[n % len(markers)], ms=6, color=ss.colour(st), capsize=3, lw=1.2, label=st)
    if rows:
        curve_line(ax, rows, curve)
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
        panel(ax, mc, args.curve or "horizon", args.curve is not None)
    handles, labels = [], []
    for ax in axes[0]:  # every panel's strategies, once
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=min(6, len(labels)),
               frameon=False, title="mean and 95 % confidence interval of the mean, both axes")
    fig.suptitle("Error at the base station against link reliability: better is down and to the right")
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    fig.savefig(out, dpi=args.dpi, format=fmt, bbox_inches="tight")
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
