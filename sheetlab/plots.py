"""Every figure of sheetlab: experiment vs simulation a(kappa) overlay, kappa_max vs E_V,
disk snapshot, observables against time, the bifurcation diagram (the paper's Fig. 3a),
Floquet growth rates and mode shapes.

Every function takes ``ax=None`` (or ``axes=None``), draws into the given Axes
or a new :class:`matplotlib.figure.Figure` (no pyplot, no global state, no
``show``), and returns the Axes. :func:`save_figure` writes PNG and PDF.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from .compare import Comparison, kappa_series

__all__ = ["plot_kappa_overlay", "plot_kappa_max_vs_ev", "plot_disk_snapshot",
           "plot_observables", "plot_bifurcation", "plot_growth_rates", "plot_mode_shapes",
           "save_figure", "new_axes", "EXPERIMENT_FLAPPING_BAND", "REGIME_COLOURS",
           "DZ_FLOOR"]

#: Axis labels: the quantity, its symbol and its unit.
STRAIN_LABEL = r"time, strain units $\dot\gamma t$ (1 = $1/\dot\gamma$)"
CURVATURE_LABEL = r"curvature $a\kappa$ (units of $1/a$)"
TIME_S_LABEL = "time (s)"

#: E_V range where the paper's experiments flap (Fig. 2d's grey band).
EXPERIMENT_FLAPPING_BAND = (24.0, 59.0)


def new_axes(nrows: int = 1, ncols: int = 1, *, figsize=(6.4, 4.0), **kw):
    """A fresh Figure's Axes (an array when more than one)."""
    fig = Figure(figsize=figsize, layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False, **kw)
    return axes[0, 0] if axes.size == 1 else axes


def plot_kappa_overlay(exp_df: pd.DataFrame, sim_df: pd.DataFrame, *,
                       comparison: Comparison | None = None, ax=None):
    """Experimental and simulated a kappa against strain (the paper's Fig. 2c).

    The experiment is drawn with its one-sigma error bars (when the table has
    them, :func:`sheetlab.compare.kappa_errors`), its flagged frames
    (``ok == False``) as grey ticks along the bottom of the axes; the
    simulation at ``strain + comparison.shift_strain`` when a
    :class:`~sheetlab.compare.Comparison` is given (its period and amplitude
    ratios with their errors go in the title, what its strain window leaves out is
    shaded),
    and its true centre curvature ``a_kappa_true`` (when the table has it) as
    a dashed line.

    Parameters
    ----------
    exp_df, sim_df : DataFrame
        Kappa tables with ``strain`` and ``a_kappa`` (rows with ``ok == False``
        are dropped).
    comparison : Comparison, optional
    ax : matplotlib Axes, optional

    Returns
    -------
    Axes
        Lines, in order: experiment, simulation (laser), [simulation (true)],
        [flagged frames].
    """
    ax = ax if ax is not None else new_axes()
    xe, ye, ee = kappa_series(exp_df, name="experiment", with_err=True)
    xs, ys = kappa_series(sim_df, name="simulation")
    shift = comparison.shift_strain if comparison is not None else 0.0
    ax.plot(xe, ye, "o", ms=2.5, color="k", label="experiment", zorder=3)
    if np.isfinite(ee).any():
        ax.errorbar(xe, ye, yerr=np.where(np.isfinite(ee), ee, 0.0), fmt="none",
                    ecolor="0.45", elinewidth=0.7, capsize=0, zorder=2,
                    label="experiment, one-sigma error")
    label = "simulation (laser line)"
    if comparison is not None:
        label += f", shifted by {shift:+.2f}"
    ax.plot(xs + shift, ys, "-", color="tab:red", lw=1.5, label=label)
    if "a_kappa_true" in sim_df.columns:
        t = sim_df[["strain", "a_kappa_true"]].apply(pd.to_numeric, errors="coerce").dropna()
        if len(t):
            t = t.sort_values("strain")
            ax.plot(t["strain"].to_numpy() + shift, t["a_kappa_true"].to_numpy(), "--",
                    color="tab:blue", lw=1.0, label="simulation (true centre kappa_y)")
    flagged = _flagged_strains(exp_df)
    if flagged.size:
        ax.plot(flagged, np.zeros(flagged.size), "|", ms=9, color="tab:orange",
                transform=ax.get_xaxis_transform(),
                label=f"flagged frame ({flagged.size})", clip_on=False)
    if comparison is not None:
        lo, hi = getattr(comparison, "window_strain", (np.nan, np.nan))
        x0, x1 = ax.get_xlim()
        label = "outside the compared window"
        for a, b in ((x0, lo), (hi, x1)):  # shade what the comparison left out
            if np.isfinite(a) and np.isfinite(b) and b > a:
                ax.axvspan(a, b, color="0.9", zorder=0, label=label)
                label = None
        ax.set_xlim(x0, x1)
    ax.axhline(0.0, color="0.7", lw=0.5)
    ax.set_xlabel(STRAIN_LABEL)
    ax.set_ylabel(CURVATURE_LABEL)
    if comparison is not None:
        parts = []
        if np.isfinite(comparison.period_ratio):
            parts.append(f"period ratio sim/exp {comparison.period_ratio:.3f} "
                         f"± {comparison.period_ratio_err:.2g}")
        err = getattr(comparison, "amplitude_ratio_err", np.nan)
        parts.append(f"RMS amplitude ratio {comparison.amplitude_ratio:.3f}"
                     + (f" ± {err:.2g}" if np.isfinite(err) else ""))
        parts.append(f"RMS difference {comparison.rms_difference:.3f}")
        ax.set_title("; ".join(parts), fontsize=9)
    # below the axes: the curves fill the whole frame
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=3,
              frameon=False)
    return ax


