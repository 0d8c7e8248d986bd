"""Camera (checkerboard) and laser-sheet (flat target at known heights) calibration.

Camera
------
:func:`find_board` finds a checkerboard's inner corners (OpenCV's
``patternSize = (cols, rows)`` convention) with ``findChessboardCorners``,
falling back to ``findChessboardCornersSB``, refined by ``cornerSubPix``.
:func:`calibrate_camera` runs ``calibrateCamera`` on the views that show the
board (``calibrateCameraExtended``, so the intrinsics come with standard
deviations). The distortion model is OpenCV's own (k1, k2, p1, p2, k3) unless
the data choose a nested simpler one (k1, k2, p1, p2, or k1, k2): terms that
are not resolved (within two standard deviations of 0) are dropped when the
simpler model reprojects views left out of its fit no worse
(:func:`calibrate_from_corners`; an unresolved k3 grows like r^6 outside the
area the board covered). Leaving
the tangential terms out can move the principal point by many pixels. The
model, the reason and the held-out errors are recorded. The result is written
and read as an OpenCV FileStorage YAML (:func:`write_camera_file`,
:func:`read_camera_file`) with the keys of OpenCV's calibration sample (and
``std_dev_intrinsics``, ``distortion_model_reason``, ``heldout_*``).

Laser sheet
-----------
:func:`imaging.geometry.calibrate_laser` measures the line's across position on a flat target
at each known height (:func:`imaging.geometry.line_positions_px`) and fits
``across = across0 + sign * z / tan(alpha)`` (:func:`imaging.geometry.calibrate_tan_alpha`),
giving tan(alpha) with its standard error and the residuals.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field

import numpy as np

from ._cv import calibrate, cv2, find_corners, points2, project_points, solve_pnp
from .bitdepth import to_uint8

__all__ = [
    "DISTORTION_MODELS",
    "CameraCalibration",
    "LaserCalibration",
    "board_points",
    "calibrate_camera",
    "calibrate_from_corners",
    "heldout_error",
    "find_board",
    "read_camera_file",
    "read_laser_file",
    "write_camera_file",
    "write_laser_file",
]

#: distortion models, nested: name -> (terms fitted, OpenCV flags); "auto" chooses among them
_MODEL_FLAGS = {"full": 0, "k1k2p1p2": cv2.CALIB_FIX_K3,
                "k1k2": cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST}
_MODEL_TERMS = {"full": "k1, k2, p1, p2, k3", "k1k2p1p2": "k1, k2, p1, p2", "k1k2": "k1, k2"}
DISTORTION_MODELS = ("auto", *_MODEL_FLAGS)
#: a simpler model may replace OpenCV's own only if it reprojects left-out views no worse
#: than this fraction above the full model's error, and only if the terms it drops are
#: within SIGNIFICANCE standard deviations of 0
MODEL_MARGIN = 0.01
SIGNIFICANCE = 2.0


def board_points(pattern: tuple[int, int], square_mm: float) -> np.ndarray:
    """Inner-corner positions on the board plane, mm: shape (cols*rows, 3), z = 0,
    in OpenCV's order (along a row first)."""
    cols, rows = (int(v) for v in pattern)
    g = np.zeros((rows * cols, 3), np.float32)
    g[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * float(square_mm)
    return g


def find_board(img: np.ndarray, pattern: tuple[int, int], *,
               bit_depth: int | None = None) -> np.ndarray | None:
    """Sub-pixel inner corners of a checkerboard, or None.

    Parameters
    ----------
    img : ndarray, shape (H, W) or (H, W, 3)
        Grey or BGR frame (any integer depth or float 0..1).
    pattern : (cols, rows)
        Inner corners per row and per column (OpenCV ``patternSize``).
    bit_depth : int, optional
        Effective depth of integer frames.

    Returns
    -------
    ndarray, shape (cols*rows, 2), float32, or None
        The same shape under every OpenCV version (:func:`imaging._cv.points2`).
    """
    if img.ndim == 3:
        img = cv2.cvtColor(img[:, :, :3], cv2.COLOR_BGR2GRAY)
    return find_corners(to_uint8(img, bit_depth), pattern)


@dataclass(frozen=True)
class CameraCalibration:
    """A camera model from checkerboard views.

    Attributes
    ----------
    camera_matrix : ndarray, shape (3, 3)
    dist_coeffs : ndarray, shape (5,)
        k1, k2, p1, p2, k3 (terms the model does not fit are 0).
    image_size : (width, height), px
    rms_px : float
        RMS reprojection error over all corners, px (``calibrateCamera``'s).
    per_view_errors_px : tuple of float
        RMS reprojection error of each used view, px (one number per view).
    used, rejected : tuple of str
        Names of the views used and of those without the board.
    model : str
        ``"full"`` (OpenCV's own: k1, k2, p1, p2, k3), ``"k1k2p1p2"`` or ``"k1k2"``.
    covered_px : (x0, y0, x1, y1)
        Bounding box of all detected corners (where the model is trusted).
    std_intrinsics : tuple of float
        Standard deviations of fx, fy, cx, cy (px) and k1, k2, p1, p2, k3
        (``calibrateCameraExtended``'s; 0 for a term not fitted, NaN if unknown).
    model_reason : str
        Why this model (the held-out errors compared, or "given").
    heldout_px : tuple of (str, float)
        Held-out-view RMS reprojection error of each candidate model, px
        (empty when the model was given).
    source : str
        The file read (empty when freshly computed).
    """
    camera_matrix: np.ndarray
    dist_coeffs: np.ndarray
    image_size: tuple[int, int]
    rms_px: float = math.nan
    per_view_errors_px: tuple[float, ...] = ()
    used: tuple[str, ...] = ()
    rejected: tuple[str, ...] = ()
    model: str = "full"
    covered_px: tuple[float, float, float, float] = (math.nan,) * 4
    pattern: tuple[int, int] = (0, 0)
    square_mm: float = math.nan
    std_intrinsics: tuple[float, ...] = (math.nan,) * 9
    model_reason: str = ""
    heldout_px: tuple[tuple[str, float], ...] = ()
    source: str = field(default="", compare=False)

    @property
    def std_px(self) -> dict:
        """Standard deviations of ``fx, fy, cx, cy``, px, by name."""
        return dict(zip(("fx", "fy", "cx", "cy"), self.std_intrinsics[:4], strict=True))


def _fit(objp, imgp, size, model):
    rms, K, D, rv, tv, std = calibrate(objp, imgp, size, _MODEL_FLAGS[model])
    errs = tuple(float(np.sqrt(np.mean(np.sum((project_points(o, r, t, K, D) - points2(p)) ** 2,
                                              axis=1))))
                 for o, p, r, t in zip(objp, imgp, rv, tv, strict=True))
    return rms, K, D, errs, std


def heldout_error(objp, imgp, size, model: str, *, folds: int = 10) -> float:
    """RMS reprojection error of views left out of the calibration, px.

    The views are split into ``min(folds, n)`` groups; each group is left out in
    turn, the camera calibrated on the rest, and the left-out views' poses found
    with that camera (``solvePnP``) and reprojected.
    """
    n = len(objp)
    k = min(int(folds), n)
    sq, cnt = 0.0, 0
    for f in range(k):
        out = [i for i in range(n) if i % k == f]
        keep = [i for i in range(n) if i % k != f]
        _, K, D, _, _, _ = calibrate([objp[i] for i in keep], [imgp[i] for i in keep], size,
                                     _MODEL_FLAGS[model])
        for i in out:
            rv, tv = solve_pnp(objp[i], imgp[i], K, D)
            d = project_points(objp[i], rv, tv, K, D) - points2(imgp[i])
            sq += float(np.sum(d * d))
            cnt += d.shape[0]
    return math.sqrt(sq / cnt)


def calibrate_from_corners(object_points, image_points, image_size: tuple[int, int], *,
                           model: str = "auto") -> dict:
    """The camera model from corner correspondences (the core of :func:`calibrate_camera`).

    Parameters
    ----------
    object_points : sequence of ndarray, shape (n_i, 3)
        Board corners of each view, board units.
    image_points : sequence of ndarray, shape (n_i, 2) or (n_i, 1, 2)
        Their image positions, px (either layout; normalised once).
    image_size : (width, height)
    model : {"auto", "full", "k1k2p1p2", "k1k2"}
        ``"auto"``: OpenCV's own model (full) unless the data choose a nested
        simpler one: k3 (then p1 and p2) is dropped when its fitted value is
        within :data:`SIGNIFICANCE` standard deviations of 0 and the simpler
        model reprojects views left out of the fit (:func:`heldout_error`) no
        worse than :data:`MODEL_MARGIN` above the full model (needs at least 4
        views; else full). The reason is recorded.

    Returns
    -------
    dict
        ``rms_px, camera_matrix, dist_coeffs, per_view_errors_px,
        std_intrinsics, model, model_reason, heldout_px``.
    """
    if model not in DISTORTION_MODELS:
        raise ValueError(f"distortion model must be one of {DISTORTION_MODELS}, got {model!r}")
    imgp = [points2(p, np.float32) for p in image_points]
    objp = [np.asarray(o, np.float32).reshape(-1, 3) for o in object_points]
    for o, p in zip(objp, imgp, strict=True):
        if o.shape[0] != p.shape[0]:
            raise ValueError(f"a view has {o.shape[0]} board points but {p.shape[0]} image points")
    heldout: tuple = ()
    if model != "auto":
        chosen, reason = model, "given"
    elif len(objp) < 4:
        chosen, reason = "full", "OpenCV's default model (fewer than 4 views: no held-out check)"
    else:
        heldout = tuple((m, heldout_error(objp, imgp, image_size, m)) for m in _MODEL_FLAGS)
        e = dict(heldout)
        _, _, D, _, std = _fit(objp, imgp, image_size, "full")
        chosen, why = "full", "OpenCV's default model"
        # drop k3, then p1 and p2, while the terms dropped are not resolved (|value| below
        # 2 standard deviations) and the views left out are reprojected no worse
        for m, idx in (("k1k2p1p2", (4,)), ("k1k2", (2, 3, 4))):
            unresolved = all(abs(D[i]) < SIGNIFICANCE * std[4 + i] for i in idx)
            if unresolved and e[m] <= (1.0 + MODEL_MARGIN) * e["full"]:
                chosen = m
                why = (f"{', '.join(('k1', 'k2', 'p1', 'p2', 'k3')[i] for i in idx)} not "
                       f"resolved (within {SIGNIFICANCE:g} standard deviations of 0) and no "
                       "better on left-out views")
            else:
                break
        txt = ", ".join(f"{m} {v:.3f} px" for m, v in heldout)
        reason = f"{why}; held-out-view reprojection error {txt}"
    rms, K, D, errs, std = _fit(objp, imgp, image_size, chosen)
    return dict(rms_px=rms, camera_matrix=K, dist_coeffs=D, per_view_errors_px=errs,
                std_intrinsics=tuple(map(float, std)), model=chosen, model_reason=reason,
                heldout_px=heldout)


def calibrate_camera(frames, pattern: tuple[int, int], square_mm: float, *,
                     names=None, model: str = "auto", min_views: int = 3,
                     bit_depth: int | None = None) -> CameraCalibration:
    """Calibrate a camera from checkerboard views.

    Parameters
    ----------
    frames : sequence of ndarray
        The views (grey or colour): a frame sequence or a list of arrays.
    pattern : (cols, rows)
        Inner corners (OpenCV ``patternSize``).
    square_mm : float
        Side of a square, mm (sets the extrinsics' scale only).
    names : sequence of str, optional
        A name per view for the report (default ``view <i>``).
    model : {"auto", "full", "k1k2p1p2", "k1k2"}
        Distortion terms fitted (see :func:`calibrate_from_corners`).
    min_views : int
        Fewer views showing the board -> ValueError.
    bit_depth : int, optional

    Returns
    -------
    CameraCalibration

    Raises
    ------
    ValueError
        Bad pattern or square, too few views with the board, views of different sizes.
    """
    cols, rows = (int(v) for v in pattern)
    if cols < 2 or rows < 2:
        raise ValueError(f"pattern must have at least 2x2 inner corners, got {pattern}")
    if not (square_mm > 0 and math.isfinite(square_mm)):
        raise ValueError(f"square size must be positive, got {square_mm}")
    if model not in DISTORTION_MODELS:
        raise ValueError(f"distortion model must be one of {DISTORTION_MODELS}, got {model!r}")
    n = len(frames)
    names = [f"view {i}" for i in range(n)] if names is None else [str(s) for s in names]
    obj = board_points((cols, rows), square_mm)
    objp, imgp, used, rejected = [], [], [], []
    size = None
    for i in range(n):
        try:
            f = np.asarray(frames[i])
        except ValueError:  # an unreadable view is a rejected view
            rejected.append(names[i])
            continue
        s = (f.shape[1], f.shape[0])
        if size is None:
            size = s
        elif s != size:
            raise ValueError(f"views differ in size: {names[i]} is {s[0]}x{s[1]} px, "
                             f"the first is {size[0]}x{size[1]} px")
        c = find_board(f, (cols, rows), bit_depth=bit_depth)
        if c is None:
            rejected.append(names[i])
            continue
        objp.append(obj)
        imgp.append(c)
        used.append(names[i])
    if len(used) < min_views:
        raise ValueError(f"only {len(used)} of {n} views show a {cols}x{rows} checkerboard; "
                         f"calibration needs at least {min_views}")
    r = calibrate_from_corners(objp, imgp, size, model=model)
    allc = np.concatenate(imgp)
    cov = (float(allc[:, 0].min()), float(allc[:, 1].min()), float(allc[:, 0].max()),
           float(allc[:, 1].max()))
    return CameraCalibration(r["camera_matrix"], r["dist_coeffs"], (int(size[0]), int(size[1])),
                             r["rms_px"], r["per_view_errors_px"], tuple(used), tuple(rejected),
                             r["model"], cov, (cols, rows), float(square_mm),
                             r["std_intrinsics"], r["model_reason"], r["heldout_px"])


def write_camera_file(path: str | os.PathLike, cal: CameraCalibration) -> None:
    """OpenCV FileStorage YAML with OpenCV's sample keys (and a few more)."""
    fs = cv2.FileStorage(os.fspath(path), cv2.FILE_STORAGE_WRITE)
    if not fs.isOpened():
        raise OSError(f"cannot write {path}")
    try:
        fs.write("image_width", int(cal.image_size[0]))
        fs.write("image_height", int(cal.image_size[1]))
        fs.write("board_width", int(cal.pattern[0]))
        fs.write("board_height", int(cal.pattern[1]))
        fs.write("square_size", float(cal.square_mm))
        fs.write("distortion_model", cal.model)
        fs.write("camera_matrix", np.asarray(cal.camera_matrix, float))
        fs.write("distortion_coefficients", np.asarray(cal.dist_coeffs, float).reshape(1, -1))
        fs.write("avg_reprojection_error", float(cal.rms_px))
        fs.write("per_view_reprojection_errors",
                 np.asarray(cal.per_view_errors_px, float).reshape(-1, 1))
        fs.write("nr_of_frames", len(cal.used))
        fs.write("used_images", "; ".join(cal.used))
        fs.write("rejected_images", "; ".join(cal.rejected))
        fs.write("board_coverage_px", np.asarray(cal.covered_px, float).reshape(1, 4))
        # standard deviations of fx, fy, cx, cy, k1, k2, p1, p2, k3 (calibrateCameraExtended)
        fs.write("std_dev_intrinsics", np.asarray(cal.std_intrinsics, float).reshape(1, -1))
        fs.write("distortion_model_reason", cal.model_reason)
        if cal.heldout_px:
            fs.write("heldout_models", "; ".join(m for m, _ in cal.heldout_px))
            fs.write("heldout_reprojection_errors",
                     np.asarray([v for _, v in cal.heldout_px], float).reshape(1, -1))
    finally:
        fs.release()


#: Declared ranges of a camera file's fields (:func:`read_camera_file`).
CAMERA_RANGES = {
    "focal_px": (1.0, 1e7),       # fx, fy
    "image_px": (1.0, 1e5),       # image_width, image_height
    "distortion": 1e4,            # |each distortion coefficient|
}
#: Declared ranges of a laser file's fields (:func:`read_laser_file`): tan(alpha) of
#: a sheet at 0.1 to 89.9 degrees (the command line's --laser-angle range), pixel size (µm).
LASER_RANGES = {
    "tan_alpha": (math.tan(math.radians(0.1)), math.tan(math.radians(89.9))),
    "um_per_px": (1e-3, 1e6),
}
#: A calibration file larger than this is refused before it is parsed (bytes).
MAX_CALIBRATION_BYTES = 1 << 20
#: Deepest nesting of a laser file's JSON (its own is 2 deep).
MAX_JSON_DEPTH = 8


def _json_depth_ok(text: str, limit: int) -> bool:
    """Whether the JSON text nests at most ``limit`` deep (strings skipped)."""
    depth, in_str, esc = 0, False, False
    for ch in text:
        if in_str:
            if esc:
                esc = False
            elif ch == "\\":
                esc = True
            elif ch == '"':
                in_str = False
        elif ch == '"':
            in_str = True
        elif ch in "[{":
            depth += 1
            if depth > limit:
                return False
        elif ch in "]}":
            depth -= 1
    return True


def _no_constant(name: str):
    raise ValueError(f"{name} is not a number JSON allows")


def read_camera_file(path: str | os.PathLike) -> CameraCalibration:
    """Read a camera YAML/XML (ours or OpenCV's sample format).

    Raises
    ------
    ValueError
        Missing file, larger than :data:`MAX_CALIBRATION_BYTES`, not a FileStorage
        file, missing or malformed keys, or a value outside :data:`CAMERA_RANGES`.
    """
    p = os.fspath(path)
    if not os.path.isfile(p):
        raise ValueError(f"no such camera file: {p}")
    if os.path.getsize(p) > MAX_CALIBRATION_BYTES:
        raise ValueError(f"camera file {p} is {os.path.getsize(p)} bytes (limit "
                         f"{MAX_CALIBRATION_BYTES}): not a calibration file")
    try:
        fs = cv2.FileStorage(p, cv2.FILE_STORAGE_READ)
        ok = fs.isOpened()
    except (cv2.error, SystemError):  # OpenCV raises on files it cannot parse
        ok = False
    if not ok:
        raise ValueError(f"camera file {p} is not an OpenCV FileStorage YAML/XML file")
    try:
        K = fs.getNode("camera_matrix").mat()
        D = fs.getNode("distortion_coefficients").mat()
        w = fs.getNode("image_width").real()
        h = fs.getNode("image_height").real()
        rms = fs.getNode("avg_reprojection_error").real()
        model = fs.getNode("distortion_model").string() or "unknown"
        sd = fs.getNode("std_dev_intrinsics").mat()
        why = fs.getNode("distortion_model_reason").string()
    except cv2.error as exc:
        raise ValueError(f"camera file {p} is malformed ({str(exc).strip().splitlines()[-1]})") \
            from None
    finally:
        fs.release()
    if K is None or np.shape(K) != (3, 3) or not np.all(np.isfinite(K)):
        raise ValueError(f"camera file {p}: camera_matrix missing or not a finite 3x3 matrix")
    if not (CAMERA_RANGES["focal_px"][0] <= K[0, 0] <= CAMERA_RANGES["focal_px"][1]
            and CAMERA_RANGES["focal_px"][0] <= K[1, 1] <= CAMERA_RANGES["focal_px"][1]):
        raise ValueError(f"camera file {p}: focal lengths must be in "
                         f"[{CAMERA_RANGES['focal_px'][0]:g}, "
                         f"{CAMERA_RANGES['focal_px'][1]:g}] px, got {K[0, 0]:g}, {K[1, 1]:g}")
    lo, hi = CAMERA_RANGES["image_px"]
    if not all(math.isfinite(v) and lo <= v <= hi and v == int(v) for v in (w, h)):
        raise ValueError(f"camera file {p}: image_width and image_height must be whole "
                         f"numbers in [{lo:g}, {hi:g}], got {w:g}, {h:g}")
    if not (-w <= K[0, 2] <= 2 * w and -h <= K[1, 2] <= 2 * h):
        raise ValueError(f"camera file {p}: the principal point ({K[0, 2]:g}, {K[1, 2]:g}) "
                         f"is far outside the {int(w)}x{int(h)} image")
    D = np.zeros(5) if D is None else np.asarray(D, float).ravel()
    if D.size not in (4, 5, 8, 12, 14) or not np.all(np.isfinite(D)):
        raise ValueError(f"camera file {p}: distortion_coefficients must hold 4, 5, 8, 12 or 14 "
                         f"finite numbers, got {D.size}")
    sd = (math.nan,) * 9 if sd is None else tuple(float(v) for v in np.ravel(sd))
    if np.max(np.abs(D)) > CAMERA_RANGES["distortion"]:
        raise ValueError(f"camera file {p}: distortion coefficients must be within "
                         f"+-{CAMERA_RANGES['distortion']:g}, got {np.max(np.abs(D)):g}")
    if not (math.isfinite(rms) and rms >= 0):
        rms = math.nan
    return CameraCalibration(np.asarray(K, float), D, (int(w), int(h)), float(rms),
                             model=model, std_intrinsics=sd, model_reason=why or "", source=p)


# ----------------------------------------------------------------------------- laser
@dataclass(frozen=True)
class LaserCalibration:
    """tan(alpha) from a flat target at known heights.

    Attributes
    ----------
    tan_alpha, tan_alpha_err : float
        Fitted tan of the sheet angle (in the fluid) and its standard error.
    alpha_deg : float
    across0_px : float
        Line position on the plane z = 0, full-frame px (across axis).
    orientation : str
        Direction the line runs ("vertical": across is the column).
    heights_mm, across_px, residuals_px : tuple of float
        Per frame: target height, detected line position, residual of the
        straight-line fit.
    rms_px : float
    um_per_px : float
    sign : int
    """
    tan_alpha: float
    tan_alpha_err: float
    alpha_deg: float
    across0_px: float
    orientation: str
    heights_mm: tuple[float, ...]
    across_px: tuple[float, ...]
    residuals_px: tuple[float, ...]
    rms_px: float
    um_per_px: float
    sign: int = 1
    source: str = field(default="", compare=False)


def write_laser_file(path: str | os.PathLike, cal: LaserCalibration) -> None:
    """The calibration as JSON (keys as the dataclass fields)."""
    d = {k: getattr(cal, k) for k in LaserCalibration.__dataclass_fields__ if k != "source"}
    d = {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}
    with open(path, "w") as f:
        json.dump(d, f, indent=2)
        f.write("\n")


def read_laser_file(path: str | os.PathLike) -> LaserCalibration:
    """Read :func:`write_laser_file`'s JSON.

    Raises
    ------
    ValueError
        Missing file, larger than :data:`MAX_CALIBRATION_BYTES`, not JSON (or nested
        deeper than :data:`MAX_JSON_DEPTH`, or with NaN/Infinity), a field of the
        wrong type, or a number outside :data:`LASER_RANGES` (``tan_alpha`` is
        required).
    """
    p = os.fspath(path)
    if not os.path.isfile(p):
        raise ValueError(f"no such laser calibration file: {p}")
    if os.path.getsize(p) > MAX_CALIBRATION_BYTES:
        raise ValueError(f"laser calibration file {p} is {os.path.getsize(p)} bytes (limit "
                         f"{MAX_CALIBRATION_BYTES}): not a calibration file")
    try:
        with open(p) as fh:
            text = fh.read()
        if not _json_depth_ok(text, MAX_JSON_DEPTH):
            raise ValueError(f"nested deeper than {MAX_JSON_DEPTH}")
        d = json.loads(text, parse_constant=_no_constant)
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise ValueError(f"laser calibration file {p} is not JSON ({str(exc)[:200]})") from None
    if not isinstance(d, dict):
        raise ValueError(f"laser calibration file {p} is not a JSON object")

    def number(key, default=None, *, lo=-math.inf, hi=math.inf):
        v = d.get(key)
        if v is None:
            if default is None:
                raise ValueError(f"laser calibration file {p} has no numeric {key}")
            return default
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise ValueError(f"laser calibration file {p}: {key} must be a number, got "
                             f"{type(v).__name__}")
        try:
            x = float(v)
        except OverflowError:
            x = math.inf
        if not (math.isfinite(x) and lo <= x <= hi):
            raise ValueError(f"laser calibration file {p}: {key} must be in [{lo:.4g}, "
                             f"{hi:.4g}], got {str(v)[:40]}")
        return x

    def numbers(key):
        v = d.get(key) or []
        if not isinstance(v, list) or len(v) > 100_000:
            raise ValueError(f"laser calibration file {p}: {key} must be a list of numbers")
        out = []
        for x in v:
            if isinstance(x, bool) or not isinstance(x, int | float):
                raise ValueError(f"laser calibration file {p}: {key} must hold numbers only")
            try:
                out.append(float(x))
            except OverflowError:
                out.append(math.inf)
        if not all(math.isfinite(x) for x in out):
            raise ValueError(f"laser calibration file {p}: {key} must hold finite numbers")
        return tuple(out)

    ta = number("tan_alpha", lo=LASER_RANGES["tan_alpha"][0], hi=LASER_RANGES["tan_alpha"][1])
    f = {"tan_alpha": ta,
         "tan_alpha_err": number("tan_alpha_err", math.nan, lo=0.0, hi=1e6)
         if d.get("tan_alpha_err") is not None else math.nan,
         "alpha_deg": math.degrees(math.atan(ta)),
         "across0_px": number("across0_px", math.nan, lo=-1e7, hi=1e7)
         if d.get("across0_px") is not None else math.nan,
         "rms_px": number("rms_px", math.nan, lo=0.0, hi=1e7)
         if d.get("rms_px") is not None else math.nan,
         "um_per_px": number("um_per_px", math.nan, lo=LASER_RANGES["um_per_px"][0],
                             hi=LASER_RANGES["um_per_px"][1])
         if d.get("um_per_px") is not None else math.nan}
    for k in ("heights_mm", "across_px", "residuals_px"):
        f[k] = numbers(k)
    orient = d.get("orientation") or ""
    if not isinstance(orient, str) or orient not in ("", "vertical", "horizontal", "auto"):
        raise ValueError(f"laser calibration file {p}: orientation must be vertical or "
                         f"horizontal, got {str(orient)[:40]!r}")
    f["orientation"] = orient
    sign = d.get("sign", 1)
    if sign is None:
        sign = 1
    if isinstance(sign, bool) or sign not in (1, -1):
        raise ValueError(f"laser calibration file {p}: sign must be 1 or -1, got "
                         f"{str(sign)[:40]}")
    f["sign"] = int(sign)
    return LaserCalibration(**f, source=p)
