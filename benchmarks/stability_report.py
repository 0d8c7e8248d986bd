"""Report of benchmarks/stability_continuum.py: tables, continuum limits, figure, docs sections.

Called by ``python benchmarks/stability_continuum.py --report``; reads the case
folders of the work directory (whatever has been computed) and rewrites

- docs/results/stability.csv, docs/results/stability_thresholds.csv,
- docs/results_stability.png,
- the "## Floquet stability of the rolling disk" section of docs/results.md,
- the "## Floquet stability: cost" section of docs/performance.md.
"""

from __future__ import annotations

import os
import platform
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from scipy.interpolate import CubicSpline

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _docs import replace_section

from sheetlab.continuum import continuum_limit, continuum_limit_2d
from sheetlab.stability import thresholds
from sim.mesh import disk_mesh

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results.md"
PERF = ROOT / "docs" / "performance.md"
SECTION = "## Floquet stability of the rolling disk"
PERF_SECTION = "## Floquet stability: cost"
SHAPES = {"S": 22.0, "M": 38.0, "C": 48.0}   # the paper's M1, M2, M3


def load(work: Path, tri: str = "rings") -> dict[tuple[int, float], pd.DataFrame]:
    """The case tables of one triangulation (dihedral bending), keyed by (n_rings, eps/h)."""
    out = {}
    for d in sorted(work.glob("nr*_e*")):
        f = d / "stability.csv"
        if "_nu" in d.name:
            continue
        if f.exists() and d.name.endswith("_spiral") == (tri == "spiral"):
            t = pd.read_csv(f)
            if len(t):
                out[(int(t.n_rings.iloc[0]), float(t.eps_over_h.iloc[0]))] = t
    return out


def load_nu(work: Path) -> dict[tuple[int, str], pd.DataFrame]:
    """Tables with a plate Poisson ratio, keyed by (n_rings, nu)."""
    out = {}
    for d in sorted(work.glob("nr*_e0.4_nu*")):
        f = d / "stability.csv"
        if f.exists():
            t = pd.read_csv(f)
            if len(t):
                out[(int(t.n_rings.iloc[0]), str(t.bending_poisson.iloc[0]))] = t
    return out


def base_cost(work: Path, n: int, eps: float) -> tuple[float, int]:
    f = work / f"nr{n}_e{eps:g}" / "base.npz"
    if not f.exists():
        return np.nan, 0
    with np.load(f) as z:
        return (float(z["wall_s"]) if "wall_s" in z else np.nan), int(z["n_rhs"])


def shape_sigma(t: pd.DataFrame, lab: str) -> pd.Series:
    """The fastest growth rate of shape ``lab`` per E_V (NaN where absent)."""
    evs = np.sort(t.ev.unique())
    s = t[t["shape"] == lab].groupby("ev")["growth_rate"].max()
    return s.reindex(evs)


def crossing(ev: np.ndarray, sig: np.ndarray) -> float:
    """First upward zero of sig(ev): the root of a cubic spline through the finite points
    (linear interpolation's error at a step of 2 is ~0.1 in E_V, the size of the last
    refinements' steps)."""
    ok = np.isfinite(sig)
    ev, sig = np.asarray(ev, float)[ok], np.asarray(sig, float)[ok]
    for a in range(len(ev) - 1):
        if sig[a] < 0 <= sig[a + 1]:
            lin = float(ev[a] + (ev[a + 1] - ev[a]) * (-sig[a]) / (sig[a + 1] - sig[a]))
            if len(ev) < 4:
                return lin
            roots = CubicSpline(ev, sig).solve(0.0, extrapolate=False)
            roots = roots[(roots >= ev[a]) & (roots <= ev[a + 1])]
            return float(roots[0]) if len(roots) else lin
    return np.nan


