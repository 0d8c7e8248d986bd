"""Overlays: what the extractor found, drawn on the frame.

:func:`draw_overlay` returns a BGR uint8 image with the region of interest
(yellow rectangle), the disk (blue circle), the candidate line points that
did not reach the fit (red), the fitted points (green; orange where the robust
fit's residual is large) and the fitted parabola (magenta), plus the
measurement or the reason in the top-left corner. With a camera model the
fitted points and the parabola are in undistorted coordinates (they sit next
to the line by the lens' distortion); the candidates are where the line is in
the frame. :func:`write_overlay` writes it as PNG. :func:`annotate` draws the
same on the user's matplotlib axes (trackpy style) and returns them.
"""

from __future__ import annotations

import math
import os

import numpy as np

from ._cv import cv2
from .bitdepth import to_uint8
from .geometry import from_sheet_frame, to_sheet_frame

__all__ = ["draw_overlay", "write_overlay", "annotate"]

_YELLOW, _BLUE, _RED, _GREEN, _ORANGE, _MAGENTA, _WHITE = (
    (0, 255, 255), (255, 128, 0), (0, 0, 255), (0, 220, 0), (0, 140, 255), (255, 0, 255),
    (255, 255, 255))


def _xy(along, across, orientation):
    """Image (x=col, y=row) from (along, across)."""
    if orientation == "horizontal":
        return np.asarray(along, float), np.asarray(across, float)
    return np.asarray(across, float), np.asarray(along, float)


def _dots(img, x, y, colour):
    xi = np.rint(x).astype(np.int64)
    yi = np.rint(y).astype(np.int64)
    ok = (xi >= 0) & (xi < img.shape[1]) & (yi >= 0) & (yi < img.shape[0])
    img[yi[ok], xi[ok]] = colour


