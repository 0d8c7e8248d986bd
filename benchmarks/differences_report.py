"""Tables, figures and the docs section of benchmarks/differences_study.py.

``python benchmarks/differences_report.py`` reads docs/results/differences.csv
and docs/results/differences_series.csv, writes docs/results_differences_period.png
and docs/results_differences_tilt.png, and rewrites the section
"Explaining the differences" of docs/results.md.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from _docs import replace_section  # noqa: E402
from differences_study import OUT, SERIES, T_WINDOW, TILT_FIT_MAX, tilt_fit  # noqa: E402

from sheetlab.growth import richardson  # noqa: E402

RESULTS = ROOT / "docs" / "results.md"
SECTION = "## Explaining the differences"
FIG_PERIOD = ROOT / "docs" / "results_differences_period.png"
FIG_TILT = ROOT / "docs" / "results_differences_tilt.png"
PAPER_T = 15.0


def _refit(table: pd.DataFrame, series: pd.DataFrame) -> pd.DataFrame:
    """sigma from the stored series (1 strain unit apart) with the study's tilt rule."""
    rows = []
    by_key = dict(tuple(series.groupby("case_id")))
    for _, r in table.iterrows():
        s = by_key.get(r["case_id"])
        g = tilt_fit(s.t.to_numpy(), s.tilt.to_numpy()) if s is not None else None
        rows.append(dict(sigma=g.sigma if g else np.nan, sigma_err=g.sigma_err if g else np.nan,
                         sigma_ok=bool(g.ok) if g else False,
                         sigma_t0=g.t_start if g else np.nan, sigma_t1=g.t_stop if g else np.nan,
                         sigma_decades=g.decades if g else np.nan))
    out = table.copy()
    for k in rows[0]:
        out[k] = [r[k] for r in rows]
    return out


def _eps_ratio(r) -> float:
    return r.epsilon / r.h


def _fmt_t(r) -> str:
    return f"{r.period:.3f} ± {r.period_err:.3f}" if r.period_ok else "—"


def _fmt_sigma(r) -> str:
    if not np.isfinite(r.sigma):
        return "—"
    s = f"{r.sigma:.4f} ± {r.sigma_err:.4f}"
    return s if r.sigma_ok else s + " (< 0.5 decade)"


def period_part(t: pd.DataFrame) -> tuple[str, dict]:
    p = t[(t.group == "period") & (t.ev == 47.0)].copy()
    p["eps_h"] = p.epsilon / p.h
    lines = ["| n_rings | nodes | h | ε/h | ε | Ca | period T | marker period | "
             "T / marker | max \\|aκ_y\\| | window | wall (s) |",
             "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|"]
    p = p.sort_values(["ca", "eps_fixed", "eps_h", "n_rings"])
    for _, r in p.iterrows():
        lines.append(f"| {r.n_rings} | {r.n_nodes} | {r.h:.4f} | {r.eps_h:.2f} | "
                     f"{r.epsilon:.4f} | {r.ca:g} | {_fmt_t(r)} | {r.marker_period:.3f} | "
                     f"{r.period / r.marker_period:.3f} | {r.kappa_max:.3f} | "
                     f"{T_WINDOW:g}–{r.period_t_stop:.0f} | {r.wall_s:.0f} |")
    facts: dict = {"rows": p}
    ex_lines = ["| ε/h | meshes (n_rings) | T(h → 0) | one-sigma | fitted order p | "
                "T0 with p = 1 | T0 with p = 2 |", "|---:|---|---:|---:|---:|---:|---:|"]
    fits = {}
    for f in (0.2, 0.4, 0.8):
        s = p[(p.ca == 0.01) & (p.eps_fixed == 0) & np.isclose(p.eps_over_h, f) & p.period_ok]
        s = s.sort_values("n_rings")
        if len(s) < 3:
            continue
        ex = richardson(s.h.to_numpy(), s.period.to_numpy(), s.period_err.to_numpy())
        fits[f] = (ex, s)
        m = ex.models
        ex_lines.append(f"| {f:g} | {', '.join(str(n) for n in s.n_rings)} | {ex.t0:.3f} | "
                        f"{ex.t0_err:.3f} | "
                        f"{'—' if not np.isfinite(ex.p) else f'{ex.p:.2f}'} | "
                        f"{m['p=1']:.3f} | {m['p=2']:.3f} |")
    facts["fits"] = fits
    if len(fits) >= 2:
        s = pd.concat([v[1] for v in fits.values()])
        ex = richardson(s.h.to_numpy(), s.period.to_numpy(), s.period_err.to_numpy(),
                        groups=s.eps_over_h.to_numpy())
        m = ex.models
        ex_lines.append(f"| all {len(fits)} jointly (one T0 and p, own c) | "
                        f"{len(s)} runs | **{ex.t0:.3f}** | **{ex.t0_err:.3f}** | {ex.p:.2f} | "
                        f"{m['p=1']:.3f} | {m['p=2']:.3f} |")
        facts["converged"] = (ex.t0, ex.t0_err)
        facts["joint"] = ex
    return "\n".join(lines) + "\n\nExtrapolation to h → 0 at fixed ε/h " \
        "(`sheetlab.growth.richardson`, T = T0 + c h^p, weighted by the period errors; " \
        "the one-sigma combines the fit's error with the spread of the p = 1, 2 and " \
        "fitted-p models):\n\n" + "\n".join(ex_lines), facts


