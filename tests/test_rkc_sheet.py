"""Integrators on the real sheet model (small meshes, short runs).

E_V = 47, Ca = 0.01 (the paper's stiff in-plane elasticity); n_rings = 4
(81 nodes) so that the dense finite-difference Jacobian and long step
sequences stay cheap.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.initial import initial_shape
from sim.integrators import make_integrator
from sim.mesh import disk_mesh
from sim.model import SheetModel
from sim.observables import observables
from sim.params import SheetParams, SimConfig
from sim.rkc import RKC, rkc_beta
from sim.stability import InstabilityError, estimate_spectral_radius, finite_difference_jacobian

PARAMS = SheetParams(ev=47.0, ca=0.01)
T_SHORT = 1.0


@pytest.fixture(scope="module")
def sheet():
    mesh = disk_mesh(4)
    model = SheetModel(mesh, PARAMS)
    y0 = initial_shape(mesh, "c-shape", 0.2)
    return mesh, model, y0


@pytest.fixture(scope="module")
def dense_rho(sheet):
    """Spectral radius and eigenvalues of the finite-difference Jacobian at y0."""
    _, model, y0 = sheet
    jac = finite_difference_jacobian(model.rhs, 0.0, y0, step=1e-6)
    ev = np.linalg.eigvals(jac)
    return float(np.max(np.abs(ev))), ev


def run_fixed(integ, model, y0, t_end, n_steps):
    dt = t_end / n_steps
    t, y = 0.0, y0.copy()
    for _ in range(n_steps):
        y, t, _ = integ.advance(model.rhs, t, y, dt)
    return y


@pytest.fixture(scope="module")
def reference(sheet):
    _, model, y0 = sheet
    return run_fixed(make_integrator("heun"), model, y0, T_SHORT, 16000)


def test_spectrum_is_real_negative_and_power_iteration_finds_its_radius(sheet, dense_rho):
    _, model, y0 = sheet
    rho, ev = dense_rho
    top = ev[np.argmax(np.abs(ev))]
    assert top.real < 0 and abs(top.imag) < 1e-6 * rho    # stiff mode: real, decaying
    assert ev.real.max() < 1e-3 * rho                       # nothing stiff grows
    quick = estimate_spectral_radius(model.rhs, 0.0, y0)    # RKC's default settings
    assert 0.85 * rho < quick.raw <= rho * (1 + 1e-3)
    assert 1.2 * quick.raw >= rho                           # the safety factor covers it
    tight = estimate_spectral_radius(model.rhs, 0.0, y0, rtol=1e-5, max_iter=2000)
    assert tight.raw == pytest.approx(rho, rel=0.01)


def test_convergence_orders_on_sheet(sheet, dense_rho, reference):
    _, model, y0 = sheet
    rho, _ = dense_rho
    n0 = math.ceil(T_SHORT / (0.9 * 2.0 / rho))              # Euler/Heun stable from here
    steps = [n0, 2 * n0, 4 * n0]
    for name, expected in (("euler", 1), ("heun", 2)):
        errs = [np.abs(run_fixed(make_integrator(name), model, y0, T_SHORT, n)
                       - reference).max() for n in steps]
        slope = np.polyfit(np.log([T_SHORT / n for n in steps]), np.log(errs), 1)[0]
        assert slope == pytest.approx(expected, abs=0.3), name
    # RKC with a fixed stage count (covering the largest step) over steps far beyond
    # Euler's limit: dt * rho from ~30 down to ~4
    steps = [40, 80, 160, 320]
    s = next(k for k in range(2, 200) if rkc_beta(k, 10.0) >= 1.3 * rho * T_SHORT / steps[0])
    errs = [np.abs(run_fixed(RKC(min_stages=s), model, y0, T_SHORT, n) - reference).max()
            for n in steps]
    slope = np.polyfit(np.log([T_SHORT / n for n in steps]), np.log(errs), 1)[0]
    assert slope == pytest.approx(2, abs=0.3)


def test_euler_limit_on_sheet_and_guard(sheet, dense_rho):
    mesh, model, y0 = sheet
    rho, _ = dense_rho
    dt_crit = 2.0 / rho
    # just below: 3000 steps (~5 strain units), guard on, stays a sane sheet
    y = run_fixed(make_integrator("euler"), model, y0, 3000 * 0.95 * dt_crit, 3000)
    assert np.isfinite(y).all() and np.ptp(y[:, 2]) < 1.0
    assert observables(y, mesh)["area_ratio"] == pytest.approx(1.0, abs=0.02)
    # just above, and far above: the guard stops it, naming the cause and a safe step,
    # while the sheet is still a sheet (its in-plane span is still ~2 a)
    for factor in (1.05, 2.0):
        integ = make_integrator("euler")
        t, y = 0.0, y0.copy()
        with pytest.raises(InstabilityError) as info:
            for _ in range(3000):
                y, t, _ = integ.advance(model.rhs, t, y, factor * dt_crit)
        exc = info.value
        assert "stability limit" in exc.cause
        assert 0.8 * dt_crit < exc.safe_dt < dt_crit
        assert np.ptp(y[:, 0]) < 2.5
    # and without the guard it really blows up
    integ = make_integrator("euler", guard=False)
    t, y, dt = 0.0, y0.copy(), 1.05 * dt_crit
    with np.errstate(all="ignore"):
        for _ in range(3000):
            y, t, _ = integ.advance(model.rhs, t, y, dt)
            if not np.isfinite(y).all() or np.ptp(y[:, 2]) > 10:
                break
    assert not np.isfinite(y).all() or np.ptp(y[:, 2]) > 10


def test_rkc_stable_at_100x_euler_limit_on_sheet(sheet, dense_rho):
    mesh, model, y0 = sheet
    rho, _ = dense_rho
    dt = 100 * 2.0 / rho
    n = 12
    y = run_fixed(RKC(), model, y0, n * dt, n)
    ref = run_fixed(make_integrator("heun"), model, y0, n * dt, round(n * dt / (0.5 / rho)))
    o, o_ref = observables(y, mesh), observables(ref, mesh)
    assert np.isfinite(y).all()
    assert np.abs(y - ref).max() < 0.02
    assert o["delta_z"] == pytest.approx(o_ref["delta_z"], rel=0.05)


def test_adaptive_rkc_on_sheet_meets_tolerance(sheet, reference):
    _, model, y0 = sheet
    errs = []
    for tol in (1e-3, 1e-4, 1e-5):
        integ = make_integrator("rkc", rtol=tol, atol=tol)
        t, y, dt = 0.0, y0.copy(), 1e-3
        while t < T_SHORT - 1e-12:
            y, t, dt = integ.advance(model.rhs, t, y, min(dt, T_SHORT - t))
        errs.append(np.abs(y - reference).max())
        assert integ.summary()["error_estimate_max"] <= 1.0
    assert errs[0] > errs[1] > errs[2]
    assert all(e < 5 * tol for e, tol in zip(errs, (1e-3, 1e-4, 1e-5)))


@pytest.mark.slow
def test_same_physics_rkc_tol_1e4_matches_euler_6e5():
    """20 strain units, E_V = 47, Ca = 0.01, n_rings = 12, C-shape (the issue's check)."""
    from sim.run import MemoryWriter, run_simulation

    out = {}
    for name, dt, tol in (("euler", 6e-5, None), ("rkc", 1e-3, 1e-4)):
        w = MemoryWriter()
        cfg = SimConfig(n_rings=12, t_end=20.0, dt=dt, integrator=name, tol=tol,
                        perturbation="c-shape", amplitude=1e-4, save_every=0.25)
        run_simulation(PARAMS, cfg, writer=w)
        out[name] = w.arrays()
    t_e, _, obs_e = out["euler"]
    t_r, _, obs_r = out["rkc"]
    np.testing.assert_allclose(t_e, t_r, atol=1e-9)
    for key in ("delta_z", "kappa_y"):
        rng = np.ptp(obs_e[key])
        assert np.abs(obs_r[key] - obs_e[key]).max() <= 0.01 * rng, key


@pytest.mark.slow
def test_default_settings_within_one_percent_over_flapping():
    """SimConfig's defaults (RKC, tol 7.5e-5, damping 2) against a tight RKC reference (tol 1e-7).

    The paper's mesh (n_rings 12), E_V = 47, Ca = 0.01, a C-shape of 0.1 a that flaps
    from the start (kappa_y changes sign): Delta z and kappa_y within 1 % of their
    range over 20 strain units (issue 11's criterion for the default).
    """
    from sim.run import MemoryWriter, run_simulation

    cfg = SimConfig(n_rings=12, t_end=20.0, perturbation="c-shape", amplitude=0.1)
    assert cfg.integrator == "rkc" and cfg.tol == 7.5e-5 and cfg.damping == 2.0
    out = {}
    ref_cfg = SimConfig(**{**cfg.as_dict(), "tol": 1e-7, "damping": None})
    for name, c in (("default", cfg), ("reference", ref_cfg)):
        w = MemoryWriter()
        run_simulation(PARAMS, c, writer=w)
        out[name] = w.arrays()
    t_d, _, obs_d = out["default"]
    t_r, _, obs_r = out["reference"]
    np.testing.assert_allclose(t_d, t_r, atol=1e-9)
    assert obs_r["kappa_y"].min() < 0 < obs_r["kappa_y"].max()  # it flaps
    for key in ("delta_z", "kappa_y"):
        err = np.abs(obs_d[key] - obs_r[key]).max() / np.ptp(obs_r[key])
        print(f"{key}: error {err:.2e} of the range")
        assert err <= 0.01, key
