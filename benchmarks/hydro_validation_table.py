"""Rigid-disk drag errors over meshes and epsilon/h: the data behind ``sim.default_epsilon``.

Solves ``M f = U`` for a rigid translation of the flat unit disk (broadside = along z,
edgewise = in plane) and compares the total force with the exact Stokes drags 16 and
32/3 (eta = a = U = 1). Also reports the smallest eigenvalue of the mobility on the
paper's mesh and the spectral radius of the sheet's right-hand side (paper case), the
stiffness cost of a smaller epsilon for the explicit integrators.

Writes the section "## Hydrodynamics: rigid-disk drag and the choice of ε" of
docs/validation.md (only that section) and prints the table.

Usage (from the repository root)::

    python benchmarks/hydro_validation_table.py             # ~30 s on 2 cores
    python benchmarks/hydro_validation_table.py --extended  # adds n_rings 20, 24 (~2 min)
    python benchmarks/hydro_validation_table.py --no-write  # print only
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # run as a script from anywhere, without relying on the install

import numpy as np  # noqa: E402
from _docs import log_run, replace_section  # noqa: E402  (benchmarks/ is the script's folder)

from sim.hydro import DISK_DRAG_BROADSIDE, DISK_DRAG_EDGEWISE, EPSILON_OVER_H, mobility_matrix  # noqa: E402
from sim.mesh import disk_mesh  # noqa: E402
from sim.validation import drag_error_table  # noqa: E402

TITLE = "## Hydrodynamics: rigid-disk drag and the choice of ε"
RINGS = (4, 6, 8, 12, 16)
RATIOS = (0.25, 0.3, 0.35, 0.4, 0.5, 0.75, 1.0)
EXTENDED_RINGS = (20, 24)
EXTENDED_RATIOS = (0.3, 0.4, 0.5)


def smallest_mobility_eigenvalues(ratios, n_rings=12) -> dict[float, float]:
    mesh = disk_mesh(n_rings)
    return {c: float(np.linalg.eigvalsh(mobility_matrix(mesh.points, c * mesh.spacing))[0])
            for c in ratios}


def sheet_spectral_radii(ratios, n_rings=12) -> dict[float, float] | None:
    """Spectral radius of the full sheet right-hand side's Jacobian (1/time) per ratio.

    Paper case E_V = 47, Ca = 0.01, C-shape of amplitude 0.05, by the simulator's own
    nonlinear power iteration (``sim.stability``). Returns None if that part of the
    simulator is unavailable (it belongs to other modules).
    """
    try:
        from sim.initial import initial_shape
        from sim.model import SheetModel
        from sim.params import SheetParams
        from sim.stability import estimate_spectral_radius
    except ImportError as exc:  # pragma: no cover - depends on other modules
        print(f"spectral radius skipped: {exc}")
        return None
    mesh = disk_mesh(n_rings)
    y = np.asarray(initial_shape(mesh, "c-shape", 0.05), dtype=np.float64)
    out = {}
    for c in ratios:
        model = SheetModel(mesh, SheetParams(ev=47.0, ca=0.01), epsilon=c * mesh.spacing)
        est = estimate_spectral_radius(model.rhs, 0.0, y, rtol=1e-3, max_iter=400, rng=0)
        out[c] = float(est.raw)
    return out


def pct(x: float) -> str:
    return f"{100 * x:+.2f}%"


def table_markdown(rows) -> str:
    out = ["| n_rings | N | h | ε/h | broadside F | error | edgewise F | error |",
           "|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        mark = " **(default)**" if r["eps_over_h"] == EPSILON_OVER_H else ""
        out.append(f"| {r['n_rings']} | {r['n_nodes']} | {r['h']:.4f} | {r['eps_over_h']:g}{mark} | "
                   f"{r['broadside']:.4f} | {pct(r['err_broadside'])} | {r['edgewise']:.4f} | "
                   f"{pct(r['err_edgewise'])} |")
    return "\n".join(out)


def monotone(rows, ratio, key) -> bool:
    err = [abs(r[key]) for r in sorted(rows, key=lambda r: r["n_rings"]) if r["eps_over_h"] == ratio]
    return all(b < a for a, b in zip(err, err[1:]))


def fitted_order(rows, ratio, key) -> float:
    sel = [r for r in rows if r["eps_over_h"] == ratio]
    return float(np.polyfit(np.log([r["h"] for r in sel]),
                            np.log([abs(r[key]) for r in sel]), 1)[0])


def section(rows, lam, rho, seconds: float, extended: bool) -> str:
    by = {(r["n_rings"], r["eps_over_h"]): r for r in rows}
    d12 = by[(12, EPSILON_OVER_H)]
    if rho is None:
        rho = {c: float("nan") for c in lam}
    lam_rows = "\n".join(f"| {c:g} | {lam[c]:.4f} | {rho[c]:.0f} | {rho[c] / rho[EPSILON_OVER_H]:.2f} | "
                         f"{2 / rho[c]:.2e} |" for c in sorted(lam))
    mono = ", ".join(f"{c:g}: {'yes' if monotone(rows, c, 'err_broadside') else 'no'}/"
                     f"{'yes' if monotone(rows, c, 'err_edgewise') else 'no'}" for c in RATIOS)
    orders = ", ".join(f"{c:g}: {fitted_order(rows, c, 'err_broadside'):.2f}/"
                       f"{fitted_order(rows, c, 'err_edgewise'):.2f}"
                       for c in RATIOS if monotone(rows, c, 'err_broadside'))
    return f"""\
