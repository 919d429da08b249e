"""cas.run against cas_sim: every number equal, for three scenarios and two
strategies; Result.save writes cas_sim's files byte for byte."""

import filecmp

import numpy as np
import pandas as pd
import pytest

import cas
from conftest import CORNER, PAPER, SMALL, assert_same_table, read_csv, read_summary

CASES = [(sc, st) for sc in (PAPER, CORNER, SMALL) for st in ("comm_aware", "horizon")]


@pytest.fixture(scope="module")
def runs():
    cache = {}

    def get(scenario, strategy):
        if (scenario, strategy) not in cache:
            cache[(scenario, strategy)] = cas.run(cas.Scenario.load(scenario), strategy=strategy)
        return cache[(scenario, strategy)]

    return get


@pytest.mark.parametrize("scenario,strategy", CASES, ids=lambda x: getattr(x, "stem", x))
def test_tables_equal_cas_sim(scenario, strategy, reference, runs):
    ref = reference(scenario, strategy)
    r = runs(scenario, strategy)
    assert_same_table(r.metrics, read_csv(ref / "metrics.csv"))
    assert_same_table(r.trajectories, read_csv(ref / "trajectories.csv"))
    summary = r.summary
    assert summary.pop("wall_seconds") > 0
    assert summary.pop("argv")  # this process's command line; the rest is cas_sim's
    assert summary == read_summary(ref / "summary.json")


@pytest.mark.parametrize("scenario,strategy", CASES, ids=lambda x: getattr(x, "stem", x))
def test_maps_equal_cas_sim(scenario, strategy, reference, runs):
    ref = reference(scenario, strategy)
    maps = runs(scenario, strategy).maps
    csv = read_csv(ref / "maps.csv")
    ny, nx = maps["truth"].shape
    assert len(csv) == nx * ny
    # Row iy * nx + ix of the file is cell (ix, iy): [row, column] = [iy, ix].
    for name in ("truth", "fused", "error_bound"):
        np.testing.assert_array_equal(maps[name], csv[name].to_numpy().reshape(ny, nx))
    np.testing.assert_array_equal(maps["x_m"], csv["x_m"].to_numpy()[:nx])
    np.testing.assert_array_equal(maps["y_m"], csv["y_m"].to_numpy()[::nx])
    field = read_csv(ref / "field.csv")
    np.testing.assert_array_equal(maps["field_db"], field["power_db"].to_numpy().reshape(ny, nx))


@pytest.mark.parametrize("scenario,strategy", [(SMALL, "comm_aware"), (PAPER, "horizon")], ids=["small", "paper"])
def test_save_writes_the_same_files(scenario, strategy, reference, runs, tmp_path):
    ref = reference(scenario, strategy)
    runs(scenario, strategy).save(tmp_path / "out")
    # Run.save writes no run.mcap (the recording is made as a run steps: docs/watching.md).
    names = sorted(p.name for p in ref.iterdir() if p.name != "run.mcap")
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == names
    for name in names:
        if name == "summary.json":
            assert read_summary(tmp_path / "out" / name) == read_summary(ref / name)
        else:
            assert filecmp.cmp(ref / name, tmp_path / "out" / name, shallow=False), name


def test_seed_steps_and_strategy_override_as_cas_sim_flags(reference):
    ref = reference(SMALL, "sensing_only", seed=11, steps=25)
    r = cas.run(cas.Scenario.load(SMALL), seed=11, strategy="sensing_only", steps=25)
    assert_same_table(r.trajectories, read_csv(ref / "trajectories.csv"))
    assert r.summary["seed"] == 11 and r.summary["steps"] == 25 and r.summary["strategy"] == "sensing_only"


def test_a_path_and_overrides_of_the_scenario(reference):
    s = cas.Scenario.load(SMALL).set("channel.snr_threshold_db", 18)
    r = cas.run(s)
    other = cas.run(SMALL)  # a path is loaded
    assert r.summary["power_threshold_db"] == -62.0 and other.summary["power_threshold_db"] == -56.0
    assert_same_table(other.metrics, read_csv(reference(SMALL) / "metrics.csv"))
