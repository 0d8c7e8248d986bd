"""The unstable flapping branch (the paper's empty circles in Fig. 3a) by bisection on Δz0.

Below the unstable branch a C-shaped start ``z = dz0 * y**2`` decays; above it,
it grows into stable flapping. For one E_V, :func:`bisect_unstable` brackets the
threshold between a ``dz0_low`` that decays and a ``dz0_high`` that reaches
flapping and halves the bracket (geometrically) until
``dz0_high / dz0_low - 1 <= rel``.

A probe (:func:`probe`) runs the C start for at most ``t_probe`` strain units and
answers

- ``"flaps"`` once, over the last :data:`PROBE_WINDOW` strain units,
  ``max |a kappa_y|`` exceeds :data:`KAPPA_FLAP` and ``a kappa_y`` took both
  signs beyond ``KAPPA_FLAP / 2`` (flapping has ``|a kappa| ~ 0.8-1.1`` at
  E_V >= 14 and alternates in sign; a C start rolling with the disk keeps
  ``kappa_y >= 0``), and not before :data:`PROBE_T_MIN` strain units (the
  relaxation of a big C in a stiff sheet swings through both signs once);
- ``"decays"`` once the shape's deflection falls below ``dz0 / 20``, or when
  ``t_probe`` is reached without flapping (so a very slow growth counts as a
  decay: the threshold is for reaching flapping within ``t_probe``).
"""

from __future__ import annotations

import concurrent.futures as cf
import math
from dataclasses import dataclass, replace

import numpy as np

from .sweep import ReducingWriter, SweepCase

__all__ = ["KAPPA_FLAP", "PROBE_T_MIN", "PROBE_WINDOW", "UnstableBranch", "bisect_unstable",
           "probe", "unstable_branch"]

#: max |a kappa_y| over the last PROBE_WINDOW strain units above this: reached flapping
KAPPA_FLAP = 0.5
#: strain units over which a probe looks back for the flapping curvature
PROBE_WINDOW = 20.0
#: no probe is called "flaps" before this strain (a big C relaxing in a stiff
#: sheet swings through both signs once before it decays)
PROBE_T_MIN = 60.0


class _Decided(Exception):
    def __init__(self, outcome: str, t: float):
        super().__init__(outcome)
        self.outcome, self.t = outcome, t


class _ProbeWriter(ReducingWriter):
    def __init__(self, ref_points, dz0: float):
        super().__init__(ref_points)
        self.dz0 = dz0

    def save(self, t, points, obs):
        super().save(t, points, obs)
        tt = np.asarray(self.t)
        sel = tt >= t - PROBE_WINDOW
        ky = np.asarray(self.obs["kappa_y"])[sel]
        if t >= PROBE_T_MIN and np.max(np.abs(ky)) > KAPPA_FLAP \
                and ky.min() < -KAPPA_FLAP / 2 and ky.max() > KAPPA_FLAP / 2:
            raise _Decided("flaps", t)
        if self.deflection[-1] < self.dz0 / 20:
            raise _Decided("decays", t)


def probe(case: SweepCase, *, t_probe: float) -> tuple[str, float]:
    """Run a C-shape case for at most ``t_probe``; return ``(outcome, t_decided)``.

    Raises ValueError for a case that is not a C-shape start.
    """
    import numba

    from sim.run import SimulationBlowup, run_simulation

    if case.perturbation != "c-shape":
        raise ValueError(f"probe needs a c-shape case, got {case.perturbation!r}")
    case = replace(case, t_end=t_probe)
    prev = numba.get_num_threads()
    numba.set_num_threads(1)
    mesh = case.mesh()
    w = _ProbeWriter(mesh.points, case.amplitude)
    try:
        run_simulation(case.sheet_params(), case.sim_config(), writer=w, mesh=mesh)
    except _Decided as d:
        return d.outcome, d.t
    except SimulationBlowup as exc:
        return f"blew-up: {exc.cause}", exc.t
    finally:
        numba.set_num_threads(prev)
    return "decays", t_probe


