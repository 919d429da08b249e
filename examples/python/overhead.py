#!/usr/bin/env python3
"""The overhead of the Python module (docs/python.md), on the paper scenario
(150 steps, 3 robots, 447 planning robot-steps): cas.run against the C++
time of the same run inside it, and a Python planner against the C++
strategy it reproduces (comm_only). The variants are timed in turn, N times
each; the medians are printed.

    PYTHONPATH=build/python python3 examples/python/overhead.py [N]
"""
import statistics
import sys
import time

import numpy as np

import cas

n = int(sys.argv[1]) if len(sys.argv) > 1 else 30
s = cas.Scenario.load("scenarios/paper.yaml")
inside_fn = [0.0]


def comm_only(view):
    t0 = time.perf_counter()
    k = int(np.argmax(view.log_p_connected))
    inside_fn[0] += time.perf_counter() - t0
    return k


def timed(**kw):
    t0 = time.perf_counter()
    r = cas.run(s, **kw)
    return time.perf_counter() - t0, r.wall_seconds


rows = {"cpp": [], "py": [], "fn": []}
timed()  # warm up
for _ in range(n):
    rows["cpp"].append(timed(strategy="comm_only"))
    inside_fn[0] = 0.0
    rows["py"].append(timed(planner=comm_only))
    rows["fn"].append(inside_fn[0])
med = statistics.median
total, inside = med(t for t, _ in rows["cpp"]), med(w for _, w in rows["cpp"])
py_total, fn = med(t for t, _ in rows["py"]), med(rows["fn"])
robot_steps = (s.steps - 1) * len(s["robots"])
print(f"cas.run (comm_only): {total * 1e3:.2f} ms; the C++ run inside it {inside * 1e3:.2f} ms; "
      f"overhead {(total - inside) * 1e3:.2f} ms ({(total - inside) / inside:.1%})")
print(f"a Python comm_only planner: {py_total * 1e3:.2f} ms: {(py_total - total) / robot_steps * 1e6:.1f} us per "
      f"robot-step more than the C++ comm_only ({fn / robot_steps * 1e6:.1f} us of it in the function's own code)")
