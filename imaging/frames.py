"""Lazy frame sources behind one small protocol.

A frame source is a :class:`collections.abc.Sequence` of grey frames (pims-like):
``len(src)``, ``src[i] -> ndarray (H, W)`` (grey: luminance of colour frames, or
one chosen channel; negative indices too), ``src[a:b]`` (a lazy sub-sequence),
iteration, and ``src.fps`` (frames per second, or None if unknown);
``src.get_frame(i)`` is ``src[i]``. :func:`as_frames` makes one of a NumPy
stack, a pims reader or a list. Frames are read one at a time, so a
10^4-frame video never sits in memory. Sources are picklable (video files are
reopened in the receiving process), so they can be sent to worker processes.

* :class:`ArrayFrames` - a NumPy stack (tests, synthetic data);
* :class:`VideoFrames` - any video OpenCV's FFmpeg backend reads (avi, mp4, ...);
* :class:`ImageFolderFrames` - a folder of images (png, tif, bmp, jpg), 8 or 16 bit;
* :class:`TiffStackFrames` - a multi-page TIFF, read page by page.

:func:`open_frames` picks one from a path.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from ._channels import CHANNELS
from ._cv import cv2

__all__ = ["FrameSource", "ArrayFrames", "VideoFrames", "ImageFolderFrames",
           "TiffStackFrames", "open_frames", "to_grey", "check_channel", "CHANNELS",
           "clipped_core_fraction", "as_frames", "FrameSlice", "SequenceFrames",
           "VIDEO_EXTENSIONS", "IMAGE_EXTENSIONS", "UnreadableFrame"]

#: grey reductions of a colour frame; ``*-excess`` is that channel minus the
#: mean of the other two, clipped at 0 (a red line on a white target)
_BGR = {"blue": 0, "green": 1, "red": 2}


class UnreadableFrame(ValueError):
    """One frame of a source cannot be read or decoded (the others may be fine)."""
VIDEO_EXTENSIONS = (".avi", ".mp4", ".mov", ".mkv", ".m4v", ".wmv", ".mpg", ".mpeg", ".webm")
IMAGE_EXTENSIONS = (".png", ".tif", ".tiff", ".bmp", ".jpg", ".jpeg", ".pgm", ".ppm")
TIFF_EXTENSIONS = (".tif", ".tiff")


@runtime_checkable
class FrameSource(Protocol):
    """The minimal protocol of a frame source: ``len``, ``get_frame(i)`` and ``fps``
    (the sources here are full :class:`collections.abc.Sequence` s; :func:`as_frames`
    makes one of anything indexable)."""

    fps: float | None

    def __len__(self) -> int: ...

    def get_frame(self, i: int) -> np.ndarray: ...


def to_grey(img: np.ndarray, channel: str = "luminance") -> np.ndarray:
    """Grey image from a grey or BGR(A) OpenCV image.

    Parameters
    ----------
    img : ndarray, shape (H, W) or (H, W, C)
        As OpenCV returns it (colour channels in B, G, R order).
    channel : str
        One of :data:`CHANNELS`: luminance (ITU-R 601 weights, dtype kept),
        one channel (e.g. the laser's colour), or a channel's excess over
        the mean of the other two, ``R - (G + B)/2`` clipped at 0 (dtype kept).

    Returns
    -------
    ndarray, shape (H, W)

    Raises
    ------
    ValueError
        A colour channel asked of a grey image.
    """
    if channel not in CHANNELS:
        raise ValueError(f"channel must be one of {CHANNELS}, got {channel!r}")
    if img.ndim == 2 or (img.ndim == 3 and img.shape[2] == 1):
        if channel != "luminance":
            raise ValueError(f"channel {channel!r} asked of grey frames (they have no colour); "
                             "use luminance")
        return img if img.ndim == 2 else img[:, :, 0]
    if img.ndim != 3 or img.shape[2] not in (3, 4):
        raise ValueError(f"unsupported image shape {img.shape}")
    if channel == "luminance":
        return cv2.cvtColor(img[:, :, :3], cv2.COLOR_BGR2GRAY)
    if channel.endswith("-excess"):
        c = _BGR[channel[:-7]]
        o1, o2 = [j for j in range(3) if j != c]
        ex = img[:, :, c].astype(np.float32) - 0.5 * (img[:, :, o1].astype(np.float32)
                                                      + img[:, :, o2].astype(np.float32))
        np.maximum(ex, 0.0, out=ex)
        if img.dtype.kind in "ui":
            # a clipped laser core: where the channel itself is at full scale its excess
            # is unknown, and when the other two go on rising towards the core the
            # excess falls there: a hole in the middle of the line (BGR ~ 253, 230, 255).
            # The hole is closed (a grey closing, on the clipped pixels only: the core
            # is raised to the level around it, a flat-topped line); white clipped
            # pixels count as full scale.
            full = np.iinfo(img.dtype).max
            core = img[:, :, c] >= full
            if core.any():
                k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (_HOLE_PX, _HOLE_PX))
                closed = cv2.morphologyEx(ex, cv2.MORPH_CLOSE, k)
                ex = np.where(core, np.maximum(ex, closed), ex)
                ex[core & np.all(img[:, :, :3] >= full, axis=2)] = full
            return np.rint(ex).astype(img.dtype)
        return ex.astype(img.dtype)
    return np.ascontiguousarray(img[:, :, _BGR[channel]])


#: widest hole (px) a clipped laser core's excess channel gets closed over
_HOLE_PX = 21


def clipped_core_fraction(img: np.ndarray, channel: str) -> float:
    """Share of a colour frame's laser-line pixels whose ``*-excess`` channel clips.

    The line's pixels are those whose excess reaches a quarter of the largest
    (after a clipped core's hole is closed, :func:`to_grey`); the share is of
    those where the channel itself is at full scale. 0 for other channels, grey
    or float frames. Above a few per cent the core is saturated: the excess is
    then read as a flat-topped line, and a lower exposure gives better centres.
    """
    if not channel.endswith("-excess") or img.ndim != 3 or img.dtype.kind not in "ui":
        return 0.0
    c = _BGR[channel[:-7]]
    g = to_grey(img, channel).astype(np.float64)
    top = float(g.max())
    if not top > 0:
        return 0.0
    line = g >= 0.25 * top
    full = np.iinfo(img.dtype).max
    return float(np.count_nonzero(line & (img[:, :, c] >= full))) / max(int(line.sum()), 1)


def check_channel(img: np.ndarray, channel: str) -> None:
    """Refuse a colour channel on a grey image, or on a colour image whose three
    channels are equal (a grey video decoded to BGR).

    Raises
    ------
    ValueError
    """
    to_grey(img, channel)
    if channel != "luminance" and img.ndim == 3 and img.shape[2] >= 3:
        b, g, r = img[:, :, 0], img[:, :, 1], img[:, :, 2]
        if np.array_equal(b, g) and np.array_equal(g, r):
            raise ValueError(f"channel {channel!r} asked of grey frames (their colour "
                             "channels are equal); use luminance")


class _Base(Sequence):
    """A lazy sequence of grey frames: ``len``, ``frames[i]`` (negative too),
    ``frames[a:b:c]`` (a lazy sub-sequence), iteration, ``fps``; ``get_frame(i)``
    is ``frames[i]`` for an int."""
    fps: float | None = None
    #: share of the first frame's line pixels whose ``*-excess`` channel clips
    #: (:func:`clipped_core_fraction`; 0 for other channels)
    clipped_core: float = 0.0

    def __iter__(self) -> Iterator[np.ndarray]:
        for i in range(len(self)):
            yield self.get_frame(i)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return FrameSlice(self, range(len(self))[i])
        if isinstance(i, (bool, np.bool_)) or not isinstance(i, (int, np.integer)):
            raise TypeError(f"frame indices must be integers or slices, not {type(i).__name__}")
        return self.get_frame(i)

    def _check(self, i: int) -> int:
        n = len(self)
        i = int(i)
        if i < 0:
            i += n
        if not 0 <= i < n:
            raise IndexError(f"frame {i} out of range (0..{n - 1})")
        return i


class ArrayFrames(_Base):
    """Frames from an array of shape (n, H, W) or (n, H, W, C) (BGR order)."""

    def __init__(self, stack, fps: float | None = None, channel: str = "luminance"):
        a = np.asarray(stack)
        if a.ndim not in (3, 4) or a.shape[0] == 0:
            raise ValueError(f"stack must have shape (n, H, W[, C]) with n > 0, got {a.shape}")
        self._a = a
        self.fps = _check_fps(fps)
        self.channel = channel
        check_channel(a[0], channel)
        self.clipped_core = clipped_core_fraction(a[0], channel)

    def __len__(self) -> int:
        return self._a.shape[0]

    def get_frame(self, i: int) -> np.ndarray:
        return to_grey(self._a[self._check(i)], self.channel)


class FrameSlice(_Base):
    """Frames ``parent[r]`` for ``r`` in a range: a lazy view (nothing is read until
    indexed), picklable when its parent is. Its frame ``i`` is the parent's
    ``range[i]`` (:attr:`indices`)."""

    def __init__(self, parent, indices: range):
        self.parent = parent
        self.indices = indices
        self.fps = getattr(parent, "fps", None)
        self.channel = getattr(parent, "channel", "luminance")
        self.clipped_core = getattr(parent, "clipped_core", 0.0)

    def __len__(self) -> int:
        return len(self.indices)

    def get_frame(self, i: int) -> np.ndarray:
        return self.parent.get_frame(self.indices[self._check(i)])


class SequenceFrames(_Base):
    """Any sequence of images (a pims reader, a list of arrays) as a frame source.

    ``obj[i]`` gives a (H, W) or (H, W, C) array; colour is reduced by ``channel``
    from ``order`` ("bgr", OpenCV's; "rgb" for pims and most other readers).
    """

    def __init__(self, obj, fps: float | None = None, channel: str = "luminance",
                 order: str = "bgr"):
        if order not in ("bgr", "rgb"):
            raise ValueError(f"order must be 'bgr' or 'rgb', got {order!r}")
        if len(obj) == 0:
            raise ValueError("no frames")
        self._obj = obj
        self.order = order
        self.channel = channel
        self.fps = _check_fps(fps)
        first = self._raw(0)
        check_channel(first, channel)
        self.clipped_core = clipped_core_fraction(first, channel)

    def _raw(self, i):
        a = np.asarray(self._obj[i])
        if self.order == "rgb" and a.ndim == 3 and a.shape[2] >= 3:
            a = np.ascontiguousarray(a[:, :, 2::-1] if a.shape[2] == 3 else
                                     a[:, :, [2, 1, 0, 3]])
        return a

    def __len__(self) -> int:
        return len(self._obj)

    def get_frame(self, i: int) -> np.ndarray:
        return to_grey(self._raw(self._check(i)), self.channel)


def as_frames(obj, fps: float | None = None, *, channel: str = "luminance",
              order: str | None = None):
    """A frame sequence from what a user has: this package's sources (returned as
    they are, or with ``fps`` set), a NumPy stack (T, H, W[, C]) (colour in BGR
    order unless ``order="rgb"``), a pims reader (RGB; its ``frame_rate`` is the
    default ``fps``), a list of arrays, or a path (:func:`open_frames`).

    Returns
    -------
    sequence of ndarray, shape (H, W)
        ``len``, ``frames[i]``, lazy slices, ``fps``.

    Raises
    ------
    ValueError
        An empty or malformed input.
    """
    if isinstance(obj, (str, os.PathLike)):
        return open_frames(obj, fps=fps, channel=channel)
    if isinstance(obj, _Base):
        if fps is not None:
            import copy
            obj = copy.copy(obj)
            obj.fps = _check_fps(fps)
        return obj
    if isinstance(obj, np.ndarray):
        a = obj if order != "rgb" or obj.ndim != 4 else obj[..., 2::-1]
        return ArrayFrames(a, fps=fps, channel=channel)
    if not hasattr(obj, "__len__") or not hasattr(obj, "__getitem__"):
        raise ValueError(f"frames must be a sequence of images, got {type(obj).__name__}")
    mod = type(obj).__module__ or ""
    if order is None:
        order = "rgb" if mod.startswith("pims") else "bgr"
    if fps is None:
        fps = getattr(obj, "frame_rate", None) or getattr(obj, "fps", None)
    return SequenceFrames(obj, fps=fps, channel=channel, order=order)


def _check_fps(fps):
    if fps is None:
        return None
    f = float(fps)
    if not (f > 0 and np.isfinite(f)):
        raise ValueError(f"fps must be positive, got {fps}")
    return f


class VideoFrames(_Base):
    """Frames of a video file, decoded lazily by OpenCV.

    Sequential ``get_frame`` calls read the next frame; other calls seek
    (``CAP_PROP_POS_FRAMES``), which is exact for intra-frame codecs (MJPG,
    FFV1, raw); with inter-frame codecs (H.264 mp4) OpenCV's seek may land near
    rather than on the frame, so read those sequentially (``jobs=1``) when
    exact frame numbers matter. The frame count comes from the container
    (counted by decoding when it is missing); ``fps`` from the file unless
    given.
    """

    def __init__(self, path: str | os.PathLike, fps: float | None = None,
                 channel: str = "luminance"):
        self.path = os.fspath(path)
        if not os.path.isfile(self.path):
            raise ValueError(f"no such video file: {self.path}")
        if channel not in CHANNELS:
            raise ValueError(f"channel must be one of {CHANNELS}, got {channel!r}")
        self.channel = channel
        self._cap = None
        self._next = 0
        cap = self._open()
        n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
        ok, first = cap.read()
        if not ok or first is None:
            cap.release()
            self._cap = None
            raise ValueError(f"cannot decode a frame of {self.path}")
        self._next = 1
        self._first = first
        try:
            check_channel(first, channel)
        except ValueError:
            cap.release()
            self._cap = None
            raise
        self.clipped_core = clipped_core_fraction(first, channel)
        if n <= 0:  # count unknown: count by decoding (once)
            n = 1
            while cap.grab():
                n += 1
            cap.set(cv2.CAP_PROP_POS_FRAMES, 1)
        self._n = n
        file_fps = cap.get(cv2.CAP_PROP_FPS)
        self.fps = (_check_fps(fps) if fps is not None
                    else (float(file_fps) if file_fps and file_fps > 0 else None))

    def _open(self):
        if self._cap is None:
            cap = cv2.VideoCapture(self.path)
            if not cap.isOpened():
                raise ValueError(f"cannot read video {self.path} (unsupported or corrupt file)")
            self._cap = cap
            self._next = 0
        return self._cap

    def __getstate__(self):
        d = dict(self.__dict__)
        d["_cap"] = None
        d["_next"] = 0
        d["_first"] = None
        return d

    def __len__(self) -> int:
        return self._n

    def get_frame(self, i: int) -> np.ndarray:
        i = self._check(i)
        if i == 0 and self._first is not None:
            return to_grey(self._first, self.channel)
        cap = self._open()
        if i != self._next:
            cap.set(cv2.CAP_PROP_POS_FRAMES, i)
        ok, img = cap.read()
        if not ok or img is None:
            self.close()  # reopen (and seek) on the next call
            raise UnreadableFrame(f"cannot decode frame {i} of {self.path}")
        self._next = i + 1
        return to_grey(img, self.channel)

    def close(self) -> None:
        """Release the decoder (reopened on the next read)."""
        if self._cap is not None:
            self._cap.release()
            self._cap = None

    def __del__(self):  # pragma: no cover - best effort
        try:
            self.close()
        except Exception:
            pass


def _natural_key(p: Path):
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", p.name)]


def _imread(path: str) -> np.ndarray:
    try:
        img = cv2.imread(path, cv2.IMREAD_UNCHANGED)
    except cv2.error:
        img = None
    if img is None or img.size == 0:
        size = os.path.getsize(path) if os.path.exists(path) else -1
        what = "empty file" if size == 0 else "unreadable or truncated image"
        raise UnreadableFrame(f"{what}: {os.path.basename(path)}")
    return img


class ImageFolderFrames(_Base):
    """Frames from the image files of a folder, in natural name order.

    Every file is a frame; one that cannot be read raises
    :class:`UnreadableFrame` from ``get_frame`` (the extractor flags that row
    and goes on). All frames must have the size of the first readable one
    (else ``ValueError``).
    """

    def __init__(self, folder: str | os.PathLike, fps: float | None = None,
                 channel: str = "luminance", extensions=IMAGE_EXTENSIONS):
        d = Path(folder)
        if not d.is_dir():
            raise ValueError(f"no such folder: {d}")
        files = sorted((p for p in d.iterdir() if p.is_file() and p.suffix.lower() in extensions),
                       key=_natural_key)
        if not files:
            raise ValueError(f"no images ({', '.join(extensions)}) in folder {d}")
        self.files = [str(p) for p in files]
        self.fps = _check_fps(fps)
        self.channel = channel
        first = None
        for f in self.files:
            try:
                first = _imread(f)
                break
            except UnreadableFrame:
                continue
        if first is None:
            raise ValueError(f"none of the {len(self.files)} images in {d} can be read")
        check_channel(first, channel)
        self.clipped_core = clipped_core_fraction(first, channel)
        self.shape = first.shape[:2]

    def __len__(self) -> int:
        return len(self.files)

    def get_frame(self, i: int) -> np.ndarray:
        path = self.files[self._check(i)]
        img = _imread(path)
        if img.shape[:2] != self.shape:   # this frame only: a flagged row, not the whole run
            raise UnreadableFrame(f"frames differ in size: {os.path.basename(path)} is "
                             f"{img.shape[1]}x{img.shape[0]} px, the first is "
                             f"{self.shape[1]}x{self.shape[0]} px")
        return to_grey(img, self.channel)


class TiffStackFrames(_Base):
    """Pages of a (multi-page) TIFF, read one page per call with ``cv2.imreadmulti``."""

    def __init__(self, path: str | os.PathLike, fps: float | None = None,
                 channel: str = "luminance"):
        self.path = os.fspath(path)
        if not os.path.isfile(self.path):
            raise ValueError(f"no such file: {self.path}")
        try:
            n = int(cv2.imcount(self.path, cv2.IMREAD_UNCHANGED))
        except cv2.error:
            n = 0
        if n <= 0:
            raise ValueError(f"cannot read TIFF {self.path}")
        self._n = n
        self.fps = _check_fps(fps)
        self.channel = channel
        ok, pages = cv2.imreadmulti(self.path, start=0, count=1, flags=cv2.IMREAD_UNCHANGED)
        if not ok or not pages:
            raise ValueError(f"cannot read TIFF {self.path}")
        check_channel(pages[0], channel)
        self.clipped_core = clipped_core_fraction(pages[0], channel)

    def __len__(self) -> int:
        return self._n

    def get_frame(self, i: int) -> np.ndarray:
        i = self._check(i)
        try:
            ok, pages = cv2.imreadmulti(self.path, start=i, count=1, flags=cv2.IMREAD_UNCHANGED)
        except cv2.error:
            ok, pages = False, []
        if not ok or not pages:
            raise UnreadableFrame(f"cannot read page {i} of {self.path}")
        return to_grey(pages[0], self.channel)


def open_frames(path: str | os.PathLike, *, fps: float | None = None,
                channel: str = "luminance") -> FrameSource:
    """Open a video file, a multi-page TIFF or a folder of images.

    Parameters
    ----------
    path : path-like
    fps : float, optional
        Overrides the file's frame rate (needed for image folders and TIFFs to
        get times).
    channel : str
        One of :data:`CHANNELS`.

    Returns
    -------
    FrameSource

    Raises
    ------
    ValueError
        Missing path, empty folder, unsupported format, unreadable file (one line).
    """
    p = Path(path)
    if channel not in CHANNELS:
        raise ValueError(f"channel must be one of {CHANNELS}, got {channel!r}")
    if not p.exists():
        raise ValueError(f"no such file or folder: {p}")
    if p.is_dir():
        return ImageFolderFrames(p, fps=fps, channel=channel)
    ext = p.suffix.lower()
    if ext in TIFF_EXTENSIONS:
        return TiffStackFrames(p, fps=fps, channel=channel)
    if ext in VIDEO_EXTENSIONS:
        return VideoFrames(p, fps=fps, channel=channel)
    if ext in IMAGE_EXTENSIONS:
        return _SingleImage(p, fps, channel)
    raise ValueError(f"unsupported format {ext or '(no extension)'}: {p} "
                     f"(videos {', '.join(VIDEO_EXTENSIONS)}, TIFF stacks, image folders)")


class _SingleImage(_Base):
    """A single image file as a one-frame source."""

    def __init__(self, path, fps, channel):
        self.path = os.fspath(path)
        self.fps = _check_fps(fps)
        self.channel = channel
        try:
            img = _imread(self.path)
        except UnreadableFrame as exc:
            raise ValueError(str(exc)) from None
        check_channel(img, channel)
        self.clipped_core = clipped_core_fraction(img, channel)
        self._img = to_grey(img, channel)

    def __len__(self):
        return 1

    def get_frame(self, i):
        self._check(i)
        return self._img
