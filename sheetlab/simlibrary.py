"""A library of simulations over (E_V, Ca), computed on demand and cached by content.

Each entry is one simulation of the disk (:class:`RunSettings`): its key is the
SHA-256 of a canonical JSON of every setting that changes the trajectory
(:meth:`RunSettings.canonical`: E_V, Ca, k_b/K_B, mesh, the resolved
regularization epsilon, integrator, tolerance, damping, precision, time step,
run length, save interval, start and seed) and of the model's code version
(:func:`model_version`, a hash of the ``sim`` package's sources). The same
settings give the same entry on any machine; any change gives another.

:class:`SimLibrary` keeps entries as ``ROOT/<key[:2]>/<key>.npz`` (saved
frames as float32 node positions, times, centre curvature ``kappa_y`` and the
normal's ``|n_z|`` and tilt; the settings' JSON inside), each written
atomically as it finishes, so an interrupted :meth:`SimLibrary.ensure` resumes
where it stopped. Missing entries run on :func:`sheetlab.sweep.local_pool`
(spawn, one numba thread per worker) or any executor, e.g.
:func:`sheetlab.sweep.dask_executor`.

:func:`laser_series` measures an entry as the experiment measures a disk: the
laser line through each saved frame fitted by imaging's parabola
(:func:`sheetlab.compare.laser_kappa`).

Fidelity: :data:`DEFAULT_FIDELITY` is the project's documented cheapest
fidelity for period and amplitude (docs/results.md, "Fidelity": n_rings 8,
RKC tol 1e-3) with float32 pair sums, which docs/validation.md shows equal to
float64 over flapping windows (< 1e-5 of the range of kappa_y); the fidelity
actually used is recorded with every result.
"""

from __future__ import annotations

import concurrent.futures as cf
import hashlib
import io
import json
import math
import os
import sys
import time
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, fields
from functools import lru_cache
from pathlib import Path

import numpy as np

__all__ = ["RunSettings", "SimLibrary", "Entry", "model_version", "cache_key",
           "run_entry", "laser_series", "DEFAULT_FIDELITY", "default_root"]

#: Mesh, tolerance and precision used when none is given, and where the choice comes from.
DEFAULT_FIDELITY = {
    "n_rings": 8, "tol": 1e-3, "precision": "float32",
    "source": "docs/results.md 'Fidelity: the cheapest model that serves' (period and "
              "max |a kappa| within 3 % of n_rings 16 at E_V 47); float32 pair sums: "
              "docs/validation.md (kappa_y within 1e-5 of its range over flapping)",
}

_FORMAT = 1  # layout of an entry file


