"""The paper's Fig. 3a: late delta_z against E_V by regime; kept for its import path,
the function lives with every other figure in :mod:`sheetlab.plots`."""

from .plots import DZ_FLOOR, REGIME_COLOURS, plot_bifurcation

__all__ = ["REGIME_COLOURS", "DZ_FLOOR", "plot_bifurcation"]
