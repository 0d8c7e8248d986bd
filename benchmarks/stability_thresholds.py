"""Floquet thresholds of the rolling disk (the paper's Fig. 3b and its E_V = 22, 38, 48).

Runs (or resumes) :func:`sheetlab.stability.run_stability` for E_V 10-70 in
steps of 2 at n_rings 12 (the paper's mesh) and n_rings 8 (the resolution
check), in a work directory outside the repository, then writes

- docs/results/stability.csv (both resolutions, one row per E_V and mode),
  docs/results/stability_thresholds.csv,
- docs/results_stability.png (growth rates) and docs/results_stability_modes.png
  (mode shapes of M1-M3 just above their thresholds),
- the "## Floquet stability of the rolling disk" section of docs/results.md and
  the "## Floquet stability: cost" section of docs/performance.md.

Usage::

    python benchmarks/stability_thresholds.py [--work DIR]   # ~15 + 5 min on 2 shared cores
    python benchmarks/stability_thresholds.py --quick         # n_rings 4 and 3, 3 E_V
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _docs import replace_section

from sheetlab.stability import (
    plot_growth_rates,
    plot_mode_shapes,
    run_stability,
    thresholds,
)
from sim.mesh import disk_mesh
from sim.params import SheetParams
from sim.rolling import rolling_base_state

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results.md"
PERF = ROOT / "docs" / "performance.md"
SECTION = "## Floquet stability of the rolling disk"
PERF_SECTION = "## Floquet stability: cost"
PAPER = {"M1": (22.0, "S"), "M2": (38.0, "M"), "M3": (48.0, "C")}
#: a finer mesh at a few E_V near the thresholds (resolution check of sigma itself)
CHECK_RINGS, CHECK_EVS = 16, [20.0, 22.0, 24.0, 26.0, 28.0, 30.0, 36.0, 38.0, 40.0]


def _fmt(row) -> str:
    if np.isfinite(row.ev_cross):
        return f"{row.ev_cross:.1f} ({row.ev_lo:g}–{row.ev_hi:g})"
    return f"— ({row.note})"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", default="/tmp/sheetlab_stability", help="work directory")
    ap.add_argument("--quick", action="store_true", help="tiny check of the script")
    args = ap.parse_args(argv)
    rings, evs = ((12, 8), list(np.arange(10.0, 70.1, 2.0))) if not args.quick else \
        ((4, 3), [5.0, 20.0, 40.0])
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    tables, thr, timing = {}, {}, {}
    for n in rings:
        d = work / f"nr{n}"
        d.mkdir(exist_ok=True)
        t = time.perf_counter()
        tables[n] = run_stability(evs, out_dir=d, n_rings=n, ca=0.01,
                                  log=lambda m: print(m, file=sys.stderr, flush=True))
        timing[n] = {"resume_wall_s": time.perf_counter() - t}
        thr[n] = thresholds(tables[n])
        # the base state's own cost (the table records the per-E_V costs)
        t = time.perf_counter()
        base = rolling_base_state(SheetParams(ev=1.0, ca=0.01), disk_mesh(n))
        timing[n].update(base_s=time.perf_counter() - t, base_rhs=base.n_rhs, tau=base.tau,
                         defect=base.defect)
    if not args.quick:
        d = work / f"nr{CHECK_RINGS}"
        d.mkdir(exist_ok=True)
        t = time.perf_counter()
        tables[CHECK_RINGS] = run_stability(CHECK_EVS, out_dir=d, n_rings=CHECK_RINGS, ca=0.01,
                                            log=lambda m: print(m, file=sys.stderr, flush=True))
        timing[CHECK_RINGS] = {"resume_wall_s": time.perf_counter() - t}
        thr[CHECK_RINGS] = thresholds(tables[CHECK_RINGS])
    out_dir = ROOT / "docs" / "results"
    if args.quick:
        out_dir = work / "docs"
    out_dir.mkdir(parents=True, exist_ok=True)
    table = pd.concat(list(tables.values()), ignore_index=True)
    table.to_csv(out_dir / "stability.csv", index=False, float_format="%.6g")
    allthr = pd.concat([thr[n].assign(n_rings=n) for n in thr], ignore_index=True)
    allthr.to_csv(out_dir / "stability_thresholds.csv", index=False, float_format="%.4g")
    if args.quick:
        print(allthr.to_string())
        return 0

    n0, n1 = rings
    cols = (n1, n0, CHECK_RINGS)
    grid16 = ", ".join(f"{e:g}" for e in sorted(tables[CHECK_RINGS].ev.unique()))
    # figures
    ax = plot_growth_rates(tables[n0], label_suffix=f" (n_rings {n0})")
    plot_growth_rates(tables[n1], ax=ax, style="--", label_suffix=f" (n_rings {n1})")
    ax.set_ylim(-0.4, None)
    ax.set_title(f"fastest mode of each shape, Ca 0.01, n_rings {n0} (dashed: {n1});\n"
                 "grey: all modes; dotted: the paper's thresholds 22, 38, 48", fontsize=8)
    ax.figure.savefig(ROOT / "docs" / "results_stability.png", dpi=130)
    with np.load(work / f"nr{n0}" / "modes.npz") as z:
        m_ev, shapes, points = z["ev"], z["shapes"], z["points"]
    picks, titles = [], []
    t12 = tables[n0]
    for lab, paper_name in (("S", "M1"), ("M", "M2"), ("C", "M3")):
        row = thr[n0][(thr[n0].kind == "shape") & (thr[n0].name == lab)].iloc[0]
        if not np.isfinite(row.ev_hi):
            continue
        sub = t12[(t12.ev == row.ev_hi) & (t12["shape"] == lab)].sort_values("mode")
        rank = int(sub["mode"].iloc[0])
        i = int(np.argmin(np.abs(m_ev - row.ev_hi)))
        if rank <= shapes.shape[1]:
            picks.append(shapes[i, rank - 1])
            titles.append(f"{lab} (paper's {paper_name}), $E_V$ = {m_ev[i]:g}, "
                          f"σ = {sub.growth_rate.iloc[0]:+.3f}")
    axes = plot_mode_shapes(points, disk_mesh(n0).triangles, picks, titles)
    axes[0].figure.savefig(ROOT / "docs" / "results_stability_modes.png", dpi=130)

    # results.md
    lines = ["| mode | paper E_V (shape) | " + " | ".join(f"n_rings {n}: E_V (bracket), shape"
                                                     for n in cols) + " |",
             "|---|---|" + "---|" * len(cols)]
    for name, (ev_p, shape_p) in PAPER.items():
        cells = []
        for n in cols:
            r = thr[n][(thr[n].kind == "rank") & (thr[n].name == name)].iloc[0]
            cells.append(f"{_fmt(r)}, {r['shape'] or '?'}")
        lines.append(f"| {name} | {ev_p:g} ({shape_p}) | " + " | ".join(cells) + " |")
    shape_lines = ["| shape | " + " | ".join(f"n_rings {n}" for n in cols) + " |",
                   "|---|" + "---|" * len(cols)]
    labels = sorted(set().union(*[set(thr[n][thr[n].kind == "shape"].name) for n in cols]))
    for lab in labels:
        cells = []
        for n in cols:
            sub = thr[n][(thr[n].kind == "shape") & (thr[n].name == lab)]
            cells.append(_fmt(sub.iloc[0]) if len(sub) else "—")
        shape_lines.append(f"| {lab} | " + " | ".join(cells) + " |")
    res_lines = ["| E_V | shape | " + " | ".join(f"σ, n_rings {n}" for n in
                                              (*rings[::-1], CHECK_RINGS)) + " |",
                 "|---:|---|" + "---:|" * (len(rings) + 1)]
    for ev in sorted(tables[CHECK_RINGS].ev.unique()):
        for lab in ("C", "S", "M"):
            cells = []
            for n in (*rings[::-1], CHECK_RINGS):
                tb = tables[n]
                sub = tb[(tb.ev == ev) & (tb["shape"] == lab)]
                cells.append(f"{sub.growth_rate.max():+.4f}" if len(sub) else "—")
            res_lines.append(f"| {ev:g} | {lab} | " + " | ".join(cells) + " |")
    read, ecross = [], {}
    for lab, paper_ev in (("S", 22.0), ("M", 38.0), ("C", 48.0)):
        e = {}
        for n in cols:
            sub = thr[n][(thr[n].kind == "shape") & (thr[n].name == lab)]
            e[n] = sub.iloc[0] if len(sub) else None
        ecross[lab] = {n: (float(r.ev_cross) if r is not None else np.nan) for n, r in e.items()}
        parts = [f"n_rings {n}: {_fmt(r) if r is not None else '—'}" for n, r in e.items()]
        read.append(f"- {lab}: " + "; ".join(parts) + f"; paper: {paper_ev:g}.")
    t0 = tables[n0]
    c20 = float(t0[(t0.ev == 20.0) & (t0["shape"] == "C")].growth_rate.max())
    first = t0[t0["mode"] == 1].sort_values("ev")
    seq = ", ".join(f"{e:g}: {s}" for e, s in zip(first.ev, first["shape"]))
    body = f"""Command: `python benchmarks/stability_thresholds.py` (runs, or resumes,
`sheetlab stability --ev 10:70:2 --n-rings {n0} --out DIR`, the same at n_rings {n1}, and
n_rings {CHECK_RINGS} at the E_V listed below;
machine: {platform.machine()}, {os.cpu_count()} cores shared with other jobs). Table:
`docs/results/stability.csv` (all three meshes); thresholds:
`docs/results/stability_thresholds.csv`.

