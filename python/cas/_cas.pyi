"""Typed stubs of the compiled extension cas._cas (python/src/module.cpp, channel.cpp).

Users import ``cas``; these are the types its functions return.
"""

from typing import Any, Callable, Dict, List, Optional, Tuple, Union

import numpy as np
import numpy.typing as npt

class PlannerError(RuntimeError):
    """A planner function raised, or returned something that is not one of the
    candidates: "robot R, step K: message" (the original exception as __cause__)."""

class Scenario:
    """A resolved, validated scenario (common/include/cas/config.hpp)."""

    @property
    def name(self) -> str: ...
    @property
    def seed(self) -> int: ...
    @property
    def steps(self) -> int: ...
    @property
    def strategy(self) -> str: ...
    @property
    def robot_count(self) -> int: ...
    def to_yaml(self) -> str: ...
    def to_dict(self) -> Dict[str, Any]: ...

def load_scenario(path: str, overrides: List[Union[str, Tuple[str, str]]], allow_large: bool = False) -> Scenario: ...
def parse_scenario(text: str, origin: str, overrides: List[Union[str, Tuple[str, str]]], allow_large: bool = False) -> Scenario: ...
def variant_overrides(text: str) -> List[str]: ...
def known_strategies() -> List[str]: ...
def check_resources(scenario: Scenario, allow_large: bool, runs: float, parallel: float) -> None: ...

class PlannerView:
    """One planning step of one robot, as a planner function sees it (eqs. 13-15).

    The candidates are eq. 15's: every cell whose centre is within d_max of
    the robot's, staying put included, in row-major order (dy, then dx)."""

    @property
    def robot(self) -> int: ...
    @property
    def step(self) -> int:
        """The step being planned for, 2..steps_total (step 1 senses from the start)."""
    @property
    def steps_total(self) -> int: ...
    @property
    def backlog(self) -> float:
        """int KL(S_k) - C_k of eq. 14: information sensed since the last delivered map."""
    @property
    def power_threshold_db(self) -> float:
        """P_TH = noise_db + snr_threshold_db (eq. 13)."""
    @property
    def cell_m(self) -> float: ...
    @property
    def position_m(self) -> Tuple[float, float]: ...
    @property
    def cell(self) -> Tuple[int, int]:
        """(ix, iy) of the robot's cell."""
    @property
    def candidates_m(self) -> npt.NDArray[np.float64]:
        """(n, 2) centres (x_m, y_m) of the candidates."""
    @property
    def candidates_cell(self) -> npt.NDArray[np.int32]:
        """(n, 2) cells (ix, iy) of the candidates."""
    @property
    def mean_db(self) -> npt.NDArray[np.float64]:
        """P^ per candidate: the predicted channel power, dB (eq. 13)."""
    @property
    def std_db(self) -> npt.NDArray[np.float64]:
        """delta per candidate: its standard deviation, dB (eq. 13)."""
    @property
    def log_p_connected(self) -> npt.NDArray[np.float64]:
        """log E[lambda] per candidate (eq. 13; finite where E[lambda] underflows)."""
    @property
    def p_connected(self) -> npt.NDArray[np.float64]:
        """E[lambda] = Q((P_TH - P^) / delta) per candidate (eq. 13)."""
    @property
    def sensing(self) -> npt.NDArray[np.float64]:
        """backlog + gain(c) per candidate: the sensing bracket of eq. 14 (comm_aware maximises p_connected * sensing)."""
    @property
    def information(self) -> npt.NDArray[np.float64]:
        """The robot's information sums S, [iy, ix], a read-only view."""
    def __len__(self) -> int: ...

class RobotView:
    """One robot between steps (read-only)."""

    @property
    def id(self) -> int: ...
    @property
    def position_m(self) -> Tuple[float, float]: ...
    @property
    def cell(self) -> Tuple[int, int]: ...
    @property
    def information(self) -> npt.NDArray[np.float64]:
        """S per cell, [iy, ix]: a read-only view (no copy) that follows the run."""
    @property
    def log_likelihood_ratios(self) -> npt.NDArray[np.float64]:
        """The LLR sum per cell, [iy, ix]: a read-only view."""
    @property
    def decisions(self) -> npt.NDArray[np.uint8]:
        """The robot's map: 1 where its LLR exceeds the decision threshold (a copy)."""
    @property
    def last_kept_step(self) -> int:
        """kappa: the last step whose message the base station kept (0: none)."""
    @property
    def samples(self) -> int:
        """Channel measurements the robot's predictor holds."""
    def predict(
        self, points_m: npt.ArrayLike
    ) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """(mean_db, std_db, p_connected) at (n, 2) points, as the robot's planner would
        predict them now from its current cell (eq. 13); the robot is not changed."""

class Run:
    def __init__(self, scenario: Scenario, planner: Optional[Callable[[PlannerView], int]] = None) -> None: ...
    def step(self, count: int = 1) -> Dict[str, float]: ...
    def run_to_end(self) -> None: ...
    @property
    def steps_done(self) -> int: ...
    @property
    def steps_total(self) -> int: ...
    @property
    def robot_count(self) -> int: ...
    @property
    def wall_seconds(self) -> float: ...
    @property
    def scenario(self) -> Scenario: ...
    def metrics_columns(self) -> Dict[str, np.ndarray]: ...
    def trajectory_columns(self) -> Dict[str, np.ndarray]: ...
    def summary_json(self) -> str: ...
    def save(self, dir: str, maps: Optional[bool] = None) -> None: ...
    def maps(self) -> Dict[str, np.ndarray]: ...
    def poses(self) -> npt.NDArray[np.float64]: ...
    def connected(self) -> npt.NDArray[np.bool_]: ...
    def robot(self, i: int) -> RobotView: ...
    def fused(self) -> npt.NDArray[np.uint8]: ...
    def truth(self) -> npt.NDArray[np.uint8]: ...
    def error_bound_map(self) -> npt.NDArray[np.float64]: ...
    def error_probability_map(self) -> npt.NDArray[np.float64]: ...

def study(
    scenario: Scenario,
    strategies: List[str],
    sweeps: List[str],
    runs: int,
    jobs: int,
    planners: List[Tuple[str, Callable[[PlannerView], int]]] = ...,
    allow_large: bool = ...,
) -> str:
    """runs.csv's text of cas_sim --runs RUNS --strategy STRATEGIES --sweep SWEEPS... (each 'KEY=VALUES')."""
    ...
def aggregate_csv(
    strategy: List[str], fb: List[float], fe: List[float], tb: List[float], te: List[float], cf: List[float]
) -> str: ...
def channel_fit(scenario: Scenario, xy_m: npt.ArrayLike, power_db: npt.ArrayLike) -> Dict[str, Any]: ...
def channel_predict(
    scenario: Scenario, xy_m: npt.ArrayLike, power_db: npt.ArrayLike, queries: npt.ArrayLike, true_params: bool
) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
