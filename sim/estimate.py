"""What a run will cost, estimated before it starts: nodes, steps, frames, memory, disk.

:func:`estimate_run` needs only the :class:`~sim.params.SimConfig` (the node
count of a disk mesh is ``1 + 4 n (n + 1)``, so nothing is built), and
:func:`check_limits` refuses a run beyond :data:`DEFAULT_LIMITS` with a
:class:`~sim.errors.ResourceLimitError` that carries the estimate.
:func:`sim.run.run_simulation` checks before it builds anything; a caller that
wants the run anyway passes ``limits=None``.

The step count of a fixed-step integrator is exact up to rounding (each save
interval is cut into ``ceil(interval / dt)`` steps); an adaptive integrator's
is unknown (``None``). The memory is the state and work arrays of the model
and integrator (:data:`WORK_BYTES_PER_NODE`, calibrated with ``tracemalloc``)
plus the saved frames when they are kept in memory (``MemoryWriter``); the
disk is the trajectory file's uncompressed size (gzip makes it smaller).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from .errors import ResourceLimitError
from .observables import OBSERVABLES
from .params import SimConfig

__all__ = ["RunEstimate", "estimate_run", "check_limits", "enforce_limits", "disk_nodes",
           "DEFAULT_LIMITS",
           "WORK_BYTES_PER_NODE", "rhs_seconds"]

#: Right-hand-side evaluations per step of the fixed-step integrators.
RHS_PER_STEP = {"euler": 1, "heun": 2}

#: Peak bytes per node held by a run besides its saved frames (the model's
#: buffers, the mesh's geometry tables, the integrator's stages, the copies
#: kept for blow-up advice), calibrated with tracemalloc on disk meshes of
#: 4-12 rings: Euler 1490-1730, Heun 910-1540, RKC 1000-1540 (the
#: temporaries of a step and the geometry tables vary with N; a long run's
#: memory is dominated by its frames: tests/test_limits.py checks the
#: estimate within 10 % there).
WORK_BYTES_PER_NODE = {"euler": 1700, "heun": 1100, "rkc": 1300}

#: Bytes of one saved frame beyond its (N, 3) float64 positions: time +
#: observables, on disk (float64) and in a MemoryWriter (Python floats in
#: lists, 32 bytes each, plus the array's header).
_FRAME_EXTRA = 8 * (1 + len(OBSERVABLES))
_FRAME_EXTRA_MEMORY = 112 + 32 * (1 + len(OBSERVABLES))

#: Limits beyond which a run is refused (``limits=None`` lifts them all).
DEFAULT_LIMITS = {
    "memory_bytes": 8 * 2**30,     # 8 GiB
    "disk_bytes": 20 * 2**30,      # 20 GiB
    "n_frames": 1_000_000,
    "n_steps": 100_000_000,
    "pair_evaluations": 1e15,      # Stokeslet pairs summed, n_rhs * N**2 (days of CPU)
}


def disk_nodes(n_rings: int) -> int:
    """Nodes of :func:`sim.mesh.disk_mesh` with ``n_rings`` rings, ``1 + 4 n (n + 1)``."""
    n = int(n_rings)
    return 1 + 4 * n * (n + 1)


@dataclass(frozen=True)
class RunEstimate:
    """A run's cost, estimated before it starts.

    Attributes
    ----------
    n_nodes : int
    n_frames : int
        Saved frames, the initial one included.
    n_steps : int or None
        Time steps (``None``: adaptive, not known in advance).
    n_rhs : int or None
        Right-hand-side evaluations (``None`` where ``n_steps`` is).
    pair_evaluations : float or None
        Stokeslet pairs summed, ``n_rhs * N**2`` (``None`` where ``n_steps`` is).
    memory_bytes : int
        Peak memory of the run (frames included when kept in memory).
    disk_bytes : int
        Uncompressed size of the trajectory file.
    """

    n_nodes: int
    n_frames: int
    n_steps: int | None
    n_rhs: int | None
    pair_evaluations: float | None
    memory_bytes: int
    disk_bytes: int

    def text(self) -> str:
        """The estimate in one line."""
        steps = ("adaptive steps" if self.n_steps is None
                 else f"{self.n_steps:,} steps ({self.n_rhs:,} rhs evaluations)")
        return (f"{self.n_nodes:,} nodes, {steps}, {self.n_frames:,} frames, "
                f"memory {_size(self.memory_bytes)}, disk {_size(self.disk_bytes)}")

    def as_dict(self) -> dict:
        return asdict(self)


def _size(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if n < 1024 or unit == "TiB":
            return f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} TiB"  # pragma: no cover


def _fixed_steps(t_end: float, save_every: float, dt: float) -> int:
    """Steps of :func:`sim.run.run_simulation`'s loop: each save interval in ceil(len/dt)."""
    n_int = max(1, math.ceil(t_end / save_every - 1e-9))
    full = n_int - 1
    last = t_end - full * save_every
    per = lambda length: max(1, math.ceil(length / dt - 1e-9))
    return full * per(save_every) + per(last)


