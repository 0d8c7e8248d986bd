"""The paper's Fig. 2d: max |a kappa| and Δz against E_V with a C-shape perturbation.

Runs E_V in {5, 10, 14, 18, 24, 30, 38, 47, 55, 64, 75} (Ca = 0.01, C-shape
z = 0.1 y**2) with :func:`sheetlab.sweep.run_sweep` on a 2-worker spawn pool at
the fidelity chosen by ``benchmarks/fidelity_flapping.py``, classifies every
run from its reduced record (:func:`classify`), plots max |a kappa_y| against
E_V with the experimental band 24-59 (:func:`sheetlab.plots.plot_kappa_max_vs_ev`)
and writes the "## Flapping range: κ_max against E_V" section of
docs/results.md and docs/results_kappa_max_vs_ev.png.

Usage::

    python benchmarks/sweep_kappa_max.py            # the real sweep (~20 min on 2 cores)
    python benchmarks/sweep_kappa_max.py --quick    # tiny check that the script works
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _docs import replace_section
from fidelity_flapping import RESULTS, RESULTS_HEADER, ROOT, machine

from sheetlab.plots import new_axes, plot_kappa_max_vs_ev
from sheetlab.sweep import TILT_VISIBLE, SweepCase, run_sweep

SECTION = "## Flapping range: κ_max against E_V"
#: E_V range where the paper's simulations flap (C-shape start), dashed in the plot
PAPER_SIM_RANGE = (14.0, 64.0)
EVS = (5, 10, 14, 18, 24, 30, 38, 47, 55, 64, 75)

#: max |a kappa_y| over the last half below this: the C shape decayed (it starts at 0.2)
FLAT_KAPPA = 0.05
#: |normal_z| of the best-fit plane below this at some time in the last half:
#: the disk left the flow-gradient plane (reoriented, > ~26 degrees)
REORIENTED_NZ = 0.9
#: |mean a kappa_y| over the last half above this fraction of its max: one-signed
#: (a persistent C), not flapping up and down
ONE_SIGNED = 0.5


def classify(rec) -> str:
    """Regime of one reduced record (a row of a sweep table).

    - ``"blew-up"`` / ``"error"``: the run did not complete;
    - ``"reoriented"``: ``normal_z_min_late < REORIENTED_NZ``;
    - ``"flat/rolling"``: ``a_kappa_max_late < FLAT_KAPPA`` (the C shape decayed);
    - ``"flapping"``: periodic κ_y (``period_ok``) that changes sign (mean over
      the last half below ``ONE_SIGNED`` of its max), i.e. the C flips up and
      down, with the disk still in the flow-gradient plane (tilt below
      ``TILT_VISIBLE`` over the last half);
    - ``"tilted (...)"``: the disk's normal tilted out of the vorticity axis
      (tilt > ``TILT_VISIBLE`` from ``t_tilt`` on) without reorienting; the
      symmetric flapping was lost;
    - ``"other (...)"``: bent but not periodic flapping (the reason says why).
    """
    status = str(rec["status"])
    if status.startswith("blew-up"):
        return "blew-up"
    if status != "complete":
        return "error"
    if rec["normal_z_min_late"] < REORIENTED_NZ:
        return "reoriented"
    if rec["a_kappa_max_late"] < FLAT_KAPPA:
        return "flat/rolling"
    one_signed = abs(rec["a_kappa_mean_late"]) > ONE_SIGNED * rec["a_kappa_max_late"]
    tilted = rec["tilt_max_late"] > TILT_VISIBLE
    if bool(rec["period_ok"]) and not one_signed and not tilted:
        return "flapping"
    if tilted:
        return f"tilted (tilt > {TILT_VISIBLE:g} from t = {rec['t_tilt']:.0f})"
    if one_signed:
        return "other (one-signed bend)"
    return f"other (not periodic: {rec['period_reason']})"


def compare_with_paper(df: pd.DataFrame) -> str:
    """Which sampled E_V agree with the paper's simulated regimes (C-shape start)."""
    lo, hi = PAPER_SIM_RANGE
    ours = df["regime"] == "flapping"
    paper = (df["ev"] >= lo) & (df["ev"] <= hi)
    agree = ours == paper
    lines = [f"- Agreement with the paper's simulated flapping range E_V = {lo:g}–{hi:g}: "
             f"{int(agree.sum())} of {len(df)} sampled E_V."]
    for _, r in df[~agree].iterrows():
        want = "flapping" if lo <= r.ev <= hi else "not flapping"
        lines.append(f"  - E_V = {r.ev:g}: paper {want}, here {r.regime} "
                     f"(max |a κ_y| = {r.a_kappa_max_late:.3f}, max Δz = "
                     f"{r.delta_z_max_late:.3f}, min |n_z| = {r.normal_z_min_late:.3f}).")
    fl = df.loc[ours, "ev"]
    if len(fl):
        below = df.loc[df["ev"] < fl.min(), "ev"]
        above = df.loc[df["ev"] > fl.max(), "ev"]
        onset = (f"between E_V = {below.max():g} and {fl.min():g}" if len(below)
                 else f"at or below E_V = {fl.min():g}")
        end = (f"between E_V = {fl.max():g} and {above.min():g}" if len(above)
               else f"above E_V = {fl.max():g}")
        per = df.loc[ours, "period"]
        lines.append(f"- Onset of flapping {onset} (paper: 14); symmetric periodic flapping "
                     f"over the whole last half ends {end} (paper: 64). Flapping period "
                     f"{per.min():.2f}–{per.max():.2f} strain units across the flapping runs "
                     f"(paper: T ≈ 15 at E_V = 47).")
        exp_lo, exp_hi = 24.0, 59.0
        lines.append(f"- Against the experiments (flapping for E_V = {exp_lo:g}–{exp_hi:g}): "
                     f"flapping here from E_V = {fl.min():g} to {fl.max():g}; sampled E_V inside "
                     f"the experimental band that flap here: "
                     f"{int(((df.ev >= exp_lo) & (df.ev <= exp_hi) & ours).sum())} of "
                     f"{int(((df.ev >= exp_lo) & (df.ev <= exp_hi)).sum())}.")
    return "\n".join(lines)


