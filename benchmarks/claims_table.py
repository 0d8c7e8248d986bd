"""The paper's claims against the model, each with its error, its finest mesh and the measured reason.

Reads only the result tables (run the scripts that make them first):
``docs/results/period_extrapolations.csv`` (benchmarks/fidelity_table.py),
``differences.csv``, ``bifurcation.csv`` (n_rings 8), ``bifurcation_meshes.csv``
(n_rings 12 and 16, ``sheetlab sweep docs/results/bifurcation_meshes.toml``),
``unstable_branch.csv`` / ``unstable_branch_probes.csv``
(benchmarks/unstable_branch.py), ``stability_thresholds.csv``, and writes the
"## Claims against the paper, with error bars" section of docs/results.md.

Usage::

    python benchmarks/claims_table.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _docs import replace_section  # noqa: E402

RES = ROOT / "docs" / "results"
RESULTS = ROOT / "docs" / "results.md"
SECTION = "## Claims against the paper, with error bars"


def _read(name):
    p = RES / name
    return pd.read_csv(p) if p.exists() else None


def _random_regimes() -> pd.DataFrame:
    tabs = [t for t in (_read("bifurcation.csv"), _read("bifurcation_meshes.csv")) if t is not None]
    d = pd.concat(tabs, ignore_index=True)
    return d[(d.perturbation == "random") & (d.amplitude == 1e-4) & (d.ca == 0.01)]


def _boundary(r: pd.DataFrame, below: str, above: str) -> str:
    """Bracket of the E_V where the label changes from ``below`` to ``above`` on one mesh."""
    r = r.sort_values("ev")
    lo = r[r.regime == below].ev
    hi = r[r.regime == above].ev
    if lo.empty or hi.empty:
        return "—"
    a = lo.max()
    b = hi[hi > a].min() if (hi > a).any() else np.nan
    if not np.isfinite(b):
        return f"> {a:g}"
    between = sorted(set(r[(r.ev > a) & (r.ev < b)].regime))
    return (f"{(a + b) / 2:g} ± {(b - a) / 2:g}" + (f" (between: {', '.join(between)})"
                                                    if between else ""))


def rows() -> list[tuple[str, str, str, str, str]]:
    out = []
    ex = _read("period_extrapolations.csv")
    dif = _read("differences.csv")
    if ex is not None and dif is not None:
        for q, paper, col in (("period", "≈ 15 (experiment 15.1)", "period"),
                              ("amplitude", "≈ 1.0 (experiment 1.0)", "kappa_max")):
            v = ex[ex.quantity == q].limit.to_numpy()
            m, sd = float(np.median(v)), float(np.std(v, ddof=1))
            per = dif[(dif.group == "period") & (dif.ca == 0.01) & (dif.eps_fixed == 0)
                      & (dif.triangulation == "rings") & (dif.dz0 == 0.1)]
            p12 = per[per.n_rings == 12].set_index("eps_over_h")[col]
            name = "flapping period at E_V 47" if q == "period" else \
                "flapping amplitude max |aκ_y| at E_V 47"
            ref = 15.0 if q == "period" else 1.0
            out.append((name, paper,
                        f"{m:.2f} ± {sd:.2f} (continuum limit; range {v.min():.2f}–"
                        f"{v.max():.2f} over {v.size} extrapolations)",
                        f"{int(per.n_rings.max())} (ε/h 0.4), 16 (ε/h 0.2, 0.8)",
                        f"{100 * (m / ref - 1):+.1f} % = {(m - ref) / sd:+.1f} sd; at the paper's "
                        f"mesh (n_rings 12) ε/h 0.2 / 0.4 / 0.8 give {p12.get(0.2, np.nan):.2f} / "
                        f"{p12.get(0.4, np.nan):.2f} / {p12.get(0.8, np.nan):.2f}: the "
                        "unstated ε moves it more than the mesh"))
    r = _random_regimes()
    meshes = sorted(r.n_rings.unique())
    cells = [f"n_rings {n}: {_boundary(r[r.n_rings == n], 'flat/rolling', 'wiggling')}"
             for n in meshes]
    fine = [n for n in meshes if n > 8 and (r.n_rings == n).any()]
    th = _read("stability_thresholds.csv")
    if th is not None and "eps_over_h" in th:   # the mesh series at the default eps/h
        th = th[(th.kind == "continuum") | (th.eps_over_h.round(6) == 0.4)]
    s_thr = "" if th is None else "; the Floquet S threshold is " + ", ".join(
        f"{v:.1f} (n_rings {n})" for n, v in th[(th.kind == "shape") & (th.name == "S")]
        .sort_values("n_rings")[["n_rings", "ev_cross"]].itertuples(index=False))
    out.append(("random start: flat → wiggling", "22", "; ".join(cells),
                f"{max(fine) if fine else 8}",
                "n_rings 8 flaps at 17–20 (its C mode is linearly unstable from E_V 13.0); "
                "the boundary moves with the mesh as the S threshold does" + s_thr
                + " (not converged: no continuum value); per E_V agreement of the meshes: "
                "docs/results/bifurcation_meshes_agreement.csv"))
    ro = r[r.normal_z_final < 0.5]
    out.append(("random start: reorientation", "above ~38",
                "|n_z| < 0.5 at the end only at " + ", ".join(
                    f"E_V {e:g} (n_rings {int(n)}, seed {int(s)})"
                    for e, n, s in ro[["ev", "n_rings", "seed"]].itertuples(index=False)),
                f"{int(r.n_rings.max())} (E_V ≤ 38), 8 (above)",
                "from E_V 47 on n_rings 8 the runs tilt (a round-off-seeded odd mode of the "
                "flapping orbit), reorienting fully only at 74–80"))
    ub, up = _read("unstable_branch.csv"), _read("unstable_branch_probes.csv")
    if ub is not None:
        br = ub[ub.dz0_low.notna()]
        txt = ("brackets on n_rings 8 at E_V " + ", ".join(f"{e:g}" for e in br.ev)
               + "; none reached from 0.3 at E_V ≤ 10")
        if up is not None:
            for (ev, n), g in up.groupby(["ev", "n_rings"]):
                txt += (f"; n_rings {n}, E_V {ev:g}, probes "
                        + "/".join(f"{t:g}" for t in g.t_probe) + ": "
                        + ", ".join(f"[{a:.3g}, {b:.3g}]" for a, b in zip(g.dz0_low, g.dz0_high))
                        + f" → {g.verdict.iloc[0]} (drift {g.drift.iloc[0]:.2g} per strain)")
        out.append(("flapping onset, C start (unstable branch)", "14", txt,
                    str(int(up.n_rings.max())) if up is not None else "8",
                    "at E_V 14–17 on n_rings 8 the bracket follows the C growth over a 300-unit "
                    "probe (issue 20: d ln Δz0 / dσ_C ≈ −280; a probe effect); a branch is one whose bracket does not move with "
                    "the probe (sheetlab.unstable.probe_independence)"))
    if th is not None:
        s = th[th.kind == "shape"]
        per_mesh = "; ".join(
            f"{name}: " + " / ".join(f"{v:.1f}" for v in s[s.name == name].sort_values(
                "n_rings").ev_cross) + f" (n_rings {' / '.join(str(n) for n in sorted(s[s.name == name].n_rings))})"
            for name in ("S", "M", "C"))
        lim = th[th.kind == "continuum"].set_index("name") if "ev_err" in th else None
        cont = ""
        if lim is not None and "S" in lim.index:
            r = lim.loc["S"]
            cont = (f"; h → 0: S {r.ev_cross:.1f} ± {r.ev_err:.1f} (σ-based {r.ev_lo:.1f}–"
                    f"{r.ev_hi:.1f}); M and C: lower bounds only (the finest mesh's values; "
                    "their series are not in the asymptotic range)")
        out.append(("linear thresholds M1 (S), M2 (M), M3 (C)", "22, 38, 48", per_mesh + cont,
                    str(int(s.n_rings.max())),
                    "the thresholds rise with refinement at order ≈ 0.45 (the edge-singular "
                    "traction smoothed over ε ∝ h) and the C threshold runs away (σ_C hardly "
                    "depends on E_V, so small discretization shifts move it far); with a "
                    "plate's Poisson ratio 0.5 instead of the dihedral energy's ≈ −0.25 the "
                    "onsets move to much lower E_V (docs/results.md, 'Floquet stability')"))
    if dif is not None:
        end = dif[(dif.group == "end") & (dif.triangulation == "rings")]
        ok = end[end.period_ok.astype(str) == "True"]
        finest = int(end.n_rings.max())
        e16 = ok[ok.n_rings == finest]
        out.append(("end of flapping", "64",
                    f"symmetric orbit periodic to ≥ {e16.ev.max():g} on n_rings {finest} "
                    f"(runs of {e16.t_end.max():g} strain units only)", str(finest),
                    "the end seen in 800-unit runs is where the odd (tilt) mode grown from "
                    "round-off shows (σ > ~0.036), which is a discretization property at "
                    "n_rings ≤ 16"))
    b8 = _read("bifurcation.csv")
    if b8 is not None:
        rr = b8[b8.perturbation == "random"]
        out.append(("area change at Ca 0.01", "< 1 %",
                    f"max |A/A0 − 1| = {100 * max(1 - rr.area_ratio_min.min(), rr.area_ratio_max.max() - 1):.2f} % "
                    f"over {len(rr)} random starts", "8", "—"))
    return out


def report() -> str:
    lines = ["Command: `python benchmarks/claims_table.py` (reads the tables named in each "
             "row; rerun after any of them changes). \"ours\" is the model's value with its "
             "error (period and amplitude: median ± sd over the extrapolations h → 0 of "
             "`benchmarks/fidelity_table.py`; regime boundaries: the midpoint ± half the gap "
             "between the E_V run), \"finest mesh\" the finest n_rings behind it.", "",
             "| claim | paper | ours ± error | finest mesh | where they differ: the measured "
             "reason |", "|---|---|---|---|---|"]
    lines += ["| " + " | ".join(str(c).replace("|", "\\|") for c in row) + " |"
              for row in rows()]
    return "\n".join(lines)


def main() -> int:
    text = report()
    replace_section(RESULTS, SECTION, text, header="# Scientific results\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
