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

Probe independence (:func:`probe_independence`, any system; :func:`unstable_branch_probes`,
the sheet): a threshold bracketed with probes of several lengths (300, 600, 1200)
is a *branch* when the brackets of the longest probes share a point (one amplitude
separates decay from growth however much longer the probe), and the *probe's*
when they do not: a slow
growth (rate sigma > 0) from a flat state that is itself unstable puts the
amplitude needed to reach flapping within ``t_probe`` at ``~ exp(-sigma t_probe)``,
so the bracket moves with the probe by ``d ln dz0 / d t_probe = -sigma`` (the
``drift`` reported); a slow decay that lets long probes decide "decays" where short
ones timed out moves it the other way.
"""

from __future__ import annotations

import concurrent.futures as cf
import math
from dataclasses import dataclass, replace

import numpy as np

from .sweep import ReducingWriter, SweepCase

__all__ = ["KAPPA_FLAP", "PROBE_T_MIN", "PROBE_WINDOW", "ProbeIndependence", "UnstableBranch",
           "bisect_threshold", "bisect_unstable", "probe", "probe_independence", "probe_verdict",
           "unstable_branch", "unstable_branch_probes"]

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

    low, high, note = bisect_threshold(flaps, lo, hi, rel=rel)
    if note.endswith("does not reach flapping"):
        note += f" within {t_probe:g}"
    return UnstableBranch(ev=float(ev), dz0_low=low, dz0_high=high, n_rings=n_rings, ca=ca,
                          t_probe=t_probe, rel=rel, n_probes=n,
                          wall_s=time.perf_counter() - wall0, note=note)


def bisect_threshold(flaps, lo: float, hi: float, *, rel: float = 0.1
                     ) -> tuple[float, float, str]:
    """Geometric bisection of ``flaps(x) -> bool`` between ``lo`` and ``hi``.

    Probes ``hi`` then ``lo`` and halves ``[lo, hi]`` (geometrically) until
    ``hi / lo - 1 <= rel``. Returns ``(low, high, note)`` with ``flaps(low)``
    False and ``flaps(high)`` True; NaN bounds and a note when ``hi`` does not
    flap, or ``(nan, lo, note)`` when ``lo`` already flaps.
    """
    if not (0 < lo < hi) or not rel > 0:
        raise ValueError(f"need 0 < lo < hi and rel > 0, got lo={lo}, hi={hi}, rel={rel}")
    nan = float("nan")
    if not flaps(hi):
        return nan, nan, f"dz0 = {hi:g} does not reach flapping"
    if flaps(lo):
        return nan, lo, f"dz0 = {lo:g} already flaps: the branch is below it"
    while hi / lo - 1 > rel:
        mid = math.sqrt(lo * hi)
        if flaps(mid):
            hi = mid
        else:
            lo = mid
    return lo, hi, ""


@dataclass(frozen=True)
class ProbeIndependence:
    """Brackets of one threshold at several probe lengths, and the verdict.

    Attributes
    ----------
    t_probes : tuple of float
        Probe lengths, ascending.
    lows, highs : tuple of float
        The bracket per probe length (``lows[k]`` decays, ``highs[k]`` reaches
        flapping within ``t_probes[k]``); NaN where there was none.
    verdict : {"branch", "probe", "no bracket"}
        ``"branch"``: the brackets of the two longest probes share a point (the
        bracket stopped moving; a shorter probe may still have been too short,
        see ``lows``/``highs``); ``"probe"``: they do not (the bracket moves with
        the probe; a longest probe that flaps already at ``lo`` counts as the
        bracket ``(0, lo]``); ``"no bracket"``: the two longest probes give no
        comparable bracket (nothing flaps, or both flap already at ``lo``).
    drift : float
        Least-squares slope of ``ln sqrt(low * high)`` against ``t_probe``
        (1 / strain unit): ~0 for a branch, ``-sigma`` for a slow growth at rate sigma.
    n_probes : int
        Probe runs made (a "flaps" within a shorter probe is reused for the longer).
    note : str
    """

    t_probes: tuple[float, ...]
    lows: tuple[float, ...]
    highs: tuple[float, ...]
    verdict: str
    drift: float
    n_probes: int
    note: str = ""

    @property
    def mids(self) -> tuple[float, ...]:
        return tuple(math.sqrt(a * b) for a, b in zip(self.lows, self.highs))


def probe_independence(flaps_within, lo: float, hi: float, *,
                       t_probes=(300.0, 600.0, 1200.0), rel: float = 0.1) -> ProbeIndependence:
    """Bracket a threshold with probes of several lengths and say whether it is a branch.

    Parameters
    ----------
    flaps_within : callable
        ``flaps_within(x, t_probe) -> bool``: does the start of amplitude ``x``
        reach the large state within ``t_probe``?
    lo, hi : float
        Initial bracket for every probe length.
    t_probes : sequence of float
        Probe lengths (sorted here); at least two.
    rel : float
        Bracket width (``hi / lo - 1``) of each bisection.

    Returns
    -------
    ProbeIndependence
    """
    ts = tuple(sorted(float(t) for t in t_probes))
    if len(ts) < 2 or ts[0] <= 0:
        raise ValueError(f"need at least two positive probe lengths, got {t_probes!r}")
    n = 0
    flapped: set[float] = set()      # reached flapping within a shorter probe: within a longer too
    lows, highs, notes = [], [], []
    for t in ts:
        def flaps(x, t=t):
            nonlocal n
            if x in flapped:
                return True
            n += 1
            ok = bool(flaps_within(x, t))
            if ok:
                flapped.add(x)
            return ok
        a, b, note = bisect_threshold(flaps, lo, hi, rel=rel)
        lows.append(a)
        highs.append(b)
        if note:
            notes.append(f"t_probe {t:g}: {note}")
    good = [k for k in range(len(ts)) if math.isfinite(lows[k]) and math.isfinite(highs[k])]
    drift = float("nan")
    if len(good) >= 2:
        tt = np.array([ts[k] for k in good])
        lm = np.log([math.sqrt(lows[k] * highs[k]) for k in good])
        drift = float(np.polyfit(tt, lm, 1)[0])
    verdict = probe_verdict(lows, highs)
    return ProbeIndependence(t_probes=ts, lows=tuple(lows), highs=tuple(highs), verdict=verdict,
                             drift=drift, n_probes=n, note="; ".join(notes))


def probe_verdict(lows, highs) -> str:
    """The verdict of :class:`ProbeIndependence` from brackets ordered by probe length."""
    def interval(k):        # what probe k says about the threshold
        if math.isfinite(lows[k]):
            return lows[k], highs[k]
        if math.isfinite(highs[k]):      # flaps already at lo: below it
            return 0.0, highs[k]
        return math.nan, math.inf        # nothing flaps

    (a0, a1), (b0, b1) = interval(len(lows) - 2), interval(len(lows) - 1)
    if math.isinf(b1) or math.isinf(a1) or (a0 == 0.0 and b0 == 0.0):
        return "no bracket"
    return "branch" if max(a0, b0) <= min(a1, b1) * (1 + 1e-12) else "probe"


def unstable_branch_probes(ev: float, *, t_probes=(300.0, 600.0, 1200.0), lo: float = 1e-5,
                           hi: float = 0.3, rel: float = 0.1, ca: float = 0.01,
                           n_rings: int = 12, tol: float = 1e-3,
                           save_every: float = 0.25) -> ProbeIndependence:
    """:func:`probe_independence` of the sheet's C-start threshold at one E_V (:func:`probe`)."""
    base = SweepCase(ev=ev, ca=ca, perturbation="c-shape", amplitude=hi, n_rings=n_rings,
                     t_end=max(t_probes), integrator="rkc", tol=tol, save_every=save_every)

    def flaps_within(dz0, t_probe):
        return probe(replace(base, amplitude=dz0), t_probe=t_probe)[0] == "flaps"

    return probe_independence(flaps_within, lo, hi, t_probes=t_probes, rel=rel)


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
