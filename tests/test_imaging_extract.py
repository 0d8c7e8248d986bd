"""kappa from synthetic frames at the experiment's resolution (imaging.extract, imaging.disk)."""

import math

import numpy as np
import pytest

from imaging import ArrayFrames, extract_kappa, find_disk, measure_frame
from imaging import synthetic as S
from imaging.extract import COLUMNS, ExtractOptions
from imaging.geometry import Geometry
from imaging.roi import Roi

A = 11.4e-3          # disk radius, m
UM = 25.0            # um/px -> radius 456 px
R_PX = A / (UM * 1e-6)
SHAPE = (1024, 1024)


def _frame(ak, *, orientation="vertical", bits=8, rng=None, seed=0, **kw):
    rng = np.random.default_rng(seed) if rng is None else rng
    axis = "y" if orientation == "vertical" else "x"
    h = kw.pop("height", None) or S.c_shape(ak / A, z0_m=kw.pop("z0", 2e-4), axis=axis)
    args = dict(shape=SHAPE, um_per_px=UM, disk_radius_px=R_PX, orientation=orientation,
                line_sigma_px=1.5, line_peak=260, noise_sigma=5.0, rng=rng, bit_depth=bits,
                gradient=(0.1, -0.05), blur_sigma_px=0.6, background_line_peak=60,
                line_offset_m=-1.5e-3, disk_centre_px=(515.3, 508.8))
    args.update(kw)
    return S.render_frame(h, **args)


def _tol(kappa):
    return max(0.02 * abs(kappa), 0.01 / A)


AKS = [0.0, 0.5, -1.0, 1.5, -1.5]


@pytest.mark.parametrize("bits", [8, 16])
@pytest.mark.parametrize("orientation", ["vertical", "horizontal"])
def test_kappa_within_2_percent_over_the_range(orientation, bits):
    """Issue: kappa within 2 % (or 0.01/a) for |a kappa| in 0..1.5, both orientations,
    8- and 16-bit frames, at 25 um/px with a 456 px disk; orientation auto-detected."""
    rng = np.random.default_rng(10 + bits)
    opts = ExtractOptions(Geometry.from_degrees(UM, 45.0))
    for ak in AKS:
        f, tr = _frame(ak, orientation=orientation, bits=bits, rng=rng)
        assert f.dtype == (np.uint8 if bits == 8 else np.uint16)
        m = measure_frame(f, opts)
        assert m.ok, m.reason
        assert m.orientation == orientation
        assert tr.kappa_per_m == pytest.approx(ak / A, abs=1e-9)
        assert abs(m.fit.kappa_per_m - tr.kappa_per_m) <= _tol(tr.kappa_per_m)
        # the sign follows the convention: concave up (rim above centre) is positive
        if ak:
            assert np.sign(m.fit.kappa_per_m) == np.sign(ak)
        assert m.fit.n_points > 600


@pytest.mark.parametrize("method", ["gaussian", "steger"])
def test_other_estimators_meet_the_same_budget(method):
    rng = np.random.default_rng(20)
    opts = ExtractOptions(Geometry.from_degrees(UM, 45.0), method=method)
    for ak in (0.0, -1.5, 1.0):
        f, tr = _frame(ak, rng=rng)
        m = measure_frame(f, opts)
        assert m.ok, m.reason
        assert abs(m.fit.kappa_per_m - tr.kappa_per_m) <= _tol(tr.kappa_per_m)


@pytest.mark.parametrize("fit_method", ["irls", "ransac"])
def test_reflections_on_the_disk_are_dropped(fit_method):
    """Bright specular spots on the disk, some on rows the line crosses, brighter
    than the line: the tracker and the robust fit keep kappa within budget."""
    rng = np.random.default_rng(30)
    f, tr = _frame(1.2, rng=rng)
    f = f.copy()
    for r, c in [(300, 700), (420, 380), (640, 250), (700, 760), (560, 520)]:
        f[r:r + 6, c:c + 6] = 255
    m = measure_frame(f, ExtractOptions(Geometry.from_degrees(UM, 45.0), fit_method=fit_method))
    assert m.ok, m.reason
    assert abs(m.fit.kappa_per_m - tr.kappa_per_m) <= _tol(tr.kappa_per_m)


