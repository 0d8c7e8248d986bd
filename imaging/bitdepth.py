"""Effective bit depth of integer camera frames, and grey levels scaled to it.

Scientific cameras store 10-, 12- or 14-bit samples in 16-bit containers, so a
uint16 frame's dtype says nothing about its full scale. Every grey-level
threshold of the pipeline is given in 8-bit grey levels and multiplied by
:func:`grey_scale` of the frame's *effective* depth; the saturation level is
:func:`full_scale`. The depth is found from the data (:func:`detect_bit_depth`:
the largest value over a few frames, rounded up to a standard depth) or set
by the user.

Float frames are taken to be in [0, 1] (depth ``None``), unless their largest
value exceeds 1: then they hold counts (a 32-bit float TIFF of a 12-bit camera,
an averaged or background-subtracted export), and :func:`float_full_scale` is
the smallest standard full scale that holds them.
"""

from __future__ import annotations

import math

import numpy as np

from ._cv import cv2

__all__ = [
    "STANDARD_DEPTHS",
    "check_bit_depth",
    "depth_of_value",
    "detect_bit_depth",
    "float_full_scale",
    "full_scale",
    "grey_scale",
    "to_uint8",
]

#: the depths a frame can have
STANDARD_DEPTHS = (8, 10, 12, 14, 16)


def check_bit_depth(bit_depth: int | None, dtype=None) -> int | None:
    """Validate a bit depth (``None`` passes) against an optional dtype.

    Raises
    ------
    ValueError
        Not one of :data:`STANDARD_DEPTHS`, or deeper than the dtype holds.
    """
    if bit_depth is None:
        return None
    b = int(bit_depth)
    if b != bit_depth or b not in STANDARD_DEPTHS:
        raise ValueError(f"bit depth must be one of {STANDARD_DEPTHS}, got {bit_depth}")
    if dtype is not None:
        dt = np.dtype(dtype)
        if dt.kind in "ui" and b > 8 * dt.itemsize:
            raise ValueError(f"bit depth {b} does not fit {dt.name} frames")
    return b


def depth_of_value(max_value: float, dtype) -> int | None:
    """Smallest standard depth whose full scale holds ``max_value`` (None for floats).

    uint8 frames are always 8 bit; a uint16 frame with maximum 4000 is 12 bit.
    """
    dt = np.dtype(dtype)
    if dt.kind == "f":
        return None
    if dt.kind not in "ui":
        raise ValueError(f"unsupported frame dtype {dt}")
    if dt.itemsize == 1:
        return 8
    m = float(max_value)
    for b in STANDARD_DEPTHS:
        if m <= 2 ** b - 1:
            return b
    return 16


def detect_bit_depth(frames, *, n_frames: int = 8, start: int = 0,
                     stop: int | None = None) -> int | None:
    """Effective bit depth of a frame source from its data.

    Parameters
    ----------
    frames : sequence of ndarray
        Anything with ``len`` and ``frames[i]`` (a frame sequence, a list).
    n_frames : int
        How many frames, spread evenly over ``[start, stop)``, are looked at.
    start, stop : int
        Frame range (default all).

    Returns
    -------
    int or None
        8, 10, 12, 14 or 16 (``None`` for float frames). Frames that cannot be
        read are skipped.

    Raises
    ------
    ValueError
        None of the sampled frames can be read.
    """
    n = len(frames)
    stop = n if stop is None else min(int(stop), n)
    idx = np.unique(np.linspace(start, max(stop - 1, start), max(int(n_frames), 1)).astype(int))
    hi = -math.inf
    dtype = None
    last_exc = None
    for i in idx:
        try:
            f = np.asarray(frames[int(i)])
        except ValueError as exc:  # UnreadableFrame; a size mismatch shows up later
            last_exc = exc
            continue
        dtype = f.dtype
        if f.dtype.kind == "f":
            return None
        hi = max(hi, float(f.max()))
        if f.dtype.itemsize == 1:
            return 8
    if dtype is None:
        raise ValueError(f"no frame can be read ({last_exc})")
    return depth_of_value(hi, dtype)


def float_full_scale(img: np.ndarray) -> float:
    """Full scale of a float frame: 1 if its finite values are at most 1, else the
    smallest ``2**b - 1`` (b in :data:`STANDARD_DEPTHS`) that holds its maximum
    (beyond 16 bit: the maximum itself)."""
    fin = img[np.isfinite(img)] if not np.isfinite(img).all() else img
    m = float(fin.max()) if fin.size else 0.0
    if m <= 1.0:
        return 1.0
    for b in STANDARD_DEPTHS:
        if m <= 2 ** b - 1:
            return float(2 ** b - 1)
    return m


