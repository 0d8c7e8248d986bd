"""The simulation trajectory file (HDF5), written so that it is valid at every save.

Layout::

    /                     attrs: every parameter (ev, ca, kb_ratio, epsilon, n_rings,
                          integrator, dt, tol, perturbation, amplitude, seed,
                          save_every, t_end), sheetlab_version, created_utc,
                          status ("running" | "complete" | "blew-up" | "interrupted"),
                          status_message, n_saved, and after the run the
                          integrator's account (integrator_n_rhs, ...) and wall_s
    /mesh/points0         (N, 3) float64   reference node positions (units of a)
    /mesh/triangles       (M, 3) int64
    /mesh                 attrs: kind, centre, marker, spacing, n_rings
    /trajectory/t         (T,) float64      strain units (gamma_dot t)
    /trajectory/points    (T, N, 3) float64 chunked one frame per chunk, gzip
    /observables/<name>   (T,) float64      see sim.observables.OBSERVABLES

T is the number of saved frames once the run has ended. While it runs (and in a
killed run's file) the datasets are longer, a growth reserve of zero rows: the
saved frames are the first ``n_saved`` (the root attribute, written after each
frame's data); :func:`open_trajectory` and :func:`read_trajectory` read only those.

The file is first written under a temporary name holding the header and the
first frame, then renamed into place; every later save appends and flushes, so
a killed run leaves a readable file holding every frame up to the last save
(its ``status`` attribute still says "running").

Without ``overwrite`` the rename is exclusive: of two runs started together on
one output, the second to reach its first save is refused
(``OutputExistsError``). Before each save the space left (free space, file-size
limit) is checked against the frame's uncompressed size plus a margin for the
closing metadata: a run that would not fit stops with an ``OSError``, its file
closed and valid up to the last save. A write that fails anyway is an
``OSError`` too; the HDF5 handle is then kept, not closed
(:func:`sheetlab._atomic.keep_failed_handle`).
"""

from __future__ import annotations

import contextlib
import datetime as _dt
from pathlib import Path

import h5py
import numpy as np

from sim.mesh import Mesh
from sim.observables import OBSERVABLES

from . import __version__
from ._atomic import (
    check_writable,
    commit,
    keep_failed_handle,
    space_left,
    temp_path,
    track_temp,
    untrack_temp,
    write_failed,
)
from .errors import InputError

__all__ = ["TrajectoryWriter", "open_trajectory", "read_trajectory", "check_writable"]


def _attr(v):
    if v is None:
        return "none"
    if isinstance(v, (bool, np.bool_)):
        return int(v)
    return v


