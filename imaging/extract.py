"""The pipeline over a video: frames -> disk -> line points -> parabola -> kappa(t) table.

One job: :func:`extract_kappa` checks its arguments, cuts the frame range into
work units (:func:`imaging._rows.measure_range`), runs them in this process or
in a spawn process pool (:mod:`imaging._pool`) and assembles one DataFrame row
per frame. Frames that cannot be measured are kept, with ``ok = False`` and a
``reason``, never silently fitted. One frame is measured by
:func:`~imaging.measure.measure_frame` (:mod:`imaging.measure`) with
:class:`~imaging.options.ExtractOptions` (:mod:`imaging.options`); both are
importable from here too.
"""

from __future__ import annotations

import math
import os
import sys
from typing import TYPE_CHECKING

import numpy as np

from ._pool import _worker_init as _worker_init  # (benchmarks time the pool's start-up)
from ._pool import run_in_pool
from ._rows import ROW_FIELDS, measure_range
from ._validate import finite_positive
from .bitdepth import check_bit_depth, detect_bit_depth
from .frames import FrameSource, UnreadableFrame
from .geometry import Geometry, tan_alpha_from_deg
from .measure import DISK_HINT, FrameMeasurement, measure_frame
from .options import ExtractOptions, check_roi

if TYPE_CHECKING:
    import pandas

__all__ = ["ExtractOptions", "FrameMeasurement", "measure_frame", "extract_kappa", "COLUMNS",
           "check_roi", "DISK_HINT"]

#: columns of :func:`extract_kappa`'s table, always present
COLUMNS = ("frame", "time_s", "kappa_per_m", "kappa_err_per_m", "kappa_per_px", "height_m",
           "height_err_m", "fit_rms_px", "line_angle_deg", "line_sigma_est_px", "n_points",
           "ok", "reason", "orientation", "disk_cx_px", "disk_cy_px", "disk_r_px", "bit_depth")


def extract_kappa(frames: FrameSource, *, um_per_px: float | None,
                  laser_angle_deg: float | None = None,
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
                  overlay_axes: bool = False,
                  **options) -> pandas.DataFrame:
    """Curvature and height of the disk along the laser line, per frame.

    Parameters
    ----------
    frames : FrameSource
        E.g. :func:`imaging.frames.open_frames` or :class:`~imaging.frames.ArrayFrames`.
    um_per_px : float or None
        Pixel size, micrometres. None only with ``no_disk``: then neither it nor
        the sheet angle is needed, and only ``kappa_per_px`` (the line's
        curvature in the image) is measured; the columns in metres are NaN.
    laser_angle_deg, tan_alpha : float
        The sheet angle in the fluid (exactly one of them, unless ``um_per_px``
        is None; see :func:`imaging.geometry.calibrate_tan_alpha`).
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
        ``overlay_every``-th frame and of every flagged frame there
        (``overlay_axes``: framed with pixel-coordinate axes, the text above).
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
        ``fit_rms_px`` (RMS residual of the kept points, px),
        ``line_angle_deg`` (direction of the fitted line at the centre in the
        image, degrees from the along axis, positive when across grows along
        +along; on a flat target or a disk at rest it is the camera roll
        ``roll_deg``), ``line_sigma_est_px`` (the line's sigma across it
        measured from its FWHM, px, also on flagged frames where found: a
        line much wider than ``line_sigma_px`` is measured with too narrow a
        window; from the mean profile along the line where single rows are too
        noisy; NaN only where no line point was found, never on an ok row), ``n_points``
        (points kept by the fit; points found for failures), ``ok`` (bool),
        ``reason`` (empty when ok), ``orientation``, ``disk_cx_px``,
        ``disk_cy_px``, ``disk_r_px`` (disk found, px), ``bit_depth``. Every
        measured number (kappa to ``line_angle_deg``) is NaN where ``ok`` is
        False. A frame that cannot be
        read is a row with ``ok = False`` and reason ``unreadable frame: ...``.

    Raises
    ------
    ValueError
        Bad options, a region or fixed disk outside the frame, frames of
        different sizes, or no frame that can be read.
    """
    unscaled = um_per_px is None
    if unscaled and not no_disk:
        raise ValueError("a pixel size (um_per_px) is needed to measure a disk; without one "
                         "only a line without a disk (no_disk) is measured, in 1/px")
    if laser_angle_deg is not None and tan_alpha is not None:
        raise ValueError("give exactly one of laser_angle_deg and tan_alpha")
    if laser_angle_deg is None and tan_alpha is None and not unscaled:
        raise ValueError("give exactly one of laser_angle_deg and tan_alpha")
    if laser_angle_deg is None and tan_alpha is None:
        ta = 1.0  # no physical scale: only kappa_per_px, which needs no angle
    else:
        ta = tan_alpha_from_deg(laser_angle_deg) if tan_alpha is None else float(tan_alpha)
    geo = Geometry(1.0 if unscaled else float(um_per_px), ta, -1 if flip_sign else 1,
                   None if camera_matrix is None else np.asarray(camera_matrix, float),
                   None if dist_coeffs is None else np.asarray(dist_coeffs, float).ravel(),
                   scaled=not unscaled)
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
        overlay = (os.fspath(overlay_dir), int(overlay_every), bool(overlay_axes))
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
    units = [(frames, s, min(s + chunk, stop), opts, overlay) for s in range(start, stop, chunk)]
    try:
        if int(jobs) == 1 or stop - start <= chunk:
            for unit in units:
                rows.extend(measure_range(*unit))
                bar.update(unit[2] - unit[1])
        else:
            def done(i, unit_rows):
                rows.extend(unit_rows)
                bar.update(units[i][2] - units[i][1])

            run_in_pool(measure_range, units, jobs=int(jobs), on_result=done)
    finally:
        bar.close()
    rows.sort(key=lambda r: r[0])
    reason = ROW_FIELDS.index("reason")
    if rows and all(r[reason].startswith("unreadable frame") for r in rows):
        raise ValueError(f"no frame can be read ({rows[0][reason]})")
    import pandas as pd  # here: worker processes that only measure need not import it

    df = pd.DataFrame(rows, columns=list(ROW_FIELDS))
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
    if unscaled:
        for col in ("kappa_per_m", "kappa_err_per_m", "height_m", "height_err_m", "a_kappa"):
            if col in df:
                df[col] = np.nan
    df.attrs.update(um_per_px=None if unscaled else float(um_per_px),
                    tan_alpha=None if unscaled and laser_angle_deg is None and tan_alpha is None
                    else ta, sign=geo.sign, method=method,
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