def tilt_notes(table: pd.DataFrame) -> str:
    """Where the symmetric state's tilt grew out of round-off, how fast, and when it showed."""
    lines = []
    for _, r in table.sort_values(["n_rings", "ev"]).iterrows():
        if np.isfinite(r.tilt_growth_rate) and r.tilt_growth_rate > 0:
            when = (f"visible (> {TILT_VISIBLE:g}) from t = {r.t_tilt:.0f}"
                    if np.isfinite(r.t_tilt) else f"still below {TILT_VISIBLE:g} at the end")
            lines.append(f"- E_V = {r.ev:g}, n_rings {r.n_rings}: the tilt of the normal grew "
                         f"from round-off at σ = {r.tilt_growth_rate:.4f} per strain unit "
                         f"(e-folding {1 / r.tilt_growth_rate:.0f}), {when}; regime over the "
                         f"last half: {r.regime}.")
    if not lines:
        return "- No run's tilt grew measurably out of round-off."
    return "\n".join(lines)


def format_table(df: pd.DataFrame, rings: bool = False) -> str:
    rows = ["| E_V |" + (" n_rings |" if rings else "") + " regime | max \\|a κ_y\\| | mean a κ_y | max Δz | final Δz | period T | "
            "min \\|n_z\\| | max tilt | tilt growth σ | A/A0 range | wall (s) | status |",
            "|---:|" + ("---:|" if rings else "") + "---|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|---|"]
    for _, r in df.iterrows():
        per = f"{r.period:.2f} ± {r.period_err:.2f}" if r.period_ok else f"— ({r.period_reason})"
        sig = f"{r.tilt_growth_rate:.4f}" if np.isfinite(r.tilt_growth_rate) else "—"
        rn = f" {r.n_rings} |" if rings else ""
        rows.append(f"| {r.ev:g} |{rn} {r.regime} | {r.a_kappa_max_late:.3f} | "
                    f"{r.a_kappa_mean_late:+.3f} | {r.delta_z_max_late:.3f} | "
                    f"{r.delta_z_final:.3f} | {per} | {r.normal_z_min_late:.3f} | "
                    f"{r.tilt_max_late:.1e} | {sig} | "
                    f"{r.area_ratio_min:.3f}–{r.area_ratio_max:.3f} | {r.wall_s:.0f} | "
                    f"{r.status} |")
    return "\n".join(rows)