class TrajectoryWriter:
    """Writes a run's frames to HDF5, flushing at every save.

    Parameters
    ----------
    path : path-like
        Final file name (validated with :func:`check_writable` first).
    mesh : Mesh
        The reference mesh.
    attrs : dict
        Parameters recorded as root attributes (``None`` stored as "none").
    """

    #: bytes kept free beyond a frame for the metadata of the closing writes
    MARGIN = 1 << 20

    def __init__(self, path, mesh: Mesh, attrs: dict, *, overwrite: bool = False):
        self.path = check_writable(path, overwrite=overwrite)
        self._exclusive = not overwrite
        self._failed = False
        self._tmp = track_temp(temp_path(self.path))
        self._mesh = mesh
        self._attrs = dict(attrs)
        self._f: h5py.File | None = None
        self._ds: dict[str, h5py.Dataset] = {}
        self._n = 0
        self._placed = False

    # -- writer protocol ---------------------------------------------------
    def save(self, t: float, points: np.ndarray, obs: dict[str, float]) -> None:
        if self._failed:
            raise OSError(f"writing {str(self.path)!r} failed before")
        if self._placed:
            self._checked_append(self.path, t, points, obs)
            return
        try:  # the first save: create, write, flush and move into place, or leave nothing
            self._create()
            self._checked_append(self._tmp, t, points, obs)
            commit(self._tmp, self.path, exclusive=self._exclusive)
        except BaseException:  # an error or a signal (Ctrl-C) at any point of it
            self.discard()
            raise
        self._placed = True
        untrack_temp(self._tmp)

    def frame_bytes(self) -> int:
        """Upper bound of one saved frame's bytes (uncompressed points and observables)."""
        return 8 * (3 * self._mesh.n_nodes + 1 + len(OBSERVABLES)) + 4096

    def _checked_append(self, path, t, points, obs) -> None:
        need = 2 * self.frame_bytes() + self.MARGIN
        left = space_left(path.parent if str(path.parent) else ".", file=path)
        if left < need:
            raise OSError(f"no space left to save frame {self._n + 1} of {str(self.path)!r} "
                          f"({left / 1e6:.3g} MB free or under the file-size limit)")
        try:
            self._append(t, points, obs)
        except (RuntimeError, OSError) as exc:  # HDF5's write failed: never touch it again
            self._failed = True
            f, self._f = self._f, None
            keep_failed_handle(f, self._ds)
            raise write_failed(self.path, exc) from None

    def _append(self, t: float, points: np.ndarray, obs: dict[str, float]) -> None:
        # datasets grow by doubling (readers take n_saved frames, written last);
        # close() trims them to the frames saved
        f, ds, n = self._f, self._ds, self._n
        if n >= ds["t"].shape[0]:
            cap = max(2 * ds["t"].shape[0], 64)
            for d in ds.values():
                d.resize(cap, axis=0)
        ds["t"][n] = t
        ds["points"][n] = points
        for k in OBSERVABLES:
            ds[k][n] = obs[k]
        self._n = n + 1
        f.attrs["n_saved"] = self._n
        f.flush()

    def close(self, status: str = "complete", message: str = "", extra: dict | None = None):
        """Record the final status (and e.g. the integrator's account) and close.

        A file that never reached its first save is removed instead (nothing
        half-written is left behind).
        """
        if not self._placed:
            self.discard()
            return
        if self._f is None:
            return
        f, self._f = self._f, None
        try:
            for d in self._ds.values():    # trim the growth reserve
                d.resize(self._n, axis=0)
            f.attrs["status"] = status
            f.attrs["status_message"] = message
            for k, v in (extra or {}).items():
                f.attrs[k] = _attr(v)
            f.close()
        except (RuntimeError, OSError) as exc:
            self._failed = True
            keep_failed_handle(f, self._ds)
            raise write_failed(self.path, exc) from None

    def discard(self):
        """Remove the temporary file (a run that fails before its first save)."""
        f, self._f = self._f, None
        try:
            if f is not None:
                try:
                    f.close()
                except Exception:  # a failed write: the handle is kept, never closed again
                    keep_failed_handle(f, self._ds)
        finally:
            self._tmp.unlink(missing_ok=True)
            untrack_temp(self._tmp)

    # -- internals ---------------------------------------------------------
    def _create(self):
        m = self._mesh
        f = h5py.File(self._tmp, "w")
        for k, v in self._attrs.items():
            f.attrs[k] = _attr(v)
        f.attrs["sheetlab_version"] = __version__
        f.attrs["created_utc"] = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
        f.attrs["status"] = "running"
        f.attrs["status_message"] = ""
        f.attrs["n_saved"] = 0
        g = f.create_group("mesh")
        g["points0"] = m.points
        g["triangles"] = m.triangles
        g.attrs["kind"] = m.kind
        g.attrs["centre"] = m.centre
        g.attrs["marker"] = m.marker
        g.attrs["spacing"] = m.spacing
        for k, v in m.shape.items():
            g.attrs[k] = v
        tr = f.create_group("trajectory")
        tr.create_dataset("t", shape=(0,), maxshape=(None,), dtype="f8", chunks=(256,))
        tr["t"].attrs["units"] = "strain (gamma_dot t)"
        tr.create_dataset("points", shape=(0, m.n_nodes, 3), maxshape=(None, m.n_nodes, 3),
                          dtype="f8", chunks=(1, m.n_nodes, 3), compression="gzip",
                          compression_opts=4, shuffle=True)
        tr["points"].attrs["units"] = "a (disk radius)"
        ob = f.create_group("observables")
        for k in OBSERVABLES:
            ob.create_dataset(k, shape=(0,), maxshape=(None,), dtype="f8", chunks=(256,))
        self._f = f
        self._ds = {"t": tr["t"], "points": tr["points"],
                    **{k: ob[k] for k in OBSERVABLES}}


#: Largest trajectory (``n_saved`` frames of N nodes, float64) a reader accepts: a
#: header can claim 10**9 frames of a sparse dataset that holds none of them.
MAX_TRAJECTORY_BYTES = 16 * 2**30


def _dataset(f, key: str, p: Path, ndim: int):
    obj = f.get(key)
    if obj is None:
        raise InputError(f"{str(p)!r}: no /{key} (not a sheetlab trajectory)")
    if not isinstance(obj, h5py.Dataset):
        raise InputError(f"{str(p)!r}: /{key} is not a dataset")
    if obj.ndim != ndim:
        raise InputError(f"{str(p)!r}: /{key} has {obj.ndim} dimensions, expected {ndim}")
    if obj.dtype.kind not in "fiu":
        raise InputError(f"{str(p)!r}: /{key} holds {obj.dtype}, not numbers")
    return obj


def _int_attr(attrs, key: str, p: Path, default=None):
    """An integer root/group attribute, or ``default`` when absent (bytes, text,
    arrays, fractions and booleans are refused)."""
    if key not in attrs:
        return default
    v = attrs[key]
    if isinstance(v, np.ndarray) and v.shape == ():
        v = v.item()
    elif isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, bool) or not isinstance(v, int):
        raise InputError(f"{str(p)!r}: attribute {key!r} must be an integer, got "
                         f"{type(v).__name__} {str(v)[:40]!r}")
    return v


