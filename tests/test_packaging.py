"""Importing changes nothing; a regular install runs the demo from any folder."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

_PROBE = """
import json, os, sys
before = dict(os.environ)
import {mods}
{touch}
after = dict(os.environ)
print(json.dumps({{"changed": sorted(k for k in set(before) | set(after)
                                      if before.get(k) != after.get(k)),
                  "loaded": sorted(m for m in ("scipy.linalg", "numba") if m in sys.modules)}}))
"""


def _probe(mods: str, touch: str = "") -> dict:
    env = {k: v for k, v in os.environ.items()
           if k not in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT", "NUMBA_NUM_THREADS")}
    env["PYTHONPATH"] = str(ROOT)
    res = subprocess.run([sys.executable, "-c", _PROBE.format(mods=mods, touch=touch)],
                         capture_output=True, text=True, env=env, check=True, cwd=ROOT)
    return json.loads(res.stdout)


@pytest.mark.parametrize("mods, touch", [
    ("sim", "sim.SheetModel, sim.run_simulation, sim.LaserSheet"),
    ("imaging", ""),
    ("sheetlab", ""),
    ("sheetlab.cli, sheetlab.compare, sheetlab.runner, sheetlab.sweep, sim.validation", ""),
])
def test_import_changes_no_environment_variable(mods, touch):
    assert _probe(mods, touch)["changed"] == []


def test_simulator_does_not_import_the_validation_code():
    """scipy.linalg (the drag validation's Cholesky) is not part of a simulation."""
    loaded = _probe("sim, sim.run", "sim.SheetModel, sim.run_simulation")["loaded"]
    assert "scipy.linalg" not in loaded and "numba" in loaded
    assert _probe("sim")["loaded"] == []  # import sim alone is lazy


def test_version_and_help_do_not_start_numba():
    res = subprocess.run([sys.executable, "-c", "import sys\nfrom sheetlab.cli import main\n"
                          "main(['--version'])\nprint('numba' in sys.modules)"],
                         capture_output=True, text=True, env={**os.environ,
                                                              "PYTHONPATH": str(ROOT)})
    assert res.stdout.splitlines()[-1] == "False"


@pytest.mark.slow
def test_wheel_installed_in_a_fresh_venv_runs_the_demo_from_an_empty_folder(tmp_path):
    """Build a wheel from the checkout, install it into a new venv, run ``sheetlab demo``.

    The wheel is built in an isolated environment (PyPI for setuptools); the venv
    sees the system site-packages for the dependencies (numpy, numba, ...), and
    the wheel is installed into it with ``--no-deps``; the test checks that
    ``sheetlab`` is imported from the venv's own site-packages, not from the checkout or
    an editable install.
    """
    wheels = tmp_path / "wheels"
    # an isolated build (setuptools and wheel from PyPI), as `pip install .` does
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels),
                    str(ROOT)], check=True)
    (wheel,) = wheels.glob("sheetlab-*.whl")
    env_dir = tmp_path / "venv"
    venv.create(env_dir, system_site_packages=True, with_pip=True)
    py = env_dir / "bin" / "python"
    subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-deps", "--no-index",
                    "--force-reinstall", str(wheel)], check=True)
    clean = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    empty = tmp_path / "empty"
    empty.mkdir()
    code = "import sheetlab, sim, imaging; print(sheetlab.__file__, sim.__file__, imaging.__file__)"
    where = subprocess.run([str(py), "-c", code], capture_output=True, text=True, env=clean,
                           cwd=empty, check=True).stdout.split()
    assert all(Path(w).is_relative_to(env_dir) for w in where), where
    res = subprocess.run([str(env_dir / "bin" / "sheetlab"), "demo", "--quiet", "--n-rings", "3",
                          "--tol", "1e-2", "--transient", "0.5"], capture_output=True, text=True,
                         env=clean, cwd=empty)
    assert res.returncode == 0, res.stderr
    assert res.stderr == "" and res.stdout.startswith("sheetlab demo: ")
    summary = json.loads((empty / "demo_out" / "summary.json").read_text())
    assert summary["extract"]["frames"] == 200
