"""One frame -> one measurement: disk, sub-pixel line points, robust parabola, kappa.

One job: :func:`measure_frame` takes one frame (a plain array) and an
:class:`~imaging.options.ExtractOptions` and returns a :class:`FrameMeasurement`;
nothing is read, written or started here. A frame that cannot be measured gives
``ok = False`` and a ``reason``, never a silent fit. :mod:`imaging.extract` runs
it over a video.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ._cv import cv2
from .bitdepth import depth_of_value, float_full_scale, full_scale, grey_scale, to_uint8
from .disk import Disk, find_disk
from .fit import LineFit, fit_laser_line
from .frames import to_grey
from .geometry import undistort_points
from .line import (
    detect_orientation,
    estimate_line_sigma,
    line_window,
    profile_sigma,
    row_line_points,
    steger_line_points,
)
from .options import ExtractOptions
from .roi import Roi

__all__ = ["FrameMeasurement", "measure_frame", "DISK_HINT", "to_sheet_frame", "from_sheet_frame"]


@dataclass(frozen=True)
class FrameMeasurement:
    """One frame's measurement.

    Attributes
    ----------
    fit : LineFit
        The parabola fit (``fit.ok`` False with the reason on failure; then
        every number is NaN, only ``fit.coeffs`` may keep a rejected fit for
        display).
    disk : Disk
        The disk used (``ok`` False and NaNs when measured without a disk).
    orientation : str
        "vertical", "horizontal" or "" (unknown).
    along_px, across_px : ndarray, shape (n,)
        Line points fitted (full-frame px, after undistortion when a camera
        model is given; along = row for a vertical line).
    kappa_per_px : float
        Curvature of the fitted line in the image, ``sign * 2 c2 / (1 + c1^2)^(3/2)``
        with ``across = c0 + c1 s + c2 s^2`` in px (1/px; NaN unless ok).
        Needs neither the pixel size nor the sheet angle.
    centre_along_px, centre_across_px : float
        Where the fit is centred along and across the line (px, undistorted;
        the centre of the roll's rotation).
    image_along_px, image_across_px : ndarray, shape (m,)
        All candidate line points as found in the image (before the
        amplitude cut and undistortion), full-frame px, for overlays.
    bit_depth : int or None
        Effective bit depth the frame was measured with.
    roi : Roi or None
    line_sigma_est_px : float
        The line's Gaussian sigma across it in this frame from its FWHM
        (:func:`imaging.line.estimate_line_sigma` on single rows; where fewer
        than a third of them give one, from the mean profile along the line
        found, :func:`imaging.line.profile_sigma`). NaN only when no line point
        was found (never on an ok frame).
    roll_deg : float
        Camera roll the points were rotated by before the fit
        (:func:`to_sheet_frame`; ``fit.coeffs`` are in the rotated frame).
    """
    fit: LineFit
    disk: Disk
    orientation: str
    along_px: np.ndarray = field(default_factory=lambda: np.empty(0))
    across_px: np.ndarray = field(default_factory=lambda: np.empty(0))
    kappa_per_px: float = math.nan
    centre_along_px: float = math.nan
    image_along_px: np.ndarray = field(default_factory=lambda: np.empty(0))
    image_across_px: np.ndarray = field(default_factory=lambda: np.empty(0))
    bit_depth: int | None = None
    roi: Roi | None = None
    roll_deg: float = 0.0
    centre_across_px: float = math.nan
    line_sigma_est_px: float = math.nan

    @property
    def ok(self) -> bool:
        return self.fit.ok

    @property
    def reason(self) -> str:
        return self.fit.reason


#: a line whose measured sigma exceeds this many times the line sigma assumed is "wide"
WIDE_LINE_FACTOR = 2.0

#: appended to every failed disk detection (the library names no CLI options)
DISK_HINT = "set a region of interest, a fixed disk, or measure without a disk"


def to_sheet_frame(along, across, centre_along, centre_across, roll_deg: float):
    """Rotate image points (px) about the centre by the camera roll into the sheet's frame.

    With ``t = tan(roll)`` the sheet's trace on a flat surface,
    ``across = centre_across + t (along - centre_along)``, becomes
    ``across' = centre_across``. Returns ``(along', across')``, px.
    """
    th = math.radians(roll_deg)
    c, s_ = math.cos(th), math.sin(th)
    s = np.asarray(along, float) - centre_along
    d = np.asarray(across, float) - centre_across
    return centre_along + c * s + s_ * d, centre_across - s_ * s + c * d


def from_sheet_frame(along, across, centre_along, centre_across, roll_deg: float):
    """Inverse of :func:`to_sheet_frame`."""
    return to_sheet_frame(along, across, centre_along, centre_across, -roll_deg)


def _fail(reason, disk, orientation="", along=None, across=None, n=0, **kw):
    e = np.empty(0)
    return FrameMeasurement(LineFit(False, reason, n_total=n), disk, orientation,
                            e if along is None else along, e if across is None else across, **kw)


def _frame_depth(frame: np.ndarray, bit_depth: int | None) -> int | None:
    """Depth to measure ``frame`` with: the given one, raised if the data exceed it."""
    if frame.dtype.kind == "f":
        return None
    if frame.dtype.itemsize == 1:
        return 8
    if bit_depth is not None and bit_depth >= 8 * frame.dtype.itemsize:
        return int(bit_depth)
    d = depth_of_value(cv2.minMaxLoc(frame)[1], frame.dtype)
    return d if bit_depth is None else max(int(bit_depth), d)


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


def _judge_fit(fit: LineFit, along_px, across_px, ca_px, px, opts) -> str:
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
    if rms > opts.max_rms_px:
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


def _correlation_factor(r: np.ndarray, max_lag: int = 30) -> float:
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


def _saturated_frac(g, rows, lo, hi, full) -> float:
    """Fraction of the searched rows whose brightest pixel is at full scale."""
    if not math.isfinite(full) or rows.size == 0:
        return 0.0
    n_sat = 0
    for r, a, b in zip(rows, lo, hi, strict=True):
        if b > a and g[r, a:b].max() >= full:
            n_sat += 1
    return n_sat / rows.size


def measure_frame(frame: np.ndarray, opts: ExtractOptions) -> FrameMeasurement:
    """Measure kappa and height in one frame.

    Parameters
    ----------
    frame : ndarray, shape (H, W) or (H, W, C)
        uint8, uint16 or float frame (0..1, or counts when its maximum exceeds
        1: :func:`imaging.bitdepth.float_full_scale`); colour is reduced to
        luminance.
    opts : ExtractOptions

    Returns
    -------
    FrameMeasurement

    Raises
    ------
    ValueError
        A region of interest or fixed disk outside the frame.
    """
    frame = np.asarray(frame)
    if frame.dtype.kind not in "uif":
        raise ValueError(f"frame must be an image of numbers (uint8, uint16 or float), "
                         f"got dtype {frame.dtype}")
    if frame.dtype == np.float16:  # kernels take float32/float64
        frame = frame.astype(np.float32)
    if frame.dtype.kind == "f":
        fs = float_full_scale(frame)
        if fs != 1.0:  # float frames in counts, not in [0, 1]
            frame = (frame / fs).astype(frame.dtype)
    if frame.ndim == 3:
        frame = to_grey(frame)
    if frame.ndim != 2:
        raise ValueError(f"frame must be 2-D, got shape {frame.shape}")
    geo = opts.geometry
    if geo is None:
        raise ValueError("measuring a frame needs the geometry (ExtractOptions(geometry, ...))")
    depth = _frame_depth(frame, opts.bit_depth)
    scale, full = grey_scale(depth), full_scale(depth)
    if depth is None:
        full = math.inf  # float frames: nothing is clipped
    r0 = c0 = 0
    img = frame
    if opts.roi is not None:
        img = opts.roi.crop(frame)
        r0, c0 = opts.roi.y, opts.roi.x
    kw = dict(bit_depth=depth, roi=opts.roi)
    H, W = img.shape
    k, bgw = line_window(opts.line_sigma_px)
    if opts.no_disk:
        disk = Disk(False, "measured without a disk")
        cx, cy = (W - 1) / 2.0, (H - 1) / 2.0
        R = math.nan
    elif opts.disk_px is not None:
        cx, cy, R = (float(v) for v in opts.disk_px)
        disk = Disk(True, "", cx, cy, R)
        cx, cy = cx - c0, cy - r0
        dloc = Disk(True, "", cx, cy, R)
    else:
        d = find_disk(img, bit_depth=depth)
        if not d.ok:
            return _fail(f"{d.reason}; {DISK_HINT}", d, **kw)
        disk = replace(d, cx_px=d.cx_px + c0, cy_px=d.cy_px + r0)
        cx, cy, R = d.cx_px, d.cy_px, d.r_px
        dloc = d
    if not opts.no_disk:
        margin = (opts.margin_px if opts.margin_px is not None
                  else max(min(3.0 * k, k + 10.0), 0.03 * R))
        Rm = R - margin
        if Rm < 2 * k + 2:
            return _fail(f"no disk: radius {R:.0f} px too small for the margin; {DISK_HINT}",
                         disk, **kw)

    orient = opts.orientation
    where = "in the region" if opts.no_disk else "on the disk"
    if orient == "auto":
        step = 4
        sub = np.ascontiguousarray(to_uint8(img[::step, ::step], depth))
        m = None
        if not opts.no_disk:
            m = np.zeros(sub.shape, np.uint8)
            cv2.circle(m, (int(round(cx / step)), int(round(cy / step))),
                       max(int(Rm / step), 1), 1, -1)
        orient = detect_orientation(sub, m)
        if not orient:
            return _fail(f"no line {where}", disk, **kw)

    # work in a frame where the line runs along the rows
    if opts.no_disk:
        g = img if orient == "vertical" else np.ascontiguousarray(img.T)
        off_al, off_ac = (r0, c0) if orient == "vertical" else (c0, r0)
        Hg, Wg = g.shape
        ca, cc = (Hg - 1) / 2.0, (Wg - 1) / 2.0
        R = Rm = (Hg - 1) / 2.0
        rows = np.arange(Hg)
        lo = np.zeros(Hg, dtype=np.int64)
        hi = np.full(Hg, Wg, dtype=np.int64)
        a_lo = 0
        if Hg < opts.min_points:
            return _fail(f"too few line points: the region is {Hg} px long", disk, orient, **kw)
    else:
        rb0, rb1 = max(int(math.floor(cy - R)) - 1, 0), min(int(math.ceil(cy + R)) + 2, H)
        cb0, cb1 = max(int(math.floor(cx - R)) - 1, 0), min(int(math.ceil(cx + R)) + 2, W)
        if rb1 <= rb0 or cb1 <= cb0:
            return _fail(f"no disk: disk outside the frame; {DISK_HINT}", disk, orient, **kw)
        if orient == "vertical":
            g = img
            ca, cc = cy, cx
            off_al, off_ac = r0, c0
        else:
            g = np.ascontiguousarray(img[rb0:rb1, cb0:cb1].T)
            ca, cc = cx - cb0, cy - rb0
            off_al, off_ac = c0 + cb0, r0 + rb0
        Hg, Wg = g.shape
        a_lo = max(int(math.ceil(ca - Rm)), 0)
        a_hi = min(int(math.floor(ca + Rm)), Hg - 1)
        if a_hi - a_lo < opts.min_points:
            return _fail(f"no disk: too few rows on the disk; {DISK_HINT}", disk, orient, **kw)
        rows = np.arange(a_lo, a_hi + 1)
        # the chord of the disk (circle or the rim's ellipse) less the margin, per row
        e_lo, e_hi = dloc.half_chords(rows - ca, margin, transpose=orient != "vertical")
        e_hi = np.where(e_hi >= e_lo, e_hi, e_lo - 1.0)
        lo = np.clip(np.ceil(cc + e_lo), 0, Wg).astype(np.int64)
        hi = np.clip(np.floor(cc + e_hi) + 1, 0, Wg).astype(np.int64)
        hi = np.maximum(hi, lo)

    coarse_method = "centroid" if opts.method == "steger" else opts.method
    pos, amp = row_line_points(g, a_lo, lo, hi, method=coarse_method,
                               line_sigma_px=opts.line_sigma_px, track=True,
                               min_amp=opts.min_contrast * scale, saturation=full)
    fin = np.isfinite(pos)
    sig_est = estimate_line_sigma(g, rows, lo, hi)
    if not math.isfinite(sig_est) and fin.any():
        # too noisy row by row: the mean profile along the line found
        sig_est = profile_sigma(g, rows[fin], pos[fin])
    kw.update(image_along_px=rows[fin] + float(off_al), image_across_px=pos[fin] + off_ac,
              line_sigma_est_px=sig_est)

    def failed(reason, along=None, across=None, n=0):
        if _saturated_frac(g, rows, lo, hi, full) > 0.5:
            reason = f"saturated line (most rows at full scale {full:.0f}): {reason}"
        elif sig_est > WIDE_LINE_FACTOR * opts.line_sigma_px:
            reason = (f"line wider than assumed (sigma about {sig_est:.1f} px, line sigma "
                      f"{opts.line_sigma_px:g} px): {reason}")
        return _fail(reason, disk, orient,
                     None if along is None else along + off_al,
                     None if across is None else across + off_ac, n, **kw)

    if not fin.any():
        return failed(f"no line {where}")
    amp_min = max(opts.min_contrast * scale, opts.min_amp_frac * float(np.median(amp[fin])))
    good = fin & (amp >= amp_min)
    along = rows[good].astype(np.float64)
    across = pos[good]
    if opts.method == "steger" and along.size >= opts.min_points:
        along, across = _steger_points(g, rows, lo, hi, pos, good, k, opts.line_sigma_px)

    n = along.size
    if n < opts.min_points:
        if n == 0:
            return failed(f"no line {where} (no point above the contrast threshold)")
        return failed(f"too few line points ({n} < {opts.min_points}) {where}", along, across, n)
    srt = along if opts.method != "steger" else np.sort(along)
    gap = float(np.max(np.diff(srt))) if n > 1 else 0.0
    if gap > opts.max_gap_frac * R:
        return failed(f"broken line: gap of {gap:.0f} px", along, across, n)
    if srt[0] > ca - opts.min_span_frac * Rm or srt[-1] < ca + opts.min_span_frac * Rm:
        cut = " (the disk runs off the frame)" if disk.cut_by_edge else ""
        return failed(f"line does not span the {'region' if opts.no_disk else 'disk'}{cut}",
                      along, across, n)

    if opts.fit_halfwidth_frac < 1.0:
        sel = np.abs(along - ca) <= opts.fit_halfwidth_frac * Rm
        along, across = along[sel], across[sel]
    along_f = along + off_al
    across_f = across + off_ac
    ca_f, cc_f = ca + off_al, cc + off_ac
    if geo.camera_matrix is not None:
        if orient == "vertical":
            cols, rws = undistort_points(across_f, along_f, geo.camera_matrix, geo.dist_coeffs)
            across_f, along_f = cols, rws
            (cc_f,), (ca_f,) = undistort_points(np.array([cc_f]), np.array([ca_f]),
                                                geo.camera_matrix, geo.dist_coeffs)
        else:
            cols, rws = undistort_points(along_f, across_f, geo.camera_matrix, geo.dist_coeffs)
            along_f, across_f = cols, rws
            (ca_f,), (cc_f,) = undistort_points(np.array([ca_f]), np.array([cc_f]),
                                                geo.camera_matrix, geo.dist_coeffs)
    px = geo.px_m
    ref = cc_f if opts.reference_across_px is None else float(opts.reference_across_px)
    roll = float(opts.roll_deg)
    img_along_f, img_across_f = along_f, across_f
    if roll:
        kw["roll_deg"] = roll
        along_f, across_f = to_sheet_frame(along_f, across_f, ca_f, cc_f, roll)
        ref = cc_f + (ref - cc_f) * math.cos(math.radians(roll))
    fit = fit_laser_line(along_f * px, across_f * px, tan_alpha=geo.tan_alpha,
                         centre_along_m=ca_f * px, reference_across_m=ref * px,
                         method=opts.fit_method, sign=geo.sign, min_points=opts.min_points)
    kw["centre_along_px"] = float(ca_f)
    kw["centre_across_px"] = float(cc_f)
    if not fit.ok:
        return FrameMeasurement(LineFit(False, fit.reason, n_total=fit.n_total), disk, orient,
                                img_along_f, img_across_f, **kw)
    why = _judge_fit(fit, along_f, across_f, ca_f, px, opts)
    lean = math.degrees(math.atan(fit.coeffs[1]))
    if why.startswith("kink or step") and abs(lean) > 5.0:
        # a rotated parabola is not a parabola x(y): structured residuals
        why += (f" (the line leans {lean + float(opts.roll_deg):+.0f} degrees: a camera "
                "roll? set the roll)")
    if why:
        fit = LineFit(False, why, n_points=fit.n_points, n_total=fit.n_total, coeffs=fit.coeffs)
        return FrameMeasurement(fit, disk, orient, img_along_f, img_across_f, **kw)
    c0, c1, c2 = fit.coeffs
    sa = (along_f - ca_f) * px
    res = (across_f * px - (c0 + c1 * sa + c2 * sa * sa)) / px
    res = res[np.argsort(along_f)]
    res = res[np.abs(res) <= max(4.0 * fit.rms_m / px, 1.0)]
    infl = math.sqrt(_correlation_factor(res))
    if infl > 1.0:
        fit = replace(fit, kappa_err_per_m=fit.kappa_err_per_m * infl,
                      height_err_m=fit.height_err_m * infl)
    kpx = geo.sign * 2.0 * fit.coeffs[2] * px / (1.0 + c1 * c1) ** 1.5
    return FrameMeasurement(fit, disk, orient, img_along_f, img_across_f,
                            kappa_per_px=float(kpx), **kw)



def _steger_points(g, rows, lo, hi, pos, good, k, sigma):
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
