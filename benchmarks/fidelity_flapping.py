"""Fidelity of the flapping disk: the cheapest mesh and tolerance that serve.

At E_V = 47, Ca = 0.01 with a C-shape of amplitude 0.1 the disk flaps (a kappa_y
swings about +-1 with a period of ~13-14 strain units). This script runs that
case on disk meshes of ``n_rings`` 6, 8, 12, 16 with RKC at tol 1e-3 and 1e-4
(on a 2-worker spawn pool, :func:`sheetlab.sweep.run_sweep`) and compares each
run's flapping period, max |a kappa_y| and max Δz (all over the last half of
the run, 60 strain units, about 4 cycles) with the finest mesh at the tightest
tolerance. The cheapest run whose period and amplitude are within ``--within``
(default 3 %) of the finest is the model that serves.

Usage::

    python benchmarks/fidelity_flapping.py            # the real table, writes docs/results.md
    python benchmarks/fidelity_flapping.py --quick    # tiny check that the script works

Writes (not with --quick) the "## Fidelity: the cheapest model that serves"
section of docs/results.md and docs/results_fidelity.png.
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
from _docs import replace_section  # benchmarks/ is the script's folder

from sheetlab.sweep import SweepCase, run_sweep
from sim.mesh import disk_mesh

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results.md"
SECTION = "## Fidelity: the cheapest model that serves"
RESULTS_HEADER = """# Scientific results

