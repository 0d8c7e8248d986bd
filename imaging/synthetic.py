"""Synthetic camera frames with a known surface: the imaging ground truth.

Geometry (same as :mod:`imaging.geometry`): the camera looks down ``z``; image
coordinates in metres are counted from the disk centre,
``x = (col - cx) * px``, ``y = (row - cy) * px``. The laser sheet is
``z = tan(alpha) * (across - across0)``, where ``across`` is ``x`` for a
``"vertical"`` line (it runs along ``y``, the image rows) and ``y`` for a
``"horizontal"`` one. A surface ``z = h(x, y)`` therefore carries the line at
``across = across0 + h / tan(alpha)``; the sheet rises towards ``+across``
(``sign = +1`` in the extractor).

Intensities are given in 8-bit grey levels and scaled by ``(2**bits - 1)/255``
for other bit depths. The laser line's profile across is a Gaussian of
``line_sigma_px`` integrated exactly over each pixel (erf) with the local slope
of the sheet mismatch, so the per-row ground truth is the true intersection.
The line on the background lies on the plane ``z = background_z_m``.

The true curvature is that of the intersection curve seen in the
(along, z) plane, ``kappa = z'' / (1 + z'^2)^(3/2)`` at the disk centre, with
``kappa > 0`` for a disk concave up (rim above centre).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.special import erf

from ._cv import cv2
from ._validate import finite_positive, laser_angle

__all__ = ["c_shape", "s_shape", "saddle", "flat", "line_truth", "true_kappa",
           "SyntheticTruth", "render_frame", "write_video", "render_checkerboard",
           "render_line_through_lens"]

HeightFn = Callable[[np.ndarray, np.ndarray], np.ndarray]


# --------------------------------------------------------------------------- surfaces
def c_shape(kappa_per_m: float, *, z0_m: float = 0.0, axis: str = "y",
            tilt_x: float = 0.0, tilt_y: float = 0.0) -> HeightFn:
    """Parabolic cylinder bent along ``axis``: ``z = z0 + kappa s^2 / 2 + tilt``.

    ``kappa > 0`` is concave up. With no tilt along ``axis`` the curvature at
    the centre along ``axis`` is exactly ``kappa`` (1/m).
    """
    if axis not in ("x", "y"):
        raise ValueError(f"axis must be 'x' or 'y', got {axis!r}")

    def h(x, y):
        s = y if axis == "y" else x
        return z0_m + 0.5 * kappa_per_m * s * s + tilt_x * x + tilt_y * y
    return h


def s_shape(kappa_per_m: float, cubic_per_m2: float, *, z0_m: float = 0.0,
            axis: str = "y") -> HeightFn:
    """S-like cylinder ``z = z0 + kappa s^2/2 + cubic s^3`` (s along ``axis``)."""
    if axis not in ("x", "y"):
        raise ValueError(f"axis must be 'x' or 'y', got {axis!r}")

    def h(x, y):
        s = y if axis == "y" else x
        return z0_m + 0.5 * kappa_per_m * s * s + cubic_per_m2 * s ** 3
    return h


def saddle(kappa_y_per_m: float, kappa_x_per_m: float, *, z0_m: float = 0.0) -> HeightFn:
    """Quadric ``z = z0 + (kappa_x x^2 + kappa_y y^2)/2`` (a saddle when signs differ)."""
    def h(x, y):
        return z0_m + 0.5 * (kappa_x_per_m * x * x + kappa_y_per_m * y * y)
    return h


def flat(z0_m: float = 0.0) -> HeightFn:
    """Flat plate at height ``z0`` (calibration target)."""
    def h(x, y):
        return np.full(np.broadcast(x, y).shape, float(z0_m))
    return h


# --------------------------------------------------------------------------- ground truth
def _xy(along, across, orientation):
    return (across, along) if orientation == "vertical" else (along, across)


def line_truth(height: HeightFn, along_m: np.ndarray, *, tan_alpha: float,
               across0_m: float = 0.0, orientation: str = "vertical",
               n_iter: int = 60) -> np.ndarray:
    """Across position (m) of the sheet/surface intersection at each ``along``.

    Solves ``c = across0 + h(c, along)/tan_alpha`` (vertical line; roles of x and
    y swapped for a horizontal one) by fixed-point iteration, which converges
    while ``|dh/d across| < tan_alpha``.
    """
    along = np.asarray(along_m, dtype=np.float64)
    c = np.full_like(along, across0_m)
    for _ in range(n_iter):
        x, y = _xy(along, c, orientation)
        c_new = across0_m + np.asarray(height(x, y), dtype=np.float64) / tan_alpha
        if np.max(np.abs(c_new - c), initial=0.0) < 1e-15:
            c = c_new
            break
        c = c_new
    return c


def true_kappa(height: HeightFn, *, tan_alpha: float, across0_m: float = 0.0,
               orientation: str = "vertical", centre_along_m: float = 0.0,
               step_m: float = 2e-4) -> tuple[float, float, float]:
    """Curvature (1/m), height (m) and slope of the intersection curve at the centre.

    Central finite differences of ``z(along) = tan_alpha (c(along) - across0)``
    with step ``step_m`` (exact for quadratic curves).
    """
    s = centre_along_m + step_m * np.array([-2.0, -1.0, 0.0, 1.0, 2.0])
    z = tan_alpha * (line_truth(height, s, tan_alpha=tan_alpha, across0_m=across0_m,
                                orientation=orientation) - across0_m)
    d1 = (z[0] - 8 * z[1] + 8 * z[3] - z[4]) / (12 * step_m)
    d2 = (-z[0] + 16 * z[1] - 30 * z[2] + 16 * z[3] - z[4]) / (12 * step_m ** 2)
    return float(d2 / (1 + d1 * d1) ** 1.5), float(z[2]), float(d1)


@dataclass(frozen=True)
class SyntheticTruth:
    """What a synthetic frame was made from.

    Attributes
    ----------
    kappa_per_m, height_m, slope : float
        Curvature (1/m), height (m) and dz/d(along) of the intersection curve
        at the disk centre.
    orientation : str
        ``"vertical"`` or ``"horizontal"``.
    along_px, across_px : ndarray, shape (n,)
        True line centre (image px, full frame) at each row (vertical) or
        column (horizontal) crossing the disk.
    disk_centre_px : (float, float)
        (cx, cy) in px.
    disk_radius_px : float
    """
    kappa_per_m: float
    height_m: float
    slope: float
    orientation: str
    along_px: np.ndarray
    across_px: np.ndarray
    disk_centre_px: tuple[float, float]
    disk_radius_px: float


def render_frame(height: HeightFn, *, shape: tuple[int, int] = (1024, 1024),
                 um_per_px: float = 25.0, disk_centre_px: tuple[float, float] | None = None,
                 disk_radius_px: float = 456.0,
                 disk_mask: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
                 laser_angle_deg: float = 45.0, orientation: str = "vertical",
                 line_offset_m: float = 0.0, line_sigma_px: float = 1.5,
                 line_peak: float = 200.0, disk_level: float = 20.0,
                 background_level: float = 150.0, background_line_peak: float = 60.0,
                 background_z_m: float = -5e-3, gradient: tuple[float, float] = (0.0, 0.0),
                 blur_sigma_px: float = 0.0, noise_sigma: float = 0.0, bit_depth: int = 8,
                 rng: np.random.Generator | None = None, clip: bool = True,
                 ) -> tuple[np.ndarray, SyntheticTruth]:
    """Render one camera frame of a dark disk crossed by a laser line.

    Parameters
    ----------
    height : callable ``(x_m, y_m) -> z_m``
        Vectorized surface height (m) at image-plane positions relative to the
        disk centre (m). May be an interpolant of a simulated mesh.
    shape : (H, W)
        Frame size, px.
    um_per_px : float
        Pixel size, micrometres.
    disk_centre_px : (cx, cy), optional
        Disk centre, px (default the frame centre).
    disk_radius_px : float
        Radius of the disk outline, px (ignored if ``disk_mask`` is given).
    disk_mask : callable ``(x_m, y_m) -> bool array``, optional
        Arbitrary outline instead of a circle.
    laser_angle_deg : float
        Angle alpha between the sheet and the plane z = 0, degrees, in (0, 90).
    orientation : {"vertical", "horizontal"}
        Direction the line runs in the image (see module docstring).
    line_offset_m : float
        ``across0``: where the sheet crosses z = 0, m from the disk centre.
    line_sigma_px : float
        Gaussian sigma of the line profile across (along the across axis), px.
    line_peak : float
        Peak brightness of the line above the disk level (8-bit grey levels;
        above 255 - disk_level the core clips).
    disk_level, background_level : float
        Disk and background brightness (8-bit grey levels).
    background_line_peak : float
        Peak of the laser line on the background plane ``z = background_z_m``.
    gradient : (gx, gy)
        Relative illumination gradient per disk radius along x and y: the
        scene is multiplied by ``1 + gx x/R + gy y/R``.
    blur_sigma_px : float
        Gaussian optical blur, px (0: none).
    noise_sigma : float
        Additive Gaussian noise, 8-bit grey levels (needs ``rng``).
    bit_depth : {8, 10, 12, 14, 16}
        Effective depth: uint8 for 8, else uint16 with full scale
        ``2**bit_depth - 1`` (a 12-bit camera's 16-bit files).
    rng : numpy.random.Generator, optional
    clip : bool
        Clip to full scale (saturation) before quantizing (always clipped at 0).

    Returns
    -------
    frame : ndarray, shape (H, W), uint8 or uint16
    truth : SyntheticTruth
    """
    H, W = int(shape[0]), int(shape[1])
    if H < 8 or W < 8:
        raise ValueError(f"shape too small: {shape}")
    if orientation not in ("vertical", "horizontal"):
        raise ValueError(f"orientation must be 'vertical' or 'horizontal', got {orientation!r}")
    laser_angle(laser_angle_deg)
    if bit_depth not in (8, 10, 12, 14, 16):
        raise ValueError(f"bit_depth must be 8, 10, 12, 14 or 16, got {bit_depth}")
    if noise_sigma > 0 and rng is None:
        raise ValueError("noise_sigma > 0 needs an rng (numpy.random.Generator)")
    if um_per_px <= 0 or line_sigma_px <= 0:
        raise ValueError("um_per_px and line_sigma_px must be positive")
    px = um_per_px * 1e-6
    cx, cy = (((W - 1) / 2.0, (H - 1) / 2.0) if disk_centre_px is None
              else map(float, disk_centre_px))
    ta = math.tan(math.radians(laser_angle_deg))
    x = ((np.arange(W) - cx) * px)[None, :]
    y = ((np.arange(H) - cy) * px)[:, None]
    X = np.broadcast_to(x, (H, W))
    Y = np.broadcast_to(y, (H, W))
    if disk_mask is None:
        r = np.hypot(X, Y) / px
        cover = np.clip(disk_radius_px + 0.5 - r, 0.0, 1.0)  # anti-aliased rim
        R_px = float(disk_radius_px)
    else:
        cover = np.asarray(disk_mask(X, Y), dtype=np.float64)
        R_px = math.sqrt(max(cover.sum(), 1.0) / math.pi)
    scale = (2 ** bit_depth - 1) / 255.0
    gx, gy = gradient
    illum = 1.0 + gx * X / (R_px * px) + gy * Y / (R_px * px)
    img = (background_level * (1.0 - cover) + disk_level * cover) * illum

    sig = line_sigma_px * px
    along, across = (Y, X) if orientation == "vertical" else (X, Y)

    def band(g, slope, peak):
        s = np.abs(slope) * px / 2.0
        s = np.maximum(s, 1e-3 * px)
        a = sig * math.sqrt(2.0)
        prof = (sig * math.sqrt(math.pi / 2.0) / (2.0 * s)) * (erf((g + s) / a) - erf((g - s) / a))
        return peak * prof

    # line on the disk: g = across - across0 - h/tan(alpha), slope dg/d(across)
    on = cover > 0
    if on.any():
        Xo, Yo = X[on], Y[on]
        h = np.asarray(height(Xo, Yo), dtype=np.float64)
        d = 0.5 * px
        if orientation == "vertical":
            dh = (np.asarray(height(Xo + d, Yo)) - np.asarray(height(Xo - d, Yo))) / (2 * d)
            acr = Xo
        else:
            dh = (np.asarray(height(Xo, Yo + d)) - np.asarray(height(Xo, Yo - d))) / (2 * d)
            acr = Yo
        g = acr - line_offset_m - h / ta
        img[on] += band(g, 1.0 - dh / ta, line_peak) * cover[on] * illum[on]
    # line on the background plane
    if background_line_peak > 0:
        off = cover < 1
        g = across[off] - line_offset_m - background_z_m / ta
        img[off] += band(g, np.ones_like(g), background_line_peak) * (1 - cover[off]) * illum[off]
    img *= scale
    if blur_sigma_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur_sigma_px, borderType=cv2.BORDER_REPLICATE)
    if noise_sigma > 0:
        img = img + rng.normal(0.0, noise_sigma * scale, size=img.shape)
    full = 2 ** bit_depth - 1
    img = np.clip(img, 0, full if clip else np.inf)
    img = np.minimum(np.rint(img), full)
    frame = img.astype(np.uint8 if bit_depth == 8 else np.uint16)

    # ground truth along the line, for the rows/columns that cross the disk
    n_al = H if orientation == "vertical" else W
    c_al = cy if orientation == "vertical" else cx
    c_ac = cx if orientation == "vertical" else cy
    al_px = np.arange(n_al, dtype=np.float64)
    ac_m = line_truth(height, (al_px - c_al) * px, tan_alpha=ta, across0_m=line_offset_m,
                      orientation=orientation)
    ac_px = ac_m / px + c_ac
    k, z0, sl = true_kappa(height, tan_alpha=ta, across0_m=line_offset_m, orientation=orientation)
    truth = SyntheticTruth(kappa_per_m=k, height_m=z0, slope=sl, orientation=orientation,
                           along_px=al_px, across_px=ac_px, disk_centre_px=(cx, cy),
                           disk_radius_px=R_px)
    return frame, truth


def write_video(path: str | os.PathLike, frames, fps: float, *, fourcc: str = "MJPG") -> None:
    """Write grey uint8 frames to a video file with OpenCV.

    Parameters
    ----------
    path : path-like
        Output file (``.avi`` for MJPG/FFV1).
    frames : iterable of ndarray, shape (H, W), uint8
    fps : float
    fourcc : str
        Four-character codec code; ``"MJPG"`` (near-lossless at quality 100)
        and ``"FFV1"`` (lossless) encode and decode with opencv-python-headless.
    """
    fps = finite_positive("fps", fps)
    writer = None
    try:
        for f in frames:
            f = np.asarray(f)
            if f.dtype != np.uint8 or f.ndim != 2:
                raise ValueError("write_video takes 2-D uint8 frames")
            if writer is None:
                writer = cv2.VideoWriter(os.fspath(path), cv2.VideoWriter_fourcc(*fourcc),
                                         float(fps), (f.shape[1], f.shape[0]), False)
                if not writer.isOpened():
                    raise OSError(f"cannot open a {fourcc} video writer for {path}")
                if fourcc == "MJPG":
                    writer.set(cv2.VIDEOWRITER_PROP_QUALITY, 100)
            writer.write(f)
    finally:
        if writer is not None:
            writer.release()


# --------------------------------------------------------------------------- through a lens
_RAYS: dict = {}


def _pixel_rays(shape: tuple[int, int], camera_matrix, dist_coeffs, supersample: int):
    """Normalized ideal ray coordinates (x, y) of ``supersample^2`` points per pixel.

    Returns arrays of shape (H, W, s*s): the distorted pixel grid undistorted
    with OpenCV's model (iterated to 1e-12). The last camera's rays are kept
    (they do not depend on the pose), so rendering many views is cheap.
    """
    key = (tuple(shape), np.asarray(camera_matrix, np.float64).tobytes(),
           np.asarray(dist_coeffs, np.float64).tobytes(), int(supersample))
    if key not in _RAYS:
        _RAYS.clear()
        _RAYS[key] = _pixel_rays_uncached(shape, camera_matrix, dist_coeffs, supersample)
    return _RAYS[key]


def _pixel_rays_uncached(shape, camera_matrix, dist_coeffs, supersample):
    H, W = int(shape[0]), int(shape[1])
    s = int(supersample)
    o = (np.arange(s) + 0.5) / s - 0.5
    oy, ox = np.meshgrid(o, o, indexing="ij")
    yy = np.arange(H, dtype=np.float64)[:, None, None] + oy.ravel()[None, None, :]
    xx = np.arange(W, dtype=np.float64)[None, :, None] + ox.ravel()[None, None, :]
    yy, xx = np.broadcast_arrays(yy, xx)
    pts = np.stack([xx.ravel(), yy.ravel()], axis=-1).reshape(-1, 1, 2)
    K = np.asarray(camera_matrix, np.float64)
    D = np.asarray(dist_coeffs, np.float64).ravel()
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-12)
    und = cv2.undistortPoints(pts, K, D, criteria=crit).reshape(H, W, s * s, 2)
    return und[..., 0], und[..., 1]


def render_checkerboard(pattern: tuple[int, int], square_mm: float, camera_matrix,
                        dist_coeffs, rvec, tvec, *, shape: tuple[int, int] = (480, 640),
                        supersample: int = 3, dark: float = 30.0, light: float = 220.0,
                        background: float = 110.0, border_squares: float = 1.0,
                        noise_sigma: float = 0.0, rng: np.random.Generator | None = None,
                        ) -> np.ndarray:
    """A checkerboard seen through a camera with lens distortion (8-bit grey).

    Every pixel is inverse-mapped: its ``supersample^2`` sub-pixel points are
    undistorted to rays, the rays are cut with the board plane and take the
    colour of the square they hit (average: anti-aliasing). The board's inner
    corners are at ``(i * square, j * square, 0)`` mm (i < cols, j < rows, as
    :func:`imaging.calibration.board_points`), so ``cv2.projectPoints`` of them
    with the same camera gives the true corner positions.

    Parameters
    ----------
    pattern : (cols, rows)
        Inner corners.
    square_mm : float
    camera_matrix : ndarray, shape (3, 3)
    dist_coeffs : ndarray, shape (k,)
    rvec, tvec : array_like, shape (3,)
        Board pose (board -> camera), as OpenCV's; ``tvec`` in mm.
    shape : (H, W)
    supersample : int
    dark, light, background : float
        Grey levels of the dark squares, the light squares and white border
        (``border_squares`` wide), and of the scene behind the board.
    noise_sigma : float
        Gaussian noise, grey levels (needs ``rng``).

    Returns
    -------
    ndarray, shape (H, W), uint8
    """
    if noise_sigma > 0 and rng is None:
        raise ValueError("noise_sigma > 0 needs an rng (numpy.random.Generator)")
    cols, rows = (int(v) for v in pattern)
    s = float(square_mm)
    x, y = _pixel_rays(shape, camera_matrix, dist_coeffs, supersample)
    R, _ = cv2.Rodrigues(np.asarray(rvec, np.float64).reshape(3, 1))
    t = np.asarray(tvec, np.float64).ravel()
    nrm = R[:, 2]
    den = nrm[0] * x + nrm[1] * y + nrm[2]
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = float(nrm @ t) / den
    Xc = np.stack([lam * x - t[0], lam * y - t[1], lam - t[2]], axis=-1)
    ub = Xc @ R  # R^T (X - t), row-vector form
    u, v = ub[..., 0], ub[..., 1]
    iu, iv = np.floor(u / s), np.floor(v / s)
    on_squares = (iu >= -1) & (iu <= cols - 1) & (iv >= -1) & (iv <= rows - 1)
    b = border_squares * s
    on_board = (u >= -s - b) & (u <= cols * s + b) & (v >= -s - b) & (v <= rows * s + b)
    val = np.where(((iu + iv) % 2) == 0, dark, light)
    val = np.where(on_squares, val, light)
    val = np.where(on_board & (lam > 0), val, background)
    img = val.mean(axis=-1)
    if noise_sigma > 0:
        img = img + rng.normal(0.0, noise_sigma, img.shape)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def render_line_through_lens(camera_matrix, dist_coeffs, *, shape: tuple[int, int] = (480, 640),
                             point_px: tuple[float, float] = (400.0, 240.0),
                             direction: tuple[float, float] = (0.0, 1.0),
                             line_sigma_px: float = 1.5, line_peak: float = 150.0,
                             background: float = 60.0, supersample: int = 3,
                             noise_sigma: float = 0.0,
                             rng: np.random.Generator | None = None) -> np.ndarray:
    """A straight laser line on a flat target, seen through a distorting lens (8-bit grey).

    The line is straight in the *ideal* (undistorted) image, through
    ``point_px = (col, row)`` along ``direction``; each pixel's sub-pixel
    points are undistorted (``P = camera_matrix``) and take a Gaussian profile
    of their distance to it. Undistorting the detected line points therefore
    gives a straight line; without undistortion the lens bends it.

    Returns
    -------
    ndarray, shape (H, W), uint8
    """
    if noise_sigma > 0 and rng is None:
        raise ValueError("noise_sigma > 0 needs an rng (numpy.random.Generator)")
    K = np.asarray(camera_matrix, np.float64)
    x, y = _pixel_rays(shape, K, dist_coeffs, supersample)
    col = K[0, 0] * x + K[0, 1] * y + K[0, 2]
    row = K[1, 1] * y + K[1, 2]
    d = np.asarray(direction, float)
    d = d / np.linalg.norm(d)
    dist = (col - point_px[0]) * d[1] - (row - point_px[1]) * d[0]
    img = background + line_peak * np.exp(-0.5 * (dist / line_sigma_px) ** 2).mean(axis=-1)
    if noise_sigma > 0:
        img = img + rng.normal(0.0, noise_sigma, img.shape)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)
