"""Numba kernel of the disk-rim search along radial rays, and its NumPy reference.

For ray ``k`` (angle ``2 pi k / n``) from ``(cx, cy)`` the image is sampled
bilinearly at radii ``r0 + i`` (i = 0 .. m-1, 1 px apart); the rise
``d_i = p[i+1] + p[i+2] - p[i-1] - p[i]`` (a smoothed derivative, centred at
``r0 + i + 0.5``) is maximised over the samples inside the frame, and the
maximum is refined by a parabola through its neighbours. Outputs per ray: the
rim radius (NaN if none) and the rise.
"""

from __future__ import annotations

import math

import numpy as np

from ._numba_cache import njit

__all__ = ["rim_points", "rim_points_numpy", "circle_fit", "circle_fit_numpy"]


@njit(cache=True, fastmath=True, error_model="numpy")
def _rim_points(img, cx, cy, r0, m, n_rays, out_r, out_peak):
    H, W = img.shape
    prof = np.empty(m)
    d = np.empty(m)
    for k in range(n_rays):
        t = 2.0 * math.pi * k / n_rays
        c = math.cos(t)
        s = math.sin(t)
        for i in range(m):
            rr = r0 + i
            x = cx + c * rr
            y = cy + s * rr
            if x < 0.0 or y < 0.0 or x > W - 1.001 or y > H - 1.001:
                prof[i] = np.nan
                continue
            x0 = int(x)
            y0 = int(y)
            fx = x - x0
            fy = y - y0
            prof[i] = ((1.0 - fy) * ((1.0 - fx) * img[y0, x0] + fx * img[y0, x0 + 1])
                       + fy * ((1.0 - fx) * img[y0 + 1, x0] + fx * img[y0 + 1, x0 + 1]))
        best = -np.inf
        bi = -1
        for i in range(m):
            d[i] = np.nan
        for i in range(1, m - 2):
            v = prof[i + 1] + prof[i + 2] - prof[i - 1] - prof[i]
            d[i] = v
            if v > best:  # False for NaN
                best = v
                bi = i
        if bi < 2 or bi > m - 4:
            out_r[k] = np.nan
            out_peak[k] = best
            continue
        a = d[bi - 1]
        b = d[bi]
        cc = d[bi + 1]
        frac = 0.0
        den = a - 2.0 * b + cc
        if den < 0.0:
            frac = 0.5 * (a - cc) / den
            if frac > 0.5:
                frac = 0.5
            elif frac < -0.5:
                frac = -0.5
        out_r[k] = r0 + bi + 0.5 + frac
        out_peak[k] = best


def rim_points_numpy(img, cx, cy, r0, m, n_rays):
    """Plain NumPy reference of :func:`rim_points` (for tests)."""
    H, W = img.shape
    t = 2.0 * np.pi * np.arange(n_rays) / n_rays
    rr = r0 + np.arange(m, dtype=np.float64)
    X = cx + np.cos(t)[:, None] * rr[None, :]
    Y = cy + np.sin(t)[:, None] * rr[None, :]
    inside = (X >= 0) & (Y >= 0) & (X <= W - 1.001) & (Y <= H - 1.001)
    Xc, Yc = np.where(inside, X, 0.0), np.where(inside, Y, 0.0)
    x0, y0 = Xc.astype(np.intp), Yc.astype(np.intp)
    fx, fy = Xc - x0, Yc - y0
    f = img.astype(np.float64)
    p = ((1 - fy) * ((1 - fx) * f[y0, x0] + fx * f[y0, x0 + 1])
         + fy * ((1 - fx) * f[y0 + 1, x0] + fx * f[y0 + 1, x0 + 1]))
    p = np.where(inside, p, np.nan)
    d = np.full((n_rays, m), np.nan)
    d[:, 1:m - 2] = p[:, 2:m - 1] + p[:, 3:m] - p[:, 0:m - 3] - p[:, 1:m - 2]
    out_r = np.full(n_rays, np.nan)
    out_peak = np.full(n_rays, -np.inf)
    for k in range(n_rays):
        dk = np.where(np.isnan(d[k]), -np.inf, d[k])
        if not np.isfinite(dk).any():
            continue
        bi = int(np.argmax(dk))
        out_peak[k] = dk[bi]
        if bi < 2 or bi > m - 4:
            continue
        a, b, c = d[k, bi - 1], d[k, bi], d[k, bi + 1]
        den = a - 2 * b + c
        frac = float(np.clip(0.5 * (a - c) / den, -0.5, 0.5)) if den < 0 else 0.0
        out_r[k] = r0 + bi + 0.5 + frac
    return out_r, out_peak


