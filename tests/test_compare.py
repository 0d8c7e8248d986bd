"""Alignment of a known signal with a shifted, rescaled, noisy copy."""

import json

import numpy as np
import pandas as pd
import pytest
from conftest import write_trajectory

from sheetlab.compare import Comparison, align_shift, compare, compare_series, kappa_series

P = 15.1


def f(x, period=P):
    w = 2 * np.pi * x / period
    return np.sin(w) + 0.4 * np.sin(2 * w + 0.7)  # non-sinusoidal, like a flapping a kappa


RMS_F = np.sqrt((1 + 0.4 ** 2) / 2)


def table(x, y, ok=None):
    d = {"frame": np.arange(x.size), "strain": x, "a_kappa": y}
    if ok is not None:
        d["ok"] = ok
    return pd.DataFrame(d)


@pytest.mark.parametrize("shift", [0.0, 2.37, -5.9, 7.0])
def test_recovers_shift_amplitude_and_rms(shift):
    rng = np.random.default_rng(5)
    sigma, r = 0.05, 0.8
    xe = np.arange(0.0, 120.0, 0.5)  # experiment: 100 fps at gamma_dot = 50 ... any spacing
    ye = f(xe) + sigma * rng.standard_normal(xe.size)
    xs = np.arange(0.0, 140.0, 0.3)  # simulation on its own grid
    ys = r * f(xs + shift)  # so that sim(x - shift) = r f(x)
    c = compare(table(xe, ye), table(xs, ys))
    assert c.shift_strain == pytest.approx(shift, abs=0.02)
    assert c.period_exp.ok and c.period_sim.ok
    assert c.period_ratio == pytest.approx(1.0, abs=3e-3)
    # RMS ratio: the experiment's RMS carries its noise, sqrt(rms_f^2 + sigma^2)
    assert c.amplitude_ratio == pytest.approx(r * RMS_F / np.hypot(RMS_F, sigma), rel=5e-3)
    # aligned difference = noise (+) the amplitude mismatch (1 - r) f
    assert c.rms_difference == pytest.approx(np.hypot(sigma, (1 - r) * RMS_F), rel=3e-2)
    assert c.correlation > 0.99
    assert c.overlap_strain == pytest.approx((max(0.0, c.shift_strain),
                                              min(119.5, 139.7 + c.shift_strain)))


@pytest.mark.parametrize("q", [0.95, 1.03, 1.1])
def test_period_ratio(q):
    rng = np.random.default_rng(9)
    xe = np.arange(0.0, 150.0, 0.5)
    ye = f(xe) + 0.05 * rng.standard_normal(xe.size)
    xs = np.arange(0.0, 150.0, 0.25)
    ys = 1.2 * f(xs + 3.0, period=q * P)
    c = compare_series(xe, ye, xs, ys)
    assert c.period_ratio == pytest.approx(q, rel=5e-3)
    assert 0 < c.period_ratio_err < 5e-3
    assert c.max_abs_ratio == pytest.approx(np.max(np.abs(ys)) / np.max(np.abs(ye)),
                                            rel=1e-9)


def test_ok_false_rows_are_dropped():
    xe = np.arange(0.0, 100.0, 0.5)
    ye = f(xe)
    ok = np.ones(xe.size, dtype=bool)
    ok[::7] = False
    ye_bad = ye.copy()
    ye_bad[~ok] = 50.0  # garbage in flagged rows must not matter
    x, y = kappa_series(table(xe, ye_bad, ok), name="exp")
    assert x.size == ok.sum() and np.all(np.abs(y) < 2)
    # as read back from CSV the flag is a string column
    x2, _ = kappa_series(table(xe, ye_bad, np.where(ok, "True", "False")), name="exp")
    assert np.array_equal(x, x2)
    c = compare(table(xe, ye_bad, ok), table(xe, ye))
    assert c.shift_strain == pytest.approx(0.0, abs=0.02) and c.rms_difference < 0.02


