"""Stiffness and stability of explicit time stepping.

- :func:`estimate_spectral_radius` / :func:`spectral_radius`: the spectral
  radius ``rho`` of the Jacobian ``df/dy`` of a right-hand side, by nonlinear
  power iteration on ``f`` itself (no Jacobian is formed): the perturbation
  ``v`` is repeatedly replaced by ``f(y + v) - f(y)`` rescaled to a tiny size,
  as in Sommeijer, Shampine & Verwer's RKC code. Each iteration costs one
  right-hand-side evaluation; a warm start from the previous eigenvector
  converges in a few.
- :func:`finite_difference_jacobian`: the dense Jacobian by central
  differences, a reference for small systems (tests).
- :class:`GrowthMonitor`: the instability guard of fixed-step integrators.
  It watches the *local stiffness seen by the step*,
  ``lam_n = |f(y_n) - f(y_{n-1})| / |y_n - y_{n-1}|``, and the size of the
  velocity change ``|f(y_n) - f(y_{n-1})|``. When an unstable mode dominates
  the increment, ``lam_n`` equals its eigenvalue's magnitude, so
  ``dt * lam_n`` exceeds the method's real stability bound ``beta`` (2 for
  forward Euler and Heun) while the velocity change grows step after step.
  Both holding for ``window`` consecutive steps (or for 3 steps over which
  the velocity change grew 10-fold) is the signature of a numerical (not
  physical) instability; it is caught while the spurious mode
  is still of the size of one step's increment, long before positions become
  garbage. The monitor costs two array copies and three norms per step and no
  right-hand-side evaluations.
- :class:`InstabilityError`: raised by the guards, with ``.cause`` (words)
  and ``.safe_dt`` (a step that is stable, ``0.9 * beta / rho``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .errors import InstabilityError  # re-exported: defined with the other sim errors

__all__ = ["InstabilityError", "SpectralEstimate", "estimate_spectral_radius",
           "spectral_radius", "finite_difference_jacobian", "GrowthMonitor",
           "EULER_BETA", "HEUN_BETA"]

RHS = Callable[[float, np.ndarray, np.ndarray], np.ndarray]

#: Real stability interval ``[-beta, 0]`` of forward Euler (|1 + z| <= 1).
EULER_BETA = 2.0
#: Real stability interval of Heun / any 2-stage RK2 (|1 + z + z^2/2| <= 1).
HEUN_BETA = 2.0


@dataclass
class SpectralEstimate:
    """Result of :func:`estimate_spectral_radius`.

    Attributes
    ----------
    rho : float
        Estimated spectral radius of ``df/dy`` (1/time), already multiplied
        by the safety factor.
    raw : float
        The converged power-iteration value, without safety factor.
    vector : ndarray
        The last (unit-norm) perturbation direction, shape of ``y``; pass it
        back as ``v0`` to warm-start the next estimate.
    n_rhs : int
        Right-hand-side evaluations used.
    converged : bool
        Whether successive values agreed to ``rtol``.
    """

    rho: float
    raw: float
    vector: np.ndarray
    n_rhs: int
    converged: bool


def _norm(a: np.ndarray) -> float:
    return float(np.sqrt(np.vdot(a, a).real))


def estimate_spectral_radius(rhs: RHS, t: float, y: np.ndarray, *,
                             f0: np.ndarray | None = None, v0: np.ndarray | None = None,
                             rtol: float = 0.01, max_iter: int = 50, safety: float = 1.0,
                             rng: np.random.Generator | int | None = 0) -> SpectralEstimate:
    """Spectral radius of the Jacobian of ``rhs`` at ``(t, y)`` by nonlinear power iteration.

    Parameters
    ----------
    rhs : callable
        ``rhs(t, y, out) -> out``, the time derivative (any array shape).
    t : float
        Time.
    y : ndarray
        State (float64), e.g. ``(N, 3)`` node positions.
    f0 : ndarray, optional
        ``rhs(t, y)`` if already known (saves one evaluation).
    v0 : ndarray, optional
        Starting direction (e.g. the previous estimate's ``vector``). Default:
        random, from ``rng``.
    rtol : float
        Stop when two successive estimates agree to this relative tolerance.
    max_iter : int
        Most iterations (right-hand-side evaluations).
    safety : float
        Factor (>= 1) applied to the converged value in ``rho``.
    rng : numpy Generator or int seed
        For the default random start.

    Returns
    -------
    SpectralEstimate
    """
    y = np.asarray(y, dtype=np.float64)
    if not np.all(np.isfinite(y)):
        raise ValueError("spectral radius: state y has non-finite values")
    if max_iter < 1 or not (rtol > 0) or not (safety >= 1.0):
        raise ValueError("spectral radius: need max_iter >= 1, rtol > 0, safety >= 1")
    n_rhs = 0
    if f0 is None:
        f0 = rhs(t, y, np.empty_like(y))
        n_rhs += 1
    if v0 is None or v0.shape != y.shape or _norm(v0) == 0.0:
        gen = np.random.default_rng(rng)
        v = gen.standard_normal(y.shape)
    else:
        v = np.array(v0, dtype=np.float64, copy=True)
    ynrm = _norm(y)
    # perturbation size: sqrt(eps) relative to |y|, as in RKC's rkcrho
    dy = math.sqrt(np.finfo(np.float64).eps) * (ynrm if ynrm > 0 else 1.0)
    v *= dy / _norm(v)
    yp = np.empty_like(y)
    fp = np.empty_like(y)
    sigma, sigma_old, converged = 0.0, 0.0, False
    for it in range(max_iter):
        np.add(y, v, out=yp)
        rhs(t, yp, fp)
        n_rhs += 1
        np.subtract(fp, f0, out=v)
        dfn = _norm(v)
        if not math.isfinite(dfn):
            raise FloatingPointError("spectral radius: right-hand side became non-finite")
        sigma_old, sigma = sigma, dfn / dy
        if dfn == 0.0:  # f locally constant: the Jacobian vanishes on this direction
            gen = np.random.default_rng(it + 1)
            v[...] = gen.standard_normal(y.shape)
            v *= dy / _norm(v)
            continue
        v *= dy / dfn
        if it > 0 and abs(sigma - sigma_old) <= rtol * max(sigma, 1e-300):
            converged = True
            break
    vec = v / _norm(v)
    return SpectralEstimate(rho=safety * sigma, raw=sigma, vector=vec, n_rhs=n_rhs,
                            converged=converged)


def spectral_radius(rhs: RHS, t: float, y: np.ndarray, **options) -> float:
    """The spectral radius of ``d rhs / dy`` at ``(t, y)`` (1/time), a float.

    Shortcut for ``estimate_spectral_radius(rhs, t, y, **options).rho``; the
    forward-Euler stability limit is then ``2 / rho``.
    """
    return estimate_spectral_radius(rhs, t, y, **options).rho


def finite_difference_jacobian(rhs: RHS, t: float, y: np.ndarray, *,
                               step: float = 1e-6) -> np.ndarray:
    """Dense Jacobian ``d rhs / dy`` by central differences.

    Parameters
    ----------
    rhs : callable
        ``rhs(t, y, out) -> out``.
    t : float
    y : ndarray
        State, any shape with ``n = y.size`` entries.
    step : float
        Absolute difference step.

    Returns
    -------
    (n, n) float64 array, ``J[i, j] = d f_i / d y_j`` over the flattened state.
    """
    y = np.asarray(y, dtype=np.float64)
    n = y.size
    jac = np.empty((n, n))
    yp = y.copy()
    fp = np.empty_like(y)
    fm = np.empty_like(y)
    flat = yp.reshape(-1)
    for j in range(n):
        orig = flat[j]
        flat[j] = orig + step
        rhs(t, yp, fp)
        flat[j] = orig - step
        rhs(t, yp, fm)
        flat[j] = orig
        jac[:, j] = (fp - fm).reshape(-1) / (2 * step)
    return jac


class GrowthMonitor:
    """Instability guard for fixed-step explicit methods (see module docstring).

    Parameters
    ----------
    beta : float
        The method's real stability bound (``dt * rho <= beta`` is stable).
    window : int
        Consecutive suspicious steps needed to raise.
    method : str
        Method name for the message.

    Notes
    -----
    Call :meth:`check` once per step with the state ``y_n`` and its velocity
    ``f_n = rhs(t_n, y_n)`` (which Euler and Heun compute anyway).
    """

    def __init__(self, beta: float, *, window: int = 10, method: str = "integrator"):
        if not beta > 0 or window < 2:
            raise ValueError("GrowthMonitor: need beta > 0 and window >= 2")
        self.beta = float(beta)
        self.window = int(window)
        self.method = method
        self._y: np.ndarray | None = None
        self._f: np.ndarray | None = None
        self._df_prev = math.inf
        self.count = 0
        self.growth = 1.0
        self.lam = 0.0      # latest local stiffness |df|/|dy|
        self.lam_max = 0.0  # largest seen (for a safe-step hint)

    def reset(self) -> None:
        self._y = None
        self._f = None
        self._df_prev = math.inf
        self.count = 0
        self.growth = 1.0

    def safe_dt(self) -> float | None:
        """``0.9 * beta / lam_max`` if any stiffness was seen, else None."""
        return 0.9 * self.beta / self.lam_max if self.lam_max > 0 else None

    def check(self, t: float, y: np.ndarray, f: np.ndarray, dt: float) -> None:
        """Record step ``n`` and raise :class:`InstabilityError` on the growth signature."""
        if not (np.isfinite(f).all() and np.isfinite(y).all()):
            raise InstabilityError(f"non-finite values in {self.method} step (step too large "
                                   "for the stiffness)", self.safe_dt(), t=t,
                                   rho=self.lam_max or None)
        if self._y is None or self._y.shape != y.shape:
            self._y = np.array(y, copy=True)
            self._f = np.array(f, copy=True)
            self._df_prev = math.inf
            self.count = 0
            self.growth = 1.0
            return
        # |f_n - f_{n-1}| and |y_n - y_{n-1}| without temporaries: reuse the buffers
        np.subtract(f, self._f, out=self._f)
        np.subtract(y, self._y, out=self._y)
        df = _norm(self._f)
        dyn = _norm(self._y)
        np.copyto(self._f, f)
        np.copyto(self._y, y)
        if dyn > 0:
            self.lam = df / dyn
            self.lam_max = max(self.lam_max, self.lam)
            if dt * self.lam > self.beta and df > self._df_prev:
                self.count += 1
                self.growth *= df / self._df_prev
            else:
                self.count = 0
                self.growth = 1.0
        self._df_prev = df
        # a streak of `window` steps, or a short one that already grew 10-fold
        if self.count >= self.window or (self.count >= 3 and self.growth >= 10.0):
            rho = self.lam
            raise InstabilityError(
                f"{self.method} with dt = {dt:.3g} is beyond its stability limit: the "
                f"highest-frequency mode (rate {rho:.3g}) grew for {self.count} steps, "
                f"dt * rho = {dt * rho:.3g} > {self.beta:g}", 0.9 * self.beta / rho, t=t, rho=rho)
