"""The arithmetic of second-order Runge–Kutta–Chebyshev: coefficients and stage kernels.

:func:`rkc_coefficients` gives the ``s``-stage method (Sommeijer, Shampine &
Verwer 1997), :func:`rkc_beta` / :func:`rkc_beta_table` its real stability
bound ``beta(s)``; :func:`stage_update` and :func:`error_norms` are the
compiled stage update and the embedded error estimate, each with its NumPy
reference (``*_numpy``). The integrator built on them is :class:`sim.rkc.RKC`.
"""

from __future__ import annotations

import math

import numpy as np

from ._numba_cache import njit

__all__ = ["rkc_coefficients", "rkc_beta", "rkc_beta_table", "stage_update",
           "stage_update_numpy", "error_norms", "error_norms_numpy"]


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
    dict
        ``mu, nu, mus, gam, c``: arrays of length ``s + 1``, index ``j`` for
        stage ``j``, ``c`` the stage times in units of dt; and ``beta``,
        ``w0``, ``w1``, ``a_s``, ``b_s`` (the stability polynomial is
        ``R(z) = a_s + b_s T_s(w0 + w1 z)``, stable on ``[-beta, 0]``).

    Notes
    -----
    Stage 1 is ``Y_1 = Y_0 + dt mus_1 f(Y_0)``; stage ``j >= 2`` is::

        Y_j = (1 - mu_j - nu_j) Y_0 + mu_j Y_{j-1} + nu_j Y_{j-2}
              + dt mus_j f(Y_{j-1}) + dt gam_j f(Y_0)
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
