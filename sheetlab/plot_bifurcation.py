"""The paper's Fig. 3a: late Δz against E_V, one marker per run, coloured by regime.

Random starts are circles, C-shaped starts squares (bigger for bigger Δz0), the
unstable branch (bisection bracket of Δz0, :mod:`sheetlab.unstable`) black open
circles with the bracket as an error bar. Δz below :data:`DZ_FLOOR` is drawn at
the floor (a decayed, flat disk).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

__all__ = ["REGIME_COLOURS", "DZ_FLOOR", "plot_bifurcation"]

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
    from .plots import new_axes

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
