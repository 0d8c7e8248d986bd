"""Runge–Kutta–Chebyshev (RKC): second-order stabilized explicit stepping.

RKC (Sommeijer, Shampine & Verwer 1997, *J. Comput. Appl. Math.* 88, 315)
takes ``s`` stages per step, built on Chebyshev polynomials, so that its real
stability interval ``[-beta(s), 0]`` grows like ``s**2``: a stiff problem with
spectral radius ``rho`` needs only ``s ~ sqrt(dt * rho)`` right-hand-side
evaluations per step instead of forward Euler's ``dt * rho / 2``. It suits
problems whose Jacobian has a real, non-positive dominant spectrum, which is
the sheet's case: the stiff part is ``-M K`` (mobility times elastic
stiffness, both symmetric semi-definite).

Damping. With ``w0 = 1 + damping / s**2`` the stability polynomial stays below
``1`` in modulus along the interval; the textbook damping ``2/13`` keeps
``|R| ~ 0.95`` there, which barely damps stiff transients. Larger damping
shrinks ``beta(s)`` (more stages for a step) but damps the stiff modes
strongly; the benchmark measures the trade (``damping`` is an option).
``beta(s)`` is computed exactly from the polynomial (``(1 + w0) / w1``) for any
damping, and the stage count is the smallest ``s`` with ``beta(s) >= dt * rho``.

Error control. The embedded estimate of the RKC code,
``est = 0.8 (y_n - y_{n+1}) + 0.4 dt (f_n + f_{n+1})`` (a local-error
estimate for the second-order step), is taken in the weighted RMS norm
``err = sqrt(mean((est / (atol + rtol * max(|y_n|, |y_{n+1}|)))**2))``. By
default (``error_per="unit_time"``) the step is accepted when ``err / dt <= 1``
(dt in units of 1/gamma_dot): with ``rtol = atol = tol`` and positions of order
the disk radius, ``tol`` is the local error per strain unit in units of *a*,
and the global error is then proportional to ``tol`` (checked in
tests/test_integrators.py). ``error_per="step"`` is the RKC code's
error-per-step criterion ``err <= 1``.
``f_{n+1}`` is reused as the next step's ``f_n`` (first same as last), so the
estimate costs nothing extra. The step controller is the RKC code's
(elementary and predictive factors, bounded to ``[0.1, 10]``).

Spectral radius. Nonlinear power iteration on the right-hand side
(:func:`sim.stability.estimate_spectral_radius`), warm-started from the last
eigenvector, refreshed every ``rho_every`` accepted steps and after a
rejection, multiplied by ``rho_safety``. Every accepted step also checks the
local stiffness ``|f_{n+1} - f_n| / |y_{n+1} - y_n|`` and, if ``dt`` times it
exceeds ``beta(s)``, refreshes the estimate at the next step, so a stiffening
problem (a smaller epsilon, a folded sheet) is followed.

Guard. Non-finite stages count as a rejection (the step is cut by 10); ten
rejections in a row, or a step below ``1e-12``, raise
:class:`sim.stability.InstabilityError`.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import InstabilityError
from .rkc_coefficients import (
    error_norms,
    error_norms_numpy,
    rkc_beta,
    rkc_beta_table,
    rkc_coefficients,
    stage_update,
    stage_update_numpy,
)
from .rkc_control import RKCStats, SpectralRadiusTracker, StepController

__all__ = ["RKC", "rkc_coefficients", "rkc_beta", "rkc_beta_table", "stage_update",
           "stage_update_numpy", "error_norms", "error_norms_numpy"]


class RKC:
    """Second-order Runge–Kutta–Chebyshev with adaptive or fixed steps.

    Parameters
    ----------
    rtol, atol : float, optional
        Local error tolerances (see module docstring). Both ``None``: fixed
        steps (the step passed to :meth:`advance` is taken as it is; only the
        stage count adapts to the stiffness).
    damping : float
        ``epsilon`` of ``w0 = 1 + epsilon / s**2``; default 10 (strong damping;
        the textbook value is 2/13).
    rho_every : int
        Accepted steps between spectral-radius refreshes.
    rho_safety : float
        Factor on the power-iteration estimate.
    max_stages : int
        Largest stage count; the step is capped at ``beta(max_stages) / rho``.
    min_stages : int
        Smallest stage count (default 2); a large value fixes ``s`` over a
        range of steps (used to measure the method's order).
    error_per : {"unit_time", "step"}
        ``"unit_time"`` (default): the local error *per unit time* (per strain
        unit) must stay under the tolerance, which makes the global error
        proportional to ``tol``; ``"step"``: the local error per step, as in
        the RKC code (global error ~ ``tol**(2/3)``).
    seed : int
        Seed of the first power iteration's random start.

    Notes
    -----
    The integrator composes a :class:`~sim.rkc_control.SpectralRadiusTracker`
    (``spectral``), a :class:`~sim.rkc_control.StepController` (``control``)
    and a :class:`~sim.rkc_control.RKCStats` record (``stats``) around the
    coefficients of :mod:`sim.rkc_coefficients`.
    """

    name = "rkc"
    order = 2

    def __init__(self, rtol: float | None = None, atol: float | None = None, *,
                 damping: float = 10.0, rho_every: int = 25, rho_safety: float = 1.2,
                 max_stages: int = 400, min_stages: int = 2, error_per: str = "unit_time",
                 seed: int = 0):
        self.control = StepController(rtol, atol, error_per=error_per)
        if not (damping > 0 and math.isfinite(damping)):
            raise ValueError(f"RKC damping must be finite and > 0, got {damping!r}")
        self.spectral = SpectralRadiusTracker(rho_every, rho_safety, seed)
        if int(max_stages) != max_stages or max_stages < 2:
            raise ValueError(f"max_stages must be an integer >= 2, got {max_stages!r}")
        if int(min_stages) != min_stages or not 2 <= min_stages <= max_stages:
            raise ValueError(f"min_stages must be an integer in [2, max_stages], got "
                             f"{min_stages!r}")
        self.adaptive = self.control.adaptive
        self.damping = float(damping)
        self.min_stages = int(min_stages)
        self.max_stages = int(max_stages)
        self.stats = RKCStats()
        self._coef: dict[int, dict] = {}
        self._betas = rkc_beta_table(self.max_stages, self.damping)
        self._shape = None
        self._y_last = None
        self._t_last = None

    @property
    def rho(self) -> float:
        """The current spectral-radius estimate (0 before the first step)."""
        return self.spectral.rho

    # -- helpers
    def _alloc(self, y):
        if self._shape != y.shape:
            self._shape = y.shape
            self._f0 = np.empty_like(y)
            self._f1 = np.empty_like(y)
            self._fj = np.empty_like(y)
            self._st = [np.empty_like(y) for _ in range(3)]
            self._y_last = None

    def _coefs(self, s):
        c = self._coef.get(s)
        if c is None:
            c = self._coef[s] = rkc_coefficients(s, self.damping)
        return c

    def stages_for(self, h: float, rho: float) -> int:
        """Smallest stage count whose stability interval covers ``h * rho``."""
        need = h * rho
        s = int(np.searchsorted(self._betas[2:], need)) + 2
        return min(max(s, self.min_stages), self.max_stages)

    def _refresh_rho(self, rhs, t, y):
        self.stats.n_rhs += self.spectral.refresh(rhs, t, y, self._f0)

    def _step(self, rhs, t, y, h, s):
        """One s-stage RKC step from (t, y) with f(y) in self._f0; a fresh y_{n+1}."""
        co = self._coefs(s)
        mu, nu, mus, gam, c = co["mu"], co["nu"], co["mus"], co["gam"], co["c"]
        f0, fj = self._f0, self._fj
        a, b, cc = self._st  # Y_{j-2}, Y_{j-1}, Y_j
        np.copyto(a, y)
        np.multiply(f0, h * mus[1], out=b)
        b += y
        for j in range(2, s + 1):
            rhs(t + c[j - 1] * h, b, fj)
            out = np.empty_like(y) if j == s else cc
            stage_update(out, y, b, a, fj, f0, mu[j], nu[j], h * mus[j], h * gam[j])
            if j < s:
                a, b, cc = b, cc, a
            else:
                self._st = [a, b, cc]
                y_new = out
        self.stats.n_rhs += s - 1
        return y_new

    def _start(self, rhs, t, y):
        """``f(t, y)`` into ``self._f0`` (reused from the last step when it ended at ``y``)."""
        if not (y is self._y_last and t == self._t_last):
            rhs(t, y, self._f0)
            self.stats.n_rhs += 1
        if not np.isfinite(self._f0).all():
            raise InstabilityError("non-finite velocity at the start of an RKC step",
                                   None, t=t)
        if self.spectral.due:
            self._refresh_rho(rhs, t, y)

    def _capped(self, h, t):
        """``h`` within what ``max_stages`` covers (a fixed step beyond it is an error)."""
        rho = self.spectral.rho
        h_cap = self._betas[self.max_stages] / rho if rho > 0 else math.inf
        if h > h_cap:
            if not self.adaptive:
                raise InstabilityError(
                    f"fixed RKC step {h:.3g} needs more than max_stages = {self.max_stages} "
                    f"stages at spectral radius {rho:.3g}", 0.9 * h_cap, t=t, rho=rho)
            h = h_cap
        return h

    def _try(self, rhs, t, y, h):
        """One attempt of size ``h``: ``(y_new, s, err, abs_err)``; ``err`` inf if non-finite."""
        s = self.stages_for(h, self.spectral.rho)
        y_new = self._step(rhs, t, y, h, s)
        ok = np.isfinite(y_new).all()
        if ok:
            rhs(t + h, y_new, self._f1)
            self.stats.n_rhs += 1
            ok = np.isfinite(self._f1).all()
        if ok:
            err, abs_err = self.control.error(y, y_new, self._f0, self._f1, h)
        else:
            err, abs_err = math.inf, math.inf
        if not self.adaptive and not ok:
            raise InstabilityError(
                f"non-finite values in a fixed RKC step (dt = {h:.3g}, s = {s})",
                0.5 * h, t=t, rho=self.spectral.rho)
        return y_new, s, err, abs_err

    def _reject(self, rhs, t, y, h, s, err, n_rej):
        """Count a rejection; the step to try next (raises after 10 or below 1e-12)."""
        self.stats.n_rejected += 1
        rho = self.spectral.rho
        if n_rej >= 10 or h < 1e-12 * max(1.0, abs(t)):
            raise InstabilityError(
                f"RKC error estimate did not come under tolerance after {n_rej} "
                f"rejections (err = {err:.3g}, dt = {h:.3g}, s = {s})",
                0.9 * 2.0 / rho if rho > 0 else None, t=t, rho=rho)
        if not self.spectral.fresh:
            self._refresh_rho(rhs, t, y)
        return h * self.control.retry_factor(err)

    # -- interface
    def advance(self, rhs, t, y, dt):
        """One accepted step from ``(t, y)``, trying ``dt`` first; ``(y_new, t_new, dt_next)``."""
        if not dt > 0:
            raise ValueError(f"RKC step must be > 0, got {dt!r}")
        y = np.ascontiguousarray(y, dtype=np.float64)
        self._alloc(y)
        self._start(rhs, t, y)
        h = float(dt)
        shortened = self.control.shortened(h)
        h = self._capped(h, t)
        n_rej = 0
        while True:
            y_new, s, err, abs_err = self._try(rhs, t, y, h)
            if not self.adaptive or err <= 1.0:
                break
            n_rej += 1
            h = self._reject(rhs, t, y, h, s, err, n_rej)
        self.stats.accepted(s, h, err, abs_err)
        self.spectral.step_accepted()
        # local stiffness seen by the step: if it exceeds what the stages cover,
        # re-estimate rho at the next step (|df|/|dy| alone is polluted by df/dt)
        dyn = float(np.linalg.norm(y_new - y))
        if dyn > 0:
            lam = float(np.linalg.norm(self._f1 - self._f0)) / dyn
            if h * lam > self._betas[s]:
                self.spectral.mark_stale()
        h_next = (self.control.next_step(h, err, n_rej, shortened) if self.adaptive
                  else float(dt))
        # first same as last
        self._f0, self._f1 = self._f1, self._f0
        self._y_last, self._t_last = y_new, t + h
        return y_new, t + h, h_next

    def summary(self) -> dict:
        st, ctl, sp = self.stats, self.control, self.spectral
        n = max(st.n_accepted, 1)
        return {"integrator": self.name, "order": self.order, "n_rhs": st.n_rhs,
                "n_steps": st.n_accepted, "n_rejected": st.n_rejected,
                "adaptive": int(self.adaptive),
                "rtol": float("nan") if ctl.rtol is None else ctl.rtol,
                "atol": float("nan") if ctl.atol is None else ctl.atol,
                "damping": self.damping, "error_per": ctl.error_per,
                "stages_max": st.stages_max,
                "stages_mean": st.stages_sum / n, "spectral_radius": sp.rho,
                "n_rho_estimates": sp.n_estimates, "n_rhs_spectral": sp.n_rhs,
                "error_estimate_max": st.err_max, "error_estimate_last": st.err_last,
                "local_error_max": st.abs_err_max,
                "dt_min": st.dt_min if st.dt_min < math.inf else float("nan"),
                "dt_max": st.dt_max, "dt_last": st.dt_last}