Rigid translation of the flat unit disk (`sim.disk_mesh(n_rings)`), regularized Stokeslets
(Cortez–Fauci–Medovikov 2005 blob, η = 1): solve `M f = U` with `U` the unit velocity at
every node (`sim.validation.rigid_disk_drag`) and compare `|Σ f|` with the exact Stokes drags
16 ηaU (broadside, along the normal z) and 32/3 ηaU (edgewise, in plane). h is
`Mesh.spacing` (mean edge length); error = F / F_exact − 1.

{table_markdown(rows)}

Do the errors fall monotonically with refinement (broadside/edgewise, over all the
n_rings listed for that ε/h)? ε/h = {mono}.
Fitted orders (slope of log|error| against log h, broadside/edgewise) where both are
monotone: {orders}. (At ε/h = 0.4 the broadside order is inflated by the error's
sign change between n_rings 20 and 24 when the extended rows are included; over
n_rings 4–12 it is {fitted_order([r for r in rows if r['n_rings'] <= 12], EPSILON_OVER_H, 'err_broadside'):.2f}.)

Stiffness side of the choice: a smaller ε makes the sheet's equations stiffer. ρ is the
spectral radius of the Jacobian of the full right-hand side (elastic forces through the
mobility, plus the shear) on the paper's mesh, paper case E_V = 47, Ca = 0.01, a C-shape of
amplitude 0.05, by nonlinear power iteration (`sim.stability.estimate_spectral_radius`);
2/ρ is forward Euler's step limit, and RKC's cost per unit time grows as √ρ. λ_min(M),
the mobility of the most oscillatory force pattern, is shown for comparison: it grows
faster than ρ as ε shrinks.

| ε/h | λ_min(M), n_rings = 12 | ρ (units of γ̇) | ρ / ρ(default) | 2/ρ |
|---:|---:|---:|---:|---:|
{lam_rows}

