"""Floquet analysis of a linear time-periodic system ``dz/dt = J(t) z``.

The period map (monodromy) ``Phi(t0 + tau, t0)`` is built by the exponential
midpoint rule: ``tau`` is cut into ``K`` equal steps and step ``k`` is
``expm(J(t_k + dt/2) dt)``. The rule is exact for a constant ``J`` and second
order in ``dt`` otherwise, with no stability limit, so a stiff ``J`` (the
sheet's bending modes, eigenvalues ~ -1e3) costs nothing extra.

:class:`PeriodMap` turns the step matrices into a
:class:`scipy.sparse.linalg.LinearOperator` (matrix-free: ``K`` dense
matrix-vector products per application), optionally followed by a node
relabelling ``z -> z[inverse]`` (symmetry-reduced maps: see
:mod:`sim.rolling`) and with a subspace (the neutral rigid-body modes)
projected out: ``Q A Q`` with ``Q = I - V V^T``. If ``V`` spans an invariant
subspace of ``A``, the spectrum of ``Q A Q`` is that of ``A`` with the
multipliers of ``V`` replaced by zeros.

:func:`leading_multipliers` runs ARPACK's implicitly restarted Arnoldi
(``scipy.sparse.linalg.eigs``) on it; the growth rate of a multiplier ``mu``
of the map over ``tau`` is ``sigma = ln|mu| / tau``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from scipy.sparse.linalg import LinearOperator, eigs

__all__ = [
    "FloquetResult",
    "PeriodMap",
    "exponential_midpoint_steps",
    "growth_rate",
    "leading_multipliers",
]


def exponential_midpoint_steps(jacobian: Callable[[float], np.ndarray], t0: float, tau: float,
                               n_steps: int) -> list[np.ndarray]:
    """Step propagators ``expm(J(t_k + dt/2) dt)`` over ``[t0, t0 + tau]``.

    Parameters
    ----------
    jacobian : callable
        ``jacobian(t) -> (n, n)`` array, the system matrix at time ``t``.
    t0, tau : float
        Start and length of the interval (tau > 0).
    n_steps : int
        Number of equal steps ``K`` (>= 1).

    Returns
    -------
    list of ``K`` (n, n) float or complex arrays, in time order; the period
    map is ``E[K-1] @ ... @ E[0]``.
    """
    if not (tau > 0 and np.isfinite(tau)):
        raise ValueError(f"tau must be finite and > 0, got {tau!r}")
    if int(n_steps) != n_steps or n_steps < 1:
        raise ValueError(f"n_steps must be an integer >= 1, got {n_steps!r}")
    dt = tau / n_steps
    return [scipy.linalg.expm(np.asarray(jacobian(t0 + (k + 0.5) * dt)) * dt)
            for k in range(int(n_steps))]


class PeriodMap:
    """A period map ``v -> P^{-1} E[K-1] ... E[0] v`` with an optional projection.

    Parameters
    ----------
    steps : sequence of (n, n) arrays
        Step propagators in time order (e.g. from :func:`exponential_midpoint_steps`).
    tau : float
        Time the map spans (sets the growth rates).
    relabel : (n,) int array, optional
        Node relabelling applied after the steps: ``out[relabel[i]] = w[i]``
        (``None``: identity).
    project_out : (n, p) array, optional
        Columns spanning a subspace to project out (orthonormalised here).

    Attributes
    ----------
    n_matvec : int
        Applications so far (one each is ``K`` matrix-vector products).
    """

    def __init__(self, steps: Sequence[np.ndarray], tau: float, *,
                 relabel: np.ndarray | None = None, project_out: np.ndarray | None = None):
        if len(steps) == 0:
            raise ValueError("a period map needs at least one step")
        n = steps[0].shape[0]
        for e in steps:
            if e.shape != (n, n):
                raise ValueError(f"every step must be ({n}, {n}), got {e.shape}")
        self.steps = list(steps)
        self.n = n
        self.tau = float(tau)
        if relabel is not None:
            relabel = np.asarray(relabel, dtype=np.int64)
            if relabel.shape != (n,) or not np.array_equal(np.sort(relabel), np.arange(n)):
                raise ValueError("relabel must be a permutation of range(n)")
        self.relabel = relabel
        self.basis = None
        if project_out is not None:
            v = np.asarray(project_out, dtype=np.float64).reshape(n, -1)
            self.basis = np.linalg.qr(v)[0]
        self.n_matvec = 0

    def _project(self, v: np.ndarray) -> np.ndarray:
        if self.basis is None:
            return v
        return v - self.basis @ (self.basis.T @ v)

    def apply(self, v: np.ndarray, *, project: bool = True) -> np.ndarray:
        """The map applied to ``v`` ((n,) or (n, m)), projected if ``project``."""
        w = np.asarray(v)
        if project:
            w = self._project(w)
        for e in self.steps:
            w = e @ w
        if self.relabel is not None:
            out = np.empty_like(w)
            out[self.relabel] = w
            w = out
        if project:
            w = self._project(w)
        self.n_matvec += 1 if w.ndim == 1 else w.shape[1]
        return w

    def matrix(self, *, project: bool = True) -> np.ndarray:
        """The dense (n, n) map (tests and small systems)."""
        return self.apply(np.eye(self.n), project=project)

    def linear_operator(self, *, project: bool = True) -> LinearOperator:
        """The map as a :class:`scipy.sparse.linalg.LinearOperator`."""
        dtype = np.result_type(*[e.dtype for e in self.steps], np.float64)
        return LinearOperator((self.n, self.n), matvec=lambda v: self.apply(v, project=project),
                              dtype=dtype)


@dataclass(frozen=True)
class FloquetResult:
    """Leading multipliers of a period map, largest modulus first.

    Attributes
    ----------
    multipliers : (k,) complex
        Eigenvalues ``mu`` of the map.
    growth_rates : (k,) float
        ``ln|mu| / tau`` (1/time).
    vectors : (n, k) complex
        Eigenvectors (unit norm).
    tau : float
        Time the map spans.
    n_matvec : int
        Map applications the Arnoldi iteration used.
    """

    multipliers: np.ndarray
    growth_rates: np.ndarray
    vectors: np.ndarray
    tau: float
    n_matvec: int


def growth_rate(mu, tau: float) -> np.ndarray:
    """``ln|mu| / tau``, with ``-inf`` for ``mu = 0``."""
    with np.errstate(divide="ignore"):
        return np.log(np.abs(np.asarray(mu))) / tau


def leading_multipliers(pmap: PeriodMap, k: int = 6, *, tol: float = 1e-10,
                        project: bool = True, seed: int = 0) -> FloquetResult:
    """The ``k`` largest-modulus multipliers of ``pmap`` by ARPACK (``eigs``).

    Parameters
    ----------
    pmap : PeriodMap
    k : int
        Number of multipliers (``k < n - 1``; falls back to a dense
        eigendecomposition when ``n`` is too small for ARPACK).
    tol : float
        ARPACK's relative accuracy of the Ritz values.
    project : bool
        Project out ``pmap``'s subspace.
    seed : int
        Seed of the start vector (recorded so a run is reproducible).
    """
    n0 = pmap.n_matvec
    if k >= pmap.n - 1:
        mu, vec = np.linalg.eig(pmap.matrix(project=project))
    else:
        v0 = np.random.default_rng(seed).standard_normal(pmap.n)
        mu, vec = eigs(pmap.linear_operator(project=project), k=k, which="LM", tol=tol, v0=v0,
                       ncv=min(pmap.n, max(2 * k + 1, 20)))
    order = np.argsort(-np.abs(mu), kind="stable")[:k]
    mu, vec = mu[order], vec[:, order]
    return FloquetResult(multipliers=np.asarray(mu, dtype=complex),
                         growth_rates=growth_rate(mu, pmap.tau),
                         vectors=np.asarray(vec, dtype=complex), tau=pmap.tau,
                         n_matvec=pmap.n_matvec - n0)
