"""Explaining the differences with the paper: period, tilt, end of flapping.

One resumable study (issue 9, "explain the differences"). Every case is one
C-shape run (``z = dz0 y**2``) in free space; its reduced row is appended to
``docs/results/differences.csv`` as soon as it finishes (a rerun skips the
cases already there), and its tilt and curvature every strain unit to
``docs/results/differences_series.csv`` (for the figures).

Groups (``--group``, in priority order):

- ``period``: E_V 47, Ca 0.01 (and 0.005, 0.02), the period of kappa_y over
  t in [40, t_end] on n_rings 8-20 at epsilon/h = 0.2, 0.4 (the default) and
  0.8, at epsilon/h 0.3 and 0.6 on n_rings 8, and at one fixed epsilon (that of
  n_rings 12) on n_rings 8 and 16; a tilt seed of 1e-5 degrees;
- ``tilt``: E_V 47, the growth rate of the tilt of the best-fit normal
  (``hypot(n_x, n_y)``, :func:`tilt_fit`) over 500-800 strain units, seeded by
  round-off (``tilt_deg = 0``) or by a rigid rotation of the initial disk by
  ``tilt_deg`` about x and about y, on the ring and the spiral triangulation
  (the spiral also with k_b rescaled to the rings' bending stiffness), for
  several seeds, C amplitudes and epsilon/h;
- ``end``: E_V 30-64 from round-off, n_rings 8 (800 strain units), 12 and 16
  and the spiral (300 strain units).

All runs: RKC tol 1e-3 (the time error is 0.04 % of the period, "Fidelity"),
frames every 0.25 strain units, one numba thread unless ``--threads``.

Usage::

    nice -n 19 python benchmarks/differences_study.py --group period
    python benchmarks/differences_study.py --report      # figures + docs/results.md
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

OUT = ROOT / "docs" / "results" / "differences.csv"
SERIES = ROOT / "docs" / "results" / "differences_series.csv"

#: start of the window over which the period and the growth rate are measured
#: (the C start's transient into flapping is over by t ~ 30)
T_WINDOW = 40.0
#: numba threads per run (``--threads``)
THREADS = [1]
#: the tilt fit stops where the tilt first exceeds this (onset of saturation)
TILT_FIT_MAX = 3e-3
#: ... and ignores tilts below this (round-off)
TILT_FIT_MIN = 1e-13
#: tilt above which the disk has visibly left the flow-gradient plane
TILT_VISIBLE = 1e-2


@dataclass(frozen=True)
class Case:
    group: str
    ev: float = 47.0
    ca: float = 0.01
    n_rings: int = 8
    triangulation: str = "rings"
    eps_over_h: float = 0.4       # epsilon / h, unless eps_fixed is set
    eps_fixed: float = 0.0        # > 0: this epsilon (units of a) on every mesh
    dz0: float = 0.1
    tilt_deg: float = 1e-5
    t_end: float = 200.0
    tol: float = 1e-3
    kb_ratio: float = 1.09        # dihedral constant over K_B (the paper's 1.09)

    @property
    def key(self) -> str:
        d = asdict(self)
        kb = d.pop("kb_ratio")     # in the key only when not the default (older rows)
        return "|".join(str(v) for v in d.values()) + ("" if kb == 1.09 else f"|kb{kb:.4f}")

    @property
    def case_id(self) -> str:
        """Short id of the case (links a row of the table to its series)."""
        return case_id(self.key)


def case_id(key: str) -> str:
    import hashlib

    return hashlib.sha1(key.encode()).hexdigest()[:8]


def cases(group: str) -> list[Case]:
    C = Case
    if group == "period":
        out = [C("period", n_rings=n) for n in (8, 10, 12, 16)]
        out += [C("period", eps_over_h=f) for f in (0.2, 0.8)]
        out += [C("period", ca=ca) for ca in (0.005, 0.02)]
        out += [C("period", n_rings=12, eps_over_h=f) for f in (0.2, 0.8)]
        out += [C("period", n_rings=12, ca=ca) for ca in (0.005, 0.02)]
        eps12 = 0.4 * _spacing(12)
        out += [C("period", n_rings=n, eps_fixed=eps12) for n in (8, 16)]
        # the mesh series at two more epsilon/h: one h -> 0 limit?
        out += [C("period", n_rings=n, eps_over_h=f) for f in (0.8, 0.2) for n in (10, 16)]
        out += [C("period", eps_over_h=f) for f in (0.3, 0.6)]
        out += [C("period", n_rings=20, t_end=160.0)]
        return out
    if group == "tilt":
        # round-off seeds (tilt_deg 0) need ~600 strain units to show the tilt
        out = [C("tilt", n_rings=n, tilt_deg=0.0, t_end=800.0) for n in (8, 12)]
        # the spiral at the ring mesh's epsilon (its mean edge is 1-6 % longer)
        out += [C("tilt", triangulation="spiral", n_rings=n, tilt_deg=0.0, t_end=800.0,
                  eps_fixed=0.4 * _spacing(n)) for n in (8, 12)]
        out += [C("tilt", tilt_deg=d, t_end=500.0) for d in (1e-8, 1e-6, 1e-4)]
        out += [C("tilt", dz0=a, tilt_deg=0.0, t_end=800.0) for a in (0.02, 0.3)]
        out += [C("tilt", eps_over_h=f, tilt_deg=0.0, t_end=800.0) for f in (0.2, 0.8)]
        out += [C("tilt", n_rings=16, tilt_deg=0.0, t_end=800.0)]
        # the growth rate differs between the triangulations: more resolutions
        out += [C("tilt", n_rings=10, tilt_deg=0.0, t_end=800.0)]
        out += [C("tilt", triangulation="spiral", n_rings=n, tilt_deg=0.0, t_end=800.0,
                  eps_fixed=0.4 * _spacing(n)) for n in (10, 16)]
        # the spiral's dihedral bending is stiffer than the rings' (cylinder calibration):
        # the spiral with k_b scaled to give the rings' K_B
        out += [C("tilt", triangulation="spiral", n_rings=n, tilt_deg=0.0, t_end=800.0,
                  eps_fixed=0.4 * _spacing(n), kb_ratio=round(1.09 * bending_calibration(
                      n, "spiral") / bending_calibration(n, "rings"), 4)) for n in (12, 16)]
        return out
    if group == "tilt-mesh":
        # the tilt's growth rate on finer rings with one seed (1e-4 degrees): is it
        # mesh-converged? (round-off seeds need 800 strain units; this seed ~300)
        return [C("tilt", n_rings=n, tilt_deg=1e-4, t_end=500.0) for n in (8, 12, 16, 20)]
    if group == "end":
        out = [C("end", ev=ev, tilt_deg=0.0, t_end=800.0)
               for ev in (30.0, 38.0, 42.0, 52.0, 56.0, 64.0)]
        out += [C("end", ev=ev, n_rings=12, tilt_deg=0.0, t_end=300.0)
                for ev in (52.0, 56.0, 64.0)]
        out += [C("end", ev=ev, triangulation="spiral", tilt_deg=0.0, t_end=300.0,
                  eps_fixed=0.4 * _spacing(8)) for ev in (52.0, 56.0, 64.0)]
        # where the symmetric flapping itself stops being periodic, on finer meshes
        out += [C("end", ev=60.0, n_rings=12, tilt_deg=0.0, t_end=300.0)]
        out += [C("end", ev=ev, n_rings=16, tilt_deg=0.0, t_end=300.0) for ev in (56.0, 64.0)]
        return out
    raise ValueError(f"unknown group {group!r}")


def bending_calibration(n_rings: int, triangulation: str, kappa: float = 0.05, *,
                        spread: bool = False):
    """k_b / K_B of the dihedral energy on a cylinder of curvature kappa, mean over 12
    axis directions: ``k_b sum(1 - cos theta) = (K_B / 2) kappa^2 A``; with ``spread``
    also its (max - min) / mean over the directions (the anisotropy)."""
    from sim.elasticity import bending_energy
    from sim.mesh import sheet_mesh

    m = sheet_mesh("disk", n_rings, triangulation=triangulation)
    out = []
    for phi in np.linspace(0, np.pi, 12, endpoint=False):
        c, s = np.cos(phi), np.sin(phi)
        u = c * m.points[:, 0] + s * m.points[:, 1]
        v = -s * m.points[:, 0] + c * m.points[:, 1]
        Y, Z = np.sin(kappa * v) / kappa, (1 - np.cos(kappa * v)) / kappa
        p = np.column_stack([c * u - s * Y, s * u + c * Y, Z])
        out.append(kappa ** 2 * m.total_ref_area / (2 * bending_energy(p, m, 1.0)))
    mean = float(np.mean(out))
    return (mean, float(np.ptp(out) / mean)) if spread else mean


def _spacing(n_rings: int, triangulation: str = "rings") -> float:
    from sim.mesh import sheet_mesh

    return sheet_mesh("disk", n_rings, triangulation=triangulation).spacing


def _crossing_spread(t: np.ndarray, y: np.ndarray) -> tuple[float, int]:
    """(max - min) / mean of the intervals between upward zero crossings of y - mean."""
    z = y - y.mean()
    i = np.flatnonzero((z[:-1] < 0) & (z[1:] >= 0))
    if i.size < 3:
        return float("nan"), int(i.size)
    tc = t[i] - z[i] * (t[i + 1] - t[i]) / (z[i + 1] - z[i])
    d = np.diff(tc)
    return float((d.max() - d.min()) / d.mean()), int(i.size)


def _marker_period(t, mx, my) -> float:
    phi = np.unwrap(np.arctan2(my, mx))
    turns = abs(phi[-1] - phi[0]) / (2 * np.pi)
    return float((t[-1] - t[0]) / turns) if turns >= 1 else float("nan")


def tilt_fit(t: np.ndarray, tilt: np.ndarray):
    """Growth rate of the tilt (:func:`sheetlab.growth.fit_growth_rate`).

    Window: t >= :data:`T_WINDOW`, up to the first tilt above :data:`TILT_FIT_MAX`,
    and tilts above ten times the median tilt over [T_WINDOW, T_WINDOW + 30] (and
    above :data:`TILT_FIT_MIN`): a rigid tilt seed mostly excites the neutral
    (Jeffery-orbit) tilt, which stays at its initial size, and the growing mode
    is measured once it has outgrown that plateau by a decade.
    """
    from sheetlab.growth import fit_growth_rate

    early = (t >= T_WINDOW) & (t <= T_WINDOW + 30.0)
    floor = max(TILT_FIT_MIN, 10.0 * float(np.median(tilt[early]))) if early.any() \
        else TILT_FIT_MIN
    return fit_growth_rate(t, tilt, t_min=T_WINDOW, a_min=floor, a_max=TILT_FIT_MAX)


def run(case: Case) -> tuple[dict, pd.DataFrame]:
    """Run one case; its reduced row and its series (every strain unit)."""
    import numba

    from sheetlab.periods import estimate_period
    from sheetlab.sweep import ReducingWriter
    from sim.mesh import sheet_mesh
    from sim.params import SheetParams, SimConfig
    from sim.run import SimulationBlowup, run_simulation

    numba.set_num_threads(THREADS[0])
    mesh = sheet_mesh("disk", case.n_rings, triangulation=case.triangulation)
    eps = case.eps_fixed if case.eps_fixed > 0 else case.eps_over_h * mesh.spacing
    cfg = SimConfig(n_rings=case.n_rings, t_end=case.t_end, integrator="rkc", tol=case.tol,
                    perturbation="c-shape", amplitude=case.dz0, save_every=0.25,
                    epsilon=eps, triangulation=case.triangulation,
                    orientation=(case.tilt_deg, case.tilt_deg, 0.0) if case.tilt_deg else None)
    w = ReducingWriter(mesh.points)
    wall0 = time.perf_counter()
    status, n_rhs = "complete", float("nan")
    try:
        res = run_simulation(SheetParams(ev=case.ev, ca=case.ca, kb_ratio=case.kb_ratio), cfg,
                             writer=w, mesh=mesh)
        n_rhs = res.integrator.get("n_rhs", float("nan"))
    except SimulationBlowup as exc:
        status = f"blew-up: {exc.cause}"
    wall = time.perf_counter() - wall0
    t, obs, odd, _ = w.arrays()
    ky = obs["kappa_y"]
    tilt = np.hypot(obs["normal_x"], obs["normal_y"])
    win = t >= T_WINDOW
    row = asdict(case) | dict(key=case.key, case_id=case.case_id, status=status, wall_s=wall, n_rhs=n_rhs,
                              n_nodes=mesh.n_nodes, h=mesh.spacing, epsilon=eps,
                              t_reached=float(t[-1]))
    # period over [T_WINDOW, t_end], and over the part before the tilt is visible
    vis = np.flatnonzero(tilt > TILT_VISIBLE)
    t_vis = float(t[vis[0]]) if vis.size else float("nan")
    pwin = win & (t < t_vis) if vis.size else win
    est = estimate_period(t[pwin], ky[pwin])
    spread, n_cross = _crossing_spread(t[pwin], ky[pwin])
    g = tilt_fit(t, tilt)
    row.update(period=est.period, period_err=est.period_err, period_ok=est.ok,
               period_reason=est.reason, period_t_stop=float(t[pwin][-1]),
               crossing_spread=spread, n_crossings=n_cross,
               marker_period=_marker_period(t[pwin], obs["marker_x"][pwin],
                                            obs["marker_y"][pwin]),
               kappa_max=float(np.max(np.abs(ky[pwin]))),
               delta_z_max=float(np.max(obs["delta_z"][pwin])),
               tilt_0=float(tilt[0]), tilt_at_window=float(tilt[np.argmax(win)]),
               tilt_max=float(tilt.max()), t_tilt_visible=t_vis,
               sigma=g.sigma, sigma_err=g.sigma_err, sigma_ok=g.ok, sigma_reason=g.reason,
               sigma_t0=g.t_start, sigma_t1=g.t_stop, sigma_decades=g.decades,
               odd_max=float(np.nanmax(odd[win])) if np.isfinite(odd[win]).any() else np.nan)
    every = max(1, int(round(1.0 / 0.25)))
    ser = pd.DataFrame(dict(case_id=case.case_id, t=t[::every], tilt=tilt[::every],
                            kappa_y=ky[::every], odd=odd[::every]))
    return row, ser


def _append(path: Path, df: pd.DataFrame, float_format: str | None = None) -> None:
    """Append rows to a CSV, rewritten atomically (a killed run leaves it whole)."""
    from sheetlab._atomic import atomic_output

    if path.exists():
        df = pd.concat([pd.read_csv(path), df], ignore_index=True)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(path) as tmp:
        df.to_csv(tmp, index=False, float_format=float_format)


def done_keys() -> set[str]:
    if not OUT.exists():
        return set()
    return set(pd.read_csv(OUT)["key"].astype(str))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--group", action="append", choices=("period", "tilt", "tilt-mesh", "end"))
    ap.add_argument("--threads", type=int, default=1,
                    help="numba threads per run (results do not depend on it)")
    ap.add_argument("--max-nodes", type=int, default=10**9, help="skip bigger meshes")
    ap.add_argument("--report", action="store_true", help="figures and docs from the CSV")
    a = ap.parse_args(argv)
    THREADS[0] = max(1, a.threads)
    for group in a.group or ():
        for case in cases(group):
            if case.key in done_keys():
                continue
            if 1 + 4 * case.n_rings * (case.n_rings + 1) > a.max_nodes:
                print(f"skip {case.key} (> {a.max_nodes} nodes)", file=sys.stderr)
                continue
            print(f"run {case.key} ...", file=sys.stderr, flush=True)
            row, ser = run(case)
            _append(OUT, pd.DataFrame([row]))
            _append(SERIES, ser, float_format="%.5g")
            print(f"  {row['status']}, {row['wall_s']:.0f} s: T = {row['period']:.4f} "
                  f"± {row['period_err']:.4f}, marker {row['marker_period']:.3f}, "
                  f"sigma = {row['sigma']:.4f} ± {row['sigma_err']:.4f} ({row['sigma_reason']}), "
                  f"spread {row['crossing_spread']:.3f}", file=sys.stderr, flush=True)
    if a.report:
        from differences_report import report

        report(pd.read_csv(OUT), pd.read_csv(SERIES))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
