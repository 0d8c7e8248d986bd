"""The fidelity table (fidelity per question) and the period's honest error bar, from the result tables.

Reads (never runs a simulation):

- ``docs/results/differences.csv`` and ``differences_series.csv``: the E_V 47 mesh
  series at eps/h 0.2, 0.4, 0.8 (ring meshes, n_rings 8-20, C start 0.1, Ca 0.01,
  RKC tol 1e-3) for the period and the amplitude;
- ``docs/results/bifurcation.csv`` (n_rings 8) and ``bifurcation_meshes.csv``
  (n_rings 12, 16; ``sheetlab sweep docs/results/bifurcation_meshes.toml``): the
  regimes of random 1e-4 starts at the same E_V and seed on three meshes;
- ``docs/results/stability_thresholds.csv`` (benchmarks/stability_continuum.py):
  the S threshold on each mesh against its continuum limit (``threshold``); the
  growth rate has no row of evidence (:data:`GROWTH_ROW`).

The continuum limit of the period (and amplitude) is the median over every
extrapolation h -> 0 (:func:`sheetlab.growth.richardson`) of: fit form (order p
fitted, p = 1, p = 2) x which eps/h series enter (each alone, each pair, all
three jointly) x which meshes enter (all, or without the coarsest) x (period
only) the window of kappa_y(t) (t >= 40 or t >= 100, before the tilt shows) and
the estimator (zero crossings, FFT, auto); its error bar is the standard
deviation over them, and the table gives the full range too. A setting's error
bound is ``(|x - x0| + sd) / x0`` plus the tolerance's share (tol 1e-3 against
1e-4 at equal mesh, "Fidelity: the cheapest model that serves").

Writes ``docs/results/fidelity.csv`` and its packaged copy
``sheetlab/data/fidelity.csv`` (read by :func:`sheetlab.fidelity.choose_fidelity`),
``docs/results/period_extrapolations.csv`` (every extrapolation),
``docs/results/bifurcation_meshes_agreement.csv`` (per E_V, the regime on each
mesh) and the "## Fidelity per question" section of docs/results.md.

Usage::

    python benchmarks/fidelity_table.py
"""

from __future__ import annotations

import itertools
import sys
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _docs import replace_section  # noqa: E402

from sheetlab.fidelity import TABLE_COLUMNS, validate_fidelity_table  # noqa: E402
from sheetlab.growth import richardson  # noqa: E402
from sheetlab.periods import estimate_period  # noqa: E402

RES = ROOT / "docs" / "results"
RESULTS = ROOT / "docs" / "results.md"
SECTION = "## Fidelity per question"
#: tol 1e-3 against 1e-4 at equal mesh, max over n_rings 6-16 ("Fidelity: the cheapest
#: model that serves", benchmarks/fidelity_flapping.py): relative change of T and max |a kappa_y|
TOL_SHARE = {"period": 0.0004, "amplitude": 0.0080}
TOL_EVIDENCE = "tol 1e-3 vs 1e-4: docs/results.md 'Fidelity: the cheapest model that serves'"
#: the growth rate: no mesh shows it against the continuum limit to a useful relative
#: accuracy (the limit is known to about +-0.06, docs/results.md "Floquet stability")
GROWTH_ROW = dict(
    quantity="growth_rate", n_rings=np.nan, eps_over_h=0.4, tol=np.nan, precision="float64",
    error=np.nan, conditions="rolling disk, Ca 0.01", reference="continuum limit h -> 0",
    evidence="docs/results/stability.csv (n_rings 8-24)",
    note="no evidence: sigma at fixed E_V still moves by 0.01 per refinement at n_rings 24 "
         "and its h -> 0 limit is known to about +-0.06 (order ~0.45)")


def floquet_rows() -> list[dict]:
    """Threshold rows: each mesh's S threshold (the first onset on fine meshes) against its
    continuum limit (benchmarks/stability_continuum.py); M and C have none (their series
    are not in the asymptotic range on these meshes), so they are not evidence."""
    path = RES / "stability_thresholds.csv"
    rows = []
    if path.exists():
        t = pd.read_csv(path)
        lim = t[(t.kind == "continuum") & (t.name == "S")]
        per = t[(t.kind == "shape") & (t.name == "S") & (t.eps_over_h.round(6) == 0.4)]
        if len(lim) and np.isfinite(lim.ev_cross.iloc[0]):
            x0, e0 = float(lim.ev_cross.iloc[0]), float(lim.ev_err.iloc[0])
            for _, r in per.sort_values("n_rings").iterrows():
                if not np.isfinite(r.ev_cross):
                    continue
                rows.append(dict(
                    # tol: the base state's RKC tolerance (sim.rolling.rolling_base_state)
                    quantity="threshold", n_rings=int(r.n_rings), eps_over_h=0.4, tol=1e-7,
                    precision="float64", error=round((abs(r.ev_cross - x0) + e0) / x0, 4),
                    conditions="rolling disk, Ca 0.01, the S mode (first onset from "
                               "n_rings 16)",
                    reference=f"continuum limit {x0:.1f} +- {e0:.1f} (h -> 0, n_rings 8-24)",
                    evidence="docs/results/stability_thresholds.csv; python "
                             "benchmarks/stability_continuum.py --report",
                    note=f"S threshold {r.ev_cross:.2f} at n_rings {int(r.n_rings)}"))
    if not rows:
        rows.append(dict(quantity="threshold", n_rings=np.nan, eps_over_h=0.4, tol=np.nan,
                         precision="float64", error=np.nan, conditions="rolling disk, Ca 0.01",
                         reference="continuum limit h -> 0", evidence="",
                         note="no evidence: no continuum limit of the thresholds yet"))
    return rows + [GROWTH_ROW]


