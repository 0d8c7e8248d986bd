"""Robust parabola through laser-line points -> curvature and height at the centre.

The one entry point :func:`fit_laser_line` takes line points in metres, so the
simulator's synthetic laser intersections are fitted with exactly the code used
for camera frames. With ``s = along - centre_along``::

    across(s) = c0 + c1 s + c2 s^2                   (robust fit)
    z(s)      = sign * tan_alpha * (across(s) - reference_across)
    kappa     = z''/(1 + z'^2)^(3/2) at s = 0
              = sign * 2 c2 tan_alpha / (1 + (tan_alpha c1)^2)^(3/2)
    height    = z(0)

``sign = +1`` when the sheet rises towards ``+across``; ``kappa > 0`` then means
the disk is concave up (centre below rim). The fit runs on centred, scaled
coordinates ``u = s / max|s|``.

Methods: ``"irls"`` (least squares, then Huber, then Tukey-biweight
iteratively reweighted least squares with a MAD scale; numba kernel
:func:`_irls_parabola`, NumPy reference :func:`_irls_parabola_numpy`) and
``"ransac"`` (random 3-point models, consensus by a residual threshold, then
least squares on the inliers).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._numba_cache import njit
from ._parabola import solve_normal3
from ._validate import finite_positive

__all__ = ["LineFit", "fit_laser_line", "FIT_METHODS"]

FIT_METHODS = ("irls", "ransac")


@dataclass(frozen=True)
class LineFit:
    """Result of :func:`fit_laser_line` (or an explicit failure).

    Attributes
    ----------
    ok : bool
        False when the points could not be fitted; the numbers are then NaN.
    reason : str
        Empty when ok, else why not (one line).
    kappa_per_m, kappa_err_per_m : float
        Curvature at the centre along the line (1/m) and its standard error.
    height_m, height_err_m : float
        Height z at the centre (m) relative to ``reference_across_m``'s level,
        and its standard error.
    slope : float
        dz/d(along) at the centre (dimensionless).
    rms_m : float
        RMS across-residual of the points kept by the robust fit (m).
    n_points : int
        Points kept (nonzero final weight / RANSAC inliers).
    n_total : int
        Points given (finite ones).
    coeffs : tuple of float
        ``(c0, c1, c2)``: ``across = c0 + c1 s + c2 s^2``, s in m from the centre.
    """
    ok: bool
    reason: str
    kappa_per_m: float = math.nan
    kappa_err_per_m: float = math.nan
    height_m: float = math.nan
    height_err_m: float = math.nan
    slope: float = math.nan
    rms_m: float = math.nan
    n_points: int = 0
    n_total: int = 0
    coeffs: tuple[float, float, float] = (math.nan, math.nan, math.nan)


# ----------------------------------------------------------------------------- kernels
@njit(cache=True, fastmath=True, error_model="numpy")
def _wls(u, y, w):
    s00 = 0.0; s01 = 0.0; s02 = 0.0; s03 = 0.0; s04 = 0.0
    t0 = 0.0; t1 = 0.0; t2 = 0.0
    for i in range(u.shape[0]):
        wi = w[i]
        if wi <= 0.0:
            continue
        ui = u[i]
        u2 = ui * ui
        s00 += wi; s01 += wi * ui; s02 += wi * u2; s03 += wi * u2 * ui; s04 += wi * u2 * u2
        t0 += wi * y[i]; t1 += wi * y[i] * ui; t2 += wi * y[i] * u2
    return solve_normal3(s00, s01, s02, s03, s04, t0, t1, t2)


@njit(cache=True, fastmath=True, error_model="numpy")
def _irls_parabola(u, y, n_huber, n_tukey, scale_floor, w):
    """Huber then Tukey IRLS of ``y = b0 + b1 u + b2 u^2``; final weights in ``w``.

    Returns ``(b0, b1, b2, scale)``; NaNs if a system was singular.
    """
    n = u.shape[0]
    r = np.empty(n)
    for i in range(n):
        w[i] = 1.0
    b0, b1, b2 = _wls(u, y, w)
    scale = 0.0
    for it in range(n_huber + n_tukey):
        if not np.isfinite(b0):
            break
        for i in range(n):
            r[i] = y[i] - (b0 + b1 * u[i] + b2 * u[i] * u[i])
        scale = 1.4826 * np.median(np.abs(r))
        if scale < scale_floor:
            scale = scale_floor
        if it < n_huber:
            c = 1.345 * scale
            for i in range(n):
                a = abs(r[i])
                w[i] = 1.0 if a <= c else c / a
        else:
            c = 4.685 * scale
            for i in range(n):
                a = abs(r[i])
                if a < c:
                    q = 1.0 - (a / c) ** 2
                    w[i] = q * q
                else:
                    w[i] = 0.0
        nb0, nb1, nb2 = _wls(u, y, w)
        done = (abs(nb0 - b0) + abs(nb1 - b1) + abs(nb2 - b2)) < 1e-8 * scale and it >= n_huber
        b0, b1, b2 = nb0, nb1, nb2
        if done:
            break
    return b0, b1, b2, scale


@njit(cache=True, fastmath=True, error_model="numpy")
def _fit_stats(u, y, w, b0, b1, b2):
    """Kept count, RMS residual of kept points, sum w r^2 and A^T W A of a weighted fit."""
    M = np.zeros((3, 3))
    n_kept = 0
    ss = 0.0
    swr = 0.0
    for i in range(u.shape[0]):
        ui = u[i]
        r = y[i] - (b0 + b1 * ui + b2 * ui * ui)
        wi = w[i]
        if wi > 0.0:
            n_kept += 1
            ss += r * r
            swr += wi * r * r
            u2 = ui * ui
            M[0, 0] += wi; M[0, 1] += wi * ui; M[0, 2] += wi * u2
            M[1, 2] += wi * u2 * ui; M[2, 2] += wi * u2 * u2
    M[1, 0] = M[0, 1]; M[1, 1] = M[0, 2]; M[2, 0] = M[0, 2]; M[2, 1] = M[1, 2]
    rms = math.sqrt(ss / n_kept) if n_kept > 0 else np.nan
    return n_kept, rms, swr, M


def _irls_parabola_numpy(u, y, n_huber, n_tukey, scale_floor):
    """Plain NumPy reference of :func:`_irls_parabola`: ``(b, scale, w)``."""
    A = np.vander(u, 3, increasing=True)
    w = np.ones_like(u)

    def wls(w):
        sel = w > 0
        Aw = A[sel] * w[sel, None]
        return np.linalg.solve(A[sel].T @ Aw, Aw.T @ y[sel])
    b = wls(w)
    scale = 0.0
    for it in range(n_huber + n_tukey):
        r = y - A @ b
        scale = max(1.4826 * np.median(np.abs(r)), scale_floor)
        a = np.abs(r)
        if it < n_huber:
            c = 1.345 * scale
            w = np.where(a <= c, 1.0, c / np.maximum(a, 1e-300))
        else:
            c = 4.685 * scale
            w = np.where(a < c, (1 - (a / c) ** 2) ** 2, 0.0)
        nb = wls(w)
        done = np.abs(nb - b).sum() < 1e-8 * scale and it >= n_huber
        b = nb
        if done:
            break
    return b, scale, w


def _ransac(u, y, threshold, n_trials, rng):
    n = u.size
    idx = np.stack([rng.choice(n, 3, replace=False) for _ in range(n_trials)])
    U = u[idx]
    V = np.stack([np.ones_like(U), U, U * U], axis=-1)  # (T, 3, 3)
    det = np.linalg.det(V)
    good = np.abs(det) > 1e-12
    if not good.any():
        return None
    B = np.linalg.solve(V[good], y[idx][good][..., None])[..., 0]  # (T', 3)
    R = np.abs(y[None, :] - (B[:, :1] + B[:, 1:2] * u[None, :] + B[:, 2:3] * u[None, :] ** 2))
    counts = (R < threshold).sum(axis=1)
    inl = R[int(np.argmax(counts))] < threshold
    A = np.vander(u, 3, increasing=True)
    for _ in range(2):
        if inl.sum() < 3:
            return None
        b = np.linalg.lstsq(A[inl], y[inl], rcond=None)[0]
        inl = np.abs(y - A @ b) < threshold
    return inl.astype(np.float64)


# ----------------------------------------------------------------------------- public
def fit_laser_line(along_m, across_m, *, tan_alpha: float, centre_along_m: float = 0.0,
                   reference_across_m: float = 0.0, method: str = "irls", sign: int = 1,
                   rng: np.random.Generator | None = None, min_points: int = 10,
                   require_bracket: bool = True, ransac_threshold_m: float | None = None,
                   n_trials: int = 200) -> LineFit:
    """Robust parabola fit of a laser line; curvature and height at the centre.

    Parameters
    ----------
    along_m : array_like, shape (n,)
        Coordinate along the line (e.g. y), m. Non-finite points are dropped.
    across_m : array_like, shape (n,)
        The line's position across (e.g. x), m; it moves by ``dz / tan_alpha``
        when the surface rises by ``dz``.
    tan_alpha : float
        tan of the angle between the laser sheet and the plane z = 0 (in the
        fluid), > 0.
    centre_along_m : float
        Where kappa and the height are evaluated (the disk centre), m.
    reference_across_m : float
        Across position of the line on the plane z = 0 (sets the height's zero).
    method : {"irls", "ransac"}
    sign : {+1, -1}
        +1 when the sheet rises towards +across; -1 flips kappa, height, slope.
    rng : numpy.random.Generator, optional
        For RANSAC (default ``numpy.random.default_rng(0)``).
    min_points : int
        Fewer finite points (or kept points) -> failure.
    require_bracket : bool
        Fail unless there are points on both sides of the centre (no
        extrapolation).
    ransac_threshold_m : float, optional
        RANSAC inlier threshold, m; default 4x the IRLS robust scale (at least
        1e-9 of the points' across spread).
    n_trials : int
        RANSAC samples.

    Returns
    -------
    LineFit
        ``ok=False`` with a ``reason`` instead of raising for unfit data.
    """
    finite_positive("tan_alpha", tan_alpha)
    if sign not in (1, -1):
        raise ValueError(f"sign must be +1 or -1, got {sign}")
    if method not in FIT_METHODS:
        raise ValueError(f"method must be one of {FIT_METHODS}, got {method!r}")
    s = np.asarray(along_m, dtype=np.float64).ravel() - float(centre_along_m)
    c = np.asarray(across_m, dtype=np.float64).ravel()
    if s.shape != c.shape:
        raise ValueError(f"along_m and across_m differ in length: {s.size} vs {c.size}")
    fin = np.isfinite(s) & np.isfinite(c)
    s, c = s[fin], c[fin]
    n = int(s.size)
    if n < max(min_points, 3):
        return LineFit(False, f"too few line points ({n} < {max(min_points, 3)})", n_total=n)
    L = float(np.max(np.abs(s)))
    if L == 0:
        return LineFit(False, "line points do not extend along the line", n_total=n)
    if require_bracket and not (s.min() < 0 < s.max()):
        return LineFit(False, "line points do not reach both sides of the centre", n_total=n)
    c_mid = float(c.mean())
    u = s / L
    yv = c - c_mid
    floor = 1e-9 * max(float(np.max(np.abs(yv))), L, 1e-300)
    w = np.empty(n)
    b0, b1, b2, scale = _irls_parabola(u, yv, 3, 30, floor, w)
    if not np.isfinite(b0):
        return LineFit(False, "parabola fit is singular (points degenerate)", n_total=n)
    if method == "ransac":
        thr = ransac_threshold_m if ransac_threshold_m is not None else 4.0 * scale
        if not thr > 0:
            raise ValueError(f"ransac_threshold_m must be positive, got {thr}")
        w = _ransac(u, yv, thr, int(n_trials), rng if rng is not None else np.random.default_rng(0))
        if w is None:
            return LineFit(False, "RANSAC found no consensus", n_total=n)
        b0, b1, b2 = _wls(u, yv, w)
        if not np.isfinite(b0):
            return LineFit(False, "parabola fit is singular (points degenerate)", n_total=n)
    n_kept, rms, swr, M = _fit_stats(u, yv, w, b0, b1, b2)
    if n_kept < max(min_points, 3):
        return LineFit(False, f"too few points kept by the robust fit ({n_kept})", n_total=n)
    # covariance of (b0, b1, b2) as a weighted least-squares fit with the final weights
    s2 = swr / max(n_kept - 3, 1)
    try:
        cov_b = s2 * np.linalg.inv(M)
    except np.linalg.LinAlgError:
        return LineFit(False, "parabola fit is singular (points degenerate)", n_total=n)
    J = np.diag([1.0, 1.0 / L, 1.0 / L ** 2])  # b -> c
    cov = J @ cov_b @ J.T
    c0, c1, c2 = b0 + c_mid, b1 / L, b2 / L ** 2
    ta = float(tan_alpha)
    T = ta * c1
    den = (1.0 + T * T) ** 1.5
    kappa = sign * 2.0 * c2 * ta / den
    # gradient of kappa with respect to (c0, c1, c2)
    g = np.array([0.0, sign * 2.0 * c2 * ta * (-3.0 * T * ta) / (1.0 + T * T) ** 2.5,
                  sign * 2.0 * ta / den])
    kerr = float(np.sqrt(max(g @ cov @ g, 0.0)))
    height = sign * ta * (c0 - reference_across_m)
    herr = ta * float(np.sqrt(max(cov[0, 0], 0.0)))
    return LineFit(True, "", kappa_per_m=float(kappa), kappa_err_per_m=kerr,
                   height_m=float(height), height_err_m=herr, slope=float(sign * T),
                   rms_m=float(rms), n_points=int(n_kept), n_total=n,
                   coeffs=(float(c0), float(c1), float(c2)))


# ------------------------------------------------------------------ judging a fit
def _longest_run(mask: np.ndarray) -> int:
    if not mask.any():
        return 0
    m = np.concatenate([[0], mask.astype(np.int8), [0]])
    d = np.diff(m)
    return int(np.max(np.flatnonzero(d == -1) - np.flatnonzero(d == 1)))


def _runs_z(r: np.ndarray) -> float:
    """Wald-Wolfowitz runs-test z of the residual signs (very negative: structured)."""
    s = r[r != 0] > 0
    n1, n2 = int(s.sum()), int((~s).sum())
    n = n1 + n2
    if n1 == 0 or n2 == 0 or n < 10:
        return 0.0
    runs = 1 + int(np.count_nonzero(s[1:] != s[:-1]))
    mu = 2.0 * n1 * n2 / n + 1.0
    var = (mu - 1.0) * (mu - 2.0) / (n - 1.0)
    return (runs - mu) / math.sqrt(var) if var > 0 else 0.0


def judge_fit(fit: LineFit, along_px, across_px, ca_px, px, *, max_rms_px: float) -> str:
    """Reason to reject a successful fit ("" to keep it): poor fit, kink or step."""
    c0, c1, c2 = fit.coeffs
    s = (along_px - ca_px) * px
    r = (across_px * px - (c0 + c1 * s + c2 * s * s)) / px
    r = r[np.argsort(along_px)]
    rms = fit.rms_m / px
    out = np.abs(r) > max(4.0 * rms, 1.0)
    run = _longest_run(out)
    if run >= max(0.15 * r.size, 5):
        return (f"kink or step: {run} consecutive points off the parabola "
                f"by more than {max(4.0 * rms, 1.0):.1f} px")
    if rms > max_rms_px:
        z = _runs_z(r[~out])
        if z < -4.0:
            lean = abs(math.degrees(math.atan(c1)))
            if lean <= 5.0 and _smooth_misfit(np.sort(along_px) - ca_px, r):
                return ""  # a smooth line that is no parabola: its mean curvature is kept
            return f"kink or step: structured residuals (rms {rms:.2f} px, runs z {z:.0f})"
        return f"poor fit: noisy line (rms {rms:.2f} px)"
    return ""


def _smooth_misfit(s: np.ndarray, r: np.ndarray) -> bool:
    """Whether structured residuals ``r`` (px, in order of ``s``) are a smooth shape the
    parabola cannot follow (a flapping disk's S- or W-shaped line, read by its mean
    curvature as the paper does) rather than a kink or a step.

    A degree-6 polynomial in ``s`` must leave at most a quarter of the
    residuals' RMS: a kink or a step leaves much more next to it. (The caller
    keeps lines that lean by more than 5 degrees flagged: a rotated parabola is
    smooth too, and its curvature is wrong without the roll.)
    """
    if r.size < 20:
        return False
    u = s / max(float(np.max(np.abs(s))), 1.0)
    V = np.vander(u, 7, increasing=True)
    coef, *_ = np.linalg.lstsq(V, r, rcond=None)
    q = r - V @ coef
    return math.sqrt(float(np.mean(q * q))) <= 0.25 * math.sqrt(float(np.mean(r * r)))


def correlation_factor(r: np.ndarray, max_lag: int = 30) -> float:
    """Variance inflation ``1 + 2 sum_k rho_k`` of a fit from residuals correlated along the line.

    The fit's standard errors assume independent points; laser speckle,
    JPEG blocks and blur make neighbouring rows' errors alike. The sum runs
    over the lags whose autocorrelation ``rho_k`` of the residuals (in order
    along the line) is significant (``> 2/sqrt(n)``), stopping at the first
    that is not, so uncorrelated residuals give 1 (almost always).
    """
    r = np.asarray(r, float)
    n = r.size
    if n < 20:
        return 1.0
    r = r - r.mean()
    var = float(r @ r) / n
    if not var > 0:
        return 1.0
    sig = 2.0 / math.sqrt(n)
    f = 1.0
    for k in range(1, min(max_lag, n // 4) + 1):
        rho = float(r[:-k] @ r[k:]) / (n * var)
        if rho <= sig:
            break
        f += 2.0 * rho
    return f