def sigma_limit(tables: dict, lab: str, meshes: list[int]):
    """sigma extrapolated to h -> 0 at each E_V common to ``meshes`` (eps/h 0.4)."""
    sig = {n: shape_sigma(tables[(n, 0.4)], lab) for n in meshes}
    evs = sorted(set.intersection(*[set(s.dropna().index) for s in sig.values()]))
    rows = []
    for ev in evs:
        h = [disk_mesh(n).spacing for n in meshes]
        y = [sig[n][ev] for n in meshes]
        lim = continuum_limit(h, y)
        rows.append((ev, lim.value, lim.error, lim.order, lim.asymptotic))
    return pd.DataFrame(rows, columns=["ev", "sigma", "err", "order", "asymptotic"])


def sigma_limit_2d(tables: dict, lab: str):
    """sigma extrapolated to h = eps = 0 at each E_V from every ring case that has it."""
    rows = []
    evs = sorted(set().union(*[set(t.ev.unique()) for t in tables.values()]))
    for ev in evs:
        h, e, y = [], [], []
        for (n, eps), t in tables.items():
            v = shape_sigma(t, lab).get(ev, np.nan)
            if np.isfinite(v):
                sp = disk_mesh(n).spacing
                h.append(sp), e.append(eps * sp), y.append(v)
        try:
            lim = continuum_limit_2d(h, e, y)
        except ValueError:
            continue
        rows.append((ev, lim.value, lim.error, lim.order, len(y)))
    return pd.DataFrame(rows, columns=["ev", "sigma", "err", "order", "n"])


def _fmt(x, nd=1):
    return f"{x:.{nd}f}" if np.isfinite(x) else "—"


