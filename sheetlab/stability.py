"""Floquet stability of the rolling disk over a list of E_V: table, thresholds, mode plots.

:func:`run_stability` computes the flat rolling base state once (it does not
depend on E_V, :mod:`sim.rolling`), then for each E_V the symmetry-reduced
out-of-plane period map (T/8 and the node relabelling) and its leading
multipliers by ARPACK (:mod:`sim.floquet`). A complex-conjugate pair is one
mode; modes are ranked by growth rate ``sigma = ln|mu| / (T/8)`` (the same as
``ln|mu^8| / T``) and named by :func:`sim.modeshape.classify_shape`. Rows are
appended to a CSV table after every E_V (atomically), and E_V already in the
table are skipped, so an interrupted run resumes.

:func:`thresholds` reads the table: the E_V at which the n-th mode turns
unstable (``sigma_n`` crossing zero, linearly interpolated between the
bracketing E_V) and, per shape label, where the fastest mode of that shape
crosses zero.
"""

from __future__ import annotations

import contextlib
import time
import zipfile
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from threadpoolctl import threadpool_limits

from sim.floquet import leading_multipliers
from sim.mesh import sheet_mesh
from sim.modeshape import classify_shape, real_shape
from sim.params import SheetParams
from sim.rolling import SECTORS, RollingBase, rolling_base_state, rolling_period_map

from ._atomic import atomic_output
from .plots import plot_growth_rates, plot_mode_shapes

__all__ = [
    "N_SAVED_MODES",
    "TABLE_COLUMNS",
    "plot_growth_rates",
    "plot_mode_shapes",
    "real_shape",
    "run_stability",
    "stability_rows",
    "thresholds",
]

TABLE_COLUMNS = ("ev", "mode", "growth_rate", "multiplier_abs", "multiplier_re",
                 "multiplier_im", "shape", "m_dominant", "odd_fraction", "n_rings", "ca",
                 "tau", "period", "n_steps", "n_matvec", "base_defect", "wall_s",
                 "eps_over_h", "epsilon", "h", "propagator", "residual", "triangulation",
                 "bending_poisson", "converged")

#: what rows of tables written before these columns existed were computed with
OLD_ROWS = {"eps_over_h": 0.4, "propagator": "dense", "triangulation": "rings",
            "bending_poisson": "dihedral", "converged": True}

#: The regularization of the stored tables when none is recorded (sim.hydro's default).
DEFAULT_EPS_OVER_H = 0.4

#: Leading modes per E_V whose shapes are saved.
N_SAVED_MODES = 4


def stability_rows(base: RollingBase, ev: float, *, n_modes: int = 6, n_steps: int = 16,
                   propagator: str = "rational", bending_poisson: float | None = None
                   ) -> tuple[list[dict], np.ndarray]:
    """Rows of the table for one E_V and the shapes of its leading modes.

    Parameters
    ----------
    base : RollingBase
    ev : float
    n_modes : int
        Distinct modes kept (a conjugate pair counts once).
    n_steps : int
        Exponential-midpoint steps per T/8.
    propagator : {"rational", "dense"}
        The step's exponential (:func:`sim.floquet.exponential_midpoint_steps`);
        ``"rational"`` also selects the block eigensolver.
    bending_poisson : float, optional
        Bend as a plate of this Poisson ratio (:func:`sim.rolling.z_jacobian`);
        ``None``: the dihedral energy of the simulator.

    Returns
    -------
    rows : list of dict
        One row per distinct mode, ranked by growth rate (an eigensolve that did
        not meet its tolerance gives rows with ``converged = False`` and its
        residual).
    shapes : (N_SAVED_MODES, N) complex array
        The leading modes' shapes.
    """
    t = time.perf_counter()
    params = SheetParams(ev=ev, ca=base.params.ca, kb_ratio=base.params.kb_ratio)
    pmap = rolling_period_map(base, params, n_steps=n_steps, propagator=propagator,
                              bending_poisson=bending_poisson)
    res = leading_multipliers(pmap, k=2 * n_modes + 1, tol=1e-10 if propagator == "dense"
                              else 1e-8)
    keep = res.multipliers.imag >= -1e-12 * np.abs(res.multipliers)
    mu, vec, sig = res.multipliers[keep], res.vectors[:, keep], res.growth_rates[keep]
    order = np.argsort(-sig, kind="stable")[:n_modes]
    wall = time.perf_counter() - t
    rows, shapes = [], np.zeros((N_SAVED_MODES, base.mesh.n_nodes), dtype=complex)
    for rank, q in enumerate(order, start=1):
        sc = classify_shape(vec[:, q], base.mesh)
        rows.append({"ev": float(ev), "mode": rank, "growth_rate": float(sig[q]),
                     "multiplier_abs": float(abs(mu[q])), "multiplier_re": float(mu[q].real),
                     "multiplier_im": float(mu[q].imag), "shape": sc.label,
                     "m_dominant": sc.m_dominant, "odd_fraction": round(sc.odd_fraction, 4),
                     "n_rings": int(base.mesh.shape["n_rings"]), "ca": base.params.ca,
                     "tau": base.tau, "period": base.period, "n_steps": int(n_steps),
                     "n_matvec": res.n_matvec, "base_defect": base.defect, "wall_s": wall,
                     "eps_over_h": round(base.epsilon / base.mesh.spacing, 6),
                     "epsilon": base.epsilon, "h": base.mesh.spacing,
                     "propagator": propagator, "residual": res.residual,
                     "triangulation": base.mesh.shape.get("triangulation", "rings"),
                     "bending_poisson": ("dihedral" if bending_poisson is None
                                         else f"{bending_poisson:g}"),
                     "converged": bool(res.converged)})
        if rank <= N_SAVED_MODES:
            shapes[rank - 1] = vec[:, q]
    return rows, shapes


