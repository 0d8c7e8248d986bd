"""Camera and laser geometry: pixel size, sheet angle, sign, calibration, undistortion.

Conventions
-----------
* The camera looks down the vorticity axis ``z``; pixel ``(row, col)`` maps to
  ``x = col * px``, ``y = row * px`` (``px = um_per_px * 1e-6`` m).
* The laser sheet is ``z = tan(alpha) * (across - across0)``; ``across`` is ``x``
  when the line in the image is closer to vertical (it runs along the rows)
  and ``y`` when it is closer to horizontal. A surface at height ``h`` moves
  the line to ``across0 + h / tan(alpha)``.
* ``sign = +1``: the sheet rises towards ``+across`` (increasing column or
  row index); then ``kappa > 0`` means the disk is concave up (centre below
  its rim). ``sign = -1`` (``flip_sign=True``) for a mirrored set-up.
* ``alpha`` is the angle *in the fluid*: refraction at the free surface
  changes the angle of the sheet, so estimate ``tan(alpha)`` from a flat target
  at known heights with :func:`calibrate_tan_alpha` (or
  :func:`calibrate_from_frames`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ._validate import finite_positive, laser_angle

if TYPE_CHECKING:   # the type only: calibration is imported where it is used
    from .calibration import LaserCalibration

__all__ = ["Geometry", "Calibration", "calibrate_laser", "calibrate_tan_alpha",
           "calibrate_from_frames",
           "undistort_points", "tan_alpha_from_deg", "line_positions_px", "to_sheet_frame",
           "from_sheet_frame", "to_metric"]


def tan_alpha_from_deg(laser_angle_deg: float) -> float:
    """``tan(alpha)`` of a sheet angle in degrees, checked to lie in (0, 90)."""
    return math.tan(math.radians(laser_angle(laser_angle_deg)))


@dataclass(frozen=True)
class Geometry:
    """Explicit measurement geometry.

    Attributes
    ----------
    um_per_px : float
        Pixel size in the object plane, micrometres.
    tan_alpha : float
        tan of the sheet angle to the plane z = 0, in the fluid.
    sign : int
        +1 or -1, see the module docstring.
    camera_matrix : ndarray, shape (3, 3), optional
        OpenCV camera matrix for lens-distortion correction.
    dist_coeffs : ndarray, shape (k,), optional
        OpenCV distortion coefficients (k = 4, 5, 8, 12 or 14).
    scaled : bool
        False when the pixel size and sheet angle are placeholders (a line
        analysed in the image only: its curvature in 1/px).
    camera_file, camera_sha256, camera_model, laser_file : str
        Where the camera model and the sheet angle came from (recorded in the
        kappa table's ``attrs``; empty when given as numbers).
    """
    um_per_px: float
    tan_alpha: float
    sign: int = 1
    camera_matrix: np.ndarray | None = None
    dist_coeffs: np.ndarray | None = None
    scaled: bool = True
    camera_file: str = ""
    camera_sha256: str = ""
    camera_model: str = ""
    laser_file: str = ""

    def __post_init__(self):
        finite_positive("um_per_px", self.um_per_px)
        finite_positive("tan_alpha", self.tan_alpha)
        if self.sign not in (1, -1):
            raise ValueError(f"sign must be +1 or -1, got {self.sign}")
        if (self.camera_matrix is None) != (self.dist_coeffs is None):
            raise ValueError("give both camera_matrix and dist_coeffs, or neither")
        if self.camera_matrix is not None and np.shape(self.camera_matrix) != (3, 3):
            raise ValueError(f"camera_matrix must be 3x3, got shape {np.shape(self.camera_matrix)}")

    @classmethod
    def from_degrees(cls, um_per_px: float, laser_angle_deg: float, *, flip_sign: bool = False,
                     camera_matrix=None, dist_coeffs=None) -> Geometry:
        """Build from the sheet angle in degrees."""
        return cls(um_per_px, tan_alpha_from_deg(laser_angle_deg), -1 if flip_sign else 1,
                   None if camera_matrix is None else np.asarray(camera_matrix, float),
                   None if dist_coeffs is None else np.asarray(dist_coeffs, float).ravel())

    @classmethod
    def from_files(cls, *, camera: str | None = None, laser: str | None = None,
                   um_per_px: float | None = None, laser_angle_deg: float | None = None,
                   tan_alpha: float | None = None, flip_sign: bool = False,
                   camera_matrix=None, dist_coeffs=None, frame_shape=None,
                   no_disk: bool = False) -> Geometry:
        """The geometry from calibration files and numbers, each checked once.

        Parameters
        ----------
        camera : path, optional
            Camera YAML of ``sheetlab calibrate camera`` (or OpenCV's sample);
            exclusive with ``camera_matrix``/``dist_coeffs``.
        laser : path, optional
            Laser JSON of ``sheetlab calibrate laser``: its ``tan_alpha``.
        um_per_px : float, optional
            Pixel size, micrometres. None (with ``no_disk``) measures the line in
            the image only: a placeholder geometry with ``scaled = False``.
        laser_angle_deg, tan_alpha : float, optional
            The sheet angle (exactly one of them and ``laser``, unless unscaled).
        frame_shape : (H, W), optional
            The frames' size, checked against the camera file's.

        Raises
        ------
        ValueError
            A missing or malformed file, a camera for other frames, angles given
            twice or not at all.
        """
        import hashlib

        given = [v is not None for v in (laser, laser_angle_deg, tan_alpha)]
        if sum(given) > 1:
            raise ValueError("give exactly one of the laser file, laser_angle_deg and tan_alpha")
        unscaled = um_per_px is None
        if unscaled and not no_disk:
            raise ValueError("a pixel size (um_per_px) is needed to measure a disk; without "
                             "one only a line without a disk (no_disk) can be analysed, in 1/px")
        if not any(given) and not unscaled:
            raise ValueError("give exactly one of laser_angle_deg, tan_alpha and a laser file "
                             "(the sheet angle)")
        extra = {}
        if laser is not None:
            from .calibration import read_laser_file
            ta = read_laser_file(laser).tan_alpha
            extra["laser_file"] = str(laser)
        elif tan_alpha is not None:
            ta = finite_positive("tan_alpha", tan_alpha)
        elif laser_angle_deg is not None:
            ta = tan_alpha_from_deg(laser_angle_deg)
        else:
            ta = 1.0  # no physical scale: only the curvature in 1/px, which needs no angle
        if camera is not None:
            if camera_matrix is not None or dist_coeffs is not None:
                raise ValueError("give the camera as a file or as matrices, not both")
            from .calibration import read_camera_file
            cal = read_camera_file(camera)
            if frame_shape is not None and cal.image_size[0] > 0 and \
                    tuple(cal.image_size) != (int(frame_shape[1]), int(frame_shape[0])):
                raise ValueError(f"camera file {camera} is for {cal.image_size[0]}x"
                                 f"{cal.image_size[1]} px frames, these are "
                                 f"{frame_shape[1]}x{frame_shape[0]} px")
            camera_matrix, dist_coeffs = cal.camera_matrix, cal.dist_coeffs
            with open(camera, "rb") as f:
                extra.update(camera_file=str(camera), camera_model=cal.model,
                             camera_sha256=hashlib.sha256(f.read()).hexdigest())
        return cls(1.0 if unscaled else float(um_per_px), ta, -1 if flip_sign else 1,
                   None if camera_matrix is None else np.asarray(camera_matrix, float),
                   None if dist_coeffs is None else np.asarray(dist_coeffs, float).ravel(),
                   scaled=not unscaled, **extra)

    @property
    def px_m(self) -> float:
        """Pixel size, m."""
        return self.um_per_px * 1e-6


def undistort_points(cols: np.ndarray, rows: np.ndarray, camera_matrix: np.ndarray,
                     dist_coeffs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Remove lens distortion from pixel positions (OpenCV model).

    Parameters
    ----------
    cols, rows : ndarray, shape (n,)
        Distorted pixel positions.
    camera_matrix : ndarray, shape (3, 3)
    dist_coeffs : ndarray, shape (k,)

    Returns
    -------
    cols, rows : ndarray, shape (n,)
        Undistorted positions in the same pixel frame (``P = camera_matrix``).
    """
    from ._cv import cv2
    cols = np.asarray(cols, dtype=np.float64)
    rows = np.asarray(rows, dtype=np.float64)
    if cols.size == 0:
        return cols, rows
    pts = np.stack([cols, rows], axis=-1).reshape(-1, 1, 2)
    K = np.asarray(camera_matrix, dtype=np.float64)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-10)
    out = cv2.undistortPoints(pts, K, np.asarray(dist_coeffs, dtype=np.float64), P=K,
                              criteria=crit)
    out = out.reshape(-1, 2)
    return out[:, 0].reshape(cols.shape), out[:, 1].reshape(rows.shape)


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


def to_metric(along, across, centre_along, centre_across, orientation: str, geometry,
              roll_deg: float = 0.0, reference_across_px: float | None = None):
    """Line points (full-frame px) -> the frame the parabola is fitted in.

    Undistorted with the geometry's camera model (when it has one), then
    rotated by the camera roll about the centre (:func:`to_sheet_frame`).

    Returns
    -------
    along, across : ndarray, shape (n,)
        Fit coordinates, px.
    centre_along, centre_across, reference_across : float
        The centre and the across reference, px (undistorted; the reference
        projected on the rolled axis).
    image_along, image_across : ndarray, shape (n,)
        The undistorted points before the roll (for overlays).
    """
    al = np.asarray(along, float)
    ac = np.asarray(across, float)
    ca, cc = float(centre_along), float(centre_across)
    if geometry.camera_matrix is not None:
        K, D = geometry.camera_matrix, geometry.dist_coeffs
        if orientation == "vertical":
            ac, al = undistort_points(ac, al, K, D)
            (cc,), (ca,) = undistort_points(np.array([cc]), np.array([ca]), K, D)
        else:
            al, ac = undistort_points(al, ac, K, D)
            (ca,), (cc,) = undistort_points(np.array([ca]), np.array([cc]), K, D)
    ref = cc if reference_across_px is None else float(reference_across_px)
    img_al, img_ac = al, ac
    if roll_deg:
        al, ac = to_sheet_frame(al, ac, ca, cc, roll_deg)
        ref = cc + (ref - cc) * math.cos(math.radians(roll_deg))
    return al, ac, float(ca), float(cc), ref, img_al, img_ac


@dataclass(frozen=True)
class Calibration:
    """Sheet angle from a flat target at known heights.

    Attributes
    ----------
    tan_alpha : float
        Fitted tan(alpha) (in the fluid).
    tan_alpha_err : float
        Its standard error.
    across0_m : float
        Across position of the line on the plane z = 0, m (in the coordinates
        of the positions given).
    rms_m : float
        RMS residual of the line positions, m.
    """
    tan_alpha: float
    tan_alpha_err: float
    across0_m: float
    rms_m: float

    @property
    def alpha_deg(self) -> float:
        """The sheet angle, degrees."""
        return math.degrees(math.atan(self.tan_alpha))


def calibrate_tan_alpha(across_m, heights_m, *, sign: int = 1) -> Calibration:
    """Fit ``across = across0 + sign * z / tan(alpha)`` to line positions at known heights.

    Parameters
    ----------
    across_m : array_like, shape (n,)
        Mean across position of the line on the flat target at each height, m.
    heights_m : array_like, shape (n,)
        Target heights, m (n >= 2, not all equal).
    sign : {+1, -1}
        Sign convention (see module docstring).

    Returns
    -------
    Calibration
    """
    c = np.asarray(across_m, dtype=np.float64).ravel()
    z = np.asarray(heights_m, dtype=np.float64).ravel()
    if c.shape != z.shape:
        raise ValueError(f"across_m and heights_m differ in length: {c.size} vs {z.size}")
    if c.size < 2 or np.ptp(z) == 0:
        raise ValueError("calibration needs at least two different target heights")
    if not (np.all(np.isfinite(c)) and np.all(np.isfinite(z))):
        raise ValueError("calibration positions and heights must be finite")
    if sign not in (1, -1):
        raise ValueError(f"sign must be +1 or -1, got {sign}")
    A = np.stack([np.ones_like(z), z], axis=1)
    coef, *_ = np.linalg.lstsq(A, c, rcond=None)
    r = c - A @ coef
    dof = max(c.size - 2, 1)
    s2 = float(r @ r) / dof
    cov = s2 * np.linalg.inv(A.T @ A)
    slope = sign * coef[1]  # = 1/tan(alpha)
    if not slope > 0:
        raise ValueError("the line does not move towards +across with height: check the sign")
    ta = 1.0 / slope
    ta_err = math.sqrt(max(cov[1, 1], 0.0)) / slope ** 2
    return Calibration(float(ta), float(ta_err), float(coef[0]),
                       float(math.sqrt(float(r @ r) / c.size)))


def calibrate_from_frames(frames, heights_m, *, um_per_px: float, method: str = "centroid",
                          line_sigma_px: float = 1.5, orientation: str = "auto",
                          roi=None, sign: int = 1) -> Calibration:
    """Estimate tan(alpha) from frames of a flat target at known heights.

    Each frame shows the laser line on a flat plate (no disk); the line's
    median across position over the region of interest is taken per frame and
    :func:`calibrate_tan_alpha` is fitted.

    Parameters
    ----------
    frames : FrameSource or sequence of ndarray, shape (H, W)
        One frame per height.
    heights_m : array_like, shape (n,)
        Plate heights, m.
    um_per_px : float
    method : {"centroid", "gaussian", "parabola3"}
    line_sigma_px : float
    orientation : {"auto", "vertical", "horizontal"}
    roi : Roi, optional
        Measure only there (default: the whole frame).
    sign : {+1, -1}

    Returns
    -------
    Calibration
        ``across0_m`` in full-frame coordinates (``col * px`` or ``row * px``).
    """
    finite_positive("um_per_px", um_per_px)
    z = np.asarray(heights_m, dtype=np.float64).ravel()
    n = len(frames)
    if n != z.size:
        raise ValueError(f"{n} frames but {z.size} heights")
    pos_px, _ = line_positions_px(frames, method=method, line_sigma_px=line_sigma_px,
                                  orientation=orientation, roi=roi)
    pos = pos_px * um_per_px * 1e-6
    return calibrate_tan_alpha(pos, z, sign=sign)


def line_positions_px(frames, *, method: str = "centroid", line_sigma_px: float = 1.5,
                      orientation: str = "auto", roi=None,
                      bit_depth: int | None = None) -> tuple[np.ndarray, str]:
    """Median across position of a laser line on a flat target, per frame.

    Parameters
    ----------
    frames : FrameSource or sequence of ndarray, shape (H, W)
    method : {"centroid", "gaussian", "parabola3"}
    line_sigma_px : float
    orientation : {"auto", "vertical", "horizontal"}
        ``"auto"``: detected on the first frame and kept.
    roi : Roi, optional
        Measure only there (default: the whole frame).
    bit_depth : int, optional
        Effective depth of integer frames (saturation level; default the data's).

    Returns
    -------
    across_px : ndarray, shape (n,)
        Full-frame column (vertical line) or row (horizontal line) of the line.
    orientation : str

    Raises
    ------
    ValueError
        A frame cannot be read or shows no line.
    """
    from .bitdepth import depth_of_value, full_scale, to_uint8
    from .line import detect_orientation, row_line_points
    from .roi import as_roi
    roi = as_roi(roi)
    n = len(frames)
    pos = np.empty(n)
    o = orientation
    for i in range(n):
        f = np.asarray(frames[i])
        r0, c0 = 0, 0
        if roi is not None:
            f = roi.crop(f)
            r0, c0 = roi.y, roi.x
        d = bit_depth if bit_depth is not None or f.dtype.kind == "f" else \
            depth_of_value(f.max(), f.dtype)
        if o == "auto":
            o = detect_orientation(to_uint8(f[::4, ::4], d)) or "vertical"
        g = f if o == "vertical" else f.T
        off = c0 if o == "vertical" else r0
        lo = np.zeros(g.shape[0], dtype=np.int64)
        hi = np.full(g.shape[0], g.shape[1], dtype=np.int64)
        sat = None if d is None else full_scale(d)
        p, _ = row_line_points(np.ascontiguousarray(g), 0, lo, hi, method=method,
                               line_sigma_px=line_sigma_px, saturation=sat)
        if not np.isfinite(p).any():
            raise ValueError(f"calibration frame {i}: no laser line found")
        pos[i] = np.nanmedian(p) + off
    return pos, o


def calibrate_laser(frames, heights_mm, *, um_per_px: float, method: str = "centroid",
                    line_sigma_px: float = 1.5, orientation: str = "auto",
                    roi=None, sign: int = 1,
                    bit_depth: int | None = None) -> LaserCalibration:
    """tan(alpha) from frames of a flat target at known heights (one frame per height).

    Parameters
    ----------
    frames : FrameSource or sequence of ndarray
    heights_mm : sequence of float
        Target height of each frame, mm (at least two different ones).
    um_per_px : float
        Pixel size, micrometres.
    method, line_sigma_px, orientation, roi, sign, bit_depth
        As for :func:`imaging.geometry.line_positions_px`.

    Returns
    -------
    LaserCalibration

    Raises
    ------
    ValueError
        Counts differ, fewer than two heights, no line in a frame, the line
        does not move with height.
    """
    from .calibration import LaserCalibration

    z = np.asarray(heights_mm, dtype=np.float64).ravel()
    if len(frames) != z.size:
        raise ValueError(f"{len(frames)} frames but {z.size} heights")
    pos, orient = line_positions_px(frames, method=method, line_sigma_px=line_sigma_px,
                                    orientation=orientation, roi=roi, bit_depth=bit_depth)
    px = float(um_per_px) * 1e-6
    cal = calibrate_tan_alpha(pos * px, z * 1e-3, sign=sign)
    res = pos - (cal.across0_m / px + sign * z * 1e-3 / cal.tan_alpha / px)
    return LaserCalibration(cal.tan_alpha, cal.tan_alpha_err, cal.alpha_deg, cal.across0_m / px,
                            orient, tuple(map(float, z)), tuple(map(float, pos)),
                            tuple(map(float, res)), float(np.sqrt(np.mean(res ** 2))),
                            float(um_per_px), int(sign))
