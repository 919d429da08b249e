"""Shared helpers of the Python tests: where the programs and scenarios are,
and cas_sim's own outputs to compare against.

Run by ctest (label `python`, which sets PYTHONPATH, CAS_SIM, CAS_CHANNEL and
CAS_SOURCE_DIR), or by hand:
    PYTHONPATH=build/python python3 -m pytest python/tests
"""

from __future__ import annotations

import json
import os
import re
import subprocess
from pathlib import Path

import pandas as pd
import pytest

HERE = Path(__file__).resolve().parent
SOURCE = Path(os.environ.get("CAS_SOURCE_DIR", HERE.parent.parent))
BUILD = SOURCE / "build"
CAS_SIM = os.environ.get("CAS_SIM", str(BUILD / "apps" / "cas_sim"))
CAS_CHANNEL = os.environ.get("CAS_CHANNEL", str(BUILD / "apps" / "cas_channel"))

PAPER = SOURCE / "scenarios" / "paper.yaml"
CORNER = SOURCE / "scenarios" / "corner_base.yaml"
SMALL = HERE / "small.yaml"


def cas_sim(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    """Runs cas_sim with `args` (--quiet added)."""
    return subprocess.run([CAS_SIM, *args, "--quiet"], capture_output=True, text=True, check=check)


def cas_sim_error(*args: str) -> str:
    """The message of cas_sim's error line ("[time] [cas_sim] error: MESSAGE"); asserts exit 2."""
    p = cas_sim(*args, check=False)
    assert p.returncode == 2, p.stderr
    m = re.search(r"\] error: (.*)$", p.stderr.strip().splitlines()[-1])
    assert m, p.stderr
    return m.group(1)


def read_csv(path: Path) -> pd.DataFrame:
    # round_trip: the shortest decimal forms the writer uses read back to the same doubles.
    return pd.read_csv(path, float_precision="round_trip")


def read_summary(path: Path) -> dict:
    s = json.loads(Path(path).read_text())
    s.pop("wall_seconds")
    s.pop("argv", None)  # the command line: cas_sim's, or this Python process's
    return s


@pytest.fixture(scope="session")
def reference(tmp_path_factory):
    """cas_sim's results folder for (scenario path, strategy, seed), run once per session."""
    cache = {}
    root = tmp_path_factory.mktemp("cas_sim")

    def get(scenario: Path, strategy: str | None = None, seed: int | None = None, steps: int | None = None) -> Path:
        key = (str(scenario), strategy, seed, steps)
        if key not in cache:
            out = root / f"run{len(cache)}"
            args = ["--scenario", str(scenario), "--out", str(out)]
            if strategy:
                args += ["--strategy", strategy]
            if seed is not None:
                args += ["--seed", str(seed)]
            if steps is not None:
                args += ["--steps", str(steps)]
            cas_sim(*args)
            cache[key] = out
        return cache[key]

    return get


def assert_same_table(df: pd.DataFrame, csv: pd.DataFrame) -> None:
    """Same columns and every value equal (a column of the file that holds
    only whole numbers reads as integers: compared in df's type, exactly)."""
    assert list(df.columns) == list(csv.columns)
    pd.testing.assert_frame_equal(df, csv.astype(df.dtypes.to_dict()), check_exact=True)
