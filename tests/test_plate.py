"""The dihedral bending energy as a Kirchhoff plate (sim.plate): constants, Gaussian term."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.mesh import disk_mesh, rectangle_mesh
from sim.params import SheetParams
from sim.plate import bending_hessian, gauss_area_hessian, plate_constants, poisson_correction

KB = SheetParams(ev=30.0, ca=0.01).bend_coeff


def _fields(xy):
    x, y = xy[:, 0], xy[:, 1]
    return {"saddle": x * y, "dome": 0.5 * (x * x + y * y), "cyl_x": 0.5 * x * x,
            "cyl_y": 0.5 * y * y}


def test_gauss_term_converges_to_the_integral_of_the_hessian_determinant():
    """G(w) = int det(grad grad w): -pi (saddle), +pi (dome), 0 (cylinder); first order."""
    errs = []
    for n in (6, 12, 24):
        m = disk_mesh(n)
        hg = gauss_area_hessian(m.points[:, :2], m)
        f = _fields(m.points[:, :2])
        g = {k: 0.5 * float(w @ (hg @ w)) for k, w in f.items()}
        errs.append([abs(g["saddle"] + math.pi), abs(g["dome"] - math.pi), abs(g["cyl_x"])])
        assert (hg != hg.T).nnz == 0
        # rigid tilts carry no Gaussian curvature
        for w in (np.ones(m.n_nodes), m.points[:, 0], m.points[:, 1]):
            assert abs(hg @ w).max() < 1e-12
    errs = np.array(errs)
    for col in range(3):
        slope = np.polyfit(np.log([1 / 6, 1 / 12, 1 / 24]), np.log(errs[:, col]), 1)[0]
        assert slope > 0.9


def test_dihedral_energy_is_a_plate_of_negative_poisson_ratio():
    m = disk_mesh(16)
    xy = m.points[:, :2]
    k, nu = plate_constants(xy, bending_hessian(xy, m, KB))
    assert k / KB == pytest.approx(1.055, abs=0.01)
    assert -0.27 < nu < -0.23


@pytest.mark.parametrize("nu", [0.5, 0.0, -0.5])
def test_poisson_correction_sets_the_ratio_and_keeps_the_stiffness(nu):
    m = disk_mesh(12)
    xy = m.points[:, :2]
    hb = bending_hessian(xy, m, KB)
    k0, _ = plate_constants(xy, hb)
    hc = hb + poisson_correction(xy, m, hb, nu)
    k1, nu1 = plate_constants(xy, hc)
    assert k1 == pytest.approx(k0, rel=0.02)          # a cylinder has no Gaussian curvature
    assert nu1 == pytest.approx(nu, abs=1e-9)
    # the dome, not used to set it, agrees: E = K pi (1 + nu) within the rim's discretization
    w = _fields(xy)["dome"]
    nu_dome = 0.5 * float(w @ (hc @ w)) / (k1 * math.pi) - 1.0
    assert nu_dome == pytest.approx(nu, abs=0.06)
    # still positive semi-definite on smooth fields and zero on rigid motions
    for f in _fields(xy).values():
        assert f @ (hc @ f) > 0
    assert abs(hc @ np.ones(m.n_nodes)).max() < 1e-9


def test_bad_input():
    m = disk_mesh(4)
    xy = m.points[:, :2]
    hb = bending_hessian(xy, m, KB)
    for nu in (0.6, -1.0, float("nan")):
        with pytest.raises(ValueError):
            poisson_correction(xy, m, hb, nu)
    r = rectangle_mesh()
    with pytest.raises(ValueError):
        gauss_area_hessian(r.points[:, :2], r)