def _flagged_strains(df: pd.DataFrame) -> np.ndarray:
    """Strains of the rows with ``ok == False`` (finite strains only)."""
    if "ok" not in df.columns or "strain" not in df.columns:
        return np.empty(0)
    from .compare import _ok_mask

    x = pd.to_numeric(df["strain"], errors="coerce").to_numpy(float)[~_ok_mask(df["ok"])]
    return np.sort(x[np.isfinite(x)])


def plot_kappa_max_vs_ev(table, *, band=EXPERIMENT_FLAPPING_BAND, ax=None):
    """Maximum |a kappa| against E_V with the experimental flapping band (Fig. 2d).

    Parameters
    ----------
    table : DataFrame or mapping
        Columns ``ev`` and ``a_kappa_max`` (or ``kappa_max``); an optional
        boolean ``flapping`` column draws flapping runs filled, others open.
    band : (float, float) or None
        E_V interval shaded grey (the paper's experiments flap for 24-59).
    ax : matplotlib Axes, optional

    Returns
    -------
    Axes
    """
    ax = ax if ax is not None else new_axes()
    df = pd.DataFrame(table)
    col = "a_kappa_max" if "a_kappa_max" in df.columns else "kappa_max"
    if "ev" not in df.columns or col not in df.columns:
        raise ValueError("kappa_max table needs columns ev and a_kappa_max (or kappa_max)")
    df = df.sort_values("ev")
    if band is not None:
        lo, hi = map(float, band)
        if not lo < hi:
            raise ValueError(f"band must be (low, high) with low < high, got {band!r}")
        ax.axvspan(lo, hi, color="0.85", zorder=0,
                   label=f"experiment flaps ($E_V$ = {lo:g}-{hi:g})")
    ev = df["ev"].to_numpy(float)
    km = df[col].to_numpy(float)
    if "flapping" in df.columns:
        fl = df["flapping"].astype(bool).to_numpy()
        ax.plot(ev[fl], km[fl], "o", color="tab:red", label="simulation, flapping")
        ax.plot(ev[~fl], km[~fl], "o", mfc="none", color="tab:red",
                label="simulation, not flapping")
    else:
        ax.plot(ev, km, "o-", color="tab:red", label="simulation")
    ax.set_xlabel(r"$E_V$")
    ax.set_ylabel(r"$a\kappa_{max}$")
    ax.legend(fontsize=8, loc="best")
    return ax


