"""cas.Simulation: stepping gives the whole run's numbers, and the views."""

import numpy as np
import pandas as pd
import pytest

import cas
from conftest import PAPER, SMALL, assert_same_table, read_csv


def test_steps_then_run_equal_a_whole_run(reference):
    ref = reference(PAPER)
    sim = cas.Simulation(cas.Scenario.load(PAPER))
    rows = [sim.step() for _ in range(40)]
    assert [r["step"] for r in rows] == list(range(1, 41))
    metrics = read_csv(ref / "metrics.csv")
    assert rows[-1]["error_bound"] == metrics["error_bound"][39]
    sim.step(10)
    assert sim.steps_done == 50
    result = sim.run()
    assert sim.done
    assert_same_table(result.metrics, metrics)
    assert_same_table(result.trajectories, read_csv(ref / "trajectories.csv"))
    with pytest.raises(IndexError, match="the run is over"):
        sim.step()


def test_observing_every_step_changes_nothing(reference):
    """Reading every view (the predictor included) between steps leaves the run as it is."""
    ref = reference(SMALL)
    traj = read_csv(ref / "trajectories.csv")
    sim = cas.Simulation(SMALL)
    n = sim.robot_count
    cells = np.array([[0.25, 0.25], [7.25, 7.25], [14.75, 14.75]])
    for st in sim:
        k = st["step"]
        rows = traj[traj.step == k]
        np.testing.assert_array_equal(sim.poses, rows[["x_m", "y_m"]].to_numpy())
        np.testing.assert_array_equal(sim.connected, rows["connected"].to_numpy() == 1)
        for i in range(n):
            r = sim.robot(i)
            assert r.position_m == tuple(rows[["x_m", "y_m"]].to_numpy()[i])
            mean, std, p = r.predict(cells)
            assert mean.shape == (3,) and np.all(std > 0) and np.all((p >= 0) & (p <= 1))
            assert r.information.shape == sim.fused.shape
            assert r.decisions.dtype == np.uint8
    assert_same_table(sim.result.trajectories, traj)


def test_views_are_read_only_and_current():
    sim = cas.Simulation(SMALL)
    sim.step()
    s = sim.robot(0).information
    assert not s.flags.writeable and not s.flags.owndata
    with pytest.raises(ValueError):
        s[0, 0] = 1
    total = s.sum()
    sim.step()
    assert s.sum() > total  # a view: it shows the latest step
    ny, nx = s.shape
    # The robot sensed around its own cell: S > 0 there, [row, column] = [iy, ix].
    ix, iy = sim.robot(0).cell
    assert s[iy, ix] > 0
    x, y = sim.robot(0).position_m
    assert (x, y) == ((ix + 0.5) * 0.5, (iy + 0.5) * 0.5)
    # A view outlives its simulation object.
    fused = sim.fused
    del sim
    assert fused.shape == (ny, nx) and fused.sum() >= 0


def test_base_station_maps_match_the_result():
    sim = cas.Simulation(SMALL)
    r = sim.run()
    np.testing.assert_array_equal(sim.fused, r.maps["fused"])
    np.testing.assert_array_equal(sim.truth, r.maps["truth"])
    np.testing.assert_array_equal(sim.error_bound, r.maps["error_bound"])
    # The bound's spatial average is the last step's error_bound.
    assert sim.error_bound.mean() == pytest.approx(r.metrics["error_bound"].iloc[-1], rel=1e-12)


def test_robot_index_and_points_checked():
    sim = cas.Simulation(SMALL)
    with pytest.raises(IndexError, match="robot 5 does not exist"):
        sim.robot(5)
    sim.step()
    with pytest.raises(ValueError, match="outside the workspace"):
        sim.robot(0).predict([[100.0, 1.0]])
    with pytest.raises(ValueError, match=r"\(n, 2\)"):
        sim.robot(0).predict([1.0, 2.0, 3.0])


def test_one_simulation_steps_in_one_thread_at_a_time():
    import threading

    sim = cas.Simulation(SMALL, steps=3000)
    errors = []

    def go():
        try:
            sim.run()
        except RuntimeError as e:
            errors.append(str(e))

    t = threading.Thread(target=go)
    t.start()
    while sim.steps_done == 0:
        pass
    with pytest.raises(RuntimeError, match="in the middle of a step"):
        sim.step()
    with pytest.raises(RuntimeError, match="in the middle of a step"):
        sim.result.metrics
    t.join()
    assert errors == [] and sim.done


def test_a_planner_may_not_read_its_simulation_mid_step():
    holder = {}

    def peek(view):
        holder["sim"].robot(0).position_m
        return 0

    holder["sim"] = sim = cas.Simulation(SMALL, planner=peek)
    sim.step()
    with pytest.raises(cas.PlannerError, match="in the middle of a step"):
        sim.step()


def test_step_count_must_be_positive():
    sim = cas.Simulation(SMALL)
    with pytest.raises(ValueError, match="at least 1"):
        sim.step(0)
    assert sim.step(3)["step"] == 3