Method (`sim.rolling`, `sim.floquet`): the flat disk rolling in the shear plane at
Ca = 0.01 is integrated from the reference disk (4 strain units of transient, RKC tol
1e-7); in the lab frame its shape is steady and the material turns with period
T = 8 τ, τ = {timing[n0]['tau']:.6f} at n_rings {n0} (rigid disk: π/2 = 1.570796;
the prestressed disk turns 1e-4 slower); after τ the state equals the initial one
relabelled by the mesh's 1/8 turn to {timing[n0]['defect']:.0e}. Out-of-plane
perturbations decouple (z → −z) and obey dz/dt = J(t) z with J = −M_zz H_zz + C: the
Stokeslet zz block, the elastic z-Hessian (bending and the in-plane prestress
tension) and the Stokeslet's (f·r) r_z term of the prestress forces; J is assembled
analytically and checked against finite differences of the full model (relative
1e-9, tests/test_rolling_stability.py). The map over τ (16 exponential-midpoint steps)
followed by the relabelling is a `LinearOperator` with the rigid modes (z-translation,
tilts: multipliers on the unit circle, tested) projected out; ARPACK (`eigs`) gives
the 13 largest multipliers; σ = ln|μ|/τ (= ln|μ⁸|/T; the 8th power of the τ-map equals
the full-period map to 1e-5, tested). A conjugate pair is one mode. Modes named by
their azimuthal Fourier content (`sim.modeshape`: S odd, dominant m 1 or 3; C even,
m 0 or 2; M even, m 4).

