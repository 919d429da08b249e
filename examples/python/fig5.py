#!/usr/bin/env python3
"""Fig. 5 of the paper from cas.run: the spatial average of the error bound,
the exact error probability of the fused decision and the empirical error
against time, for comm_aware and sensing_only.

    PYTHONPATH=build/python python3 examples/python/fig5.py [OUT.png]
"""
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import cas  # noqa: E402

s = cas.Scenario.load("scenarios/paper.yaml")
fig, ax = plt.subplots(figsize=(6, 4))
for strategy, style in (("comm_aware", "-"), ("sensing_only", "--")):
    m = cas.run(s, strategy=strategy).metrics
    ax.plot(m.step, m.error_bound, "C0" + style, label=f"bound (eq. 11), {strategy}")
    ax.plot(m.step, m.error_probability, "C1" + style, label=f"exact error probability, {strategy}")
    ax.plot(m.step, m.empirical_error, "C2" + style, label=f"empirical error, {strategy}")
ax.set_xlabel("step k")
ax.set_ylabel("spatial average")
ax.set_ylim(0, 0.55)
ax.legend(fontsize=7)
ax.set_title("Fig. 5: paper scenario, seed 1")
out = sys.argv[1] if len(sys.argv) > 1 else "fig5.png"
fig.tight_layout()
fig.savefig(out, dpi=120)
print("wrote", out)
