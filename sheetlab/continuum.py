"""Continuum limits of mesh series, with an error bar from the fit forms and meshes used.

A quantity ``y(h)`` computed on meshes of spacing ``h`` (a threshold, a growth
rate, a period) is extrapolated to ``h = 0`` by ``y = y0 + c h^p``. One fit's
formal error says little when the order ``p`` is not known (the disk's
edge-singular traction, smoothed over ``eps ~ h``, gives orders near 1/2, the
elastic discretization 1 or 2) or when the coarse meshes are not yet in the
asymptotic range. :func:`continuum_limit` therefore fits every admissible
*form* -- ``p`` fixed at 1/2, 1 and 2, and ``p`` fitted (at least 4 points) --
on every *subset* of the finest meshes (the finest ``k`` for ``k`` from 2 or 3
up to all), and reports

- ``value``: the fit with the fitted order on all points where there are 4 or
  more, else the median of the candidates;
- ``error``: the largest distance of a candidate from ``value``, combined with
  that fit's formal error (so the interval spans the fit forms and the choice of
  meshes, not only one fit's noise);
- ``candidates``: every (form, meshes) -> limit, for the record.

A candidate is admissible when its residual is consistent with the others:
fits of 4 or more points (2 or more degrees of freedom) are dropped when their
RMS residual exceeds 10 times that of the best fixed order on the same points
plus the RMS of ``y_err`` (the fitted order is always kept); fits of 3 and 2
points (too few to judge a form) are kept for the fixed orders the finest four
points admit (all of them when there are
fewer than four), and the exact 3-point fitted order when it lies inside
``ORDER_BOUNDS``. A form the data contradict does not widen the bar.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize_scalar

__all__ = ["ContinuumLimit", "continuum_limit", "continuum_limit_2d"]

#: Fixed orders tried by :func:`continuum_limit`.
FIXED_ORDERS = (0.5, 1.0, 2.0)
#: A fit whose RMS residual exceeds this multiple of the best form's (plus the noise) is rejected.
REJECT = 10.0
#: The range of the fitted order (the edge singularity's 1/2 lies inside it).
ORDER_BOUNDS = (0.4, 3.0)


@dataclass(frozen=True)
class ContinuumLimit:
    """A value extrapolated to ``h -> 0`` (see the module docstring).

    Attributes
    ----------
    value, error : float
        The limit and its error bar (half-width; the spread over fit forms and
        meshes combined with the central fit's formal error).
    order : float
        The fitted order ``p`` of the central fit (NaN with fewer than 4 points).
    h_min : float
        The finest spacing used.
    n_points : int
        Meshes in the series.
    candidates : dict
        ``"p=<p> on <k> finest" -> limit`` for every admissible candidate.
    asymptotic : bool
        False when the series does not look like a convergent power law on
        these meshes: its steps change sign, or a fitted order lies on a bound
        of ``ORDER_BOUNDS`` (the data ask for an order outside it); the value is
        then not a continuum limit, whatever its error bar says (``note``).
    note : str
        Why ``asymptotic`` is False ("" otherwise).
    """

    value: float
    error: float
    order: float
    h_min: float
    n_points: int
    candidates: dict = field(default_factory=dict)
    asymptotic: bool = True
    note: str = ""

    @property
    def interval(self) -> tuple[float, float]:
        """``(value - error, value + error)``."""
        return (self.value - self.error, self.value + self.error)


def _fit(h, y, w, p, *, known=False, extra=0):
    """Weighted least squares of ``y = y0 + c h^p``: (y0, error of y0, rms residual).

    ``known``: the weights are inverse variances, and the error is the larger of
    the one they propagate and the residual-scaled one; ``extra``: parameters
    fitted outside (the order), taken off the degrees of freedom.
    """
    a = np.column_stack([np.ones_like(h), h ** p])
    sw = np.sqrt(w)
    coef, *_ = np.linalg.lstsq(a * sw[:, None], y * sw, rcond=None)
    res = y - a @ coef
    dof = len(h) - 2 - extra
    rms = float(np.sqrt(np.mean(res ** 2))) if len(h) else 0.0
    inv = np.linalg.pinv((a * w[:, None]).T @ a)
    var = float(inv[0, 0]) if known else 0.0
    if dof > 0:
        var = max(var, float(inv[0, 0]) * float((w * res ** 2).sum() / dof))
    return float(coef[0]), float(np.sqrt(max(var, 0.0))), rms


def _fit_order(h, y, w, bounds=None, known=False):
    """The order that minimises the weighted residual; (y0, se, rms, p)."""
    bounds = ORDER_BOUNDS if bounds is None else bounds
    ps = np.linspace(*bounds, 131)
    rms = [_fit(h, y, w, p)[2] for p in ps]
    i = int(np.argmin(rms))
    lo, hi = ps[max(i - 1, 0)], ps[min(i + 1, ps.size - 1)]
    p = float(minimize_scalar(lambda q: _fit(h, y, w, q)[2], bounds=(lo, hi),
                              method="bounded", options={"xatol": 1e-6}).x)
    if rms[i] < _fit(h, y, w, p)[2]:
        p = float(ps[i])
    return (*_fit(h, y, w, p, known=known, extra=1), p)


def continuum_limit(h: Sequence[float], y: Sequence[float], *,
                    y_err: Sequence[float] | None = None,
                    orders: Sequence[float] = FIXED_ORDERS) -> ContinuumLimit:
    """Extrapolate ``y(h)`` to ``h = 0`` over fit forms and mesh subsets.

    Parameters
    ----------
    h : (n,) array_like
        Mesh spacings (> 0, distinct), n >= 2.
    y : (n,) array_like
        Values on those meshes.
    y_err : (n,) array_like, optional
        One-sigma errors of ``y`` (>= 0): weights, and the floor of the
        residual test that admits a form.
    orders : sequence of float
        Fixed orders to try (besides the fitted one).

    Returns
    -------
    ContinuumLimit

    Raises
    ------
    ValueError
        Fewer than 2 points, non-positive or repeated ``h``, non-finite values.
    """
    h = np.asarray(h, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if h.ndim != 1 or h.shape != y.shape or h.size < 2:
        raise ValueError("continuum_limit needs >= 2 points, one y per h")
    if not (np.isfinite(h).all() and np.isfinite(y).all()) or np.any(h <= 0):
        raise ValueError("continuum_limit needs finite y and finite h > 0")
    if np.unique(h).size != h.size:
        raise ValueError("continuum_limit needs distinct h")
    err = np.zeros_like(h) if y_err is None else np.asarray(y_err, dtype=np.float64)
    if err.shape != h.shape or not np.isfinite(err).all() or np.any(err < 0):
        raise ValueError("y_err must be finite, >= 0, one per point")
    order = np.argsort(h)
    h, y, err = h[order], y[order], err[order]
    pos = err[err > 0]
    w = 1.0 / np.maximum(err, 1e-6 * pos.min()) ** 2 if pos.size else np.ones_like(h)
    known = bool(pos.size)
    if not len(orders) or min(orders) <= 0:
        raise ValueError("orders must be a non-empty list of positive numbers")
    notes = []
    steps = np.diff(y)
    if np.any(steps[:-1] * steps[1:] < 0):
        notes.append("the steps between meshes change sign")
    cand: dict[str, float] = {}
    cand_se: list[float] = []
    central = None
    n = h.size
    admitted = {f"p={p:g}" for p in orders}   # fixed orders the 4 finest points do not reject
    for k in range(n, 1, -1):
        hk, yk, wk, ek = h[:k], y[:k], w[:k], err[:k]
        fits = {f"p={p:g}": _fit(hk, yk, wk, p, known=known) for p in orders}
        if k >= 3:
            y0, se, rms, p = _fit_order(hk, yk, wk, known=known)
            at_bound = min(abs(p - ORDER_BOUNDS[0]), abs(p - ORDER_BOUNDS[1])) < 1e-3
            if at_bound and (k == n or k == 3):
                notes.append(f"the order fitted on the {'finest 3' if k == 3 else 'all'} "
                             f"points lies on the bound {p:.2f}")
            if k >= 4 or not at_bound:
                fits[f"p={p:.2f} (fitted)"] = (y0, se, rms)
            if k == n and k >= 4:
                central = (y0, se, p)
        if k >= 4:   # residuals with >= 2 degrees of freedom: a contradicted form is dropped
            # the fixed orders are judged against the best fixed order (the fitted order
            # always fits best and is kept)
            best = min(f[2] for lab, f in fits.items() if "fitted" not in lab)
            floor = float(np.sqrt(np.mean(ek ** 2)))
            fits = {lab: f for lab, f in fits.items()
                    if "fitted" in lab or f[2] <= REJECT * best + floor}
            if k == 4:
                admitted = {lab for lab in fits if "fitted" not in lab}
        else:        # 3 or 2 points: the orders the finest four admit (all, with fewer points)
            fits = {lab: f for lab, f in fits.items() if lab in admitted or "fitted" in lab}
        for lab, f in fits.items():
            cand[f"{lab} on {k} finest"] = f[0]
            cand_se.append(f[1])
    if central is None:
        value, se, p_fit = float(np.median(list(cand.values()))), 0.0, float("nan")
    else:
        value, se, p_fit = central
    # the formal error of every admitted candidate counts, not only the central one's
    spread = max(abs(v - value) for v in cand.values())
    return ContinuumLimit(value=float(value), error=float(np.hypot(spread, max(se, *cand_se))),
                          order=p_fit, h_min=float(h[0]), n_points=int(n), candidates=cand,
                          asymptotic=not notes, note="; ".join(dict.fromkeys(notes)))


def _fit2(h, e, y, p, q):
    a = np.column_stack([np.ones_like(h), e ** p, h ** q])
    coef, *_ = np.linalg.lstsq(a, y, rcond=None)
    res = y - a @ coef
    dof = len(y) - 3
    rms = float(np.sqrt(np.mean(res ** 2)))
    se = 0.0
    if dof > 0:
        cov = np.linalg.pinv(a.T @ a) * float((res ** 2).sum() / dof)
        se = float(np.sqrt(max(cov[0, 0], 0.0)))
    return float(coef[0]), se, rms


def continuum_limit_2d(h: Sequence[float], eps: Sequence[float], y: Sequence[float], *,
                       eps_orders: Sequence[float] = (0.5, 1.0),
                       h_orders: Sequence[float] = (1.0, 2.0)) -> ContinuumLimit:
    """Extrapolate ``y(h, eps)`` to ``h = eps = 0`` with ``y = y0 + a eps^p + b h^q``.

    The mesh and the regularization are separate errors (a regularized
    Stokeslet's error goes with ``eps``, the discretization's with ``h``); a
    set of runs that varies both (a mesh series at fixed ``eps/h``, ``eps/h``
    series at fixed meshes, ``h`` refined at fixed ``eps``) fixes both terms.
    Candidates: every ``(p, q)`` of ``eps_orders x h_orders`` and the best
    ``(p, q)`` on a grid (``p`` in [0.25, 2], ``q`` in [0.5, 3]), on all points
    and on the points with the finer half of ``h``; fixed pairs whose RMS
    residual exceeds 10 times the best fixed pair's are dropped. ``value`` is
    the fitted-order fit on all points, ``error`` the largest distance of a
    candidate from it combined with its formal error. ``order`` reports ``p``
    (the regularization's order).

    Parameters
    ----------
    h, eps : (n,) array_like
        Mesh spacing and regularization of each run (> 0), n >= 6.
    y : (n,) array_like
        The values.
    """
    h = np.asarray(h, dtype=np.float64)
    e = np.asarray(eps, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if not (h.shape == e.shape == y.shape and h.ndim == 1 and h.size >= 6):
        raise ValueError("continuum_limit_2d needs >= 6 points, one h, eps and y each")
    if not (np.isfinite(h).all() and np.isfinite(e).all() and np.isfinite(y).all()):
        raise ValueError("continuum_limit_2d needs finite values")
    if np.any(h <= 0) or np.any(e <= 0):
        raise ValueError("continuum_limit_2d needs h > 0 and eps > 0")
    if np.unique(np.round(e / h, 9)).size < 2 or np.unique(h).size < 3:
        raise ValueError("continuum_limit_2d needs >= 3 meshes and >= 2 values of eps/h")
    subsets = {"all": np.ones(h.size, bool), "finer half": h <= np.median(h)}
    cand: dict[str, float] = {}
    central = None
    for name, m in subsets.items():
        if m.sum() < 5 or np.unique(np.round(e[m] / h[m], 9)).size < 2:
            continue
        hs, es, ys = h[m], e[m], y[m]
        fits = {f"p={p:g}, q={q:g}": _fit2(hs, es, ys, p, q) for p in eps_orders
                for q in h_orders}
        best = min(f[2] for f in fits.values())
        fits = {lab: f for lab, f in fits.items() if f[2] <= REJECT * best}
        grid = [(_fit2(hs, es, ys, p, q), p, q) for p in np.linspace(0.25, 2.0, 36)
                for q in np.linspace(0.5, 3.0, 26)]
        (y0, se, rms), p, q = min(grid, key=lambda g: g[0][2])
        fits[f"p={p:.2f}, q={q:.2f} (fitted)"] = (y0, se, rms)
        if name == "all":
            central = (y0, se, p)
        for lab, f in fits.items():
            cand[f"{lab} on {name}"] = f[0]
    value, se, p_fit = central
    spread = max(abs(v - value) for v in cand.values())
    return ContinuumLimit(value=float(value), error=float(np.hypot(spread, se)),
                          order=float(p_fit), h_min=float(h.min()), n_points=int(h.size),
                          candidates=cand)