def _atomic_csv(df: pd.DataFrame, path: Path) -> None:
    with atomic_output(path) as tmp:
        df.to_csv(tmp, index=False)


def _atomic_npz(path: Path, **arrays) -> None:
    with atomic_output(path) as tmp:
        np.savez_compressed(tmp, **arrays)


#: What reading a damaged resume file raises (a truncated zip, a wrong key or dtype, ...).
_DAMAGED = (OSError, ValueError, KeyError, TypeError, IndexError, EOFError,
            zipfile.BadZipFile, pd.errors.ParserError, pd.errors.EmptyDataError,
            UnicodeDecodeError)


def _load_or_compute_base(path: Path, n_rings: int, ca: float,
                          eps_over_h: float = DEFAULT_EPS_OVER_H,
                          triangulation: str = "rings") -> tuple[RollingBase, str]:
    """The base state cached in ``path`` (same mesh, Ca and epsilon), or computed and cached.

    The ring mesh takes the symmetry-reduced T/8 window; a mesh without that
    symmetry (``"spiral"``) the full period. A damaged cache is computed again.
    """
    mesh = sheet_mesh("disk", n_rings=n_rings, triangulation=triangulation)
    n_sectors = 1 if triangulation == "rings" else SECTORS
    params = SheetParams(ev=1.0, ca=ca)
    epsilon = float(eps_over_h) * mesh.spacing
    if path.exists():
        try:
            with open(path, "rb") as fh, np.load(fh) as z:  # our handle: closed on damage
                if (int(z["n_rings"]) == n_rings and float(z["ca"]) == float(ca)
                        and str(z.get("triangulation", "rings")) == triangulation
                        and abs(float(z["epsilon"]) - epsilon) <= 1e-12 * epsilon):
                    base = RollingBase(mesh=mesh, params=params, epsilon=float(z["epsilon"]),
                                       t0=float(z["t0"]), tau=float(z["tau"]),
                                       n_sectors=int(z["n_sectors"]), times=z["times"],
                                       states=z["states"], perm=z["perm"],
                                       defect=float(z["defect"]), n_rhs=int(z["n_rhs"]))
                    n = mesh.n_nodes
                    if base.states.ndim == 3 and base.states.shape[1:] == (n, 3) \
                            and base.times.shape == base.states.shape[:1] \
                            and base.perm.shape == (n,) and np.isfinite(base.states).all():
                        return base, "cached"
        except _DAMAGED:   # a damaged cache is computed again
            pass
    t = time.perf_counter()
    base = rolling_base_state(params, mesh, epsilon=epsilon, n_sectors=n_sectors)
    _atomic_npz(path, n_rings=n_rings, ca=ca, triangulation=triangulation,
                epsilon=base.epsilon, t0=base.t0, tau=base.tau,
                n_sectors=base.n_sectors, times=base.times, states=base.states, perm=base.perm,
                defect=base.defect, n_rhs=base.n_rhs, wall_s=time.perf_counter() - t)
    return base, "computed"


