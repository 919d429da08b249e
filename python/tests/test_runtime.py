"""The runtime contract: Ctrl-C stops a run or a study within a step, the
GIL is released while C++ runs, and 1000 runs do not leak."""

import os
import signal
import threading
import time

import pytest

import cas
from conftest import PAPER, SMALL


def interrupt_after(seconds):
    t = threading.Timer(seconds, os.kill, (os.getpid(), signal.SIGINT))
    t.start()
    return t


def test_ctrl_c_stops_a_run_within_a_step():
    sim = cas.Simulation(SMALL, steps=200000)  # minutes of steps
    t0 = time.monotonic()
    timer = interrupt_after(0.3)
    with pytest.raises(KeyboardInterrupt):
        sim.run()
    elapsed = time.monotonic() - t0
    timer.join()
    assert elapsed < 3.0
    assert 0 < sim.steps_done < sim.steps_total
    sim.step()  # the run stopped between two steps: it can go on


def test_ctrl_c_stops_a_study():
    t0 = time.monotonic()
    timer = interrupt_after(0.3)
    with pytest.raises(KeyboardInterrupt):
        cas.study(SMALL, strategies=["comm_aware"], runs=100, jobs=2, steps=100000)
    timer.join()
    assert time.monotonic() - t0 < 3.0


def test_ctrl_c_in_a_python_planner_run():
    def slow(v):
        return 0

    timer = interrupt_after(0.3)
    t0 = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        cas.run(SMALL, steps=200000, planner=slow)
    timer.join()
    assert time.monotonic() - t0 < 3.0


def test_the_gil_is_released_while_cpp_runs():
    """Python code in another thread goes on while a run is in C++: the
    longest pause it sees is a small part of the run (with the GIL held it
    would be the whole run)."""
    s = cas.Scenario.load(PAPER).set("steps", 400)
    worker = threading.Thread(target=cas.run, args=(s,))
    t0 = time.perf_counter()
    worker.start()
    last, longest, spins = t0, 0.0, 0
    while worker.is_alive():
        now = time.perf_counter()
        longest = max(longest, now - last)
        last = now
        spins += 1
    worker.join()
    total = time.perf_counter() - t0
    print(f"run {total:.3f} s; the other thread spun {spins} times, its longest pause {longest * 1e3:.1f} ms")
    assert spins > 1000 and longest < 0.25 * total


def test_two_runs_in_two_threads_take_about_the_time_of_one():
    """Timed in adjacent triples: one run; two runs in two Python threads; two
    runs in two C++ threads (cas.study, jobs=2: no Python at all), the best of
    up to eight. On an idle 2-core machine two runs take about the time of one
    (< 1.6x); a machine busy with other work slows the C++ threads as much, so
    the bound is also met within 1.25x of what they take then."""
    if (os.cpu_count() or 1) < 2:
        pytest.skip("needs 2 cores")
    s = cas.Scenario.load(PAPER).set("steps", 600)

    def one():
        cas.run(s)

    def two():
        ts = [threading.Thread(target=one) for _ in range(2)]
        for t in ts:
            t.start()
        for t in ts:
            t.join()

    def timed(f):
        t0 = time.perf_counter()
        f()
        return time.perf_counter() - t0

    py_ratios, cpp_ratios = [], []
    for _ in range(8):
        t1, t2, tc = timed(one), timed(two), timed(lambda: cas.study(s, runs=2, jobs=2))
        print(f"one run {t1:.3f} s; two in two Python threads {t2:.3f} s ({t2 / t1:.2f}x); "
              f"two in two C++ threads {tc:.3f} s ({tc / t1:.2f}x)")
        py_ratios.append(t2 / t1)
        cpp_ratios.append(tc / t1)
        if t2 / t1 < 1.6:
            break
    assert min(py_ratios) < max(1.6, 1.25 * min(cpp_ratios))


def rss_kib():
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    raise RuntimeError("no VmRSS")


def test_no_leak_over_1000_runs():
    s = cas.Scenario.load(SMALL).set("steps", 3)
    planner = lambda v: int(v.p_connected.argmax())  # noqa: E731

    def some(n):
        for i in range(n):
            r = cas.run(s, seed=i, planner=planner if i % 2 else None)
            r.summary, r.metrics, r.maps
            sim = cas.Simulation(s, seed=i)
            sim.step()
            sim.robot(0).information
    some(100)  # warm up (allocator pools, pandas' caches)
    before = rss_kib()
    some(1000)
    grown = rss_kib() - before
    print(f"RSS grew {grown} KiB over 1000 runs")
    assert grown < 20 * 1024