def test_renderer_takes_an_outline_mask_and_any_height_callable():
    """An elliptical outline (a tilted or bent disk seen from above) and a
    height given as an interpolant on a grid, as a simulated mesh would be."""
    from scipy.interpolate import RegularGridInterpolator
    g = np.linspace(-1.2 * A, 1.2 * A, 241)
    Xg, Yg = np.meshgrid(g, g, indexing="ij")
    interp = RegularGridInterpolator((g, g), 0.5 * (0.9 / A) * Yg ** 2, method="cubic")

    def height(x, y):
        return interp(np.stack([np.ravel(x), np.ravel(y)], -1)).reshape(np.shape(x))

    def inside(x, y):
        return (x / (0.9 * A)) ** 2 + (y / A) ** 2 <= 1.0
    f, tr = S.render_frame(height, shape=(256, 256), um_per_px=100, disk_mask=inside,
                           noise_sigma=3, rng=np.random.default_rng(0))
    assert tr.kappa_per_m == pytest.approx(0.9 / A, rel=1e-3)
    m = measure_frame(f, OPTS_SMALL)
    assert m.ok and abs(m.fit.kappa_per_m - tr.kappa_per_m) <= _tol(tr.kappa_per_m)


def test_flip_sign_and_other_angle():
    """A 30 deg sheet (tan alpha 0.577): the line moves 1.7x more per height."""
    f, tr = _frame(0.8, laser_angle_deg=30.0)
    m = measure_frame(f, ExtractOptions(Geometry.from_degrees(UM, 30.0)))
    assert abs(m.fit.kappa_per_m - tr.kappa_per_m) <= _tol(tr.kappa_per_m)
    mf = measure_frame(f, ExtractOptions(Geometry.from_degrees(UM, 30.0, flip_sign=True)))
    assert mf.fit.kappa_per_m == pytest.approx(-m.fit.kappa_per_m)


def test_height_against_a_reference_line_position():
    """With the z = 0 line position given, height_m is the disk's height at the centre."""
    cx = 515.3
    f, tr = _frame(0.6, z0=4e-4)
    ref = cx + (-1.5e-3) / (UM * 1e-6)  # where the sheet meets z = 0 in this column
    m = measure_frame(f, ExtractOptions(Geometry.from_degrees(UM, 45.0), reference_across_px=ref))
    assert m.fit.height_m == pytest.approx(tr.height_m, abs=0.1 * UM * 1e-6)
    assert m.fit.height_err_m < 0.05 * UM * 1e-6


def test_saddle_whole_line_fit_vs_centre_window():
    """On a saddle the intersection is not a parabola: fitting the whole line
    gives its mean curvature (a few % off the centre value at a kappa = 1); a
    window of 0.4 R around the centre recovers the centre value to 2 %."""
    h = S.saddle(1.0 / A, -0.3 / A)
    f, tr = _frame(0.0, height=h)
    g = Geometry.from_degrees(UM, 45.0)
    whole = measure_frame(f, ExtractOptions(g)).fit
    local = measure_frame(f, ExtractOptions(g, fit_halfwidth_frac=0.4)).fit
    assert abs(local.kappa_per_m - tr.kappa_per_m) <= _tol(tr.kappa_per_m)
    assert abs(whole.kappa_per_m - tr.kappa_per_m) > abs(local.kappa_per_m - tr.kappa_per_m)


