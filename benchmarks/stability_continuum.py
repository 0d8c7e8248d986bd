"""Floquet thresholds of the rolling disk towards the continuum limit (issue: converged stability).

Runs (or resumes) :func:`sheetlab.stability.run_stability` on a series of meshes
and regularizations, in a work directory outside the repository (one folder per
case, ``nr<n>_e<eps/h>``; each resumes), then (``--report``) writes

- docs/results/stability.csv (every case, one row per E_V and mode),
- docs/results/stability_thresholds.csv (per case, and per shape the value
  extrapolated to h -> 0 with its error, :func:`sheetlab.continuum.continuum_limit`),
- docs/results_stability.png (growth rates of S, M, C on every mesh),
- the "## Floquet stability of the rolling disk" section of docs/results.md and
  the "## Floquet stability: cost" section of docs/performance.md.

Usage::

    python benchmarks/stability_continuum.py --cases mesh          # eps/h 0.4, n_rings 8..24
    python benchmarks/stability_continuum.py --cases eps           # eps/h 0.2, 0.8 at n_rings 12, 16
    python benchmarks/stability_continuum.py --cases eps20         # ... and at n_rings 20
    python benchmarks/stability_continuum.py --cases nu            # a plate of Poisson ratio 0.5
    python benchmarks/stability_continuum.py --cases fixed-eps     # eps fixed, h refined
    python benchmarks/stability_continuum.py --cost                # dense vs rational, one E_V
    python benchmarks/stability_continuum.py --report
    python benchmarks/stability_continuum.py --quick               # tiny check of the script
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from sheetlab.stability import run_stability
from sim.mesh import disk_mesh

ROOT = Path(__file__).resolve().parents[1]
EVS = [float(e) for e in np.arange(10.0, 70.1, 2.0)]
#: eps of n_rings 12 at eps/h 0.4: the fixed regularization of the h-refinement at fixed eps
EPS12 = 0.4 * disk_mesh(12).spacing
CASES = {
    "mesh": [(n, 0.4, EVS) for n in (8, 12, 16, 20, 24)],
    "mesh32": [(32, 0.4, EVS)],
    "eps": [(n, e, EVS) for n in (12, 16) for e in (0.2, 0.8)],
    "eps20": [(20, e, EVS) for e in (0.8, 0.2)],
    "fixed-eps": [(n, round(EPS12 / disk_mesh(n).spacing, 6), [20.0, 30.0, 40.0, 50.0])
                  for n in (8, 16, 20)],
    # the other triangulation (no 1/8 symmetry: the full-period map), same node count
    "spiral": [(12, 0.4, [16.0, 20.0, 24.0, 30.0, 36.0, 40.0, 50.0], "spiral")],
    # the material's bending Poisson ratio (0.5) instead of the dihedral energy's ~-0.25
    "nu": ([(n, 0.4, [2.0, 4.0, 6.0, 8.0] + EVS, "rings", 0.5) for n in (12, 16, 20)]
           + [(n, 0.4, [2.0, 4.0, 6.0, 8.0, 10.0, 14.0, 20.0, 30.0, 40.0], "rings", 0.0)
              for n in (12, 16)]),
}


def case_dir(work: Path, n: int, eps: float, tri: str = "rings", nu=None) -> Path:
    return work / (f"nr{n}_e{eps:g}" + ("" if tri == "rings" else f"_{tri}")
                   + ("" if nu is None else f"_nu{nu:g}"))


def compute(work: Path, cases, *, threads: int | None) -> None:
    for n, eps, evs, *rest in cases:
        tri = rest[0] if rest else "rings"
        nu = rest[1] if len(rest) > 1 else None
        d = case_dir(work, n, eps, tri, nu)
        base = case_dir(work, n, eps, tri) / "base.npz"      # the flat state: no bending
        if nu is not None and base.exists() and not (d / "base.npz").exists():
            d.mkdir(parents=True, exist_ok=True)
            shutil.copy(base, d / "base.npz")
        d.mkdir(parents=True, exist_ok=True)
        t = time.perf_counter()
        run_stability(evs, out_dir=d, n_rings=n, ca=0.01, eps_over_h=eps, threads=threads,
                      triangulation=tri, bending_poisson=nu,
                      log=lambda m, n=n, eps=eps: print(f"[n{n} e{eps:g}] {m}", file=sys.stderr,
                                                        flush=True))
        print(f"n_rings {n} eps/h {eps:g}: {time.perf_counter() - t:.0f} s", file=sys.stderr)


def cost(work: Path, meshes=(8, 12, 16, 20, 24), ev: float = 30.0) -> None:
    """Time one E_V with the dense and the rational propagator on each mesh (same machine,
    interleaved), into ``work/cost.csv``."""
    import pandas as pd
    from threadpoolctl import threadpool_limits

    from sheetlab.stability import _load_or_compute_base, stability_rows

    rows = []
    for n in meshes:
        base, _ = _load_or_compute_base(case_dir(work, n, 0.4) / "base.npz", n, 0.01, 0.4)
        for prop in ("rational", "dense"):
            with threadpool_limits(limits=1, user_api="blas"):
                t, c = time.perf_counter(), time.process_time()
                r, _ = stability_rows(base, ev, propagator=prop)
                rows.append({"n_rings": n, "propagator": prop, "wall_s": time.perf_counter() - t,
                             "cpu_s": time.process_time() - c, "sigma_1": r[0]["growth_rate"]})
            print(rows[-1], file=sys.stderr, flush=True)
    pd.DataFrame(rows).to_csv(work / "cost.csv", index=False)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", default="/work/stab", help="work directory")
    ap.add_argument("--cases", action="append", choices=sorted(CASES), default=[])
    ap.add_argument("--threads", type=int, default=1, help="BLAS threads")
    ap.add_argument("--report", action="store_true")
    ap.add_argument("--cost", action="store_true",
                    help="time dense against rational at one E_V (n_rings 8-24)")
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    work = Path(args.work)
    if args.quick:
        compute(work / "quick", [(3, 0.4, [5.0, 30.0]), (4, 0.4, [5.0, 30.0])], threads=1)
        return 0
    for c in args.cases:
        compute(work, CASES[c], threads=args.threads)
    if args.cost:
        cost(work)
    if args.report:
        from stability_report import report
        report(work, CASES)
    return 0


if __name__ == "__main__":
    sys.exit(main())
