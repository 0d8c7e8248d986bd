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
estimate for the second-order step), is measured in the weighted RMS norm
``err = sqrt(mean((est / (atol + rtol * max(|y_n|, |y_{n+1}|)))**2))``. By
default (``error_per="unit_time"``) the step is accepted when ``err / dt <= 1``
(dt in units of 1/gamma_dot): with ``rtol = atol = tol`` and positions of order
the disk radius, ``tol`` is the local error per strain unit in units of *a*,
and the global error is then proportional to ``tol`` (measured in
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

from ._numba_cache import njit
from .stability import InstabilityError, estimate_spectral_radius

__all__ = ["RKC", "rkc_coefficients", "rkc_beta", "rkc_beta_table", "stage_update",
           "stage_update_numpy",
           "error_norms", "error_norms_numpy"]


# ---------------------------------------------------------------- coefficients
def rkc_coefficients(s: int, damping: float = 2.0 / 13.0) -> dict:
    """Coefficients of the ``s``-stage second-order RKC method.

    Parameters
    ----------
    s : int
        Number of stages (>= 2).
    damping : float
        ``epsilon`` in ``w0 = 1 + epsilon / s**2`` (> 0).

    Returns
    -------
    dict with ``mu, nu, mus, gam, c`` (arrays of length ``s + 1``, index ``j``
    for stage ``j``; stage ``j >= 2`` is
    ``Y_j = (1 - mu_j - nu_j) Y_0 + mu_j Y_{j-1} + nu_j Y_{j-2}
    + dt mus_j f(Y_{j-1}) + dt gam_j f(Y_0)``, stage 1 is
    ``Y_1 = Y_0 + dt mus_1 f(Y_0)``), ``c`` the stage times in units of dt,
    and ``beta``, ``w0``, ``w1``, ``a_s``, ``b_s`` (the stability polynomial is
    ``R(z) = a_s + b_s T_s(w0 + w1 z)``, stable on ``[-beta, 0]``).
    """
    if int(s) != s or s < 2:
        raise ValueError(f"RKC needs s >= 2 stages, got {s!r}")
    if not (damping > 0 and math.isfinite(damping)):
        raise ValueError(f"RKC damping must be finite and > 0, got {damping!r}")
    s = int(s)
    w0 = 1.0 + damping / s**2
    # Chebyshev T_j and derivatives at w0
    z = np.zeros(s + 1)
    dz = np.zeros(s + 1)
    d2z = np.zeros(s + 1)
    z[0], z[1] = 1.0, w0
    dz[0], dz[1] = 0.0, 1.0
    d2z[0], d2z[1] = 0.0, 0.0
    for j in range(2, s + 1):
        z[j] = 2 * w0 * z[j - 1] - z[j - 2]
        dz[j] = 2 * w0 * dz[j - 1] - dz[j - 2] + 2 * z[j - 1]
        d2z[j] = 2 * w0 * d2z[j - 1] - d2z[j - 2] + 4 * dz[j - 1]
    w1 = dz[s] / d2z[s]
    b = np.zeros(s + 1)
    b[2:] = d2z[2:] / dz[2:] ** 2
    b[0] = b[1] = b[2]
    mu = np.zeros(s + 1)
    nu = np.zeros(s + 1)
    mus = np.zeros(s + 1)
    gam = np.zeros(s + 1)
    c = np.zeros(s + 1)
    mus[1] = b[1] * w1
    c[1] = mus[1]
    for j in range(2, s + 1):
        a_jm1 = 1.0 - b[j - 1] * z[j - 1]
        mu[j] = 2 * w0 * b[j] / b[j - 1]
        nu[j] = -b[j] / b[j - 2]
        mus[j] = mu[j] * w1 / w0
        gam[j] = -a_jm1 * mus[j]
        c[j] = mu[j] * c[j - 1] + nu[j] * c[j - 2] + mus[j] * (1 - a_jm1)
    b_s = b[s]
    a_s = 1.0 - b_s * z[s]
    return {"mu": mu, "nu": nu, "mus": mus, "gam": gam, "c": c, "w0": w0, "w1": w1,
            "beta": (1.0 + w0) / w1, "a_s": a_s, "b_s": b_s, "s": s, "damping": damping}


def rkc_beta(s: int, damping: float = 2.0 / 13.0) -> float:
    """Real stability bound ``beta(s)`` of ``s``-stage RKC: stable for ``dt * rho <= beta``."""
    return float(rkc_coefficients(s, damping)["beta"])


def rkc_beta_table(max_stages: int, damping: float = 2.0 / 13.0) -> np.ndarray:
    """``beta(s)`` for ``s = 0 .. max_stages`` (0 for s < 2), vectorized closed form.

    With ``theta = arccosh(w0)``: ``T_s = cosh(s theta)`` and the RKC code's
    ``w1 = T_s'(w0) / T_s''(w0) = sinh(s theta) (w0**2 - 1)
    / (s cosh(s theta) sqrt(w0**2 - 1) - w0 sinh(s theta))``; ``beta = (1 + w0) / w1``.
    """
    s = np.arange(2, int(max_stages) + 1, dtype=np.float64)
    w0 = 1.0 + damping / s**2
    t1 = w0**2 - 1.0
    t2 = np.sqrt(t1)
    arg = s * np.log(w0 + t2)
    w1 = np.sinh(arg) * t1 / (np.cosh(arg) * s * t2 - w0 * np.sinh(arg))
    return np.concatenate([[0.0, 0.0], (1.0 + w0) / w1])


# ---------------------------------------------------------------- kernels
@njit(cache=True, fastmath=True, error_model="numpy")
def _stage_update(out, y0, yjm1, yjm2, fj, f0, mu, nu, hmus, hgam):  # pragma: no cover
    c0 = 1.0 - mu - nu
    for i in range(out.size):
        out[i] = c0 * y0[i] + mu * yjm1[i] + nu * yjm2[i] + hmus * fj[i] + hgam * f0[i]


@njit(cache=True, fastmath=True, error_model="numpy")
def _error_norms(yn, y, fn, fnp1, h, rtol, atol):  # pragma: no cover
    sw = 0.0
    sa = 0.0
    for i in range(y.size):
        est = 0.8 * (yn[i] - y[i]) + 0.4 * h * (fn[i] + fnp1[i])
        w = atol + rtol * max(abs(yn[i]), abs(y[i]))
        sw += (est / w) ** 2
        sa += est * est
    n = max(y.size, 1)
    return math.sqrt(sw / n), math.sqrt(sa / n)


def stage_update_numpy(y0, yjm1, yjm2, fj, f0, mu, nu, hmus, hgam):
    """Plain NumPy reference of one RKC stage (fresh array)."""
    return (1.0 - mu - nu) * y0 + mu * yjm1 + nu * yjm2 + hmus * fj + hgam * f0


def stage_update(out, y0, yjm1, yjm2, fj, f0, mu, nu, hmus, hgam):
    """One RKC stage ``Y_j`` into ``out`` (all arrays the same shape, C-contiguous float64)."""
    _stage_update(out.reshape(-1), y0.reshape(-1), yjm1.reshape(-1), yjm2.reshape(-1),
                  fj.reshape(-1), f0.reshape(-1), float(mu), float(nu), float(hmus),
                  float(hgam))
    return out


def error_norms_numpy(yn, y, fn, fnp1, h, rtol, atol) -> tuple[float, float]:
    """NumPy reference: (weighted RMS error, absolute RMS error) of the RKC estimate."""
    est = 0.8 * (yn - y) + 0.4 * h * (fn + fnp1)
    w = atol + rtol * np.maximum(np.abs(yn), np.abs(y))
    return float(np.sqrt(np.mean((est / w) ** 2))), float(np.sqrt(np.mean(est**2)))


def error_norms(yn, y, fn, fnp1, h, rtol, atol) -> tuple[float, float]:
    """(weighted RMS error, absolute RMS error) of the RKC local-error estimate."""
    return _error_norms(yn.reshape(-1), y.reshape(-1), fn.reshape(-1), fnp1.reshape(-1),
                        float(h), float(rtol), float(atol))


# ---------------------------------------------------------------- integrator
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
    """

    name = "rkc"
    order = 2

    def __init__(self, rtol: float | None = None, atol: float | None = None, *,
                 damping: float = 10.0, rho_every: int = 25, rho_safety: float = 1.2,
                 max_stages: int = 400, min_stages: int = 2, error_per: str = "unit_time",
                 seed: int = 0):
        from .integrators import IntegratorStats

        if (rtol is None) != (atol is None):
            if rtol is None:
                rtol = 0.0
            else:
                atol = 0.0
        self.adaptive = rtol is not None
        if self.adaptive:
            if not (rtol >= 0 and atol >= 0 and rtol + atol > 0
                    and math.isfinite(rtol) and math.isfinite(atol)):
                raise ValueError(f"RKC tolerances must be finite, >= 0 and not both 0; got "
                                 f"rtol={rtol!r}, atol={atol!r}")
        if not (damping > 0 and math.isfinite(damping)):
            raise ValueError(f"RKC damping must be finite and > 0, got {damping!r}")
        if int(rho_every) != rho_every or rho_every < 1:
            raise ValueError(f"rho_every must be an integer >= 1, got {rho_every!r}")
        if not rho_safety >= 1.0:
            raise ValueError(f"rho_safety must be >= 1, got {rho_safety!r}")
        if int(max_stages) != max_stages or max_stages < 2:
            raise ValueError(f"max_stages must be an integer >= 2, got {max_stages!r}")
        if int(min_stages) != min_stages or not 2 <= min_stages <= max_stages:
            raise ValueError(f"min_stages must be an integer in [2, max_stages], got "
                             f"{min_stages!r}")
        self.min_stages = int(min_stages)
        self.rtol = None if rtol is None else float(rtol)
        self.atol = None if atol is None else float(atol)
        self.damping = float(damping)
        self.rho_every = int(rho_every)
        self.rho_safety = float(rho_safety)
        self.max_stages = int(max_stages)
        self.seed = int(seed)
        if error_per not in ("unit_time", "step"):
            raise ValueError(f"error_per must be 'unit_time' or 'step', got {error_per!r}")
        self.error_per = error_per
        self._q = 2.0 if error_per == "unit_time" else 3.0  # err ~ h**q
        self.stats = IntegratorStats()
        self._coef: dict[int, dict] = {}
        self._betas = rkc_beta_table(self.max_stages, self.damping)
        self._shape = None
        self._rho = 0.0
        self._rho_vec = None
        self._rho_age = 10**9
        self._y_last = None
        self._t_last = None
        self._h_prop = None          # last step the controller proposed
        self._err_old = None
        self._h_old = None
        # diagnostics
        self.n_rho_rhs = 0
        self.n_rho = 0
        self.stages_max = 0
        self.stages_sum = 0
        self.err_last = 0.0
        self.err_max = 0.0
        self.abs_err_max = 0.0
        self.dt_min = math.inf
        self.dt_max = 0.0
        self.dt_last = 0.0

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
        est = estimate_spectral_radius(rhs, t, y, f0=self._f0, v0=self._rho_vec,
                                       safety=self.rho_safety, rng=self.seed + self.n_rho)
        self.stats.n_rhs += est.n_rhs
        self.n_rho_rhs += est.n_rhs
        self.n_rho += 1
        self._rho = max(est.rho, 1e-300)  # a zero Jacobian: refresh on schedule only
        self._rho_vec = est.vector
        self._rho_age = 0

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

    # -- interface
    def advance(self, rhs, t, y, dt):
        """One accepted step from ``(t, y)``, trying ``dt`` first; ``(y_new, t_new, dt_next)``."""
        if not dt > 0:
            raise ValueError(f"RKC step must be > 0, got {dt!r}")
        y = np.ascontiguousarray(y, dtype=np.float64)
        self._alloc(y)
        if not (y is self._y_last and t == self._t_last):
            rhs(t, y, self._f0)
            self.stats.n_rhs += 1
        if not np.isfinite(self._f0).all():
            raise InstabilityError("non-finite velocity at the start of an RKC step",
                                   None, t=t)
        if self._rho_age >= self.rho_every or self._rho == 0.0:
            self._refresh_rho(rhs, t, y)
        h = float(dt)
        clipped = self._h_prop is not None and h < self._h_prop
        h_cap = self._betas[self.max_stages] / self._rho if self._rho > 0 else math.inf
        if h > h_cap:
            if not self.adaptive:
                raise InstabilityError(
                    f"fixed RKC step {h:.3g} needs more than max_stages = {self.max_stages} "
                    f"stages at spectral radius {self._rho:.3g}", 0.9 * h_cap, t=t, rho=self._rho)
            h = h_cap
        n_rej = 0
        fresh = self._rho_age == 0
        while True:
            s = self.stages_for(h, self._rho)
            y_new = self._step(rhs, t, y, h, s)
            ok = np.isfinite(y_new).all()
            if ok:
                rhs(t + h, y_new, self._f1)
                self.stats.n_rhs += 1
                ok = np.isfinite(self._f1).all()
            if ok:
                rt, at = (self.rtol, self.atol) if self.adaptive else (0.0, 1.0)
                err, abs_err = error_norms(y, y_new, self._f0, self._f1, h, rt, at)
                if self.error_per == "unit_time":  # local error per unit time (1/gamma_dot)
                    err /= h
                    abs_err /= h
            else:
                err, abs_err = math.inf, math.inf
            if not self.adaptive:
                if not ok:
                    raise InstabilityError(
                        f"non-finite values in a fixed RKC step (dt = {h:.3g}, s = {s})",
                        0.5 * h, t=t, rho=self._rho)
                break
            if err <= 1.0:
                break
            # reject
            self.stats.n_rejected += 1
            n_rej += 1
            if n_rej >= 10 or h < 1e-12 * max(1.0, abs(t)):
                raise InstabilityError(
                    f"RKC error estimate did not come under tolerance after {n_rej} "
                    f"rejections (err = {err:.3g}, dt = {h:.3g}, s = {s})",
                    0.9 * 2.0 / self._rho if self._rho > 0 else None, t=t, rho=self._rho)
            if not fresh:
                self._refresh_rho(rhs, t, y)
                fresh = True
            fac = 0.1 if not math.isfinite(err) else max(0.1, 0.8 * err ** (-1.0 / self._q))
            h *= fac
        # accepted
        self.stats.n_accepted += 1
        self._rho_age += 1
        self.stages_max = max(self.stages_max, s)
        self.stages_sum += s
        self.err_last = err
        self.err_max = max(self.err_max, err)
        self.abs_err_max = max(self.abs_err_max, abs_err)
        self.dt_min = min(self.dt_min, h)
        self.dt_max = max(self.dt_max, h)
        self.dt_last = h
        # local stiffness seen by the step: if it exceeds what the stages cover,
        # re-estimate rho at the next step (|df|/|dy| alone is polluted by df/dt)
        dyn = float(np.linalg.norm(y_new - y))
        if dyn > 0:
            lam = float(np.linalg.norm(self._f1 - self._f0)) / dyn
            if h * lam > self._betas[s]:
                self._rho_age = self.rho_every
        # next step
        if self.adaptive:
            fac = 10.0
            e = max(err, 1e-10)
            q = self._q
            fac = min(fac, 0.8 * e ** (-1.0 / q))
            if self._err_old is not None and self._h_old is not None:  # Gustafsson
                fac = min(fac, 0.8 * (h / self._h_old) * self._err_old ** (1.0 / q)
                          / e ** (2.0 / q))
            if n_rej:
                fac = min(fac, 1.0)
            h_next = h * max(0.1, fac)
            if clipped and n_rej == 0:  # the caller shortened this step: keep the old pace
                h_next = max(h_next, self._h_prop)
            self._err_old, self._h_old = e, h
            self._h_prop = h_next
        else:
            h_next = float(dt)
        # first same as last
        self._f0, self._f1 = self._f1, self._f0
        self._y_last, self._t_last = y_new, t + h
        return y_new, t + h, h_next

    def summary(self) -> dict:
        n = max(self.stats.n_accepted, 1)
        return {"integrator": self.name, "order": self.order, "n_rhs": self.stats.n_rhs,
                "n_steps": self.stats.n_accepted, "n_rejected": self.stats.n_rejected,
                "adaptive": int(self.adaptive),
                "rtol": float("nan") if self.rtol is None else self.rtol,
                "atol": float("nan") if self.atol is None else self.atol,
                "damping": self.damping, "error_per": self.error_per, "stages_max": self.stages_max,
                "stages_mean": self.stages_sum / n, "spectral_radius": self._rho,
                "n_rho_estimates": self.n_rho, "n_rhs_spectral": self.n_rho_rhs,
                "error_estimate_max": self.err_max, "error_estimate_last": self.err_last,
                "local_error_max": self.abs_err_max,
                "dt_min": self.dt_min if self.dt_min < math.inf else float("nan"),
                "dt_max": self.dt_max, "dt_last": self.dt_last}
