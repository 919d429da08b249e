"""cas.study against cas_sim --runs: the same per-run numbers and aggregate."""

import json
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import cas
from conftest import PAPER, SMALL, cas_sim, cas_sim_error, read_csv


@pytest.fixture(scope="module")
def mc(tmp_path_factory):
    out = tmp_path_factory.mktemp("mc")
    cas_sim("--scenario", str(SMALL), "--runs", "4", "--strategy", "comm_aware,horizon:connect_weight=30",
            "--jobs", "2", "--out", str(out))
    return out


def tables_of(*args: str):
    """cas_sim's runs.csv and aggregate.csv of the study `args` (--out a fresh folder)."""
    with tempfile.TemporaryDirectory() as out:
        cas_sim(*args, "--out", out)
        return read_csv(Path(out) / "runs.csv"), read_csv(Path(out) / "aggregate.csv")


def assert_same_runs(df: pd.DataFrame, runs: pd.DataFrame) -> None:
    """runs.csv's columns in its order, and every value equal (exactly: the
    same C++ numbers, written in shortest round-trip form), but wall_seconds."""
    assert list(df.columns) == list(runs.columns)
    assert df.columns[-1] == "wall_seconds" and (df.wall_seconds > 0).all()
    pd.testing.assert_frame_equal(df.drop(columns="wall_seconds"), runs.drop(columns="wall_seconds"),
                                  check_exact=True)
    for c in df.columns:  # floats compared as float64 too: equal, not close
        if df[c].dtype.kind == "f" and c != "wall_seconds":
            assert np.array_equal(df[c].to_numpy(np.float64), runs[c].to_numpy(np.float64), equal_nan=True), c


def test_per_run_rows_equal_cas_sim_runs_csv(mc):
    df = cas.study(cas.Scenario.load(SMALL), strategies=["comm_aware", "horizon:connect_weight=30"], runs=4, jobs=2)
    assert list(df.columns) == ["label", "strategy", "seed", "steps", "robots", "final_error_bound",
                                "final_empirical_error", "time_averaged_error_bound", "time_averaged_empirical_error",
                                "connected_fraction", "connected_after_first_fraction", "lost_robots",
                                "rejected_messages", "late_messages", "power_threshold_db", "wall_seconds"]
    assert len(df) == 8
    assert_same_runs(df, read_csv(mc / "runs.csv"))
    for c in ("seed", "steps", "robots", "rejected_messages", "late_messages"):
        assert df[c].dtype == np.int64, c
    for _, row in df.iterrows():
        s = json.loads((mc / "runs" / row.label / f"seed-{row.seed}" / "summary.json").read_text())
        for k in ("final_error_bound", "final_empirical_error", "time_averaged_error_bound",
                  "time_averaged_empirical_error", "connected_fraction", "power_threshold_db"):
            assert row[k] == s[k], (row.label, row.seed, k)
    agg = cas.aggregate(df)
    pd.testing.assert_frame_equal(agg, read_csv(mc / "aggregate.csv").astype(agg.dtypes.to_dict()), check_exact=True)


def test_a_sweep_equals_cas_sim_runs_csv():
    runs, agg = tables_of("--scenario", str(SMALL), "--runs", "2", "--steps", "12", "--strategy",
                       "comm_aware,horizon:connect_weight=30", "--sweep", "channel.snr_threshold_db=20,26",
                       "--sweep", "motion.d_max_m=[1.0, 2]", "--jobs", "2")
    df = cas.study(SMALL, strategies=["comm_aware", "horizon:connect_weight=30"], runs=2, steps=12, jobs=2,
                   sweep={"channel.snr_threshold_db": [20, 26], "motion.d_max_m": [1.0, 2]})
    assert list(df.columns[:4]) == ["label", "strategy", "channel.snr_threshold_db", "motion.d_max_m"]
    assert len(df) == 2 * 2 * 2 * 2
    assert df.label[0] == "comm_aware@channel.snr_threshold_db=20@motion.d_max_m=1.0"
    assert_same_runs(df, runs)
    mine = cas.aggregate(df)
    assert list(mine.columns) == list(agg.columns)
    pd.testing.assert_frame_equal(mine, agg.astype(mine.dtypes.to_dict()), check_exact=True)
    # The flag's own text gives the same study.
    text = cas.study(SMALL, strategies=["comm_aware", "horizon:connect_weight=30"], runs=2, steps=12, jobs=2,
                     sweep={"channel.snr_threshold_db": "20,26", "motion.d_max_m": "[1.0, 2]"})
    assert_same_runs(text, runs)