def run_stability(evs: Sequence[float], *, out_dir: Path, n_rings: int = 12, ca: float = 0.01,
                  n_modes: int = 6, n_steps: int = 16, eps_over_h: float = DEFAULT_EPS_OVER_H,
                  propagator: str = "rational", threads: int | None = 1,
                  triangulation: str = "rings", bending_poisson: float | None = None,
                  log: Callable[[str], None] | None = None) -> pd.DataFrame:
    """Compute (or resume) the stability table for ``evs`` in ``out_dir``.

    Writes ``stability.csv`` and ``modes.npz`` (``ev`` (E,), ``shapes`` (E,
    N_SAVED_MODES, N) complex, ``points`` (N, 3): the base state at ``t0``,
    where the shapes live) after every E_V, and caches the base state in
    ``base.npz`` (reused by a resumed run). Existing rows for another n_rings,
    Ca or ``eps_over_h`` raise ``ValueError``.

    Parameters
    ----------
    eps_over_h : float
        Stokeslet regularization over the mean edge length (the simulator's
        default 0.4).
    propagator : {"rational", "dense"}
        See :func:`stability_rows`.
    triangulation : {"rings", "spiral"}
        The disk mesh (:func:`sim.mesh.sheet_mesh`); the spiral mesh lacks the
        1/8-turn symmetry and takes the full-period map (8x the steps).
    bending_poisson : float, optional
        See :func:`stability_rows` (a table holds one choice).
    threads : int or None
        BLAS threads of the factorizations (``None``: the library's default,
        all cores); the default is one (docs/performance.md: "Floquet
        stability: cost").
    """
    if not (np.isfinite(eps_over_h) and eps_over_h > 0):
        raise ValueError(f"eps_over_h must be finite and > 0, got {eps_over_h!r}")
    if threads is not None and int(threads) < 1:
        raise ValueError(f"threads must be >= 1, got {threads!r}")
    out_dir = Path(out_dir)
    table_path, modes_path = out_dir / "stability.csv", out_dir / "modes.npz"
    try:
        old = pd.read_csv(table_path) if table_path.exists() \
            else pd.DataFrame(columns=TABLE_COLUMNS)
        missing = [c for c in TABLE_COLUMNS if c not in old.columns and c not in OLD_ROWS]
        if missing:
            raise ValueError(f"no {', '.join(missing[:3])} column")
        for c in ("ev", "n_rings", "ca"):
            old[c] = pd.to_numeric(old[c], errors="raise")
        if not np.isfinite(old["ev"].to_numpy(float)).all():
            raise ValueError("non-finite E_V")
    except _DAMAGED as exc:
        raise ValueError(f"cannot resume from {table_path}: not a stability table "
                         f"({str(exc)[:120]}); remove it or use another directory") from None
    for col, val in OLD_ROWS.items():   # tables from before a column existed
        if len(old) and col not in old:
            old[col] = val
        elif len(old):
            old[col] = old[col].fillna(val)
    if propagator not in ("rational", "dense"):
        raise ValueError(f"propagator must be 'rational' or 'dense', got {propagator!r}")
    if triangulation not in ("rings", "spiral"):
        raise ValueError(f"triangulation must be 'rings' or 'spiral', got {triangulation!r}")
    bp = "dihedral" if bending_poisson is None else f"{bending_poisson:g}"
    if len(old) and (set(old["n_rings"]) != {n_rings} or not np.allclose(old["ca"], ca)
                     or not np.allclose(old["eps_over_h"], eps_over_h)):
        raise ValueError(f"{table_path} holds another n_rings, Ca or eps/h; "
                         "use another directory")
    if len(old) and set(old["triangulation"]) != {triangulation}:
        raise ValueError(f"{table_path} holds another triangulation; use another directory")
    if len(old) and set(old["bending_poisson"].astype(str)) != {bp}:
        raise ValueError(f"{table_path} holds another bending model; use another directory")
    saved_ev, saved = [], []
    if modes_path.exists() and len(old):
        try:
            with open(modes_path, "rb") as fh, np.load(fh) as z:
                saved_ev, saved = list(z["ev"]), list(z["shapes"])
            if len(saved_ev) != len(saved):
                raise ValueError("ev and shapes differ in length")
        except _DAMAGED as exc:
            raise ValueError(f"cannot resume from {modes_path}: damaged ({str(exc)[:120]}); "
                             "remove it or pass --overwrite") from None
    done = {round(float(e), 9) for e in old["ev"]}
    todo = [float(e) for e in evs if round(float(e), 9) not in done]
    if log and len(todo) < len(evs):
        log(f"resuming: {len(evs) - len(todo)} E_V already in {table_path}")
    if not todo:
        return old
    t = time.perf_counter()
    base, how = _load_or_compute_base(out_dir / "base.npz", n_rings, ca, eps_over_h,
                                      triangulation)
    if log:
        log(f"base state ({how}): n_rings {n_rings}, Ca {ca:g}, eps/h {eps_over_h:g}, "
            f"T/8 = {base.tau:.6f} (rigid pi/2), defect {base.defect:.1e}, {base.n_rhs} rhs, "
            f"{time.perf_counter() - t:.0f} s")
    table = old
    for i, ev in enumerate(todo, start=1):
        # threadpool_limits applies its limit when made, so one per E_V
        with (threadpool_limits(limits=threads, user_api="blas") if threads is not None
              else contextlib.nullcontext()):
            rows, shapes = stability_rows(base, ev, n_modes=n_modes, n_steps=n_steps,
                                          propagator=propagator,
                                          bending_poisson=bending_poisson)
        new = pd.DataFrame(rows, columns=TABLE_COLUMNS)
        table = new if not len(table) else pd.concat([table, new], ignore_index=True)
        table = table.sort_values(["ev", "mode"], kind="stable").reset_index(drop=True)
        saved_ev.append(ev)
        saved.append(shapes)
        _atomic_csv(table, table_path)
        _atomic_npz(modes_path, ev=np.array(saved_ev), shapes=np.array(saved),
                    points=base.start)
        if log and not rows[0]["converged"]:
            log(f"E_V {ev:g}: the eigensolver stopped at residual {rows[0]['residual']:.1e} "
                "(rows flagged converged = False)")
        if log:
            top = rows[0]
            log(f"[{i}/{len(todo)}] E_V {ev:g}: sigma_1 = {top['growth_rate']:+.4f} "
                f"({top['shape']}), {sum(r['growth_rate'] > 0 for r in rows)} unstable, "
                f"{top['wall_s']:.1f} s")
    return table


