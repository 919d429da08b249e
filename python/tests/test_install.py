"""cmake --install puts an importable package into the interpreter's site-packages."""

import os
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

from conftest import SMALL


@pytest.mark.skipif("CAS_BUILD_DIR" not in os.environ, reason="run by ctest (needs the build folder)")
def test_cmake_install_then_import(tmp_path):
    build = os.environ["CAS_BUILD_DIR"]
    subprocess.run(["cmake", "--install", build, "--prefix", str(tmp_path)], check=True, capture_output=True)
    # Under the prefix, at the interpreter's platlib relative to its own prefix.
    found = sorted(tmp_path.glob("lib/python3*/*-packages/cas/__init__.py"))
    assert len(found) == 1, found
    site = found[0].parent.parent
    assert (site / "cas" / "_cas.pyi").exists() and (site / "cas" / "py.typed").exists()
    code = f"import cas; r = cas.run({str(SMALL)!r}, steps=3); print(cas.__file__, r.summary['steps'])"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"} | {"PYTHONPATH": str(site)}
    out = subprocess.run([sys.executable, "-c", code], env=env, check=True, capture_output=True, text=True, cwd="/")
    assert out.stdout.split() == [str(site / "cas" / "__init__.py"), "3"]
    if sysconfig.get_path("platlib").startswith("/usr/local/"):  # Debian: the default prefix is on sys.path
        assert str(site).endswith(sysconfig.get_path("platlib")[len("/usr/local"):])
