#!/usr/bin/env python3
"""The channel fit of a CSV of measurements (columns x_m, y_m, power_db), and
the predicted probability of connection over the workspace.

    build/apps/cas_channel field --scenario scenarios/paper.yaml --out /tmp/field.csv
    PYTHONPATH=build/python python3 examples/python/channel_fit.py /tmp/field.csv 15 15
(fits a random 1 % of the file's rows, as the robots' a-priori survey, and
compares the fit with the whole file.)
"""
import sys

import numpy as np
import pandas as pd

import cas

path, bx, by = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
data = pd.read_csv(path, float_precision="round_trip")
survey = data.sample(frac=0.01, random_state=1)
xy, power = survey[["x_m", "y_m"]].to_numpy(), survey["power_db"].to_numpy()
fit = cas.channel.fit(xy, power, base_station_m=(bx, by))
print({k: round(v, 3) if isinstance(v, float) else v for k, v in fit.items()})
mean, std, p = cas.channel.predict(fit, (xy, power), data[["x_m", "y_m"]].to_numpy())
err = mean - data["power_db"].to_numpy()
print(f"{len(survey)} samples; prediction error over {len(data)} points: RMS {np.sqrt(np.mean(err ** 2)):.2f} dB, "
      f"mean predicted std {std.mean():.2f} dB; {np.mean(np.abs(err) < 1.96 * std):.1%} inside the 95 % interval")
print(f"predicted connected (p > 0.5): {np.mean(p > 0.5):.1%} of the workspace; "
      f"truly connected: {np.mean(data['power_db'] > -58):.1%}")
