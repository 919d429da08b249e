"""cas.study against cas_sim --runs: the same per-run numbers and aggregate."""

import json

import numpy as np
import pandas as pd
import pytest

import cas
from conftest import PAPER, SMALL, cas_sim, read_csv


@pytest.fixture(scope="module")
def mc(tmp_path_factory):
    out = tmp_path_factory.mktemp("mc")
    cas_sim("--scenario", str(SMALL), "--runs", "4", "--strategy", "comm_aware,horizon:connect_weight=30",
            "--jobs", "2", "--out", str(out))
    return out


def test_per_run_rows_equal_cas_sim_runs(mc):
    df = cas.study(cas.Scenario.load(SMALL), strategies=["comm_aware", "horizon:connect_weight=30"], runs=4, jobs=2)
    assert list(df.columns) == ["strategy", "seed", "final_error_bound", "final_empirical_error",
                                "time_averaged_error_bound", "time_averaged_empirical_error", "connected_fraction",
                                "wall_seconds"]
    assert len(df) == 8
    for _, row in df.iterrows():
        s = json.loads((mc / "runs" / row.strategy / f"seed-{row.seed}" / "summary.json").read_text())
        for k in ("final_error_bound", "final_empirical_error", "time_averaged_error_bound",
                  "time_averaged_empirical_error", "connected_fraction"):
            assert row[k] == s[k], (row.strategy, row.seed, k)
    agg = cas.aggregate(df)
    pd.testing.assert_frame_equal(agg, read_csv(mc / "aggregate.csv").astype(agg.dtypes.to_dict()), check_exact=True)


def test_results_do_not_depend_on_jobs():
    a = cas.study(SMALL, runs=3, jobs=1, steps=15)
    b = cas.study(SMALL, runs=3, jobs=3, steps=15)
    cols = [c for c in a.columns if c != "wall_seconds"]
    pd.testing.assert_frame_equal(a[cols], b[cols])
    assert list(a.seed) == [3, 4, 5]  # the scenario's seed, then the next ones


def test_a_study_row_is_a_run():
    df = cas.study(SMALL, strategies=["sensing_only"], runs=2, seed=9, steps=20)
    r = cas.run(SMALL, seed=10, strategy="sensing_only", steps=20).summary
    assert df.final_error_bound.iloc[1] == r["final_error_bound"]
    assert df.connected_fraction.iloc[1] == r["connected_fraction"]


def test_sweep_is_the_study_at_every_point():
    df = cas.study(SMALL, runs=2, steps=10, sweep={"channel.snr_threshold_db": [20, 26], "motion.d_max_m": [1.0]})
    assert len(df) == 4
    assert list(df["channel.snr_threshold_db"]) == [20, 20, 26, 26]
    point = cas.study(cas.Scenario.load(SMALL).set("channel.snr_threshold_db", 26).set("motion.d_max_m", 1.0),
                      runs=2, steps=10)
    np.testing.assert_array_equal(df.final_error_bound.iloc[2:], point.final_error_bound)


def test_bad_study_arguments():
    with pytest.raises(ValueError, match="unknown strategy 'nope'"):
        cas.study(SMALL, strategies=["nope"], runs=2)
    with pytest.raises(ValueError, match="runs 0"):
        cas.study(SMALL, runs=0)
    with pytest.raises(ValueError, match="unknown key"):
        cas.study(SMALL, runs=1, sweep={"channel.bogus": [1]})


def test_planner_functions_in_a_study():
    def comm_only(view):
        return int(np.argmax(view.log_p_connected))

    df = cas.study(SMALL, strategies=["comm_only"], planners={"python_comm_only": comm_only}, runs=3, jobs=2,
                   steps=20)
    assert list(df.strategy) == ["comm_only"] * 3 + ["python_comm_only"] * 3
    cols = ["seed", "final_error_bound", "final_empirical_error", "time_averaged_error_bound",
            "time_averaged_empirical_error", "connected_fraction"]
    pd.testing.assert_frame_equal(df[cols].iloc[:3].reset_index(drop=True), df[cols].iloc[3:].reset_index(drop=True))
    only = cas.study(SMALL, planners={"mine": comm_only}, runs=2, steps=10)
    assert list(only.strategy) == ["mine", "mine"]


def test_a_failing_planner_stops_the_study():
    def bad(view):
        if view.step == 4:
            raise ValueError("bad luck")
        return 0

    with pytest.raises(cas.PlannerError, match=r"robot 0, step 4: ValueError: bad luck"):
        cas.study(SMALL, planners={"bad": bad}, runs=6, jobs=2, steps=10)