@lru_cache(maxsize=1)
def model_version() -> str:
    """A short hash of the ``sim`` package's Python sources (the model's code version).

    Any edit of the simulator gives a new version and so new cache keys: a
    cached trajectory is never reused across model code it was not made with.
    """
    import sim

    h = hashlib.sha256()
    root = Path(sim.__file__).resolve().parent
    for p in sorted(root.glob("*.py")):
        h.update(p.name.encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


@dataclass(frozen=True)
class RunSettings:
    """One simulation of the library (validated at construction).

    Parameters
    ----------
    ev, ca : float
        Elasto-viscous and capillary numbers.
    n_rings : int
        Disk mesh rings.
    epsilon : float or None
        Stokeslet regularization (units of a); None: the simulator's default
        (0.4 of the mean edge), resolved to its value in the key.
    tol : float
        RKC tolerance (``rtol = atol``).
    precision : {"float32", "float64"}
        Arithmetic of the Stokeslet pair sums.
    t_end, save_every : float
        Run length and frame interval (strain units).
    perturbation : str
        Start (``"c-shape"``, ``"random"``, ``"flat"``), of size ``amplitude`` (units of a).
    seed : int
        Seed of a random start.
    kb_ratio : float
        Dihedral constant over K_B.
    dt : float
        First step of the adaptive integrator.
    """

    ev: float
    ca: float = 0.01
    n_rings: int = DEFAULT_FIDELITY["n_rings"]
    epsilon: float | None = None
    tol: float = DEFAULT_FIDELITY["tol"]
    precision: str = DEFAULT_FIDELITY["precision"]
    t_end: float = 200.0
    save_every: float = 0.25
    perturbation: str = "c-shape"
    amplitude: float = 0.1
    seed: int = 0
    kb_ratio: float = 1.09
    dt: float = 1e-3

    def __post_init__(self):
        for name in ("ev", "ca", "tol", "t_end", "save_every", "amplitude", "kb_ratio", "dt"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.number)):
                raise ValueError(f"{name} must be a number, got {v!r}")
            object.__setattr__(self, name, float(v))
        if self.epsilon is not None:
            object.__setattr__(self, "epsilon", float(self.epsilon))
        for name in ("n_rings", "seed"):
            v = getattr(self, name)
            if isinstance(v, bool) or int(v) != v:
                raise ValueError(f"{name} must be an integer, got {v!r}")
            object.__setattr__(self, name, int(v))
        self.sheet_params()
        self.sim_config()  # the simulator's own ranges and names

    def sheet_params(self):
        """The :class:`sim.params.SheetParams` of this run."""
        from sim.params import SheetParams

        return SheetParams(self.ev, self.ca, kb_ratio=self.kb_ratio)

    def sim_config(self):
        """The :class:`sim.params.SimConfig` of this run (RKC, explicit tolerance)."""
        from sim.params import SimConfig

        return SimConfig(n_rings=self.n_rings, t_end=self.t_end, dt=self.dt, integrator="rkc",
                         perturbation=self.perturbation, amplitude=self.amplitude,
                         seed=self.seed, save_every=self.save_every, epsilon=self.epsilon,
                         tol=self.tol, precision=self.precision)

    def canonical(self) -> dict:
        """Every setting that changes the trajectory, resolved (defaults made explicit)."""
        from sim.hydro import default_epsilon
        from sim.mesh import sheet_mesh

        cfg = self.sim_config()
        eps = self.epsilon if self.epsilon is not None else \
            float(default_epsilon(sheet_mesh("disk", self.n_rings)))
        d = asdict(self)
        d.update(epsilon=float(eps), integrator="rkc",
                 damping=float(cfg.damping),
                 shape="disk", triangulation="rings", free_surface=None,
                 model_version=model_version(), format=_FORMAT)
        if self.perturbation != "random":
            d["seed"] = 0  # only a random start uses it
        return d

    def key(self) -> str:
        """SHA-256 (hex) of :meth:`canonical` as canonical JSON."""
        return cache_key(self.canonical())


