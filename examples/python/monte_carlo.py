#!/usr/bin/env python3
"""A Monte Carlo study in ten lines: five strategies, 20 seeds each, with 95 % intervals.

    PYTHONPATH=build/python python3 examples/python/monte_carlo.py
"""
import cas

s = cas.Scenario.load("scenarios/paper.yaml")
runs = cas.study(s, strategies=["comm_aware", "sensing_only", "comm_only", "lawnmower", "random"], runs=20)
print(runs.groupby("strategy", sort=False)[["final_error_bound", "connected_fraction"]].agg(["mean", "std"]))
print(cas.aggregate(runs).to_string(index=False))  # aggregate.csv, as cas_sim --runs writes it
