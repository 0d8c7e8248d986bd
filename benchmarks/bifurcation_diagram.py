"""The paper's Fig. 3a (and Fig. 2d) from docs/results/bifurcation.csv, and the claims checked.

The table comes from one command (resumable; rerun it to finish a cut-short sweep)::

    nice -n 5 sheetlab sweep docs/results/bifurcation.toml \\
        --out docs/results/bifurcation.csv --jobs 2

and the unstable branch from ``python benchmarks/unstable_branch.py``. This
script only reads them: it draws docs/results_bifurcation.png (Δz against E_V)
and docs/results_bifurcation_kappa.png (max |a κ| against E_V, Fig. 2d) and
writes the "## Bifurcation diagram (Fig. 3a)" section of docs/results.md,
including each of the paper's claims beside the value measured here.

Usage::

    python benchmarks/bifurcation_diagram.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _docs import replace_section  # noqa: E402

from sheetlab.plot_bifurcation import plot_bifurcation  # noqa: E402
from sheetlab.plots import new_axes, save_figure  # noqa: E402
from sheetlab.sweep_spec import load_sweep_spec  # noqa: E402

RESULTS = ROOT / "docs" / "results.md"
RESULTS_HEADER = "# Scientific results\n"
TABLE = ROOT / "docs" / "results" / "bifurcation.csv"
SPEC = ROOT / "docs" / "results" / "bifurcation.toml"
UNSTABLE = ROOT / "docs" / "results" / "unstable_branch.csv"
CA_TABLE = ROOT / "docs" / "results" / "ca_check.csv"
SECTION = "## Bifurcation diagram (Fig. 3a)"


def _fmt(v, f="{:.3g}"):
    return "—" if v is None or (isinstance(v, float) and not np.isfinite(v)) else f.format(v)


def _start(row) -> str:
    if row.perturbation == "random":
        return f"random {row.amplitude:g} (seed {row.seed})"
    return f"C Δz0 = {row.amplitude:g}"


def settled_regimes(df: pd.DataFrame) -> pd.DataFrame:
    """Early-stopped rows take the regime they were settled as (``stop_reason``).

    The settle test (two equal 100-unit windows) is stricter about the end of the
    run than :func:`sheetlab.regimes.classify` on the last half, which for a run
    stopped at t = 250 still contains the transient; ``sheetlab.sweep.run_case``
    does the same for new rows.
    """
    df = df.copy()
    st = df.stop_reason.fillna("").astype(str)
    m = st.str.startswith("settled (")
    df.loc[m, "regime"] = st[m].str.extract(r"settled \((.*?)\)")[0]
    df.loc[m, "regime_reason"] = st[m]
    return df


def claims(df: pd.DataFrame) -> list[tuple[str, str, str]]:
    """(claim, paper, measured here) for each claim the table can check."""
    out = []
    done = df[df.status == "complete"]
    flap = done[done.regime == "flapping"]
    evs = np.sort(done.ev.unique())
    if len(flap):
        lo, hi = flap.ev.min(), flap.ev.max()
        below = evs[evs < lo]
        above = evs[evs > hi]
        out.append(("flapping onset (C start)", "14",
                    f"between {below.max():g} and {lo:g}" if below.size else f"≤ {lo:g}"))
        fe = sorted(flap.ev.unique())
        gaps = [e for e in evs if lo < e < hi and e not in fe]
        out.append(("end of flapping", "64",
                    (f"between {hi:g} and {above.min():g}" if above.size else f"≥ {hi:g}")
                    + f"; flapping at E_V {', '.join(f'{e:g}' for e in fe)}"
                    + (f", not at {', '.join(f'{e:g}' for e in gaps)} (" + "; ".join(
                        f"{e:g}: " + ", ".join(sorted(set(done[done.ev == e].regime)))
                        for e in gaps) + ")" if gaps else "")
                    + f"; flapping periods {flap.period.min():.2f}–{flap.period.max():.2f}"))
    else:
        out.append(("flapping onset / end", "14 / 64", "no flapping run in the table yet"))
    rnd = done[done.perturbation == "random"]
    if len(rnd):
        wig = rnd[rnd.regime == "wiggling"]
        flat = rnd[rnd.regime == "flat/rolling"]
        out.append(("random start: flat → wiggling", "22",
                    (f"flat up to {flat.ev.max():g}" if len(flat) else "never flat")
                    + (f", wiggling from {wig.ev.min():g}" if len(wig) else ", no wiggling")))
        leave = rnd[rnd.regime.isin(["reoriented", "tilted"])]
        out.append(("random start: reorientation", "above ~38",
                    f"reoriented/tilted from E_V {leave.ev.min():g} "
                    f"({', '.join(sorted(set(leave.regime)))})" if len(leave) else "none"))
    at47 = flap[np.isclose(flap.ev, 47)]
    any47 = done[np.isclose(done.ev, 47) & (done.perturbation == "c-shape")]
    if len(at47):
        out.append(("flapping period at E_V 47", "≈ 15 (experiment 15.1)",
                    ", ".join(f"{r.period:.2f} ({_start(r)})" for r in at47.itertuples())))
        out.append(("max |aκ| at E_V 47", "≈ 1.0",
                    ", ".join(f"{r.a_kappa_max_late:.2f}" for r in at47.itertuples())))
    elif len(any47):
        out.append(("flapping period at E_V 47", "≈ 15 (experiment 15.1)",
                    "no flapping at 47 here: " + ", ".join(
                        f"{r.regime} ({_start(r)}), period of κ_y over the last half "
                        f"{_fmt(r.period, '{:.2f}')}, max |aκ| {r.a_kappa_max_late:.2f}"
                        for r in any47.itertuples())))
    if len(rnd):
        # random starts have no initial stretch (a C of 0.3 starts 4 % larger: its paraboloid)
        r = rnd[rnd.status == "complete"]
        dev = np.maximum(r.area_ratio_max - 1, 1 - r.area_ratio_min)
        out.append(("area change at Ca 0.01", "< 1 %",
                    f"max |A/A0 − 1| = {100 * dev.max():.2f} % over the {len(r)} random-start "
                    f"runs (regimes {', '.join(sorted(set(r.regime)))}); C starts begin "
                    "stretched by their paraboloid"))
    if len(flap):
        k = flap.gaussian_curvature_min_late
        out.append(("Gaussian curvature in flapping", "≈ −0.1/a², negative",
                    f"min centre K over the last half {k.min():.3f} to {k.max():.3f} /a²"))
        ok = flap.dropna(subset=["marker_period"])
        if len(ok):
            shorter = (ok.period < ok.marker_period).sum()
            out.append(("flapping period < rotation period of a material point", "yes",
                        f"{shorter} of {len(ok)} flapping runs (period {ok.period.min():.2f}–"
                        f"{ok.period.max():.2f}, marker {ok.marker_period.min():.2f}–"
                        f"{ok.marker_period.max():.2f})"))
    if CA_TABLE.exists():
        ca = pd.read_csv(CA_TABLE).sort_values("ca", ascending=False)
        out.append(("smaller Ca: same dynamics, smaller amplitude (E_V 47, C 0.1, "
                    f"{ca.t_end.iloc[0]:g} strain units)", "yes",
                    "; ".join(f"Ca {r.ca:g}: {r.regime}, period {_fmt(r.period, '{:.2f}')}, "
                              f"max |aκ| {r.a_kappa_max_late:.2f}, max Δz "
                              f"{r.delta_z_max_late:.3f}" for r in ca.itertuples())))
    return out


def main() -> int:
    df = settled_regimes(pd.read_csv(TABLE))
    n_spec = len(load_sweep_spec(SPEC).cases())
    unstable = pd.read_csv(UNSTABLE) if UNSTABLE.exists() else None
    ax = plot_bifurcation(df, unstable=unstable)
    ax.set_title(f"{len(df)} of {n_spec} runs, n_rings 8, Ca 0.01", fontsize=9)
    save_figure(ax.figure, ROOT / "docs" / "results_bifurcation")
    ax = plot_bifurcation(df, column="kappa_max", ax=new_axes(figsize=(7.0, 4.4)))
    ax.set_title("Fig. 2d: max |a κ_y| over the final 30 strain units", fontsize=9)
    save_figure(ax.figure, ROOT / "docs" / "results_bifurcation_kappa")

    rows = ["| E_V | start | regime | Δz | deflection | max \\|aκ_y\\| | period | marker period "
            "| final normal | t reached | stop | wall (s) | status |",
            "|---:|---|---|---:|---:|---:|---:|---:|---|---:|---|---:|---|"]
    for r in df.sort_values(["ev", "perturbation", "amplitude", "seed"]).itertuples():
        reg = r.regime + (f" ({r.regime_reason})" if isinstance(r.regime_reason, str)
                          and r.regime_reason else "")
        normal = (f"({r.normal_x_final:+.2f}, {r.normal_y_final:+.2f}, {r.normal_z_final:.2f})"
                  if np.isfinite(r.normal_z_final) else "—")
        per = _fmt(r.period, "{:.2f}") if r.period_ok is True or r.period_ok == "True" else "—"
        stop = "early" if isinstance(r.stop_reason, str) and r.stop_reason else ""
        rows.append(f"| {r.ev:g} | {_start(r)} | {reg[:70]} | {_fmt(r.delta_z, '{:.2e}')} | "
                    f"{_fmt(r.deflection, '{:.2e}')} | {_fmt(r.kappa_max, '{:.3f}')} | {per} | "
                    f"{_fmt(r.marker_period, '{:.2f}')} | {normal} | {r.t_reached:.0f} | {stop} | "
                    f"{r.wall_s:.0f} | {r.status} |")
    cl = ["| claim | paper | here |", "|---|---|---|"]
    cl += [f"| {a} | {b} | {c} |" for a, b, c in claims(df)]
    un = ""
    if unstable is not None:
        un = ("\n\nUnstable branch (`python benchmarks/unstable_branch.py`, C start probed for "
              "at most `t_probe` strain units, \"flaps\" = max |aκ_y| > 0.5 with both signs "
              "within 20 units and not before `probe_t_min`; bisection to 10 % relative):\n\n"
              "| E_V | Δz0 decays | Δz0 flaps | probes | probe_t_min | wall (s) | note |\n"
              "|---:|---:|---:|---:|---:|---:|---|\n"
              + "\n".join(f"| {r.ev:g} | {_fmt(r.dz0_low, '{:.2e}')} | "
                          f"{_fmt(r.dz0_high, '{:.2e}')} | {r.n_probes} | "
                          f"{_fmt(getattr(r, 'probe_t_min', np.nan), '{:g}')} | "
                          f"{r.wall_s:.0f} | {r.note if isinstance(r.note, str) else ''} |"
                          for r in unstable.itertuples()))
    wall = df.wall_s.sum()
    body = f"""Command: `nice -n 5 sheetlab sweep docs/results/bifurcation.toml --out
docs/results/bifurcation.csv --jobs 1` with the spec's mesh then set to n_rings 8, RKC tol
1e-3 (the run predates the spec's `[fidelity]` table, which now picks the mesh), then
`python benchmarks/bifurcation_diagram.py`. **n_rings 8 is not resolved for the regime**:
its C mode is linearly unstable from E_V 13 (n_rings 12: 18.9), so random starts flap at
17–20 where n_rings 12 and 16 stay flat; the regimes at two finer meshes are in "Fidelity per
question", the claims with error bars in "Claims against the paper, with error bars".
The specification is the issue's full grid: {n_spec} runs (21 E_V from 5 to 80; random
starts 1e-4 a with seeds 0 and 1; C shapes Δz0 = 0.02, 0.1, 0.3 a; Ca 0.01; n_rings 8;
RKC tol 1e-3; 800 strain units with early stop once the regime is settled). **The table
holds {len(df)} of the {n_spec} runs** ({wall / 3600:.2f} CPU-hours of integration on 2
cores shared with ~5 other jobs, load average 6–10): the E_V values are listed
coarse-to-fine in the spec, so the rows present span the range; rerunning the same command
resumes and fills in the rest.

Columns: Δz = max over the final 30 strain units of max z − min z (the paper's late Δz; a
rigidly tilted flat disk has Δz > 0); deflection = the same for the distance from the
best-fit plane (the shape alone); regime by `sheetlab.regimes.classify` (criteria in its
docstring: failed, reoriented |n_z| < 0.5, flat deflection < 1e-3, wiggling = odd
azimuthal modes carry > 50 % of the deflection, tilted > 0.01, flapping = periodic C with
κ_y of both signs, else irregular); "early" = ended once `sheetlab.regimes.settled`
(two 100-unit windows alike, tilt extrapolated to t = 800 still invisible).

![Fig. 3a: late Δz against E_V](results_bifurcation.png)

![Fig. 2d: max |a κ| against E_V](results_bifurcation_kappa.png)

The paper's claims beside the values measured here (n_rings 8 only):

{chr(10).join(cl)}

{chr(10).join(rows)}{un}
"""
    replace_section(RESULTS, SECTION, body, header=RESULTS_HEADER)
    print(f"bifurcation_diagram: {len(df)} runs -> {RESULTS}")
    for a, b, c in claims(df):
        print(f"  {a}: paper {b}; here {c}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
