"""Sub-pixel centres of a bright laser line, across the line.

Conventions
-----------
The image is indexed ``img[row, col]``; the centre of pixel ``j`` is at
coordinate ``j`` (so pixel ``j`` covers ``[j - 0.5, j + 0.5]``). The line is
assumed to run *along the rows* (it is "vertical", closer to the image's
vertical axis); its position is located *across*, i.e. along each row. A
horizontal line is handled by the caller on the transposed image
(:func:`detect_orientation` says which).

Three estimators, all with a local linear background (mean of ``bg_width``
pixels on both sides of the peak window), and all dropping rows with poor
contrast, a peak at the edge of the search interval, or no line:

``"centroid"``
    centroid of ``I - bg - thr_frac*A`` over the positive part of the
    ``2k+1`` window around the argmax (``A`` the peak above background). The
    level set is symmetric about a symmetric profile's centre, so a clipped
    (saturated) core does not bias it.
``"gaussian"``
    iterated weighted log-parabola fit (Guo's method) to the *unsaturated*
    pixels above ``thr_frac*A``: a Gaussian fit that ignores clipped pixels.
``"parabola3"``
    the classic 3-point parabola through the argmax and its neighbours. Fast
    and fine for unsaturated lines, **biased for a clipped core**; kept as a
    contrast, not for measurements.
``"steger"``
    Steger's (1998) Hessian ridge detector on Gaussian-smoothed derivatives
    with scale ``sigma`` (default: the line's Gaussian sigma), restricted to a
    band around the coarse line.

Layers: ``_row_peaks`` (numba kernel on plain arrays) with
``_row_peaks_numpy`` (plain NumPy reference, tested to agree) under
:func:`row_line_points` (validated public function).
"""

from __future__ import annotations

import math

import numpy as np

from ._cv import cv2
from ._numba_cache import njit
from ._parabola import solve_normal3
from ._validate import finite_positive

__all__ = ["METHODS", "DEFAULT_THR", "saturation_level", "row_line_points", "steger_line_points",
           "estimate_line_sigma", "profile_sigma", "saturated_row_fraction",
           "steger_band_points",
           "detect_orientation",
           "line_window"]

#: estimator name -> kernel code
METHODS = {"centroid": 0, "gaussian": 1, "parabola3": 2, "steger": 3}
#: default threshold fraction per row estimator (chosen on synthetic lines:
#: low pixel-locking error for the centroid, enough clipped-line tails for the fit)
DEFAULT_THR = {"centroid": 0.15, "gaussian": 0.05, "parabola3": 0.0}


def line_window(line_sigma_px: float) -> tuple[int, int]:
    """Half-width ``k`` of the peak window and width of each background strip.

    Parameters
    ----------
    line_sigma_px : float
        Gaussian sigma of the line profile across the line, in px.

    Returns
    -------
    (k, bg_width) : tuple of int
        The window is ``argmax ± k`` (``k = ceil(3 sigma)``, at least 2); the
        background is the mean of ``bg_width`` pixels on each side.
    """
    finite_positive("line_sigma_px", line_sigma_px)
    k = max(2, int(math.ceil(3.0 * line_sigma_px)))
    return k, max(2, int(math.ceil(line_sigma_px)))


