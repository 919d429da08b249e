#!/usr/bin/env python3
"""The overhead of the Python module (docs/python.md), on the paper scenario
(150 steps, 3 robots, 447 planning robot-steps):

- cas.run against the C++ time of the same run inside it (Result.wall_seconds,
  what cas_sim reports: the simulation's construction and its steps);
- a Python planner (comm_only's rule) against the C++ comm_only, per robot-step.

Each of N rounds times the variants in turn; the medians of the per-round
differences are printed (a difference of medians would mostly show the noise
of a shared machine).

    PYTHONPATH=build/python python3 examples/python/overhead.py [N]
"""
import statistics
import sys
import time

import numpy as np

import cas

n = int(sys.argv[1]) if len(sys.argv) > 1 else 30
s = cas.Scenario.load("scenarios/paper.yaml").set("planner.strategy", "comm_only")
inside_fn = [0.0]


def comm_only(view):
    t0 = time.perf_counter()
    k = int(np.argmax(view.log_p_connected))
    inside_fn[0] += time.perf_counter() - t0
    return k


rows = []
cas.run(s)  # warm up
for _ in range(n):
    t0 = time.perf_counter()
    r = cas.run(s)
    t_cpp_strategy = time.perf_counter() - t0
    wall = r.wall_seconds
    del r
    inside_fn[0] = 0.0
    t0 = time.perf_counter()
    r = cas.run(s, planner=comm_only)
    t_py_planner = time.perf_counter() - t0
    del r
    t0 = time.perf_counter()
    r = cas.run(s, strategy="comm_only")
    t_flag = time.perf_counter() - t0
    wall_flag = r.wall_seconds
    del r
    rows.append((t_cpp_strategy, wall, t_py_planner, inside_fn[0], t_flag - wall_flag))
med = statistics.median
robot_steps = (s.steps - 1) * len(s["robots"])
over = med(r[0] - r[1] for r in rows)
print(f"cas.run: {med(r[0] for r in rows) * 1e3:.2f} ms, of which the C++ run {med(r[1] for r in rows) * 1e3:.2f} ms: "
      f"overhead {over * 1e3:.2f} ms ({over / med(r[1] for r in rows):.1%})")
print(f"cas.run with strategy=... (the scenario parsed again with the override): overhead "
      f"{med(r[4] for r in rows) * 1e3:.2f} ms")
per = med(r[2] - r[0] for r in rows) / robot_steps
print(f"a Python planner (comm_only's rule): {med(r[2] for r in rows) * 1e3:.2f} ms, {per * 1e6:.1f} us per robot-step "
      f"more than the C++ comm_only ({med(r[3] for r in rows) / robot_steps * 1e6:.1f} us of it in the function's "
      f"own code)")
