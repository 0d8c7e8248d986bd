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
from ._atomic import check_writable, commit, temp_path, track_temp, untrack_temp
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

    def __init__(self, path, mesh: Mesh, attrs: dict, *, overwrite: bool = False):
        self.path = check_writable(path, overwrite=overwrite)
        self._tmp = track_temp(temp_path(self.path))
        self._mesh = mesh
        self._attrs = dict(attrs)
        self._f: h5py.File | None = None
        self._ds: dict[str, h5py.Dataset] = {}
        self._n = 0
        self._placed = False

    # -- writer protocol ---------------------------------------------------
    def save(self, t: float, points: np.ndarray, obs: dict[str, float]) -> None:
        if self._placed:
            self._append(t, points, obs)
            return
        try:  # the first save: create, write, flush and move into place, or leave nothing
            self._create()
            self._append(t, points, obs)
            commit(self._tmp, self.path)
        except BaseException:  # an error or a signal (Ctrl-C) at any point of it
            self.discard()
            raise
        self._placed = True
        untrack_temp(self._tmp)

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
        finally:
            f.close()

    def discard(self):
        """Remove the temporary file (a run that fails before its first save)."""
        f, self._f = self._f, None
        try:
            if f is not None:
                with contextlib.suppress(Exception):
                    f.close()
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


@contextlib.contextmanager
def open_trajectory(path):
    """Open a trajectory file for reading, checked: ``with open_trajectory(p) as (f, n):``.

    Yields the open :class:`h5py.File` and ``n``, the number of complete saved
    frames (``n_saved``, written after each frame's data; while a run is going, or
    after it was killed, the datasets hold a growth reserve beyond it, trimmed when
    the writer closes).

    Raises
    ------
    InputError
        Missing file, not HDF5, not a sheetlab trajectory, or no frames.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{str(p)!r}: no such file")
    try:
        f = h5py.File(p, "r")
    except OSError:
        raise InputError(f"{str(p)!r}: not a readable HDF5 file") from None
    with f:
        for key in ("trajectory/t", "trajectory/points", "mesh/triangles"):
            if key not in f:
                raise InputError(f"{str(p)!r}: no /{key} (not a sheetlab trajectory)")
        n_t = f["trajectory/t"].shape[0]
        pts = f["trajectory/points"]
        if pts.ndim != 3 or pts.shape[0] < n_t or pts.shape[2] != 3:
            raise InputError(f"{str(p)!r}: /trajectory/points has shape {pts.shape}, "
                             f"expected ({n_t}, N, 3)")
        n = min(int(f.attrs.get("n_saved", n_t)), n_t)
        if n == 0:
            raise InputError(f"{str(p)!r}: the trajectory has no frames")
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