def plot_disk_snapshot(points, triangles, *, sheet=None, ax=None, cmap="coolwarm"):
    """A disk seen down z (the flow-gradient plane), coloured by height, laser line drawn.

    Parameters
    ----------
    points : (N, 3) array_like
        Node positions (units of a).
    triangles : (M, 3) int array_like
    sheet : sim.laser.LaserSheet, optional
        Draws the laser line (:func:`sim.laser.intersect_mesh`) in white
        over a black outline.
    ax : matplotlib Axes, optional

    Returns
    -------
    Axes
        ``ax.collections[0]`` is the height map (its array = node heights z).
    """
    from matplotlib.tri import Triangulation

    p = np.asarray(points, dtype=np.float64)
    tri = np.asarray(triangles, dtype=np.int64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"points must have shape (N, 3), got {p.shape}")
    ax = ax if ax is not None else new_axes(figsize=(5.0, 4.2))
    z = p[:, 2]
    lim = float(np.max(np.abs(z))) or 1.0
    coll = ax.tripcolor(Triangulation(p[:, 0], p[:, 1], tri), z, shading="gouraud",
                        cmap=cmap, vmin=-lim, vmax=lim)
    ax.figure.colorbar(coll, ax=ax, label="height z / a")
    if sheet is not None:
        from sim.laser import intersect_mesh

        line = intersect_mesh(p, tri, sheet)
        if line.shape[0]:
            ax.plot(line[:, 0], line[:, 1], "-", color="k", lw=3.0)
            ax.plot(line[:, 0], line[:, 1], "-", color="w", lw=1.5,
                    label=f"laser line ({sheet.angle_deg:g} deg, x0 = {sheet.x0:g})")
            ax.legend(fontsize=8, loc="upper right")
    ax.set_aspect("equal")
    ax.set_xlabel("x / a (flow)")
    ax.set_ylabel("y / a (gradient)")
    return ax


def plot_observables(t, observables: Mapping[str, np.ndarray], *, axes=None):
    """Each observable against time, one panel each, sharing the time axis.

    Parameters
    ----------
    t : (T,) array_like
        Time (strain units).
    observables : mapping name -> (T,) array
    axes : sequence of Axes, optional
        One per observable.

    Returns
    -------
    ndarray of Axes
        In the order of ``observables``.
    """
    t = np.asarray(t, dtype=np.float64)
    names = list(observables)
    if not names:
        raise ValueError("no observables to plot")
    for k in names:
        if np.shape(observables[k]) != t.shape:
            raise ValueError(f"observable {k!r} has shape {np.shape(observables[k])}, "
                             f"time has {t.shape}")
    if axes is None:
        axes = new_axes(len(names), 1, figsize=(6.4, 1.6 * len(names) + 0.6), sharex=True)
    axes = np.atleast_1d(np.asarray(axes, dtype=object)).ravel()
    if axes.size != len(names):
        raise ValueError(f"{len(names)} observables but {axes.size} axes")
    for ax, k in zip(axes, names):
        ax.plot(t, np.asarray(observables[k], dtype=np.float64), "-", lw=1.0)
        ax.set_ylabel(k, fontsize=8)
    axes[-1].set_xlabel(STRAIN_LABEL)
    return axes


# --------------------------------------------------------------------------- sweeps

#: Colours of the regimes in the bifurcation diagram.
REGIME_COLOURS = {
    "flat/rolling": "tab:gray", "wiggling": "tab:green", "flapping": "tab:red",
    "reoriented": "tab:blue", "tilted": "tab:purple", "irregular": "tab:orange",
    "failed": "black",
}
#: Δz (units of a) drawn at this floor when smaller
DZ_FLOOR = 1e-6


def plot_bifurcation(table, *, unstable=None, column: str = "delta_z", ax=None):
    """Δz (or another late column) against E_V by regime and start.

    Parameters
    ----------
    table : DataFrame
        A sweep table (columns ``ev``, ``perturbation``, ``amplitude``, ``regime``, *column*).
    unstable : DataFrame, optional
        Columns ``ev``, ``dz0_low``, ``dz0_high`` (docs/results/unstable_branch.csv).
    column : str
        What to plot on the (log) y axis: ``"delta_z"`` (Fig. 3a) or ``"kappa_max"``.
    ax : matplotlib Axes, optional

    Returns
    -------
    Axes
    """
    ax = ax if ax is not None else new_axes(figsize=(7.0, 4.4))
    df = pd.DataFrame(table)
    if "amplitude" in df.columns:      # big C markers first, so the small ones stay visible
        df = df.sort_values("amplitude", ascending=False, kind="stable")
    missing = {"ev", "perturbation", "amplitude", "regime", column} - set(df.columns)
    if missing:
        raise ValueError(f"bifurcation table lacks column(s) {', '.join(sorted(missing))}")
    y = np.maximum(df[column].to_numpy(float), DZ_FLOOR)
    sizes = {a: 20 + 25 * i for i, a in
             enumerate(sorted(df.loc[df.perturbation == "c-shape", "amplitude"].unique()))}
    seen = set()
    for i, row in enumerate(df.itertuples()):
        colour = REGIME_COLOURS.get(row.regime, "black")
        c_shape = row.perturbation == "c-shape"
        label = None
        if row.regime not in seen:
            label = row.regime
            seen.add(row.regime)
        ax.scatter(row.ev + (0.4 if c_shape else -0.4), y[i], c=colour, label=label,
                   marker="s" if c_shape else "o", s=sizes.get(row.amplitude, 30) if c_shape
                   else 30, edgecolors="k", linewidths=0.4, zorder=3)
    if unstable is not None and len(unstable):
        u = pd.DataFrame(unstable).dropna(subset=["dz0_low", "dz0_high"])
        mid = np.sqrt(u.dz0_low * u.dz0_high)
        ax.errorbar(u.ev, mid, yerr=[mid - u.dz0_low, u.dz0_high - mid], fmt="o", mfc="none",
                    mec="k", ecolor="k", ms=8, zorder=4, label="unstable branch (Δz0 bracket)")
    ax.set_yscale("log")
    ax.set_xlabel(r"$E_V$")
    ax.set_ylabel({"delta_z": r"late $\Delta z / a$", "kappa_max": r"late max $|a\kappa_y|$"}
                  .get(column, column))
    ax.scatter([], [], marker="o", c="w", edgecolors="k", label="random start")
    ax.scatter([], [], marker="s", c="w", edgecolors="k", label="C-shape start (size ~ Δz0)")
    ax.legend(fontsize=7, loc="lower right", ncol=2)
    return ax