def plot(df: pd.DataFrame, path: Path) -> None:
    axes = new_axes(1, 2, figsize=(10, 3.8)).ravel()
    tab = pd.DataFrame({"ev": df["ev"], "a_kappa_max": df["a_kappa_max_late"],
                        "flapping": df["regime"] == "flapping"})
    plot_kappa_max_vs_ev(tab, ax=axes[0])
    axes[0].set_ylabel(r"max $|a\kappa_y|$ (last half of the run)")
    ev, dz = df["ev"].to_numpy(float), df["delta_z_max_late"].to_numpy(float)
    regime = df["regime"].str.split(" ").str[0].to_numpy()
    axes[1].axvspan(24.0, 59.0, color="0.85", zorder=0, label="experiment flaps")
    styles = {"flapping": ("s", "tab:blue", None), "flat/rolling": ("o", "none", "tab:green"),
              "tilted": ("^", "none", "tab:red"),
              "reoriented": ("v", "none", "tab:purple"), "other": ("D", "none", "tab:orange"),
              "blew-up": ("x", "k", "k"), "error": ("x", "k", "k")}
    for name, (marker, face, edge) in styles.items():
        sel = regime == name
        if sel.any():
            axes[1].plot(ev[sel], dz[sel], marker, mfc=face, color=edge or "tab:blue",
                         label=name)
    for ax in axes:
        for x in PAPER_SIM_RANGE:
            ax.axvline(x, color="0.4", ls="--", lw=0.8)
    axes[1].text(PAPER_SIM_RANGE[0], 0.98, " paper sim. 14–64", transform=axes[1].get_xaxis_transform(),
                 va="top", fontsize=7, color="0.3")
    axes[1].set_xlabel(r"$E_V$")
    axes[1].set_ylabel(r"max $\Delta z / a$ (last half)")
    axes[1].legend(fontsize=7, loc="lower right")
    axes[0].figure.savefig(path, dpi=120)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="tiny run; prints, writes nothing")
    ap.add_argument("--evs", type=float, nargs="+", default=list(EVS))
    ap.add_argument("--n-rings", type=int, default=8)
    ap.add_argument("--tol", type=float, default=1e-3)
    ap.add_argument("--t-end", type=float, default=800.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--check-rings", type=int, default=12,
                    help="finer mesh for the spot checks (0: none)")
    ap.add_argument("--check-evs", type=float, nargs="*", default=[47.0],
                    help="E_V rerun on the finer mesh in the same pool")
    ap.add_argument("--csv", type=Path, default=None, help="also write the full table here")
    args = ap.parse_args(argv)
    if args.quick:
        args.evs, args.n_rings, args.t_end = [10.0, 47.0], 3, 4.0
        args.check_rings, args.check_evs = 4, [47.0]

    def case(ev, n_rings):
        return SweepCase(ev=ev, ca=0.01, perturbation="c-shape", amplitude=0.1, seed=0,
                         n_rings=n_rings, t_end=args.t_end, integrator="rkc", tol=args.tol,
                         dt=1e-3, save_every=0.25)

    checks = [case(ev, args.check_rings) for ev in args.check_evs] if args.check_rings else []
    # the expensive finer-mesh checks first, then stiff (large E_V) runs first
    cases = checks + [case(ev, args.n_rings) for ev in sorted(args.evs, reverse=True)]
    t0 = time.perf_counter()
    table = run_sweep(cases, max_workers=args.workers, csv_path=args.csv)
    wall = time.perf_counter() - t0
    table["regime"] = [classify(r) for _, r in table.iterrows()]
    df = table[table["n_rings"] == args.n_rings].sort_values("ev").reset_index(drop=True)
    fine = table[table["n_rings"] != args.n_rings].sort_values("ev").reset_index(drop=True)
    text = format_table(df)
    print(text)
    fine_text = ""
    if len(fine):
        pair = pd.concat([df[df["ev"].isin(fine["ev"])], fine]).sort_values(["ev", "n_rings"])
        fine_text = format_table(pair, rings=True)
        print("\nfiner-mesh check:\n" + fine_text)
    tilt_text = tilt_notes(table)
    print(tilt_text)
    flapping = df.loc[df["regime"] == "flapping", "ev"].to_numpy(float)
    rng = (f"{flapping.min():g}–{flapping.max():g}" if flapping.size else "none")
    comparison = compare_with_paper(df)
    print(comparison)
    print(f"\nflapping E_V: {rng}; sweep wall time {wall:.0f} s on {args.workers} workers")
    if args.quick:
        return 0
    png = ROOT / "docs" / "results_kappa_max_vs_ev.png"
    plot(df, png)
    fine_section = ""
    if fine_text:
        fine_section = (f"\nFiner-mesh check (same setup on n_rings {args.check_rings}, the "
                        f"paper's 1152 triangles, run in the same pool):\n\n{fine_text}\n")
    body = f"""Command: `python benchmarks/sweep_kappa_max.py` ({len(cases)} runs including {len(checks)}
finer-mesh check(s), on a {args.workers}-worker spawn pool, {wall / 60:.1f} min wall; machine: {machine()}; timings
indicative, the machine was shared).

Setup: Ca = 0.01, C-shape z = 0.1 y² (κ_y(0) = 0.2/a), n_rings = {args.n_rings}, RKC tol
{args.tol:g} (the fidelity chosen above), run to **{args.t_end:g} strain units** (the paper: 800),
frames every 0.25. "Late" quantities are over the last half of the
run (t ≥ {args.t_end / 2:g}). Regime from the reduced record (`classify` in the script):
reoriented if the best-fit normal's |n_z| < {REORIENTED_NZ} at some late frame; flat/rolling if
max |a κ_y| < {FLAT_KAPPA}; flapping if κ_y is periodic (`estimate_period` ok), changes sign
(|mean| < {ONE_SIGNED} max) and the normal's tilt stays below {TILT_VISIBLE:g}; tilted if the
tilt exceeds {TILT_VISIBLE:g} (the time it first did is given); otherwise "other" with the
reason.

{text}

Flapping (by this classification) for E_V = {rng} of the E_V sampled.

{comparison}

Tilt (the in-plane part of the best-fit normal, zero for a disk in the flow-gradient
plane; round-off ~1e-15 for the symmetric C-shape start) and its growth rate σ, fitted
on log tilt between 1e-12 and 1e-3 (`sheetlab.sweep.tilt_growth`):

{tilt_text}

A growing tilt means the symmetric state is linearly unstable to an out-of-plane tilt
mode that only round-off seeds: it shows after roughly ln(1e13)/σ strain units, so the
verdict at such E_V depends on the run length (the paper's 800) and on the noise level,
not only on E_V.
{fine_section}
Caveats: one perturbation amplitude (Δz0/a = 0.1): near E_V = 14 the paper's flapping
branch is subcritical and needs a sufficiently large C shape, so a decay there can mean
0.1 is below the unstable branch rather than no flapping; the E_V grid is coarse
(boundaries are known only to the spacing of the samples); n_rings {args.n_rings} is
the fidelity chosen for period and κ at E_V = 47 (its Δz error is in the fidelity table),
while the paper used 1152 triangles (n_rings 12).

![max |a kappa| and delta z against E_V](results_kappa_max_vs_ev.png)
"""
    replace_section(RESULTS, SECTION, body, header=RESULTS_HEADER)
    print(f"wrote {RESULTS.relative_to(ROOT)} and {png.relative_to(ROOT)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