def test_disk_found_accurately():
    f, tr = _frame(1.0)
    d = find_disk(f)
    assert d.ok
    assert d.cx_px == pytest.approx(515.3, abs=0.5) and d.cy_px == pytest.approx(508.8, abs=0.5)
    assert d.r_px == pytest.approx(R_PX, rel=0.01)
    assert d.bright_level > d.dark_level + 50


def test_background_line_is_not_mixed_in():
    """A bright laser line on the background, right next to the disk rows, is ignored."""
    f, tr = _frame(-0.7, background_line_peak=250, background_z_m=-2e-3)
    m = measure_frame(f, ExtractOptions(Geometry.from_degrees(UM, 45.0)))
    assert m.ok and abs(m.fit.kappa_per_m - tr.kappa_per_m) <= _tol(tr.kappa_per_m)
    r = np.hypot(m.across_px - 515.3, m.along_px - 508.8)
    assert r.max() < R_PX


def _small(ak=0.8, **kw):
    """A cheaper 256 px frame (100 um/px, radius 114 px) for the flag tests."""
    args = dict(shape=(256, 256), um_per_px=100, disk_radius_px=114, noise_sigma=3,
                rng=np.random.default_rng(1))
    args.update(kw)
    return S.render_frame(S.c_shape(ak / A), **args)


OPTS_SMALL = ExtractOptions(Geometry.from_degrees(100.0, 45.0))


def test_flags_no_line_broken_line_black_frame():
    f, _ = _small()
    assert measure_frame(f, OPTS_SMALL).ok
    # no laser line
    f0, _ = _small(line_peak=0.0)
    m = measure_frame(f0, OPTS_SMALL)
    assert not m.ok and "no line" in m.reason and math.isnan(m.fit.kappa_per_m)
    # broken line: the middle third of the line is missing
    fb = f.copy()
    fb[100:160, :] = f0[100:160, :]
    m = measure_frame(fb, OPTS_SMALL)
    assert not m.ok and m.reason.startswith("broken line")
    # line only on one half of the disk
    fh = f.copy()
    fh[128:, :] = f0[128:, :]
    m = measure_frame(fh, OPTS_SMALL)
    assert not m.ok and ("span" in m.reason or "broken" in m.reason)
    # all black, all white, 16-bit black
    for blank in (np.zeros((256, 256), np.uint8), np.full((256, 256), 255, np.uint8),
                  np.zeros((256, 256), np.uint16)):
        m = measure_frame(blank, OPTS_SMALL)
        assert not m.ok and m.reason.startswith("no disk")
    # noise only (camera on, lights off)
    noise = np.random.default_rng(0).integers(0, 30, (256, 256)).astype(np.uint8)
    assert not measure_frame(noise, OPTS_SMALL).ok


def test_manual_disk_and_roi_override():
    f, tr = _small(disk_centre_px=(140.2, 120.7))
    auto = measure_frame(f, OPTS_SMALL)
    g = Geometry.from_degrees(100.0, 45.0)
    man = measure_frame(f, ExtractOptions(g, disk_px=(140.2, 120.7, 114.0)))
    assert man.ok and man.fit.kappa_per_m == pytest.approx(auto.fit.kappa_per_m, abs=0.005 / A)
    assert man.disk.cx_px == 140.2
    # a region of interest: same disk found, full-frame coordinates reported
    roi = measure_frame(f, ExtractOptions(g, roi=Roi(10, 0, 246, 256)))
    assert roi.ok and roi.disk.cx_px == pytest.approx(auto.disk.cx_px, abs=0.5)
    assert roi.fit.kappa_per_m == pytest.approx(auto.fit.kappa_per_m, abs=0.005 / A)
    with pytest.raises(ValueError, match="roi"):
        ExtractOptions(g, roi=Roi(0, 10, 10, -5))