@njit(cache=True, fastmath=True, error_model="numpy", inline="always")
def _one_row(img, r, a, b, sa, sb, k, bgw, sat, method, thr_frac):
    """Peak (position, amplitude) of row ``r``: argmax in ``[sa, sb)``, window in ``[a, b)``."""
    A_out = 0.0
    if b - a < 2 * k + 1 + bgw:
        return np.nan, A_out
    p = sa
    best = img[r, sa]
    for c in range(sa + 1, sb):
        v = img[r, c]
        if v > best:
            best = v
            p = c
    q = p  # end of a flat (saturated) top: centre the window on the plateau
    while q + 1 < b and img[r, q + 1] == best:
        q += 1
    w0 = p - k
    w1 = q + k
    if w0 < a or w1 >= b:
        return np.nan, A_out
    # local linear background from the strips on both sides of the window
    nl = 0
    sl = 0.0
    for c in range(max(a, w0 - bgw), w0):
        sl += img[r, c]
        nl += 1
    nr = 0
    sr = 0.0
    for c in range(w1 + 1, min(b, w1 + 1 + bgw)):
        sr += img[r, c]
        nr += 1
    if nl == 0 and nr == 0:
        return np.nan, A_out
    if nl > 0 and nr > 0:
        bl = sl / nl
        br = sr / nr
        xl = w0 - 0.5 * (nl + 1)
        xr = w1 + 0.5 * (nr + 1)
        slope = (br - bl) / (xr - xl)
        b0 = bl + slope * (p - xl)
    elif nl > 0:
        slope = 0.0
        b0 = sl / nl
    else:
        slope = 0.0
        b0 = sr / nr
    A = best - b0
    A_out = A
    if A <= 0.0:
        return np.nan, A_out
    if method == 2:  # 3-point parabola around the argmax (biased when clipped)
        l = img[r, p - 1] - 0.0
        m = best - 0.0
        rr = img[r, p + 1] - 0.0
        den = l - 2.0 * m + rr
        if den < 0.0:
            return p + 0.5 * (l - rr) / den, A_out
        return np.nan, A_out
    thr = thr_frac * A
    if method == 0:
        s0 = 0.0
        s1 = 0.0
        for c in range(w0, w1 + 1):
            v = img[r, c] - (b0 + slope * (c - p)) - thr
            if v > 0.0:
                s0 += v
                s1 += v * (c - p)
        if s0 > 0.0:
            return p + s1 / s0, A_out
        return np.nan, A_out
    # method 1: Guo's iterated weighted fit of ln(v) = c0 + c1 u + c2 u^2
    # on unsaturated pixels above thr; weights v^2, then fitted model^2
    c0 = 0.0
    c1 = 0.0
    c2 = 0.0
    good = True
    for it in range(3):
        s00 = 0.0; s01 = 0.0; s02 = 0.0; s03 = 0.0; s04 = 0.0
        t0 = 0.0; t1 = 0.0; t2 = 0.0
        cnt = 0
        for c in range(w0, w1 + 1):
            raw = img[r, c]
            if raw >= sat:
                continue
            v = raw - (b0 + slope * (c - p))
            if v <= thr:
                continue
            u = c - p + 0.0
            if it == 0:
                w = v * v
            else:
                f = math.exp(c0 + c1 * u + c2 * u * u)
                w = f * f
            lv = math.log(v)
            u2 = u * u
            s00 += w; s01 += w * u; s02 += w * u2; s03 += w * u2 * u; s04 += w * u2 * u2
            t0 += w * lv; t1 += w * lv * u; t2 += w * lv * u2
            cnt += 1
        if cnt < 3:
            good = False
            break
        c0, c1, c2 = solve_normal3(s00, s01, s02, s03, s04, t0, t1, t2)
        if not np.isfinite(c0):  # singular normal equations
            good = False
            break
        if c2 >= 0.0:
            good = False
            break
    if good:
        mu = -c1 / (2.0 * c2)
        if w0 - p <= mu <= w1 - p:
            return p + mu, A_out
    return np.nan, A_out


@njit(cache=True, fastmath=True, error_model="numpy")
def _row_peaks(img, r0, lo, hi, k, bgw, sat, method, thr_frac, pos, amp):
    """Per-row peak position (px, across) and amplitude above background.

    ``img`` (H, W) any real dtype; rows ``r0 + i`` searched in ``[lo[i], hi[i])``.
    Writes ``pos[i]`` (NaN where rejected) and ``amp[i]``.
    """
    for ii in range(lo.shape[0]):
        a = lo[ii]
        b = hi[ii]
        if b - a < 2 * k + 1 + bgw:
            pos[ii] = np.nan
            amp[ii] = 0.0
            continue
        pos[ii], amp[ii] = _one_row(img, r0 + ii, a, b, a, b, k, bgw, sat, method, thr_frac)


