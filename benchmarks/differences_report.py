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

from sheetlab.growth import fit_growth_rate, richardson  # noqa: E402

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
        if g is not None and g.n == 0:     # never above its plateau: the slope of it all
            g = fit_growth_rate(s.t.to_numpy(), s.tilt.to_numpy(), t_min=T_WINDOW,
                                a_min=1e-300, a_max=TILT_FIT_MAX)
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
    return s if r.sigma_ok else s + " (no growth: < 0.5 decade)"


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
    lines = ["| group | triangulation | n_rings | k_b/K_B | ε/h | C Δz0 | tilt seed (deg) | tilt at t = 0 "
             "| tilt at t = 40 | σ (1/strain) | fit window | decades | tilt > 0.01 from t | "
             "t_end |", "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|"]
    q = q.sort_values(["group", "triangulation", "n_rings", "tilt_deg", "dz0"])
    for _, r in q.iterrows():
        vis = "—" if not np.isfinite(r.t_tilt_visible) else f"{r.t_tilt_visible:.0f}"
        win = "—" if not np.isfinite(r.sigma_t0) else f"{r.sigma_t0:.0f}–{r.sigma_t1:.0f}"
        lines.append(f"| {r.group} | {r.triangulation} | {r.n_rings} | {r.kb_ratio:g} | "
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
                     label=f"ε/h = {f:g} (alone: T0 = {ex.t0:.2f} ± {ex.t0_err:.2f})")
        hh = np.linspace(0, s.h.max() * 1.05, 50)
        if "joint" in facts:    # the joint model: common T0 and p, this series' own c
            jt = facts["joint"]
            hp = s.h.to_numpy() ** jt.p
            c = float(((s.period.to_numpy() - jt.t0) * hp).sum() / (hp * hp).sum())
            ax1.plot(hh, jt.t0 + c * hh ** jt.p, "-", color=colors[f], lw=1)
    ax1.axhline(PAPER_T, color="k", ls="--", lw=1, label="paper T ≈ 15 (expt 15.1)")
    if "converged" in facts:
        m, e = facts["converged"]
        ax1.axhspan(m - e, m + e, color="0.85", zorder=0, label=f"joint fit (lines): T0 = {m:.2f} ± {e:.2f}")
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
        ok = s[s.sigma_ok.astype(bool)]
        if len(ok):
            ax2.errorbar(ok.ev, ok.sigma, ok.sigma_err, fmt="o-", color=c, label=f"rings {n}")
        no = s[~s.sigma_ok.astype(bool)]
        if len(no):
            ax2.plot(no.ev, no.sigma, "o", mfc="none", color=c)
    sp = t[(t.triangulation == "spiral") & (t.tilt_deg == 0) & np.isfinite(t.sigma)]
    for n, mk in ((8, "s"), (10, "v"), (12, "D"), (16, "^")):
        s = sp[sp.n_rings == n]
        if len(s):
            ax2.errorbar(s.ev, s.sigma, s.sigma_err, fmt=mk, color="C3", mfc="none",
                         label=f"spiral {n}" + (" (some k_b rescaled)"
                                                if (s.kb_ratio != 1.09).any() else ""))
    ax2.text(0.02, 0.97, "open circles: no growth over the run (irregular symmetric "
             "flapping)", transform=ax2.transAxes, fontsize=6, va="top")
    ax2.axhline(0, color="k", lw=0.5)
    ax2.set_xlabel("E_V")
    ax2.set_ylabel("tilt growth rate σ γ̇⁻¹")
    ax2.set_title("growth rate of the tilt (round-off seed)")
    ax2.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(FIG_TILT, dpi=110)
    plt.close(fig)