**Choice: `default_epsilon(mesh) = {EPSILON_OVER_H:g} · mesh.spacing`** (`sim.hydro.EPSILON_OVER_H`).
At the paper's resolution (n_rings = 12) it gives broadside {pct(d12['err_broadside'])} and
edgewise {pct(d12['err_edgewise'])}, inside the required 3% and 7% with margin, and both
errors fall monotonically with refinement. Why not the others:
- ε/h = 0.5 (a throw-away prototype's value) is {rho[EPSILON_OVER_H] / rho[0.5]:.2f}× less stiff
  (√ that ≈ {np.sqrt(rho[EPSILON_OVER_H] / rho[0.5]):.2f}× fewer RKC evaluations) but leaves the
  edgewise error at {pct(by[(12, 0.5)]['err_edgewise'])}, within {7 - 100 * by[(12, 0.5)]['err_edgewise']:.1f} points of the 7% bound, and the
  broadside at {pct(by[(12, 0.5)]['err_broadside'])}; larger ε/h is worse for both drags (the blob
  thickens the disk). We take the accuracy: the broadside (normal) resistance is what
  opposes the out-of-plane flapping this simulator is for.
- ε/h = 0.3 balances the two errors best ({pct(by[(12, 0.3)]['err_broadside'])},
  {pct(by[(12, 0.3)]['err_edgewise'])}) but is {rho[0.3] / rho[EPSILON_OVER_H]:.2f}× stiffer than the
  default, and its broadside error converges slowly (order
  {fitted_order(rows, 0.3, 'err_broadside'):.2f}).
- ε/h = 0.35 sits where the broadside error changes sign: it is small but does not shrink
  with refinement; ε/h = 0.25 misses the 3% broadside bound at n_rings = 12
  ({pct(by[(12, 0.25)]['err_broadside'])}).

The broadside error is a sum of two opposite parts: the node quadrature of the traction,
which is singular at the rim (∝ (1 − r²)^(−1/2)), underestimates the drag; the blob, which
smears each force over ~ε, overestimates it (consistent with the signs in the table: small ε/h
under-, large over-estimates). At ε/h = 0.4 they nearly cancel on these
meshes{', and the error crosses zero near n_rings = 24 (see the extended rows)' if extended else ''};
the edgewise error has no such cancellation and decreases at order ≈ 1. The tests
(`tests/test_hydro.py`) check the n_rings = 12 drags at the default ε, monotone decrease
with a fitted order > 0.5 over n_rings 4, 6, 8, 12 at ε/h = {EPSILON_OVER_H:g} and 1.0, the mobility's
symmetry and positive definiteness, and the far field: a single regularized Stokeslet
approaches the Oseen tensor with relative error ∝ (ε/r)² (fitted slope −2 ± 0.05, and
the leading coefficient (ε²/r²)[f/2 − 3/2 (f·r̂)r̂]/(8πr) itself).

Produced by `python benchmarks/hydro_validation_table.py{' --extended' if extended else ''}`
(when and on what machine: docs/notes/runs.md).
"""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--extended", action="store_true", help="add n_rings 20 and 24 (slow)")
    ap.add_argument("--no-write", action="store_true", help="print only")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    rows = drag_error_table(RINGS, RATIOS)
    if args.extended:
        rows += drag_error_table(EXTENDED_RINGS, EXTENDED_RATIOS)
    rows.sort(key=lambda r: (r["eps_over_h"], r["n_rings"]))
    ratios = sorted({0.25, 0.3, EPSILON_OVER_H, 0.5, 1.0})
    lam = smallest_mobility_eigenvalues(ratios)
    rho = sheet_spectral_radii(ratios)
    seconds = time.perf_counter() - t0
    print(table_markdown(rows))
    print("lambda_min(M):", {c: round(v, 4) for c, v in lam.items()})
    print("spectral radius:", rho and {c: round(v, 1) for c, v in rho.items()})
    print(f"exact: broadside {DISK_DRAG_BROADSIDE}, edgewise {DISK_DRAG_EDGEWISE:.6f}; {seconds:.1f} s")
    if not args.no_write:
        path = ROOT / "docs" / "validation.md"
        replace_section(path, TITLE, section(rows, lam, rho, seconds, args.extended))
        log_run("docs/validation.md", TITLE,
                f"{seconds:.0f} s, {os.cpu_count()} cores, load average "
                f"{os.getloadavg()[0]:.1f}")
        print(f"wrote {TITLE!r} in {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
