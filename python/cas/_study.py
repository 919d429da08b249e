"""Monte Carlo studies: many seeds and strategies in C++ threads."""

from __future__ import annotations

import io
import os
from typing import Any, Dict, Optional, Sequence, Union

import pandas as pd

from . import _cas
from ._run import PlannerFn, run_overrides
from ._scenario import Scenario, yaml_value


def sweep_spec(key: str, values: Union[str, Sequence[Any]]) -> str:
    """``cas_sim --sweep``'s ``KEY=VALUES`` of one entry of ``sweep=``: a str is
    the flag's text as it is (``"16,22"``, ``"[16, 22]"``); a sequence is
    written as a YAML flow list of its items (each as ``Scenario.set`` writes
    a value: a str item is YAML text, ``"[1, 2]"`` a list)."""
    if isinstance(values, str):
        return f"{key}={values}"
    if hasattr(values, "tolist"):  # a numpy array
        values = values.tolist()
    return f"{key}=[" + ", ".join(yaml_value(v) for v in values) + "]"


def study(scenario: Union[Scenario, str, os.PathLike], strategies: Optional[Sequence[str]] = None, runs: int = 20,
          jobs: Optional[int] = None, sweep: Optional[Dict[str, Union[str, Sequence[Any]]]] = None, *,
          seed: Optional[int] = None, steps: Optional[int] = None,
          planners: Optional[Dict[str, PlannerFn]] = None) -> pd.DataFrame:
    """Runs the study ``cas_sim --runs N --strategy a,b --sweep KEY=VALUES ...``
    runs, by its C++ code, in ``jobs`` C++ threads (default: the cores), and
    returns its ``runs.csv`` as a DataFrame: one row per run, the same columns
    in the same order and the same values (but ``wall_seconds``, each run's
    own time), typed as ``pandas.read_csv`` reads the file::

        label, strategy, <one column per swept key>, seed, steps, robots,
        final_error_bound, final_empirical_error, time_averaged_error_bound,
        time_averaged_empirical_error, connected_fraction,
        connected_after_first_fraction (NaN: no robot ever connected),
        lost_robots, rejected_messages, late_messages, power_threshold_db,
        wall_seconds

    ``runs`` seeds (the scenario's seed or ``seed``, +1, ...) of every
    strategy entry (variants ``NAME:KEY=VALUE`` included) at every point of
    the sweep. The numbers do not depend on ``jobs``; no files are written.

    ``sweep={key: [values], ...}``: every combination of the values (the first
    key outermost), as repeated ``--sweep`` flags; a str value is the flag's
    text (``"16,22"``). A bad key or value raises ValueError with cas_sim's
    message. The label is the strategy, then ``@KEY=VALUE`` per swept key.

    ``planners={label: fn, ...}``: also ``runs`` seeds of each planner
    function (as ``cas.run(..., planner=fn)``) at every point, labelled
    ``label``, after that point's strategies; without ``strategies`` only
    these. The functions are called from the C++ threads, taking the GIL in
    turn. A failing one stops the study with ``cas.PlannerError``.

    Ctrl-C (KeyboardInterrupt) stops it within a step of every run.
    """
    if not isinstance(scenario, Scenario):
        scenario = Scenario.load(scenario)
    if runs < 1:
        raise ValueError(f"runs {runs}: expected at least 1")
    jobs = jobs or os.cpu_count() or 1
    if jobs < 1 or jobs > 1024:
        raise ValueError(f"jobs {jobs}: expected 1..1024")
    names = list(strategies or [])
    # As cas_sim: the base has a single strategy entry applied; each entry is
    # validated with this scenario.
    base = scenario.with_overrides(run_overrides(seed, names[0] if len(names) == 1 else None, steps))
    if len(names) > 1:
        for name in names:
            scenario.with_overrides(run_overrides(seed, name, steps))
    specs = [sweep_spec(k, v) for k, v in (sweep or {}).items()]
    text = _cas.study(base, names, specs, runs, jobs, list((planners or {}).items()), scenario._allow_large)
    return pd.read_csv(io.StringIO(text), float_precision="round_trip")


def aggregate(runs: pd.DataFrame) -> pd.DataFrame:
    """aggregate.csv of per-run rows (study()'s), computed by cas_sim's code:
    per label (a strategy entry at a point of the sweep) the mean and 95 %
    half-width of each number, labelled by its strategy, with the swept
    columns at the end. Rows without a label column are grouped by strategy."""
    labelled = "label" in runs.columns
    text = _cas.aggregate_csv(list(runs["label" if labelled else "strategy"]), list(runs["final_error_bound"]),
                              list(runs["final_empirical_error"]), list(runs["time_averaged_error_bound"]),
                              list(runs["time_averaged_empirical_error"]), list(runs["connected_fraction"]))
    table = pd.read_csv(io.StringIO(text), float_precision="round_trip")
    if labelled:
        columns = list(runs.columns)
        keys = columns[columns.index("strategy") + 1:columns.index("seed")]
        cell = runs.drop_duplicates("label").set_index("label").loc[table["strategy"]]
        table["strategy"] = cell["strategy"].to_numpy()
        for k in keys:
            table[k] = cell[k].to_numpy()
    return table