def cache_key(canonical: dict) -> str:
    """SHA-256 of ``json.dumps(canonical, sort_keys=True)`` with floats as ``repr``."""
    text = json.dumps(canonical, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass(frozen=True)
class Entry:
    """One finished simulation of the library.

    Attributes
    ----------
    settings : RunSettings
    key : str
    status : str
        ``"complete"`` or ``"blew-up: <cause>"``.
    t : (F,) ndarray
        Saved strains.
    points : (F, N, 3) float32 ndarray
        Node positions (units of a).
    triangles : (M, 3) int ndarray
    centre : int
        Index of the centre node.
    kappa_y : (F,) ndarray
        Centre curvature a kappa_y (the simulator's observable).
    normal_z, tilt : (F,) ndarray
        ``|n_z|`` and ``hypot(n_x, n_y)`` of the best-fit normal.
    wall_s : float
        Seconds the simulation took.
    """

    settings: RunSettings
    key: str
    status: str
    t: np.ndarray
    points: np.ndarray
    triangles: np.ndarray
    centre: int
    kappa_y: np.ndarray
    normal_z: np.ndarray
    tilt: np.ndarray
    wall_s: float

    @property
    def ok(self) -> bool:
        return self.status == "complete"


def run_entry(settings: RunSettings) -> dict:
    """Run one simulation in this process with one numba thread (picklable, top level).

    Returns the arrays of an :class:`Entry` as a dict (a blow-up is a status,
    with the frames saved before it).
    """
    import numba

    from sim.errors import SimulationBlowup
    from sim.mesh import sheet_mesh
    from sim.run import MemoryWriter, run_simulation

    prev = numba.get_num_threads()
    numba.set_num_threads(1)
    mesh = sheet_mesh("disk", settings.n_rings)
    w = MemoryWriter()
    t0 = time.perf_counter()
    try:
        run_simulation(settings.sheet_params(), settings.sim_config(), writer=w, mesh=mesh)
        status = "complete"
    except SimulationBlowup as exc:
        status = f"blew-up: {exc.cause}"
    finally:
        numba.set_num_threads(prev)
    t, pts, obs = w.arrays()
    centre = int(mesh.centre)
    return {"status": status, "t": t, "points": np.asarray(pts, dtype=np.float32),
            "triangles": np.asarray(mesh.triangles, dtype=np.int32), "centre": centre,
            "kappa_y": np.asarray(obs["kappa_y"], dtype=np.float64),
            "normal_z": np.abs(np.asarray(obs["normal_z"], dtype=np.float64)),
            "tilt": np.hypot(obs["normal_x"], obs["normal_y"]).astype(np.float64),
            "wall_s": time.perf_counter() - t0}


def default_root() -> Path:
    """``$SHEETLAB_LIBRARY``, else ``$XDG_CACHE_HOME/sheetlab/simlibrary`` (``~/.cache``)."""
    env = os.environ.get("SHEETLAB_LIBRARY")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "sheetlab" / "simlibrary"


class SimLibrary:
    """Content-addressed store of :class:`Entry` under ``root`` (created on first write)."""

    def __init__(self, root: str | os.PathLike | None = None):
        self.root = Path(root) if root is not None else default_root()
        if self.root.exists() and not self.root.is_dir():
            raise ValueError(f"library root {str(self.root)!r} is not a folder")

    def path(self, settings: RunSettings) -> Path:
        k = settings.key()
        return self.root / k[:2] / f"{k}.npz"

    def __contains__(self, settings: RunSettings) -> bool:
        return self.path(settings).is_file()

    def get(self, settings: RunSettings) -> Entry | None:
        """The cached entry, or None if it has not been computed (or cannot be read)."""
        p = self.path(settings)
        if not p.is_file():
            return None
        try:
            with np.load(p, allow_pickle=False) as z:
                meta = json.loads(str(z["meta"]))
                return Entry(settings=settings, key=meta["key"], status=meta["status"],
                             t=z["t"], points=z["points"], triangles=z["triangles"],
                             centre=int(meta["centre"]), kappa_y=z["kappa_y"],
                             normal_z=z["normal_z"], tilt=z["tilt"],
                             wall_s=float(meta["wall_s"]))
        except (OSError, ValueError, KeyError):  # a damaged file: computed again
            return None

    def put(self, settings: RunSettings, rec: dict) -> Path:
        """Store :func:`run_entry`'s result atomically."""
        from ._atomic import atomic_output

        p = self.path(settings)
        p.parent.mkdir(parents=True, exist_ok=True)
        meta = {"key": settings.key(), "settings": settings.canonical(), "status": rec["status"],
                "centre": int(rec["centre"]), "wall_s": float(rec["wall_s"])}
        buf = io.BytesIO()
        np.savez_compressed(buf, meta=np.array(json.dumps(meta, sort_keys=True)),
                            **{k: rec[k] for k in ("t", "points", "triangles", "kappa_y",
                                                   "normal_z", "tilt")})
        with atomic_output(p) as tmp:
            Path(tmp).write_bytes(buf.getvalue())
        return p

    def laser(self, entry: Entry, *, laser_angle_deg: float = 45.0, x0: float = 0.0,
              rim_margin: float = 0.03) -> tuple[np.ndarray, np.ndarray]:
        """:func:`laser_series` of an entry, cached beside it (keyed by the laser settings)."""
        tag = cache_key({"entry": entry.key, "laser_angle_deg": float(laser_angle_deg),
                         "x0": float(x0), "rim_margin": float(rim_margin)})[:16]
        p = self.root / entry.key[:2] / f"{entry.key}.laser-{tag}.npz"
        if p.is_file():
            try:
                with np.load(p, allow_pickle=False) as z:
                    return z["strain"], z["a_kappa"]
            except (OSError, ValueError, KeyError):
                pass
        x, k = laser_series(entry, laser_angle_deg=laser_angle_deg, x0=x0, rim_margin=rim_margin)
        from ._atomic import atomic_output

        buf = io.BytesIO()
        np.savez(buf, strain=x, a_kappa=k)
        try:
            p.parent.mkdir(parents=True, exist_ok=True)
            with atomic_output(p) as tmp:
                Path(tmp).write_bytes(buf.getvalue())
        except OSError:  # a read-only library: read again next time
            pass
        return x, k

    def missing(self, settings: Iterable[RunSettings]) -> list[RunSettings]:
        seen, out = set(), []
        for s in settings:
            k = s.key()
            if k not in seen and s not in self:
                seen.add(k)
                out.append(s)
        return out

    def ensure(self, settings: Sequence[RunSettings], *, executor: cf.Executor | None = None,
               max_workers: int = 1, progress: bool = False) -> list[Entry]:
        """Compute the entries not yet cached, then return all, in order.

        Parameters
        ----------
        settings : sequence of RunSettings
        executor : concurrent.futures.Executor, optional
            Where missing runs go; default :func:`sheetlab.sweep.local_pool`
            with ``max_workers`` processes (shut down at the end), or this
            process when ``max_workers == 1``.
        progress : bool
            One line per finished run on stderr.
        """
        settings = list(settings)
        todo = self.missing(settings)
        if todo:
            self._run(todo, executor=executor, max_workers=max_workers, progress=progress)
        out = []
        for s in settings:
            e = self.get(s)
            if e is None:
                raise RuntimeError(f"library entry for E_V {s.ev:g}, Ca {s.ca:g} was not written")
            out.append(e)
        return out

    def _run(self, todo, *, executor, max_workers, progress):
        def note(i, s, rec):
            if progress:
                print(f"library: {i}/{len(todo)} E_V {s.ev:g} Ca {s.ca:g} n_rings {s.n_rings} "
                      f"-> {rec['status']} ({rec['wall_s']:.0f} s)", file=sys.stderr, flush=True)

        if executor is None and max_workers <= 1:
            for i, s in enumerate(todo, 1):
                rec = run_entry(s)
                self.put(s, rec)
                note(i, s, rec)
            return
        from .sweep import local_pool

        own = executor is None
        ex = local_pool(max_workers) if own else executor
        try:
            futs = {ex.submit(run_entry, s): s for s in todo}
            for i, fut in enumerate(cf.as_completed(futs), 1):
                s = futs[fut]
                try:
                    rec = fut.result()
                except Exception as exc:  # a dead worker or a bug: the others go on
                    print(f"library: E_V {s.ev:g} Ca {s.ca:g} failed: {type(exc).__name__}: "
                          f"{exc}", file=sys.stderr, flush=True)
                    continue
                self.put(s, rec)
                note(i, s, rec)
        finally:
            if own:
                ex.shutdown(wait=True, cancel_futures=True)


def laser_series(entry: Entry, *, laser_angle_deg: float = 45.0, x0: float = 0.0,
                 rim_margin: float = 0.03) -> tuple[np.ndarray, np.ndarray]:
    """``(strain, a_kappa)`` of an entry read through the laser sheet and imaging's fit.

    Frames whose fit fails are dropped. See :func:`sheetlab.compare.laser_kappa`.
    """
    from sim.laser import LaserSheet

    from .compare import laser_kappa

    sheet = LaserSheet(laser_angle_deg, x0)
    tri = np.asarray(entry.triangles, dtype=np.int64)
    t, k = [], []
    for i in range(entry.t.size):
        xyz = np.asarray(entry.points[i], dtype=np.float64)
        if not np.isfinite(xyz).all():
            break
        c = (xyz[entry.centre, 0], xyz[entry.centre, 1])
        fit = laser_kappa(xyz, tri, sheet, centre_xy=c, rim_margin=rim_margin)
        if fit.ok and math.isfinite(fit.kappa_per_m):
            t.append(entry.t[i])
            k.append(fit.kappa_per_m)
    return np.asarray(t), np.asarray(k)


def settings_fields() -> tuple[str, ...]:
    return tuple(f.name for f in fields(RunSettings))