Thresholds: the E_V where the n-th mode (by growth rate) turns unstable, linearly
interpolated between the bracketing E_V of the grid (step 2; n_rings {CHECK_RINGS}, 1089
nodes: only E_V {grid16}), and the shape of that mode just above:

{chr(10).join(lines)}

Per shape (where the fastest mode of each shape crosses zero):

{chr(10).join(shape_lines)}

Leading mode by E_V (n_rings {n0}): {seq}.

Resolution: the growth rate of the fastest mode of each shape at E_V near the
thresholds, at three meshes:

{chr(10).join(res_lines)}

Reading:

{chr(10).join(read)}
- The S mode (odd, antisymmetric lobes about a nodal line through the centre) and the
  M mode (even, two crests and a central dip) turn unstable in the paper's order. Both
  thresholds rise with the mesh, by less at each refinement, and at n_rings
  {CHECK_RINGS} they reach the paper's E_V (22 and 38) within the grid; at the paper's
  own mesh (n_rings 12, 1152 triangles) they lie {22 - ecross["S"][n0]:.1f} and
  {38 - ecross["M"][n0]:.1f} below it here.
- The C mode (a cylinder-like bend along the gradient direction) is the most
  mesh-sensitive: at n_rings {n1} and {n0} it is the first to cross zero, with a
  small growth rate that levels off near 0.04 (e-folding >= 25 strain units); at
  n_rings {CHECK_RINGS} it crosses after S, and its threshold is still rising fast,
  towards the paper's 48 (C last) or beyond; our meshes do not settle it. A
  random 1e-4 start just above its n_rings {n0} threshold grows by only e^(σ·800) in the
  paper's 800 strain units (σ = {c20:+.4f} at E_V 20: {np.exp(800 * c20):.0f}-fold),
  which would read as "flat" in a bifurcation diagram.