@njit(cache=True, fastmath=True, error_model="numpy")
def _row_peaks_tracked(img, r0, lo, hi, k, bgw, sat, method, thr_frac, band, min_amp,
                       pos, amp):
    """As :func:`_row_peaks`, but searching the argmax only within ``+-band`` px
    of the last accepted peak (amplitude >= ``min_amp``) of the neighbouring
    rows, sweeping from the middle row outwards; rows without such a
    neighbour are searched over their whole interval.
    """
    n = lo.shape[0]
    mid = n // 2
    for sweep in range(2):
        prev = -1.0
        since = 0
        if sweep == 0:
            i_start, i_stop, step = mid, n, 1
        else:
            i_start, i_stop, step = mid - 1, -1, -1
        for ii in range(i_start, i_stop, step):
            a = lo[ii]
            b = hi[ii]
            if b - a < 2 * k + 1 + bgw:
                pos[ii] = np.nan
                amp[ii] = 0.0
                since += 1
                continue
            if prev >= 0.0 and since <= 3:
                sa = max(a, int(prev) - band)
                sb = min(b, int(prev) + band + 1)
                if sb - sa < 1:
                    sa = a
                    sb = b
            else:
                sa = a
                sb = b
            p, A = _one_row(img, r0 + ii, a, b, sa, sb, k, bgw, sat, method, thr_frac)
            if sa != a or sb != b:
                # tracking lost (peak on the band's edge or weak): search the whole row
                if not (p == p) or A < min_amp or p <= sa + 0.5 or p >= sb - 1.5:
                    p, A = _one_row(img, r0 + ii, a, b, a, b, k, bgw, sat, method, thr_frac)
            pos[ii] = p
            amp[ii] = A
            if p == p and A >= min_amp:
                prev = p
                since = 0
            else:
                since += 1


def _row_peaks_numpy(img, r0, lo, hi, k, bgw, sat, method, thr_frac):
    """Plain NumPy reference of :func:`_row_peaks` (slow; for tests)."""
    n = len(lo)
    pos = np.full(n, np.nan)
    amp = np.zeros(n)
    for ii in range(n):
        a, b = int(lo[ii]), int(hi[ii])
        if b - a < 2 * k + 1 + bgw:
            continue
        row = img[r0 + ii].astype(np.float64)
        p = a + int(np.argmax(row[a:b]))
        q = p
        while q + 1 < b and row[q + 1] == row[p]:
            q += 1
        w0, w1 = p - k, q + k
        if w0 < a or w1 >= b:
            continue
        left = row[max(a, w0 - bgw):w0]
        right = row[w1 + 1:min(b, w1 + 1 + bgw)]
        if left.size and right.size:
            xl = w0 - 0.5 * (left.size + 1)
            xr = w1 + 0.5 * (right.size + 1)
            slope = (right.mean() - left.mean()) / (xr - xl)
            b0 = left.mean() + slope * (p - xl)
        elif left.size or right.size:
            slope, b0 = 0.0, (left if left.size else right).mean()
        else:
            continue
        A = row[p] - b0
        amp[ii] = A
        if A <= 0:
            continue
        u = np.arange(w0 - p, w1 - p + 1, dtype=np.float64)
        win = row[w0:w1 + 1]
        v = win - (b0 + slope * u)
        if method == 2:
            l, m, r = row[p - 1], row[p], row[p + 1]
            den = l - 2 * m + r
            if den < 0:
                pos[ii] = p + 0.5 * (l - r) / den
            continue
        thr = thr_frac * A
        if method == 0:
            wv = np.clip(v - thr, 0, None)
            if wv.sum() > 0:
                pos[ii] = p + (wv * u).sum() / wv.sum()
            continue
        sel = (win < sat) & (v > thr)
        if sel.sum() < 3:
            continue
        uu, vv = u[sel], v[sel]
        w = vv ** 2
        ok = True
        coef = np.zeros(3)
        for it in range(3):
            if it:
                w = np.exp(np.polyval(coef[::-1], uu)) ** 2
            V = np.vander(uu, 3, increasing=True)
            coef = np.linalg.solve(V.T @ (w[:, None] * V), V.T @ (w * np.log(vv)))
            if coef[2] >= 0:
                ok = False
                break
        if ok:
            mu = -coef[1] / (2 * coef[2])
            if w0 - p <= mu <= w1 - p:
                pos[ii] = p + mu
    return pos, amp