SERIES_EPS = (0.2, 0.4, 0.8)
WINDOWS = (40.0, 100.0)
ESTIMATORS = ("zero_crossings", "fft", "auto")


def mesh_series() -> pd.DataFrame:
    d = pd.read_csv(RES / "differences.csv")
    sel = d[(d.group == "period") & (d.ca == 0.01) & (d.eps_fixed == 0)
            & (d.triangulation == "rings") & (d.dz0 == 0.1) & d.eps_over_h.isin(SERIES_EPS)]
    return sel.sort_values(["eps_over_h", "n_rings"]).reset_index(drop=True)


def _extrapolations(runs: pd.DataFrame, col: str, err: str | None, **tags) -> list[dict]:
    out = []
    coarsest = runs.n_rings.min()
    for drop in (False, True):
        q0 = runs[runs.n_rings != coarsest] if drop else runs
        for k in (1, 2, 3):
            for sets in itertools.combinations(SERIES_EPS, k):
                q = q0[q0.eps_over_h.isin(sets)]
                if len(q) < 3 or q.groupby("eps_over_h").size().min() < 2:
                    continue
                ex = richardson(q.h.values, q[col].values,
                                None if err is None else q[err].values,
                                groups=q.eps_over_h.values if k > 1 else None)
                for form, v in ex.models.items():
                    out.append(dict(**tags, series="+".join(f"{e:g}" for e in sets),
                                    meshes="without coarsest" if drop else "all",
                                    form="p fitted" if "fitted" in form else form,
                                    p=ex.p if "fitted" in form else float(form[2:]),
                                    limit=v, n_runs=len(q)))
    return out


def period_extrapolations(runs: pd.DataFrame) -> pd.DataFrame:
    s = pd.read_csv(RES / "differences_series.csv")
    rows = []
    for win in WINDOWS:
        for meth in ESTIMATORS:
            per, per_err = [], []
            for _, r in runs.iterrows():
                ser = s[s.case_id == r.case_id]
                w = ser[(ser.t >= win) & (ser.tilt < 0.01)]
                e = estimate_period(w.t.values, w.kappa_y.values, method=meth)
                per.append(e.period if e.ok else np.nan)
                per_err.append(e.period_err if e.ok else np.nan)
            q = runs.assign(T=per, T_err=per_err).dropna(subset=["T"])
            rows += _extrapolations(q, "T", "T_err", quantity="period", window=f"t >= {win:g}",
                                    estimator=meth)
    return pd.DataFrame(rows)


def amplitude_extrapolations(runs: pd.DataFrame) -> pd.DataFrame:
    return pd.DataFrame(_extrapolations(runs, "kappa_max", None, quantity="amplitude",
                                        window="t >= 40", estimator="max |a kappa_y|"))


def limit_of(ex: pd.DataFrame) -> tuple[float, float, float, float]:
    v = ex.limit.values
    return float(np.median(v)), float(np.std(v, ddof=1)), float(v.min()), float(v.max())


def value_rows(runs: pd.DataFrame, quantity: str, col: str, x0: float, sd: float) -> list[dict]:
    rows = []
    for _, r in runs.iterrows():
        bound = (abs(r[col] - x0) + sd) / x0 + TOL_SHARE[quantity]
        rows.append(dict(
            quantity=quantity, n_rings=int(r.n_rings), eps_over_h=float(r.eps_over_h),
            tol=float(r.tol), precision="float64", error=round(bound, 4),
            conditions="E_V 47, Ca 0.01, flapping (C start)",
            reference=f"continuum limit {x0:.3f} +- {sd:.3f} (h -> 0, eps/h series 0.2-0.8)",
            evidence=f"docs/results/differences.csv case {r.case_id} ({col} {r[col]:.4f}); "
                     f"limit: docs/results/period_extrapolations.csv; {TOL_EVIDENCE}",
            note=f"{quantity} {r[col]:.4f} at n_rings {int(r.n_rings)}, eps/h "
                 f"{r.eps_over_h:g}"))
    return rows