def draw_overlay(frame: np.ndarray, m, *, px_m: float, scaled: bool = True,
                 axes: bool = False) -> np.ndarray:
    """Draw one frame's measurement.

    Parameters
    ----------
    frame : ndarray, shape (H, W) or (H, W, 3)
        The frame analysed (grey of any depth, or BGR).
    m : FrameMeasurement
    px_m : float
        Pixel size, m (the fit's coefficients are in metres).
    scaled : bool
        False: the pixel size is a placeholder; only the curvature in 1/px is shown.
    axes : bool
        Frame the image with pixel-coordinate axes (ticks and labels on a margin
        left and on top) and put the text in a band above them, off the image.

    Returns
    -------
    ndarray, shape (H, W, 3), uint8
        Or, with ``axes``, shape (H + top, W + left, 3): the frame at offset
        (top, left), its pixel (0, 0) there.
    """
    g = frame if frame.ndim == 2 else cv2.cvtColor(frame[:, :, :3], cv2.COLOR_BGR2GRAY)
    img = cv2.cvtColor(np.ascontiguousarray(to_uint8(g, m.bit_depth)), cv2.COLOR_GRAY2BGR)
    if m.roi is not None:
        q = m.roi
        cv2.rectangle(img, (q.x, q.y), (q.x + q.w - 1, q.y + q.h - 1), _YELLOW, 1)
    d = m.disk
    if d.ok and math.isfinite(d.r_px):
        cv2.circle(img, (round(d.cx_px * 16), round(d.cy_px * 16)),
                   round(d.r_px * 16), _BLUE, 1, cv2.LINE_AA, 4)
    o = m.orientation or "vertical"
    _dots(img, *_xy(m.image_along_px, m.image_across_px, o), _RED)
    f = m.fit
    al, ac = np.asarray(m.along_px, float), np.asarray(m.across_px, float)
    if al.size:
        c0_, c1_, c2_ = f.coeffs
        if all(math.isfinite(c) for c in f.coeffs) and math.isfinite(m.centre_along_px):
            roll = float(getattr(m, "roll_deg", 0.0))
            ca, cc = m.centre_along_px, m.centre_across_px
            ral, rac = to_sheet_frame(al, ac, ca, cc, roll) if roll else (al, ac)
            s = (ral - ca) * px_m
            res = (rac * px_m - (c0_ + c1_ * s + c2_ * s * s)) / px_m
            rms = float(np.sqrt(np.median(res ** 2))) if res.size else 0.0
            far = np.abs(res) > max(4.0 * rms, 1.0)
            _dots(img, *_xy(al[~far], ac[~far], o), _GREEN)
            _dots(img, *_xy(al[far], ac[far], o), _ORANGE)
            a = np.linspace(ral.min(), ral.max(), 200)
            sa = (a - ca) * px_m
            b = (c0_ + c1_ * sa + c2_ * sa * sa) / px_m
            if roll:
                a, b = from_sheet_frame(a, b, ca, cc, roll)
            x, y = _xy(a, b, o)
            pts = np.rint(np.stack([x, y], -1) * 16).astype(np.int32).reshape(-1, 1, 2)
            cv2.polylines(img, [pts], False, _MAGENTA, 1, cv2.LINE_AA, 4)
        else:
            _dots(img, *_xy(al, ac, o), _GREEN)
    if f.ok:
        text = ((f"kappa {f.kappa_per_m:.4g} 1/m  " if scaled else "kappa ")
                + f"{m.kappa_per_px:.3g} 1/px  rms {f.rms_m / px_m:.2f} px")
    else:
        text = f.reason
    if axes:
        return _framed(img, text[:120])
    scale = max(0.45, img.shape[1] / 1600)
    org = (5, int(20 * scale / 0.5))
    (tw, _th), base = cv2.getTextSize(text[:120], cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
    cv2.rectangle(img, (0, 0), (min(tw + 10, img.shape[1] - 1), org[1] + base + 2), (0, 0, 0), -1)
    cv2.putText(img, text[:120], org, cv2.FONT_HERSHEY_SIMPLEX, scale, _WHITE, 1, cv2.LINE_AA)
    return img


def _tick_step(n: int) -> int:
    """A round tick spacing (px) giving about 4-10 ticks over ``n`` px."""
    for step in (10, 20, 25, 50, 100, 200, 250, 500, 1000, 2000, 5000):
        if n / step <= 10:
            return step
    return 10000


def _framed(img: np.ndarray, text: str) -> np.ndarray:
    """The overlay on a canvas with pixel-coordinate axes and the text above them."""
    H, W = img.shape[:2]
    font, fs = cv2.FONT_HERSHEY_SIMPLEX, 0.4
    (_, th), base = cv2.getTextSize("0", font, fs, 1)
    (lw, _), _ = cv2.getTextSize(str(max(H, W)), font, fs, 1)
    band = th + base + 8          # the text line
    top = band + th + base + 10   # text, then the x tick labels and ticks
    left = lw + 12
    canvas = np.zeros((H + top, W + left, 3), np.uint8)
    canvas[top:, left:] = img
    cv2.putText(canvas, text, (4, th + 4), font, fs, _WHITE, 1, cv2.LINE_AA)
    step = _tick_step(max(H, W))
    for x in range(0, W, step):
        cv2.line(canvas, (left + x, top - 4), (left + x, top - 1), _WHITE, 1)
        (tw, _), _ = cv2.getTextSize(str(x), font, fs, 1)
        cv2.putText(canvas, str(x), (left + x - tw // 2 if x else left, top - 6), font, fs,
                    _WHITE, 1, cv2.LINE_AA)
    for y in range(0, H, step):
        cv2.line(canvas, (left - 4, top + y), (left - 1, top + y), _WHITE, 1)
        (tw, _), _ = cv2.getTextSize(str(y), font, fs, 1)
        cv2.putText(canvas, str(y), (left - 6 - tw, top + y + (th // 2 if y else th)), font,
                    fs, _WHITE, 1, cv2.LINE_AA)
    return canvas


def write_overlay(path: str | os.PathLike, frame: np.ndarray, m, *, px_m: float,
                  scaled: bool = True, axes: bool = False) -> None:
    """:func:`draw_overlay` written as a PNG (atomically: a temporary file, then renamed)."""
    p = os.fspath(path)
    if os.path.lexists(p) and not os.path.isfile(p):  # a FIFO, device, link to one: never replaced
        raise OSError(f"overlay path {p!r} exists and is not a regular file")
    img = draw_overlay(frame, m, px_m=px_m, scaled=scaled, axes=axes)
    tmp = os.path.join(os.path.dirname(p) or ".", f".{os.path.basename(p)}.{os.getpid()}.tmp.png")
    try:
        if not cv2.imwrite(tmp, img):
            raise OSError(f"cannot write overlay {p}")
        os.replace(tmp, p)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def annotate(result, image: np.ndarray, ax=None, *, px_m: float | None = None):
    """Draw a frame's measurement over the frame on matplotlib axes, in pixel coordinates.

    Parameters
    ----------
    result : FrameMeasurement or a row of the kappa table
        A :class:`~imaging.measure.FrameMeasurement` draws the disk, the region
        of interest, the candidate points (red), the fitted points (green) and
        the parabola (magenta); a table row (``pandas.Series`` or mapping with
        ``disk_cx_px, disk_cy_px, disk_r_px, ok, reason, kappa_per_px``) draws
        the disk and the verdict.
    image : ndarray, shape (H, W) or (H, W, 3)
        The frame (grey, or BGR as OpenCV reads it).
    ax : matplotlib.axes.Axes, optional
        Default: a new figure's.
    px_m : float, optional
        Pixel size, m, of the fit's coefficients (a FrameMeasurement's parabola
        is drawn only with it; ``geometry.px_m``).

    Returns
    -------
    matplotlib.axes.Axes
    """
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Rectangle

    if ax is None:
        _, ax = plt.subplots()
    img = np.asarray(image)
    if img.ndim == 3:
        ax.imshow(img[:, :, 2::-1] if img.shape[2] >= 3 else img[:, :, 0], origin="upper")
    else:
        ax.imshow(img, cmap="gray", origin="upper")
    get = (lambda k, d=math.nan: getattr(result, k, d)) if hasattr(result, "fit") else \
        (lambda k, d=math.nan: result[k] if k in result else d)
    if hasattr(result, "fit"):
        d = result.disk
        cx, cy, r = d.cx_px, d.cy_px, d.r_px
        ok, reason, kpx = result.ok, result.reason, result.kappa_per_px
        if result.roi is not None:
            q = result.roi
            ax.add_patch(Rectangle((q.x - 0.5, q.y - 0.5), q.w, q.h, fill=False, ec="y", lw=1))
        o = result.orientation or "vertical"
        x, y = _xy(result.image_along_px, result.image_across_px, o)
        ax.plot(x, y, ".", ms=1, color="r", label="candidates")
        x, y = _xy(result.along_px, result.across_px, o)
        ax.plot(x, y, ".", ms=1, color="lime", label="fitted")
        f = result.fit
        if px_m and all(math.isfinite(c) for c in f.coeffs) and len(result.along_px):
            ca, cc = result.centre_along_px, result.centre_across_px
            roll = float(result.roll_deg)
            al = np.asarray(result.along_px, float)
            ral = to_sheet_frame(al, result.across_px, ca, cc, roll)[0] if roll else al
            a = np.linspace(ral.min(), ral.max(), 200)
            sa = (a - ca) * px_m
            b = (f.coeffs[0] + f.coeffs[1] * sa + f.coeffs[2] * sa * sa) / px_m
            if roll:
                a, b = from_sheet_frame(a, b, ca, cc, roll)
            ax.plot(*_xy(a, b, o), "-", color="m", lw=1, label="parabola")
    else:
        cx, cy, r = (float(get(k)) for k in ("disk_cx_px", "disk_cy_px", "disk_r_px"))
        ok, reason, kpx = bool(get("ok", False)), str(get("reason", "")), get("kappa_per_px")
    if all(math.isfinite(v) for v in (cx, cy, r)):
        ax.add_patch(Circle((cx, cy), r, fill=False, ec="tab:blue", lw=1))
    ax.set_title(f"kappa {kpx:.3g} 1/px" if ok else f"flagged: {reason}", fontsize=9)
    ax.set_xlabel("column, px")
    ax.set_ylabel("row, px")
    ax.set_xlim(-0.5, img.shape[1] - 0.5)
    ax.set_ylim(img.shape[0] - 0.5, -0.5)
    return ax
