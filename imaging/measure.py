"""One frame -> one measurement: disk, sub-pixel line points, robust parabola, kappa.

One job: :func:`measure_frame` takes one frame (a plain array) and an
:class:`~imaging.options.ExtractOptions` and returns a :class:`FrameMeasurement`;
nothing is read, written or started here. Its stages live in the modules they
belong to: prepare (:func:`imaging.bitdepth.prepare_frame`) -> locate (the disk,
:func:`imaging.disk.find_disk`, and its chords) -> points
(:mod:`imaging.line`) -> metric (:func:`imaging.geometry.to_metric`:
undistortion, roll) -> fit and judge (:func:`imaging.fit.fit_laser_line`,
:func:`imaging.fit.judge_fit`). A frame that cannot be analysed gives
``ok = False`` and a ``reason``, never a silent fit. :mod:`imaging.extract` runs
it over a video.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ._cv import cv2
from .bitdepth import prepare_frame, to_uint8
from .disk import Disk, find_disk
from .fit import LineFit, correlation_factor, fit_laser_line, judge_fit
from .geometry import from_sheet_frame, to_metric, to_sheet_frame
from .line import (
    detect_orientation,
    estimate_line_sigma,
    line_window,
    profile_sigma,
    row_line_points,
    saturated_row_fraction,
    steger_band_points,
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
    disk : imaging.disk.Disk
        The disk used (``ok`` False and NaNs when analysed without a disk).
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
        Effective bit depth the frame was analysed with.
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


#: a line whose estimated sigma exceeds this many times the line sigma assumed is "wide"
WIDE_LINE_FACTOR = 2.0

#: appended to every failed disk detection (the library names no CLI options)
DISK_HINT = "set a region of interest, a fixed disk, or measure without a disk"


def _fail(reason, disk, orientation="", along=None, across=None, n=0, **kw):
    e = np.empty(0)
    return FrameMeasurement(LineFit(False, reason, n_total=n), disk, orientation,
                            e if along is None else along, e if across is None else across, **kw)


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
    # 1. prepare: a grey frame, its depth and its grey-level scale
    geo = opts.geometry
    if geo is None:
        raise ValueError("measuring a frame needs the geometry (ExtractOptions(geometry, ...))")
    frame, depth, scale, full = prepare_frame(frame, opts.bit_depth)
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
        if saturated_row_fraction(g, rows, lo, hi, full) > 0.5:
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
        along, across = steger_band_points(g, rows, lo, hi, pos, good, k, opts.line_sigma_px)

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
    # 4. metric: full-frame px, undistorted, in the sheet's frame (roll)
    roll = float(opts.roll_deg)
    (along_f, across_f, ca_f, cc_f, ref, img_along_f, img_across_f) = to_metric(
        along + off_al, across + off_ac, ca + off_al, cc + off_ac, orient, geo, roll,
        opts.reference_across_px)
    if roll:
        kw["roll_deg"] = roll
    px = geo.px_m
    fit = fit_laser_line(along_f * px, across_f * px, tan_alpha=geo.tan_alpha,
                         centre_along_m=ca_f * px, reference_across_m=ref * px,
                         method=opts.fit_method, sign=geo.sign, min_points=opts.min_points)
    kw["centre_along_px"] = float(ca_f)
    kw["centre_across_px"] = float(cc_f)
    if not fit.ok:
        return FrameMeasurement(LineFit(False, fit.reason, n_total=fit.n_total), disk, orient,
                                img_along_f, img_across_f, **kw)
    # 5. fit and judge
    why = judge_fit(fit, along_f, across_f, ca_f, px, max_rms_px=opts.max_rms_px)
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
    infl = math.sqrt(correlation_factor(res))
    if infl > 1.0:
        fit = replace(fit, kappa_err_per_m=fit.kappa_err_per_m * infl,
                      height_err_m=fit.height_err_m * infl)
    kpx = geo.sign * 2.0 * fit.coeffs[2] * px / (1.0 + c1 * c1) ** 1.5
    return FrameMeasurement(fit, disk, orient, img_along_f, img_across_f,
                            kappa_per_px=float(kpx), **kw)
