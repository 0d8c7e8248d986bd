"""The pipeline: frames -> disk -> sub-pixel line points -> robust parabola -> kappa(t).

:func:`measure_frame` measures one frame; :func:`extract_kappa` runs it over a
:class:`~imaging.frames.FrameSource` (optionally in a spawn process pool) and
returns one DataFrame row per frame. Frames that cannot be measured are kept,
with ``ok = False`` and a ``reason``, never silently fitted.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import os
import signal
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from ._cv import cv2
from ._validate import finite_positive
from .bitdepth import (
    check_bit_depth,
    depth_of_value,
    detect_bit_depth,
    full_scale,
    grey_scale,
    to_uint8,
)
from .disk import Disk, find_disk
from .fit import FIT_METHODS, LineFit, fit_laser_line
from .frames import FrameSource, UnreadableFrame, to_grey
from .geometry import Geometry, tan_alpha_from_deg, undistort_points
from .line import METHODS, detect_orientation, line_window, row_line_points, steger_line_points

if TYPE_CHECKING:
    import pandas

__all__ = ["ExtractOptions", "FrameMeasurement", "measure_frame", "extract_kappa", "COLUMNS",
           "check_roi", "DISK_HINT"]

#: columns of :func:`extract_kappa`'s table, always present
COLUMNS = ("frame", "time_s", "kappa_per_m", "kappa_err_per_m", "kappa_per_px", "height_m",
           "height_err_m", "fit_rms_px", "n_points", "ok", "reason", "orientation",
           "disk_cx_px", "disk_cy_px", "disk_r_px", "bit_depth")


@dataclass(frozen=True)
class ExtractOptions:
    """Everything :func:`measure_frame` needs (picklable, validated).

    Attributes
    ----------
    geometry : Geometry
        Pixel size, tan(alpha), sign, optional undistortion.
    method : {"centroid", "gaussian", "steger", "parabola3"}
        Line-centre estimator (see :mod:`imaging.line`).
    line_sigma_px : float
        Gaussian sigma of the line across it, px (window, Steger scale).
    orientation : {"auto", "vertical", "horizontal"}
    fit_method : {"irls", "ransac"}
    disk_px : (cx, cy, r), optional
        Fixed disk (full-frame px) instead of segmenting each frame.
    roi : (row0, row1, col0, col1), optional
        Only this part of the frame is used (disk detection and measurement).
    no_disk : bool
        Measure the line over the whole region of interest (or frame) with
        no disk (flat targets; a disk filling the view). Kappa and height are
        then evaluated at the region's centre.
    bit_depth : int, optional
        Effective bit depth of integer frames (8, 10, 12, 14, 16); default
        found per frame from its dtype and data (see :mod:`imaging.bitdepth`).
        Grey-level thresholds (``min_contrast``) and the saturation level
        scale with it.
    margin_px : float, optional
        Points closer than this to the rim are not used (default
        ``max(3 k, 0.03 r)``, ``k`` the window half-width).
    min_contrast : float
        Smallest line peak above background, 8-bit grey levels (scaled to
        the frame's effective bit depth).
    min_amp_frac : float
        Rows whose peak is below this fraction of the median peak are dropped.
    max_gap_frac : float
        A gap along the line longer than this fraction of the radius ->
        "broken line".
    min_span_frac : float
        The points must reach this fraction of the usable radius on both
        sides of the centre.
    max_rms_px : float
        A fit with a larger RMS residual is flagged.
    min_points : int
    fit_halfwidth_frac : float
        Fit only points within this fraction of the usable radius from the
        centre (1: the whole line, as in the paper). A parabola through the
        whole line gives the line's mean curvature; a smaller window gets
        closer to the curvature *at* the centre for non-parabolic shapes
        (saddles) at the price of more noise.
    reference_across_px : float, optional
        Across position (full-frame px) of the line on the plane z = 0; the
        default is the disk centre's, so ``height_m`` is the height above the
        level where the sheet meets the disk-centre column (row).
    """
    geometry: Geometry
    method: str = "centroid"
    line_sigma_px: float = 1.5
    orientation: str = "auto"
    fit_method: str = "irls"
    disk_px: tuple[float, float, float] | None = None
    roi: tuple[int, int, int, int] | None = None
    no_disk: bool = False
    bit_depth: int | None = None
    margin_px: float | None = None
    min_contrast: float = 20.0
    min_amp_frac: float = 0.3
    max_gap_frac: float = 0.25
    min_span_frac: float = 0.5
    max_rms_px: float = 1.5
    min_points: int = 20
    fit_halfwidth_frac: float = 1.0
    reference_across_px: float | None = None

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {tuple(METHODS)}, got {self.method!r}")
        if self.fit_method not in FIT_METHODS:
            raise ValueError(f"fit method must be one of {FIT_METHODS}, got {self.fit_method!r}")
        if self.orientation not in ("auto", "vertical", "horizontal"):
            raise ValueError("orientation must be auto, vertical or horizontal, "
                             f"got {self.orientation!r}")
        line_window(self.line_sigma_px)
        if not 0.0 < self.fit_halfwidth_frac <= 1.0:
            raise ValueError(f"fit_halfwidth_frac must be in (0, 1], got {self.fit_halfwidth_frac}")
        if self.disk_px is not None:
            if len(self.disk_px) != 3 or not self.disk_px[2] > 0:
                raise ValueError(f"disk_px must be (cx, cy, r) with r > 0, got {self.disk_px}")
        if self.no_disk and self.disk_px is not None:
            raise ValueError("a fixed disk and measuring without a disk exclude each other")
        check_bit_depth(self.bit_depth)
        if self.roi is not None:
            if len(self.roi) != 4:
                raise ValueError(f"roi must be (row0, row1, col0, col1), got {self.roi}")
            r0, r1, c0, c1 = (int(v) for v in self.roi)
            if not (0 <= r0 < r1 and 0 <= c0 < c1):
                raise ValueError("roi must be (row0, row1, col0, col1) with row0 < row1, "
                                 f"col0 < col1, got {self.roi}")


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
    centre_along_px : float
        Where the fit is centred along the line (px, undistorted).
    image_along_px, image_across_px : ndarray, shape (m,)
        All candidate line points as found in the image (before the
        amplitude cut and undistortion), full-frame px, for overlays.
    bit_depth : int or None
        Effective bit depth the frame was measured with.
    roi : (row0, row1, col0, col1) or None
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
    roi: tuple[int, int, int, int] | None = None

    @property
    def ok(self) -> bool:
        return self.fit.ok

    @property
    def reason(self) -> str:
        return self.fit.reason


#: appended to every failed disk detection (the library names no CLI options)
DISK_HINT = "set a region of interest, a fixed disk, or measure without a disk"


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
            return f"kink or step: structured residuals (rms {rms:.2f} px, runs z {z:.0f})"
        return f"poor fit: noisy line (rms {rms:.2f} px)"
    return ""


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
        uint8, uint16 or float (0..1) frame; colour is reduced to luminance.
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
    if frame.ndim == 3:
        frame = to_grey(frame)
    if frame.ndim != 2:
        raise ValueError(f"frame must be 2-D, got shape {frame.shape}")
    geo = opts.geometry
    depth = _frame_depth(frame, opts.bit_depth)
    scale, full = grey_scale(depth), full_scale(depth)
    if depth is None:
        full = math.inf  # float frames: nothing is clipped
    r0 = c0 = 0
    img = frame
    if opts.roi is not None:
        check_roi(opts.roi, frame.shape)
        r0, r1, c0, c1 = (int(v) for v in opts.roi)
        img = frame[r0:r1, c0:c1]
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
    else:
        d = find_disk(img, bit_depth=depth)
        if not d.ok:
            return _fail(f"{d.reason}; {DISK_HINT}", d, **kw)
        disk = replace(d, cx_px=d.cx_px + c0, cy_px=d.cy_px + r0)
        cx, cy, R = d.cx_px, d.cy_px, d.r_px
    if not opts.no_disk:
        margin = opts.margin_px if opts.margin_px is not None else max(3.0 * k, 0.03 * R)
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
        half = np.sqrt(np.maximum(Rm * Rm - (rows - ca) ** 2, 0.0))
        lo = np.clip(np.ceil(cc - half), 0, Wg).astype(np.int64)
        hi = np.clip(np.floor(cc + half) + 1, 0, Wg).astype(np.int64)

    coarse_method = "centroid" if opts.method == "steger" else opts.method
    pos, amp = row_line_points(g, a_lo, lo, hi, method=coarse_method,
                               line_sigma_px=opts.line_sigma_px, track=True,
                               min_amp=opts.min_contrast * scale, saturation=full)
    fin = np.isfinite(pos)
    kw.update(image_along_px=rows[fin] + float(off_al), image_across_px=pos[fin] + off_ac)

    def failed(reason, along=None, across=None, n=0):
        if _saturated_frac(g, rows, lo, hi, full) > 0.5:
            reason = f"saturated line (most rows at full scale {full:.0f}): {reason}"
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
        return failed(f"line does not span the {'region' if opts.no_disk else 'disk'}",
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
    fit = fit_laser_line(along_f * px, across_f * px, tan_alpha=geo.tan_alpha,
                         centre_along_m=ca_f * px, reference_across_m=ref * px,
                         method=opts.fit_method, sign=geo.sign, min_points=opts.min_points)
    kw["centre_along_px"] = float(ca_f)
    if not fit.ok:
        return FrameMeasurement(LineFit(False, fit.reason, n_total=fit.n_total), disk, orient,
                                along_f, across_f, **kw)
    why = _judge_fit(fit, along_f, across_f, ca_f, px, opts)
    if why:
        fit = LineFit(False, why, n_points=fit.n_points, n_total=fit.n_total, coeffs=fit.coeffs)
        return FrameMeasurement(fit, disk, orient, along_f, across_f, **kw)
    c1 = fit.coeffs[1]
    kpx = geo.sign * 2.0 * fit.coeffs[2] * px / (1.0 + c1 * c1) ** 1.5
    return FrameMeasurement(fit, disk, orient, along_f, across_f, kappa_per_px=float(kpx), **kw)


def check_roi(roi, shape) -> None:
    """Raise ValueError unless ``roi = (row0, row1, col0, col1)`` lies inside a frame of
    ``shape``."""
    r0, r1, c0, c1 = (int(v) for v in roi)
    H, W = int(shape[0]), int(shape[1])
    if not (0 <= r0 < r1 <= H and 0 <= c0 < c1 <= W):
        raise ValueError(f"region of interest rows {r0}..{r1}, columns {c0}..{c1} is not inside "
                         f"the {W}x{H} px frame")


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


# ------------------------------------------------------------------------- many frames
def _frames_ahead(frames: FrameSource, start: int, stop: int):
    """Yield ``(i, frame, error)``, decoding frame ``i + 1`` in a thread while ``i`` is measured.

    ``error`` is the :class:`UnreadableFrame` of a frame that cannot be read
    (``frame`` None); other exceptions propagate.
    """
    from concurrent.futures import ThreadPoolExecutor

    def read(i):
        try:
            return frames.get_frame(i), None
        except UnreadableFrame as exc:
            return None, exc

    if start >= stop:
        return
    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="sheetlab-decode") as ex:
        fut = ex.submit(read, start)
        for i in range(start, stop):
            f, err = fut.result()
            if i + 1 < stop:
                fut = ex.submit(read, i + 1)
            yield i, f, err


_NAN_ROW = (math.nan,) * 6


def _measure_range(frames: FrameSource, start: int, stop: int, opts: ExtractOptions,
                   overlay: tuple[str, int] | None = None):
    out = []
    for i, frame, err in _frames_ahead(frames, start, stop):
        if err is not None:
            out.append((i, *_NAN_ROW, 0, False,
                        f"unreadable frame: {err}", "", math.nan, math.nan, math.nan, -1))
            continue
        m = measure_frame(frame, opts)
        if opts.orientation == "auto" and m.ok:
            # the set-up fixes the orientation: keep the first one detected
            opts = replace(opts, orientation=m.orientation)
        f, d = m.fit, m.disk
        nums = ((f.kappa_per_m, f.kappa_err_per_m, m.kappa_per_px, f.height_m, f.height_err_m,
                 f.rms_m / opts.geometry.px_m) if f.ok else (math.nan,) * 6)
        out.append((i, *nums, f.n_points if f.ok else f.n_total,
                    bool(f.ok), f.reason, m.orientation, d.cx_px, d.cy_px, d.r_px,
                    -1 if m.bit_depth is None else int(m.bit_depth)))
        if overlay is not None and (not f.ok or i % overlay[1] == 0):
            from .overlay import write_overlay
            write_overlay(os.path.join(overlay[0], f"frame_{i:06d}.png"), frame, m,
                          px_m=opts.geometry.px_m)
    return out


def _worker_init(parent_pid: int | None = None):
    """Pool initializer: one thread per worker (numba and OpenCV), in the worker only;
    and a watchdog that ends the worker when its parent is gone (even SIGKILLed)."""
    import numba

    numba.set_num_threads(1)
    cv2.setNumThreads(1)
    if parent_pid is not None:
        import threading
        import time

        def watch():
            while os.getppid() == parent_pid:
                time.sleep(0.25)
            os._exit(1)  # orphaned: nobody will read our results

        threading.Thread(target=watch, name="parent-watchdog", daemon=True).start()


def extract_kappa(frames: FrameSource, *, um_per_px: float, laser_angle_deg: float | None = None,
                  tan_alpha: float | None = None, method: str = "centroid",
                  line_sigma_px: float = 1.5, orientation: str = "auto",
                  fit_method: str = "irls", flip_sign: bool = False, fps: float | None = None,
                  shear_rate: float | None = None, radius_m: float | None = None,
                  disk_px: tuple[float, float, float] | None = None,
                  roi: tuple[int, int, int, int] | None = None,
                  camera_matrix=None, dist_coeffs=None, start: int = 0, stop: int | None = None,
                  jobs: int = 1, chunk: int | None = None, progress: bool = False,
                  no_disk: bool = False, bit_depth: int | None = None,
                  overlay_dir: str | os.PathLike | None = None, overlay_every: int = 1,
                  **options) -> pandas.DataFrame:
    """Curvature and height of the disk along the laser line, per frame.

    Parameters
    ----------
    frames : FrameSource
        E.g. :func:`imaging.frames.open_frames` or :class:`~imaging.frames.ArrayFrames`.
    um_per_px : float
        Pixel size, micrometres.
    laser_angle_deg, tan_alpha : float
        The sheet angle in the fluid (exactly one of them; see
        :func:`imaging.geometry.calibrate_tan_alpha`).
    method : {"centroid", "gaussian", "steger", "parabola3"}
    line_sigma_px : float
        Gaussian sigma of the line profile, px.
    orientation : {"auto", "vertical", "horizontal"}
        ``"auto"`` detects it on the first measurable frame (of each work
        unit) and keeps it.
    fit_method : {"irls", "ransac"}
    flip_sign : bool
        Mirrored set-up: flips the sign of kappa and height.
    fps : float, optional
        Frame rate; default ``frames.fps`` (times are NaN if neither).
    shear_rate : float, optional
        1/s; adds ``strain = shear_rate * time_s``.
    radius_m : float, optional
        Disk radius a, m; adds ``a_kappa = radius_m * kappa_per_m``.
    disk_px, roi : optional
        Manual disk ``(cx, cy, r)`` / region ``(row0, row1, col0, col1)``, px.
        Both must lie inside the frame.
    no_disk : bool
        Measure the line over the region (or whole frame) without a disk.
    bit_depth : int, optional
        Effective bit depth of integer frames; default detected from the data
        (:func:`imaging.bitdepth.detect_bit_depth`). Recorded in the column
        ``bit_depth`` (-1 for float frames or unread ones) and ``attrs``.
    overlay_dir : path-like, optional
        Write a PNG overlay (:mod:`imaging.overlay`) of every
        ``overlay_every``-th frame and of every flagged frame there.
    camera_matrix, dist_coeffs : optional
        OpenCV lens model; line points are undistorted before the fit.
    start, stop : int
        Frame range (stop exclusive, default all).
    jobs : int
        Worker processes (spawn start method); 1 runs in this process.
    chunk : int, optional
        Frames per work unit (default ``min(64, max(4, n / (4 jobs)))``).
    progress : bool
        Show a tqdm progress bar on stderr.
    **options
        Further :class:`ExtractOptions` fields (``margin_px``, ``min_contrast``,
        ``max_gap_frac``, ...).

    Returns
    -------
    pandas.DataFrame
        One row per frame, columns:

        ``frame`` (int), ``time_s`` (s, ``frame / fps``),
        ``strain`` (``shear_rate * time_s``; only with ``shear_rate``),
        ``kappa_per_m`` (1/m, > 0 concave up), ``kappa_err_per_m`` (standard
        error), ``a_kappa`` (only with ``radius_m``), ``kappa_per_px`` (the
        fitted line's curvature in the image, 1/px, after undistortion; needs
        neither pixel size nor sheet angle), ``height_m`` (m, height at
        the centre, see ``reference_across_px``), ``height_err_m``,
        ``fit_rms_px`` (RMS residual of the kept points, px), ``n_points``
        (points kept by the fit; points found for failures), ``ok`` (bool),
        ``reason`` (empty when ok), ``orientation``, ``disk_cx_px``,
        ``disk_cy_px``, ``disk_r_px`` (disk found, px), ``bit_depth``. Every
        measured number is NaN where ``ok`` is False. A frame that cannot be
        read is a row with ``ok = False`` and reason ``unreadable frame: ...``.

    Raises
    ------
    ValueError
        Bad options, a region or fixed disk outside the frame, frames of
        different sizes, or no frame that can be read.
    """
    if (laser_angle_deg is None) == (tan_alpha is None):
        raise ValueError("give exactly one of laser_angle_deg and tan_alpha")
    ta = tan_alpha_from_deg(laser_angle_deg) if tan_alpha is None else float(tan_alpha)
    geo = Geometry(float(um_per_px), ta, -1 if flip_sign else 1,
                   None if camera_matrix is None else np.asarray(camera_matrix, float),
                   None if dist_coeffs is None else np.asarray(dist_coeffs, float).ravel())
    n = len(frames)
    stop = n if stop is None else min(int(stop), n)
    start = int(start)
    if not 0 <= start <= stop:
        raise ValueError(f"bad frame range {start}..{stop} of {n} frames")
    check_bit_depth(bit_depth)
    if bit_depth is None:
        bit_depth = detect_bit_depth(frames, start=start, stop=stop)
    first = _first_readable(frames, start, stop)
    if first is not None:
        if roi is not None:
            check_roi(roi, first.shape)
        if disk_px is not None:
            cx, cy, r = (float(v) for v in disk_px)
            r0, r1, c0, c1 = roi if roi is not None else (0, first.shape[0], 0, first.shape[1])
            if not (c0 <= cx < c1 and r0 <= cy < r1):
                raise ValueError(f"fixed disk centre ({cx:g}, {cy:g}) px is outside the "
                                 f"{'region of interest' if roi is not None else 'frame'}")
        check_bit_depth(bit_depth, first.dtype)
    opts = ExtractOptions(geo, method=method, line_sigma_px=line_sigma_px, orientation=orientation,
                          fit_method=fit_method, disk_px=disk_px, roi=roi, no_disk=no_disk,
                          bit_depth=bit_depth, **options)
    overlay = None
    if overlay_dir is not None:
        if int(overlay_every) < 1:
            raise ValueError(f"overlay_every must be >= 1, got {overlay_every}")
        if not os.path.isdir(overlay_dir):
            raise ValueError(f"overlay folder does not exist: {overlay_dir}")
        overlay = (os.fspath(overlay_dir), int(overlay_every))
    if int(jobs) < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")
    if chunk is None:
        chunk = int(min(64, max(4, math.ceil((stop - start) / (4 * int(jobs))))))
    if chunk < 1:
        raise ValueError(f"chunk must be >= 1, got {chunk}")
    fps_ = fps if fps is not None else getattr(frames, "fps", None)
    if fps_ is not None and not (float(fps_) > 0):
        raise ValueError(f"fps must be positive, got {fps_}")
    for name, v in (("shear_rate", shear_rate), ("radius_m", radius_m)):
        if v is not None:
            finite_positive(name, v)

    from tqdm import tqdm
    bar = tqdm(total=stop - start, file=sys.stderr, disable=not progress, unit="frame",
               desc="extract", leave=False)
    rows = []
    try:
        if int(jobs) == 1 or stop - start <= chunk:
            for s in range(start, stop, chunk):
                e = min(s + chunk, stop)
                rows.extend(_measure_range(frames, s, e, opts, overlay))
                bar.update(e - s)
        else:
            ctx = mp.get_context("spawn")
            ex = ProcessPoolExecutor(max_workers=int(jobs), mp_context=ctx,
                                     initializer=_worker_init, initargs=(os.getpid(),))
            try:
                # workers start with Ctrl-C blocked (inherited): this process handles it
                # and stops them, instead of each printing its own traceback
                old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
                try:
                    futs = {ex.submit(_measure_range, frames, s, min(s + chunk, stop), opts,
                                      overlay):
                            min(s + chunk, stop) - s for s in range(start, stop, chunk)}
                finally:
                    signal.pthread_sigmask(signal.SIG_SETMASK, old)
                for fu in as_completed(futs):
                    rows.extend(fu.result())
                    bar.update(futs[fu])
            except BaseException:  # Ctrl-C, SIGTERM or an error: stop now, not after the queue
                ex.shutdown(wait=False, cancel_futures=True)
                for proc in list((getattr(ex, "_processes", None) or {}).values()):
                    proc.terminate()
                raise
            ex.shutdown()
    finally:
        bar.close()
    rows.sort(key=lambda r: r[0])
    if rows and all(r[9].startswith("unreadable frame") for r in rows):
        raise ValueError(f"no frame can be read ({rows[0][9]})")
    import pandas as pd  # here: worker processes that only measure need not import it

    df = pd.DataFrame(rows, columns=["frame", "kappa_per_m", "kappa_err_per_m", "kappa_per_px",
                                     "height_m", "height_err_m", "fit_rms_px", "n_points", "ok",
                                     "reason", "orientation", "disk_cx_px", "disk_cy_px",
                                     "disk_r_px", "bit_depth"])
    df["frame"] = df["frame"].astype(np.int64)
    df["bit_depth"] = df["bit_depth"].astype(np.int64)
    df["n_points"] = df["n_points"].astype(np.int64)
    df["ok"] = df["ok"].astype(bool)
    df.insert(1, "time_s", df["frame"] / float(fps_) if fps_ is not None else np.nan)
    pos = 2
    if shear_rate is not None:
        df.insert(pos, "strain", float(shear_rate) * df["time_s"])
        pos += 1
    if radius_m is not None:
        df.insert(df.columns.get_loc("kappa_err_per_m") + 1, "a_kappa",
                  float(radius_m) * df["kappa_per_m"])
    df.attrs.update(um_per_px=float(um_per_px), tan_alpha=ta, sign=geo.sign, method=method,
                    fit_method=fit_method, fps=fps_,
                    bit_depth=-1 if bit_depth is None else int(bit_depth))
    return df


def _first_readable(frames, start, stop, tries: int = 16):
    """The first frame of ``[start, stop)`` that can be read (None if none of the first few)."""
    for i in range(start, min(stop, start + tries)):
        try:
            return frames.get_frame(i)
        except UnreadableFrame:
            continue
    return None