# --------------------------------------------------------------------------- stability

def plot_growth_rates(table, *, ax=None, style: str = "-",
                      label_suffix: str = ""):
    """Growth rates against E_V: every mode in grey, the fastest S, M, C modes as lines.

    Returns the Axes; ``style`` and ``label_suffix`` let a second table (another
    resolution) be drawn on the same Axes.
    """
    ax = ax if ax is not None else new_axes(figsize=(6, 4))
    ax.plot(table.ev, table.growth_rate, ".", ms=2, color="0.7")
    for lab, (mk, col) in {"S": ("s", "C0"), "M": ("^", "C2"), "C": ("o", "C3")}.items():
        sub = table[table["shape"] == lab].groupby("ev")["growth_rate"].max()
        if len(sub):
            ax.plot(sub.index, sub.to_numpy(), style, marker=mk, ms=3.5, mfc="none", lw=0.9,
                    color=col, label=f"{lab}{label_suffix}")
    ax.axhline(0.0, color="k", lw=0.6)
    for ev in (22, 38, 48):
        ax.axvline(ev, color="0.6", lw=0.6, ls=":")
    ax.set_xlabel("$E_V$")
    ax.set_ylabel(r"growth rate $\sigma$ ($\dot\gamma$)")
    ax.legend(fontsize=7, ncol=2)
    return ax


def plot_mode_shapes(points, triangles, shapes, titles, *, axes=None):
    """Height maps of mode shapes over the disk (the paper's Fig. 3b); returns the Axes."""
    from sim.modeshape import real_shape

    if axes is None:
        axes = new_axes(1, len(shapes), figsize=(3 * len(shapes), 3.2))
    axes = np.asarray(axes, dtype=object).ravel()
    for ax, v, title in zip(axes, shapes, titles):
        z = real_shape(v)
        ax.tricontourf(points[:, 0], points[:, 1], triangles, z, levels=np.linspace(-1, 1, 21),
                       cmap="RdBu_r")
        ax.tricontour(points[:, 0], points[:, 1], triangles, z, levels=[0.0], colors="k",
                      linewidths=0.6)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("x (flow)")
        ax.set_ylabel("y (gradient)")
    return axes


def save_figure(fig, path_without_ext) -> list[Path]:
    """Write *fig* as ``<path>.png`` (150 dpi) and ``<path>.pdf``; return the two paths.

    Both are written through :func:`sheetlab._atomic.atomic_outputs` (both or neither).
    """
    base = Path(path_without_ext)
    if base.suffix.lower() in (".png", ".pdf"):
        base = base.with_suffix("")
    if not base.parent.is_dir():
        raise OSError(f"output folder {str(base.parent)!r} does not exist")
    from ._atomic import atomic_outputs

    out = [base.with_name(base.name + ext) for ext in (".png", ".pdf")]
    with atomic_outputs(out) as tmps:
        fig.savefig(tmps[0], format="png", dpi=150)
        fig.savefig(tmps[1], format="pdf")
    return out