def tilt_part(t: pd.DataFrame) -> str:
    q = t[(t.ev == 47.0) & (t.group.isin(["tilt", "period"]))].copy()
    q = q[(q.group == "tilt") | ((q.ca == 0.01) & (q.eps_fixed == 0))]
    lines = ["| group | triangulation | n_rings | ε/h | C Δz0 | tilt seed (deg) | tilt at t = 0 "
             "| tilt at t = 40 | σ (1/strain) | fit window | decades | tilt > 0.01 from t | "
             "t_end |", "|---|---|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|"]
    q = q.sort_values(["group", "triangulation", "n_rings", "tilt_deg", "dz0"])
    for _, r in q.iterrows():
        vis = "—" if not np.isfinite(r.t_tilt_visible) else f"{r.t_tilt_visible:.0f}"
        win = "—" if not np.isfinite(r.sigma_t0) else f"{r.sigma_t0:.0f}–{r.sigma_t1:.0f}"
        lines.append(f"| {r.group} | {r.triangulation} | {r.n_rings} | "
                     f"{r.epsilon / r.h:.2f} | {r.dz0:g} | {r.tilt_deg:g} | {r.tilt_0:.1e} | "
                     f"{r.tilt_at_window:.1e} | {_fmt_sigma(r)} | {win} | "
                     f"{r.sigma_decades:.1f} | {vis} | {r.t_end:.0f} |")
    return "\n".join(lines)


