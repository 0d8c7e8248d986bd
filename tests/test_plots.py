"""Plots draw what they are given: line data, band extent, height map, laser line."""

import matplotlib

matplotlib.use("Agg")

import h5py
import numpy as np
import pandas as pd
import pytest
from conftest import write_trajectory

from sheetlab.cli import main
from sheetlab.compare import compare
from sheetlab.plots import (
    plot_disk_snapshot,
    plot_kappa_max_vs_ev,
    plot_kappa_overlay,
    plot_observables,
    save_figure,
)
from sim import disk_mesh
from sim.laser import LaserSheet, intersect_mesh

P = 15.1


def kt(x):
    return 0.8 * np.sin(2 * np.pi * x / P)


def test_overlay_lines_are_the_aligned_inputs():
    xe = np.arange(0.0, 80.0, 0.5)
    ok = np.ones(xe.size, bool)
    ok[5] = False
    exp = pd.DataFrame({"strain": xe, "a_kappa": kt(xe + 1.5), "ok": ok})
    xs = np.arange(0.0, 90.0, 0.25)
    sim = pd.DataFrame({"strain": xs, "a_kappa": kt(xs), "a_kappa_true": 1.01 * kt(xs)})
    c = compare(exp, sim)
    ax = plot_kappa_overlay(exp, sim, comparison=c)
    e, s, t = ax.get_lines()[:3]
    assert np.array_equal(e.get_xdata(), xe[ok]) and np.array_equal(e.get_ydata(), kt(xe + 1.5)[ok])
    assert c.shift_strain == pytest.approx(-1.5, abs=0.02)
    assert np.allclose(s.get_xdata(), xs + c.shift_strain) and np.array_equal(s.get_ydata(), kt(xs))
    assert np.allclose(t.get_xdata(), xs + c.shift_strain)
    assert np.array_equal(t.get_ydata(), 1.01 * kt(xs))
    # after the shift the simulated curve lies on the experiment
    assert np.max(np.abs(np.interp(xe[ok][10:-10], s.get_xdata(), s.get_ydata())
                         - e.get_ydata()[10:-10])) < 0.02
    # without a comparison: unshifted
    ax2 = plot_kappa_overlay(exp, sim)
    assert np.array_equal(ax2.get_lines()[1].get_xdata(), xs)


def test_kappa_max_band_extent():
    table = pd.DataFrame({"ev": [10, 30, 47, 64, 80], "a_kappa_max": [0.0, 0.6, 1.0, 0.9, 0.0],
                          "flapping": [False, True, True, True, False]})
    ax = plot_kappa_max_vs_ev(table)
    band = ax.patches[0]
    x0, x1 = band.get_x(), band.get_x() + band.get_width()
    assert (x0, x1) == (24.0, 59.0)
    filled, empty = ax.get_lines()[:2]
    assert np.array_equal(filled.get_xdata(), [30, 47, 64])
    assert np.array_equal(empty.get_ydata(), [0.0, 0.0])
    ax = plot_kappa_max_vs_ev({"ev": [1, 2], "kappa_max": [3, 4]}, band=(14, 64))
    assert ax.patches[0].get_x() == 14.0
    with pytest.raises(ValueError, match="needs columns"):
        plot_kappa_max_vs_ev({"ev": [1]})


def test_snapshot_heights_and_laser_line():
    m = disk_mesh(10)
    p = m.points.copy()
    p[:, 2] = 0.4 * (p[:, 1] ** 2 - p[:, 0] ** 2)
    sheet = LaserSheet(45.0, 0.2)
    ax = plot_disk_snapshot(p, m.triangles, sheet=sheet)
    assert np.array_equal(np.asarray(ax.collections[0].get_array()), p[:, 2])
    line = intersect_mesh(p, m.triangles, sheet)
    drawn = ax.get_lines()[-1]
    assert np.array_equal(drawn.get_xdata(), line[:, 0])
    assert np.array_equal(drawn.get_ydata(), line[:, 1])


def test_observables_panels_and_save(tmp_path):
    t = np.linspace(0, 10, 50)
    obs = {"kappa_y": np.sin(t), "delta_z": np.cos(t) ** 2}
    axes = plot_observables(t, obs)
    assert len(axes) == 2
    for ax, (k, v) in zip(axes, obs.items()):
        assert ax.get_ylabel() == k
        assert np.array_equal(ax.get_lines()[0].get_ydata(), v)
    paths = save_figure(axes[0].figure, tmp_path / "obs")
    assert [q.name for q in paths] == ["obs.png", "obs.pdf"]
    assert paths[0].read_bytes()[:4] == b"\x89PNG" and paths[1].read_bytes()[:4] == b"%PDF"
    with pytest.raises(ValueError, match="shape"):
        plot_observables(t, {"x": t[:3]})
    with pytest.raises(OSError, match="does not exist"):
        save_figure(axes[0].figure, tmp_path / "nowhere" / "x")


def _h5(path, observables=True):
    m = disk_mesh(6)
    t = np.arange(0.0, 20.0, 0.5)
    pts = np.repeat(m.points[None], t.size, axis=0).copy()
    pts[:, :, 2] = kt(t)[:, None] * pts[:, :, 1] ** 2 / 2
    if observables:  # the real layout, with the exact centre curvature recorded
        write_trajectory(path, m, t, pts, overrides={"kappa_y": kt(t)})
        return
    with h5py.File(path, "w") as f:  # a bare file without observables (older layout)
        f["mesh/triangles"] = m.triangles
        f["mesh"].attrs["centre"] = m.centre
        f["trajectory/t"] = t
        f["trajectory/points"] = pts


@pytest.mark.parametrize("observables", [True, False])
def test_cli_plot(tmp_path, capsys, observables):
    _h5(tmp_path / "s.h5", observables)
    assert main(["plot", str(tmp_path / "s.h5"), "--out", str(tmp_path / "o"),
                 "--frame", "3"]) == 0
    for name in ("observables", "snapshot"):
        for ext in ("png", "pdf"):
            assert (tmp_path / "o" / f"{name}.{ext}").stat().st_size > 1000
    out = capsys.readouterr().out
    assert "40 frames" in out and "a_kappa (laser)" in out
    assert ("kappa_y" in out.split("plotted")[1].split("(")[0]) == observables


def test_cli_plot_errors(tmp_path, capsys):
    _h5(tmp_path / "s.h5")
    assert main(["plot", str(tmp_path / "s.h5"), "--out", str(tmp_path / "o"),
                 "--frame", "99"]) == 2
    assert "out of range" in capsys.readouterr().err
    assert main(["plot", str(tmp_path / "none.h5"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no such file" in err
