"""OpenCV, imported without its side effect on the environment, and the calls whose
array shapes differ between OpenCV versions.

opencv-python's loader appends its library folder to ``LD_LIBRARY_PATH`` in
``os.environ`` when ``cv2`` is first imported. The libraries are loaded by then,
so the variable is put back as it was: importing :mod:`imaging` changes no
environment variable. Modules of :mod:`imaging` use ``from ._cv import cv2``.

Point arrays cross this module as ``(n, 2)`` float arrays whatever OpenCV
returns: OpenCV 4 gives corners and projections as ``(n, 1, 2)``, some OpenCV 5
calls give ``(n, 2)``, and arithmetic between the two broadcasts to ``(n, n, 2)``
without an error. :func:`points2` is the one normalisation; :func:`find_corners`,
:func:`project_points`, :func:`solve_pnp` and :func:`calibrate` wrap the
calibration calls with it.
"""

import os

import numpy as np

_saved = os.environ.get("LD_LIBRARY_PATH")
import cv2  # noqa: E402

if _saved is None:
    os.environ.pop("LD_LIBRARY_PATH", None)
else:
    os.environ["LD_LIBRARY_PATH"] = _saved
del _saved

__all__ = ["cv2", "points2", "find_corners", "project_points", "solve_pnp", "calibrate"]

_SUBPIX = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-4)


def points2(a, dtype=np.float64) -> np.ndarray:
    """Image points of any OpenCV layout (``(n, 2)``, ``(n, 1, 2)``, ``(1, n, 2)``) as
    a contiguous ``(n, 2)`` array.

    Raises
    ------
    ValueError
        The array does not hold pairs of coordinates.
    """
    a = np.asarray(a)
    if a.size % 2 or a.shape[-1] != 2:
        raise ValueError(f"expected image points of shape (n, 2) or (n, 1, 2), got {a.shape}")
    return np.ascontiguousarray(a.reshape(-1, 2), dtype=dtype)


def find_corners(grey_u8: np.ndarray, pattern: tuple[int, int]) -> np.ndarray | None:
    """Sub-pixel inner corners of a checkerboard, ``(cols*rows, 2)`` float32, or None.

    ``findChessboardCorners`` refined by ``cornerSubPix`` (search window a third
    of the smallest corner spacing, 2..11 px), falling back to
    ``findChessboardCornersSB``.
    """
    pat = (int(pattern[0]), int(pattern[1]))
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    ok, corners = cv2.findChessboardCorners(grey_u8, pat, flags=flags)
    if not ok:
        ok, corners = cv2.findChessboardCornersSB(grey_u8, pat, flags=cv2.CALIB_CB_EXHAUSTIVE
                                                  | cv2.CALIB_CB_ACCURACY)
        return points2(corners, np.float32) if ok else None
    c = points2(corners, np.float32)
    d = np.linalg.norm(np.diff(c.reshape(pat[1], pat[0], 2), axis=1), axis=-1).min()
    w = int(max(2, min(11, d / 3)))
    refined = cv2.cornerSubPix(grey_u8, c.reshape(-1, 1, 2).copy(), (w, w), (-1, -1), _SUBPIX)
    return points2(refined, np.float32)


def project_points(obj, rvec, tvec, K, D) -> np.ndarray:
    """``cv2.projectPoints`` of ``(n, 3)`` object points, as ``(n, 2)`` px."""
    p, _ = cv2.projectPoints(np.asarray(obj, np.float64).reshape(-1, 3),
                             np.asarray(rvec, np.float64).reshape(3, 1),
                             np.asarray(tvec, np.float64).reshape(3, 1),
                             np.asarray(K, np.float64), np.asarray(D, np.float64).ravel())
    return points2(p)


def solve_pnp(obj, img, K, D):
    """Pose ``(rvec, tvec)`` of a view from its corners (``cv2.solvePnP``, iterative)."""
    ok, rv, tv = cv2.solvePnP(np.asarray(obj, np.float64).reshape(-1, 1, 3),
                              points2(img).reshape(-1, 1, 2), np.asarray(K, np.float64),
                              np.asarray(D, np.float64).ravel(), flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok:
        raise ValueError("solvePnP found no pose")
    return rv.ravel(), tv.ravel()


def calibrate(objp, imgp, size, flags: int):
    """``cv2.calibrateCameraExtended`` on views of ``(n, 3)`` object / ``(n, 2)`` image points.

    Returns
    -------
    rms : float
    K : ndarray, shape (3, 3)
    D : ndarray, shape (5,)
        k1, k2, p1, p2, k3.
    rvecs, tvecs : list of ndarray, shape (3,)
    std_intrinsics : ndarray, shape (9,)
        Standard deviations of fx, fy, cx, cy, k1, k2, p1, p2, k3 (0 for fixed terms).
    """
    o = [np.asarray(x, np.float32).reshape(-1, 1, 3) for x in objp]
    p = [points2(x, np.float32).reshape(-1, 1, 2) for x in imgp]
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 200, 1e-12)
    rms, K, D, rv, tv, std_in, _std_ex, _per_view = cv2.calibrateCameraExtended(
        o, p, (int(size[0]), int(size[1])), None, None, flags=flags, criteria=crit)
    D = np.zeros(5) if D is None else np.asarray(D, float).ravel()
    D = np.concatenate([D, np.zeros(max(0, 5 - D.size))])[:5]
    s = np.asarray(std_in, float).ravel()
    s = np.concatenate([s, np.zeros(max(0, 9 - s.size))])[:9]
    return (float(rms), np.asarray(K, float), D, [np.asarray(r, float).ravel() for r in rv],
            [np.asarray(t, float).ravel() for t in tv], s)
