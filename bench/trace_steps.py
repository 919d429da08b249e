#!/usr/bin/env python3
"""Where a distributed step's time goes, from the nodes' own timelines.

  CAS_DDS_TRACE=DIR scripts/run_local.sh SCENARIO --out OUT ...
  bench/trace_steps.py DIR [--step K]

Every node started with CAS_DDS_TRACE=DIR writes DIR/<pid>.trace at exit
(cas_dds/trace.hpp): one "event step robot ns" line per event, on the
machine's monotonic clock, so the files of one run line up. Prints the median
and 90th percentile of each segment of the lockstep over the steps (the first
and last five left out), and with --step K the timeline of step K.

Events: base station cmd_tx (a command written), out_rx (a transmission
received), ready (every outcome in), closed (step fused), written (files
appended); robot cmd_rx, rep_rx (its link report), act0 / acted (the role
logic), map_tx (its map written); emulator map_rx, tx_tx (the transmission
to the base station written), own_tx (the robot's report written).
"""
import argparse
import collections
import glob
import statistics
import sys


def load(folder):
    ev = {}
    for path in glob.glob(folder + "/*.trace"):
        with open(path) as f:
            for line in f:
                e, s, r, ns = line.split()
                key = (e, int(s), int(r))
                ev[key] = min(ev.get(key, int(ns)), int(ns))  # a repeat (re-announced step): its first
    return ev


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folder")
    ap.add_argument("--step", type=int, help="print the timeline of this step")
    a = ap.parse_args()
    ev = load(a.folder)
    if not ev:
        sys.exit("trace_steps.py: no *.trace files in %s (was CAS_DDS_TRACE set for the run?)" % a.folder)
    steps = sorted({k[1] for k in ev if k[0] == "ready"})
    robots = sorted({k[2] for k in ev if k[0] == "cmd_rx"})
    g = lambda e, s, r=0: ev.get((e, s, r))
    rows = collections.defaultdict(list)

    def add(name, t0, t1):
        if t0 is not None and t1 is not None:
            rows[name].append((t1 - t0) / 1000.0)

    for k in steps[5:-5]:
        cmd = g("cmd_tx", k)
        for r in robots:
            add("command written -> robot has it", cmd, g("cmd_rx", k, r))
            add("robot: role logic (act)", g("act0", k, r), g("acted", k, r))
            add("robot: map converted and written", g("acted", k, r), g("map_tx", k, r))
            add("map written -> emulator has it", g("map_tx", k, r), g("map_rx", k, r))
            add("emulator: map in -> transmission out", g("map_rx", k, r), g("tx_tx", k, r))
            add("transmission written -> base has it", g("tx_tx", k, r), g("out_rx", k, r))
        last = [g("out_rx", k, r) for r in robots if g("out_rx", k, r) is not None]
        if last:
            add("last transmission in -> ready", max(last), g("ready", k))
        add("command k written -> step k ready", cmd, g("ready", k))
        add("ready -> command k+1 written", g("ready", k), g("cmd_tx", k + 1))
        add("base: fusion of step k (close_step)", g("ready", k), g("closed", k))
    print("%-40s %10s %10s %6s" % ("segment (us)", "median", "p90", "n"))
    for name, v in rows.items():
        v.sort()
        print("%-40s %10.1f %10.1f %6d" % (name, statistics.median(v), v[int(0.9 * (len(v) - 1))], len(v)))
    if a.step is not None:
        line = sorted((ns, e, s, r) for (e, s, r), ns in ev.items() if s == a.step or (s == a.step + 1 and e == "cmd_tx"))
        if not line:
            sys.exit("trace_steps.py: no events of step %d" % a.step)
        print("\ntimeline of step %d (us from its first event)" % a.step)
        for ns, e, s, r in line:
            print("%9.1f  %-8s step %d robot %d" % ((ns - line[0][0]) / 1000.0, e, s, r))


if __name__ == "__main__":
    main()
