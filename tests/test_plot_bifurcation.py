"""Fig. 3a plot: one marker per run at its Δz (floored), the unstable bracket as error bars."""

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pandas as pd
import pytest

from sheetlab.plot_bifurcation import DZ_FLOOR, plot_bifurcation


def test_markers_sit_at_the_runs_delta_z():
    df = pd.DataFrame(dict(ev=[5.0, 24.0, 47.0], perturbation=["random", "c-shape", "c-shape"],
                           amplitude=[1e-4, 0.1, 0.3], regime=["flat/rolling", "flapping",
                                                                "tilted"],
                           delta_z=[1e-12, 0.36, 0.42]))
    un = pd.DataFrame(dict(ev=[24.0], dz0_low=[0.01], dz0_high=[0.011]))
    ax = plot_bifurcation(df, unstable=un)
    from matplotlib.collections import PathCollection

    pts = np.vstack([c.get_offsets() for c in ax.collections
                     if isinstance(c, PathCollection) and len(c.get_offsets())])
    ys = sorted(pts[:, 1])
    assert ys == pytest.approx([DZ_FLOOR, 0.36, 0.42])
    # the unstable point at the bracket's geometric middle
    line = [ln for ln in ax.lines if len(ln.get_xdata()) == 1][0]
    assert line.get_ydata()[0] == pytest.approx(np.sqrt(0.01 * 0.011))
    assert ax.get_yscale() == "log"
    with pytest.raises(ValueError, match="regime"):
        plot_bifurcation(df.drop(columns=["regime"]))