def regime_agreement() -> pd.DataFrame:
    """Per E_V (random 1e-4 start, seed 0): the regime on each mesh where it was run."""
    tabs = [pd.read_csv(RES / "bifurcation.csv")]
    if (RES / "bifurcation_meshes.csv").exists():
        tabs.append(pd.read_csv(RES / "bifurcation_meshes.csv"))
    d = pd.concat(tabs, ignore_index=True)
    d = d[(d.perturbation == "random") & (d.amplitude == 1e-4) & (d.seed == 0)
          & (d.ca == 0.01)]
    meshes = sorted(d.n_rings.unique())
    evs = sorted(set(d[d.n_rings > min(meshes)].ev))
    rows = []
    for ev in evs:
        row = {"ev": ev}
        for n in meshes:
            r = d[(d.ev == ev) & (d.n_rings == n)]
            row[f"regime_n{n}"] = r.regime.iloc[0] if len(r) else ""
            row[f"t_reached_n{n}"] = float(r.t_reached.iloc[0]) if len(r) else np.nan
        for a, b in zip(meshes[:-1], meshes[1:]):
            ra, rb = row[f"regime_n{a}"], row[f"regime_n{b}"]
            row[f"agree_n{a}_n{b}"] = (ra == rb) if ra and rb else None
        rows.append(row)
    return pd.DataFrame(rows)


def regime_rows(agree: pd.DataFrame) -> list[dict]:
    rows = []
    for col in [c for c in agree.columns if c.startswith("agree_")]:
        a, b = (int(x[1:]) for x in col.split("_")[1:])
        got = agree[agree[col].notna()]
        if got.empty:
            continue
        frac = 1.0 - got[col].astype(bool).mean()
        differ = ", ".join(f"{r.ev:g} ({r[f'regime_n{a}']} vs {r[f'regime_n{b}']})"
                           for _, r in got[~got[col].astype(bool)].iterrows())
        rows.append(dict(
            quantity="regime", n_rings=a, eps_over_h=0.4, tol=1e-3, precision="float64",
            error=round(float(frac), 4),
            conditions=f"random 1e-4 start, Ca 0.01, E_V {got.ev.min():g}-{got.ev.max():g} "
                       f"({len(got)} values)",
            reference=f"the regime at n_rings {b}, same E_V and seed",
            evidence=f"docs/results/bifurcation_meshes_agreement.csv (E_V "
                     f"{', '.join(f'{v:g}' for v in got.ev)})",
            note=("differs at E_V " + differ) if differ else "the same regime at every E_V"))
    return rows


def main() -> int:
    runs = mesh_series()
    pex, aex = period_extrapolations(runs), amplitude_extrapolations(runs)
    ext = pd.concat([pex, aex], ignore_index=True)
    ext.to_csv(RES / "period_extrapolations.csv", index=False, float_format="%.6g")
    T0, Tsd, Tlo, Thi = limit_of(pex)
    A0, Asd, Alo, Ahi = limit_of(aex)
    agree = regime_agreement()
    agree.to_csv(RES / "bifurcation_meshes_agreement.csv", index=False)
    rows = (value_rows(runs, "period", "period", T0, Tsd)
            + value_rows(runs, "amplitude", "kappa_max", A0, Asd)
            + regime_rows(agree) + floquet_rows())
    table = validate_fidelity_table(pd.DataFrame(rows, columns=list(TABLE_COLUMNS)))
    out = table.assign(n_rings=table.n_rings.astype("Int64"))
    for path in (RES / "fidelity.csv", ROOT / "sheetlab" / "data" / "fidelity.csv"):
        out.to_csv(path, index=False)
    replace_section(RESULTS, SECTION, report(table, pex, T0, Tsd, Tlo, Thi, A0, Asd, Alo, Ahi,
                                             agree), header="# Scientific results\n")
    print(report(table, pex, T0, Tsd, Tlo, Thi, A0, Asd, Alo, Ahi, agree))
    return 0


def _best(table, q):
    t = table[(table.quantity == q) & table.error.notna()]
    return t.loc[t.error.idxmin()] if len(t) else None