def _crossing(ev: np.ndarray, sig: np.ndarray) -> dict:
    """First upward zero crossing of sig(ev), interpolated; with its bracket."""
    ok = np.isfinite(sig)
    ev, sig = ev[ok], sig[ok]
    if not len(ev):
        return {"ev_cross": np.nan, "ev_lo": np.nan, "ev_hi": np.nan, "note": "no data"}
    if sig[0] >= 0:
        return {"ev_cross": np.nan, "ev_lo": np.nan, "ev_hi": ev[0],
                "note": f"unstable already at E_V {ev[0]:g}"}
    for a in range(len(ev) - 1):
        if sig[a] < 0 <= sig[a + 1]:
            x = ev[a] + (ev[a + 1] - ev[a]) * (-sig[a]) / (sig[a + 1] - sig[a])
            return {"ev_cross": float(x), "ev_lo": float(ev[a]), "ev_hi": float(ev[a + 1]),
                    "note": ""}
    return {"ev_cross": np.nan, "ev_lo": ev[-1], "ev_hi": np.nan,
            "note": f"stable up to E_V {ev[-1]:g}"}


def thresholds(table: pd.DataFrame, *, n: int = 3) -> pd.DataFrame:
    """Where modes turn unstable: the n-th mode by rank, and each shape's fastest mode.

    Rows ``kind = "rank"`` (``name`` M1, M2, ...: ``sigma_n`` crosses zero;
    ``shape``: the shape whose fastest mode crosses zero in the same bracket, else
    the n-th mode's name at the E_V just above) and ``kind = "shape"`` (``name``
    the label). Columns ``ev_cross, ev_lo, ev_hi, note``.
    """
    out, by_shape = [], []
    evs = np.sort(table["ev"].unique())
    for lab in sorted(table["shape"].unique()):
        sig = np.array([table[(table.ev == e) & (table["shape"] == lab)]["growth_rate"].max()
                        for e in evs])
        by_shape.append({"kind": "shape", "name": lab, **_crossing(evs, sig), "shape": lab})
    for k in range(1, n + 1):
        sig = np.array([table[(table.ev == e) & (table["mode"] == k)]["growth_rate"].max()
                        for e in evs])
        c = _crossing(evs, sig)
        # the mode that crossed: the shape whose own crossing lies in the same bracket
        same = [r for r in by_shape if np.isfinite(c["ev_cross"]) and r["ev_lo"] == c["ev_lo"]
                and np.isfinite(r["ev_cross"])]
        if same:
            shape = min(same, key=lambda r: abs(r["ev_cross"] - c["ev_cross"]))["shape"]
        else:
            sub = table[(table["mode"] == k) & (table.ev == c["ev_hi"])]
            shape = sub["shape"].iloc[0] if len(sub) else ""
        out.append({"kind": "rank", "name": f"M{k}", **c, "shape": shape})
    out += by_shape
    return pd.DataFrame(out, columns=["kind", "name", "shape", "ev_cross", "ev_lo", "ev_hi",
                                      "note"])
