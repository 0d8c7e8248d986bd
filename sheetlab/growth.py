"""Exponential growth rate of a small oscillating amplitude, with an error bar.

The out-of-plane tilt of a flapping disk grows like ``exp(sigma t)`` while it is
small, modulated by the flapping cycle. :func:`fit_growth_rate` fits
``log a = c + sigma t`` by least squares over a window and gives the one-sigma
error of ``sigma`` corrected for the serial correlation of the residuals (the
periodic modulation makes neighbouring residuals alike, so the white-noise
error would be far too small): the residuals are treated as an AR(1) process
with lag-one correlation ``rho`` and the error is scaled by
``sqrt((1 + rho) / (1 - rho))`` (the effective number of independent samples).

:func:`richardson` extrapolates a mesh series ``T(h) = T0 + c h^p`` to h = 0.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

__all__ = ["Growth", "fit_growth_rate", "Extrapolation", "richardson"]


@dataclass(frozen=True)
class Growth:
    """A fitted growth rate, or the reason there is none.

    Attributes
    ----------
    sigma : float
        Growth rate, 1/(units of t) (NaN when not ok).
    sigma_err : float
        One-sigma error of ``sigma`` (serial-correlation corrected).
    t_start, t_stop : float
        The fitted window.
    decades : float
        ``log10`` of the amplitude's growth over the window (fitted line).
    n : int
        Samples fitted.
    ok : bool
    reason : str
        Empty when ok.
    """

    sigma: float
    sigma_err: float
    t_start: float
    t_stop: float
    decades: float
    n: int
    ok: bool
    reason: str = ""

    def as_dict(self) -> dict:
        return asdict(self)


def fit_growth_rate(t, a, *, t_min: float = -np.inf, a_min: float = 0.0,
                    a_max: float = np.inf, min_samples: int = 10,
                    min_decades: float = 0.5) -> Growth:
    """Growth rate of ``a(t) ~ exp(sigma t)`` over a window.

    The window holds the samples with ``t >= t_min`` and ``a > a_min`` up to
    the first sample (at or after ``t_min``) with ``a > a_max`` (the start of
    nonlinear saturation).

    Parameters
    ----------
    t, a : (n,) array_like
        Sample times (increasing) and amplitudes (> 0 where fitted).
    t_min : float
        Earliest time fitted (skip an initial transient).
    a_min, a_max : float
        Amplitude window (round-off floor, saturation ceiling).
    min_samples : int
        Fewer samples in the window: not ok.
    min_decades : float
        Less growth (or decay) than this many decades over the window: not ok
        (``sigma`` is still returned, with the reason).

    Returns
    -------
    Growth

    Raises
    ------
    ValueError
        ``t`` and ``a`` of different shapes, or ``t`` not increasing.
    """
    t = np.asarray(t, dtype=np.float64)
    a = np.asarray(a, dtype=np.float64)
    if t.shape != a.shape or t.ndim != 1:
        raise ValueError(f"t and a must be 1-D arrays of one shape, got {t.shape}, {a.shape}")
    if t.size > 1 and np.any(np.diff(t) <= 0):
        raise ValueError("t must be strictly increasing")
    nan = float("nan")
    after = t >= t_min
    over = np.flatnonzero(after & (a > a_max))
    stop = over[0] if over.size else t.size
    sel = np.zeros(t.size, bool)
    sel[:stop] = after[:stop] & (a[:stop] > a_min) & np.isfinite(a[:stop])
    n = int(sel.sum())
    if n < max(3, min_samples):
        return Growth(nan, nan, nan, nan, nan, n, False,
                      f"only {n} samples in the window (< {max(3, min_samples)})")
    tt, ya = t[sel], np.log(a[sel])
    A = np.column_stack([np.ones(n), tt - tt.mean()])
    coef, *_ = np.linalg.lstsq(A, ya, rcond=None)
    sigma = float(coef[1])
    r = ya - A @ coef
    dof = n - 2
    s2 = float(r @ r) / dof if dof > 0 else nan
    sxx = float(((tt - tt.mean()) ** 2).sum())
    err = np.sqrt(s2 / sxx) if sxx > 0 else nan
    if n > 3 and np.dot(r, r) > 0:
        rho = float(np.dot(r[1:], r[:-1]) / np.dot(r, r))
        rho = min(max(rho, 0.0), 0.999)
        err *= np.sqrt((1 + rho) / (1 - rho))
    decades = abs(sigma) * (tt[-1] - tt[0]) / np.log(10.0)
    ok = decades >= min_decades
    return Growth(sigma, float(err), float(tt[0]), float(tt[-1]), float(decades), n, ok,
                  "" if ok else f"the amplitude changes by only {decades:.2g} decades "
                                f"(< {min_decades:g}) over the window")


@dataclass(frozen=True)
class Extrapolation:
    """``T(h) = T0 + c h^p`` fitted to a mesh series.

    ``t0`` (the h -> 0 value) with ``t0_err`` (one sigma: the fit's parameter
    error combined with the spread between the fitted-order model and the
    fixed-order models ``p = 1`` and ``p = 2``); ``p`` the fitted order (NaN
    when fixed); ``models`` maps each model name to its ``T0``.
    """

    t0: float
    t0_err: float
    p: float
    c: float
    models: dict

    def as_dict(self) -> dict:
        return asdict(self)


def _design(h, p, groups):
    if groups is None:
        return np.column_stack([np.ones_like(h), h ** p])
    cols = [np.ones_like(h)] + [np.where(groups == g, h ** p, 0.0) for g in np.unique(groups)]
    return np.column_stack(cols)


def _fit_fixed(h, y, p, w, floor, groups=None):
    A = _design(h, p, groups)
    W = np.sqrt(w)
    coef, *_ = np.linalg.lstsq(A * W[:, None], y * W, rcond=None)
    r = (y - A @ coef) * W
    dof = h.size - A.shape[1]
    _, sv, vt = np.linalg.svd(A * W[:, None], full_matrices=False)
    cov = (vt.T / sv**2) @ vt       # = inv(A^T W A), positive semi-definite by construction
    # with known errors (weights 1/err^2) the reduced chi^2 only inflates the error
    s2 = float(r @ r) / dof if dof > 0 else np.inf
    if floor:
        s2 = max(s2, 1.0) if dof > 0 else 1.0
    return coef, np.sqrt(np.diag(cov) * s2)


def richardson(h, y, y_err=None, *, groups=None, p_bounds=(0.5, 4.0)) -> Extrapolation:
    """Extrapolate ``y(h)`` to ``h = 0`` with ``y = T0 + c h^p``.

    With ``groups`` (one label per point), several series share ``T0`` and ``p``
    but each has its own ``c`` (e.g. mesh series at different epsilon/h, which
    must converge to one limit); ``c`` is then the first group's.

    The order ``p`` is fitted (grid search over ``p_bounds``, weighted least
    squares in ``T0, c`` at each ``p``) when there are at least 4 points;
    ``T0`` is reported from that fit, with an error combining its parameter
    error and the spread of the ``p = 1`` and ``p = 2`` extrapolations
    (a systematic error of the model choice).

    Parameters
    ----------
    h : (n,) array_like
        Mesh sizes (> 0), n >= 3.
    y : (n,) array_like
        Values (e.g. periods).
    y_err : (n,) array_like, optional
        One-sigma errors of ``y`` (weights; default equal), finite and >= 0; an
        error of 0 is taken as a millionth of the smallest positive error (an
        exact value, not a zero weight); all 0 is the same as none given.

    Raises
    ------
    ValueError
        Fewer than 3 points, non-positive ``h``, non-finite ``h`` or ``y``, or
        ``y_err`` of another shape, negative or not finite.
    """
    h = np.asarray(h, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if h.size < 3 or h.shape != y.shape or np.any(h <= 0):
        raise ValueError("richardson needs >= 3 points with h > 0")
    if not (np.isfinite(h).all() and np.isfinite(y).all()):
        raise ValueError("richardson needs finite h and y")
    if y_err is not None:
        y_err = np.asarray(y_err, dtype=np.float64)
        if y_err.shape != y.shape or not np.isfinite(y_err).all() or np.any(y_err < 0):
            raise ValueError("y_err must be finite, >= 0 and have one value per point")
    if groups is not None:
        groups = np.asarray(groups)
        if groups.shape != h.shape:
            raise ValueError("groups must have one label per point")
    n_par = 2 if groups is None else 1 + np.unique(groups).size
    pos = np.empty(0) if y_err is None else y_err[y_err > 0]
    if y_err is not None and pos.size:
        w = 1.0 / np.maximum(y_err, 1e-6 * pos.min()) ** 2
    else:  # no errors, or all exactly 0: equal weights, the scatter sets the error
        w = np.ones_like(h)
    floor = y_err is not None and pos.size > 0
    models = {}
    for p in (1.0, 2.0):
        coef, _ = _fit_fixed(h, y, p, w, floor, groups)
        models[f"p={p:g}"] = float(coef[0])
    if h.size >= n_par + 2:
        ps = np.linspace(*p_bounds, 351)
        rss = []
        for p in ps:
            coef, _ = _fit_fixed(h, y, p, w, floor, groups)
            A = _design(h, p, groups)
            rss.append(float((w * (y - A @ coef) ** 2).sum()))
        p_fit = float(ps[int(np.argmin(rss))])
        coef, se = _fit_fixed(h, y, p_fit, w, floor, groups)
        models[f"p={p_fit:.2f} (fitted)"] = float(coef[0])
    else:
        p_fit = float("nan")
        coef, se = _fit_fixed(h, y, 2.0, w, floor, groups)
    t0 = float(coef[0])
    spread = max(abs(v - t0) for v in models.values())
    return Extrapolation(t0=t0, t0_err=float(np.hypot(se[0], spread)), p=p_fit,
                         c=float(coef[1]), models=models)