def report(table, pex, T0, Tsd, Tlo, Thi, A0, Asd, Alo, Ahi, agree) -> str:
    lines = [
        "Command: `python benchmarks/fidelity_table.py` (reads the tables below; no "
        "simulation). Output: `docs/results/fidelity.csv` (packaged as "
        "`sheetlab/data/fidelity.csv`, read by `sheetlab.fidelity.choose_fidelity` and by "
        "`--fidelity auto` of `simulate`, `sweep` and `stability`).",
        "",
        "Each row: a quantity, a setting (n_rings, ε/h, RKC tol, precision), the accuracy "
        "it is shown to reach (`error`) and the runs that show it. Period and amplitude: a "
        "bound on the relative error against the continuum limit, (|x − x0| + sd)/x0 plus "
        "the tolerance's share; regime: the fraction of the E_V tested where the label "
        "differs from the next finer mesh's. `--fidelity auto --quantity Q --accuracy A` "
        "takes the cheapest row of Q with error ≤ A (fewest rings, then loosest tol, then "
        "float32) and refuses (exit 2) when there is none.",
        "",
        f"- **Period at E_V 47 (continuum limit): {T0:.2f} ± {Tsd:.2f}** (median ± sd over "
        f"{len(pex)} extrapolations h → 0: fit form p fitted / 1 / 2 × ε/h series alone, "
        f"pairs, all three × meshes all / without n_rings 8 × window t ≥ 40 / 100 × "
        f"estimator zero crossings / FFT / auto; full range {Tlo:.2f}–{Thi:.2f}; "
        "`docs/results/period_extrapolations.csv`). The single-fit ± 0.05 of the joint fit "
        "alone understated it.",
        f"- **Amplitude max |a κ_y| at E_V 47: {A0:.3f} ± {Asd:.3f}** (same, over fit forms, "
        f"series and meshes; range {Alo:.3f}–{Ahi:.3f}).",
        "",
        "| quantity | n_rings | ε/h | tol | precision | error shown | conditions | note |",
        "|---|---:|---:|---:|---|---:|---|---|",
    ]
    for _, r in table.iterrows():
        err = "no evidence" if not np.isfinite(r.error) else f"{r.error:.3g}"
        n = "—" if not np.isfinite(r.n_rings) else f"{int(r.n_rings)}"
        tol = "—" if not np.isfinite(r.tol) else f"{r.tol:g}"
        lines.append(f"| {r.quantity} | {n} | {r.eps_over_h:g} | {tol} | {r.precision} | "
                     f"{err} | {r.conditions} | {r.note} |")
    lines += ["", "Best shown per quantity:", ""]
    for q in ("period", "amplitude", "regime", "threshold", "growth_rate"):
        b = _best(table, q)
        lines.append(f"- {q}: " + ("no evidence (auto refuses)" if b is None else
                                    f"{b.error:.3g} at n_rings {int(b.n_rings)}, ε/h "
                                    f"{b.eps_over_h:g}"))
    if len(agree):
        lines += ["", "Regimes of the random 1e-4 start (seed 0) on each mesh "
                  "(`docs/results/bifurcation_meshes_agreement.csv`):", ""]
        cols = [c for c in agree.columns if c.startswith("regime_")]
        lines.append("| E_V | " + " | ".join(c.replace("regime_n", "n_rings ") for c in cols)
                     + " | " + " | ".join(c.replace("agree_n", "").replace("_n", " = ")
                                          for c in agree.columns if c.startswith("agree_"))
                     + " |")
        lines.append("|---:|" + "---|" * (len(cols) + sum(c.startswith("agree_")
                                                           for c in agree.columns)))
        for _, r in agree.iterrows():
            cells = [r[c] or "—" for c in cols]
            ag = ["—" if r[c] is None or (isinstance(r[c], float) and np.isnan(r[c]))
                  else ("yes" if r[c] else "**no**")
                  for c in agree.columns if c.startswith("agree_")]
            lines.append(f"| {r.ev:g} | " + " | ".join(cells) + " | " + " | ".join(ag) + " |")
    es = RES / "early_stop_check.csv"
    if es.exists() and (RES / "bifurcation_meshes.csv").exists():
        full = pd.read_csv(es)
        early = pd.read_csv(RES / "bifurcation_meshes.csv")
        lines += ["", "Early stop (flat runs end once `sheetlab.regimes.settled` says flat: "
                  "deflection < 1e-4 over a 100-unit window and, extrapolated to t = 800 at its "
                  "window-to-window growth, still below it). The same cases run to 800 "
                  "(`benchmarks/early_stop_check.py`, `docs/results/early_stop_check.csv`):", ""]
        for r in full.itertuples():
            e = early[(early.ev == r.ev) & (early.n_rings == r.n_rings)
                      & (early.seed == r.seed)]
            if len(e):
                e = e.iloc[0]
                lines.append(f"- E_V {r.ev:g}, n_rings {r.n_rings}: stopped at t = "
                             f"{e.t_reached:g} as {e.regime} (deflection {e.deflection:.1e}); "
                             f"run to {r.t_reached:g}: {r.regime} (deflection "
                             f"{r.deflection:.1e}) — "
                             + ("the same regime" if r.regime == e.regime else
                                "**a different regime**"))
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
