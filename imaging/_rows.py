"""A work unit: frames ``[start, stop)`` -> table rows, decoding ahead in a reader thread.

One job: turn a range of frames into the rows of :func:`imaging.extract.extract_kappa`'s
table (:func:`measure_range`, with :func:`frames_ahead` decoding frame ``i + 1`` while
frame ``i`` is analysed). It runs in the calling process or in a pool worker
(:mod:`imaging._pool`), so it imports neither pandas nor the pool.
"""

from __future__ import annotations

import math
import os
from dataclasses import replace

from .frames import FrameSource, UnreadableFrame
from .measure import measure_frame
from .options import ExtractOptions

__all__ = ["ROW_FIELDS", "frames_ahead", "measure_range"]

#: the fields of a row of :func:`measure_range`, in order
ROW_FIELDS = ("frame", "kappa_per_m", "kappa_err_per_m", "kappa_per_px", "height_m",
              "height_err_m", "fit_rms_px", "line_angle_deg", "line_sigma_est_px", "n_points",
              "ok", "reason", "orientation", "disk_cx_px", "disk_cy_px", "disk_r_px", "bit_depth",
              "roi")


def frames_ahead(frames: FrameSource, start: int, stop: int):
    """Yield ``(i, frame, error)``, decoding frame ``i + 1`` in a thread while ``i`` is analysed.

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


_NAN_ROW = (math.nan,) * 8


def rois_for(i: int, rois) -> list:
    """The regions of interest to try on frame ``i``: those whose frame range holds it
    (the first), else the ones without a range, in order."""
    ranged = [r for a, b, r in rois if a is not None and a <= i < b]
    if ranged:
        return ranged[:1]
    return [r for a, _, r in rois if a is None]


def measure_range(frames: FrameSource, start: int, stop: int, opts: ExtractOptions,
                  overlay: tuple | None = None, rois=None) -> list[tuple]:
    """Measure frames ``[start, stop)``: one row (the fields of :data:`ROW_FIELDS`) a frame.

    The work unit of :func:`imaging.extract.extract_kappa`, in this process or in a
    pool worker. With ``orientation="auto"`` the first orientation detected is kept
    for the rest of the unit (per region of interest).

    Parameters
    ----------
    frames : FrameSource
    start, stop : int
        Frame range, stop exclusive.
    opts : ExtractOptions
    overlay : (folder, every[, axes]), optional
        Write an overlay PNG of every ``every``-th frame and of every flagged one
        (with pixel-coordinate axes when ``axes``).
    rois : sequence of (start or None, stop or None, Roi), optional
        Several regions of interest: each frame is analysed in the one whose frame
        range holds it, else in each region without a range in turn until one
        measures ok (the row is the first region's when none does). Default:
        ``opts.roi`` for every frame.

    Returns
    -------
    list of tuple
        In frame order; an unreadable frame is a row with ``ok`` False and
        reason ``unreadable frame: ...``; the last field is the region used
        (``"x,y,w,h"``, "" for the whole frame).
    """
    out = []
    locked: dict = {}
    for i, frame, err in frames_ahead(frames, start, stop):
        if err is not None:
            out.append((i, *_NAN_ROW, 0, False,
                        f"unreadable frame: {err}", "", math.nan, math.nan, math.nan, -1, ""))
            continue
        tries = [opts.roi] if not rois else rois_for(i, rois)
        if not tries:
            out.append((i, *_NAN_ROW, 0, False, "no region of interest for this frame", "",
                        math.nan, math.nan, math.nan, -1, ""))
            continue
        first = None
        for roi in tries:
            o = replace(opts, roi=roi, orientation=locked.get(roi, opts.orientation))
            m = measure_frame(frame, o)
            if first is None:
                first = (m, o)
            if m.ok:
                break
        else:
            m, o = first
        if opts.orientation == "auto" and m.ok:
            # the set-up fixes the orientation: keep the first one detected
            locked[o.roi] = m.orientation
        f, d = m.fit, m.disk
        nums = ((f.kappa_per_m, f.kappa_err_per_m, m.kappa_per_px, f.height_m, f.height_err_m,
                 f.rms_m / opts.geometry.px_m,
                 math.degrees(math.atan(f.coeffs[1])) + float(opts.roll_deg))
                if f.ok else (math.nan,) * 7) + (m.line_sigma_est_px,)
        out.append((i, *nums, f.n_points if f.ok else f.n_total,
                    bool(f.ok), f.reason, m.orientation, d.cx_px, d.cy_px, d.r_px,
                    -1 if m.bit_depth is None else int(m.bit_depth),
                    "" if o.roi is None else o.roi.text))
        if overlay is not None and (not f.ok or i % overlay[1] == 0):
            from .overlay import write_overlay
            write_overlay(os.path.join(overlay[0], f"frame_{i:06d}.png"), frame, m,
                          px_m=opts.geometry.px_m, scaled=opts.geometry.scaled,
                          axes=len(overlay) > 2 and bool(overlay[2]))
    return out
