"""A sweep specification takes the free surface and the rectangle sheet (issue 13)."""

from __future__ import annotations

import math
import tomllib

import pandas as pd
import pytest

from sheetlab.cli import main
from sheetlab.sweep import run_case
from sheetlab.sweep_spec import load_sweep_spec, parse_sweep_spec

SPEC = """
[grid]
ev = 20
n_rings = 3
t_end = 1.0
save_every = 0.5
tol = 1e-2
free_surface = [0.6, 3.0]

[start.c-shape]
dz0 = [0.05]
"""


def test_free_surface_is_a_grid_axis_and_reaches_the_simulation():
    cases = parse_sweep_spec(tomllib.loads(SPEC)).cases()
    assert [c.free_surface for c in cases] == [0.6, 3.0]
    assert all(c.sim_config().free_surface == c.free_surface for c in cases)
    # the surface changes the run: a near surface bends the disk towards kappa < 0
    near, far = (run_case(c) for c in cases)
    assert near["status"] == far["status"] == "complete"
    assert near["a_kappa_y_final"] < far["a_kappa_y_final"]


def test_rectangle_sheet_in_a_spec_runs_on_its_own_mesh(tmp_path, capsys):
    spec = tmp_path / "rect.toml"
    spec.write_text(SPEC.replace("free_surface = [0.6, 3.0]",
                                 'shape = "rectangle"\naspect_ratio = 2.0'))
    (case,) = load_sweep_spec(spec).cases()
    mesh = case.mesh()
    assert mesh.kind == "rectangle"
    span = mesh.points.max(axis=0) - mesh.points.min(axis=0)
    assert span[0] == pytest.approx(2.0) and span[1] == pytest.approx(1.0)
    out = tmp_path / "rect.csv"
    assert main(["sweep", str(spec), "--out", str(out), "--jobs", "1", "--quiet"]) == 0
    row = pd.read_csv(out).iloc[0]
    assert row["shape"] == "rectangle" and row["status"] == "complete"
    assert math.isnan(row["free_surface"])


def test_bad_sheet_keys_are_errors():
    with pytest.raises(ValueError, match="shape"):
        parse_sweep_spec(tomllib.loads(
            SPEC.replace("free_surface = [0.6, 3.0]", 'shape = "hexagon"'))).cases()
    with pytest.raises(ValueError, match="free_surface"):
        parse_sweep_spec(tomllib.loads(SPEC.replace("[0.6, 3.0]", "[-1.0]"))).cases()
