"""Runs: cas.run, cas.Simulation (stepping) and cas.Result."""

from __future__ import annotations

import json
import os
from typing import Tuple, Any, Callable, Dict, List, Optional, Union

import numpy as np
import pandas as pd

from . import _cas
from ._scenario import Scenario

PlannerFn = Callable[[_cas.PlannerView], int]


def run_overrides(seed: Optional[int], strategy: Optional[str], steps: Optional[int]) -> List[Tuple[str, str]]:
    """The overrides cas_sim adds for --seed, --steps and --strategy, in its order, each with the
    flag its messages name."""
    out: List[Tuple[str, str]] = []
    if seed is not None:
        if isinstance(seed, bool) or int(seed) != seed or seed < 0:
            raise ValueError(f"seed {seed!r}: expected an integer in 0..18446744073709551615")
        out.append((f"seed={int(seed)}", f"--seed {int(seed)}"))
    if steps is not None:
        out.append((f"steps={int(steps)}", f"--steps {int(steps)}"))
    if strategy is not None:
        if "," in strategy:
            raise ValueError(f"strategy {strategy!r}: one strategy per run (cas.study runs a list)")
        out.extend((o, f"--strategy {strategy}") for o in _cas.variant_overrides(strategy))
    return out


def resolve(scenario: Union[Scenario, str, os.PathLike], seed: Optional[int] = None, strategy: Optional[str] = None,
            steps: Optional[int] = None) -> _cas.Scenario:
    """The C++ scenario of a run, as cas_sim --scenario S [--seed] [--steps] [--strategy] makes it."""
    if not isinstance(scenario, Scenario):
        scenario = Scenario.load(scenario)
    overrides = run_overrides(seed, strategy, steps)
    # Without overrides the scenario as loaded (no second parse: ~1.5 ms of YAML).
    return scenario.with_overrides(overrides) if overrides else scenario.resolved


class Result:
    """A finished (or stopped) run: the tables, maps and summary cas_sim writes."""

    def __init__(self, run: _cas.Run) -> None:
        self._run = run

    @property
    def summary(self) -> Dict[str, Any]:
        """summary.json's fields (docs/programs.md); wall_seconds is the C++ time of the run."""
        return json.loads(self._run.summary_json())

    @property
    def metrics(self) -> pd.DataFrame:
        """metrics.csv: one row per step, its columns."""
        return pd.DataFrame(self._run.metrics_columns())

    @property
    def trajectories(self) -> pd.DataFrame:
        """trajectories.csv: one row per step and robot, its columns."""
        return pd.DataFrame(self._run.trajectory_columns())

    @property
    def maps(self) -> Dict[str, np.ndarray]:
        """The maps at the end, each a 2-D array indexed [row, column] = [iy, ix]:
        ``truth``, ``fused`` (0/1), ``error_bound``, ``error_probability`` and
        ``field_db`` (the true channel power), with the cell centres of the
        columns ``x_m`` and of the rows ``y_m``."""
        return self._run.maps()

    @property
    def wall_seconds(self) -> float:
        return self._run.wall_seconds

    @property
    def scenario(self) -> _cas.Scenario:
        """The resolved scenario the run used."""
        return self._run.scenario

    def save(self, dir: "str | os.PathLike[str]", maps: Optional[bool] = None) -> str:
        """Writes the files cas_sim writes into ``dir`` (metrics.csv, trajectories.csv,
        summary.json, and maps.csv and field.csv up to 400k cells unless ``maps``
        says otherwise), by its writer. Returns the folder."""
        d = os.fspath(dir)
        self._run.save(d, maps)
        return d

    def __repr__(self) -> str:
        s = self.summary
        return (f"<cas.Result {s['scenario']} seed {s['seed']} {s['strategy']}: {s['steps']} steps, "
                f"final bound {s['final_error_bound']:.4f}, connected {s['connected_fraction']:.0%}>")


