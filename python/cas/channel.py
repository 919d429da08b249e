"""Channel tools on arrays (Sec. IV-A): fit the channel's parameters to
measurements, and predict the channel and the probability of connection at
any points, without a scenario file (what ``cas_channel fit`` and
``cas_channel predict`` do with one)."""

from __future__ import annotations

import math
from typing import Any, Dict, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _cas
from ._scenario import Scenario

ArrayLike = Union[np.ndarray, Sequence[Sequence[float]]]


def _workspace(points: np.ndarray, base_station_m: Sequence[float], cell_m: float,
               workspace_m: Optional[Sequence[float]]) -> Tuple[float, float]:
    if workspace_m is not None:
        return float(workspace_m[0]), float(workspace_m[1])
    if points.size and (points.min() < 0 or min(base_station_m) < 0):
        raise ValueError("the workspace starts at (0, 0): a point has a negative coordinate (give workspace_m and "
                         "shift the points)")
    xmax = max(float(points[:, 0].max(initial=0.0)), float(base_station_m[0]))
    ymax = max(float(points[:, 1].max(initial=0.0)), float(base_station_m[1]))
    # Whole cells that hold every point (a point on the far edge included).
    return (max(1, math.floor(xmax / cell_m) + 1) * cell_m, max(1, math.floor(ymax / cell_m) + 1) * cell_m)


def _scenario(points: np.ndarray, base_station_m: Sequence[float], workspace_m: Optional[Sequence[float]],
              cell_m: float, estimator: str, seed: int, min_distance_m: float, noise_db: float,
              snr_threshold_db: float, params: Optional[Mapping[str, float]] = None) -> _cas.Scenario:
    w, h = _workspace(points, base_station_m, cell_m, workspace_m)
    bx, by = float(base_station_m[0]), float(base_station_m[1])
    keys = {
        "seed": seed, "workspace.width_m": w, "workspace.height_m": h, "workspace.cell_m": cell_m,
        "base_station.position_m": f"[{bx!r}, {by!r}]", "assessment.estimator": estimator,
        "channel.min_distance_m": min_distance_m, "channel.noise_db": noise_db,
        "channel.snr_threshold_db": snr_threshold_db,
        # The robots' starts are not used; one inside any workspace.
        "robots": "[{start_m: [0, 0]}]",
    }
    if params:
        for k in ("xi_db", "beta_m", "omega_db", "K_db", "n_pl"):
            if k in params:
                keys["channel." + k] = float(params[k])
    s = Scenario.from_yaml("", origin="cas.channel")
    for k, v in keys.items():
        s.set(k, v)
    return s.with_overrides([])


def _points(xy: ArrayLike, what: str) -> np.ndarray:
    a = np.asarray(xy, dtype=float)
    if a.ndim != 2 or a.shape[1] != 2:
        raise ValueError(f"{what}: expected an (n, 2) array of x_m, y_m, got shape {a.shape}")
    return a


def fit(xy_m: ArrayLike, power_db: Sequence[float], base_station_m: Sequence[float], *,
        workspace_m: Optional[Sequence[float]] = None, cell_m: float = 0.5, estimator: str = "ml", seed: int = 1,
        min_distance_m: float = 0.1) -> Dict[str, Any]:
    """The channel parameters of measurements ``power_db`` (dB) at ``xy_m`` ((n, 2), metres).

    Returns ``K_db``, ``n_pl`` (path loss), ``xi_db``, ``beta_m``, ``omega_db``
    (shadowing SD and correlation distance, multipath SD), ``samples``,
    ``estimator`` (``ml``: REML + weak priors, the default; ``variogram``)
    ``sites`` (distinct cells: a cell's readings are one site, their mean;
    ``repeat_noise_db``, their pooled within-cell SD, when cells repeat)
    and, with ``ml``, ``fit_samples``, ``predictive``, the posterior SDs
    ``K_db_sd``, ``n_pl_sd`` and 95 % intervals ``xi_db_ci95``,
    ``beta_m_ci95``, ``omega_db_ci95`` ([lo, hi]); plus what the fit assumed
    (``base_station_m``, ``workspace_m``, ``cell_m``, ``seed``,
    ``min_distance_m``), so the result can be given to predict(). The
    workspace is [0, W] x [0, H], taken from the points and the base station
    unless given. Same numbers as ``cas_channel fit`` with such a scenario.
    """
    pts = _points(xy_m, "xy_m")
    p = np.asarray(power_db, dtype=float)
    sc = _scenario(pts, base_station_m, workspace_m, cell_m, estimator, seed, min_distance_m, -80.0, 22.0)
    out = dict(_cas.channel_fit(sc, pts, p))
    d = sc.to_dict()
    out.update(base_station_m=tuple(d["base_station"]["position_m"]),
               workspace_m=(d["workspace"]["width_m"], d["workspace"]["height_m"]), cell_m=cell_m, seed=seed,
               min_distance_m=min_distance_m)
    return out


def predict(fit_or_params: Mapping[str, Any], samples: Tuple[ArrayLike, Sequence[float]], queries: ArrayLike, *,
            base_station_m: Optional[Sequence[float]] = None, power_threshold_db: float = -58.0,
            noise_db: float = -80.0) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Predicts the channel at ``queries`` ((m, 2), metres) from ``samples`` = (xy_m, power_db).

    Returns ``(mean_db, std_db, p_connected)``: the kriging prediction, its
    standard deviation and Q((P_TH - mean) / std) (eq. 13), P_TH =
    ``power_threshold_db`` (-58 dB: the paper's -80 dB noise + 22 dB SNR
    threshold).

    ``fit_or_params``: a fit() result (the covariance parameters are then
    estimated from the samples by the robots' predictor, as ``cas_channel
    predict`` does), or a dict of known ``xi_db``, ``beta_m``, ``omega_db``
    with ``base_station_m`` (as ``--true-params``); the trend K_db, n_pl is
    always estimated from the samples. The workspace, cell, seed and estimator
    come from a fit() result, else from the points.
    """
    xy, power = samples
    pts = _points(xy, "samples")
    q = _points(queries, "queries")
    p = np.asarray(power, dtype=float)
    f = dict(fit_or_params)
    is_fit = "estimator" in f and "samples" in f
    bs = base_station_m if base_station_m is not None else f.get("base_station_m")
    if bs is None:
        raise ValueError("predict: give base_station_m (or a fit() result, which holds it)")
    every = np.vstack([pts, q]) if q.size else pts
    if not is_fit:
        for k in ("xi_db", "beta_m", "omega_db"):
            if k not in f:
                raise ValueError(f"predict: known parameters need xi_db, beta_m and omega_db ({k} is missing)")
    sc = _scenario(every, bs, f.get("workspace_m"), float(f.get("cell_m", 0.5)), f.get("estimator", "ml"),
                   int(f.get("seed", 1)), float(f.get("min_distance_m", 0.1)), noise_db,
                   power_threshold_db - noise_db, None if is_fit else f)
    return _cas.channel_predict(sc, pts, p, q, not is_fit)
