"""cas.Scenario: load, from_yaml, set, [], to_yaml; the loader's errors as ValueError."""

import pytest

import cas
from conftest import PAPER, SMALL, cas_sim_error


def test_load_and_read_keys():
    s = cas.Scenario.load(PAPER)
    assert s.name == "paper" and s.seed == 1 and s.steps == 150 and s.strategy == "comm_aware"
    assert s["robots"] == [{"start_m": [5.0, 5.0]}, {"start_m": [25.0, 5.0]}, {"start_m": [15.0, 27.0]}]
    assert s["channel.snr_threshold_db"] == 22.0
    assert s["planner"]["horizon"]["steps"] == 6
    with pytest.raises(KeyError):
        s["channel.nope"]


def test_set_overrides_as_cas_sim_set():
    s = cas.Scenario.load(PAPER).set("channel.snr_threshold_db", 16)
    assert s["channel.snr_threshold_db"] == 16.0
    s["robots"] = [{"start_m": [1, 2]}]
    assert s["robots"] == [{"start_m": [1.0, 2.0]}]
    s.set("planner.strategy", "horizon").set("assessment.share_measurements", True)
    assert s.strategy == "horizon" and s["assessment.share_measurements"] is True
    assert s.overrides[0] == "channel.snr_threshold_db=16"


def test_to_yaml_round_trips():
    s = cas.Scenario.load(SMALL).set("targets.density", 0.1)
    t = cas.Scenario.from_yaml(s.to_yaml())
    assert t.to_yaml() == s.to_yaml()
    assert t.to_dict() == s.to_dict()
    assert cas.Scenario.from_yaml("")["steps"] == 150  # the defaults


@pytest.mark.parametrize(
    "key,value,flag",
    [
        ("channel.snr_threshold_db", "abc", "channel.snr_threshold_db=abc"),
        ("channel.nope", 1, "channel.nope=1"),
        ("workspace.cell_m", -1, "workspace.cell_m=-1"),
        ("planner.strategy", "bogus", "planner.strategy=bogus"),
        ("robots", [], "robots=[]"),
    ],
)
def test_bad_key_or_value_is_the_programs_message(key, value, flag):
    s = cas.Scenario.load(PAPER)
    before = s.to_yaml()
    with pytest.raises(ValueError) as e:
        s.set(key, value)
    assert str(e.value) == cas_sim_error("--scenario", str(PAPER), "--set", flag)
    assert s.to_yaml() == before  # unchanged


def test_bad_file_and_bad_text():
    with pytest.raises(ValueError) as e:
        cas.Scenario.load("/nonexistent/x.yaml")
    assert str(e.value) == cas_sim_error("--scenario", "/nonexistent/x.yaml")
    with pytest.raises(ValueError, match="unknown key"):
        cas.Scenario.from_yaml("stepz: 3\n")


def test_bad_strategy_in_run_is_the_programs_message():
    with pytest.raises(ValueError) as e:
        cas.run(PAPER, strategy="nope")
    assert str(e.value) == cas_sim_error("--scenario", str(PAPER), "--strategy", "nope")
    with pytest.raises(ValueError) as e:
        cas.run(PAPER, strategy="horizon:steps=99")
    assert str(e.value) == cas_sim_error("--scenario", str(PAPER), "--strategy", "horizon:steps=99")
