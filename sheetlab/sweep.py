"""Parameter sweeps: many independent simulations on a process pool or a Dask cluster.

A sweep is a list of frozen :class:`SweepCase` (one simulation each). The
top-level, picklable :func:`run_case` runs one case in whatever process it
lands in and returns a small *reduced record* (a flat ``dict`` of numbers and
short strings), not the trajectory, so thousands of 800-strain-unit runs can be
collected into one table. :func:`run_sweep` maps :func:`run_case` over the
cases with any :class:`concurrent.futures.Executor` and returns a
:class:`pandas.DataFrame`, one row per case, in case order.

Executors
---------
- default (``executor=None``): :func:`local_pool`, a
  :class:`~concurrent.futures.ProcessPoolExecutor` with the ``"spawn"`` start
  method (numba's OpenMP/TBB threading layer is not fork-safe, so forked
  workers can deadlock once the parent has run a parallel kernel) whose workers
  watch their parent and exit when it dies, even by SIGKILL;
- a Dask cluster, :func:`dask_executor` (``"local"``: a LocalCluster of
  one-thread worker processes; ``"tcp://HOST:PORT"``: a running scheduler whose
  workers run ``dask worker ... --nthreads 1``); dask is the optional ``dist``
  extra. Any other :class:`concurrent.futures.Executor` works too.

With ``csv_path`` the table is rewritten atomically after every finished case,
and ``resume=True`` keeps the finished rows of an existing table and runs only
the rest (:func:`run_sweep`).

Each worker runs numba with one thread (:func:`run_case` sets
``numba.set_num_threads(1)`` and restores the previous count afterwards), so a
pool of ``n`` workers uses ``n`` cores, and a case's result does not depend on
where it ran: the same case gives bitwise-identical observables serially and
on any worker (tested). Randomness comes only from ``SweepCase.seed``.

A blow-up is a result, not an exception: its row has
``status = "blew-up: <cause>"`` and the observables of the frames saved before
it. An unexpected exception inside a worker (a bug) also becomes a row, with
``status = "error: <type>: <message>"``, so one bad case does not lose a long
sweep; a worker process that dies (SIGKILL, the out-of-memory killer) fails its
own case only (``error: WorkerDied: its worker process was killed by SIGKILL
...``): the pool is rebuilt and the cases in flight with it run again. Told to
stop (Ctrl-C, SIGTERM), the default pool's workers are terminated at once and
the table keeps the rows finished so far.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import logging
import math
import multiprocessing
import os
import sys
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np
import pandas as pd

from ._atomic import atomic_output

log = logging.getLogger(__name__)

__all__ = ["SweepCase", "run_case", "run_sweep", "save_table", "tilt_growth", "local_pool",
           "MAX_CASES", "check_sweep_cost",
           "dask_executor", "ReducingWriter", "CASE_FIELDS", "RECORD_FIELDS", "TILT_VISIBLE",
           "TILT_FIT_RANGE", "FINAL_WINDOW", "SETTLE_CHECK", "FINISHED"]


@dataclass(frozen=True)
class SweepCase:
    """One simulation of a sweep (validated at construction).

    Parameters
    ----------
    ev : float
        Elasto-viscous number E_V (> 0).
    ca : float
        Capillary number Ca (> 0).
    perturbation : str
        ``"flat"``, ``"random"`` or ``"c-shape"`` (see :class:`sim.params.SimConfig`).
    amplitude : float
        Perturbation size in units of *a* (>= 0).
    seed : int
        Seed of the random perturbation (>= 0; recorded in the row).
    n_rings : int
        Disk mesh rings (>= 2).
    t_end : float
        Strain units to run (> 0).
    integrator : str
        ``"euler"``, ``"heun"`` or ``"rkc"``.
    tol : float or None
        Error tolerance of an adaptive integrator (``rtol = atol = tol``);
        ``None`` for fixed steps.
    dt : float
        Time step (fixed-step) or first step (adaptive), strain units (> 0).
    save_every : float
        Strain units between saved frames (> 0); the reductions use these frames.
    kb_ratio : float
        Dihedral constant over bending stiffness (the paper's 1.09).
    precision : {"float64", "float32"}
        Arithmetic of the Stokeslet sum (:class:`sim.params.SimConfig`).
    free_surface : float or None
        Height (units of a) of a flat free surface above the sheet (image Stokeslets);
        ``None`` for free space.
    shape : {"disk", "rectangle"}
        The sheet (:class:`sim.params.SimConfig`); a rectangle of length 2a and width
        ``2a / aspect_ratio``, in the flow-gradient plane.
    aspect_ratio : float
        Length over width of a rectangle (>= 1; ignored for the disk).
    fidelity : str
        How the mesh, tolerance and precision were chosen: empty when given
        directly, else the record of :meth:`sheetlab.fidelity.FidelityChoice.record`
        (quantity, accuracy, error shown, evidence).
    early_stop : bool
        End the run once its regime is settled (:func:`sheetlab.regimes.settled`,
        checked every :data:`SETTLE_CHECK` strain units); the row's ``stop_reason``
        then says when and as what, and ``t_reached < t_end``.

    Raises
    ------
    ValueError
        Any parameter out of range, or an unknown integrator or perturbation.
    """

    ev: float
    ca: float = 0.01
    perturbation: str = "c-shape"
    amplitude: float = 0.1
    seed: int = 0
    n_rings: int = 8
    t_end: float = 60.0
    integrator: str = "rkc"
    tol: float | None = 1e-3
    dt: float = 1e-3
    save_every: float = 0.5
    kb_ratio: float = 1.09
    precision: str = "float64"
    early_stop: bool = False
    free_surface: float | None = None
    shape: str = "disk"
    aspect_ratio: float = 2.0
    fidelity: str = ""

    def __post_init__(self):
        from sim.integrators import INTEGRATORS

        if self.integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {', '.join(INTEGRATORS)}, "
                             f"got {self.integrator!r}")
        params = self.sheet_params()      # validates ev, ca, kb_ratio
        config = self.sim_config()        # validates the rest
        for name in ("ev", "ca", "kb_ratio"):
            object.__setattr__(self, name, getattr(params, name))
        for name in ("perturbation", "amplitude", "seed", "n_rings", "t_end", "tol", "dt",
                     "save_every", "free_surface", "shape", "aspect_ratio"):
            object.__setattr__(self, name, getattr(config, name))
        if not isinstance(self.early_stop, (bool, np.bool_)):
            raise ValueError(f"early_stop must be true or false, got {self.early_stop!r}")
        object.__setattr__(self, "early_stop", bool(self.early_stop))
        object.__setattr__(self, "precision", config.precision)
        if self.fidelity is None:       # an empty cell of a resumed table
            object.__setattr__(self, "fidelity", "")
        if not isinstance(self.fidelity, str):
            raise ValueError(f"fidelity must be a string, got {self.fidelity!r}")
        if config.save_every > config.t_end:
            raise ValueError(f"save_every ({self.save_every:g}) must not exceed t_end "
                             f"({self.t_end:g})")

    def sheet_params(self):
        """The :class:`sim.params.SheetParams` of this case."""
        from sim.params import SheetParams

        return SheetParams(self.ev, self.ca, kb_ratio=self.kb_ratio)

    def sim_config(self):
        """The :class:`sim.params.SimConfig` of this case."""
        from sim.params import SimConfig

        return SimConfig(n_rings=self.n_rings, t_end=self.t_end, dt=self.dt,
                         integrator=self.integrator, perturbation=self.perturbation,
                         amplitude=self.amplitude, seed=self.seed, save_every=self.save_every,
                         tol=self.tol, precision=self.precision,
                         free_surface=self.free_surface, shape=self.shape,
                         aspect_ratio=self.aspect_ratio)

    def mesh(self):
        """The reference mesh of this case (:func:`sim.mesh.sheet_mesh`)."""
        from sim.mesh import sheet_mesh

        return sheet_mesh(self.shape, self.n_rings, self.aspect_ratio)

    def as_dict(self) -> dict:
        return asdict(self)


#: columns of a sweep table that come from the case, in order
CASE_FIELDS = tuple(f.name for f in fields(SweepCase))

#: case fields added after tables were first written: a table without them is
#: resumed with their defaults
_LATER_CASE_FIELDS = ("free_surface", "shape", "aspect_ratio", "fidelity")

#: reduced-record columns after the case fields (integrator summary columns,
#: ``int_*``, follow these)
RECORD_FIELDS = (
    "status", "regime", "regime_reason", "stop_reason", "t_reached", "n_saves", "wall_s",
    "epsilon", "delta_z", "deflection", "kappa_max", "delta_z_final", "delta_z_max_late",
    "a_kappa_max_late", "a_kappa_y_final", "a_kappa_mean_late", "period", "period_err",
    "period_ok", "period_reason", "period_n_cycles", "normal_x_final", "normal_y_final",
    "normal_z_final", "normal_z_min_late", "tilt_max_late", "tilt_growth_rate", "t_tilt",
    "odd_fraction_late", "gaussian_curvature_min_late", "area_ratio_min", "area_ratio_max",
    "marker_period",
)

#: tilt (in-plane part of the best-fit normal, ``hypot(n_x, n_y)``) beyond which
#: the disk has visibly left the flow-gradient plane: ``t_tilt`` is when it first does
TILT_VISIBLE = 1e-2
#: tilt window for the growth-rate fit: above round-off, below nonlinear saturation
TILT_FIT_RANGE = (1e-12, 1e-3)
#: ``delta_z`` and ``kappa_max`` are maxima over the final window of this many
#: strain units (about two flapping periods): the paper's late-time Δz
FINAL_WINDOW = 30.0
#: strain units between two :func:`sheetlab.regimes.settled` checks of an
#: ``early_stop`` case
SETTLE_CHECK = 50.0
#: statuses of finished rows (a resumed sweep skips them; errors are redone)
FINISHED = ("complete", "blew-up")
#: Most cases one sweep takes (a spec or flags past it are refused, counted first).
MAX_CASES = 100_000


def check_sweep_cost(cases: Sequence[SweepCase], limits: dict | None | str = "default") -> dict:
    """Estimate a sweep before it starts; refuse it past a limit with the figure.

    Each case is checked by :func:`sim.estimate.check_limits` (its own steps,
    memory, disk), and the sweep's total of Stokeslet pair evaluations of the
    fixed-step cases, and of strain units times N**2 of all cases, against the
    same per-run limit times :data:`MAX_CASES` / 100. Returns ``{"cases",
    "strain_pairs"}`` (the figure a caller may print).

    Raises
    ------
    sim.errors.ResourceLimitError
        More than :data:`MAX_CASES` cases, a case past a run's limits, or a total
        past the sweep's.
    """
    from sim.errors import ResourceLimitError
    from sim.estimate import DEFAULT_LIMITS, check_limits, disk_nodes, estimate_run

    if len(cases) > MAX_CASES:
        raise ResourceLimitError(f"{len(cases):,} cases (limit {MAX_CASES:,})")
    lim = DEFAULT_LIMITS if limits == "default" else limits
    total = 0.0
    seen = {}
    for c in cases:
        key = (c.n_rings, c.t_end, c.integrator, c.dt, c.save_every, c.free_surface)
        if key not in seen and lim is not None:
            try:
                seen[key] = check_limits(estimate_run(c.sim_config()), lim)
            except ResourceLimitError as exc:
                raise ResourceLimitError(f"case E_V = {c.ev:g}: {exc}", exc.estimate) from None
        total += c.t_end * float(disk_nodes(c.n_rings)) ** 2
    cap = None if lim is None else lim.get("pair_evaluations")
    if cap is not None and total > cap * MAX_CASES / 100:
        raise ResourceLimitError(f"the sweep's {len(cases):,} cases add up to {total:.3g} "
                                 f"strain-unit node pairs (limit {cap * MAX_CASES / 100:.3g})")
    return {"cases": len(cases), "strain_pairs": total}


def tilt_growth(t: np.ndarray, tilt: np.ndarray) -> float:
    """Exponential growth rate (1/strain) of a small tilt, or NaN if it did not grow.

    A symmetric start (flat or C-shaped disk in the flow-gradient plane) has a
    tilt of round-off size; an unstable tilt mode amplifies it by
    ``exp(sigma t)``. ``sigma`` is the least-squares slope of ``log(tilt)``
    against ``t`` over the samples with tilt in :data:`TILT_FIT_RANGE` up to the
    first one that leaves it from above, provided the fitted samples span at
    least two decades (else NaN: no measurable growth).
    """
    lo, hi = TILT_FIT_RANGE
    above = np.flatnonzero(tilt > hi)
    stop = above[0] if above.size else tilt.size
    sel = np.zeros(tilt.size, bool)
    sel[:stop] = (tilt[:stop] > lo)
    if sel.sum() < 10 or tilt[sel].max() / tilt[sel].min() < 100:
        return float("nan")
    return float(np.polyfit(t[sel], np.log(tilt[sel]), 1)[0])


def _marker_period(t: np.ndarray, mx: np.ndarray, my: np.ndarray) -> float:
    """Rotation period of the marked rim node about the disk's axis (late half), or NaN."""
    late = t >= t[-1] / 2
    if late.sum() < 4:
        return float("nan")
    phi = np.unwrap(np.arctan2(my[late], mx[late]))
    turns = abs(phi[-1] - phi[0]) / (2 * np.pi)
    if turns < 1:
        return float("nan")
    return float((t[late][-1] - t[late][0]) / turns)


def _reduce(t: np.ndarray, obs: dict[str, np.ndarray], odd: np.ndarray | None = None,
            deflection: np.ndarray | None = None) -> dict:
    """Reduced observables of the saved frames (last half = ``t >= t_last / 2``)."""
    nan = float("nan")
    out = dict.fromkeys(RECORD_FIELDS[8:], nan)
    out.update(period_ok=False, period_reason="no frames saved")
    if t.size == 0:
        return out
    late = t >= t[-1] / 2
    final = t >= t[-1] - FINAL_WINDOW
    ky = obs["kappa_y"]           # lengths in units of a: a*kappa_y = kappa_y
    dz = obs["delta_z"]
    nz = np.abs(obs["normal_z"])
    ar = obs["area_ratio"]
    tilt = np.hypot(obs["normal_x"], obs["normal_y"])
    odd = np.full(t.size, nan) if odd is None else np.asarray(odd, dtype=float)
    odd_late = odd[late][np.isfinite(odd[late])]
    dw = np.full(t.size, nan) if deflection is None else np.asarray(deflection, dtype=float)
    out.update(
        delta_z=float(np.max(dz[final])), deflection=float(np.max(dw[final])),
        kappa_max=float(np.max(np.abs(ky[final]))),
        delta_z_final=float(dz[-1]), delta_z_max_late=float(np.max(dz[late])),
        a_kappa_max_late=float(np.max(np.abs(ky[late]))), a_kappa_y_final=float(ky[-1]),
        a_kappa_mean_late=float(np.mean(ky[late])),
        normal_x_final=float(obs["normal_x"][-1]), normal_y_final=float(obs["normal_y"][-1]),
        normal_z_final=float(nz[-1]), normal_z_min_late=float(np.min(nz[late])),
        tilt_max_late=float(np.max(tilt[late])), tilt_growth_rate=tilt_growth(t, tilt),
        t_tilt=float(t[np.argmax(tilt > TILT_VISIBLE)]) if np.any(tilt > TILT_VISIBLE) else nan,
        odd_fraction_late=float(np.median(odd_late)) if odd_late.size else nan,
        gaussian_curvature_min_late=float(np.min(obs["gaussian_curvature"][late])),
        area_ratio_min=float(np.min(ar)), area_ratio_max=float(np.max(ar)),
        marker_period=_marker_period(t, obs["marker_x"], obs["marker_y"]),
    )
    from .periods import estimate_period

    try:
        est = estimate_period(t[late], ky[late])
    except ValueError as exc:      # too few samples for the estimator
        out.update(period_ok=False, period_reason=f"no estimate ({exc})")
    else:
        out.update(period=float(est.period), period_err=float(est.period_err),
                   period_ok=bool(est.ok), period_reason=est.reason or "",
                   period_n_cycles=float(est.n_cycles))
    return out


class _Settled(Exception):
    """Raised by :class:`ReducingWriter` to end a run whose regime is settled."""

    def __init__(self, regime: str, t: float):
        super().__init__(regime)
        self.regime, self.t = regime, float(t)


class ReducingWriter:
    """Keeps the observables and the odd fraction of every frame (not the points).

    With ``early_stop``, every ``check_every`` strain units it asks
    :func:`sheetlab.regimes.settled` and ends the run (raises ``_Settled``,
    which :func:`run_case` catches) once the regime is settled.
    """

    def __init__(self, ref_points: np.ndarray, *, early_stop: bool = False,
                 check_every: float = SETTLE_CHECK, t_end: float = np.inf):
        from sim.observables import OBSERVABLES

        from .regimes import AngularBasis

        self._basis = AngularBasis(ref_points)
        self.t: list[float] = []
        self.obs: dict[str, list] = {k: [] for k in OBSERVABLES}
        self.odd: list[float] = []
        self.deflection: list[float] = []
        self.early_stop, self.check_every = early_stop, check_every
        self._next_check = check_every
        self.t_end = t_end

    def save(self, t, points, obs):
        self.t.append(float(t))
        for k, v in obs.items():
            self.obs[k].append(v)
        ok = np.isfinite(points).all()
        self.odd.append(self._basis.odd_fraction(points) if ok else float("nan"))
        self.deflection.append(self._basis.last_deflection if ok else float("nan"))
        if self.early_stop and t >= self._next_check - 1e-9:
            self._next_check += self.check_every
            from .regimes import settled

            t_, obs_, odd_, dw_ = self.arrays()
            regime = settled(t_, obs_, odd_, dw_, t_end=self.t_end)
            if regime is not None:
                raise _Settled(regime, t)

    def arrays(self) -> tuple[np.ndarray, dict[str, np.ndarray], np.ndarray, np.ndarray]:
        """``t`` (F,), observables {name: (F,)}, odd fraction (F,), deflection (F,)."""
        return (np.asarray(self.t), {k: np.asarray(v) for k, v in self.obs.items()},
                np.asarray(self.odd), np.asarray(self.deflection))


def run_case(case: SweepCase) -> dict:
    """Run one case and return its reduced record (picklable, top level).

    Sets ``numba.set_num_threads(1)`` for the run (restored afterwards), runs
    :func:`sim.run.run_simulation` with a :class:`ReducingWriter` and
    reduces the saved frames; the trajectory itself is dropped.

    Returns
    -------
    dict
        The case fields (:data:`CASE_FIELDS`), then :data:`RECORD_FIELDS`:

        - ``status``: ``"complete"`` or ``"blew-up: <cause>"``;
        - ``regime``, ``regime_reason``: :func:`sheetlab.regimes.classify` of the row,
          or, for an early-stopped run, the regime it was settled as (the reason is
          then the ``stop_reason``);
        - ``stop_reason``: empty, or ``"settled (<regime>) at t = <t>"`` when an
          ``early_stop`` case ended before ``t_end``;
        - ``t_reached``: last strain reached (the blow-up strain if it blew up);
        - ``delta_z`` and ``kappa_max``: max Δz (units of a) and max |a κ_y| over
          the final :data:`FINAL_WINDOW` strain units (the paper's late Δz);
        - ``deflection``: max over the same window of the shape's own extent,
          ``ptp`` of the nodes' distances from their best-fit plane (Δz minus
          the rigid tilt's share);
        - ``delta_z_final`` (Δz at the last saved frame) and
          ``delta_z_max_late`` (max over the last half of the saved frames);
        - ``a_kappa_max_late``: max |a κ_y| over the last half; ``a_kappa_y_final``,
          ``a_kappa_mean_late`` (mean a κ_y over the last half; a persistent C
          shape has a mean of the size of its max);
        - ``period``, ``period_err``, ``period_ok``, ``period_reason``,
          ``period_n_cycles``: :func:`sheetlab.periods.estimate_period` of κ_y
          over the last half (strain units);
        - ``normal_{x,y,z}_final``: best-fit normal at the last frame (``normal_z_final``
          is ``|n_z|``: 1 while the disk stays in the flow-gradient plane);
          ``normal_z_min_late``: min |n_z| over the last half;
        - ``tilt_max_late``: max ``hypot(n_x, n_y)`` of the best-fit normal over the
          last half; ``tilt_growth_rate``: :func:`tilt_growth` (1/strain, NaN when
          the tilt did not grow measurably); ``t_tilt``: first strain with tilt
          > :data:`TILT_VISIBLE` (NaN if never);
        - ``odd_fraction_late``: median over the last half of
          :meth:`sheetlab.regimes.AngularBasis.odd_fraction` (0 for a C, 1 for an S);
        - ``gaussian_curvature_min_late``: min centre Gaussian curvature (1/a²);
        - ``area_ratio_min``, ``area_ratio_max``: extremes of A/A0 over the run;
        - ``marker_period``: rotation period of the marked rim node (last half);
        - ``wall_s`` (wall-clock seconds of the integration), ``n_saves``,
          ``epsilon`` (the Stokeslet regularization used);
        - ``int_*``: the integrator's summary (``int_n_rhs`` right-hand sides,
          ``int_n_steps`` accepted steps, ...), absent for early-stopped runs.
    """
    import numba

    from sim.run import SimulationBlowup, run_simulation

    from .regimes import Regime, classify

    prev_threads = numba.get_num_threads()
    numba.set_num_threads(1)
    mesh = case.mesh()
    writer = ReducingWriter(mesh.points, early_stop=case.early_stop, t_end=case.t_end,
                            check_every=SETTLE_CHECK)
    wall0 = time.perf_counter()
    stop = ""
    try:
        res = run_simulation(case.sheet_params(), case.sim_config(), writer=writer, mesh=mesh)
    except SimulationBlowup as exc:
        status, t_reached, summary, eps = f"blew-up: {exc.cause}", exc.t, {}, float("nan")
    except _Settled as exc:
        from sim import default_epsilon

        status, t_reached, summary = "complete", exc.t, {}
        eps = float(default_epsilon(mesh)) if case.sim_config().epsilon is None \
            else case.sim_config().epsilon
        stop = f"settled ({exc.regime}) at t = {exc.t:g}"
    else:
        status, t_reached, summary, eps = "complete", res.t_end, res.integrator, res.epsilon
    finally:
        numba.set_num_threads(prev_threads)
    wall = time.perf_counter() - wall0
    t, obs, odd, dw = writer.arrays()
    rec = case.as_dict()
    rec.update(status=status, stop_reason=stop, t_reached=float(t_reached), n_saves=int(t.size),
               wall_s=wall, epsilon=eps)
    rec.update(_reduce(t, obs, odd, dw))
    verdict = classify(rec)
    if stop:    # the settle test judged the final 200 units; the last half may hold transients
        verdict = Regime(stop.split("(", 1)[1].split(")", 1)[0], stop)
    rec.update(regime=verdict.regime, regime_reason=verdict.reason)
    rec.update({f"int_{k}": v for k, v in summary.items()})
    return rec


def _error_record(case: SweepCase, exc: BaseException) -> dict:
    rec = case.as_dict()
    status = f"error: {type(exc).__name__}: {exc}".splitlines()[0][:300]
    rec.update(status=status, regime="failed", regime_reason=status, stop_reason="",
               period_ok=False)
    return rec


def save_table(table: pd.DataFrame, path: str | os.PathLike) -> Path:
    """Write *table* to CSV atomically (:mod:`sheetlab._atomic`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(path) as tmp:
        table.to_csv(tmp, index=False)
    return path


def local_pool(max_workers: int) -> cf.ProcessPoolExecutor:
    """A spawn-started process pool whose workers die with the calling process.

    Its workers start as those of :func:`imaging._pool.run_in_pool` (the project's
    one pool: one numba thread, a parent watchdog); :func:`run_sweep` runs its own
    pool through that function, which also survives a worker's death.
    """
    from imaging._pool import _check_jobs, worker_init

    return cf.ProcessPoolExecutor(max_workers=_check_jobs(max_workers),
                                  mp_context=multiprocessing.get_context("spawn"),
                                  initializer=worker_init, initargs=(os.getpid(), False))


@contextlib.contextmanager
def dask_executor(scheduler: str, *, n_workers: int | None = None):
    """A Dask executor for :func:`run_sweep` (needs the ``dist`` extra, ``dask[distributed]``).

    Parameters
    ----------
    scheduler : str
        ``"local"``: start a :class:`distributed.LocalCluster` with ``n_workers``
        processes of one thread each (closed on exit); otherwise the address of a
        running scheduler, ``"tcp://HOST:PORT"`` (its workers should run
        ``dask worker ... --nthreads 1``; they are left running).
    n_workers : int, optional
        Workers of the local cluster (default: ``os.cpu_count()``).

    Raises
    ------
    ImportError
        dask.distributed is not installed.
    ValueError
        A scheduler that is neither ``"local"`` nor a ``tcp://`` (or ``tls://``) address.
    """
    if scheduler != "local" and not scheduler.startswith(("tcp://", "tls://", "inproc://")):
        raise ValueError(f"scheduler must be 'local' or an address like tcp://HOST:PORT, "
                         f"got {scheduler!r}")
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ImportError("Dask scheduling needs dask.distributed: pip install "
                          "'sheetlab[dist]' (or 'dask[distributed]')") from None
    cluster = None
    if scheduler == "local":
        cluster = LocalCluster(n_workers=int(n_workers or os.cpu_count() or 1),
                               threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster)
    else:
        client = Client(scheduler)
    try:
        yield client.get_executor()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _case_from_row(row: Mapping) -> SweepCase | None:
    """The case a table row was run for (None if the row is not a valid case)."""
    kw = {}
    for f in fields(SweepCase):
        if f.name not in row:
            if f.name in _LATER_CASE_FIELDS:  # a table from before the field: its default
                continue
            return None
        v = row[f.name]
        if isinstance(v, float) and math.isnan(v):
            v = None
        elif isinstance(v, np.generic):
            v = v.item()
        if f.name == "early_stop" and isinstance(v, str):
            v = v.strip().lower() == "true"
        kw[f.name] = v
    try:
        return SweepCase(**kw)
    except (ValueError, TypeError):
        return None


def _finished_rows(path: Path, cases: Sequence[SweepCase]) -> dict[int, dict]:
    """Rows of an existing table that finished (complete or blew up), by case index."""
    try:
        old = pd.read_csv(path, keep_default_na=True)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise ValueError(f"cannot resume from {str(path)!r}: {exc}") from None
    missing = [c for c in ("status", *CASE_FIELDS)
               if c not in old.columns and c not in _LATER_CASE_FIELDS]
    if missing:
        raise ValueError(f"cannot resume from {str(path)!r}: not a sweep table (no "
                         f"{', '.join(missing)} column)")
    index = {c: i for i, c in enumerate(cases)}
    done: dict[int, dict] = {}
    for row in old.to_dict("records"):
        case = _case_from_row(row)
        if case is None or case not in index:
            continue
        if str(row["status"]).startswith(FINISHED):
            done[index[case]] = {k: v for k, v in row.items()
                                 if not (isinstance(v, float) and math.isnan(v))}
    return done


def run_sweep(cases: Iterable[SweepCase], *, executor: cf.Executor | None = None,
              max_workers: int | None = None, progress: bool = True,
              csv_path: str | os.PathLike | None = None, resume: bool = False) -> pd.DataFrame:
    """Run every case with :func:`run_case` and collect the reduced records.

    Parameters
    ----------
    cases : iterable of SweepCase
    executor : concurrent.futures.Executor, optional
        Where to run. ``None``: :func:`local_pool` (spawn start method, workers
        that exit when this process dies) with ``max_workers`` processes, shut
        down at the end. Any other executor (e.g. from :func:`dask_executor`) is
        used as given and left running.
    max_workers : int, optional
        Processes of the default pool (>= 1; default ``min(len(cases), os.cpu_count())``).
        Ignored when ``executor`` is given.
    progress : bool
        Show a tqdm bar on stderr (advances as cases finish, in any order).
    csv_path : path, optional
        Write the table there as CSV, atomically (:func:`save_table`), after
        *every* finished case (rows in case order, finished ones only), so a
        killed sweep leaves a valid table of the cases done so far.
    resume : bool
        With ``csv_path`` an existing table: keep its finished rows (status
        complete or blew-up) for the cases still asked for, and run only the
        others (missing rows and ``error`` rows). The resumed table equals an
        uninterrupted one (tested).

    Returns
    -------
    DataFrame
        One row per case, in the order of ``cases``: :data:`CASE_FIELDS`,
        :data:`RECORD_FIELDS`, then the ``int_*`` integrator columns.

    Raises
    ------
    ValueError
        A case that is not a :class:`SweepCase`, ``max_workers < 1``, or a
        ``csv_path`` to resume from that is not a sweep table.
    """
    from tqdm import tqdm

    cases = list(cases)
    for i, c in enumerate(cases):
        if not isinstance(c, SweepCase):
            raise ValueError(f"cases[{i}] is a {type(c).__name__}, not a SweepCase")
    if max_workers is not None and (int(max_workers) != max_workers or max_workers < 1):
        raise ValueError(f"max_workers must be an integer >= 1, got {max_workers!r}")
    records: list[dict | None] = [None] * len(cases)
    if resume and csv_path is not None and Path(csv_path).exists():
        for i, rec in _finished_rows(Path(csv_path), cases).items():
            records[i] = rec
    todo = [i for i, r in enumerate(records) if r is None]
    bar = tqdm(total=len(cases), initial=len(cases) - len(todo), file=sys.stderr,
               disable=not progress or not todo, desc="sweep", unit="case")

    def done(k: int, rec: dict) -> None:
        records[todo[k]] = rec
        if csv_path is not None:
            save_table(_to_frame(records), csv_path)
        bar.update(1)

    def failed(k: int, exc: BaseException) -> None:  # a bug or a dead worker: keep the sweep
        i = todo[k]
        log.warning("sweep case %d (%s) failed: %s", i, cases[i], exc)
        done(k, _error_record(cases[i], exc))

    try:
        if todo and executor is None:   # the project's pool: stops at once, survives a death
            from imaging._pool import run_in_pool

            n = max_workers or min(len(todo), os.cpu_count() or 1)
            run_in_pool(run_case, [(cases[i],) for i in todo], jobs=n, on_result=done,
                        on_error=failed, opencv=False)
        elif todo:
            futures = {executor.submit(run_case, cases[i]): k for k, i in enumerate(todo)}
            try:
                for fut in cf.as_completed(futures):
                    try:
                        rec = fut.result()
                    except Exception as exc:
                        failed(futures[fut], exc)
                    else:
                        done(futures[fut], rec)
            except BaseException:       # a signal: what is queued is not waited for
                for fut in futures:
                    fut.cancel()
                raise
    finally:
        bar.close()
    table = _to_frame(records)
    if csv_path is not None:
        save_table(table, csv_path)
    return table


def _to_frame(records: Sequence[dict | None]) -> pd.DataFrame:
    """Records -> DataFrame with the case and record columns first, ``int_*`` after."""
    recs = [r for r in records if r is not None]
    extra = sorted({k for r in recs for k in r} - set(CASE_FIELDS) - set(RECORD_FIELDS))
    cols = list(CASE_FIELDS) + list(RECORD_FIELDS) + extra
    return pd.DataFrame.from_records(recs, columns=cols)