def full_scale(bit_depth: int | None) -> float:
    """Saturation level: ``2**bit_depth - 1`` (1.0 for float frames, depth None)."""
    return 1.0 if bit_depth is None else float(2 ** int(bit_depth) - 1)


def grey_scale(bit_depth: int | None) -> float:
    """Grey levels of this depth per 8-bit grey level (``full_scale / 255``)."""
    return full_scale(bit_depth) / 255.0


def to_uint8(img: np.ndarray, bit_depth: int | None = None) -> np.ndarray:
    """Scale a grey frame of the given effective depth to uint8 (a view if already 8 bit).

    Parameters
    ----------
    img : ndarray
        uint8, uint16 or float (0..1) frame (wider integers: their depth is the
        smallest standard depth that holds the frame's maximum).
    bit_depth : int, optional
        Effective depth; default the dtype's (8, 16; None for floats).

    Returns
    -------
    ndarray of uint8, same shape
    """
    if img.dtype == np.uint8 and bit_depth in (None, 8):
        return img
    if img.dtype.kind == "f":
        return np.clip(np.rint(img * (255.0 / float_full_scale(img))), 0, 255).astype(np.uint8)
    if img.dtype.kind not in "ui":
        raise ValueError(f"unsupported image dtype {img.dtype}")
    if bit_depth is not None:
        b = int(bit_depth)
    elif img.dtype.itemsize <= 2:
        b = 8 * img.dtype.itemsize
    else:  # 32/64-bit integers (a nested list, a raw export): no camera fills them
        m = float(img.max()) if img.size else 0.0
        b = depth_of_value(m, np.uint16) if m <= 65535 else math.ceil(math.log2(m + 1.0))
    a = np.ascontiguousarray(img)
    if a.dtype not in (np.uint8, np.uint16, np.int16, np.float32, np.float64):
        a = a.astype(np.float32)
    return cv2.convertScaleAbs(a, alpha=255.0 / (2 ** b - 1))


def frame_depth(frame: np.ndarray, bit_depth: int | None) -> int | None:
    """Depth to measure ``frame`` with: the given one, raised if the data exceed it."""
    if frame.dtype.kind == "f":
        return None
    if frame.dtype.itemsize == 1:
        return 8
    if bit_depth is not None and bit_depth >= 8 * frame.dtype.itemsize:
        return int(bit_depth)
    d = depth_of_value(cv2.minMaxLoc(frame)[1], frame.dtype)
    return d if bit_depth is None else max(int(bit_depth), d)


def prepare_frame(frame, bit_depth: int | None = None):
    """The first stage of a measurement: a grey 2-D frame, its depth and grey scale.

    Parameters
    ----------
    frame : ndarray, shape (H, W) or (H, W, C)
        uint8, uint16 or float (0..1, or counts when its maximum exceeds 1:
        :func:`float_full_scale`); colour is reduced to luminance.
    bit_depth : int, optional
        Effective depth of integer frames (raised if the data exceed it).

    Returns
    -------
    grey : ndarray, shape (H, W)
    depth : int or None
        None for float frames.
    scale : float
        8-bit grey levels -> this frame's (:func:`grey_scale`).
    full : float
        Full scale (``inf`` for float frames: nothing is clipped).

    Raises
    ------
    ValueError
        Not an image of numbers, or not 2-D after the colour reduction.
    """
    from .frames import to_grey
    frame = np.asarray(frame)
    if frame.dtype.kind not in "uif":
        raise ValueError(f"frame must be an image of numbers (uint8, uint16 or float), "
                         f"got dtype {frame.dtype}")
    if frame.dtype == np.float16:  # kernels take float32/float64
        frame = frame.astype(np.float32)
    if frame.dtype.kind == "f":
        fs = float_full_scale(frame)
        if fs != 1.0:  # float frames in counts, not in [0, 1]
            frame = (frame / fs).astype(frame.dtype)
    if frame.ndim == 3:
        frame = to_grey(frame)
    if frame.ndim != 2:
        raise ValueError(f"frame must be 2-D, got shape {frame.shape}")
    depth = frame_depth(frame, bit_depth)
    scale, full = grey_scale(depth), full_scale(depth)
    if depth is None:
        full = math.inf
    return frame, depth, scale, full