@contextlib.contextmanager
def open_trajectory(path):
    """Open a trajectory file for reading, checked: ``with open_trajectory(p) as (f, n):``.

    Yields the open :class:`h5py.File` and ``n``, the number of complete saved
    frames (``n_saved``, written after each frame's data; while a run is going, or
    after it was killed, the datasets hold a growth reserve beyond it, trimmed when
    the writer closes).

    The layout the readers use is checked first: ``/trajectory/t`` (T,),
    ``/trajectory/points`` (>= n, N, 3) with N >= 3, ``/mesh/triangles`` (M, 3)
    integers in [0, N) with M >= 1, ``n_saved`` an integer in [1, T], the mesh's
    ``centre`` and ``marker`` node indices in [0, N), every ``/observables/*`` a
    (>= n,) dataset, and the frames at most :data:`MAX_TRAJECTORY_BYTES`.

    Raises
    ------
    InputError
        Missing file, not HDF5, not a sheetlab trajectory, no frames, or a layout
        other than the above (missing groups, wrong ranks or types, an attribute
        of the wrong type, zero-length or too-short datasets).
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{str(p)!r}: no such file")
    try:
        f = h5py.File(p, "r")
    except OSError:
        raise InputError(f"{str(p)!r}: not a readable HDF5 file") from None
    with f:
        t = _dataset(f, "trajectory/t", p, 1)
        pts = _dataset(f, "trajectory/points", p, 3)
        tri = _dataset(f, "mesh/triangles", p, 2)
        n_t = t.shape[0]
        n_nodes = pts.shape[1]
        if pts.shape[0] < n_t or pts.shape[2] != 3 or n_nodes < 3:
            raise InputError(f"{str(p)!r}: /trajectory/points has shape {pts.shape}, "
                             f"expected ({n_t}, N, 3) with N >= 3")
        n = min(_int_attr(f.attrs, "n_saved", p, n_t), n_t)
        if n < 1:
            raise InputError(f"{str(p)!r}: the trajectory has no frames")
        if n * n_nodes * 24 > MAX_TRAJECTORY_BYTES:
            raise InputError(f"{str(p)!r}: {n} frames of {n_nodes} nodes would be "
                             f"{n * n_nodes * 24 / 2**30:.3g} GiB (limit "
                             f"{MAX_TRAJECTORY_BYTES / 2**30:g} GiB)")
        if tri.shape[0] < 1 or tri.shape[1] != 3 or tri.dtype.kind not in "iu":
            raise InputError(f"{str(p)!r}: /mesh/triangles has shape {tri.shape} of "
                             f"{tri.dtype}, expected (M, 3) integers")
        if tri.shape[0] > 4 * n_nodes + 16:
            raise InputError(f"{str(p)!r}: {tri.shape[0]} triangles for {n_nodes} nodes")
        tv = tri[...]
        if tv.min() < 0 or tv.max() >= n_nodes:
            raise InputError(f"{str(p)!r}: /mesh/triangles refers to nodes outside "
                             f"[0, {n_nodes})")
        mesh = f.get("mesh")
        for key in ("centre", "marker"):
            v = _int_attr(mesh.attrs, key, p)
            if v is not None and not 0 <= v < n_nodes:
                raise InputError(f"{str(p)!r}: mesh attribute {key!r} = {v} is not a node "
                                 f"index in [0, {n_nodes})")
        obs = f.get("observables")
        if obs is not None:
            if not isinstance(obs, h5py.Group):
                raise InputError(f"{str(p)!r}: /observables is not a group")
            for k, d in obs.items():
                if not isinstance(d, h5py.Dataset) or d.ndim != 1 or d.shape[0] < n \
                        or d.dtype.kind not in "fiub":
                    raise InputError(f"{str(p)!r}: /observables/{k} must hold at least {n} "
                                     f"numbers, got {getattr(d, 'shape', None)}")
        yield f, n


def read_trajectory(path) -> dict:
    """Read a trajectory file into memory.

    Returns
    -------
    dict with ``attrs`` (dict), ``t`` (T,), ``points`` (T, N, 3), ``points0`` (N, 3),
    ``triangles`` (M, 3), ``observables`` (dict of (T,) arrays).
    """
    with open_trajectory(path) as (f, n):
        obs = {k: f[f"observables/{k}"][:n] for k in f.get("observables", {})}
        return {
            "attrs": {k: (v.item() if hasattr(v, "item") else v) for k, v in f.attrs.items()},
            "t": f["trajectory/t"][:n],
            "points": f["trajectory/points"][:n],
            "points0": f["mesh/points0"][:] if "mesh/points0" in f else None,
            "triangles": f["mesh/triangles"][:],
            "observables": obs,
        }
