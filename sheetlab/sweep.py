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
- default (``executor=None``): a local
  :class:`~concurrent.futures.ProcessPoolExecutor` with the ``"spawn"`` start
  method (numba's OpenMP/TBB threading layer is not fork-safe, so forked
  workers can deadlock once the parent has run a parallel kernel);
- a Dask cluster: any :class:`concurrent.futures.Executor` works, and Dask's
  ``distributed`` provides one (dask is *not* a dependency of sheetlab)::

      from dask.distributed import Client
      client = Client("tcp://scheduler:8786")      # or Client(n_workers=8)
      table = run_sweep(cases, executor=client.get_executor())

  The workers need sheetlab installed (same version) and should run one
  thread each (``dask worker --nthreads 1``): :func:`run_case` sets numba to
  one thread, so a worker's parallelism is its number of processes.

Each worker runs numba with one thread (:func:`run_case` sets
``numba.set_num_threads(1)`` and restores the previous count afterwards), so a
pool of ``n`` workers uses ``n`` cores, and a case's result does not depend on
where it ran: the same case gives bitwise-identical observables serially and
on any worker (tested). Randomness comes only from ``SweepCase.seed``.

A blow-up is a result, not an exception: its row has
``status = "blew-up: <cause>"`` and the observables of the frames saved before
it. An unexpected exception inside a worker (a bug, a killed process) also
becomes a row, with ``status = "error: <type>: <message>"``, so one bad case
does not lose a long sweep.
"""

from __future__ import annotations

import concurrent.futures as cf
import logging
import multiprocessing
import os
import sys
import time
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np
import pandas as pd

from ._atomic import atomic_output

log = logging.getLogger(__name__)

__all__ = ["SweepCase", "run_case", "run_sweep", "save_table", "tilt_growth", "CASE_FIELDS",
           "RECORD_FIELDS", "TILT_VISIBLE", "TILT_FIT_RANGE"]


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
                     "save_every"):
            object.__setattr__(self, name, getattr(config, name))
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
                         tol=self.tol)

    def as_dict(self) -> dict:
        return asdict(self)


#: columns of a sweep table that come from the case, in order
CASE_FIELDS = tuple(f.name for f in fields(SweepCase))

#: reduced-record columns after the case fields (integrator summary columns,
#: ``int_*``, follow these)
RECORD_FIELDS = (
    "status", "t_reached", "n_saves", "wall_s", "epsilon",
    "delta_z_final", "delta_z_max_late", "a_kappa_max_late", "a_kappa_y_final",
    "a_kappa_mean_late", "period", "period_err", "period_ok", "period_reason",
    "period_n_cycles", "normal_z_final", "normal_z_min_late", "tilt_max_late",
    "tilt_growth_rate", "t_tilt", "area_ratio_min", "area_ratio_max",
)

#: tilt (in-plane part of the best-fit normal, ``hypot(n_x, n_y)``) beyond which
#: the disk has visibly left the flow-gradient plane: ``t_tilt`` is when it first does
TILT_VISIBLE = 1e-2
#: tilt window for the growth-rate fit: above round-off, below nonlinear saturation
TILT_FIT_RANGE = (1e-12, 1e-3)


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


def _reduce(t: np.ndarray, obs: dict[str, np.ndarray]) -> dict:
    """Reduced observables of the saved frames (last half = ``t >= t_last / 2``)."""
    nan = float("nan")
    out = dict.fromkeys(RECORD_FIELDS[5:], nan)
    out.update(period_ok=False, period_reason="no frames saved")
    if t.size == 0:
        return out
    late = t >= t[-1] / 2
    ky = obs["kappa_y"]           # lengths in units of a: a*kappa_y = kappa_y
    dz = obs["delta_z"]
    nz = np.abs(obs["normal_z"])
    ar = obs["area_ratio"]
    tilt = np.hypot(obs["normal_x"], obs["normal_y"])
    out.update(
        delta_z_final=float(dz[-1]), delta_z_max_late=float(np.max(dz[late])),
        a_kappa_max_late=float(np.max(np.abs(ky[late]))), a_kappa_y_final=float(ky[-1]),
        a_kappa_mean_late=float(np.mean(ky[late])),
        normal_z_final=float(nz[-1]), normal_z_min_late=float(np.min(nz[late])),
        tilt_max_late=float(np.max(tilt[late])), tilt_growth_rate=tilt_growth(t, tilt),
        t_tilt=float(t[np.argmax(tilt > TILT_VISIBLE)]) if np.any(tilt > TILT_VISIBLE) else nan,
        area_ratio_min=float(np.min(ar)), area_ratio_max=float(np.max(ar)),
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


def run_case(case: SweepCase) -> dict:
    """Run one case and return its reduced record (picklable, top level).

    Sets ``numba.set_num_threads(1)`` for the run (restored afterwards), runs
    :func:`sim.run.run_simulation` with a :class:`~sim.run.MemoryWriter` and
    reduces the saved frames; the trajectory itself is dropped.

    Returns
    -------
    dict
        The case fields (:data:`CASE_FIELDS`), then :data:`RECORD_FIELDS`:

        - ``status``: ``"complete"`` or ``"blew-up: <cause>"``;
        - ``t_reached``: last strain reached (the blow-up strain if it blew up);
        - ``delta_z_final`` (Δz at the last saved frame, units of a) and
          ``delta_z_max_late`` (max over the last half of the saved frames);
        - ``a_kappa_max_late``: max |a κ_y| over the last half; ``a_kappa_y_final``,
          ``a_kappa_mean_late`` (mean a κ_y over the last half; a persistent C
          shape has a mean of the size of its max);
        - ``period``, ``period_err``, ``period_ok``, ``period_reason``,
          ``period_n_cycles``: :func:`sheetlab.periods.estimate_period` of κ_y
          over the last half (strain units);
        - ``normal_z_final``, ``normal_z_min_late``: |z component| of the best-fit
          normal (1 while the disk stays in the flow-gradient plane; it falls
          when the disk reorients);
        - ``tilt_max_late``: max ``hypot(n_x, n_y)`` of the best-fit normal over the
          last half; ``tilt_growth_rate``: :func:`tilt_growth` (1/strain, NaN when
          the tilt did not grow measurably); ``t_tilt``: first strain with tilt
          > :data:`TILT_VISIBLE` (NaN if never);
        - ``area_ratio_min``, ``area_ratio_max``: extremes of A/A0 over the run;
        - ``wall_s`` (wall-clock seconds of the integration), ``n_saves``,
          ``epsilon`` (the Stokeslet regularization used);
        - ``int_*``: the integrator's summary (``int_n_rhs`` right-hand sides,
          ``int_n_steps`` accepted steps, ...).
    """
    import numba

    from sim.run import MemoryWriter, SimulationBlowup, run_simulation

    prev_threads = numba.get_num_threads()
    numba.set_num_threads(1)
    writer = MemoryWriter()
    wall0 = time.perf_counter()
    try:
        res = run_simulation(case.sheet_params(), case.sim_config(), writer=writer)
    except SimulationBlowup as exc:
        status, t_reached, summary, eps = f"blew-up: {exc.cause}", exc.t, {}, float("nan")
    else:
        status, t_reached, summary, eps = "complete", res.t_end, res.integrator, res.epsilon
    finally:
        numba.set_num_threads(prev_threads)
    wall = time.perf_counter() - wall0
    t, _, obs = writer.arrays()
    rec = case.as_dict()
    rec.update(status=status, t_reached=float(t_reached), n_saves=int(t.size), wall_s=wall,
               epsilon=eps)
    rec.update(_reduce(t, obs))
    rec.update({f"int_{k}": v for k, v in summary.items()})
    return rec


def _error_record(case: SweepCase, exc: BaseException) -> dict:
    rec = case.as_dict()
    rec.update(status=f"error: {type(exc).__name__}: {exc}".splitlines()[0][:300])
    return rec


def save_table(table: pd.DataFrame, path: str | os.PathLike) -> Path:
    """Write *table* to CSV atomically (:mod:`sheetlab._atomic`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(path) as tmp:
        table.to_csv(tmp, index=False)
    return path


def run_sweep(cases: Iterable[SweepCase], *, executor: cf.Executor | None = None,
              max_workers: int | None = None, progress: bool = True,
              csv_path: str | os.PathLike | None = None) -> pd.DataFrame:
    """Run every case with :func:`run_case` and collect the reduced records.

    Parameters
    ----------
    cases : iterable of SweepCase
    executor : concurrent.futures.Executor, optional
        Where to run. ``None``: a local ``ProcessPoolExecutor`` with the
        ``"spawn"`` start method and ``max_workers`` processes, shut down at the
        end. Any other executor (e.g. ``dask.distributed.Client(...).get_executor()``)
        is used as given and left running.
    max_workers : int, optional
        Processes of the default pool (>= 1; default ``min(len(cases), os.cpu_count())``).
        Ignored when ``executor`` is given.
    progress : bool
        Show a tqdm bar on stderr (advances as cases finish, in any order).
    csv_path : path, optional
        Also write the table there as CSV, atomically (:func:`save_table`).

    Returns
    -------
    DataFrame
        One row per case, in the order of ``cases``: :data:`CASE_FIELDS`,
        :data:`RECORD_FIELDS`, then the ``int_*`` integrator columns.

    Raises
    ------
    ValueError
        A case that is not a :class:`SweepCase`, or ``max_workers < 1``.
    """
    from tqdm import tqdm

    cases = list(cases)
    for i, c in enumerate(cases):
        if not isinstance(c, SweepCase):
            raise ValueError(f"cases[{i}] is a {type(c).__name__}, not a SweepCase")
    if max_workers is not None and (int(max_workers) != max_workers or max_workers < 1):
        raise ValueError(f"max_workers must be an integer >= 1, got {max_workers!r}")
    records: list[dict | None] = [None] * len(cases)
    own = executor is None
    if cases and own:
        n = max_workers or min(len(cases), os.cpu_count() or 1)
        executor = cf.ProcessPoolExecutor(max_workers=int(n),
                                          mp_context=multiprocessing.get_context("spawn"))
    try:
        if cases:
            futures = {executor.submit(run_case, c): i for i, c in enumerate(cases)}
            with tqdm(total=len(cases), file=sys.stderr, disable=not progress,
                      desc="sweep", unit="case") as bar:
                for fut in cf.as_completed(futures):
                    i = futures[fut]
                    try:
                        records[i] = fut.result()
                    except Exception as exc:  # a bug or a dead worker: keep the sweep
                        log.warning("sweep case %d (%s) failed: %s", i, cases[i], exc)
                        records[i] = _error_record(cases[i], exc)
                    bar.update(1)
    finally:
        if own and executor is not None:
            executor.shutdown(wait=True, cancel_futures=True)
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

