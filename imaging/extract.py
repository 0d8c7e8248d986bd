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

import numpy as np
import pandas as pd

from ._cv import cv2
from ._validate import finite_positive
from .disk import Disk, find_disk, to_uint8
from .fit import FIT_METHODS, LineFit, fit_laser_line
from .frames import FrameSource, to_grey
from .geometry import Geometry, tan_alpha_from_deg, undistort_points
from .line import METHODS, detect_orientation, line_window, row_line_points, steger_line_points

__all__ = ["ExtractOptions", "FrameMeasurement", "measure_frame", "extract_kappa", "COLUMNS"]

#: columns of :func:`extract_kappa`'s table, always present
COLUMNS = ("frame", "time_s", "kappa_per_m", "kappa_err_per_m", "height_m", "height_err_m",
           "fit_rms_px", "n_points", "ok", "reason", "orientation", "disk_cx_px",
           "disk_cy_px", "disk_r_px")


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
        Only this part of the frame is used.
    margin_px : float, optional
        Points closer than this to the rim are not used (default
        ``max(3 k, 0.03 r)``, ``k`` the window half-width).
    min_contrast : float
        Smallest line peak above background, 8-bit grey levels.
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
        if self.roi is not None:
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
        The parabola fit (``fit.ok`` False with the reason on failure).
    disk : Disk
    orientation : str
        "vertical", "horizontal" or "" (unknown).
    along_px, across_px : ndarray, shape (n,)
        Line points used (full-frame px; along = row for a vertical line).
    """
    fit: LineFit
    disk: Disk
    orientation: str
    along_px: np.ndarray = field(default_factory=lambda: np.empty(0))
    across_px: np.ndarray = field(default_factory=lambda: np.empty(0))

    @property
    def ok(self) -> bool:
        return self.fit.ok

    @property
    def reason(self) -> str:
        return self.fit.reason


def _fail(reason, disk, orientation="", along=None, across=None, n=0):
    e = np.empty(0)
    return FrameMeasurement(LineFit(False, reason, n_total=n), disk, orientation,
                            e if along is None else along, e if across is None else across)


def _grey_scale(dtype) -> float:
    """Grey levels of this dtype per 8-bit grey level."""
    dt = np.dtype(dtype)
    if dt == np.uint16:
        return 257.0
    if dt.kind == "f":
        return 1.0 / 255.0
    return 1.0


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
    r0 = c0 = 0
    img = frame
    if opts.roi is not None:
        r0, r1, c0, c1 = (int(v) for v in opts.roi)
        img = frame[r0:r1, c0:c1]
        if img.size == 0:
            raise ValueError(f"roi {opts.roi} is outside the frame {frame.shape}")
    H, W = img.shape
    if opts.disk_px is not None:
        cx, cy, R = (float(v) for v in opts.disk_px)
        disk = Disk(True, "", cx, cy, R)
        cx, cy = cx - c0, cy - r0
    else:
        d = find_disk(img)
        if not d.ok:
            return _fail(d.reason, d)
        disk = replace(d, cx_px=d.cx_px + c0, cy_px=d.cy_px + r0)
        cx, cy, R = d.cx_px, d.cy_px, d.r_px
    k, bgw = line_window(opts.line_sigma_px)
    margin = opts.margin_px if opts.margin_px is not None else max(3.0 * k, 0.03 * R)
    Rm = R - margin
    if Rm < 2 * k + 2:
        return _fail(f"no disk: radius {R:.0f} px too small for the margin", disk)

    orient = opts.orientation
    if orient == "auto":
        step = 4
        sub = np.ascontiguousarray(to_uint8(img)[::step, ::step])
        m = np.zeros(sub.shape, np.uint8)
        cv2.circle(m, (int(round(cx / step)), int(round(cy / step))), max(int(Rm / step), 1), 1, -1)
        orient = detect_orientation(sub, m)
        if not orient:
            return _fail("no line on the disk", disk)

    # work in a frame where the line runs along the rows
    rb0, rb1 = max(int(math.floor(cy - R)) - 1, 0), min(int(math.ceil(cy + R)) + 2, H)
    cb0, cb1 = max(int(math.floor(cx - R)) - 1, 0), min(int(math.ceil(cx + R)) + 2, W)
    if rb1 <= rb0 or cb1 <= cb0:
        return _fail("no disk: disk outside the frame", disk, orient)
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
        return _fail("no disk: too few rows on the disk", disk, orient)
    rows = np.arange(a_lo, a_hi + 1)
    half = np.sqrt(np.maximum(Rm * Rm - (rows - ca) ** 2, 0.0))
    lo = np.clip(np.ceil(cc - half), 0, Wg).astype(np.int64)
    hi = np.clip(np.floor(cc + half) + 1, 0, Wg).astype(np.int64)

    scale = _grey_scale(g.dtype)
    coarse_method = "centroid" if opts.method == "steger" else opts.method
    pos, amp = row_line_points(g, a_lo, lo, hi, method=coarse_method,
                               line_sigma_px=opts.line_sigma_px, track=True,
                               min_amp=opts.min_contrast * scale)
    fin = np.isfinite(pos)
    if not fin.any():
        return _fail("no line on the disk", disk, orient)
    amp_min = max(opts.min_contrast * scale, opts.min_amp_frac * float(np.median(amp[fin])))
    good = fin & (amp >= amp_min)
    along = rows[good].astype(np.float64)
    across = pos[good]
    if opts.method == "steger" and along.size >= opts.min_points:
        along, across = _steger_points(g, rows, lo, hi, pos, good, k, opts.line_sigma_px)

    n = along.size
    if n < opts.min_points:
        return _fail(f"no line on the disk ({n} points)", disk, orient, along + off_al,
                     across + off_ac, n)
    srt = along if opts.method != "steger" else np.sort(along)
    gap = float(np.max(np.diff(srt))) if n > 1 else 0.0
    if gap > opts.max_gap_frac * R:
        return _fail(f"broken line: gap of {gap:.0f} px", disk, orient, along + off_al,
                     across + off_ac, n)
    if srt[0] > ca - opts.min_span_frac * Rm or srt[-1] < ca + opts.min_span_frac * Rm:
        return _fail("line does not span the disk", disk, orient, along + off_al,
                     across + off_ac, n)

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
    if fit.ok and fit.rms_m / px > opts.max_rms_px:
        fit = replace(fit, ok=False, reason=f"poor fit: rms {fit.rms_m / px:.2f} px")
    return FrameMeasurement(fit, disk, orient, along_f, across_f)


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
def _measure_range(frames: FrameSource, start: int, stop: int, opts: ExtractOptions):
    out = []
    for i in range(start, stop):
        m = measure_frame(frames.get_frame(i), opts)
        if opts.orientation == "auto" and m.ok:
            # the set-up fixes the orientation: keep the first one detected
            opts = replace(opts, orientation=m.orientation)
        f, d = m.fit, m.disk
        out.append((i, f.kappa_per_m, f.kappa_err_per_m, f.height_m, f.height_err_m,
                    f.rms_m / opts.geometry.px_m, f.n_points if f.ok else f.n_total,
                    bool(f.ok), f.reason, m.orientation, d.cx_px, d.cy_px, d.r_px))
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
                  **options) -> pd.DataFrame:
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
        error), ``a_kappa`` (only with ``radius_m``), ``height_m`` (m, height at
        the centre, see ``reference_across_px``), ``height_err_m``,
        ``fit_rms_px`` (RMS residual of the kept points, px), ``n_points``
        (points kept by the fit; points found for failures), ``ok`` (bool),
        ``reason`` (empty when ok), ``orientation``, ``disk_cx_px``,
        ``disk_cy_px``, ``disk_r_px`` (disk found, px). Numbers are NaN where
        ``ok`` is False.
    """
    if (laser_angle_deg is None) == (tan_alpha is None):
        raise ValueError("give exactly one of laser_angle_deg and tan_alpha")
    ta = tan_alpha_from_deg(laser_angle_deg) if tan_alpha is None else float(tan_alpha)
    geo = Geometry(float(um_per_px), ta, -1 if flip_sign else 1,
                   None if camera_matrix is None else np.asarray(camera_matrix, float),
                   None if dist_coeffs is None else np.asarray(dist_coeffs, float).ravel())
    opts = ExtractOptions(geo, method=method, line_sigma_px=line_sigma_px, orientation=orientation,
                          fit_method=fit_method, disk_px=disk_px, roi=roi, **options)
    n = len(frames)
    stop = n if stop is None else min(int(stop), n)
    start = int(start)
    if not 0 <= start <= stop:
        raise ValueError(f"bad frame range {start}..{stop} of {n} frames")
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
                rows.extend(_measure_range(frames, s, e, opts))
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
                    futs = {ex.submit(_measure_range, frames, s, min(s + chunk, stop), opts):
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
    df = pd.DataFrame(rows, columns=["frame", "kappa_per_m", "kappa_err_per_m", "height_m",
                                     "height_err_m", "fit_rms_px", "n_points", "ok", "reason",
                                     "orientation", "disk_cx_px", "disk_cy_px", "disk_r_px"])
    df["frame"] = df["frame"].astype(np.int64)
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
                    fit_method=fit_method, fps=fps_)
    return df