@dataclass(frozen=True)
class UnstableBranch:
    """Result of one bisection (a row of docs/results/unstable_branch.csv).

    ``dz0_low`` decays, ``dz0_high`` flaps (units of a); NaN where the bracket
    did not hold, with ``note`` saying why. ``n_probes`` runs, ``wall_s`` seconds.
    """

    ev: float
    dz0_low: float
    dz0_high: float
    n_rings: int
    ca: float
    t_probe: float
    rel: float
    n_probes: int
    wall_s: float
    note: str = ""

    @property
    def dz0_mid(self) -> float:
        return math.sqrt(self.dz0_low * self.dz0_high)


def bisect_unstable(ev: float, *, lo: float = 0.005, hi: float = 0.3, rel: float = 0.1,
                    t_probe: float = 300.0, ca: float = 0.01, n_rings: int = 8,
                    tol: float = 1e-3, save_every: float = 0.25) -> UnstableBranch:
    """Bisect the C-shape amplitude between decay and flapping at one E_V.

    Parameters
    ----------
    ev, ca : float
        Sheet parameters.
    lo, hi : float
        Initial bracket of Δz0 (units of a); both ends are probed first.
    rel : float
        Stop when ``hi / lo - 1 <= rel`` (the issue's 10 %).
    t_probe : float
        Longest probe (strain units), see :func:`probe`.

    Returns
    -------
    UnstableBranch
        With NaN bounds and a note when ``hi`` decays (no flapping reached) or
        ``lo`` already flaps (the branch lies below ``lo``).
    """
    import time

    if not (0 < lo < hi) or not rel > 0:
        raise ValueError(f"need 0 < lo < hi and rel > 0, got lo={lo}, hi={hi}, rel={rel}")
    base = SweepCase(ev=ev, ca=ca, perturbation="c-shape", amplitude=hi, n_rings=n_rings,
                     t_end=t_probe, integrator="rkc", tol=tol, save_every=save_every)
    wall0 = time.perf_counter()
    n = 0

    def flaps(dz0: float) -> bool:
        nonlocal n
        n += 1
        outcome, _ = probe(replace(base, amplitude=dz0), t_probe=t_probe)
        return outcome == "flaps"

    def result(low, high, note=""):
        return UnstableBranch(ev=float(ev), dz0_low=low, dz0_high=high, n_rings=n_rings,
                              ca=ca, t_probe=t_probe, rel=rel, n_probes=n,
                              wall_s=time.perf_counter() - wall0, note=note)

    nan = float("nan")
    if not flaps(hi):
        return result(nan, nan, f"dz0 = {hi:g} does not reach flapping within {t_probe:g}")
    if flaps(lo):
        return result(nan, lo, f"dz0 = {lo:g} already flaps: the branch is below it")
    while hi / lo - 1 > rel:
        mid = math.sqrt(lo * hi)
        if flaps(mid):
            hi = mid
        else:
            lo = mid
    return result(lo, hi)


def _bisect_kw(kw: dict) -> UnstableBranch:
    return bisect_unstable(**kw)


def unstable_branch(evs, *, executor: cf.Executor | None = None, max_workers: int = 1,
                    **kw) -> list[UnstableBranch]:
    """:func:`bisect_unstable` for every E_V, one bisection per worker, in the order of *evs*."""
    jobs = [dict(ev=float(ev), **kw) for ev in evs]
    if executor is None:   # the project's pool: stopped at once on a signal or an error
        from imaging._pool import run_in_pool

        out: list = [None] * len(jobs)
        run_in_pool(_bisect_kw, [(j,) for j in jobs], jobs=max_workers,
                    on_result=out.__setitem__, opencv=False)
        return out
    futures = [executor.submit(_bisect_kw, j) for j in jobs]
    try:
        return [f.result() for f in futures]
    except BaseException:
        for f in futures:
            f.cancel()
        raise
