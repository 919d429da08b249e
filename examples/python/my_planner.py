#!/usr/bin/env python3
"""A planner of your own, compared with comm_aware and horizon over 20 seeds.

    PYTHONPATH=build/python python3 examples/python/my_planner.py [SCENARIO]
"""
import sys

import numpy as np

import cas


def my_planner(view: cas.PlannerView) -> int:
    """comm_aware's log J = log E[lambda] + log(sensing bracket) (eqs. 13-15), with the link's
    weight w in [0.1, 1]: light right after a delivery (explore), comm_aware's 1 as the
    information waiting to be delivered grows to dominate what one more step can add."""
    gain = view.sensing - view.backlog  # what sensing from each candidate would add
    waiting = view.backlog / (view.backlog + gain.max() + 1e-12)
    w = 0.1 + 0.9 * waiting
    score = w * view.log_p_connected + np.log(np.maximum(view.sensing, 1e-300))
    return int(np.argmax(score))  # ties: the first candidate, as eq. 15's


scenario = cas.Scenario.load(sys.argv[1] if len(sys.argv) > 1 else "scenarios/paper.yaml")
runs = cas.study(scenario, strategies=["comm_aware", "horizon"], planners={"my_planner": my_planner}, runs=20)
table = cas.aggregate(runs)
print(table[["strategy", "runs", "final_error_bound_mean", "final_error_bound_ci95", "time_averaged_error_bound_mean",
             "connected_fraction_mean"]].to_string(index=False, float_format="%.4f"))