def _ids(table: pd.DataFrame, series: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Fill ``case_id`` from ``key`` (rows written before the id existed)."""
    from differences_study import case_id

    table = table.copy()
    ids = table["key"].map(case_id)
    table["case_id"] = table["case_id"].fillna(ids) if "case_id" in table else ids
    table["kb_ratio"] = table["kb_ratio"].fillna(1.09) if "kb_ratio" in table else 1.09
    if "key" in series:
        series = series.copy()
        sid = series["key"].map(case_id)
        series["case_id"] = series["case_id"].fillna(sid) if "case_id" in series else sid
    return table, series


def report(table: pd.DataFrame, series: pd.DataFrame, text=None) -> None:
    table, series = _ids(table, series)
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


def _honest_period():
    """Median, sd, min, max and count of the period's extrapolations (fidelity_table.py)."""
    path = Path(__file__).resolve().parents[1] / "docs" / "results" / "period_extrapolations.csv"
    if not path.exists():
        return (np.nan,) * 4 + (0,)
    v = pd.read_csv(path).query("quantity == 'period'").limit.to_numpy()
    return float(np.median(v)), float(np.std(v, ddof=1)), float(v.min()), float(v.max()), v.size


def _pick(t: pd.DataFrame, **kw) -> pd.Series | None:
    """The one row of ``t`` matching ``kw`` (floats compared with isclose), or None."""
    sel = np.ones(len(t), bool)
    for k, v in kw.items():
        col = t[k]
        sel &= np.isclose(col, v, rtol=1e-9, atol=0.0) if isinstance(v, float) \
            else (col == v).to_numpy()
    rows = t[sel]
    return rows.iloc[0] if len(rows) else None


def _v(row, col, fmt="{:.2f}") -> str:
    if row is None or not np.isfinite(row[col]):
        return "—"
    return fmt.format(row[col])


def _pct(a, b) -> str:
    if a is None or b is None:
        return "—"
    return f"{100 * (b.period / a.period - 1):+.1f} %"


def _text(t: pd.DataFrame, facts: dict) -> str:
    per = t[t.group == "period"]
    pk = dict(group="period", ca=0.01, eps_fixed=0.0)
    T = {(n, f): _pick(per, n_rings=n, eps_over_h=f, **pk) for n in (8, 10, 12, 16, 20)
         for f in (0.2, 0.3, 0.4, 0.6, 0.8)}
    fx = {n: _pick(per, n_rings=n, group="period", eps_fixed=0.4 * float(
        T[(12, 0.4)].h) if T[(12, 0.4)] is not None else 0.0) for n in (8, 16)}
    ca = {(n, c): _pick(per, n_rings=n, ca=c, eps_over_h=0.4, group="period", eps_fixed=0.0)
          for n in (8, 12) for c in (0.005, 0.01, 0.02)}
    m, e = facts.get("converged", (np.nan, np.nan))
    hm, hs, hlo, hhi, hn = _honest_period()
    honest = (f"continuum limit {hm:.2f} ± {hs:.2f} (sd over {hn} extrapolations: fit forms, "
              f"series, meshes, windows, estimators; range {hlo:.2f}–{hhi:.2f}; "
              "benchmarks/fidelity_table.py); the joint fit alone "
              f"{m:.2f} ± {e:.2f} understates the error") if hn else f"converged {m:.2f} ± {e:.2f}"
    ratio = per.period / per.marker_period
    lines = [
        "Command: `nice -n 19 python benchmarks/differences_study.py --group period --group "
        "tilt --group end` and `python benchmarks/differences_study.py --group tilt-mesh "
        "--threads 2` (resumable: each case is appended to "
        "`docs/results/differences.csv`, its tilt and κ_y every strain unit to "
        "`docs/results/differences_series.csv`; a rerun skips finished cases), then "
        "`python benchmarks/differences_report.py` (this section and the two figures). "
        f"{len(t)} runs, {t.wall_s.sum() / 60:.0f} minutes of wall time on 2 cores, one "
        "process at a time, one numba thread (two for the tilt-mesh group: the results do "
        "not depend on it). All runs: C start z = Δz0 y² (Δz0 = 0.1 unless said), "
        "RKC tol 1e-3 (tol 1e-4 changes T by 0.04 %, \"Fidelity\"), frames every 0.25. "
        "ε = (ε/h)·h with h the mean edge length (default ε/h = 0.4). Period: "
        "`estimate_period` of κ_y over t ≥ 40 (up to the end, or to the first tilt > 0.01), "
        "± its one-sigma error. Tilt seeds: the initial disk rotated rigidly by the seed "
        "angle about x and about y (0: round-off only).",
        "",
        "| claim | paper | here |",
        "|---|---|---|",
        f"| flapping period at E_V 47 | ≈ 15 (experiment 15.1) | {honest}; "
        f"n_rings 12 (the paper's 1152 triangles): {_v(T[(12, .4)], 'period')} at ε/h 0.4, "
        f"{_v(T[(12, .2)], 'period')} at ε/h 0.2 |",
        "| end of flapping | 64 | symmetric flapping periodic up to ≥ 64 on n_rings 16 "
        "(n_rings 8: up to 52, n_rings 12: up to 60); the odd/tilt mode grows from round-off "
        "on every periodic ring-mesh run (E_V 30–64; on the spiral n_rings 8 at 52–56 it grows "
        "< 0.5 decade in 300 units) and shows within 800 units from E_V 47 "
        "(n_rings 8) |",
        f"| flapping period < rotation period of a material point | yes | no: T / T_marker = "
        f"{ratio.min():.2f}–{ratio.max():.2f} on all {len(per)} period runs |",
        f"| smaller Ca: same dynamics, smaller amplitude | yes | yes: Ca 0.005, 0.01, 0.02 "
        f"(n_rings 12): max \\|aκ_y\\| {_v(ca[(12, .005)], 'kappa_max')}, "
        f"{_v(ca[(12, .01)], 'kappa_max')}, {_v(ca[(12, .02)], 'kappa_max')}; T "
        f"{_v(ca[(12, .005)], 'period')}, {_v(ca[(12, .01)], 'period')}, "
        f"{_v(ca[(12, .02)], 'period')} |",
        "",
        "**What the measurements say**",
        "",
        f"- **Period at E_V 47: {honest}** (joint extrapolation "
        "h → 0 of three mesh series at ε/h = 0.2, 0.4, 0.8, n_rings 8–20, which all head to "
        f"the same limit from both sides), {100 * (m / PAPER_T - 1):+.1f} % from the paper's "
        f"15 (experiment 15.1). The discretization error is set mainly by ε/h: on n_rings 8, "
        f"ε/h = 0.2, 0.3, 0.4, 0.6, 0.8 give T = {_v(T[(8, .2)], 'period')}, "
        f"{_v(T[(8, .3)], 'period')}, {_v(T[(8, .4)], 'period')}, "
        f"{_v(T[(8, .6)], 'period')}, {_v(T[(8, .8)], 'period')}; at fixed ε/h the mesh "
        "moves T by much less (ε/h 0.4, n_rings 8 → 20: "
        f"{_v(T[(8, .4)], 'period')} → {_v(T[(20, .4)], 'period')}; ε/h 0.2, 8 → 16: "
        f"{_v(T[(8, .2)], 'period')} → {_v(T[(16, .2)], 'period')}). At one fixed ε "
        f"(= 0.4 h of n_rings 12, {_v(fx[8], 'epsilon', '{:.4f}')} a) T falls with "
        f"refinement: n_rings 8, 12, 16: {_v(fx[8], 'period')}, {_v(T[(12, .4)], 'period')}, "
        f"{_v(fx[16], 'period')}. So the "
        "default ε/h 0.4 approaches the converged period from below, ε/h 0.2 from above. The paper does not "
        f"state its ε; at its 1152 triangles (n_rings 12) T = 15 lies between ε/h 0.2 "
        f"({_v(T[(12, .2)], 'period')}) and 0.4 ({_v(T[(12, .4)], 'period')}).",
        f"- **Ca** (n_rings 12, ε/h 0.4): Ca 0.005, 0.01, 0.02 give T = "
        f"{_v(ca[(12, .005)], 'period')}, {_v(ca[(12, .01)], 'period')}, "
        f"{_v(ca[(12, .02)], 'period')} (n_rings 8: {_v(ca[(8, .005)], 'period')}, "
        f"{_v(ca[(8, .01)], 'period')}, {_v(ca[(8, .02)], 'period')}), max |aκ_y| "
        f"{_v(ca[(12, .005)], 'kappa_max')}, {_v(ca[(12, .01)], 'kappa_max')}, "
        f"{_v(ca[(12, .02)], 'kappa_max')}: per doubling of Ca the period grows by "
        f"{_pct(ca[(12, .005)], ca[(12, .01)])} and {_pct(ca[(12, .01)], ca[(12, .02)])} "
        "(the paper: a smaller Ca, same dynamics, smaller amplitude), less than the ε/h "
        "error of one mesh.",
        f"- **Material point.** The marked rim node turns once in "
        f"{per.marker_period.min():.2f}–{per.marker_period.max():.2f} strain units (its "
        "azimuth about the vorticity axis, unwrapped, over the period's window; a rigid "
        "disk: 4π = 12.57) on every mesh, ε and Ca, while T/T_marker = "
        f"{ratio.min():.3f}–{ratio.max():.3f}: the flapping period is **longer** than the "
        "material point's rotation period on every run, the converged T included, "
        "opposite to the paper's statement; refining does not change the sign "
        f"(ε/h 0.4, n_rings 8 → 20: T_marker {_v(T[(8, .4)], 'marker_period')} → "
        f"{_v(T[(20, .4)], 'marker_period')}).",
    ]
    return "\n".join(lines) + "\n" + _tilt_text(t) + "\n" + _end_text(t)


def _sig(r) -> str:
    return "—" if r is None else _fmt_sigma(r)


def _tilt_text(t: pd.DataFrame) -> str:
    q = t[(t.group == "tilt") & (t.ev == 47.0)]
    ring = {n: _pick(q, n_rings=n, triangulation="rings", tilt_deg=0.0, dz0=0.1,
                     eps_over_h=0.4, eps_fixed=0.0) for n in (8, 10, 12, 16)}
    spir = {n: _pick(q, n_rings=n, triangulation="spiral", tilt_deg=0.0, dz0=0.1,
                     kb_ratio=1.09) for n in (8, 10, 12, 16)}
    seed = {d: _pick(q, n_rings=8, triangulation="rings", tilt_deg=d, dz0=0.1, eps_fixed=0.0,
                     eps_over_h=0.4) for d in (1e-8, 1e-6, 1e-4)}
    seeded = {n: _pick(q, n_rings=n, triangulation="rings", tilt_deg=1e-4, dz0=0.1,
                       eps_fixed=0.0, eps_over_h=0.4) for n in (8, 12, 16, 20)}
    amp = {a: _pick(q, n_rings=8, triangulation="rings", tilt_deg=0.0, dz0=a,
                    eps_over_h=0.4, eps_fixed=0.0) for a in (0.02, 0.1, 0.3)}
    eps = {f: _pick(q, n_rings=8, triangulation="rings", tilt_deg=0.0, dz0=0.1,
                    eps_over_h=f, eps_fixed=0.0) for f in (0.2, 0.4, 0.8)}
    q = q[np.isfinite(q.sigma)]
    n_pos = int(((q.sigma > 0) & q.sigma_ok).sum())
    spir_kb = {n: _pick(t[t.group == "tilt"], n_rings=n, triangulation="spiral",
                        tilt_deg=0.0, kb_ratio=float(kb))
               for n, kb in ((12, 0.9325), (16, 0.8988))}
    kbs = ", ".join(f"{r.kb_ratio:g}" for r in spir_kb.values() if r is not None)
    kbper = ", ".join(_fmt_t(r) if r.period_ok else "none (irregular)"
                      for r in spir_kb.values() if r is not None)
    from differences_study import bending_calibration

    calr = {n: bending_calibration(n, "rings", spread=True) for n in (8, 12, 16)}
    cals = {n: bending_calibration(n, "spiral", spread=True) for n in (8, 12, 16)}
    cal = "; ".join(f"n_rings {n}: rings {calr[n][0]:.3f}, spiral {cals[n][0]:.3f}"
                    for n in (8, 12, 16))
    stiff = [100 * (calr[n][0] / cals[n][0] - 1) for n in (12, 16)]
    aniso = ", ".join(f"{100 * cals[n][1]:.1f} %" for n in (8, 12, 16))
    aniso_r = max(100 * calr[n][1] for n in (8, 12, 16))
    grow = q[(q.sigma > 0) & q.sigma_ok]
    exc = ", ".join(f"{r.triangulation} n_rings {r.n_rings}"
                    for _, r in q[~((q.sigma > 0) & q.sigma_ok)].iterrows()) or "none"
    vis = {d: (seed[d].t_tilt_visible if seed[d] is not None else np.nan) for d in seed}
    dt_vis = vis[1e-8] - vis[1e-6]
    s_vis = np.log(100.0) / dt_vis if np.isfinite(dt_vis) and dt_vis > 0 else np.nan
    odd_ring = ring[8].odd_max if ring[8] is not None else np.nan
    lines = [
        "- **Tilt at E_V 47: a linear instability of the symmetric flapping, whose rate the "
        "discretization sets.** Growth rate σ of the tilt |(n_x, n_y)| of the best-fit "
        "normal (`sheetlab.growth.fit_growth_rate`, t ≥ 40, tilt between ten times its "
        "seeded plateau and 3e-3, error corrected for the cycle-to-cycle correlation):",
        f"  - *independent of the seed's size*: rings n_rings 8, round-off seed and C "
        f"Δz0 = 0.02, 0.1, 0.3: σ = {_sig(amp[0.02])}, {_sig(amp[0.1])}, {_sig(amp[0.3])}; "
        f"rigid tilt seeds 1e-8°, 1e-6°, 1e-4°: {_sig(seed[1e-8])}, {_sig(seed[1e-6])}, "
        f"{_sig(seed[1e-4])}; the tilt becomes visible (> 0.01) at t = "
        f"{_v(ring[8], 't_tilt_visible', '{:.0f}')} (round-off), "
        f"{vis[1e-8]:.0f}, {vis[1e-6]:.0f}: a 100× larger seed advances it by "
        f"{dt_vis:.0f} strain units = ln(100)/{s_vis:.4f}, the same σ. A linear mode, "
        "then, and not a nonlinear response to the seed.",
        f"  - *it is not a tilt alone*: the C2-odd share of the deflection (odd azimuthal "
        f"modes, the S of the wiggling branch) grows with it (an energy share, like tilt², "
        f"from 1e-30 to {odd_ring:.2f} at n_rings 8): the unstable mode is an odd S mode "
        "riding on the flapping, which tilts the best-fit plane. It breaks the half-turn "
        "symmetry about the disk's axis that both triangulations keep (the spiral exactly, "
        "the rings to round-off: `sim.mesh.c2_partner`), so only round-off seeds it on "
        "either mesh.",
        f"  - *on other meshes*: rings n_rings 8, 10, 12, 16: σ = {_sig(ring[8])}, "
        f"{_sig(ring[10])}, {_sig(ring[12])}, {_sig(ring[16])}; the spiral triangulation "
        f"(same nodes per area, same ε as the rings) n_rings 8, 10, 12, 16: {_sig(spir[8])}, "
        f"{_sig(spir[10])}, {_sig(spir[12])}, {_sig(spir[16])}; *other ε* (rings 8): "
        f"ε/h = 0.2, 0.4, 0.8: {_sig(eps[0.2])}, {_sig(eps[0.4])}, {_sig(eps[0.8])}; "
        "the same seed on every mesh (a rigid tilt of 1e-4°, 500 strain units, "
        "`--group tilt-mesh`), rings n_rings 8, 12, 16, 20: "
        + ", ".join(_sig(seeded[n]) for n in (8, 12, 16, 20)) + ".",
        f"  - *the spiral's bending*: the dihedral energy's cylinder calibration "
        f"k_b/K_B (mean over 12 axis directions, κ = 0.05) is {cal}; the spiral's drifts "
        f"with resolution (its sheet is {stiff[0]:.0f} % and {stiff[1]:.0f} % stiffer at "
        "n_rings 12 and 16 for the same k_b) and depends on the bending direction by "
        f"{aniso} at n_rings 8, 12, 16 (max - min over directions; rings: "
        f"{aniso_r:.1e} %): on this irregular mesh the dihedral energy's bending stiffness "
        "does not settle with resolution (n_rings 8–16). With k_b rescaled to the rings' K_B "
        f"(kb_ratio {kbs}), σ = {_sig(spir_kb[12])}, {_sig(spir_kb[16])} at n_rings 12, 16 "
        f"(κ_y period over t ≥ 40: {kbper}). "
        "On the spiral at n_rings 12 and 16 the symmetric flapping itself is less regular "
        "(κ_y crossing intervals spread by > 100 % over t = 40–150 while the tilt is "
        "< 1e-9; period estimates fail over t = 40–250), so the spiral is a weaker test "
        "than the ring series.",
        f"  - **Verdict**: the tilt grows (σ > 0 over ≥ 0.5 decade) in {n_pos} of {len(q)} "
        f"runs at E_V 47 (σ = {grow.sigma.min():.4f} to {grow.sigma.max():.4f} per strain "
        f"unit; no growth: {exc}); it is a linear mode, independent of the seed's size, and it grows on the "
        "spiral triangulation too, so it is not a property of the ring mesh alone. Its "
        "rate is not converged: on the rings it falls with refinement (n_rings 8 → 16: "
        f"{_v(ring[8], 'sigma', '{:.4f}')} → {_v(ring[16], 'sigma', '{:.4f}')}) faster "
        "at the finer meshes (not yet in an asymptotic regime, so no h → 0 value), it "
        f"drops to {_v(eps[0.2], 'sigma', '{:.4f}')} at ε/h 0.2, and the spiral gives "
        "other values. Whether the symmetric flapping at E_V 47 stays unstable at h → 0 "
        "is therefore open; what is settled is that the tilt is physical in kind (an odd "
        "mode of the flapping orbit, seeded by round-off) and that its growth rate, and "
        "so the time it needs to show, is a discretization property at n_rings ≤ 16.",
    ]
    return "\n".join(lines)


def _end_text(t: pd.DataFrame) -> str:
    rings = t[(t.triangulation == "rings") & (t.tilt_deg == 0) & (t.dz0 == 0.1)
              & (t.eps_fixed == 0) & np.isclose(t.eps_over_h, 0.4) & (t.ca == 0.01)
              & t.group.isin(["end", "tilt"])]

    def row(ev, n, tri="rings"):
        src = rings if tri == "rings" else t[(t.triangulation == tri) & (t.group == "end")]
        return _pick(src, ev=float(ev), n_rings=n)

    def periodic(r) -> str:
        if r is None:
            return "—"
        if r.period_ok and r.crossing_spread < 0.25:
            return f"periodic (T {r.period:.2f})"
        return f"irregular (crossing spread {r.crossing_spread:.2f})"

    sig8 = ", ".join(f"{ev:g}: {_sig(row(ev, 8))}" for ev in (30, 38, 42, 47, 52))
    sig12 = ", ".join(f"{ev:g}: {_sig(row(ev, 12))}" for ev in (47, 52, 56, 60))
    sig16 = ", ".join(f"{ev:g}: {_sig(row(ev, 16))}" for ev in (47, 56, 64))
    sym = "; ".join(
        f"n_rings {n}: " + ", ".join(f"E_V {ev:g} {periodic(row(ev, n))}" for ev in evs)
        for n, evs in ((8, (52, 56, 64)), (12, (52, 56, 60, 64)), (16, (56, 64))))
    spi = ", ".join(f"E_V {ev:g} {periodic(row(ev, 8, 'spiral'))}" for ev in (52, 56, 64))
    odd_sym = rings[(rings.ev >= 52) & (rings.tilt_max < 1e-6)]
    irr_rows = rings[(rings.ev >= 52) & ~(rings.period_ok.astype(bool)
                                          & (rings.crossing_spread < 0.25))]
    irr = ", ".join(f"n_rings {r.n_rings} E_V {r.ev:g}: max tilt {r.tilt_max:.0e}"
                    for _, r in irr_rows.iterrows())
    lines = [
        "- **End of flapping: two mechanisms, both measured with the tilt absent or tracked.**",
        "  - *The symmetric flapping orbit itself* (tilt and odd share at round-off, "
        f"max tilt ≤ {odd_sym.tilt_max.max():.0e} and max odd share ≤ "
        f"{odd_sym.odd_max.max():.0e} in the runs below that stay symmetric): {sym}; "
        f"spiral n_rings 8: {spi}. In the irregular runs the tilt does not grow "
        f"({irr}). So the C starts' irregular flapping at E_V ≥ 52–56 "
        "in the bifurcation table (n_rings 8) is a coarse-mesh property: the symmetric "
        "orbit stays periodic to higher E_V as the mesh is refined (to at least 64 on "
        "n_rings 16, the paper's end of flapping).",
        "  - *The odd (S + tilt) mode growing on the flapping orbit*, from round-off: σ on "
        f"rings n_rings 8 at E_V {sig8}; n_rings 12 at {sig12}; n_rings 16 at {sig16}. "
        "On the ring meshes it grows wherever the symmetric flapping is periodic, slowly at E_V "
        "30–38 and faster "
        "with E_V from 42 on. In an 800-unit run from a "
        "round-off seed (~1e-14 at t = 40) the tilt reaches 0.01 before t = 800 when "
        "σ > ln(1e12)/760 ≈ 0.036: between E_V 42 and 47 on n_rings 8 (where the "
        "bifurcation table puts the end), but above 47 on n_rings 16 "
        f"(σ = {_v(row(47, 16), 'sigma', '{:.3f}')}); a larger seed (noise, an "
        "asymmetric mesh) ends it earlier by ln(seed ratio)/σ strain units.",
        "  - **Answer**: the end of *periodic symmetric* flapping in an 800-unit run is "
        "set by the odd mode's growth from its seed, i.e. by how the run is seeded and "
        "how fast σ grows with E_V on the mesh, not by a bifurcation of the flapping "
        "orbit; the orbit itself stays periodic up to at least E_V 64 once the mesh is "
        "fine enough (n_rings 16). The paper's end at 64 is compatible with that orbit "
        "if its runs did not seed the odd mode; on our meshes σ at E_V 64 is "
        f"{_v(row(64, 16), 'sigma', '{:.3f}')} (n_rings 16), so the tilt shows by "
        f"t ≈ {40 + np.log(1e12) / row(64, 16).sigma if row(64, 16) is not None else np.nan:.0f}.",
    ]
    return "\n".join(lines)


def main() -> int:
    report(pd.read_csv(OUT), pd.read_csv(SERIES), _text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