def estimate_run(config: SimConfig, *, n_nodes: int | None = None,
                 frames_in_memory: bool = False) -> RunEstimate:
    """Estimate the cost of ``config`` without building anything.

    Parameters
    ----------
    config : SimConfig
    n_nodes : int, optional
        Node count of a mesh other than ``disk_mesh(config.n_rings)``.
    frames_in_memory : bool
        The writer keeps every frame in memory (:class:`sim.run.MemoryWriter`).
    """
    n = disk_nodes(config.n_rings) if n_nodes is None else int(n_nodes)
    n_frames = 1 + max(1, math.ceil(config.t_end / config.save_every - 1e-9))
    if config.integrator in RHS_PER_STEP:
        n_steps = _fixed_steps(config.t_end, config.save_every, config.dt)
        n_rhs = n_steps * RHS_PER_STEP[config.integrator]
        pairs = float(n_rhs) * n * n * (2 if config.free_surface is not None else 1)
    else:
        n_steps = n_rhs = pairs = None
    frame = 24 * n + _FRAME_EXTRA
    work = WORK_BYTES_PER_NODE.get(config.integrator, max(WORK_BYTES_PER_NODE.values())) * n
    memory = work + (n_frames * (24 * n + _FRAME_EXTRA_MEMORY) if frames_in_memory else 0)
    disk = 64 * 1024 + 80 * n + n_frames * frame  # header + mesh + frames
    return RunEstimate(n_nodes=n, n_frames=n_frames, n_steps=n_steps, n_rhs=n_rhs,
                       pair_evaluations=pairs, memory_bytes=int(memory), disk_bytes=int(disk))


def check_limits(est: RunEstimate, limits: dict | None = None) -> RunEstimate:
    """Raise :class:`~sim.errors.ResourceLimitError` if ``est`` exceeds a limit.

    ``limits`` defaults to :data:`DEFAULT_LIMITS` (keys as there; a missing key
    is no limit). Returns ``est``.
    """
    limits = DEFAULT_LIMITS if limits is None else limits
    over = []
    for key, lim in limits.items():
        v = getattr(est, key)
        if v is not None and lim is not None and v > lim:
            shown = _size(lim) if key.endswith("_bytes") else f"{lim:,.0f}"
            over.append(f"{key.replace('_', ' ')} over the limit of {shown}")
    if over:
        raise ResourceLimitError(f"the run is too large ({'; '.join(over)}): {est.text()}", est)
    return est


def enforce_limits(config: SimConfig, limits: dict | None | str = "default", *,
                   n_nodes: int | None = None, frames_in_memory: bool = False) -> RunEstimate:
    """Estimate ``config`` (:func:`estimate_run`) and check it against ``limits``.

    The one resource check of a run, made by its outermost caller before
    anything is built; the layers it calls get ``limits=None``.

    Parameters
    ----------
    config : SimConfig
    limits : dict, "default" or None
        Limits as in :data:`DEFAULT_LIMITS` (``"default"``: those; ``None``:
        estimate only, no check).
    n_nodes, frames_in_memory
        As in :func:`estimate_run`.

    Returns
    -------
    RunEstimate

    Raises
    ------
    ResourceLimitError
        The estimate exceeds a limit.
    """
    est = estimate_run(config, n_nodes=n_nodes, frames_in_memory=frames_in_memory)
    if limits is not None:
        check_limits(est, DEFAULT_LIMITS if limits == "default" else limits)
    return est


def rhs_seconds(n_nodes: int, *, precision: str = "float64", calibration_rings: int = 6,
                repeats: int = 5) -> float:
    """Expected seconds of one right-hand side for ``n_nodes``, from a quick calibration.

    Times ``repeats`` evaluations on ``disk_mesh(calibration_rings)`` (best
    of them) and scales by ``(N / N_cal)**2``: the
    Stokeslet sum, quadratic in N, dominates beyond a few hundred nodes (for
    fewer it is an upper bound). Multiply by ``RunEstimate.n_rhs`` for a
    fixed-step run's time; threads, load and the free surface change it.
    """
    import time

    import numpy as np

    from .mesh import disk_mesh
    from .model import SheetModel
    from .params import SheetParams

    mesh = disk_mesh(calibration_rings)
    model = SheetModel(mesh, SheetParams(ev=20.0, ca=0.01), precision=precision)
    y = mesh.points.copy()
    out = np.empty_like(y)
    model.rhs(0.0, y, out)  # compile or load the kernels first
    best = math.inf
    for _ in range(max(1, int(repeats))):
        t0 = time.perf_counter()
        model.rhs(0.0, y, out)
        best = min(best, time.perf_counter() - t0)
    return best * (int(n_nodes) / mesh.n_nodes) ** 2