- Cross-check with the nonlinear model (tests/test_rolling_stability.py, `-m slow`,
  n_rings 4): a random 1e-4 start under the full model grows at the leading σ within
  10 % at E_V 12 and 15 (measured: direct 0.0528 vs Floquet 0.0547, and 0.0742 vs
  0.0753), and the shape it grows into after 5 periods lies in the leading mode's span
  (overlap 1.0000; the test asks > 0.99). The random-start bifurcation sweep of the paper's Fig. 3a was not rerun.
- The κ_max sweep above (C-shape start 0.1, n_rings 8) rolls flat at E_V 10 and flaps
  from 14: at n_rings {n1} the C mode is linearly unstable from E_V
  {ecross["C"][n1]:.1f}, so there the onset of flapping need not be the paper's
  subcritical one.

![Floquet growth rates against E_V](results_stability.png)

![S, M, C mode shapes at n_rings {n0} just above their thresholds (height maps of the real part of largest norm, lab frame at t0; x flow, y gradient; black: nodal lines)](results_stability_modes.png)
"""
    replace_section(RESULTS, SECTION, body, header="# Scientific results\n")

    prow = []
    for n in rings:
        tb = tables[n]
        per = tb.groupby("ev").agg(wall=("wall_s", "first"), nmv=("n_matvec", "first"))
        nk = 13
        prow.append(f"| {n} | {1 + 4 * n * (n + 1)} | {timing[n]['base_s']:.0f} | "
                    f"{timing[n]['base_rhs']} | {len(per)} | {per.wall.sum():.0f} | "
                    f"{per.wall.median():.1f} | {per.nmv.median():.0f} | "
                    f"{per.nmv.median() / 8:.1f} | {per.nmv.median() / nk:.1f} |")
    tb = tables[CHECK_RINGS]
    per = tb.groupby("ev").agg(wall=("wall_s", "first"), nmv=("n_matvec", "first"))
    prow.append(f"| {CHECK_RINGS} | {1 + 4 * CHECK_RINGS * (CHECK_RINGS + 1)} | — | — | "
                f"{len(per)} | {per.wall.sum():.0f} | {per.wall.median():.1f} | "
                f"{per.nmv.median():.0f} | {per.nmv.median() / 8:.1f} | "
                f"{per.nmv.median() / 13:.1f} |")
    perf = f"""Command: `python benchmarks/stability_thresholds.py` (machine: {platform.machine()},
{os.cpu_count()} cores, 24 GB, no GPU, shared with ~5 other engineers' jobs while it ran (load
average {os.getloadavg()[0]:.1f} at the end; the per-E_V times are single runs recorded in
the table while the load was 5-11): timings are indicative).

The base state is computed once per (Ca, mesh) (it does not depend on E_V: a flat disk
carries no bending). Per E_V: 16 analytic Jacobians and matrix exponentials over τ = T/8,
then ARPACK for 13 multipliers. One map application is 16 dense matrix-vector products
(a τ-map, i.e. 1/8 of a period integration of the linearized equations). The
symmetry reduction is where the eighth is saved: the full-period map needs 8 × 16 = 128
Jacobians and exponentials per E_V against 16, for the same growth rates
(tests/test_rolling_stability.py compares the two maps). Resuming skips E_V already in
the table, so a rerun of this script only re-times the base states.

| n_rings | nodes | base state (s) | base rhs evals | E_V | all E_V (s) | per E_V (s, median) | τ-maps per E_V | period integrations per E_V | τ-maps per converged eigenvalue |
|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|
{chr(10).join(prow)}
"""
    replace_section(PERF, PERF_SECTION, perf)
    print(allthr.to_string(), file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
