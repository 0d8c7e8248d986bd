"""Find the dark disk in a frame: centre and radius in px.

The frame is subsampled (every ``step``-th pixel), thresholded with Otsu's
method, closed morphologically (so the bright laser line crossing the disk
does not cut it in two), and the largest dark connected region is taken; its
filled outline gives the area (radius ``sqrt(A/pi)``) and the centroid.
Frames without contrast (all black, all white) or without a round dark region
of plausible size give ``Disk(ok=False, reason=...)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._cv import cv2
from ._rim_kernels import circle_fit, rim_points
from .bitdepth import to_uint8

__all__ = ["Disk", "find_disk", "refine_rim", "to_uint8"]


@dataclass(frozen=True)
class Disk:
    """A disk found in a frame (or why not).

    Attributes
    ----------
    ok : bool
    reason : str
    cx_px, cy_px : float
        Centre (column, row), px, full-frame coordinates.
    r_px : float
        Equivalent radius ``sqrt(area/pi)``, px.
    dark_level, bright_level : float
        Mean grey levels (8-bit scale) of the disk and of the background.
    cut_by_edge : bool
        The disk runs off the frame (or region of interest): its circle was
        fitted to the visible part of the rim only.
    light : bool
        A light disk on a darker background (looked for when no round dark
        region is found); ``dark_level`` is then the disk's (brighter) level.
    axes_px : (float, float)
        Semi-axes of the rim's ellipse, px, when the rim is an ellipse rather
        than a circle (a bent disk seen from above is foreshortened across its
        bend); ``r_px`` is then ``sqrt(a b)`` (the circle of the same area).
        NaN for a circular rim.
    angle_deg : float
        Direction of the first semi-axis, degrees from the image's x axis
        towards +y (NaN for a circular rim).
    """
    ok: bool
    reason: str = ""
    cx_px: float = math.nan
    cy_px: float = math.nan
    r_px: float = math.nan
    dark_level: float = math.nan
    bright_level: float = math.nan
    cut_by_edge: bool = False
    light: bool = False
    axes_px: tuple[float, float] = (math.nan, math.nan)
    angle_deg: float = math.nan

    @property
    def elliptic(self) -> bool:
        """The rim was fitted by an ellipse (see ``axes_px``)."""
        return bool(math.isfinite(self.angle_deg))

    def half_chords(self, dy, margin: float, *, transpose: bool = False) -> np.ndarray:
        """Half-widths and centres of the disk's chords at offsets ``dy`` from its centre.

        Parameters
        ----------
        dy : ndarray, shape (n,)
            Offsets (px) along the line's direction from the centre (rows for a
            vertical line; columns with ``transpose``).
        margin : float
            The rim is moved in by this much (px).

        Returns
        -------
        (lo, hi) : ndarray, shape (n,)
            Offsets across (px) of the chord's ends, from the centre; ``lo > hi``
            where the offset misses the shrunk disk. A circle of ``r_px -
            margin`` for a circular rim; the ellipse (semi-axes less the margin)
            cut with that circle for an elliptic one.
        """
        dy = np.asarray(dy, float)
        rm = self.r_px - margin
        h = np.sqrt(np.maximum(rm * rm - dy * dy, 0.0))
        h = np.where(np.abs(dy) <= rm, h, -1.0)
        lo, hi = -h, h
        if not self.elliptic:
            return lo, hi
        a, b = self.axes_px[0] - margin, self.axes_px[1] - margin
        th = math.radians(self.angle_deg)
        c, s_ = math.cos(th), math.sin(th)
        if transpose:
            c, s_ = s_, c
        # (dx c + dy s)^2 / a^2 + (dy c - dx s)^2 / b^2 = 1, solved for dx (across)
        qa = c * c / (a * a) + s_ * s_ / (b * b)
        qb = 2.0 * dy * c * s_ * (1.0 / (a * a) - 1.0 / (b * b))
        qc = dy * dy * (s_ * s_ / (a * a) + c * c / (b * b)) - 1.0
        disc = qb * qb - 4.0 * qa * qc
        r = np.sqrt(np.maximum(disc, 0.0))
        e_lo, e_hi = (-qb - r) / (2 * qa), (-qb + r) / (2 * qa)
        e_lo = np.where(disc >= 0, e_lo, 1.0)
        e_hi = np.where(disc >= 0, e_hi, -1.0)
        return np.maximum(lo, e_lo), np.minimum(hi, e_hi)


def find_disk(frame: np.ndarray, *, step: int = 4, min_contrast: float = 20.0,
              min_radius_px: float = 8.0, max_area_frac: float = 0.9,
              min_roundness: float = 0.6, close_px: int = 16,
              bit_depth: int | None = None, refine: bool = True) -> Disk:
    """Segment the dark disk.

    Parameters
    ----------
    frame : ndarray, shape (H, W)
        Grey frame (uint8, uint16 or float in [0, 1]).
    step : int
        Subsampling step for the segmentation (px).
    min_contrast : float
        Minimum difference between background and disk means (8-bit grey
        levels), else "no disk".
    min_radius_px : float
        Smallest accepted radius, px.
    max_area_frac : float
        Largest accepted dark area, as a fraction of the frame.
    min_roundness : float
        Smallest accepted ``4 pi A / P^2`` of the outline (1 for a circle).
    close_px : int
        Size (full-resolution px) of the morphological closing that bridges the
        laser line across the disk.
    bit_depth : int, optional
        Effective bit depth of integer frames (default the dtype's); the
        frame is scaled to 8 bit with it, so ``min_contrast`` holds for any
        depth (see :mod:`imaging.bitdepth`).
    refine : bool
        Refine the threshold's circle with the rim's steepest rise along
        radial rays (:func:`refine_rim`), which an illumination gradient does
        not bias.

    Returns
    -------
    Disk
    """
    frame = np.asarray(frame)
    if frame.ndim != 2:
        raise ValueError(f"frame must be 2-D, got shape {frame.shape}")
    if step < 1:
        raise ValueError(f"step must be >= 1, got {step}")
    sub = np.ascontiguousarray(to_uint8(frame[::step, ::step], bit_depth))
    if sub.size < 16:
        return Disk(False, "no disk: frame too small")
    thr, dark = cv2.threshold(sub, 0, 255, cv2.THRESH_BINARY_INV | cv2.THRESH_OTSU)
    n_dark = int(np.count_nonzero(dark))
    if n_dark == 0 or n_dark == sub.size:
        return Disk(False, "no disk: frame has no contrast")
    dark_mean = cv2.mean(sub, mask=dark)[0]
    bright_mean = cv2.mean(sub, mask=255 - dark)[0]
    if bright_mean - dark_mean < min_contrast:
        return Disk(False, f"no disk: contrast {bright_mean - dark_mean:.0f} below "
                           f"{min_contrast:.0f} grey levels")
    kw = dict(step=step, min_radius_px=min_radius_px, max_area_frac=max_area_frac,
              min_roundness=min_roundness, close_px=close_px, refine=refine)
    d = _region_disk(frame, sub, dark, dark_mean, bright_mean, light=False, **kw)
    if not d.ok and d.reason.startswith(_TRY_LIGHT):
        # no round dark region: a light disk on a dark background?
        light = _region_disk(frame, sub, 255 - dark, bright_mean, dark_mean, light=True, **kw)
        if light.ok:
            return light
    return d


#: failures of the dark-region search after which a light disk is looked for
_TRY_LIGHT = ("no disk: dark region fills the frame", "no disk: dark region not round",
              "no disk: disk cut by the frame edge")


def _region_disk(frame, sub, mask, disk_mean, other_mean, *, light, step, min_radius_px,
                 max_area_frac, min_roundness, close_px, refine) -> Disk:
    """The disk as the largest region of ``mask`` (dark, or light with ``light``)."""
    what = "light" if light else "dark"
    ksz = max(3, int(round(close_px / step)) | 1)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (ksz, ksz))
    closed = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, kernel)
    contours, _ = cv2.findContours(closed, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return Disk(False, f"no disk: no {what} region")
    areas = [cv2.contourArea(c) for c in contours]
    i = int(np.argmax(areas))
    A = areas[i]
    if A <= 0:
        return Disk(False, f"no disk: no {what} region")
    if A > max_area_frac * sub.size:
        return Disk(False, f"no disk: {what} region fills the frame")
    cut = _edge_circle(contours[i].reshape(-1, 2), sub.shape)
    if cut is not None:
        # the disk runs off the frame: area and centroid are those of the visible
        # part; the circle through the visible rim is the disk
        if isinstance(cut, str):
            return Disk(False, f"no disk: {cut}")
        cx, cy, r = (v * step for v in cut)
        r = r + 0.5 * step
        if r < min_radius_px:
            return Disk(False, f"no disk: {what} region too small (r = {r:.1f} px)")
    else:
        P = cv2.arcLength(contours[i], True)
        roundness = 4 * math.pi * A / max(P * P, 1e-12)
        r = math.sqrt(A / math.pi) * step
        if r < min_radius_px:
            return Disk(False, f"no disk: {what} region too small (r = {r:.1f} px)")
        if roundness < min_roundness:
            return Disk(False, f"no disk: {what} region not round (roundness {roundness:.2f})")
        m = cv2.moments(contours[i])
        # contour vertices are pixel centres of the subsampled grid (offset 0 -> full-res 0)
        cx = m["m10"] / m["m00"] * step
        cy = m["m01"] / m["m00"] * step
        # the contour runs through the outermost dark pixel centres: add half a
        # subsampled pixel
        r = r + 0.5 * step
    ell = {}
    if refine:
        # the rim is a rise from the disk outwards: a light disk's is one of -frame
        ref = refine_rim(-frame.astype(np.float32) if light else frame, cx, cy, r)
        if ref is not None:
            cx, cy, r = ref[:3]
            if len(ref) == 4:
                ell = dict(axes_px=ref[3][:2], angle_deg=ref[3][2])
    return Disk(True, "", cx_px=float(cx), cy_px=float(cy), r_px=float(r), **ell,
                dark_level=float(disk_mean), bright_level=float(other_mean), light=light,
                cut_by_edge=bool(cx - r < -0.5 or cy - r < -0.5
                                 or cx + r > frame.shape[1] - 0.5
                                 or cy + r > frame.shape[0] - 0.5))


def _edge_circle(pts: np.ndarray, shape: tuple[int, int], *, min_rim_frac: float = 0.4,
                 max_rms_frac: float = 0.06):
    """Circle through the part of a dark region's outline that is not on the frame edge.

    Parameters
    ----------
    pts : ndarray of int, shape (n, 2)
        The outline's (x, y) points (subsampled px).
    shape : (h, w)
        Subsampled frame size.

    Returns
    -------
    None when the outline does not touch the frame edge; else ``(cx, cy, r)``
    (subsampled px; the centre may lie outside the frame) or a reason string
    when the visible rim is too short or not a circle.
    """
    h, w = shape
    x, y = pts[:, 0].astype(np.float64), pts[:, 1].astype(np.float64)
    edge = (x <= 0) | (y <= 0) | (x >= w - 1) | (y >= h - 1)
    if not edge.any():
        return None
    rim = ~edge
    if rim.sum() < 12:
        return "disk cut by the frame edge (too little of its rim visible)"
    fit = circle_fit(x, y, rim, float(x[rim].mean()), float(y[rim].mean()), n_iter=3,
                     min_pts=12)
    cx, cy, r = fit
    if not (math.isfinite(cx) and r > 0):
        return "disk cut by the frame edge (its visible rim is not a circle)"
    d = np.hypot(x[rim] - cx, y[rim] - cy) - r
    if float(np.sqrt(np.mean(d * d))) > max_rms_frac * r + 0.5:
        return "disk cut by the frame edge (its visible rim is not a circle)"
    # how much of the circle lies inside the frame
    t = np.linspace(0.0, 2.0 * np.pi, 360, endpoint=False)
    cxs, cys = cx + r * np.cos(t), cy + r * np.sin(t)
    inside = float(np.mean((cxs >= 0) & (cys >= 0) & (cxs <= w - 1) & (cys <= h - 1)))
    if inside < min_rim_frac:
        return (f"disk cut by the frame edge (only {100 * inside:.0f} % of its rim "
                "visible)")
    return cx, cy, r


def refine_rim(frame: np.ndarray, cx: float, cy: float, r: float, *, n_rays: int = 72,
               ) -> tuple[float, float, float] | None:
    """Circle through the disk's rim found along radial rays (robust to uneven light).

    Along ``n_rays`` rays from ``(cx, cy)`` the profile within ``0.15 r + 4`` px
    of the radius ``r`` is sampled and its steepest dark-to-bright rise taken
    as the rim (:func:`imaging._rim_kernels.rim_points`). A circle is fitted
    to these points (algebraic fit, then points off by more than 3 robust
    sigmas - rays crossing the laser line, reflections - dropped and refitted). A
    global threshold is biased by an illumination gradient; the local rise is not.

    A rim that is not a circle but an ellipse (a bent disk seen from above)
    gets the ellipse: its centre, the radius of the circle of its area and
    its axes.

    Returns
    -------
    (cx, cy, r) or (cx, cy, r, (a, b, angle_deg)) or None
        None when too few rays give a clear rim or the circle moves implausibly
        (then the caller keeps its estimate).
    """
    half = 0.15 * r + 4.0
    r0 = max(r - half, 0.0)
    m = int(2 * half) + 1
    rr, peak = rim_points(frame, cx, cy, r0, m, n_rays)
    th = 2.0 * np.pi * np.arange(n_rays) / n_rays
    H, W = frame.shape
    # a ray that leaves the frame before the rim takes a spurious rise at its last
    # samples: keep a ray only if the frame goes on a few px past its rim
    re = np.where(np.isfinite(rr), rr, 0.0) + 3.0
    xe, ye = cx + np.cos(th) * re, cy + np.sin(th) * re
    ok = np.isfinite(rr) & (xe >= 0) & (ye >= 0) & (xe <= W - 1) & (ye <= H - 1)
    if ok.sum() < max(12, 0.25 * n_rays):
        return None
    ok &= peak > 0.3 * float(np.median(peak[ok]))
    px = cx + np.cos(th) * np.where(ok, rr, 0.0)
    py = cy + np.sin(th) * np.where(ok, rr, 0.0)
    fit = circle_fit(px, py, ok, cx, cy, n_iter=3, min_pts=max(12, int(0.25 * n_rays)))
    if math.isfinite(fit[0]):
        d = np.abs(np.hypot(px - fit[0], py - fit[1]) - fit[2])[ok]
        if np.mean(d > 1.5) > 0.1:
            # an ellipse through (nearly) all rays: a bent disk foreshortened across its
            # bend (its rim is smooth, its centre the ellipse's); a circle there has
            # structured residuals, and a robust circle would take one side's arc
            ell = _rim_ellipse(px[ok], py[ok])
            if ell is not None:
                (ex, ey), (ea, eb), ang = ell
                if math.hypot(ex - cx, ey - cy) <= 0.15 * r and eb > 0.5 * ea:
                    return ex, ey, math.sqrt(ea * eb), (ea, eb, ang)
            # a bright object over part of the rim (a reflection, a glare patch)
            # moves a third of the rays' rims together and pulls the least-squares
            # circle: refit the least-median-of-squares circle's inliers (robust
            # up to half the rays)
            ok &= _lmeds_inliers(px, py, ok)
            fit = circle_fit(px, py, ok, cx, cy, n_iter=3,
                             min_pts=max(12, int(0.25 * n_rays)))
    if not math.isfinite(fit[0]):
        return None
    if abs(fit[2] - r) > 0.15 * r or math.hypot(fit[0] - cx, fit[1] - cy) > 0.15 * r:
        return None
    return fit


def _rim_ellipse(x: np.ndarray, y: np.ndarray, *, tol_px: float = 1.5, tol_frac: float = 0.012,
                 min_in: float = 0.9):
    """An ellipse through rim points, or None unless it explains them: at least
    ``min_in`` of the points kept (points off by 3 robust sigmas are dropped and the
    ellipse refitted) and an RMS distance of those within ``max(tol_px, tol_frac r)``
    (``r`` the mean semi-axis; a bent disk's outline is an ellipse to about 1 % of r).

    Returns ``((cx, cy), (a, b), angle_deg)`` with semi-axes ``a >= b``.
    """
    if x.size < 12:
        return None
    keep = np.ones(x.size, bool)
    for _ in range(3):
        pts = np.stack([x[keep], y[keep]], -1).astype(np.float32)
        if pts.shape[0] < 12:
            return None
        (ex, ey), (w, h), ang = cv2.fitEllipse(pts)
        a, b = 0.5 * w, 0.5 * h
        if not (a > 0 and b > 0):
            return None
        t = math.radians(ang)
        u = (x - ex) * math.cos(t) + (y - ey) * math.sin(t)
        v = -(x - ex) * math.sin(t) + (y - ey) * math.cos(t)
        rn = np.sqrt((u / a) ** 2 + (v / b) ** 2)
        d = np.abs(rn - 1.0) * np.hypot(u, v) / np.maximum(rn, 1e-12)
        med = float(np.median(d[keep]))
        new = d <= max(tol_px, 3.0 * 1.4826 * med)
        new |= keep & (d <= 2.0 * tol_px)
        if np.array_equal(new, keep):
            break
        keep = new
    if keep.mean() < min_in or \
            math.sqrt(float(np.mean(d[keep] ** 2))) > max(tol_px, tol_frac * 0.5 * (a + b)):
        return None
    if a < b:
        a, b, ang = b, a, ang + 90.0
    return (float(ex), float(ey)), (float(a), float(b)), float((ang + 90.0) % 180.0 - 90.0)


def _lmeds_inliers(px: np.ndarray, py: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """Inliers of the least-median-of-squares circle through rim points ``(px, py)[ok]``.

    Candidate circles pass through deterministic triples of points spread over
    the rim (spacings n/6 and n/3 of the ``n`` good points); the one with the
    smallest median distance wins, and points within ``max(1.5 px, 3 x 1.48
    median)`` of it are inliers. All ``ok`` points are returned when there are
    too few to choose from.
    """
    idx = np.flatnonzero(ok)
    n = idx.size
    if n < 12:
        return ok.copy()
    x, y = px[idx], py[idx]
    i = np.arange(n)
    tri = np.concatenate([np.stack([i, (i + k) % n, (i + 2 * k) % n], -1)
                          for k in sorted({max(1, n // 6), max(1, n // 3)})])
    ax, ay = x[tri[:, 0]], y[tri[:, 0]]
    bx, by = x[tri[:, 1]], y[tri[:, 1]]
    qx, qy = x[tri[:, 2]], y[tri[:, 2]]
    d = 2.0 * (ax * (by - qy) + bx * (qy - ay) + qx * (ay - by))
    good = np.abs(d) > 1e-9
    if not good.any():
        return ok.copy()
    a2, b2, q2 = ax * ax + ay * ay, bx * bx + by * by, qx * qx + qy * qy
    with np.errstate(divide="ignore", invalid="ignore"):
        ux = (a2 * (by - qy) + b2 * (qy - ay) + q2 * (ay - by)) / d
        uy = (a2 * (qx - bx) + b2 * (ax - qx) + q2 * (bx - ax)) / d
    ux, uy = ux[good], uy[good]
    rad = np.hypot(ax[good] - ux, ay[good] - uy)
    res = np.abs(np.hypot(x[None, :] - ux[:, None], y[None, :] - uy[:, None]) - rad[:, None])
    med = np.median(res, axis=1)
    j = int(np.argmin(med))
    inl = res[j] <= max(1.5, 3.0 * 1.4826 * float(med[j]))
    out = np.zeros_like(ok)
    out[idx[inl]] = True
    return out
