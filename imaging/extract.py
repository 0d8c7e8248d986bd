"""The pipeline over a video: frames -> disk -> line points -> parabola -> kappa(t) table.

One job: :func:`extract_kappa` checks its arguments, cuts the frame range into
work units (:func:`imaging._rows.measure_range`), runs them in this process or
in a spawn process pool (:mod:`imaging._pool`) and assembles one DataFrame row
per frame. Frames that cannot be analysed are kept, with ``ok = False`` and a
``reason``, never silently fitted. One frame is analysed by
:func:`~imaging.measure.measure_frame` (:mod:`imaging.measure`) with
:class:`~imaging.options.ExtractOptions` (:mod:`imaging.options`); both are
importable from here too.
"""

from __future__ import annotations

import math
import os
import sys
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from ._pool import _worker_init as _worker_init  # (benchmarks time the pool's start-up)
from ._pool import run_in_pool
from ._rows import ROW_FIELDS, measure_range
from ._validate import finite_positive
from .bitdepth import check_bit_depth, detect_bit_depth
from .frames import UnreadableFrame
from .geometry import Geometry
from .measure import DISK_HINT, FrameMeasurement, measure_frame
from .options import ExtractOptions
from .roi import Roi, as_roi

if TYPE_CHECKING:
    import pandas

__all__ = ["ExtractOptions", "FrameMeasurement", "measure_frame", "extract_kappa", "COLUMNS",
           "Roi", "DISK_HINT"]

#: columns of :func:`extract_kappa`'s table, always present
COLUMNS = ("frame", "time_s", "kappa_per_m", "kappa_err_per_m", "kappa_per_px", "height_m",
           "height_err_m", "fit_rms_px", "line_angle_deg", "line_sigma_est_px", "n_points",
           "ok", "reason", "orientation", "disk_cx_px", "disk_cy_px", "disk_r_px", "bit_depth",
           "roi")


#: the keywords of the keyword form that build the Geometry
_GEOMETRY_KW = ("um_per_px", "laser_angle_deg", "tan_alpha", "flip_sign", "camera_matrix",
                "dist_coeffs")


