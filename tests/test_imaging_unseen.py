"""Inputs the earlier imaging validation did not cover (adversarial pass over real
footage): a disk running off the frame, a rolled camera, ... Each test asserts the
synthetic ground truth (kappa within the budget and inside its error bar) or the exact
reason a frame is flagged."""

import math

import cv2
import numpy as np
import pandas as pd
import pytest
from conftest import IMAGING_A as A
from conftest import IMAGING_UM_PER_PX as UM
from conftest import imaging_budget as _tol
from conftest import imaging_geometry

from imaging import ArrayFrames, extract_kappa, measure_frame
from imaging import synthetic as S
from imaging.disk import find_disk
from imaging.extract import ExtractOptions
from sheetlab.cli import main

GEO = imaging_geometry()


def _small(ak=0.8, seed=1, **kw):
    args = {"shape": (256, 256), "um_per_px": UM, "disk_radius_px": 114, "noise_sigma": 3,
            "rng": np.random.default_rng(seed)}
    args.update(kw)
    return S.render_frame(S.c_shape(ak / A), **args)


def _rolled(ak, deg, seed=1):
    """A frame seen by a camera rolled by ``deg`` about the disk centre (the frame's)."""
    f, tr = _small(ak, seed)
    M = cv2.getRotationMatrix2D((127.5, 127.5), deg, 1.0)
    return cv2.warpAffine(f, M, (256, 256), flags=cv2.INTER_CUBIC,
                          borderMode=cv2.BORDER_REPLICATE), tr


def _check(m, tr, z_max=4.0):
    assert m.ok, m.reason
    dk = m.fit.kappa_per_m - tr.kappa_per_m
    assert abs(dk) <= _tol(tr.kappa_per_m)
    assert abs(dk) <= z_max * m.fit.kappa_err_per_m  # the error bar covers the error


# ------------------------------------------------------------------ a disk running off the frame
@pytest.mark.parametrize("centre", [(60.0, 127.5), (127.5, 100.0), (200.0, 150.0)])
def test_disk_running_off_the_frame_is_the_circle_through_its_visible_rim(centre):
    """The area and centroid of the visible part are not the disk's (before: centre 17 px
    off, a*kappa off by 0.24 with an error bar of 3e-4 where the disk's top was cut)."""
    f, tr = _small(1.0, disk_centre_px=centre)
    d = find_disk(f)
    assert d.ok and d.cut_by_edge
    assert math.hypot(d.cx_px - centre[0], d.cy_px - centre[1]) < 0.3
    assert d.r_px == pytest.approx(114, abs=0.3)
    m = measure_frame(f, ExtractOptions(GEO))
    _check(m, tr)
    # height at the centre (true 0): the centre column is right to a fraction of a px
    assert abs(m.fit.height_m) < 0.3 * UM * 1e-6 * GEO.tan_alpha


def test_disk_whose_centre_leaves_the_frame_is_flagged_with_the_cause():
    for centre in ((127.5, 40.0), (127.5, -20.0)):
        f, _ = _small(1.0, disk_centre_px=centre)
        m = measure_frame(f, ExtractOptions(GEO))
        assert not m.ok
        assert m.reason == "line does not span the disk (the disk runs off the frame)"
        assert m.disk.cy_px == pytest.approx(centre[1], abs=0.5)
    f, _ = _small(1.0, disk_centre_px=(20.0, 20.0))  # a quarter of the disk in view
    m = measure_frame(f, ExtractOptions(GEO))
    assert not m.ok and m.reason.startswith(
        "no disk: disk cut by the frame edge (only 31 % of its rim visible)")


def test_a_disk_inside_the_frame_is_not_cut():
    f, _ = _small(1.0)
    d = find_disk(f)
    assert d.ok and not d.cut_by_edge


# ------------------------------------------------------------------ camera roll
@pytest.mark.parametrize("deg", [10.0, -20.0, 25.0])
def test_camera_roll_is_undone_before_the_fit(deg):
    """A rolled camera turns the parabola: fitted as x(y) it is read wrong (a*kappa = 1.5
    off by ~0.09 at 10 degrees, error bar 0.01); rotating the points by the roll first
    gives the truth, and the line's angle on a flat disk is the roll."""
    f0, _ = _rolled(0.0, deg)
    m0 = measure_frame(f0, ExtractOptions(GEO))
    assert m0.ok
    assert math.degrees(math.atan(m0.fit.coeffs[1])) == pytest.approx(deg, abs=0.05)
    for ak in (1.0, -1.5):
        f, tr = _rolled(ak, deg, seed=2)
        _check(measure_frame(f, ExtractOptions(GEO, roll_deg=deg)), tr)
    if deg == 10.0:
        f, tr = _rolled(-1.5, deg, seed=2)
        m = measure_frame(f, ExtractOptions(GEO))
        assert m.ok and abs(m.fit.kappa_per_m - tr.kappa_per_m) > 3 * _tol(tr.kappa_per_m)