def test_lens_distortion_correction_restores_kappa():
    """Frames rendered through a barrel distortion: undistorting the points
    removes the curvature the lens adds."""
    import cv2
    f, tr = _small(ak=0.0, line_offset_m=5e-3)
    K = np.array([[400.0, 0, 127.5], [0, 400.0, 127.5], [0, 0, 1]])
    D = np.array([-0.3, 0.0, 0.0, 0.0, 0.0])
    # distorted image: each distorted pixel samples the ideal image at its undistorted place
    yy, xx = np.mgrid[0:256, 0:256].astype(np.float32)
    pts = np.stack([xx.ravel(), yy.ravel()], 1).reshape(-1, 1, 2)
    und = cv2.undistortPoints(pts, K, D, P=K).reshape(256, 256, 2)
    fd = cv2.remap(f, und[..., 0], und[..., 1], cv2.INTER_LINEAR,
                   borderMode=cv2.BORDER_REPLICATE)
    g = Geometry.from_degrees(100.0, 45.0)
    plain = measure_frame(fd, ExtractOptions(g, orientation="vertical")).fit
    fixed = measure_frame(fd, ExtractOptions(Geometry.from_degrees(100.0, 45.0, camera_matrix=K,
                                                                   dist_coeffs=D),
                                             orientation="vertical")).fit
    assert plain.ok and fixed.ok, (plain.reason, fixed.reason)
    assert abs(plain.kappa_per_m) > 0.015 / A  # the lens bends a straight line
    assert abs(fixed.kappa_per_m) < 0.005 / A


def test_extract_kappa_table_and_process_pool():
    rng = np.random.default_rng(3)
    aks = [0.0, 0.4, 0.8, -0.6, 1.2]
    stack = [_small(ak, rng=rng)[0] for ak in aks] + [np.zeros((256, 256), np.uint8)]
    frames = ArrayFrames(np.stack(stack), fps=100.0)
    df = extract_kappa(frames, um_per_px=100, laser_angle_deg=45, shear_rate=1.2, radius_m=A)
    for c in COLUMNS + ("strain", "a_kappa"):
        assert c in df.columns
    assert list(df["frame"]) == list(range(6))
    np.testing.assert_allclose(df["time_s"], np.arange(6) / 100.0)
    np.testing.assert_allclose(df["strain"], 1.2 * np.arange(6) / 100.0)
    assert list(df["ok"]) == [True] * 5 + [False]
    assert df["reason"].iloc[-1].startswith("no disk") and df["reason"].iloc[0] == ""
    np.testing.assert_allclose(df["a_kappa"].iloc[:5], aks, atol=0.02)
    assert math.isnan(df["kappa_per_m"].iloc[-1])
    # a spawn process pool gives the same table
    dfp = extract_kappa(frames, um_per_px=100, laser_angle_deg=45, shear_rate=1.2, radius_m=A,
                        jobs=2, chunk=2)
    assert dfp.drop(columns="reason").equals(df.drop(columns="reason"))
    assert list(dfp["reason"]) == list(df["reason"])
    # without fps, times are NaN; without shear rate/radius no strain/a_kappa
    df2 = extract_kappa(ArrayFrames(np.stack(stack[:2])), um_per_px=100, tan_alpha=1.0)
    assert df2["time_s"].isna().all() and "strain" not in df2 and "a_kappa" not in df2


def test_extract_kappa_validation():
    frames = ArrayFrames(np.zeros((2, 32, 32), np.uint8))
    with pytest.raises(ValueError, match="exactly one"):
        extract_kappa(frames, um_per_px=25)
    with pytest.raises(ValueError, match="laser angle"):
        extract_kappa(frames, um_per_px=25, laser_angle_deg=0)
    with pytest.raises(ValueError, match="method"):
        extract_kappa(frames, um_per_px=25, laser_angle_deg=45, method="magic")
    with pytest.raises(ValueError, match="jobs"):
        extract_kappa(frames, um_per_px=25, laser_angle_deg=45, jobs=0)
    with pytest.raises(ValueError, match="shear_rate"):
        extract_kappa(frames, um_per_px=25, laser_angle_deg=45, shear_rate=-1)