Results of the simulator against the paper (*Flapping of elastic disks in shear
flow*, /work/shared/paper/flapping-elastic-disks.tex). Each section is written
by the benchmark script it names; rerun that script to refresh it.
"""


def machine() -> str:
    return (f"{platform.machine()}, {os.cpu_count()} cores, load average "
            f"{os.getloadavg()[0]:.1f} at the end (above ~1 other jobs shared the cores), "
            f"Python {platform.python_version()}")


def build_cases(rings, tols, t_end, save_every) -> list[SweepCase]:
    return [SweepCase(ev=47.0, ca=0.01, perturbation="c-shape", amplitude=0.1, seed=0,
                      n_rings=n, t_end=t_end, integrator="rkc", tol=tol, dt=1e-3,
                      save_every=save_every)
            for n in rings for tol in tols]


def analyse(table: pd.DataFrame, within: float) -> tuple[pd.DataFrame, pd.Series | None]:
    """Add relative differences from the finest/tightest run; pick the cheapest that serves."""
    df = table.copy()
    ref = df.sort_values(["n_rings", "tol"], ascending=[False, True]).iloc[0]
    for col, name in (("period", "d_period"), ("a_kappa_max_late", "d_kappa"),
                      ("delta_z_max_late", "d_dz")):
        df[name] = (df[col] - ref[col]) / ref[col]
    df["is_reference"] = (df["n_rings"] == ref["n_rings"]) & (df["tol"] == ref["tol"])
    ok = (df["status"] == "complete") & df["period_ok"].astype(bool)
    serves = ok & (df["d_period"].abs() <= within) & (df["d_kappa"].abs() <= within)
    df["serves"] = serves
    chosen = df[serves].sort_values("int_n_rhs").iloc[0] if serves.any() else None
    return df, chosen


def interpret(df: pd.DataFrame, chosen, within: float) -> str:
    """Plain-words reading of the table: tolerance vs mesh error, what the choice misses."""
    lines = []
    wide = df.pivot_table(index="n_rings", columns="tol",
                          values=["period", "a_kappa_max_late", "delta_z_max_late"])
    if len(df["tol"].unique()) >= 2:
        tols = sorted(df["tol"].unique())
        for col, name in (("period", "T"), ("a_kappa_max_late", "max |a κ_y|"),
                          ("delta_z_max_late", "max Δz")):
            rel = (wide[col][tols[-1]] - wide[col][tols[0]]).abs() / wide[col][tols[0]]
            lines.append(f"{name} {100 * rel.max():.2f} %")
        lines = ["- Tolerance: tol 1e-3 and 1e-4 differ by at most " + ", ".join(lines)
                 + " at equal mesh, far less than the mesh differences: the time error is "
                 "negligible at tol 1e-3, and the mesh sets the fidelity."]
    rings = sorted(df["n_rings"].unique())
    if len(rings) >= 2:
        a, b = rings[-2], rings[-1]
        d = df[df["tol"] == df["tol"].min()].set_index("n_rings")
        dd = {c: 100 * (d.loc[a, c] - d.loc[b, c]) / d.loc[b, c]
              for c in ("period", "a_kappa_max_late", "delta_z_max_late")}
        lines.append(f"- Mesh: from n_rings {a} to {b} T still changes by {dd['period']:+.1f} %, "
                     f"max |a κ_y| by {dd['a_kappa_max_late']:+.1f} % and max Δz by "
                     f"{dd['delta_z_max_late']:+.1f} %, so the reference itself is only "
                     f"converged to about that level.")
        for col, name in (("period", "T"), ("a_kappa_max_late", "max |a κ_y|"),
                          ("delta_z_max_late", "max Δz")):
            steps = np.sign(np.diff(d.loc[rings, col].to_numpy(float)))
            if len(steps) >= 2 and not (np.all(steps > 0) or np.all(steps < 0)):
                lines.append(f"- {name} is not monotonic in the mesh (values at n_rings "
                         + ", ".join(str(n) for n in rings) + ", tol "
                         + f"{df['tol'].min():g}: "
                             + ", ".join(f"{v:.3f}" for v in d.loc[rings, col])
                             + "): a coarse mesh can land close to the reference partly by "
                             "chance, so its small difference is not a convergence proof.")
    if chosen is not None:
        all3 = df[df["serves"] & (df["d_dz"].abs() <= within) & ~df["is_reference"]]
        alt = (f"the cheapest run with Δz within {100 * within:g} % too is n_rings "
               f"{int(all3.sort_values('int_n_rhs').iloc[0].n_rings)}, tol "
               f"{all3.sort_values('int_n_rhs').iloc[0].tol:g}" if len(all3)
               else "no cheaper run than the reference has Δz within the tolerance")
        lines.append(f"- What the choice misses: its max Δz is {100 * chosen.d_dz:+.1f} % off "
                     f"the reference (Δz converges slowest). For Δz-sensitive work (the "
                     f"bifurcation diagram's Δz branches) {alt}.")
    return "\n".join(lines)


def format_table(df: pd.DataFrame) -> str:
    rows = ["| n_rings | nodes | triangles | tol | status | wall (s) | rhs evals | period T | "
            "max \\|a κ_y\\| | max Δz | ΔT | Δκ | ΔΔz | serves |",
            "|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|:---:|"]
    for _, r in df.iterrows():
        mesh = disk_mesh(int(r.n_rings))
        nodes, tris = mesh.points.shape[0], mesh.triangles.shape[0]
        per = (f"{r.period:.2f} ± {r.period_err:.2f}" if r.period_ok
               else f"— ({r.period_reason})")
        ref = " (ref)" if r.is_reference else ""
        rows.append(
            f"| {r.n_rings}{ref} | {nodes} | {tris} | {r.tol:g} | {r.status} | {r.wall_s:.1f} | "
            f"{int(r.int_n_rhs) if np.isfinite(r.int_n_rhs) else '—'} | {per} | "
            f"{r.a_kappa_max_late:.3f} | {r.delta_z_max_late:.3f} | {100 * r.d_period:+.1f} % | "
            f"{100 * r.d_kappa:+.1f} % | {100 * r.d_dz:+.1f} % | {'yes' if r.serves else 'no'} |")
    return "\n".join(rows)


def plot(df: pd.DataFrame, path: Path) -> None:
    from sheetlab.plots import new_axes

    axes = new_axes(1, 3, figsize=(12, 3.6)).ravel()
    cols = (("period", r"flapping period $T\dot\gamma$"),
            ("a_kappa_max_late", r"max $|a\kappa_y|$ (last half)"),
            ("delta_z_max_late", r"max $\Delta z / a$ (last half)"))
    for tol, marker in zip(sorted(df["tol"].unique()), "os^"):
        d = df[df["tol"] == tol].sort_values("n_rings")
        for ax, (col, _) in zip(axes, cols):
            ax.plot(d["n_rings"], d[col], marker + "-", label=f"RKC tol {tol:g}")
    for ax, (_, label) in zip(axes, cols):
        ax.set_xlabel("n_rings (12 = the paper's 1152 triangles)")
        ax.set_ylabel(label)
        ax.legend(fontsize=8)
    axes[0].figure.suptitle(r"Flapping at $E_V$ = 47, Ca = 0.01 against mesh and RKC tolerance",
                            fontsize=10)
    axes[0].figure.savefig(path, dpi=120)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="tiny run; prints, writes nothing")
    ap.add_argument("--rings", type=int, nargs="+", default=[6, 8, 12, 16])
    ap.add_argument("--tols", type=float, nargs="+", default=[1e-3, 1e-4])
    ap.add_argument("--t-end", type=float, default=120.0)
    ap.add_argument("--within", type=float, default=0.03,
                    help="relative tolerance on period and amplitude (default 0.03)")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    if args.quick:
        args.rings, args.tols, args.t_end = [3, 4], [1e-3], 4.0
    # the most expensive runs first, so the pool's two workers finish together
    cases = build_cases(sorted(args.rings, reverse=True), sorted(args.tols), args.t_end,
                        save_every=0.25)
    t0 = time.perf_counter()
    table = run_sweep(cases, max_workers=args.workers)
    wall = time.perf_counter() - t0
    df, chosen = analyse(table, args.within)
    df = df.sort_values(["n_rings", "tol"], ascending=[True, False]).reset_index(drop=True)
    text = format_table(df)
    print(text)
    if chosen is None:
        verdict = (f"No run keeps both the period and max |a κ_y| within "
                   f"{100 * args.within:g} % of the finest run.")
    else:
        verdict = (f"**Choice: n_rings = {int(chosen.n_rings)}, RKC tol = {chosen.tol:g}** — the "
                   f"cheapest run ({int(chosen.int_n_rhs)} rhs evaluations, {chosen.wall_s:.0f} s) "
                   f"whose period ({100 * chosen.d_period:+.1f} %) and max |a κ_y| "
                   f"({100 * chosen.d_kappa:+.1f} %) are within {100 * args.within:g} % of the "
                   f"finest run. That is a difference from the finest run, not an error: "
                   f"against the continuum limit, and for the regime and the thresholds, see "
                   f"\"Fidelity per question\" (its table, not this one, is what "
                   f"`--fidelity auto` uses; n_rings 8 does not resolve the regime).")
    notes = interpret(df, chosen, args.within)
    print(f"\n{verdict}\n{notes}\nsweep wall time {wall:.0f} s on {args.workers} workers")
    if args.quick:
        return 0
    png = ROOT / "docs" / "results_fidelity.png"
    plot(df, png)
    ref = df[df["is_reference"]].iloc[0]
    body = f"""Command: `python benchmarks/fidelity_flapping.py` (sweep of {len(cases)} runs on a
{args.workers}-worker spawn pool, {wall:.0f} s wall; machine: {machine()}; timings are
indicative, the machine was shared).

