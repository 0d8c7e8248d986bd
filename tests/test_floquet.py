"""Floquet machinery (sim.floquet) on linear periodic systems with exact monodromy."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from sim.floquet import PeriodMap, exponential_midpoint_steps, leading_multipliers

S = np.array([[0.0, -1.0], [1.0, 0.0]])


def _rot(a):
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])


def _rotating_system(blocks, omegas):
    """J(t) = blockdiag(R(w t) A R(w t)^T): x = R(w t) exp((A - w S) t) x0 exactly.

    With period T = 2 pi (all w integers), the monodromy is blockdiag(expm((A - w S) T)).
    """
    def jac(t):
        out = np.zeros((2 * len(blocks), 2 * len(blocks)))
        for b, (a, w) in enumerate(zip(blocks, omegas)):
            r = _rot(w * t)
            out[2 * b:2 * b + 2, 2 * b:2 * b + 2] = r @ a @ r.T
        return out

    exact = scipy.linalg.block_diag(*[scipy.linalg.expm((a - w * S) * 2 * np.pi)
                                      for a, w in zip(blocks, omegas)])
    return jac, exact


BLOCKS = [np.array([[-0.10, 0.50], [0.00, -0.30]]), np.array([[0.05, 0.20], [-0.40, -0.02]]),
          np.array([[-0.50, 0.10], [0.30, -0.05]]), np.array([[0.02, -0.30], [0.10, -0.20]])]
OMEGAS = [1, 2, 1, 3]


def test_exponential_midpoint_is_second_order_and_exact_for_constant_jacobian():
    jac, exact = _rotating_system(BLOCKS[:1], OMEGAS[:1])
    errs = []
    for k in (50, 100, 200):
        m = PeriodMap(exponential_midpoint_steps(jac, 0.0, 2 * np.pi, k), 2 * np.pi).matrix()
        errs.append(np.abs(m - exact[:2, :2]).max())
    order = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.allclose(order, 2.0, atol=0.05)
    a = BLOCKS[1]
    steps = exponential_midpoint_steps(lambda t: a, 0.0, 3.0, 1)
    assert np.allclose(steps[0], scipy.linalg.expm(3.0 * a), rtol=1e-13, atol=1e-14)


def test_arnoldi_on_the_operator_recovers_exact_multipliers():
    jac, exact = _rotating_system(BLOCKS, OMEGAS)
    pmap = PeriodMap(exponential_midpoint_steps(jac, 0.0, 2 * np.pi, 6000), 2 * np.pi)
    res = leading_multipliers(pmap, k=4)
    want = np.linalg.eigvals(exact)
    want = want[np.argsort(-np.abs(want))][:4]
    for mu in res.multipliers:
        assert np.min(np.abs(want - mu)) < 1e-6 * np.abs(mu)
    assert np.allclose(res.growth_rates, np.log(np.abs(res.multipliers)) / (2 * np.pi))
    # the growth rates are the real parts of the eigenvalues of A - w S
    lam = np.concatenate([np.linalg.eigvals(a - w * S) for a, w in zip(BLOCKS, OMEGAS)])
    for sig in res.growth_rates:
        assert np.min(np.abs(lam.real - sig)) < 1e-6


def test_relabelling_and_projection():
    rng = np.random.default_rng(3)
    n = 7
    a = rng.standard_normal((n, n))
    perm = rng.permutation(n)
    pm = PeriodMap([a], 1.0, relabel=perm)
    v = rng.standard_normal(n)
    w = a @ v
    expect = np.empty(n)
    expect[perm] = w
    assert np.allclose(pm.apply(v), expect)
    # an invariant subspace projected out: the other eigenvalues survive, its own become 0
    q = np.linalg.qr(rng.standard_normal((n, n)))[0]
    t = np.triu(rng.standard_normal((n, n)))
    np.fill_diagonal(t, np.arange(1, n + 1, dtype=float))
    b = q @ t @ q.T  # q[:, :2] spans an invariant subspace (eigenvalues 1, 2)
    mu = np.sort(np.linalg.eigvals(PeriodMap([b], 1.0, project_out=q[:, :2]).matrix()).real)
    assert np.allclose(mu, [0, 0, 3, 4, 5, 6, 7], atol=1e-10)


def test_bad_input():
    with pytest.raises(ValueError):
        PeriodMap([], 1.0)
    with pytest.raises(ValueError):
        PeriodMap([np.eye(3)], 1.0, relabel=np.array([0, 0, 1]))
    with pytest.raises(ValueError):
        exponential_midpoint_steps(lambda t: np.eye(2), 0.0, -1.0, 4)


# ------------------------------------------------------- the rational propagator

def test_rational_approximation_is_order_5_and_l_stable():
    from sim.floquet import rational_exp_coefficients

    gamma, a = rational_exp_coefficients(5)

    def r(z):
        w = 1.0 / (1.0 - gamma * z)
        return sum(c * w ** (k + 1) for k, c in enumerate(a))

    # r(z) - e^z = O(z^6): the fitted slope of the error against |z|
    zs = np.array([0.04, 0.08, 0.16])
    err = np.abs([r(-z) - np.exp(-z) for z in zs])
    slope = np.polyfit(np.log(zs), np.log(err), 1)[0]
    assert abs(slope - 6.0) < 0.15
    assert abs(r(0.0) - 1.0) < 1e-14                       # consistency
    y = np.logspace(-3, 6, 500)
    assert np.abs(r(1j * y)).max() <= 1.0 + 1e-9         # A-stable on the imaginary axis
    assert abs(r(-1e9)) < 1e-8                            # L-stable: r(-inf) = 0
    x = -np.logspace(-3, 8, 500)
    assert np.all(np.abs(r(x)) <= 1.0)                    # damped on the negative axis


def test_rational_step_matches_expm_on_a_stiff_matrix():
    from sim.floquet import RationalStep

    rng = np.random.default_rng(1)
    n = 40
    q = np.linalg.qr(rng.standard_normal((n, n)))[0]
    lam = np.concatenate([[-0.2, 0.1], -np.logspace(0, 4, n - 2)])   # slow + stiff
    a = q @ np.diag(lam) @ q.T + 0.3 * (q[:, [0]] @ q[:, [1]].T - q[:, [1]] @ q[:, [0]].T)
    dt = 0.1
    exact = scipy.linalg.expm(a * dt)
    step = RationalStep(a, dt)
    # on the slow (invariant) subspace: the exponential to O((|lambda| dt)^6)
    slow = q[:, :2] @ rng.standard_normal((2, 3))
    assert np.abs(step @ slow - exact @ slow).max() < 1e-8 * np.abs(exact @ slow).max()
    assert np.allclose(step @ slow[:, 0], (step @ slow)[:, 0], rtol=1e-13, atol=1e-15)
    # the stiff modes are damped (r(z) ~ a_1 / (-gamma z) as z -> -inf): by > 10x per step
    # where |lambda| dt > 100, so 16 steps of a period map leave < 1e-16 of them
    stiff = q[:, lam * dt < -100]
    assert np.linalg.norm(step @ stiff, axis=0).max() < 0.1
    with pytest.raises(ValueError):
        RationalStep(np.ones((3, 4)), 0.1)
    with pytest.raises(ValueError):
        RationalStep(np.full((3, 3), np.nan), 0.1)


def test_rational_period_map_equals_the_dense_one():
    jac, exact = _rotating_system(BLOCKS, OMEGAS)
    dense = PeriodMap(exponential_midpoint_steps(jac, 0.0, 2 * np.pi, 64), 2 * np.pi).matrix()
    rat = PeriodMap(exponential_midpoint_steps(jac, 0.0, 2 * np.pi, 64, propagator="rational"),
                    2 * np.pi).matrix()
    assert np.abs(rat - dense).max() < 1e-7 * np.abs(dense).max()
    with pytest.raises(ValueError):
        exponential_midpoint_steps(jac, 0.0, 1.0, 4, propagator="pade")


def test_block_iteration_agrees_with_arnoldi():
    rng = np.random.default_rng(5)
    n = 120
    # a non-normal map with a few leading multipliers (a complex pair among them)
    q = np.linalg.qr(rng.standard_normal((n, n)))[0]
    t = np.triu(0.05 * rng.standard_normal((n, n)), 1)
    d = np.concatenate([[1.1, 0.9], 0.5 * 0.9 ** np.arange(n - 2)])
    t[np.diag_indices(n)] = d
    t[0, 1], t[1, 0] = 0.4, -0.4                                  # 1.0 +- 0.4 i
    pm = PeriodMap([q @ t @ q.T], 1.0)
    want = np.linalg.eigvals(q @ t @ q.T)
    want = want[np.argsort(-np.abs(want))][:6]
    for method in ("arpack", "block"):
        res = leading_multipliers(pm, k=6, method=method, tol=1e-10)
        assert res.converged
        for mu in want:
            assert np.min(np.abs(res.multipliers - mu)) < 1e-8
        # the vectors are eigenvectors
        a = q @ t @ q.T
        for mu, v in zip(res.multipliers, res.vectors.T):
            assert np.linalg.norm(a @ v - mu * v) < 1e-6
    with pytest.raises(ValueError):
        leading_multipliers(pm, k=6, method="lanczos")


def test_block_iteration_on_a_complex_map():
    rng = np.random.default_rng(9)
    n = 120
    q = np.linalg.qr(rng.standard_normal((n, n)) + 1j * rng.standard_normal((n, n)))[0]
    d = np.concatenate([[1.2, 1.0 + 0.5j, 0.9 - 0.3j, 0.5], 0.3 * 0.9 ** np.arange(n - 4)])
    a = q @ np.diag(d) @ q.conj().T
    res = leading_multipliers(PeriodMap([a], 1.0), k=4, method="block")
    assert res.converged
    assert np.allclose(np.sort_complex(res.multipliers), np.sort_complex(d[:4]), atol=1e-8)
    from sim.floquet import RationalStep
    with pytest.raises(ValueError):
        RationalStep(a, 0.1)
