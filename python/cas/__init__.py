"""cas: communication-aware surveillance by mobile sensor networks, from Python.

The simulator of Ghaffarkhah & Mostofi in process: the same C++ core as
``cas_sim``, giving the same numbers bit for bit.

    import cas
    s = cas.Scenario.load("scenarios/paper.yaml")
    s.set("channel.snr_threshold_db", 16)
    r = cas.run(s, seed=7)                 # a Result
    r.metrics                              # pandas DataFrame (metrics.csv)
    sim = cas.Simulation(s, seed=7)        # step by step
    sim.step(); sim.robot(0).information   # numpy views
    cas.run(s, planner=lambda v: int(v.p_connected.argmax()))   # your own planner
    cas.study(s, strategies=["comm_aware", "horizon"], runs=20)  # a DataFrame
    cas.channel.fit(xy_m, power_db, base_station_m=(15, 15))

See docs/python.md.
"""

from __future__ import annotations

from . import channel
from ._cas import PlannerError, PlannerView, RobotView
from ._run import Result, Simulation, run
from ._scenario import Scenario, known_strategies
from ._study import aggregate, study
from ._version import __version__

__all__ = [
    "Scenario",
    "known_strategies",
    "run",
    "Result",
    "Simulation",
    "RobotView",
    "PlannerView",
    "PlannerError",
    "study",
    "aggregate",
    "channel",
    "__version__",
]
