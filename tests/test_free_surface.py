"""A flat free surface above the sheet, by image Stokeslets."""

import numpy as np
import pytest

from sim.hydro import StokesletEvaluator, free_surface_velocity_at, stokeslet_velocity
from sim.params import SheetParams, SimConfig
from sim.run import MemoryWriter, run_simulation

EPS = 0.05


def _sources(rng, n=20, h=1.0):
    src = rng.normal(size=(n, 3)) * 0.3
    src[:, 2] = h - 0.2 - np.abs(src[:, 2])
    return src, rng.normal(size=(n, 3))


def test_no_penetration_and_no_shear_stress_on_the_surface(rng):
    """Mirror symmetry: w = 0 on z = h, and u_t is even in (z - h), exactly."""
    h = 1.0
    src, f = _sources(rng, h=h)
    xy = rng.uniform(-1, 1, size=(30, 2))
    on = np.column_stack([xy, np.full(30, h)])
    u_on = free_surface_velocity_at(on, src, f, EPS, h)
    scale = np.abs(u_on).max()
    assert np.abs(u_on[:, 2]).max() < 1e-14 * scale
    d = 1e-3
    up = free_surface_velocity_at(on + [0, 0, d], src, f, EPS, h)
    down = free_surface_velocity_at(on - [0, 0, d], src, f, EPS, h)
    np.testing.assert_allclose(up[:, :2], down[:, :2], rtol=0, atol=1e-13 * scale)
    np.testing.assert_allclose(up[:, 2], -down[:, 2], rtol=0, atol=1e-13 * scale)


@pytest.mark.parametrize("precision", ["float64", "float32"])
def test_evaluator_with_surface_equals_the_target_form(precision, rng):
    h = 0.7
    src, f = _sources(rng, 40, h)
    ev = StokesletEvaluator(len(src), EPS, precision=precision, free_surface_z=h)
    got = ev(src, f, np.empty_like(src))
    want = free_surface_velocity_at(src, src, f, EPS, h)
    tol = 1e-12 if precision == "float64" else 1e-5
    np.testing.assert_allclose(got, want, rtol=0, atol=tol * np.abs(want).max())


def test_image_of_a_force_free_sheet_decays_as_inverse_square_distance(rng):
    """Net-force-free forces: the image field is a stresslet's, ~ h^-2."""
    src, f = _sources(rng, 30, h=0.0)
    src[:, 2] = 0.0
    f -= f.mean(axis=0)
    free = stokeslet_velocity(src, f, EPS)
    hs = np.array([4.0, 8.0, 16.0, 32.0])
    diff = [np.abs(free_surface_velocity_at(src, src, f, EPS, h) - free).max() for h in hs]
    slope = np.polyfit(np.log(hs), np.log(diff), 1)[0]
    assert slope == pytest.approx(-2.0, abs=0.1)


def _flat_run(h):
    w = MemoryWriter()
    cfg = SimConfig(n_rings=4, t_end=3.0, dt=1e-3, integrator="rkc", tol=1e-5,
                    perturbation="flat", save_every=0.5, free_surface=h)
    run_simulation(SheetParams(ev=47.0, ca=0.01), cfg, writer=w)
    return w.arrays()[2]


def test_a_free_surface_breaks_the_up_down_symmetry_of_a_flat_disk():
    """In free space a flat disk stays flat exactly; under a surface it bends into
    a C with its rim away from the surface (kappa_y < 0: the paper's experiments,
    filmed below a free surface, flap more towards negative kappa), the less the
    farther the surface."""
    near, far = _flat_run(0.5), _flat_run(2.0)
    assert near["delta_z"][-1] > 1e-6
    assert far["delta_z"][-1] < 0.5 * near["delta_z"][-1]
    assert (near["kappa_y"][1:] < 0).all() and (far["kappa_y"][1:] < 0).all()


def test_sheet_must_start_below_the_surface():
    cfg = SimConfig(n_rings=3, t_end=1.0, perturbation="c-shape", amplitude=0.2,
                    free_surface=0.1)
    with pytest.raises(ValueError, match="free surface"):
        run_simulation(SheetParams(ev=5.0, ca=0.01), cfg)