def test_roll_must_be_below_45_degrees():
    with pytest.raises(ValueError, match="roll_deg"):
        ExtractOptions(GEO, roll_deg=50.0)


def test_extract_reports_the_line_angle_and_the_cli_takes_the_roll(tmp_path, capsys):
    stack, truth = [], []
    for i, ak in enumerate((0.0, 0.7, -1.2)):
        f, tr = _rolled(ak, 15.0, seed=i)
        stack.append(f)
        truth.append(tr.kappa_per_m)
    df = extract_kappa(ArrayFrames(np.stack(stack)), um_per_px=UM, laser_angle_deg=45)
    assert df["line_angle_deg"].iloc[0] == pytest.approx(15.0, abs=0.05)
    for i, name in enumerate(("a.png", "b.png", "c.png")):
        cv2.imwrite(str(tmp_path / name), stack[i])
    out = tmp_path / "k.csv"
    rc = main(["extract", str(tmp_path), "--um-per-px", "100", "--laser-angle", "45",
               "--roll", "15", "--out", str(out), "--quiet"])
    assert rc == 0
    t = pd.read_csv(out)
    assert t["ok"].all()
    assert np.all(np.abs(t["kappa_per_m"] - truth) <= [_tol(k) for k in truth])
    assert t["line_angle_deg"].iloc[0] == pytest.approx(15.0, abs=0.05)
    assert main(["extract", str(tmp_path), "--um-per-px", "100", "--laser-angle", "45",
                 "--roll", "60", "--out", str(tmp_path / "x.csv"), "--quiet"]) == 2
    assert "--roll must be in" in capsys.readouterr().err


# ------------------------------------------------------------------ a bright object over the rim
def test_bright_patch_over_part_of_the_disk_does_not_move_it():
    """A reflection brighter than the line covers a third of the rim (and the line
    there): the threshold's region and a least-squares circle through the rim are
    pulled 3 px (a*kappa off 3e-3 at 15 error bars); the least-median circle is not."""
    for ak in (1.0, -1.5):
        f, tr = _small(ak)
        f[:, 230:] = 255
        f[:40, :] = 250
        d = find_disk(f)
        assert math.hypot(d.cx_px - 127.5, d.cy_px - 127.5) < 0.3
        assert d.r_px == pytest.approx(114, abs=0.3)
        _check(measure_frame(f, ExtractOptions(GEO)), tr)


# ------------------------------------------------------------- correlated errors along the line
def _speckled(ak, seed, grain=1.5):
    """Fully developed laser speckle: the line's light times an exponential random field
    of ``grain`` px (the disk and background unaffected), then camera noise 3."""
    rng = np.random.default_rng(100 + seed)
    f, tr = _small(ak, seed, noise_sigma=0)
    base, _ = _small(ak, seed, noise_sigma=0, line_peak=0, background_line_peak=0)
    sp = cv2.GaussianBlur(rng.exponential(1.0, f.shape), (0, 0), grain)
    sp /= sp.mean()
    img = base + (f.astype(float) - base) * sp + rng.normal(0, 3, f.shape)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8), tr


def test_speckle_error_bars_cover_the_error():
    """Speckle makes neighbouring rows' errors alike; the error bar counts the
    residuals' correlation (independent points gave rms z = 2.4 over these frames)."""
    z = []
    for i in range(15):
        ak = (0.0, 0.8, -1.2)[i % 3]
        f, tr = _speckled(ak, i)
        m = measure_frame(f, ExtractOptions(GEO))
        assert m.ok, m.reason
        dk = m.fit.kappa_per_m - tr.kappa_per_m
        assert abs(dk) <= 0.5 * _tol(tr.kappa_per_m)  # worst 0.34 of the budget here
        z.append(dk / m.fit.kappa_err_per_m)
    assert 0.6 < float(np.sqrt(np.mean(np.square(z)))) < 1.5


def test_correlation_factor_is_one_for_white_residuals_and_the_block_length_for_blocks():
    from imaging.fit import correlation_factor as _correlation_factor
    rng = np.random.default_rng(0)
    assert _correlation_factor(rng.normal(size=400)) == pytest.approx(1.0, abs=0.3)
    # residuals constant over blocks of 4 rows: variance of a mean 4x larger
    blocks = np.repeat(rng.normal(size=200), 4)
    assert _correlation_factor(blocks) == pytest.approx(4.0, rel=0.25)