def end_part(t: pd.DataFrame) -> str:
    e = t[(t.group == "end") | ((t.group == "tilt") & (t.tilt_deg == 0) & (t.dz0 == 0.1)
                                 & (t.eps_fixed == 0) & np.isclose(t.eps_over_h, 0.4)
                                 & (t.triangulation == "rings"))].copy()
    e = e.sort_values(["triangulation", "n_rings", "ev"])
    lines = ["| E_V | triangulation | n_rings | t_end | σ of the tilt | tilt > 0.01 from t | "
             "max tilt | period before the tilt | crossing spread | max odd share | "
             "max \\|aκ_y\\| |", "|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for _, r in e.iterrows():
        vis = "—" if not np.isfinite(r.t_tilt_visible) else f"{r.t_tilt_visible:.0f}"
        per = _fmt_t(r) if r.period_ok else f"— ({str(r.period_reason)[:60]})"
        lines.append(f"| {r.ev:g} | {r.triangulation} | {r.n_rings} | {r.t_end:.0f} | "
                     f"{_fmt_sigma(r)} | {vis} | {r.tilt_max:.1e} | {per} | "
                     f"{r.crossing_spread:.3f} | {r.odd_max:.1e} | {r.kappa_max:.2f} |")
    return "\n".join(lines)


def figures(t: pd.DataFrame, series: pd.DataFrame, facts: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
    colors = {0.2: "C0", 0.4: "C1", 0.8: "C2"}
    for f, (ex, s) in facts["fits"].items():
        ax1.errorbar(s.h, s.period, s.period_err, fmt="o", color=colors[f],
                     label=f"ε/h = {f:g}: T0 = {ex.t0:.2f} ± {ex.t0_err:.2f}")
        hh = np.linspace(0, s.h.max() * 1.05, 50)
        p = ex.p if np.isfinite(ex.p) else 2.0
        ax1.plot(hh, ex.t0 + ex.c * hh ** p, "-", color=colors[f], lw=1)
    ax1.axhline(PAPER_T, color="k", ls="--", lw=1, label="paper T ≈ 15 (expt 15.1)")
    if "converged" in facts:
        m, e = facts["converged"]
        ax1.axhspan(m - e, m + e, color="0.85", zorder=0, label=f"converged {m:.2f} ± {e:.2f}")
    ax1.set_xlabel("mesh spacing h / a")
    ax1.set_ylabel("flapping period T γ̇")
    ax1.set_xlim(left=0)
    ax1.set_title("E_V 47, Ca 0.01: period against the mesh")
    ax1.legend(fontsize=7)
    p = facts["rows"]
    for n, c in ((8, "C3"), (12, "C4"), (16, "C5")):
        s = p[(p.n_rings == n) & (p.ca == 0.01) & p.period_ok].sort_values("epsilon")
        if len(s):
            ax2.plot(s.epsilon, s.period, "o-", color=c, label=f"n_rings {n}")
    ax2.axhline(PAPER_T, color="k", ls="--", lw=1)
    ax2.set_xlabel("regularization ε / a")
    ax2.set_ylabel("T γ̇")
    ax2.set_title("period against ε (fixed mesh)")
    ax2.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(FIG_PERIOD, dpi=110)
    plt.close(fig)

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
    by_key = dict(tuple(series.groupby("case_id")))
    sel = t[(t.ev == 47.0) & (t.group == "tilt")]
    for i, (_, r) in enumerate(sel.iterrows()):
        s = by_key[r.case_id]
        lab = (f"{r.triangulation} {r.n_rings}, ε/h {r.epsilon / r.h:.1f}, Δz0 {r.dz0:g}, "
               f"seed {r.tilt_deg:g}°: σ {r.sigma:.3f}")
        ax1.semilogy(s.t, s.tilt, lw=0.8, color=f"C{i % 10}", label=lab)
    ax1.axhline(TILT_FIT_MAX, color="k", lw=0.5, ls=":")
    ax1.set_xlabel("γ̇ t")
    ax1.set_ylabel("tilt |(n_x, n_y)| of the best-fit normal")
    ax1.set_title("E_V 47: tilt growth")
    ax1.legend(fontsize=5.5, ncol=1)
    ev = t[(t.triangulation == "rings") & (t.tilt_deg == 0) & (t.dz0 == 0.1)
           & (t.eps_fixed == 0) & np.isclose(t.eps_over_h, 0.4) & (t.ca == 0.01)]
    for n, c in ((8, "C0"), (12, "C1"), (16, "C2")):
        s = ev[(ev.n_rings == n) & np.isfinite(ev.sigma)].sort_values("ev")
        if len(s):
            ax2.errorbar(s.ev, s.sigma, s.sigma_err, fmt="o-", color=c, label=f"rings {n}")
    sp = t[(t.triangulation == "spiral") & (t.tilt_deg == 0) & np.isfinite(t.sigma)]
    if len(sp):
        ax2.errorbar(sp.ev, sp.sigma, sp.sigma_err, fmt="s", color="C3", label="spiral")
    ax2.axhline(0, color="k", lw=0.5)
    ax2.set_xlabel("E_V")
    ax2.set_ylabel("tilt growth rate σ γ̇⁻¹")
    ax2.set_title("growth rate of the tilt (round-off seed)")
    ax2.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(FIG_TILT, dpi=110)
    plt.close(fig)


def report(table: pd.DataFrame, series: pd.DataFrame, text=None) -> None:
    table = _refit(table, series)
    per, facts = period_part(table)
    figures(table, series, facts)
    body = (text(table, facts) if text else "") + "\n\n### Period\n\n" + per \
        + "\n\n![period against mesh and epsilon](results_differences_period.png)\n\n" \
        + "### Tilt growth at E_V 47\n\n" + tilt_part(table) \
        + "\n\n### End of flapping\n\n" + end_part(table) \
        + "\n\n![tilt growth](results_differences_tilt.png)\n"
    replace_section(RESULTS, SECTION, body, header="# Scientific results\n")
    print(f"differences_report: {len(table)} cases -> {RESULTS.name}, {FIG_PERIOD.name}, "
          f"{FIG_TILT.name}")


def _text(t: pd.DataFrame, facts: dict) -> str:
    return ""


def main() -> int:
    report(pd.read_csv(OUT), pd.read_csv(SERIES), _text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