def extract_kappa(frames, geometry: Geometry | None = None,
                  options: ExtractOptions | None = None, *, start: int | None = None,
                  stop: int | None = None, jobs: int = 1, fps: float | None = None,
                  shear_rate: float | None = None, radius_m: float | None = None,
                  chunk: int | None = None, progress: bool = False,
                  overlay_dir: str | os.PathLike | None = None, overlay_every: int = 1,
                  overlay_axes: bool = False, rois=None, **keywords) -> pandas.DataFrame:
    """Curvature and height of the disk along the laser line, per frame.

    Parameters
    ----------
    frames : sequence of ndarray
        A frame sequence (:func:`imaging.frames.open_frames`), or anything
        :func:`imaging.frames.as_frames` takes (a NumPy stack (T, H, W[, 3]),
        a pims reader, a list of arrays).
    geometry : Geometry
        Scales, sheet angle, sign, camera model
        (:meth:`imaging.geometry.Geometry.from_files` reads the calibration files).
    options : ExtractOptions, optional
        How each frame is analysed (its ``geometry`` is replaced by
        ``geometry``); default ``ExtractOptions()``.
    start, stop : int, optional
        Frame range (stop exclusive; default all).
    jobs : int
        Worker processes (spawn start method); 1 runs in this process.
    fps : float, optional
        Frame rate; default ``frames.fps`` (times are NaN if neither).
    shear_rate : float, optional
        1/s; adds ``strain = shear_rate * time_s``.
    radius_m : float, optional
        Disk radius a, m; adds ``a_kappa = radius_m * kappa_per_m``.
    chunk : int, optional
        Frames per work unit (default ``min(64, max(4, n / (4 jobs)))``).
    progress : bool
        Show a tqdm progress bar on stderr.
    overlay_dir : path-like, optional
        Write a PNG overlay (:mod:`imaging.overlay`) of every
        ``overlay_every``-th frame and of every flagged frame there
        (``overlay_axes``: framed with pixel-coordinate axes, the text above).
    rois : sequence of Roi or of (range, Roi), optional
        Several regions of interest in one run (instead of ``options.roi``):
        a ``(range(a, b), roi)`` pair is the region of frames ``a..b-1``; a
        region without a range is tried on every frame that no range holds,
        in order, until one measures ok (a line that moves between two parts
        of the view). The column ``roi`` says which region each row used.
    **keywords
        The keyword form, instead of ``geometry`` and ``options``: the
        :class:`Geometry` keywords ``um_per_px`` (micrometres; None only with
        ``no_disk``: then only ``kappa_per_px`` is computed and the columns
        in metres are NaN), ``laser_angle_deg`` or ``tan_alpha``,
        ``flip_sign``, ``camera_matrix``, ``dist_coeffs``, and any
        :class:`ExtractOptions` field (``method``, ``line_sigma_px``, ``roi``,
        ``disk_px``, ``no_disk``, ``bit_depth``, ...).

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
        from its FWHM, px, also on flagged frames where found: a
        line much wider than ``line_sigma_px`` is located with too narrow a
        window; from the mean profile along the line where single rows are too
        noisy; NaN only where no line point was found, never on an ok row), ``n_points``
        (points kept by the fit; points found for failures), ``ok`` (bool),
        ``reason`` (empty when ok), ``orientation``, ``disk_cx_px``,
        ``disk_cy_px``, ``disk_r_px`` (disk found, px), ``bit_depth``, ``roi``
        (the region used, ``"x,y,w,h"``; "" for the whole frame). Every
        derived number (kappa to ``line_angle_deg``) is NaN where ``ok`` is
        False. A frame that cannot be
        read is a row with ``ok = False`` and reason ``unreadable frame: ...``.

        ``attrs`` records the settings that made the table: ``um_per_px``,
        ``tan_alpha``, ``sign``, ``camera_file``, ``camera_sha256``,
        ``camera_model``, ``laser_file``, ``channel``, ``roi`` (``"x,y,w,h"`` or
        ""), ``method``, ``fit_method``, ``line_sigma_px``, ``fps``, ``bit_depth``.

    Raises
    ------
    ValueError
        Bad options, a region or fixed disk outside the frame, frames of
        different sizes, or no frame that can be read.
    """
    from .frames import as_frames
    frames = as_frames(frames)
    if geometry is None:
        geo_kw = {k: keywords.pop(k) for k in _GEOMETRY_KW if k in keywords}
        geometry = Geometry.from_files(
            um_per_px=geo_kw.get("um_per_px"), laser_angle_deg=geo_kw.get("laser_angle_deg"),
            tan_alpha=geo_kw.get("tan_alpha"), flip_sign=bool(geo_kw.get("flip_sign", False)),
            camera_matrix=geo_kw.get("camera_matrix"), dist_coeffs=geo_kw.get("dist_coeffs"),
            no_disk=bool(keywords.get("no_disk", False)))
    elif any(k in keywords for k in _GEOMETRY_KW):
        raise ValueError("give the geometry either as a Geometry or as keywords, not both")
    if options is None:
        options = ExtractOptions(geometry, **keywords)
    elif keywords:
        options = replace(options, geometry=geometry, **keywords)
    else:
        options = replace(options, geometry=geometry)
    if not geometry.scaled and not options.no_disk:
        raise ValueError("a pixel size (um_per_px) is needed to measure a disk; without one "
                         "only a line without a disk (no_disk) can be analysed, in 1/px")
    n = len(frames)
    stop = n if stop is None else min(int(stop), n)
    start = 0 if start is None else int(start)
    if not 0 <= start <= stop:
        raise ValueError(f"bad frame range {start}..{stop} of {n} frames")
    bit_depth = options.bit_depth
    if bit_depth is None:
        bit_depth = detect_bit_depth(frames, start=start, stop=stop)
    rois = _regions(rois)
    first = _first_readable(frames, start, stop)
    if first is not None:
        _check_against_frame(options, first)
        for _, _, r in rois or ():
            _check_against_frame(replace(options, roi=r), first)
        check_bit_depth(bit_depth, first.dtype)
    opts = replace(options, bit_depth=bit_depth)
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

    rows = _run_units(frames, start, stop, chunk, opts, overlay, int(jobs), progress, rois)
    reason = ROW_FIELDS.index("reason")
    if rows and all(r[reason].startswith("unreadable frame") for r in rows):
        raise ValueError(f"no frame can be read ({rows[0][reason]})")
    df = _table(rows, fps_, shear_rate, radius_m)
    if not geometry.scaled:
        for col in ("kappa_per_m", "kappa_err_per_m", "height_m", "height_err_m", "a_kappa"):
            if col in df:
                df[col] = np.nan
    df.attrs.update(settings(geometry, opts, channel=getattr(frames, "channel", "luminance")),
                    fps=fps_, bit_depth=-1 if bit_depth is None else int(bit_depth))
    if rois:
        df.attrs["roi"] = "; ".join((f"{a}-{b - 1}:" if a is not None else "") + r.text
                                    for a, b, r in rois)
    return df