def test_json_round_trip(tmp_path):
    xe = np.arange(0.0, 100.0, 0.5)
    c = compare_series(xe, f(xe), xe, 0.5 * np.exp(-xe / 30) * f(xe))  # sim decays
    assert not c.period_sim.ok and c.notes and "simulation not periodic" in c.notes[0]
    path = c.to_json(tmp_path / "summary.json")
    d = json.loads(path.read_text())
    assert d["period_sim"]["ok"] is False and d["period_sim"]["period"] is None
    assert d["period_ratio"] is None
    assert d["shift_strain"] == pytest.approx(c.shift_strain)
    assert d["amplitude_exp"]["max_abs"] == pytest.approx(c.amplitude_exp.max_abs)
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left behind
    assert isinstance(c, Comparison)
    with pytest.raises(AttributeError):
        c.shift_strain = 1.0


def test_align_shift_subsample():
    x = np.arange(0.0, 80.0, 1.0)  # coarse: 15 samples per period
    for s in (0.3, 0.5, 1.77):
        shift, corr, dx = align_shift(x, f(x), x, f(x + s), max_shift=8.0)
        assert dx == 1.0
        assert shift == pytest.approx(s, abs=0.05)


def test_mismatched_inputs():
    x = np.arange(0.0, 50.0, 0.5)
    with pytest.raises(ValueError, match="missing column"):
        compare(pd.DataFrame({"strain": x}), table(x, f(x)))
    with pytest.raises(ValueError, match="usable rows"):
        compare(table(x[:5], f(x[:5])), table(x, f(x)))
    with pytest.raises(ValueError, match="overlap"):
        compare(table(x, f(x)), table(x + 500.0, f(x)))


# --------------------------------------------------------------------------- HDF5 + CLI

import h5py  # noqa: E402

from sheetlab.cli import main  # noqa: E402
from sheetlab.compare import load_sim_kappa  # noqa: E402
from sim import disk_mesh  # noqa: E402

A_K = 0.8


def sim_kappa(t):
    return A_K * np.sin(2 * np.pi * t / P)


def write_sim_h5(path, *, t_end=60.0, observables=True, n_rings=8):
    """A tiny trajectory in the simulator's layout: a cylinder z = a_kappa(t) y^2 / 2."""
    m = disk_mesh(n_rings)
    t = np.arange(0.0, t_end, 0.5)
    pts = np.repeat(m.points[None], t.size, axis=0).copy()
    pts[:, :, 2] = sim_kappa(t)[:, None] * pts[:, :, 1] ** 2 / 2
    if observables:  # the real layout, with the exact centre curvature recorded
        write_trajectory(path, m, t, pts, overrides={"kappa_y": sim_kappa(t)})
        return t
    with h5py.File(path, "w") as f:  # a bare file without observables (older layout)
        g = f.create_group("mesh")
        g["points0"] = m.points
        g["triangles"] = m.triangles
        g.attrs["centre"] = m.centre
        f["trajectory/t"] = t
        f["trajectory/points"] = pts
    return t


def test_load_sim_kappa_measures_like_the_experiment(tmp_path):
    t = write_sim_h5(tmp_path / "sim.h5")
    df = load_sim_kappa(tmp_path / "sim.h5")
    assert list(df.columns) == ["frame", "strain", "a_kappa", "a_kappa_err", "height",
                                "a_kappa_true", "ok", "reason"]
    assert df["ok"].all() and np.array_equal(df["strain"], t)
    # a cylinder's laser line is an exact parabola: the fit returns its curvature
    assert np.max(np.abs(df["a_kappa"] - sim_kappa(t))) < 2e-3
    assert np.array_equal(df["a_kappa_true"], sim_kappa(t))
    # without observables the true column is NaN, the measurement unchanged
    write_sim_h5(tmp_path / "bare.h5", observables=False)
    bare = load_sim_kappa(tmp_path / "bare.h5")
    assert bare["a_kappa_true"].isna().all()
    assert np.allclose(bare["a_kappa"], df["a_kappa"])
    # a laser sheet that misses the disk: every frame flagged, none fitted
    miss = load_sim_kappa(tmp_path / "sim.h5", x0=5.0)
    assert not miss["ok"].any() and miss["a_kappa"].isna().all()
    assert (miss["reason"] == "laser sheet misses the disk").all()


