"""Floquet analysis of a linear time-periodic system ``dz/dt = J(t) z``.

The period map (monodromy) ``Phi(t0 + tau, t0)`` is built by the exponential
midpoint rule: ``tau`` is cut into ``K`` equal steps and step ``k`` is
``exp(J(t_k + dt/2) dt)``. The rule is exact for a constant ``J`` and second
order in ``dt`` otherwise, with no stability limit, so a stiff ``J`` (the
sheet's bending modes, eigenvalues down to ~ -1e4 on fine meshes) costs
nothing extra. Two propagators give the step's exponential:

- ``"dense"``: the matrix ``expm(J dt)`` (scaling and squaring), O(n^3) with a
  large constant (a Pade approximant and ~10 squarings per step);
- ``"rational"`` (:class:`RationalStep`): its action ``r(J dt) v`` through a
  restricted-denominator rational approximation of order 5,
  ``r(z) = sum_k a_k (1 - gamma z)^-k`` (:func:`rational_exp_coefficients`):
  one LU factorization of ``I - gamma dt J`` per step and five triangular solve
  pairs per vector. ``r`` is A- and L-stable (``|r(z)| <= 1`` on the left
  half-plane, ``r(-inf) = 0``, as ``exp``), so the stiff modes are damped as
  the exact exponential damps them, and ``|r(z) - e^z| = O(z^6)`` on the slow
  ones: at ``|J dt| = 0.1`` the two steps differ by ~1e-9, far below the
  rule's own O(dt^2) error. One LU costs a fraction of ``expm``'s Pade
  approximant and squarings (docs/performance.md), and a block of vectors is
  propagated by BLAS-3 solves.

:class:`PeriodMap` chains the steps into a matrix-free operator (a
:class:`scipy.sparse.linalg.LinearOperator`), optionally followed by a node
relabelling ``z -> z[inverse]`` (symmetry-reduced maps: see
:mod:`sim.rolling`) and with a subspace (the neutral rigid-body modes)
projected out: ``Q A Q`` with ``Q = I - V V^T``. If ``V`` spans an invariant
subspace of ``A``, the spectrum of ``Q A Q`` is that of ``A`` with the
multipliers of ``V`` replaced by zeros.

:func:`leading_multipliers` finds the largest-modulus multipliers by ARPACK's
implicitly restarted Arnoldi (``scipy.sparse.linalg.eigs``, one vector per
map application) or by block subspace iteration with Rayleigh--Ritz
projection (``method="block"``, a block of vectors per application, stopped
on the Ritz pairs' residuals); the growth rate of a multiplier ``mu`` of the
map over ``tau`` is ``sigma = ln|mu| / tau``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.polynomial import laguerre
from numpy.polynomial import polynomial as npoly
from scipy.sparse.linalg import LinearOperator, eigs

__all__ = [
    "PROPAGATORS",
    "FloquetResult",
    "PeriodMap",
    "RationalStep",
    "exponential_midpoint_steps",
    "growth_rate",
    "leading_multipliers",
    "rational_exp_coefficients",
]

#: The step propagators :func:`exponential_midpoint_steps` offers.
PROPAGATORS = ("dense", "rational")

#: Order of the rational approximation of :class:`RationalStep`.
RATIONAL_ORDER = 5


@functools.lru_cache(maxsize=8)
def rational_exp_coefficients(order: int = RATIONAL_ORDER) -> tuple[float, np.ndarray]:
    """``(gamma, a)`` of the A- and L-stable approximation ``exp(z) ~ sum_k a_k (1 - gamma z)^-k``.

    The restricted-denominator (Norsett) approximation of order ``q = order``:
    ``r(z) = P(z) / (1 - gamma z)^q`` with ``P`` the Taylor polynomial of
    ``e^z (1 - gamma z)^q`` below degree ``q``; its degree-``q`` coefficient
    vanishes when ``1 / gamma`` is a root of the Laguerre polynomial ``L_q``, so
    ``r(z) - e^z = O(z^(q+1))`` and ``r(-inf) = 0``. Of the ``q`` roots, the one
    whose ``r`` is A-stable (``|r(iy)| <= 1``) with the smallest error at
    ``z = -0.1`` is taken. ``a`` has shape ``(q,)``: ``a[k-1]`` multiplies
    ``(1 - gamma z)^-k``.
    """
    q = int(order)
    if not 1 <= q <= 8:
        raise ValueError(f"order must be an integer in 1..8, got {order!r}")
    y = np.concatenate([np.logspace(-3, 5, 2001), -np.logspace(-3, 5, 2001)])
    best = None
    for x in laguerre.lagroots([0.0] * q + [1.0]):
        g = 1.0 / float(x)
        taylor = np.array([1.0 / math.factorial(j) for j in range(q + 1)])
        p = npoly.polymul(taylor, npoly.polypow([1.0, -g], q))[:q]
        a = np.zeros(q + 1)
        for j, pj in enumerate(p):  # z = (w - 1) / (gamma w), w = 1 / (1 - gamma z)
            term = npoly.polymul(npoly.polypow([-1.0, 1.0], j), [0.0] * (q - j) + [1.0])
            a[:len(term)] += pj * g ** (-j) * term
        a = a[1:]

        def r(z, g=g, a=a):
            w = 1.0 / (1.0 - g * z)
            return sum(a[k] * w ** (k + 1) for k in range(q))

        if np.abs(r(1j * y)).max() > 1.0 + 1e-9:
            continue
        err = abs(r(-0.1) - math.exp(-0.1))
        if best is None or err < best[0]:
            best = (err, g, a)
    if best is None:
        raise ValueError(f"no A-stable restricted-denominator approximation of order {q}")
    return best[1], best[2]


class RationalStep:
    """The action of ``exp(dt J)`` by the rational approximation ``r(dt J)``.

    ``r(dt J) v = sum_k a_k (I - gamma dt J)^-k v``
    (:func:`rational_exp_coefficients`): one LU factorization here, then
    ``order`` triangular solve pairs per application (BLAS-3 for a block).

    Parameters
    ----------
    jac : (n, n) array
        The system matrix (frozen over the step).
    dt : float
        Step length.
    order : int
        Order of the approximation.
    """

    def __init__(self, jac: np.ndarray, dt: float, *, order: int = RATIONAL_ORDER):
        if np.iscomplexobj(jac):
            raise ValueError("RationalStep takes a real matrix (use the dense propagator)")
        jac = np.asarray(jac, dtype=np.float64)
        if jac.ndim != 2 or jac.shape[0] != jac.shape[1]:
            raise ValueError(f"the step's matrix must be square, got shape {jac.shape}")
        if not np.all(np.isfinite(jac)):
            raise ValueError("the step's matrix has non-finite entries")
        self.gamma, self.coeffs = rational_exp_coefficients(order)
        self.shape = jac.shape
        self.dtype = np.dtype(np.float64)
        a = jac * (-self.gamma * dt)
        a[np.diag_indices(jac.shape[0])] += 1.0
        self._lu = scipy.linalg.lu_factor(a, overwrite_a=True, check_finite=False)

    @property
    def nbytes(self) -> int:
        """Memory the factorization holds (bytes)."""
        return int(self._lu[0].nbytes + self._lu[1].nbytes)

    def __matmul__(self, w: np.ndarray) -> np.ndarray:
        if np.iscomplexobj(w):   # real operator: apply to both parts
            return self @ np.real(w) + 1j * (self @ np.imag(w))
        u = np.asarray(w, dtype=np.float64)
        out = np.zeros_like(u)
        for a in self.coeffs:
            u = scipy.linalg.lu_solve(self._lu, u, check_finite=False)
            out += a * u
        return out


def exponential_midpoint_steps(jacobian: Callable[[float], np.ndarray], t0: float, tau: float,
                               n_steps: int, *, propagator: str = "dense") -> list:
    """Step propagators ``exp(J(t_k + dt/2) dt)`` over ``[t0, t0 + tau]``.

    Parameters
    ----------
    jacobian : callable
        ``jacobian(t) -> (n, n)`` array, the system matrix at time ``t``.
    t0, tau : float
        Start and length of the interval (tau > 0).
    n_steps : int
        Number of equal steps ``K`` (>= 1).
    propagator : {"dense", "rational"}
        ``"dense"``: the matrices ``expm(J dt)``; ``"rational"``:
        :class:`RationalStep` operators (see the module docstring).

    Returns
    -------
    list of ``K`` step operators in time order ((n, n) arrays or
    :class:`RationalStep`, each supporting ``E @ v``); the period map is
    ``E[K-1] @ ... @ E[0]``.
    """
    if not (tau > 0 and np.isfinite(tau)):
        raise ValueError(f"tau must be finite and > 0, got {tau!r}")
    if int(n_steps) != n_steps or n_steps < 1:
        raise ValueError(f"n_steps must be an integer >= 1, got {n_steps!r}")
    if propagator not in PROPAGATORS:
        raise ValueError(f"propagator must be one of {PROPAGATORS}, got {propagator!r}")
    dt = tau / n_steps
    if propagator == "rational":
        return [RationalStep(jacobian(t0 + (k + 0.5) * dt), dt) for k in range(int(n_steps))]
    return [scipy.linalg.expm(np.asarray(jacobian(t0 + (k + 0.5) * dt)) * dt)
            for k in range(int(n_steps))]


class PeriodMap:
    """A period map ``v -> P^{-1} E[K-1] ... E[0] v`` with an optional projection.

    Parameters
    ----------
    steps : sequence of (n, n) arrays or step operators
        Step propagators in time order (e.g. from :func:`exponential_midpoint_steps`):
        anything with ``.shape == (n, n)`` and ``E @ v`` for (n,) and (n, m) ``v``.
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

    @property
    def dtype(self) -> np.dtype:
        """The result type of an application to a real vector."""
        return np.result_type(*[e.dtype for e in self.steps], np.float64)

    @property
    def blocked(self) -> bool:
        """Whether the steps are factored operators (cheaper per vector in blocks)."""
        return any(not isinstance(e, np.ndarray) for e in self.steps)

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
        dtype = self.dtype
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
        Map applications (vectors) the eigensolver used.
    converged : bool
        Whether the iterative eigensolver met its tolerance (ARPACK raises if not).
    residual : float
        Block iteration: the largest residual of the returned Ritz pairs relative to |mu_1|
        (0 for ARPACK and dense).
    """

    multipliers: np.ndarray
    growth_rates: np.ndarray
    vectors: np.ndarray
    tau: float
    n_matvec: int
    converged: bool = True
    residual: float = 0.0


def growth_rate(mu, tau: float) -> np.ndarray:
    """``ln|mu| / tau``, with ``-inf`` for ``mu = 0``."""
    with np.errstate(divide="ignore"):
        return np.log(np.abs(np.asarray(mu))) / tau


def leading_multipliers(pmap: PeriodMap, k: int = 6, *, tol: float = 1e-10,
                        project: bool = True, seed: int = 0, method: str = "auto",
                        block: int | None = None, max_iter: int = 200) -> FloquetResult:
    """The ``k`` largest-modulus multipliers of ``pmap``.

    Parameters
    ----------
    pmap : PeriodMap
    k : int
        Number of multipliers (falls back to a dense eigendecomposition when
        ``n`` is too small for an iterative method).
    tol : float
        ``"arpack"``: ARPACK's relative accuracy of the Ritz values;
        ``"block"``: the largest residual ``|A x - mu x| / |mu_1|`` of the ``k``
        wanted Ritz pairs (unit ``x``; relative to the largest multiplier, so a
        strongly damped mode is resolved to the absolute accuracy of the
        leading ones) at which to stop.
    project : bool
        Project out ``pmap``'s subspace.
    seed : int
        Seed of the start vector(s) (recorded so a run is reproducible).
    method : {"auto", "arpack", "block"}
        ``"arpack"``: implicitly restarted Arnoldi (``eigs``), one vector per
        application; ``"block"``: subspace iteration with Rayleigh--Ritz
        projection on a block of ``block`` vectors (default
        ``max(2 k + 8, 24)``), converging as ``|mu_(block+1) / mu_k|`` per
        application; ``"auto"``: ``"block"`` for factored steps
        (:attr:`PeriodMap.blocked`), else ``"arpack"``.
    block : int, optional
        Block size of ``"block"``.
    max_iter : int
        Most block applications of ``"block"``; its Ritz pairs are returned
        even if not converged (``FloquetResult.converged`` says).
    """
    if method not in ("auto", "arpack", "block"):
        raise ValueError(f"method must be 'auto', 'arpack' or 'block', got {method!r}")
    if method == "auto":
        method = "block" if pmap.blocked else "arpack"
    if not (tol > 0) or int(max_iter) < 1:
        raise ValueError(f"need tol > 0 and max_iter >= 1, got {tol!r}, {max_iter!r}")
    n0 = pmap.n_matvec
    b = max(2 * k + 8, 24) if block is None else int(block)
    converged, residual = True, 0.0
    if k >= pmap.n - 1 or (method == "block" and b >= pmap.n // 2):
        mu, vec = np.linalg.eig(pmap.matrix(project=project))
    elif method == "arpack":
        v0 = np.random.default_rng(seed).standard_normal(pmap.n)
        mu, vec = eigs(pmap.linear_operator(project=project), k=k, which="LM", tol=tol, v0=v0,
                       ncv=min(pmap.n, max(2 * k + 1, 20)))
    else:
        if not k < b:
            raise ValueError(f"block ({b}) must exceed k ({k})")
        mu, vec, converged, residual = _subspace_iteration(
            lambda v: pmap.apply(v, project=project), pmap.n, k, b, tol, seed, max_iter)
    order = np.argsort(-np.abs(mu), kind="stable")[:k]
    mu, vec = mu[order], vec[:, order]
    return FloquetResult(multipliers=np.asarray(mu, dtype=complex),
                         growth_rates=growth_rate(mu, pmap.tau),
                         vectors=np.asarray(vec, dtype=complex), tau=pmap.tau,
                         n_matvec=pmap.n_matvec - n0, converged=bool(converged),
                         residual=float(residual))


def _subspace_iteration(apply: Callable[[np.ndarray], np.ndarray], n: int, k: int, b: int,
                        tol: float, seed: int, max_iter: int):
    """Block power iteration with Rayleigh--Ritz: ``(mu, vectors, converged, residual)``."""
    q = np.linalg.qr(np.random.default_rng(seed).standard_normal((n, b)))[0]
    for _ in range(int(max_iter)):
        z = np.asarray(apply(q))
        h = q.conj().T @ z                            # Rayleigh quotient of the map on span(q)
        mu, s = np.linalg.eig(h)
        order = np.argsort(-np.abs(mu), kind="stable")
        mu, s = mu[order], s[:, order]
        x = q @ s[:, :k]
        nx = np.linalg.norm(x, axis=0)
        # residuals relative to the map's scale |mu_1|: a multiplier far below it (a
        # strongly damped mode) needs only the absolute accuracy round-off allows
        r = np.linalg.norm(z @ s[:, :k] - x * mu[:k], axis=0) / np.maximum(
            nx * np.abs(mu[0]), 1e-300)
        res = float(r.max())
        vec = q @ s
        vec /= np.linalg.norm(vec, axis=0)
        if res <= tol:
            return mu, vec, True, res
        q = np.linalg.qr(z)[0]
    return mu, vec, False, res