def saturation_level(dtype) -> float:
    """Full-scale value of an image dtype (255, 65535; ``inf`` for floats)."""
    dt = np.dtype(dtype)
    if dt.kind in "ui":
        return float(np.iinfo(dt).max)
    return math.inf


def row_line_points(img: np.ndarray, row0: int, lo: np.ndarray, hi: np.ndarray, *,
                    method: str = "centroid", line_sigma_px: float = 1.5,
                    thr_frac: float | None = None, saturation: float | None = None,
                    track: bool = False, min_amp: float = 0.0,
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Sub-pixel line centre in each row of ``img[row0:row0+len(lo)]``.

    Parameters
    ----------
    img : ndarray, shape (H, W)
        Grey image (uint8, uint16 or float).
    row0 : int
        First row analysed.
    lo, hi : ndarray of int, shape (n,)
        Search interval ``[lo[i], hi[i])`` (columns) of row ``row0 + i``, e.g.
        the chord of the disk shrunk by a margin.
    method : {"centroid", "gaussian", "parabola3"}
        Estimator, see the module docstring.
    line_sigma_px : float
        Expected Gaussian sigma of the line across, px (sets the window).
    thr_frac : float, optional
        Fraction of the peak amplitude subtracted (centroid) or used as lower
        cut (Gaussian fit), in [0, 1); default ``DEFAULT_THR[method]``.
    saturation : float, optional
        Pixels at or above it are treated as clipped (default: dtype full
        scale).
    track : bool
        Search each row's argmax only near the neighbouring rows' line (from
        the middle row outwards, falling back to the whole interval when the
        track is lost): same result on a clean line, several times faster,
        and not lured away by a brighter spot elsewhere on the row.
    min_amp : float
        Amplitude a peak needs to be followed by the tracker (grey levels).

    Returns
    -------
    pos : ndarray, shape (n,)
        Line centre (column, px) per row; NaN where no peak was accepted.
    amp : ndarray, shape (n,)
        Peak height above the local background (grey levels).
    """
    if img.ndim != 2:
        raise ValueError(f"img must be 2-D, got shape {img.shape}")
    if method not in METHODS or method == "steger":
        raise ValueError(f"row method must be centroid, gaussian or parabola3, got {method!r}")
    if thr_frac is None:
        thr_frac = DEFAULT_THR[method]
    if not 0.0 <= thr_frac < 1.0:
        raise ValueError(f"thr_frac must be in [0, 1), got {thr_frac}")
    lo = np.ascontiguousarray(lo, dtype=np.int64)
    hi = np.ascontiguousarray(hi, dtype=np.int64)
    if lo.shape != hi.shape or lo.ndim != 1:
        raise ValueError("lo and hi must be 1-D arrays of equal length")
    n = lo.shape[0]
    if row0 < 0 or row0 + n > img.shape[0]:
        raise ValueError(f"rows {row0}..{row0 + n} outside the image ({img.shape[0]} rows)")
    if n and (lo.min() < 0 or hi.max() > img.shape[1]):
        raise ValueError("search interval outside the image columns")
    k, bgw = line_window(line_sigma_px)
    sat = saturation_level(img.dtype) if saturation is None else float(saturation)
    pos = np.empty(n)
    amp = np.empty(n)
    if n:
        if track:
            _row_peaks_tracked(img, int(row0), lo, hi, k, bgw, sat, METHODS[method],
                               float(thr_frac), 2 * k + 2, float(min_amp), pos, amp)
        else:
            _row_peaks(img, int(row0), lo, hi, k, bgw, sat, METHODS[method], float(thr_frac),
                       pos, amp)
    return pos, amp


def _gauss_kernels(sigma: float):
    r = int(math.ceil(4 * sigma))
    x = np.arange(-r, r + 1, dtype=np.float64)
    g = np.exp(-x ** 2 / (2 * sigma ** 2))
    g /= g.sum()
    g1 = -x / sigma ** 2 * g
    g1 -= g1.mean()  # no response to a constant
    g1 /= (x * g1).sum()  # exact derivative of a linear ramp (sepFilter2D correlates)
    g2 = (x ** 2 / sigma ** 4 - 1 / sigma ** 2) * g
    g2 -= g2.mean()
    g2 /= 0.5 * (x ** 2 * g2).sum()  # exact second derivative of a parabola
    return g, g1, g2


def steger_line_points(img: np.ndarray, *, sigma: float, mask: np.ndarray | None = None,
                       min_strength: float | None = None, one_per_row: bool = True,
                       refine: int = 2,
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Steger's ridge points of a bright line.

    Parameters
    ----------
    img : ndarray, shape (H, W)
        Grey image (any dtype; converted to float32), typically a band around
        the line.
    sigma : float
        Scale of the Gaussian derivatives, px (for a Gaussian line profile
        of sigma ``s`` take ``sigma ~ s``; for a bar of half-width ``w``,
        ``sigma >= w / sqrt(3)``).
    mask : ndarray of bool, shape (H, W), optional
        Pixels allowed to carry a point (e.g. the disk shrunk by a margin).
    min_strength : float, optional
        Minimum ``-d2I/dn2`` (grey levels / px^2) of a ridge point; default
        25 % of the strongest response (in ``mask``).
    one_per_row : bool
        Keep only the point closest to its pixel in each image row (for a
        line that runs along the rows).
    refine : int
        Newton steps along the normal with bilinearly interpolated
        derivatives after Steger's one-step estimate (0: classic Steger).

    Returns
    -------
    rows, cols : ndarray, shape (n,)
        Sub-pixel ridge positions, px.
    strength : ndarray, shape (n,)
        ``-d2I/dn2`` at each point.
    """
    if img.ndim != 2:
        raise ValueError(f"img must be 2-D, got shape {img.shape}")
    if not sigma > 0:
        raise ValueError(f"sigma must be positive, got {sigma}")
    f = np.asarray(img, dtype=np.float32)
    g, g1, g2 = (k.astype(np.float32) for k in _gauss_kernels(sigma))
    bd = cv2.BORDER_REPLICATE
    rx = cv2.sepFilter2D(f, cv2.CV_32F, g1, g, borderType=bd)
    ry = cv2.sepFilter2D(f, cv2.CV_32F, g, g1, borderType=bd)
    rxx = cv2.sepFilter2D(f, cv2.CV_32F, g2, g, borderType=bd)
    ryy = cv2.sepFilter2D(f, cv2.CV_32F, g, g2, borderType=bd)
    rxy = cv2.sepFilter2D(f, cv2.CV_32F, g1, g1, borderType=bd)
    # eigenvalue of the Hessian with the largest magnitude (most negative for a bright ridge)
    tr = 0.5 * (rxx + ryy)
    disc = np.sqrt(0.25 * (rxx - ryy) ** 2 + rxy ** 2)
    lam = tr - disc  # the smaller eigenvalue
    strength = -lam
    if mask is not None and mask.shape != img.shape:
        raise ValueError("mask must have the image's shape")
    if min_strength is None:
        sm = strength if mask is None else strength[mask]
        min_strength = 0.25 * float(sm.max()) if sm.size else 0.0
    cand = strength > max(min_strength, 0.0)
    if mask is not None:
        cand &= mask
    r, c = np.nonzero(cand)
    if r.size == 0:
        e = np.empty(0)
        return e, e, e
    Rxx = rxx[r, c].astype(np.float64)
    Ryy = ryy[r, c].astype(np.float64)
    Rxy = rxy[r, c].astype(np.float64)
    L = lam[r, c].astype(np.float64)
    # eigenvector of lam: (rxy, lam - rxx) or (lam - ryy, rxy)
    nx1, ny1 = Rxy, L - Rxx
    nx2, ny2 = L - Ryy, Rxy
    use2 = np.hypot(nx2, ny2) > np.hypot(nx1, ny1)
    nx = np.where(use2, nx2, nx1)
    ny = np.where(use2, ny2, ny1)
    nn = np.hypot(nx, ny)
    nn[nn == 0] = 1.0
    nx /= nn
    ny /= nn
    gx, gy = rx[r, c].astype(np.float64), ry[r, c].astype(np.float64)
    dnn = Rxx * nx * nx + 2 * Rxy * nx * ny + Ryy * ny * ny
    t = -(gx * nx + gy * ny) / dnn
    # Newton refinement along n with bilinearly interpolated derivatives: the
    # one-step estimate from the pixel centre has a phase-dependent error when
    # the profile is far from its Taylor parabola (clipped, flat-topped lines)
    Hh, Ww = f.shape
    for _ in range(refine):
        yq = np.clip(r + t * ny, 0, Hh - 1.000001)
        xq = np.clip(c + t * nx, 0, Ww - 1.000001)
        y0 = np.floor(yq).astype(np.intp)
        x0 = np.floor(xq).astype(np.intp)
        fy, fx = yq - y0, xq - x0

        def bil(a, fy=fy, fx=fx, y0=y0, x0=x0):  # bound: called in this iteration only
            return ((1 - fy) * ((1 - fx) * a[y0, x0] + fx * a[y0, x0 + 1])
                    + fy * ((1 - fx) * a[y0 + 1, x0] + fx * a[y0 + 1, x0 + 1]))
        d1 = bil(rx) * nx + bil(ry) * ny
        d2 = bil(rxx) * nx * nx + 2 * bil(rxy) * nx * ny + bil(ryy) * ny * ny
        step = np.where(d2 < 0, -d1 / np.where(d2 < 0, d2, -1.0), 0.0)
        t = t + np.clip(step, -0.5, 0.5)
    px, py = t * nx, t * ny
    # Steger accepts |t n| <= 0.5; the one-step Newton estimate overshoots by a
    # few percent from half a pixel away, so a line centred on a pixel boundary
    # would be lost: accept up to 0.6 and keep, per row, the closest pixel.
    keep = (np.abs(px) <= 0.6) & (np.abs(py) <= 0.6) & (dnn < 0)
    r, c, px, py, t = r[keep], c[keep], px[keep], py[keep], np.abs(t[keep])
    st = strength[r, c].astype(np.float64)
    if one_per_row and r.size:
        order = np.lexsort((t, r))
        first = np.ones(order.size, bool)
        first[1:] = r[order][1:] != r[order][:-1]
        sel = order[first]
        r, c, px, py, st = r[sel], c[sel], px[sel], py[sel], st[sel]
    return r + py, c + px, st


def detect_orientation(img: np.ndarray, mask: np.ndarray | None = None, *,
                       tophat_px: int = 9) -> str:
    """Whether a bright line runs closer to the vertical or the horizontal.

    After a white top-hat, the brightest pixels (above halfway between the
    median and the maximum of the masked region) are taken as the line; the axis of their larger
    second moment is its direction.

    Parameters
    ----------
    img : ndarray, shape (H, W), uint8
        Grey image (a subsampled one is enough).
    mask : ndarray of uint8 or bool, shape (H, W), optional
        Where to look (e.g. the disk).
    tophat_px : int
        Kernel of the white top-hat applied first (px of ``img``): features
        narrower than it (the line) stay, the scene's slow variations go.

    Returns
    -------
    str
        ``"vertical"`` (line runs along the rows: located per row),
        ``"horizontal"`` (located per column), or ``""`` if no bright line.
    """
    if img.ndim != 2:
        raise ValueError(f"img must be 2-D, got shape {img.shape}")
    u8 = np.ascontiguousarray(img if img.dtype == np.uint8 else
                              np.clip(img, 0, 255).astype(np.uint8))
    m = None if mask is None else np.ascontiguousarray(mask, dtype=np.uint8)
    if m is not None and not m.any():
        return ""
    # a white top-hat keeps what is narrower than its kernel (the line) and drops the
    # slowly varying scene: a light disk under uneven light has bright parts as bright
    # as the line
    u8 = cv2.morphologyEx(u8, cv2.MORPH_TOPHAT,
                          cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (tophat_px, tophat_px)))
    lo_v, hi_v, _, _ = cv2.minMaxLoc(u8, mask=m)
    med = cv2.mean(u8, mask=m)[0] if m is not None else float(u8.mean())
    level = med + 0.5 * (hi_v - med)
    if hi_v - med < 4:
        return ""
    _, bright = cv2.threshold(u8, level, 1, cv2.THRESH_BINARY)
    if m is not None:
        bright &= (m > 0).astype(np.uint8)
    mo = cv2.moments(bright, binaryImage=True)
    if mo["m00"] < 3:
        return ""
    return "vertical" if mo["mu02"] >= mo["mu20"] else "horizontal"


