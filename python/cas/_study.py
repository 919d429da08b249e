"""Monte Carlo studies: many seeds and strategies in C++ threads."""

from __future__ import annotations

import io
import itertools
import os
from typing import Any, Dict, Optional, Sequence, Union

import pandas as pd

from . import _cas
from ._run import PlannerFn, run_overrides
from ._scenario import Scenario

COLUMNS = ["strategy", "seed", "final_error_bound", "final_empirical_error", "time_averaged_error_bound",
           "time_averaged_empirical_error", "connected_fraction", "wall_seconds"]


def study(scenario: Union[Scenario, str, os.PathLike], strategies: Optional[Sequence[str]] = None, runs: int = 20,
          jobs: Optional[int] = None, sweep: Optional[Dict[str, Sequence[Any]]] = None, *, seed: Optional[int] = None,
          steps: Optional[int] = None, planners: Optional[Dict[str, PlannerFn]] = None) -> pd.DataFrame:
    """Runs ``runs`` seeds (the scenario's seed, +1, ...) of every strategy, as
    ``cas_sim --runs N --strategy a,b`` does, in ``jobs`` C++ threads (default:
    the cores), and returns one row per run: strategy, seed, the final and
    time-averaged error bound and empirical error, the connected fraction and
    the run's wall time. The numbers do not depend on ``jobs``.

    ``planners={label: fn, ...}``: also ``runs`` seeds of each planner function
    (as ``cas.run(..., planner=fn)``), labelled ``label``, after the
    strategies; without ``strategies`` only these. The functions are called
    from the C++ threads, taking the GIL in turn.

    ``sweep={key: [values], ...}``: the whole study at every point of the grid
    of values (a loop in Python), with a column per key. Ctrl-C stops it within
    a step of every run.
    """
    if not isinstance(scenario, Scenario):
        scenario = Scenario.load(scenario)
    if runs < 1:
        raise ValueError(f"runs {runs}: expected at least 1")
    jobs = jobs or os.cpu_count() or 1
    if jobs < 1 or jobs > 1024:
        raise ValueError(f"jobs {jobs}: expected 1..1024")
    points = [{}]
    if sweep:
        keys = list(sweep)
        points = [dict(zip(keys, combo)) for combo in itertools.product(*(list(sweep[k]) for k in keys))]
    frames = []
    for point in points:
        s = scenario.copy()
        for k, v in point.items():
            s.set(k, v)
        base = s.with_overrides(run_overrides(seed, None, steps))
        names = list(strategies) if strategies else ([] if planners else [base.strategy])
        for name in names:  # each entry validated with this scenario, as cas_sim does
            s.with_overrides(run_overrides(seed, name, steps))
        total = runs * (len(names) + len(planners or {}))
        _cas.check_resources(base, scenario._allow_large, float(total), float(min(jobs, total)))
        rows = _cas.study(base, names, runs, jobs, list((planners or {}).items()))
        df = pd.DataFrame(rows, columns=COLUMNS)
        for k, v in point.items():
            df.insert(len(df.columns) - 1, k, [v] * len(df))
        frames.append(df)
    return pd.concat(frames, ignore_index=True) if len(frames) > 1 else frames[0]


def aggregate(runs: pd.DataFrame) -> pd.DataFrame:
    """aggregate.csv of per-run rows (study()'s): per strategy the mean and 95 %
    half-width of each number, computed by cas_sim's code."""
    text = _cas.aggregate_csv(list(runs["strategy"]), list(runs["final_error_bound"]),
                              list(runs["final_empirical_error"]), list(runs["time_averaged_error_bound"]),
                              list(runs["time_averaged_empirical_error"]), list(runs["connected_fraction"]))
    return pd.read_csv(io.StringIO(text), float_precision="round_trip")