def test_a_single_strategy_sweep_equals_cas_sim_runs_csv():
    runs, _ = tables_of("--scenario", str(SMALL), "--runs", "3", "--steps", "10", "--seed", "11",
                       "--sweep", "planner.horizon.connect_weight=[10, 30]", "--strategy", "horizon:steps=2")
    df = cas.study(SMALL, strategies=["horizon:steps=2"], runs=3, steps=10, seed=11,
                   sweep={"planner.horizon.connect_weight": [10, 30]})
    assert_same_runs(df, runs)
    assert list(df.seed) == [11, 12, 13] * 2


def test_a_point_never_connected_reads_as_cas_sim_runs_csv():
    runs, _ = tables_of("--scenario", str(SMALL), "--runs", "1", "--steps", "5",
                        "--sweep", "channel.snr_threshold_db=20,200")
    df = cas.study(SMALL, runs=1, steps=5, sweep={"channel.snr_threshold_db": [20, 200]})
    assert_same_runs(df, runs)
    assert df.connected_fraction[1] == 0 and np.isnan(df.connected_after_first_fraction[1])  # null in summary.json
    assert list(df.lost_robots) == ["[]", "[]"]  # runs.csv's JSON text of the list


def test_bad_sweep_key_raises_cas_sim_message():
    msg = cas_sim_error("--scenario", str(SMALL), "--runs", "1", "--sweep", "channel.bogus=1,2")
    with pytest.raises(ValueError) as e:
        cas.study(SMALL, runs=1, sweep={"channel.bogus": [1, 2]})
    assert str(e.value) == msg
    assert "channel.bogus" in msg
    msg = cas_sim_error("--scenario", str(SMALL), "--runs", "1", "--sweep", "seed=1,2")
    with pytest.raises(ValueError) as e:
        cas.study(SMALL, runs=1, sweep={"seed": "1,2"})
    assert str(e.value) == msg


def test_a_sweep_does_not_depend_on_jobs():
    kw = dict(strategies=["comm_aware", "sensing_only"], runs=3, steps=10, sweep={"channel.snr_threshold_db": [18, 24]})
    a, b = cas.study(SMALL, jobs=1, **kw), cas.study(SMALL, jobs=2, **kw)
    assert len(a) == 12
    pd.testing.assert_frame_equal(a.drop(columns="wall_seconds"), b.drop(columns="wall_seconds"), check_exact=True)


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
    assert list(only.label) == ["mine", "mine"]


def test_planner_functions_at_every_point_of_a_sweep():
    def comm_only(view):
        return int(np.argmax(view.log_p_connected))

    df = cas.study(SMALL, strategies=["comm_only"], planners={"py": comm_only}, runs=2, jobs=2, steps=10,
                   sweep={"channel.snr_threshold_db": [20, 26]})
    assert list(df.label) == ["comm_only@channel.snr_threshold_db=20"] * 2 + ["py@channel.snr_threshold_db=20"] * 2 + \
        ["comm_only@channel.snr_threshold_db=26"] * 2 + ["py@channel.snr_threshold_db=26"] * 2
    numbers = [c for c in df.columns if c not in ("label", "strategy", "wall_seconds")]
    for p in (0, 4):
        pd.testing.assert_frame_equal(df[numbers].iloc[p:p + 2].reset_index(drop=True),
                                      df[numbers].iloc[p + 2:p + 4].reset_index(drop=True))


def test_a_failing_planner_stops_the_study():
    def bad(view):
        if view.step == 4:
            raise ValueError("bad luck")
        return 0

    with pytest.raises(cas.PlannerError, match=r"robot 0, step 4: ValueError: bad luck"):
        cas.study(SMALL, planners={"bad": bad}, runs=6, jobs=2, steps=10)
