"""Integrators on model problems with known answers.

The stiff model problem is a discretized heat equation (60 interior nodes,
spectral radius ~1.5e4, real negative spectrum like the sheet's ``-M K``)
plus a smooth nonlinear reaction and a forcing; the reference solution comes
from scipy's Radau at tight tolerance.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from sim.integrators import INTEGRATORS, make_integrator
from sim.rkc import (
    RKC,
    error_norms,
    error_norms_numpy,
    rkc_beta,
    rkc_beta_table,
    rkc_coefficients,
    stage_update,
    stage_update_numpy,
)
from sim.stability import (
    GrowthMonitor,
    InstabilityError,
    estimate_spectral_radius,
    finite_difference_jacobian,
    spectral_radius,
)

N = 60
HX = 1.0 / (N + 1)
X = np.arange(1, N + 1) * HX
LAP = (np.diag(-2.0 * np.ones(N)) + np.diag(np.ones(N - 1), 1)
       + np.diag(np.ones(N - 1), -1)) / HX**2
RHO_LAP = float(np.max(np.abs(np.linalg.eigvalsh(LAP))))
T_END = 0.2
Y0 = np.sin(np.pi * X)


def heat_rhs(t, y, out):
    np.matmul(LAP, y, out=out)
    out += 0.5 * np.sin(y) + math.cos(t) * X * (1 - X)
    return out


def heat_jac(t, y):
    return LAP + np.diag(0.5 * np.cos(y))


@pytest.fixture(scope="module")
def reference():
    sol = solve_ivp(lambda t, y: heat_rhs(t, y, np.empty_like(y)), (0, T_END), Y0,
                    method="Radau", rtol=1e-12, atol=1e-13, jac=heat_jac)
    return sol.y[:, -1]


def integrate(integ, rhs, y0, t_end, dt):
    """Fixed-step integration to exactly ``t_end`` (``t_end / dt`` integer)."""
    n = round(t_end / dt)
    assert abs(n * dt - t_end) < 1e-12
    t, y = 0.0, y0.copy()
    for _ in range(n):
        y, t, _ = integ.advance(rhs, t, y, dt)
    return y


def integrate_adaptive(integ, rhs, y0, t_end, dt0):
    t, y, dt = 0.0, y0.copy(), dt0
    while t < t_end - 1e-14:
        y, t, dt = integ.advance(rhs, t, y, min(dt, t_end - t))
    return y


def fitted_order(dts, errs):
    return float(np.polyfit(np.log(dts), np.log(errs), 1)[0])


# ------------------------------------------------------------ convergence orders
@pytest.mark.parametrize("name, expected, steps", [
    ("euler", 1, [1600, 3200, 6400]),           # dt * rho = 1.86 ... 0.46 (stable)
    ("heun", 2, [1600, 3200, 6400]),
    ("rkc", 2, [10, 20, 40, 80]),               # dt * rho = 300 ... 37: stiff regime
])
def test_convergence_order_on_stiff_heat_equation(name, expected, steps, reference):
    dts = [T_END / n for n in steps]
    errs = [np.max(np.abs(integrate(make_integrator(name), heat_rhs, Y0, T_END, dt)
                          - reference)) for dt in dts]
    assert fitted_order(dts, errs) == pytest.approx(expected, abs=0.3)


def test_rkc_textbook_damping_also_second_order(reference):
    dts = [T_END / n for n in (10, 20, 40, 80)]
    errs = [np.max(np.abs(integrate(RKC(damping=2 / 13), heat_rhs, Y0, T_END, dt)
                          - reference)) for dt in dts]
    assert fitted_order(dts, errs) == pytest.approx(2, abs=0.3)


def test_rkc_second_order_on_nonautonomous_scalar():
    # y' = -y + cos(t) (non-stiff, exact solution): stage times enter through c_j
    exact = lambda t: 0.5 * (np.cos(t) + np.sin(t)) + 0.5 * np.exp(-t)

    def rhs(t, y, out):
        out[...] = -y + np.cos(t)
        return out
    dts = [0.2, 0.1, 0.05, 0.025]
    errs = [abs(integrate(RKC(), rhs, np.array([1.0]), 2.0, dt)[0] - exact(2.0)) for dt in dts]
    assert fitted_order(dts, errs) == pytest.approx(2, abs=0.3)


@pytest.mark.parametrize("error_per, slope", [("unit_time", 1.0), ("step", 2 / 3)])
def test_adaptive_rkc_error_follows_tolerance(error_per, slope, reference):
    tols = [1e-3, 1e-4, 1e-5, 1e-6]
    errs, costs = [], []
    for tol in tols:
        integ = make_integrator("rkc", rtol=tol, atol=tol, error_per=error_per)
        y = integrate_adaptive(integ, heat_rhs, Y0, T_END, 1e-4)
        errs.append(np.max(np.abs(y - reference)))
        costs.append(integ.stats.n_rhs)
        s = integ.summary()
        assert s["error_estimate_max"] <= 1.0 and s["n_rhs"] == integ.stats.n_rhs
    # error per unit time: global error ~ tol (tolerance proportionality);
    # error per step of a 2nd-order method: global error ~ tol**(2/3)
    assert fitted_order(tols, errs) == pytest.approx(slope, abs=0.2)
    assert all(e < 10 * tol for e, tol in zip(errs, tols))
    assert costs == sorted(costs)


# ------------------------------------------------------------ stability
def test_power_iteration_recovers_known_spectral_radius():
    rng = np.random.default_rng(3)
    q, _ = np.linalg.qr(rng.standard_normal((40, 40)))
    lam = -np.concatenate([[1000.0], np.linspace(0.0, 700.0, 39)])
    a = (q * lam) @ q.T

    def rhs(t, y, out):
        np.matmul(a, y, out=out)
        out += 0.1 * y**2  # smooth nonlinearity, zero Jacobian at y = 0
        return out
    est = estimate_spectral_radius(rhs, 0.0, np.zeros(40), rtol=1e-4, max_iter=200)
    assert est.converged
    assert est.raw == pytest.approx(1000.0, rel=1e-3)
    # the returned direction is the dominant eigenvector
    assert abs(q[:, 0] @ est.vector) == pytest.approx(1.0, abs=1e-3)


def test_power_iteration_on_heat_equation_matches_dense_jacobian():
    jac = finite_difference_jacobian(heat_rhs, 0.0, Y0)
    np.testing.assert_allclose(jac, heat_jac(0.0, Y0), atol=1e-4 * RHO_LAP)
    rho_true = np.max(np.abs(np.linalg.eigvals(heat_jac(0.0, Y0))))
    est = estimate_spectral_radius(heat_rhs, 0.0, Y0, rtol=1e-4, max_iter=400)
    assert est.raw <= rho_true * (1 + 1e-6)      # a Rayleigh-type lower bound
    assert est.raw == pytest.approx(rho_true, rel=0.03)
    # the default (rtol 1%) estimate times RKC's safety factor covers the true value
    assert spectral_radius(heat_rhs, 0.0, Y0, safety=1.2) >= rho_true


def run_fixed(name, dt, n_steps, guard=True):
    integ = make_integrator(name, guard=guard) if name != "rkc" else RKC()
    t, y = 0.0, Y0.copy()
    for _ in range(n_steps):
        y, t, _ = integ.advance(heat_rhs, t, y, dt)
        if not np.isfinite(y).all() or np.abs(y).max() > 1e6:
            break
    return y


@pytest.fixture(scope="module")
def euler_limit():
    """Predicted forward-Euler critical step 2/rho from the power-iteration estimate."""
    rho = estimate_spectral_radius(heat_rhs, 0.0, Y0, rtol=1e-5, max_iter=2000).raw
    return 2.0 / rho


@pytest.mark.parametrize("name", ["euler", "heun"])
def test_bounded_just_below_and_blows_up_just_above_critical_step(name, euler_limit):
    below = run_fixed(name, 0.97 * euler_limit, 3000)  # guard on: must not raise
    assert np.isfinite(below).all() and np.abs(below).max() < 2.0
    above = run_fixed(name, 1.03 * euler_limit, 3000, guard=False)
    assert not np.isfinite(above).all() or np.abs(above).max() > 1e6


@pytest.mark.parametrize("factor", [1.03, 2.0])
@pytest.mark.parametrize("name", ["euler", "heun"])
def test_guard_reports_instability_with_cause_and_safe_step(name, factor, euler_limit):
    with pytest.raises(InstabilityError) as info:
        run_fixed(name, factor * euler_limit, 3000)
    exc = info.value
    assert isinstance(exc, RuntimeError) and "stability limit" in exc.cause
    assert 0.8 * euler_limit < exc.safe_dt < euler_limit
    assert f"{exc.safe_dt:.3g}" in str(exc)
    assert exc.t < 3000 * factor * euler_limit


def test_rkc_stable_and_accurate_at_100x_euler_limit(euler_limit, reference):
    dt = 100 * euler_limit
    n = math.ceil(T_END / dt)
    y = integrate(RKC(), heat_rhs, Y0, T_END, T_END / n)
    assert T_END / n >= 100 * euler_limit * 0.95
    assert np.max(np.abs(y - reference)) < 1e-2 * np.max(np.abs(reference))


def test_growth_monitor_quiet_on_smooth_growth():
    # a physical exponential growth (rate 1) must not trip the guard
    def rhs(t, y, out):
        out[...] = y
        return out
    integ = make_integrator("euler")
    y, t = np.ones(5), 0.0
    for _ in range(2000):
        y, t, _ = integ.advance(rhs, t, y, 1e-3)
    assert y[0] == pytest.approx((1 + 1e-3) ** 2000)


def test_guard_catches_non_finite():
    mon = GrowthMonitor(2.0, method="euler")
    with pytest.raises(InstabilityError, match="non-finite"):
        mon.check(0.0, np.ones(3), np.array([1.0, np.nan, 0.0]), 0.1)


# ------------------------------------------------------------ RKC internals
@pytest.mark.parametrize("damping", [2 / 13, 1.0, 10.0])
@pytest.mark.parametrize("s", [2, 3, 7, 25])
def test_rkc_stability_polynomial_and_order_conditions(s, damping):
    co = rkc_coefficients(s, damping)
    # R(z): the stage recursion applied to y' = z y, in exact polynomial arithmetic
    P = np.polynomial.Polynomial
    z, one = P([0.0, 1.0]), P([1.0])
    ym2, ym1 = one, one + co["mus"][1] * z
    for j in range(2, s + 1):
        yj = ((1 - co["mu"][j] - co["nu"][j]) * one + co["mu"][j] * ym1 + co["nu"][j] * ym2
              + co["mus"][j] * z * ym1 + co["gam"][j] * z * one)
        ym2, ym1 = ym1, yj
    r = ym1.coef
    # second order: R(z) = 1 + z + z^2/2 + O(z^3); the last stage sits at t + dt
    assert r[0] == pytest.approx(1.0, abs=1e-12)
    assert r[1] == pytest.approx(1.0, rel=1e-10) and r[2] == pytest.approx(0.5, rel=1e-9)
    assert co["c"][s] == pytest.approx(1.0, abs=1e-12)
    # R equals a_s + b_s T_s(w0 + w1 z) and is bounded by 1 on [-beta, 0]
    # (stage recursion evaluated on values: the monomial form cancels badly at large s)
    zs = np.linspace(-2 * co["beta"], 0.0, 801)
    vm2, vm1 = np.ones_like(zs), 1 + co["mus"][1] * zs
    for j in range(2, s + 1):
        vj = ((1 - co["mu"][j] - co["nu"][j]) + co["mu"][j] * vm1 + co["nu"][j] * vm2
              + co["mus"][j] * zs * vm1 + co["gam"][j] * zs)
        vm2, vm1 = vm1, vj
    arg = co["w0"] + co["w1"] * zs
    cheb = np.where(np.abs(arg) <= 1, np.cos(s * np.arccos(np.clip(arg, -1, 1))),
                    np.sign(arg) ** s * np.cosh(s * np.arccosh(np.maximum(np.abs(arg), 1))))
    inside = zs >= -co["beta"]
    np.testing.assert_allclose(vm1, co["a_s"] + co["b_s"] * cheb, rtol=1e-9, atol=1e-9)
    assert np.all(np.abs(vm1[inside]) <= 1 + 1e-9)
    # beta is a sharp-enough bound: at twice the interval the method is unstable
    assert abs(vm1[0]) > 1


@pytest.mark.parametrize("damping", [2 / 13, 10.0])
def test_beta_table_matches_recursion(damping):
    table = rkc_beta_table(400, damping)
    for s in (2, 3, 10, 57, 400):
        assert table[s] == pytest.approx(rkc_beta(s, damping), rel=1e-8)


def test_rkc_beta_grows_like_s_squared():
    assert rkc_beta(40, 2 / 13) / 40**2 == pytest.approx(0.653, abs=0.002)  # textbook 0.65 s^2
    assert rkc_beta(40, 10.0) < rkc_beta(40, 1.0) < rkc_beta(40, 2 / 13)


def test_stage_count_covers_stiffness():
    integ = RKC()
    for h_rho in (1.0, 50.0, 3000.0):
        s = integ.stages_for(h_rho, 1.0)
        assert rkc_beta(s, 10.0) >= h_rho > (rkc_beta(s - 1, 10.0) if s > 2 else 0)


def test_numba_kernels_match_numpy():
    rng = np.random.default_rng(1)
    a = [rng.standard_normal((17, 3)) for _ in range(6)]
    out = np.empty((17, 3))
    stage_update(out, *a[:5], 1.7, -0.6, 0.03, -0.01)
    np.testing.assert_allclose(out, stage_update_numpy(*a[:5], 1.7, -0.6, 0.03, -0.01),
                               rtol=1e-13, atol=1e-14)
    got = error_norms(a[0], a[1], a[2], a[3], 0.01, 1e-3, 1e-4)
    want = error_norms_numpy(a[0], a[1], a[2], a[3], 0.01, 1e-3, 1e-4)
    np.testing.assert_allclose(got, want, rtol=1e-12)


def test_rkc_reuses_last_evaluation_and_leaves_input_alone():
    integ = RKC(rho_every=10**6)
    y0 = Y0.copy()
    y, t, _ = integ.advance(heat_rhs, 0.0, y0, 0.01)
    np.testing.assert_array_equal(y0, Y0)
    n0 = integ.stats.n_rhs
    s = integ.stages_for(0.01, integ.rho)
    integ.advance(heat_rhs, t, y, 0.01)
    assert integ.stats.n_rhs - n0 == s   # s - 1 stages + f(y_new); f(y_n) reused


def test_rkc_rejects_bad_options_and_registry():
    assert set(INTEGRATORS) >= {"euler", "heun", "rkc"}
    with pytest.raises(ValueError, match="damping"):
        RKC(damping=0)
    with pytest.raises(ValueError, match="tolerances"):
        RKC(rtol=-1, atol=1e-3)
    with pytest.raises(ValueError, match="unknown integrator"):
        make_integrator("rk4")
    with pytest.raises(TypeError):
        make_integrator("euler", rtol=1e-3)