def write_exp_csv(path, *, offset=2.0, n=240, seed=0):
    rng = np.random.default_rng(seed)
    x = np.arange(n) * 0.25
    y = sim_kappa(x + offset) + 0.03 * rng.standard_normal(n)
    ok = np.ones(n, dtype=bool)
    ok[rng.random(n) < 0.05] = False
    y[~ok] = np.nan
    pd.DataFrame({"frame": np.arange(n), "time_s": x / 1.2, "kappa_per_m": y / 0.0114,
                  "kappa_err_per_m": 0.1, "height_m": 0.0, "fit_rms_px": 0.1, "n_points": 300,
                  "ok": ok, "reason": np.where(ok, "", "too few line points"),
                  "strain": x, "a_kappa": y}).to_csv(path, index=False)


def test_cli_compare_h5(tmp_path, capsys):
    write_sim_h5(tmp_path / "sim.h5")
    write_exp_csv(tmp_path / "exp.csv", offset=2.0)
    out = tmp_path / "report"
    assert main(["compare", str(tmp_path / "exp.csv"), str(tmp_path / "sim.h5"),
                 "--laser-angle", "45", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    c = s["comparison"]
    # exp(x) = sim(x + 2): the simulation is shifted by -2
    assert c["shift_strain"] == pytest.approx(-2.0, abs=0.03)
    assert c["period_ratio"] == pytest.approx(1.0, abs=5e-3)
    assert c["amplitude_ratio"] == pytest.approx(1.0, abs=1e-2)
    assert s["laser_vs_true"]["max_abs"] < 2e-3
    assert (out / "report.png").read_bytes()[:4] == b"\x89PNG"
    assert "aligned by shifting" in capsys.readouterr().out


def test_cli_compare_csv_both_sides(tmp_path):
    write_exp_csv(tmp_path / "a.csv", offset=0.0, seed=1)
    write_exp_csv(tmp_path / "b.csv", offset=3.0, seed=2)
    assert main(["compare", str(tmp_path / "a.csv"), str(tmp_path / "b.csv"),
                 "--out", str(tmp_path / "o")]) == 0
    c = json.loads((tmp_path / "o" / "summary.json").read_text())["comparison"]
    assert c["shift_strain"] == pytest.approx(3.0, abs=0.05)  # b(x - 3) = a(x)


def _bad_inputs(tmp_path):
    write_sim_h5(tmp_path / "sim.h5")
    write_exp_csv(tmp_path / "exp.csv")
    (tmp_path / "empty.csv").write_text("")
    (tmp_path / "header.csv").write_text("strain,a_kappa\n")
    pd.DataFrame({"strain": np.arange(50.0), "kappa": 0.0}).to_csv(tmp_path / "nocol.csv")
    (tmp_path / "junk.h5").write_bytes(b"not hdf5 at all")
    with h5py.File(tmp_path / "nomesh.h5", "w") as f:
        f["trajectory/t"] = np.arange(3.0)
    far = pd.read_csv(tmp_path / "exp.csv")
    far["strain"] += 1000.0
    far.to_csv(tmp_path / "far.csv", index=False)
    e, s = str(tmp_path / "exp.csv"), str(tmp_path / "sim.h5")
    return {
        "missing file": [str(tmp_path / "nope.csv"), s],
        "empty csv": [str(tmp_path / "empty.csv"), s],
        "header only": [str(tmp_path / "header.csv"), s],
        "missing column": [str(tmp_path / "nocol.csv"), s],
        "unreadable h5": [e, str(tmp_path / "junk.h5")],
        "not a trajectory": [e, str(tmp_path / "nomesh.h5")],
        "no overlap": [str(tmp_path / "far.csv"), s],
        "bad laser angle": [e, s, "--laser-angle", "95"],
        "bad fit window": [e, s, "--fit-halfwidth-frac", "0"],
    }


@pytest.mark.parametrize("case", ["missing file", "empty csv", "header only", "missing column",
                                  "unreadable h5", "not a trajectory", "no overlap",
                                  "bad laser angle", "bad fit window"])
def test_cli_compare_bad_inputs_one_line_exit_2(tmp_path, capsys, case):
    argv = _bad_inputs(tmp_path)[case]
    assert main(["compare", *argv, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("sheetlab compare: error: ")
    assert not (tmp_path / "o" / "summary.json").exists()


def test_laser_kappa_restricts_points_like_imaging():
    from sheetlab.compare import laser_kappa
    from sim.laser import LaserSheet

    m = disk_mesh(40)
    p = m.points.copy()
    p[:, 2] = 0.8 * (p[:, 0] ** 2 + p[:, 1] ** 2) / 2  # paraboloid, a kappa = 0.8
    sheet = LaserSheet(45.0, 0.0)
    whole = laser_kappa(p, m.triangles, sheet, rim_margin=0.0)
    rim = laser_kappa(p, m.triangles, sheet)  # imaging's default 3% margin
    local = laser_kappa(p, m.triangles, sheet, fit_halfwidth_frac=0.2)
    assert whole.ok and rim.ok and local.ok
    assert rim.n_total < whole.n_total
    # the line steepens towards the rim: a whole-line parabola overestimates
    # (docs/validation.md), a short window approaches the centre's 0.8
    assert whole.kappa_per_m > rim.kappa_per_m > 1.1 * 0.8
    assert local.kappa_per_m == pytest.approx(0.8, rel=1.5e-2)
    with pytest.raises(ValueError, match="fit_halfwidth_frac"):
        laser_kappa(p, m.triangles, sheet, fit_halfwidth_frac=0.0)


@pytest.mark.parametrize("shape, x0", [("cylinder", 0.0), ("saddle", 0.2), ("paraboloid", 0.0)])
def test_sim_frames_extract_loop_agrees_with_direct_intersection(shape, x0):
    """sim mesh -> camera frame (imaging's renderer, via sim.laser.mesh_surface) ->
    imaging's extraction gives the a kappa of the direct laser intersection fitted
    by the same code, within imaging's 2% tolerance, at the experiment's scale
    (a = 11.4 mm, 25 um/px, noise 2 grey levels)."""
    from imaging.extract import ExtractOptions, measure_frame
    from imaging.geometry import Geometry
    from imaging.synthetic import render_frame
    from sheetlab.compare import laser_kappa
    from sim.laser import LaserSheet, mesh_surface

    a = 11.4e-3
    m = disk_mesh(12)
    p = m.points.copy()
    x, y = p[:, 0], p[:, 1]
    p[:, 2] = {"cylinder": 0.8 * y * y / 2, "saddle": 0.8 * (y * y - x * x) / 2,
               "paraboloid": -0.5 * (x * x + y * y) / 2}[shape]
    sheet = LaserSheet(45.0, x0)
    direct = laser_kappa(p, m.triangles, sheet, centre_xy=(0.0, 0.0))
    height, inside = mesh_surface(p, m.triangles, scale=a)
    frame, _ = render_frame(height, disk_mask=inside, laser_angle_deg=45.0,
                            line_offset_m=a * x0, um_per_px=25.0, noise_sigma=2.0,
                            rng=np.random.default_rng(0))
    meas = measure_frame(frame, ExtractOptions(geometry=Geometry(um_per_px=25.0, tan_alpha=1.0)))
    assert direct.ok and meas.ok, meas.reason
    assert a * meas.fit.kappa_per_m == pytest.approx(direct.kappa_per_m, rel=2e-2)