class Simulation:
    """A run step by step, observable between steps.

    ``sim.step()`` runs one step and returns its metrics; ``sim.run()`` runs
    the rest and returns the Result. The arrays of ``robot(i)``, ``fused`` and
    ``truth`` are read-only views of the simulator's memory (no copies): they
    show the state after the latest step, so ``.copy()`` one to keep it.
    """

    def __init__(self, scenario: Union[Scenario, str, os.PathLike], seed: Optional[int] = None, *,
                 strategy: Optional[str] = None, steps: Optional[int] = None,
                 planner: Optional[PlannerFn] = None) -> None:
        self._run = _cas.Run(resolve(scenario, seed, strategy, steps), planner)

    def step(self, count: int = 1) -> Dict[str, float]:
        """Runs ``count`` steps (default 1) and returns the last one's metrics.csv row as a dict.

        Raises IndexError after the last step, KeyboardInterrupt on Ctrl-C (between steps),
        cas.PlannerError if a planner function fails."""
        return self._run.step(count)

    def run(self) -> Result:
        """Runs the remaining steps; returns the Result."""
        self._run.run_to_end()
        return Result(self._run)

    @property
    def result(self) -> Result:
        """The Result of the steps so far."""
        return Result(self._run)

    @property
    def steps_done(self) -> int:
        return self._run.steps_done

    @property
    def steps_total(self) -> int:
        return self._run.steps_total

    @property
    def done(self) -> bool:
        return self._run.steps_done >= self._run.steps_total

    @property
    def robot_count(self) -> int:
        return self._run.robot_count

    @property
    def scenario(self) -> _cas.Scenario:
        return self._run.scenario

    @property
    def poses(self) -> np.ndarray:
        """(n, 2): each robot's position (x_m, y_m), where it sensed at the latest step."""
        return self._run.poses()

    @property
    def connected(self) -> np.ndarray:
        """(n,) bool: whether each robot's message of the latest step was kept (P > P_TH)."""
        return self._run.connected()

    def robot(self, i: int) -> _cas.RobotView:
        """Robot ``i``: position, map (information, decisions), and its channel predictor."""
        return self._run.robot(i)

    @property
    def fused(self) -> np.ndarray:
        """The base station's fused decisions (0/1), [iy, ix], a read-only view."""
        return self._run.fused()

    @property
    def truth(self) -> np.ndarray:
        """Where the targets are (0/1), [iy, ix], a read-only view."""
        return self._run.truth()

    @property
    def error_bound(self) -> np.ndarray:
        """The base station's error bound per cell (eq. 11), [iy, ix] (a copy)."""
        return self._run.error_bound_map()

    @property
    def error_probability(self) -> np.ndarray:
        """The exact error probability of the fused decision per cell, [iy, ix] (a copy)."""
        return self._run.error_probability_map()

    def __iter__(self):
        """Steps to the end, yielding each step's metrics."""
        while not self.done:
            yield self.step()

    def __repr__(self) -> str:
        return f"<cas.Simulation {self.scenario.name}: step {self.steps_done} of {self.steps_total}>"


def run(scenario: Union[Scenario, str, os.PathLike], seed: Optional[int] = None, strategy: Optional[str] = None,
        steps: Optional[int] = None, *, planner: Optional[PlannerFn] = None) -> Result:
    """Runs a scenario in process and returns its Result: every number as cas_sim's.

    ``seed``, ``strategy`` (a name, or ``NAME:KEY=VALUE...`` as cas_sim --strategy)
    and ``steps`` override the scenario's, as cas_sim's flags do. ``planner``: a
    function ``f(view: cas.PlannerView) -> int`` choosing each robot's next cell
    among ``view.candidates_m`` instead of the strategy (see docs/python.md).
    The GIL is released while the C++ runs; Ctrl-C stops it within a step.
    """
    return Simulation(scenario, seed, strategy=strategy, steps=steps, planner=planner).run()