def estimate_line_sigma(img: np.ndarray, rows: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                        *, n_rows: int = 8, half_window: int = 60) -> float:
    """Gaussian sigma of the line across it (px), from its full width at half maximum.

    On up to ``n_rows`` rows spread over the middle half of ``rows`` (searched in
    ``[lo, hi)``), a window of ``half_window`` px either side of the row's
    brightest pixel (lines up to a FWHM of about ``half_window`` px) is
    detrended by the straight line through the means of its end eighths,
    smoothed over 3 px; its maximum (at least 6 noise sigmas of the end
    eighths above their mean, the background) and the half-maximum crossings
    (interpolated) give the FWHM, ``sigma^2 = (FWHM / 2.355)^2 - 3/4`` (less
    the smoothing's and the pixels' own variance), the median over the rows
    (NaN unless a third of them give one). Needs no prior width, so it tells a
    line wider than the window assumed.

    Parameters
    ----------
    img : ndarray, shape (H, W)
    rows, lo, hi : ndarray of int, shape (n,)
        Row indices of ``img`` and their search intervals.

    Returns
    -------
    float
        NaN when no row has a peak above its median whose half-maximum
        crossings both lie inside the interval.
    """
    n = rows.size
    if n == 0:
        return math.nan
    pick = np.unique(np.linspace(n // 4, max(3 * n // 4 - 1, n // 4), n_rows).astype(int))
    out = []
    for i in pick:
        a, b = int(lo[i]), int(hi[i])
        if b - a < 8:
            continue
        row = img[int(rows[i]), a:b]
        j0 = int(np.argmax(row))
        # a window of +-half_window px about the brightest pixel: the line's
        # surroundings (and a cheap median)
        p = row[max(j0 - half_window, 0):j0 + half_window + 1].astype(np.float64)
        if p.size < 8:
            continue
        e = max(3, p.size // 8)  # uneven light: the straight line through both ends
        p -= np.linspace(p[:e].mean(), p[-e:].mean(), p.size)
        p[1:-1] = (p[:-2] + p[1:-1] + p[2:]) / 3.0
        j = int(np.argmax(p[1:-1])) + 1
        ends = np.concatenate([p[1:e], p[-e:-1]])
        base = float(ends.mean())  # the background, about 0 after the detrending
        noise = float(ends.std())
        amp = p[j] - base
        if not amp > max(6.0 * noise, 0.0) or amp <= 0:
            continue
        half = base + 0.5 * amp
        left = j
        while left > 0 and p[left] > half:
            left -= 1
        right = j
        while right < p.size - 1 and p[right] > half:
            right += 1
        if p[left] > half or p[right] > half:
            continue
        xl = left + (half - p[left]) / (p[left + 1] - p[left])
        xr = right - (half - p[right]) / (p[right - 1] - p[right])
        # less the 3-px smoothing's and the pixels' own variance (2/3 + 1/12 px^2)
        out.append(math.sqrt(max(((xr - xl) / 2.3548) ** 2 - 0.75, 0.0)))
    if len(out) < max(3, pick.size // 3):
        return math.nan
    return float(np.median(out))


def profile_sigma(img: np.ndarray, rows: np.ndarray, pos: np.ndarray, *,
                  half_window: int = 30) -> float:
    """Gaussian sigma of the line across it (px) from its mean profile along the line.

    The rows' profiles (``img[rows[i]]``) are aligned on the line's centres
    ``pos`` (px, sub-pixel: linear interpolation) within ``+-half_window`` px and
    averaged; the mean profile's FWHM (less its detrended background, half-max
    crossings interpolated) gives ``sigma^2 = (FWHM / 2.355)^2 - 1/12`` (less the
    pixels' own variance). The average of many rows holds where single rows are
    too noisy for :func:`estimate_line_sigma`, so a line that was found always has an
    estimate.

    Returns
    -------
    float
        NaN only without points or when the mean profile has no peak inside the window.
    """
    rows = np.asarray(rows, np.int64)
    pos = np.asarray(pos, float)
    ok = np.isfinite(pos)
    rows, pos = rows[ok], pos[ok]
    if rows.size == 0:
        return math.nan
    W = img.shape[1]
    u = np.arange(-half_window, half_window + 1, dtype=float)
    acc = np.zeros(u.size)
    cnt = np.zeros(u.size)
    for r, p in zip(rows, pos, strict=True):
        x = p + u
        inside = (x >= 0) & (x <= W - 1)
        if not inside.any():
            continue
        acc[inside] += np.interp(x[inside], np.arange(W), img[int(r)].astype(np.float64))
        cnt[inside] += 1
    good = cnt > 0.5 * rows.size
    if good.sum() < 8:
        return math.nan
    prof = acc[good] / cnt[good]
    e = max(2, prof.size // 8)
    prof = prof - np.linspace(prof[:e].mean(), prof[-e:].mean(), prof.size)
    j = int(np.argmax(prof))
    amp = prof[j]
    if not amp > 0:
        return math.nan
    half = 0.5 * amp
    left = j
    while left > 0 and prof[left] > half:
        left -= 1
    right = j
    while right < prof.size - 1 and prof[right] > half:
        right += 1
    if prof[left] > half or prof[right] > half:
        return math.nan
    xl = left + (half - prof[left]) / (prof[left + 1] - prof[left])
    xr = right - (half - prof[right]) / (prof[right - 1] - prof[right])
    return math.sqrt(max(((xr - xl) / 2.3548) ** 2 - 1.0 / 12.0, 0.0))


def saturated_row_fraction(g, rows, lo, hi, full) -> float:
    """Fraction of the searched rows whose brightest pixel is at full scale."""
    if not math.isfinite(full) or rows.size == 0:
        return 0.0
    n_sat = 0
    for r, a, b in zip(rows, lo, hi, strict=True):
        if b > a and g[r, a:b].max() >= full:
            n_sat += 1
    return n_sat / rows.size


def steger_band_points(g, rows, lo, hi, pos, good, k, sigma):
    """Steger ridge points in a band of +-k px around the coarse per-row line."""
    r_idx = rows[good]
    p = pos[good]
    c_lo = max(int(np.floor(p.min())) - 2 * k - 4 * int(math.ceil(sigma)), 0)
    c_hi = min(int(np.ceil(p.max())) + 2 * k + 4 * int(math.ceil(sigma)) + 1, g.shape[1])
    r_lo, r_hi = int(rows[0]), int(rows[-1]) + 1
    band = g[r_lo:r_hi, c_lo:c_hi]
    coarse = np.interp(np.arange(r_lo, r_hi), r_idx, p)  # per band row
    cols = np.arange(c_lo, c_hi)[None, :]
    mask = np.abs(cols - coarse[:, None]) <= k
    mask &= (cols >= lo[:, None]) & (cols < hi[:, None])
    # only rows the coarse pass accepted (drops gaps, reflections, low contrast)
    ok_row = np.zeros(r_hi - r_lo, bool)
    ok_row[r_idx - r_lo] = True
    mask &= ok_row[:, None]
    rr, cc, _ = steger_line_points(band, sigma=sigma, mask=mask)
    return rr + r_lo, cc + c_lo
