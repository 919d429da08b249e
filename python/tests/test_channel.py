"""cas.channel.fit and predict against cas_channel fit / predict."""

import json
import subprocess

import numpy as np
import pytest

import cas
from conftest import CAS_CHANNEL, PAPER, read_csv


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    d = tmp_path_factory.mktemp("channel")
    subprocess.run([CAS_CHANNEL, "field", "--scenario", str(PAPER), "--out", str(d / "field.csv")], check=True)
    field = read_csv(d / "field.csv")
    rng = np.random.default_rng(3)
    s = field.iloc[rng.choice(len(field), 60, replace=False)][["x_m", "y_m", "power_db"]]
    s.to_csv(d / "samples.csv", index=False, float_format="%.17g")
    q = field.iloc[::131][["x_m", "y_m"]]
    q.to_csv(d / "queries.csv", index=False, float_format="%.17g")
    return d, read_csv(d / "samples.csv"), read_csv(d / "queries.csv")


def cas_channel(*args):
    return subprocess.run([CAS_CHANNEL, *args], capture_output=True, text=True, check=True).stdout


def test_fit_equals_cas_channel_fit(data):
    d, samples, _ = data
    ref = json.loads(cas_channel("fit", "--scenario", str(PAPER), "--samples", str(d / "samples.csv")))
    f = cas.channel.fit(samples[["x_m", "y_m"]].to_numpy(), samples["power_db"].to_numpy(), base_station_m=(15, 15),
                        workspace_m=(30, 30))
    for k, v in ref.items():
        assert f[k] == v, k
    assert f["estimator"] == "ml" and f["samples"] == 60


def test_the_workspace_comes_from_the_data(data):
    _, samples, _ = data
    xy = samples[["x_m", "y_m"]].to_numpy()
    f = cas.channel.fit(xy, samples["power_db"], base_station_m=(15, 15))
    w, h = f["workspace_m"]
    assert w >= xy[:, 0].max() and h >= xy[:, 1].max() and w <= 30 and h <= 30
    v = cas.channel.fit(xy, samples["power_db"], base_station_m=(15, 15), estimator="variogram")
    assert v["estimator"] == "variogram" and "fit_samples" not in v
    with pytest.raises(ValueError, match="negative"):
        cas.channel.fit(xy - 20, samples["power_db"], base_station_m=(15, 15))
    with pytest.raises(ValueError, match="assessment.estimator"):
        cas.channel.fit(xy, samples["power_db"], base_station_m=(15, 15), estimator="magic")


@pytest.mark.parametrize("true_params", [False, True])
def test_predict_equals_cas_channel_predict(data, true_params):
    d, samples, queries = data
    args = ["predict", "--scenario", str(PAPER), "--samples", str(d / "samples.csv"), "--query",
            str(d / "queries.csv")]
    ref = read_csv(__import__("io").StringIO(cas_channel(*args, *(["--true-params"] if true_params else []))))
    xy, power = samples[["x_m", "y_m"]].to_numpy(), samples["power_db"].to_numpy()
    if true_params:  # the paper's channel
        given = dict(xi_db=4.0, beta_m=4.0, omega_db=1.9975, base_station_m=(15, 15), workspace_m=(30, 30))
    else:
        given = cas.channel.fit(xy, power, base_station_m=(15, 15), workspace_m=(30, 30))
    mean, std, p = cas.channel.predict(given, (xy, power), queries.to_numpy())
    np.testing.assert_array_equal(mean, ref["mean_db"].to_numpy())
    np.testing.assert_array_equal(std, ref["std_db"].to_numpy())
    np.testing.assert_array_equal(p, ref["p_connected"].to_numpy())


def test_predict_checks_its_inputs(data):
    _, samples, _ = data
    xy, power = samples[["x_m", "y_m"]].to_numpy(), samples["power_db"].to_numpy()
    with pytest.raises(ValueError, match="base_station_m"):
        cas.channel.predict({"xi_db": 4, "beta_m": 4, "omega_db": 2}, (xy, power), [[1.0, 1.0]])
    with pytest.raises(ValueError, match="omega_db"):
        cas.channel.predict({"xi_db": 4, "beta_m": 4, "base_station_m": (15, 15)}, (xy, power), [[1.0, 1.0]])
    with pytest.raises(ValueError, match=r"\(n, 2\)"):
        cas.channel.predict({"xi_db": 4, "beta_m": 4, "omega_db": 2, "base_station_m": (1, 1)}, (xy, power), [1.0])