def report(work: Path, cases: dict) -> None:
    tables = load(work)
    spiral = load(work, "spiral")
    if not tables:
        raise SystemExit(f"no tables under {work}")
    out_dir = ROOT / "docs" / "results"
    table = pd.concat(list(tables.values()) + list(spiral.values()), ignore_index=True)
    table.to_csv(out_dir / "stability.csv", index=False, float_format="%.6g")
    thr_rows = []
    for (n, eps), t in tables.items():
        thr_rows.append(thresholds(t).assign(n_rings=n, eps_over_h=eps, ev_err=np.nan,
                                             order=np.nan, meshes=""))
    mesh_series = sorted(n for (n, e) in tables if e == 0.4
                         and len(tables[(n, e)].ev.unique()) >= 20)
    h_of = {n: disk_mesh(n).spacing for n in mesh_series}
    # per shape: thresholds per mesh and two continuum limits
    lim_rows, lim_text, sig_lims, sig2, crosses = [], [], {}, {}, {}
    for lab, paper in SHAPES.items():
        cross = {n: crossing(np.sort(tables[(n, 0.4)].ev.unique()),
                             shape_sigma(tables[(n, 0.4)], lab).to_numpy())
                 for n in mesh_series}
        fin = [n for n in mesh_series if np.isfinite(cross[n])]
        direct = None
        if len(fin) >= 2 and fin[-1] == mesh_series[-1]:
            direct = continuum_limit([h_of[n] for n in fin], [cross[n] for n in fin])
        sl = sigma_limit(tables, lab, mesh_series) if len(mesh_series) >= 3 else None
        sig_lims[lab] = sl
        from_sigma = lo = hi = np.nan
        if sl is not None and len(sl):
            e = sl.ev.to_numpy()
            from_sigma = crossing(e, sl.sigma.to_numpy())
            lo = crossing(e, (sl.sigma + sl.err).to_numpy())
            hi = crossing(e, (sl.sigma - sl.err).to_numpy())
        lim_rows.append({"kind": "continuum", "name": lab, "shape": lab,
                         "ev_cross": direct.value if direct else np.nan,
                         "ev_err": direct.error if direct else np.nan,
                         "order": direct.order if direct else np.nan,
                         "ev_lo": lo, "ev_hi": hi,
                         "note": (f"h->0 of the thresholds on n_rings {fin}; ev_lo/ev_hi: "
                                  f"where sigma(h->0) +- err crosses 0 (meshes "
                                  f"{mesh_series}), central {from_sigma:.2f}"),
                         "n_rings": 0, "eps_over_h": 0.4, "meshes": " ".join(map(str, fin))})
        s2 = sigma_limit_2d(tables, lab)
        sig2[lab] = s2
        c2 = lo2 = hi2 = np.nan
        if len(s2):
            e2 = s2.ev.to_numpy()
            c2 = crossing(e2, s2.sigma.to_numpy())
            lo2 = crossing(e2, (s2.sigma + s2.err).to_numpy())
            hi2 = crossing(e2, (s2.sigma - s2.err).to_numpy())
        lim_rows[-1].update(ev_cross_2d=c2, ev_lo_2d=lo2, ev_hi_2d=hi2)
        crosses[lab] = cross
        per = "; ".join(f"{n}: {_fmt(cross[n])}" for n in mesh_series)
        d = (f"{direct.value:.1f} ± {direct.error:.1f} (fitted order {direct.order:.2f})"
             if direct else "no extrapolation (the finest mesh does not cross in E_V 10–70)")
        if direct is not None and not direct.asymptotic:
            d = f"not a continuum limit ({direct.note}; the fit gives {d})"
        lim_text.append(f"| {lab} | {paper:g} | {per} | {d} | {_fmt(from_sigma)} "
                        f"[{_fmt(lo)}, {_fmt(hi)}] | {_fmt(c2)} [{_fmt(lo2)}, {_fmt(hi2)}] |")
    # sigma at fixed E_V against the mesh, and its limit (the C question)
    fixed = ["| E_V | shape | " + " | ".join(f"n_rings {n}" for n in mesh_series)
             + " | h → 0 | h, ε → 0 |", "|---:|---|" + "---:|" * (len(mesh_series) + 2)]
    verdict, verdict2 = {}, {}
    for ev in (30.0, 40.0, 50.0, 60.0):
        for lab in SHAPES:
            vals = [shape_sigma(tables[(n, 0.4)], lab).get(ev, np.nan) for n in mesh_series]
            sl = sig_lims[lab]
            row = sl[sl.ev == ev] if sl is not None else pd.DataFrame()
            lim = (f"{row.sigma.iloc[0]:+.4f} ± {row.err.iloc[0]:.4f}" if len(row) else "—")
            if len(row) and not row.asymptotic.iloc[0]:
                lim += " (not asymptotic)"
            if len(row) and row.asymptotic.iloc[0]:
                verdict[(lab, ev)] = (row.sigma.iloc[0], row.err.iloc[0])
            r2 = sig2[lab][sig2[lab].ev == ev] if len(sig2.get(lab, [])) else pd.DataFrame()
            lim2 = (f"{r2.sigma.iloc[0]:+.4f} ± {r2.err.iloc[0]:.4f}" if len(r2) else "—")
            if len(r2):
                verdict2[(lab, ev)] = (r2.sigma.iloc[0], r2.err.iloc[0])
            fixed.append(f"| {ev:g} | {lab} | " + " | ".join(
                f"{v:+.4f}" if np.isfinite(v) else "—" for v in vals) + f" | {lim} | {lim2} |")
    c_neg = [ev for (lab, ev), (v, e) in verdict.items() if lab == "C" and v + e < 0]
    c_pos = [ev for (lab, ev), (v, e) in verdict.items() if lab == "C" and v - e > 0]
    c_zero = [ev for (lab, ev), (v, e) in verdict.items() if lab == "C" and v - e <= 0 <= v + e]

    def _evs(x):
        return ", ".join(f"{e:g}" for e in x)

    c_text = (f"The C mode: extrapolated to h → 0 its growth rate is negative beyond its error "
              f"at E_V {_evs(c_neg) or '(none)'}, consistent with zero at "
              f"{_evs(c_zero) or '(none)'} and positive beyond its error at "
              f"{_evs(c_pos) or '(none)'}")
    c2n = [ev for (lab, ev), (v, e) in verdict2.items() if lab == "C" and v + e < 0]
    c_text += (f"; in the two-length extrapolation negative beyond its error at E_V "
               f"{_evs(c2n) or '(none)'}.")
    allthr = pd.concat(thr_rows + [pd.DataFrame(lim_rows)], ignore_index=True)
    allthr.to_csv(out_dir / "stability_thresholds.csv", index=False, float_format="%.4g")

    # figure: every mesh, per shape, and sigma(h -> 0)
    fig = Figure(figsize=(11, 3.6), layout="constrained")
    axes = fig.subplots(1, 3, sharey=True)
    cmap = {n: c for n, c in zip(mesh_series, ("0.75", "0.55", "C0", "C1", "C3", "C4"))}
    for ax, lab in zip(axes, SHAPES):
        for n in mesh_series:
            s = shape_sigma(tables[(n, 0.4)], lab)
            ax.plot(s.index, s.to_numpy(), "-", color=cmap[n], lw=1, label=f"n_rings {n}")
        sl = sig_lims[lab]
        if sl is not None and len(sl):
            ax.plot(sl.ev, sl.sigma, "k--", lw=1.2, label="h → 0")
            ax.fill_between(sl.ev, sl.sigma - sl.err, sl.sigma + sl.err, color="k", alpha=0.12,
                            lw=0)
        s2 = sig2.get(lab)
        if s2 is not None and len(s2):
            ax.plot(s2.ev, s2.sigma, "-", color="C2", lw=1.4, label="h, ε → 0 (two lengths)")
            ax.fill_between(s2.ev, s2.sigma - s2.err, s2.sigma + s2.err, color="C2",
                            alpha=0.15, lw=0)
        ax.axhline(0, color="k", lw=0.6)
        ax.axvline(SHAPES[lab], color="0.5", ls=":", lw=0.8)
        ax.set_title(f"{lab} mode (paper's threshold {SHAPES[lab]:g}, dotted)", fontsize=9)
        ax.set_xlabel("$E_V$")
        ax.set_ylim(-0.25, 0.3)
    axes[0].set_ylabel(r"growth rate $\sigma$ (1/$\dot\gamma$ units)")
    axes[0].legend(fontsize=7)
    fig.savefig(ROOT / "docs" / "results_stability.png", dpi=130)

    # eps and fixed-eps tables at E_V 30 and 40
    def at(t, ev, lab):
        s = t[(t.ev == ev) & (t["shape"] == lab)]
        return f"{s.growth_rate.max():+.4f}" if len(s) else "—"

    sep = ["| n_rings | ε/h | ε | E_V | σ_S | σ_M | σ_C |", "|---:|---:|---:|---:|---:|---:|---:|"]
    for (n, eps), t in sorted(tables.items()):
        for ev in (30.0, 40.0):
            if ev in set(t.ev):
                sep.append(f"| {n} | {eps:g} | {eps * disk_mesh(n).spacing:.4f} | {ev:g} | "
                           f"{at(t, ev, 'S')} | {at(t, ev, 'M')} | {at(t, ev, 'C')} |")
    tri = ["| E_V | σ_S rings | σ_S spiral | σ_M rings | σ_M spiral | σ_C rings | σ_C spiral |",
           "|---:|---:|---:|---:|---:|---:|---:|"]
    for (n, eps), t in sorted(spiral.items()):
        ring = tables.get((n, eps))
        for ev in sorted(t.ev.unique()):
            cells = []
            for lab in SHAPES:
                cells += [at(ring, ev, lab) if ring is not None else "—", at(t, ev, lab)]
            tri.append(f"| {ev:g} | " + " | ".join(cells) + " |")
    eps_thr = ["| n_rings | ε/h | S | M | C |", "|---:|---:|---:|---:|---:|"]
    for (n, eps), t in sorted(tables.items()):
        if len(t.ev.unique()) < 20:
            continue
        c = [crossing(np.sort(t.ev.unique()), shape_sigma(t, lab).to_numpy()) for lab in SHAPES]
        eps_thr.append(f"| {n} | {eps:g} | " + " | ".join(_fmt(x) for x in c) + " |")

    # each eps/h series to h -> 0 on its own: one physical limit (eps -> 0 with h) if they agree
    per_eps = ["| ε/h | meshes | S | M | C | σ_S(40) | σ_C(40) |", "|---:|---|---|---|---|---|---|"]
    for eps in sorted({e for (_, e) in tables}):
        ms = sorted(n for (n, e) in tables if e == eps and len(tables[(n, e)].ev.unique()) >= 20)
        if len(ms) < 2:
            continue
        cells = []
        for lab in SHAPES:
            cr = [crossing(np.sort(tables[(n, eps)].ev.unique()),
                           shape_sigma(tables[(n, eps)], lab).to_numpy()) for n in ms]
            ok = [(disk_mesh(n).spacing, c) for n, c in zip(ms, cr) if np.isfinite(c)]
            if len(ok) >= 2 and np.isfinite(cr[-1]):
                lim = continuum_limit(*zip(*ok))
                cells.append(f"{lim.value:.1f} ± {lim.error:.1f}")
            else:
                cells.append("—")
        for lab in ("S", "C"):
            ys = [shape_sigma(tables[(n, eps)], lab).get(40.0, np.nan) for n in ms]
            if all(np.isfinite(ys)):
                lim = continuum_limit([disk_mesh(n).spacing for n in ms], ys)
                cells.append(f"{lim.value:+.3f} ± {lim.error:.3f}")
            else:
                cells.append("—")
        per_eps.append(f"| {eps:g} | {', '.join(map(str, ms))} | " + " | ".join(cells) + " |")

    fin = mesh_series[-1]
    order12 = " < ".join(sorted(SHAPES, key=lambda lab: crosses[lab].get(12, np.inf)))
    order_fin = " < ".join(sorted(SHAPES, key=lambda lab: np.nan_to_num(crosses[lab][fin],
                                                                          nan=np.inf)))

    def sig_at(n, eps, ev, lab):
        t = tables.get((n, eps))
        return shape_sigma(t, lab).get(ev, np.nan) if t is not None else np.nan

    fe = sorted((n, e) for (n, e) in tables if abs(e * disk_mesh(n).spacing - 0.4 *
                                                   disk_mesh(12).spacing) < 1e-6)
    fe_txt = {lab: " → ".join(f"{sig_at(n, e, 30.0, lab):+.3f}" for n, e in fe)
              for lab in SHAPES}
    eh = sorted(e for (n, e) in tables if n == 16 and len(tables[(n, e)].ev.unique()) >= 20)
    eh_txt = {lab: " / ".join(f"{sig_at(16, e, 30.0, lab):+.3f}" for e in eh) for lab in SHAPES}
    reading = f"""Reading:

- On every mesh the three thresholds rise with refinement, and the steps shrink slowly
  (fitted orders 0.4–0.5, near the 1/2 of the disk's edge-singular traction smoothed
  over ε ∝ h): the finest mesh's values are lower bounds of the continuum thresholds,
  S ≥ {_fmt(crosses['S'][fin])}, M ≥ {_fmt(crosses['M'][fin])}, C ≥ {_fmt(crosses['C'][fin])}
  (n_rings {fin}). The continuum S threshold lies near 29–32 with an error of ±5 or more;
  M and C are only bounded from below by these meshes.
- Order of onset: {order12} at the paper's mesh (n_rings 12); {order_fin} at n_rings
  {fin}, the paper's order (S, then M, then C).
- Mesh against regularization, σ at E_V 30: with ε fixed (0.0330) and h refined
  (n_rings {', '.join(str(n) for n, _ in fe)}), σ_C goes {fe_txt['C']} while σ_S goes
  {fe_txt['S']} and σ_M {fe_txt['M']}; with the mesh fixed (n_rings 16) and ε/h
  {' / '.join(f'{e:g}' for e in eh)}, σ_S is {eh_txt['S']}, σ_M {eh_txt['M']} and σ_C
  {eh_txt['C']}. The S and M modes move with ε (the regularization, which a mesh series at
  fixed ε/h refines with h); the C instability follows the mesh spacing at fixed ε, a
  discretization effect at the scale h that refinement removes.
- The other triangulation at the same node count (625, spiral) is more C-unstable
  (σ_C(30) {sig_at(12, 0.4, 30.0, 'C'):+.3f} on rings, see the table below): the size of
  the spurious C growth depends on how the disk is triangulated.
"""

    nus = load_nu(work)
    nu_lines = ["| bending | n_rings | S | M | C | σ_C(10) | σ_C(30) | σ_S(30) |",
                "|---|---:|---:|---:|---:|---:|---:|---:|"]
    cases_nu = [(("dihedral (ν ≈ −0.25)"), n, tables[(n, 0.4)]) for n in mesh_series
                if (n, 0.4) in tables and n in {n2 for n2, _ in nus}]
    cases_nu += [(f"plate ν = {nu}", n, t) for (n, nu), t in sorted(nus.items(),
                                                                   key=lambda k: (k[0][1], k[0][0]))]
    for label, n, t in cases_nu:
        evs = np.sort(t.ev.unique())
        cr = [crossing(evs, shape_sigma(t, lab).to_numpy()) for lab in SHAPES]
        first = [f"< {evs[0]:g}" if np.isnan(c) and shape_sigma(t, lab).iloc[0] > 0 else _fmt(c)
                 for c, lab in zip(cr, SHAPES)]
        sc = shape_sigma(t, "C")
        ss = shape_sigma(t, "S")
        nu_lines.append(f"| {label} | {n} | " + " | ".join(first) + " | "
                        + " | ".join(f"{v:+.3f}" if np.isfinite(v) else "—"
                                     for v in (sc.get(10.0, np.nan), sc.get(30.0, np.nan),
                                               ss.get(30.0, np.nan))) + " |")

    body = f"""Command: `python benchmarks/stability_continuum.py --cases mesh --cases eps
--cases fixed-eps --report` (each case is `sheetlab stability --ev 10:70:2 --n-rings N
--eps-over-h E --out DIR`, resumable). Tables: `docs/results/stability.csv` (every case),
`docs/results/stability_thresholds.csv` (thresholds per case; rows `kind = continuum`:
the extrapolation to h → 0 with `ev_err`). Ca = 0.01, E_V step 2.

Method: the flat rolling disk's out-of-plane period map over T/8 (`sim.rolling`,
`sim.floquet`), 16 exponential-midpoint steps, each applied through an A- and L-stable
rational approximation of order 5 (one LU per step; it equals the dense-exponential
map to 1e-7 in the tests and gives the same growth rates to 1e-7 at n_rings 8), leading
multipliers by block subspace iteration (residual 1e-8); σ = ln|μ|/τ. The base state
(4 strain units of transient, RKC tol 1e-7) is computed once per mesh and ε.

Thresholds per shape (E_V where the fastest mode of that shape crosses zero) on each
mesh at ε/h = 0.4, and two continuum limits: (a) the thresholds extrapolated to h → 0
(`sheetlab.continuum.continuum_limit`: fixed orders 1/2, 1, 2 and the fitted order on
the finest 2…all meshes; the error is the spread of the admissible fits combined with
the central fit's error), (b) where σ extrapolated to h → 0 at each E_V (all meshes,
the same fit forms and subsets) crosses zero, with the range where σ ± its error does,
(c) the same with σ extrapolated in the two lengths separately, σ = σ0 + a ε^p + b h^q
over every ring case that has the E_V (`sheetlab.continuum.continuum_limit_2d`; the
mesh series, the ε/h series and the fixed-ε series together):

| shape | paper | threshold on n_rings … | (a) h → 0 of the thresholds | (b) σ(h → 0) = 0 [range] | (c) σ(h, ε → 0) = 0 [range] |
|---|---:|---|---|---|---|
{chr(10).join(lim_text)}

Growth rates at fixed E_V against the mesh (ε/h 0.4) and their limit:

{chr(10).join(fixed)}

{c_text}

Regularization and mesh separated (σ at E_V 30 and 40; fixed ε = 0.0330 is 0.4 h of
n_rings 12):

{chr(10).join(sep)}

Thresholds by ε/h:

{chr(10).join(eps_thr)}

Each ε/h series extrapolated to h → 0 on its own (ε → 0 with h; the three must share
one limit, the regularized Stokeslet's continuum):

{chr(10).join(per_eps)}

The other triangulation (`--triangulation spiral`, the same 625 nodes as n_rings 12
but no rings and no 1/8 symmetry: the full-period map, 128 steps), against the ring mesh
(ε/h 0.4):

{chr(10).join(tri)}

The bending energy's Poisson ratio. The dihedral energy bends as a plate of
stiffness ≈ 1.055 k_b and Poisson ratio ≈ −0.25 (`sim.plate.plate_constants`: −0.245 at
n_rings 12, −0.257 at 24), so a saddle is bent against K(1 − ν) ≈ 1.25 K where the
experiments' material (ν ≈ 0.5) gives 0.5 K. `sheetlab stability --bending-poisson NU`
adds the Gaussian-curvature term that sets the plate's ratio to NU (a rim term,
`sim.plate.poisson_correction`; the corrected Hessian stays positive semi-definite,
tested) in the linear analysis only; the simulator's nonlinear model keeps the dihedral
energy. Thresholds (ε/h 0.4; "< 2": unstable at every E_V computed):

{chr(10).join(nu_lines)}

{reading}
![Growth rates of the S, M, C modes on every mesh, and their h → 0 limit](results_stability.png)
"""
    replace_section(RESULTS, SECTION, body, header="# Scientific results\n")

    prow = []
    for (n, eps), t in sorted(tables.items()):
        per = t.groupby("ev").agg(wall=("wall_s", "first"), nmv=("n_matvec", "first"))
        bw, brhs = base_cost(work, n, eps)
        prow.append(f"| {n} | {eps:g} | {1 + 4 * n * (n + 1)} | {_fmt(bw, 0)} | {brhs} | "
                    f"{len(per)} | {per.wall.median():.1f} | {per.nmv.median():.0f} |")
    cost_txt = ""
    if (work / "cost.csv").exists():
        c = pd.read_csv(work / "cost.csv")
        lines = ["| n_rings | dense (s, CPU) | rational (s, CPU) | speed-up | σ_1 dense | σ_1 rational |",
                 "|---:|---:|---:|---:|---:|---:|"]
        for n, g in c.groupby("n_rings"):
            d, r = g[g.propagator == "dense"].iloc[0], g[g.propagator == "rational"].iloc[0]
            lines.append(f"| {n} | {d.cpu_s:.1f} | {r.cpu_s:.1f} | {d.cpu_s / r.cpu_s:.1f}× | "
                         f"{d.sigma_1:+.7f} | {r.sigma_1:+.7f} |")
        cost_txt = ("One E_V (30), dense against rational on the same machine, one after the "
                    "other (`python benchmarks/stability_continuum.py --cost`; CPU seconds, which "
                    "a busy machine inflates less than wall time):\n\n" + "\n".join(lines))
    perf = f"""Command: `python benchmarks/stability_continuum.py --cases mesh --report`
(machine: {platform.machine()}, {os.cpu_count()} cores, 24 GB, shared with other jobs while it
ran: timings are indicative; one BLAS thread). The base state is computed once per mesh
and ε (it does not depend on E_V). Per E_V: 16 analytic Jacobians (sparse elastic
Hessian times the dense mobility, O(N² nnz/row)), 16 LU factorizations (O(N³/3) each),
then block subspace iteration: each application propagates a block of vectors through
16 steps of 5 triangular solve pairs (BLAS-3).

| n_rings | ε/h | nodes | base state (s) | base rhs evals | E_V | per E_V (s, median) | vectors propagated per E_V |
|---:|---:|---:|---:|---:|---:|---:|---:|
{chr(10).join(prow)}

The dense-exponential map (`--propagator dense`, the reference) costs O(N³) per step with
a larger constant (Padé approximant and scaling-and-squaring).

{cost_txt}
"""
    replace_section(PERF, PERF_SECTION, perf)
    print(allthr[allthr.kind != "rank"].to_string(), file=sys.stderr)