def rim_points(img: np.ndarray, cx: float, cy: float, r0: float, m: int, n_rays: int):
    """Rim radius and rise along ``n_rays`` rays (see the module docstring).

    Parameters
    ----------
    img : ndarray, shape (H, W)
        Grey frame (uint8, uint16 or float).
    cx, cy : float
        Ray origin, px.
    r0 : float
        First radius sampled, px (>= 0).
    m : int
        Samples per ray (1 px apart), >= 6.
    n_rays : int

    Returns
    -------
    r : ndarray, shape (n_rays,)
        Rim radius per ray, px (NaN where none inside the frame).
    rise : ndarray, shape (n_rays,)
        The smoothed rise at it (grey levels over 2 px).
    """
    if img.ndim != 2:
        raise ValueError(f"img must be 2-D, got shape {img.shape}")
    if m < 6 or n_rays < 1 or r0 < 0:
        raise ValueError(f"need m >= 6, n_rays >= 1, r0 >= 0 (got {m}, {n_rays}, {r0})")
    out_r = np.empty(int(n_rays))
    out_p = np.empty(int(n_rays))
    _rim_points(np.ascontiguousarray(img), float(cx), float(cy), float(r0), int(m), int(n_rays),
                out_r, out_p)
    return out_r, out_p


@njit(cache=True, error_model="numpy")
def _circle_fit(px, py, ok, cx, cy, n_iter, min_pts, out):
    """Kasa circle fit with robust rejection; writes (cx, cy, r) to ``out`` (NaN: failed)."""
    n = px.shape[0]
    sel = ok.copy()
    out[0] = np.nan
    out[1] = np.nan
    out[2] = np.nan
    res = np.empty(n)
    for _ in range(n_iter):
        cnt = 0
        M = np.zeros((3, 3))
        v = np.zeros(3)
        for i in range(n):
            if sel[i]:
                x = px[i] - cx
                y = py[i] - cy
                z = x * x + y * y
                M[0, 0] += x * x
                M[0, 1] += x * y
                M[0, 2] += x
                M[1, 1] += y * y
                M[1, 2] += y
                M[2, 2] += 1.0
                v[0] += x * z
                v[1] += y * z
                v[2] += z
                cnt += 1
        if cnt < min_pts:
            out[0] = np.nan
            return
        M[1, 0] = M[0, 1]
        M[2, 0] = M[0, 2]
        M[2, 1] = M[1, 2]
        if abs(np.linalg.det(M)) < 1e-12:
            out[0] = np.nan
            return
        sol = np.linalg.solve(M, v)
        fcx = 0.5 * sol[0]
        fcy = 0.5 * sol[1]
        r2 = sol[2] + fcx * fcx + fcy * fcy
        if not r2 > 0.0:
            out[0] = np.nan
            return
        out[0] = fcx + cx
        out[1] = fcy + cy
        out[2] = math.sqrt(r2)
        absr = np.empty(cnt)
        j = 0
        for i in range(n):
            res[i] = abs(math.hypot(px[i] - out[0], py[i] - out[1]) - out[2])
            if sel[i]:
                absr[j] = res[i]
                j += 1
        lim = max(3.0 * 1.4826 * np.median(absr), 0.5)
        for i in range(n):
            sel[i] = ok[i] and res[i] <= lim


def circle_fit_numpy(px, py, ok, cx, cy, n_iter=3, min_pts=12):
    """Plain NumPy reference of :func:`circle_fit`."""
    sel = ok.copy()
    fit = (np.nan, np.nan, np.nan)
    for _ in range(n_iter):
        if sel.sum() < min_pts:
            return (np.nan, np.nan, np.nan)
        x, y = px[sel] - cx, py[sel] - cy
        A = np.stack([x, y, np.ones_like(x)], 1)
        sol = np.linalg.solve(A.T @ A, A.T @ (x * x + y * y))
        fcx, fcy = 0.5 * sol[0], 0.5 * sol[1]
        r2 = sol[2] + fcx ** 2 + fcy ** 2
        if not r2 > 0:
            return (np.nan, np.nan, np.nan)
        fit = (fcx + cx, fcy + cy, math.sqrt(r2))
        res = np.abs(np.hypot(px - fit[0], py - fit[1]) - fit[2])
        lim = max(3.0 * 1.4826 * np.median(res[sel]), 0.5)
        sel = ok & (res <= lim)
    return fit


def circle_fit(px, py, ok, cx, cy, *, n_iter: int = 3, min_pts: int = 12):
    """Circle through points ``(px, py)[ok]``: algebraic (Kasa) fit, then points off by
    more than 3 robust sigmas (at least 0.5 px) dropped and refitted, ``n_iter`` times.

    Returns
    -------
    (cx, cy, r) : tuple of float
        NaNs when fewer than ``min_pts`` points remain or the fit is degenerate.
    """
    out = np.empty(3)
    _circle_fit(np.ascontiguousarray(px, np.float64), np.ascontiguousarray(py, np.float64),
                np.ascontiguousarray(ok, np.bool_), float(cx), float(cy), int(n_iter),
                int(min_pts), out)
    return float(out[0]), float(out[1]), float(out[2])