def settings(geometry: Geometry, opts: ExtractOptions, *, channel: str = "luminance") -> dict:
    """The calibration and measurement settings a kappa table records in ``attrs``."""
    return dict(um_per_px=geometry.um_per_px if geometry.scaled else None,
                tan_alpha=geometry.tan_alpha if geometry.scaled else None,
                sign=geometry.sign, camera_file=geometry.camera_file,
                camera_sha256=geometry.camera_sha256, camera_model=geometry.camera_model,
                laser_file=geometry.laser_file, channel=channel,
                roi="" if opts.roi is None else opts.roi.text, method=opts.method,
                fit_method=opts.fit_method, line_sigma_px=float(opts.line_sigma_px))


def _check_against_frame(opts: ExtractOptions, first: np.ndarray) -> None:
    """The region and the fixed disk against the first readable frame (ValueError)."""
    roi = opts.roi
    if roi is not None:
        roi.check(first.shape)
    if opts.disk_px is not None:
        cx, cy, _ = (float(v) for v in opts.disk_px)
        box = roi if roi is not None else Roi(0, 0, first.shape[1], first.shape[0])
        if not box.contains(cx, cy):
            raise ValueError(f"fixed disk centre ({cx:g}, {cy:g}) px is outside the "
                             f"{'region of interest' if roi is not None else 'frame'}")


def _regions(rois):
    """``rois`` as a list of ``(start, stop, Roi)`` (None, None for no range), checked."""
    if rois is None:
        return None
    out = []
    for item in rois:
        if isinstance(item, (Roi, str)):
            out.append((None, None, as_roi(item)))
            continue
        try:
            rng, roi = item
        except (TypeError, ValueError):
            raise ValueError(f"rois takes Roi or (range, Roi) items, got {item!r}") from None
        if not isinstance(rng, range) or rng.step != 1 or len(rng) == 0:
            raise ValueError(f"a region's frames must be a non-empty range(a, b), got {rng!r}")
        out.append((rng.start, rng.stop, as_roi(roi)))
    if not out:
        raise ValueError("rois is empty")
    spans = sorted((a, b) for a, b, _ in out if a is not None)
    for (a0, b0), (a1, b1) in zip(spans, spans[1:], strict=False):
        if a1 < b0:
            raise ValueError(f"frame ranges {a0}-{b0 - 1} and {a1}-{b1 - 1} overlap")
    return out


def _run_units(frames, start, stop, chunk, opts, overlay, jobs, progress, rois=None) -> list:
    """Measure ``[start, stop)`` in work units, here or in a pool; rows in frame order."""
    from tqdm import tqdm
    bar = tqdm(total=stop - start, file=sys.stderr, disable=not progress, unit="frame",
               desc="extract", leave=False)
    rows = []
    units = [(frames, s, min(s + chunk, stop), opts, overlay, rois)
             for s in range(start, stop, chunk)]
    try:
        if jobs == 1 or stop - start <= chunk:
            for unit in units:
                rows.extend(measure_range(*unit))
                bar.update(unit[2] - unit[1])
        else:
            def done(i, unit_rows):
                rows.extend(unit_rows)
                bar.update(units[i][2] - units[i][1])

            run_in_pool(measure_range, units, jobs=jobs, on_result=done)
    finally:
        bar.close()
    rows.sort(key=lambda r: r[0])
    return rows


def _table(rows, fps_, shear_rate, radius_m):
    import pandas as pd  # here: worker processes that only measure need not import it

    df = pd.DataFrame(rows, columns=list(ROW_FIELDS))
    for col in ("frame", "bit_depth", "n_points"):
        df[col] = df[col].astype(np.int64)
    df["ok"] = df["ok"].astype(bool)
    df.insert(1, "time_s", df["frame"] / float(fps_) if fps_ is not None else np.nan)
    if shear_rate is not None:
        df.insert(2, "strain", float(shear_rate) * df["time_s"])
    if radius_m is not None:
        df.insert(df.columns.get_loc("kappa_err_per_m") + 1, "a_kappa",
                  float(radius_m) * df["kappa_per_m"])
    return df


def _first_readable(frames, start, stop, tries: int = 16):
    """The first frame of ``[start, stop)`` that can be read (None if none of the first few)."""
    for i in range(start, min(stop, start + tries)):
        try:
            return frames[i]
        except UnreadableFrame:
            continue
    return None
