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
