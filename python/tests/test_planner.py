"""Planners written in Python (planner=fn): the view holds eq. 15's
candidates with eqs. 13-14; errors stop the run with robot, step and message."""

import numpy as np
import pandas as pd
import pytest

import cas
from conftest import PAPER, SMALL, assert_same_table, read_csv


def comm_only(view):
    # comm_only: the first maximum of log E[lambda] (eq. 13) in the fixed order.
    return int(np.argmax(view.log_p_connected))


def sensing_only(view):
    return int(np.argmax(view.sensing))


@pytest.mark.parametrize("scenario", [PAPER, SMALL], ids=["paper", "small"])
def test_a_python_comm_only_makes_comm_onlys_choices(scenario, reference):
    ref = reference(scenario, "comm_only", seed=5)
    r = cas.run(scenario, seed=5, planner=comm_only)
    assert_same_table(r.trajectories, read_csv(ref / "trajectories.csv"))
    assert_same_table(r.metrics, read_csv(ref / "metrics.csv"))
    assert r.summary["strategy"] == "python:comm_only"


def test_a_python_sensing_only_makes_sensing_onlys_choices(reference):
    ref = reference(SMALL, "sensing_only")
    r = cas.run(SMALL, planner=sensing_only)
    assert_same_table(r.trajectories, read_csv(ref / "trajectories.csv"))


def test_the_view():
    s = cas.Scenario.load(SMALL)
    seen = []

    def look(v):
        n = len(v)
        assert v.candidates_m.shape == (n, 2) and v.candidates_cell.shape == (n, 2)
        for a in (v.mean_db, v.std_db, v.log_p_connected, v.p_connected, v.sensing):
            assert a.shape == (n,)
        # The candidates: the cells within d_max = 1.5 m, staying put included, row-major (dy, then dx).
        d = np.hypot(*(v.candidates_m - np.array(v.position_m)).T)
        assert np.all(d <= 1.5 + 1e-9) and np.any(d == 0)
        order = v.candidates_cell[:, 1] * 1000 + v.candidates_cell[:, 0]
        assert np.all(np.diff(order) > 0)
        np.testing.assert_array_equal(v.candidates_m, (v.candidates_cell + 0.5) * v.cell_m)
        # Eq. 13: E[lambda] = Q((P_TH - P^) / delta).
        from math import erfc, sqrt
        q = np.array([0.5 * erfc((v.power_threshold_db - m) / sd / sqrt(2)) for m, sd in zip(v.mean_db, v.std_db)])
        np.testing.assert_allclose(v.p_connected, q, rtol=1e-9, atol=1e-300)
        assert np.all(v.sensing >= v.backlog) and v.backlog >= 0
        assert v.information.shape == (30, 30) and not v.information.flags.writeable
        ix, iy = v.cell
        assert v.information[iy, ix] > 0  # sensed there last step
        seen.append((v.robot, v.step))
        return 0

    cas.run(s, steps=5, planner=look)
    assert seen == [(r, k) for k in range(2, 6) for r in range(2)]


def test_deterministic():
    def noisy(v):
        return int(np.argmax(v.sensing * v.p_connected ** 0.5))

    a, b = cas.run(SMALL, planner=noisy), cas.run(SMALL, planner=noisy)
    pd.testing.assert_frame_equal(a.trajectories, b.trajectories)


def test_an_exception_stops_the_run_with_robot_step_and_message():
    def bad(v):
        if v.step == 7 and v.robot == 1:
            raise ZeroDivisionError("no way")
        return 0

    with pytest.raises(cas.PlannerError) as e:
        cas.run(SMALL, planner=bad)
    assert str(e.value) == "robot 1, step 7: ZeroDivisionError: no way"
    assert isinstance(e.value.__cause__, ZeroDivisionError)
    assert isinstance(e.value, RuntimeError)


@pytest.mark.parametrize("index,message", [
    (999, "robot 0, step 2: the planner chose candidate 999 of 29 (0..28)"),
    (-1, "robot 0, step 2: the planner chose candidate -1 of 29 (0..28)"),
])
def test_a_bad_index_stops_the_run(index, message):
    with pytest.raises(cas.PlannerError) as e:
        cas.run(SMALL, planner=lambda v: index)
    assert str(e.value) == message


def test_a_non_index_stops_the_run():
    sim = cas.Simulation(SMALL, planner=lambda v: 1.5)
    sim.step()
    with pytest.raises(cas.PlannerError, match=r"robot 0, step 2: TypeError: the planner returned 1.5, not an index"):
        sim.step()
    with pytest.raises(RuntimeError, match="stopped in the middle of a step"):
        sim.step()


def test_numpy_integers_are_indices():
    r = cas.run(SMALL, steps=4, planner=lambda v: np.int64(0))
    assert r.summary["steps"] == 4


def test_keyboard_interrupt_in_a_planner_is_not_wrapped():
    def stop(v):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        cas.run(SMALL, planner=stop)
