"""The tumbling rectangle: Jeffery orbits of a rigid sheet, and buckling above E_V^c."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from sim.mesh import sheet_mesh
from sim.orientation import orient
from sim.params import SheetParams, SimConfig
from sim.run import MemoryWriter, run_simulation
from sim.tumbling import (
    centreline_curvature,
    equivalent_aspect_ratio,
    half_turn_time,
    jeffery_period,
    jeffery_rate,
    long_axis_angle,
    rate_at,
)

#: the experiments' curvature resolution (paper, supplemental Fig.): a kappa ~ 0.02
RESOLUTION = 0.02


def _tumble(ev, orientation, *, t_end, perturbation="c-shape-x", amplitude=1e-3, n_rings=6,
            save_every=0.1):
    mesh = sheet_mesh("rectangle", n_rings, 2.0)
    cfg = SimConfig(n_rings=n_rings, t_end=t_end, dt=1e-3, integrator="rkc", tol=1e-3,
                    perturbation=perturbation, amplitude=amplitude, shape="rectangle",
                    orientation=orientation, save_every=save_every)
    w = MemoryWriter()
    run_simulation(SheetParams(ev=ev, ca=0.01), cfg, writer=w)
    t, pts, _ = w.arrays()
    phi = np.unwrap([long_axis_angle(p, mesh) for p in pts])
    kappa = np.array([np.abs(centreline_curvature(p, mesh)).max() for p in pts])
    return t, phi, kappa


def test_jeffery_period_formula():
    """2 pi (r + 1/r) is the time for Jeffery's rate to turn the angle once round."""
    for r in (0.3, 1.0, 1.745, 5.0):
        t, _ = quad(lambda p, r=r: -1.0 / jeffery_rate(p, r), 0.0, 2 * math.pi, limit=200)
        assert t == pytest.approx(jeffery_period(r), rel=1e-10)
    assert equivalent_aspect_ratio(-0.2, -0.8) == pytest.approx(2.0)


@pytest.mark.parametrize("angles", [(0, 0, 0), (90, 0, -10), (20, -35, 70)])
def test_centreline_curvature_of_a_cylinder(angles):
    """A centre line bent on a cylinder of radius R about the width axis has
    kappa = 1/R (to O(h^2)) in any orientation; flat gives exactly 0."""
    mesh = sheet_mesh("rectangle", 8, 2.0)
    flat = orient(mesh.points, angles)
    assert np.abs(centreline_curvature(flat, mesh)).max() < 1e-12
    errs = []
    for n_rings in (8, 16):
        mesh = sheet_mesh("rectangle", n_rings, 2.0)
        R, x = 1.5, mesh.points[:, 0]
        bent = mesh.points.copy()
        bent[:, 0], bent[:, 2] = R * np.sin(x / R), R * (1 - np.cos(x / R))
        k = centreline_curvature(orient(bent, angles), mesh)
        errs.append(np.abs(np.abs(k) - 1 / R).max() * R)
    assert errs[0] < 0.02 and errs[1] < errs[0] / 3   # second order


def test_rigid_sheet_with_vorticity_in_its_plane_follows_the_thin_jeffery_orbit():
    """The paper's start (long edge at -10 deg in the flow-gradient plane, width along
    the vorticity): a stiff sheet (E_V = 0.1) of zero thickness is Jeffery's r -> inf
    limit, cot phi = cot phi0 + t (within 0.005 over the 12-strain half turn), one half
    turn through the compressional quadrant;
    and it stays flat: kappa_max below the experiments' resolution (the initial C of
    a kappa = 0.002 decays)."""
    t, phi, kappa = _tumble(0.1, (90, 0, -10), t_end=12.0)
    assert phi[0] == pytest.approx(math.radians(-10), abs=1e-12)
    sel = np.abs(np.sin(phi)) > 0.1      # cot is ill-conditioned near the flow direction
    pred = 1 / np.tan(phi[0]) + t[sel]
    # measured: 9e-4 over 12 strain units (ca = 0.01 in-plane stretching, tol 1e-3)
    np.testing.assert_allclose(1 / np.tan(phi[sel]), pred, rtol=0, atol=0.005)
    assert phi[-1] < math.radians(-165)  # the half turn is done
    assert kappa.max() <= 0.0021 and kappa[-1] < 1e-4 and kappa.max() < RESOLUTION


def test_rigid_sheet_in_the_shear_plane_tumbles_with_jeffery_period():
    """Normal along the vorticity, the rectangle turns in its plane periodically. Its
    equivalent aspect ratio r_e comes from the simulation's own turning rates with the
    long axis along (phi = 0) and across (phi = -90 deg) the flow; Jeffery's law then
    predicts the measured half period within 0.5 %, the rate at -45 deg (-1/2 for any
    r) and the sum of the two rates (-1)."""
    t, phi, kappa = _tumble(0.1, (0, 0, 30), t_end=12.0, perturbation="flat", amplitude=0.0)
    w0, w90, w45 = (rate_at(t, phi, a) for a in (0.0, -math.pi / 2, -math.pi / 4))
    r_e = equivalent_aspect_ratio(w0, w90)
    assert 1.3 < r_e < 2.0               # a 2:1 rectangle; a 2:1 ellipse has exactly 2
    assert w0 + w90 == pytest.approx(-1.0, abs=0.005)
    assert w45 == pytest.approx(-0.5, abs=0.005)
    measured = 2 * half_turn_time(t, phi, 0.0)
    assert measured == pytest.approx(jeffery_period(r_e), rel=0.005)
    assert kappa.max() < 1e-12           # exactly in-plane


def test_rectangle_buckles_well_above_the_threshold():
    """E_V = 10 (the paper: E_V^c ~ 1): the same start bends far beyond the resolution
    while passing the compressional quadrant."""
    _, phi, kappa = _tumble(10.0, (90, 0, -10), t_end=7.0)
    k = int(np.argmax(kappa))
    assert kappa[k] > 10 * RESOLUTION
    assert math.radians(-135) < phi[k] < math.radians(-45)


def test_below_the_threshold_the_response_is_linear_in_the_imperfection():
    """At E_V = 1 the compressional passage amplifies the initial C linearly: ten times
    the imperfection gives ten times kappa_max (the reason a threshold read at a fixed
    resolution depends on the sheet's imperfection)."""
    k_small = _tumble(1.0, (90, 0, -10), t_end=7.0, amplitude=1e-4)[2].max()
    k_big = _tumble(1.0, (90, 0, -10), t_end=7.0, amplitude=1e-3)[2].max()
    assert k_big / k_small == pytest.approx(10.0, rel=0.01)
    assert k_big > 1.5 * 2e-3          # it does grow (from a kappa0 = 0.002), but stays
    assert k_big < RESOLUTION          # below the resolution