def test_extract_warns_of_a_leaning_line_without_roll(tmp_path, capsys):
    for i, ak in enumerate((0.0, 0.7, -1.2)):
        cv2.imwrite(str(tmp_path / f"r{i}.png"), _rolled(ak, 8.0, seed=i)[0])
    argv = ["extract", str(tmp_path), "--um-per-px", "100", "--laser-angle", "45", "--quiet"]
    assert main(argv + ["--out", str(tmp_path / "a.csv")]) == 0
    err = capsys.readouterr().err
    assert "warning: the laser line leans +8." in err and "--roll" in err
    assert main(argv + ["--roll", "8", "--out", str(tmp_path / "b.csv")]) == 0
    assert "warning" not in capsys.readouterr().err
    t = pd.read_csv(tmp_path / "b.csv")
    assert t["line_angle_deg"].to_numpy() == pytest.approx(8.0, abs=0.05)


# ------------------------------------------------------------------ colour: red laser, grey scene
def test_red_laser_on_a_grey_scene(tmp_path, capsys):
    """A colour camera, a red line on a dark disk and a light grey background: the red
    channel measures it; red-excess shows only the laser (no disk), and says so."""
    truth = []
    for i, ak in enumerate((0.5, -1.0)):
        f, tr = _small(ak, seed=i, noise_sigma=0)
        base, _ = _small(ak, seed=i, noise_sigma=0, line_peak=0, background_line_peak=0)
        bgr = np.stack([base] * 3, -1).astype(float)
        bgr[..., 2] += f.astype(float) - base
        bgr += np.random.default_rng(i).normal(0, 3, bgr.shape)
        cv2.imwrite(str(tmp_path / f"c{i}.png"), np.clip(np.rint(bgr), 0, 255).astype(np.uint8))
        truth.append(tr.kappa_per_m)
    argv = ["extract", str(tmp_path), "--um-per-px", "100", "--laser-angle", "45", "--quiet"]
    assert main(argv + ["--channel", "red", "--out", str(tmp_path / "a.csv")]) == 0
    t = pd.read_csv(tmp_path / "a.csv")
    assert t["ok"].all()
    assert np.all(np.abs(t["kappa_per_m"] - truth) <= [_tol(k) for k in truth])
    assert main(argv + ["--channel", "red-excess", "--out", str(tmp_path / "b.csv")]) == 0
    out = capsys.readouterr().out
    assert "the red-excess channel shows only the laser" in out
    t = pd.read_csv(tmp_path / "b.csv")
    assert not t["ok"].any()
    assert t["reason"].str.startswith("no disk: dark region fills the frame").all()


# ------------------------------------------------------------------ defocus: a wide line
def test_line_sigma_is_measured_from_the_fwhm():
    from imaging.line import estimate_line_sigma
    rows = np.arange(20, 236)
    lo, hi = np.full(rows.size, 40), np.full(rows.size, 216)
    for blur in (2.0, 4.0, 8.0):
        f, _ = _small(1.0, blur_sigma_px=blur)
        assert estimate_line_sigma(f, rows, lo, hi) == pytest.approx(math.hypot(1.5, blur),
                                                                     rel=0.1)


def test_defocused_line_is_flagged_as_wide_or_measured_with_its_sigma(tmp_path, capsys):
    """Blur 8 px: sigma 8.1 px, FWHM 19 px. With the default line sigma (1.5 px) the
    window sees only the core: each frame is flagged with the cause; with the measured
    sigma the line is within the budget (the rim margin no longer grows as 9 sigma)."""
    stack, truth = [], []
    for i, ak in enumerate((1.0, -1.5, 0.5)):
        f, tr = _small(ak, seed=i, blur_sigma_px=8.0)
        m = measure_frame(f, ExtractOptions(GEO))
        assert not m.ok and m.reason.startswith("line wider than assumed (sigma about ")
        assert m.line_sigma_est_px == pytest.approx(8.1, rel=0.1)
        assert f"sigma about {m.line_sigma_est_px:.1f} px, line sigma 1.5 px" in m.reason
        m = measure_frame(f, ExtractOptions(GEO, line_sigma_px=8.1))
        assert m.ok, m.reason
        assert abs(m.fit.kappa_per_m - tr.kappa_per_m) <= _tol(tr.kappa_per_m)
        stack.append(f)
        truth.append(tr.kappa_per_m)
    for i, f in enumerate(stack):
        cv2.imwrite(str(tmp_path / f"w{i}.png"), f)
    argv = ["extract", str(tmp_path), "--um-per-px", "100", "--laser-angle", "45", "--quiet"]
    assert main(argv + ["--out", str(tmp_path / "a.csv")]) == 0
    err = capsys.readouterr().err
    assert "warning: the laser line is wider than --line-sigma 1.5: its sigma is about" in err
    # the advice was checked (the flagged frames re-measured with it are ok) before given
    assert "; pass --line-sigma 8." in err
    assert main(argv + ["--line-sigma", "8.1", "--out", str(tmp_path / "b.csv")]) == 0
    assert "warning" not in capsys.readouterr().err
    t = pd.read_csv(tmp_path / "b.csv")
    assert t["ok"].all()
    assert np.all(np.abs(t["kappa_per_m"] - truth) <= [_tol(k) for k in truth])