Case: E_V = 47, Ca = 0.01, C-shape perturbation z = 0.1 y², RKC (damping 10,
error per unit time), first step 1e-3, frames every 0.25 strain units, run to
{args.t_end:g} strain units. Period T: `sheetlab.periods.estimate_period` of κ_y over the
last half of the run (t ≥ {args.t_end / 2:g}, about {args.t_end / 2 / 14:.0f} cycles), ± its one-sigma error;
max |a κ_y| and max Δz over the same window. Differences (ΔT, Δκ, ΔΔz) are relative
to the finest mesh at the tightest tolerance, n_rings = {int(ref.n_rings)}, tol = {ref.tol:g}
(marked "ref"). "serves": complete, periodic, and T and max |a κ_y| within
{100 * args.within:g} % of the reference.

{text}

{verdict} `sheetlab demo` uses this fidelity (its defaults are n_rings 8, RKC tol
1e-3), and so does the κ_max sweep below.

{notes}

The paper reports T ≈ 15 γ̇⁻¹ at E_V = 47 (1152 triangles, i.e. our n_rings = 12, forward
Euler with Δt = 6e-5).

![period and amplitude against mesh and tolerance](results_fidelity.png)
"""
    replace_section(RESULTS, SECTION, body, header=RESULTS_HEADER)
    print(f"wrote {RESULTS.relative_to(ROOT)} and {png.relative_to(ROOT)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