# ------------------------------------------------------------------ float frames in counts
def test_float_tiffs_in_camera_counts(tmp_path):
    """32-bit float TIFFs holding a 12-bit camera's counts (or a background-subtracted
    export) were read as 0..1, clipped flat, and flagged 'no disk: frame has no
    contrast'; their full scale is now found from the data."""
    from imaging.bitdepth import float_full_scale
    truth = []
    for i, ak in enumerate((0.5, -1.0)):
        f, tr = _small(ak, seed=i, bit_depth=12)
        g = f.astype(np.float32) - (100.0 if i else 0.0)  # the second one bg-subtracted
        cv2.imwrite(str(tmp_path / f"x{i}.tif"), g)
        truth.append(tr.kappa_per_m)
        assert float_full_scale(g) == 4095.0
    assert float_full_scale(np.array([[0.2, np.nan, 0.9]])) == 1.0
    assert main(["extract", str(tmp_path), "--um-per-px", "100", "--laser-angle", "45",
                 "--quiet", "--out", str(tmp_path / "a.csv")]) == 0
    t = pd.read_csv(tmp_path / "a.csv")
    assert t["ok"].all(), list(t["reason"])
    assert np.all(np.abs(t["kappa_per_m"] - truth) <= [_tol(k) for k in truth])


def test_roll_of_a_horizontal_line_is_its_line_angle():
    """The roll is defined in the line's own (along, across) axes: for a horizontal line
    a counter-clockwise camera roll is a negative angle; the flat frame's line angle,
    passed back as the roll, gives the truth either way."""
    def frame(ak, seed):
        f, tr = S.render_frame(S.c_shape(ak / A, axis="x"), shape=(256, 256), um_per_px=UM,
                               disk_radius_px=114, noise_sigma=3, orientation="horizontal",
                               rng=np.random.default_rng(seed))
        M = cv2.getRotationMatrix2D((127.5, 127.5), 15.0, 1.0)
        return cv2.warpAffine(f, M, (256, 256), flags=cv2.INTER_CUBIC,
                              borderMode=cv2.BORDER_REPLICATE), tr
    f0, _ = frame(0.0, 0)
    df = extract_kappa(ArrayFrames(f0[None]), um_per_px=UM, laser_angle_deg=45)
    roll = float(df["line_angle_deg"].iloc[0])
    assert df["orientation"].iloc[0] == "horizontal"
    assert roll == pytest.approx(-15.0, abs=0.05)
    for ak in (1.0, -1.5):
        f, tr = frame(ak, 3)
        _check(measure_frame(f, ExtractOptions(GEO, roll_deg=roll)), tr)


# ------------------------------------------------------------------ a light disk, dark background
@pytest.mark.parametrize("orientation", ["vertical", "horizontal"])
def test_light_disk_on_a_dark_background(orientation):
    """A light disk (180) on a dark background (30) under uneven light, the line 70
    above the disk: no round dark region (the background's outline is the frame), so
    the light region is the disk, its rim the fall from it; the orientation is found on
    the white top-hat (the disk's bright side was as bright as the line: 'horizontal',
    then 'line does not span the disk'). Before: 'no disk: dark region fills the frame'."""
    for i, ak in enumerate((0.0, 1.0, -1.5)):
        f, tr = S.render_frame(S.c_shape(ak / A, axis="y" if orientation == "vertical" else "x"),
                               shape=(256, 256), um_per_px=UM, disk_radius_px=114,
                               noise_sigma=3, rng=np.random.default_rng(i), disk_level=180,
                               background_level=30, line_peak=70, gradient=(0.2, -0.2),
                               orientation=orientation)
        d = find_disk(f)
        assert d.ok and d.light
        assert math.hypot(d.cx_px - 127.5, d.cy_px - 127.5) < 0.3
        assert d.r_px == pytest.approx(114, abs=0.3)
        m = measure_frame(f, ExtractOptions(GEO))
        assert m.orientation == orientation
        _check(m, tr)


def test_a_rolled_line_flagged_as_kinked_says_it_leans():
    import re
    f, _ = _rolled(1.0, 20.0, seed=2)
    m = measure_frame(f, ExtractOptions(GEO))
    assert not m.ok and m.reason.startswith("kink or step: structured residuals")
    hit = re.search(r"\(the line leans ([+-]\d+) degrees: a camera roll\? set the roll\)$",
                    m.reason)
    # the parabola's slope through a rotated parabola: the roll give or take a few degrees
    assert hit and abs(int(hit.group(1)) - 20) <= 4, m.reason
    _check(measure_frame(f, ExtractOptions(GEO, roll_deg=20.0)), _rolled(1.0, 20.0, seed=2)[1])
