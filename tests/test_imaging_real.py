"""Real-footage robustness of the imaging pipeline (issue 8): bad frames are bad rows,
effective bit depth, region of interest / fixed disk / no disk, colour-excess channels,
pixel curvature, and the scenes a real camera gives (bright background, uneven light,
noise, JPEG)."""

import math

import cv2
import numpy as np
import pytest
from conftest import IMAGING_A as A
from conftest import IMAGING_UM_PER_PX as UM
from conftest import imaging_budget as _tol
from conftest import imaging_geometry

from imaging import ArrayFrames, extract_kappa, measure_frame, open_frames
from imaging import synthetic as S
from imaging.bitdepth import detect_bit_depth, to_uint8
from imaging.extract import ExtractOptions
from imaging.frames import to_grey
from imaging.geometry import Geometry
from imaging.roi import Roi

GEO = imaging_geometry()


def _small(ak=0.8, seed=1, **kw):
    height = kw.pop("height", None) or S.c_shape(ak / A)
    args = {"shape": (256, 256), "um_per_px": UM, "disk_radius_px": 114, "noise_sigma": 3,
                "rng": np.random.default_rng(seed)}
    args.update(kw)
    return S.render_frame(height, **args)


# ------------------------------------------------------------------ 7. one bad frame, one bad row
def test_folder_with_truncated_and_empty_images(tmp_path):
    aks = [0.0, 0.5, -0.7, 1.0, 0.3, -0.2]
    truth = {}
    for i, ak in enumerate(aks):
        f, tr = _small(ak, seed=i)
        cv2.imwrite(str(tmp_path / f"f{i:02d}.png"), f)
        truth[i] = tr.kappa_per_m
    data = (tmp_path / "f02.png").read_bytes()
    (tmp_path / "f02.png").write_bytes(data[: len(data) // 3])  # truncated
    (tmp_path / "f04.png").write_bytes(b"")  # empty
    frames = open_frames(tmp_path)
    df = extract_kappa(frames, um_per_px=UM, laser_angle_deg=45)
    assert len(df) == 6 and list(df["frame"]) == list(range(6))
    bad = {2: "unreadable", 4: "empty file"}
    for i in range(6):
        row = df.iloc[i]
        if i in bad:
            assert not row["ok"] and bad[i] in row["reason"] and f"f0{i}.png" in row["reason"]
            assert math.isnan(row["kappa_per_m"])
        else:
            assert row["ok"], row["reason"]
            assert abs(row["kappa_per_m"] - truth[i]) <= _tol(truth[i])
    # the same with a process pool
    dfp = extract_kappa(frames, um_per_px=UM, laser_angle_deg=45, jobs=2, chunk=2)
    assert list(dfp["ok"]) == list(df["ok"])


def test_folder_with_a_bad_first_frame_and_no_readable_frame(tmp_path):
    f, _ = _small()
    (tmp_path / "a0.png").write_bytes(b"not a png")
    cv2.imwrite(str(tmp_path / "a1.png"), f)
    df = extract_kappa(open_frames(tmp_path), um_per_px=UM, laser_angle_deg=45)
    assert list(df["ok"]) == [False, True]
    (tmp_path / "a1.png").write_bytes(b"")
    with pytest.raises(ValueError, match="can be read"):
        open_frames(tmp_path)


def test_a_frame_of_another_size_is_one_flagged_row(tmp_path):
    """One frame of another size in a folder is its own flagged row (issue 24), not the end
    of the run: the frames before and after it are measured."""
    f, _ = _small()
    cv2.imwrite(str(tmp_path / "a0.png"), f)
    cv2.imwrite(str(tmp_path / "a1.png"), f[:200])
    cv2.imwrite(str(tmp_path / "a2.png"), f)
    df = extract_kappa(open_frames(tmp_path), um_per_px=UM, laser_angle_deg=45)
    assert list(df["ok"]) == [True, False, True]
    assert "differ in size" in df["reason"].iloc[1]


def test_unreadable_video_frame_is_a_row(tmp_path):
    """A frame the decoder cannot deliver (here: the container claims more frames
    than it holds) is a flagged row; the run goes on."""
    class Flaky(ArrayFrames):
        def get_frame(self, i):
            from imaging.frames import UnreadableFrame
            if i == 1:
                raise UnreadableFrame("cannot decode frame 1 of test.avi")
            return super().get_frame(i)
    stack = np.stack([_small(ak, seed=i)[0] for i, ak in enumerate([0.2, 0.4, 0.6])])
    df = extract_kappa(Flaky(stack), um_per_px=UM, laser_angle_deg=45)
    assert list(df["ok"]) == [True, False, True]
    assert df["reason"].iloc[1].startswith("unreadable frame")


def test_flagged_rows_have_nan_numbers():
    """Whatever the reason, a flagged row carries no numbers."""
    rng = np.random.default_rng(5)
    good, _ = _small(0.5)
    noisy, _ = _small(0.5, noise_sigma=40, line_peak=120, rng=rng)
    step, _ = _small(height=lambda x, y: 2e-4 + 1.5e-3 * (y > 3e-3))
    stack = np.stack([good, noisy, step, np.zeros_like(good)])
    df = extract_kappa(ArrayFrames(stack), um_per_px=UM, laser_angle_deg=45,
                       orientation="vertical")
    assert df["ok"].iloc[0]
    nums = ["kappa_per_m", "kappa_err_per_m", "kappa_per_px", "height_m", "height_err_m",
            "fit_rms_px"]
    bad = df[~df["ok"]]
    assert len(bad) >= 2
    assert bad[nums].isna().all().all()
    assert df.loc[df["ok"], nums].notna().all().all()


@pytest.mark.parametrize("kind", ["step", "kink"])
def test_kink_or_step_is_its_own_reason(kind):
    if kind == "step":
        def h(x, y):
            return 2e-4 + 1.2e-3 * (y > 2e-3)
    else:
        def h(x, y):
            return 2e-4 + 0.35 * np.abs(y - 1e-3)
    f, _ = _small(height=h, noise_sigma=1)
    m = measure_frame(f, ExtractOptions(GEO, orientation="vertical"))
    assert not m.ok and m.reason.startswith("kink or step"), m.reason
    assert math.isnan(m.fit.kappa_per_m)


def test_too_few_points_gap_and_saturation_reasons():
    f, _ = _small()
    f0, _ = _small(line_peak=0.0)
    few = f0.copy()
    few[120:128] = f[120:128]
    m = measure_frame(few, ExtractOptions(GEO, orientation="vertical"))
    assert not m.ok and m.reason.startswith("too few line points"), m.reason
    gap = f.copy()
    gap[100:160] = f0[100:160]
    assert measure_frame(gap, ExtractOptions(GEO)).reason.startswith("broken line")
    # an overexposed 12-bit frame: the disk is known, its pixels are at 4095
    sat = np.full((256, 256), 4095, np.uint16)
    sat[:5] = 100
    m = measure_frame(sat, ExtractOptions(GEO, disk_px=(128, 128, 114), orientation="vertical",
                                          bit_depth=12))
    assert not m.ok and m.reason.startswith("saturated line") and "4095" in m.reason


# ------------------------------------------------------------------ 1. bit depth
@pytest.mark.parametrize("bits", [10, 12, 14])
def test_deep_frames_in_16_bit_containers_meet_the_8_bit_budget(bits):
    """Frames of a 10/12/14-bit camera in uint16: depth detected from the data,
    disk and line found with the 8-bit thresholds scaled, kappa within budget."""
    rng = np.random.default_rng(bits)
    aks = [0.0, 1.0, -1.5]
    stack8, stackb, truth = [], [], []
    for ak in aks:
        f8, tr = _small(ak, rng=np.random.default_rng(len(truth)), bit_depth=8)
        fb, _ = _small(ak, rng=rng, bit_depth=bits)
        stack8.append(f8)
        stackb.append(fb)
        truth.append(tr.kappa_per_m)
    fb = np.stack(stackb)
    assert fb.dtype == np.uint16 and fb.max() <= 2 ** bits - 1 and fb.max() > 2 ** (bits - 1)
    frames = ArrayFrames(fb)
    assert detect_bit_depth(frames) == bits
    df = extract_kappa(frames, um_per_px=UM, laser_angle_deg=45)
    df8 = extract_kappa(ArrayFrames(np.stack(stack8)), um_per_px=UM, laser_angle_deg=45)
    assert df["ok"].all() and df8["ok"].all(), list(df["reason"])
    assert (df["bit_depth"] == bits).all() and (df8["bit_depth"] == 8).all()
    for t, k, k8 in zip(truth, df["kappa_per_m"], df8["kappa_per_m"], strict=True):
        assert abs(k - t) <= _tol(t) and abs(k8 - t) <= _tol(t)
    # read as if 65535 were full scale, the disk's contrast is lost (the old behaviour)
    if bits <= 12:
        dfw = extract_kappa(frames, um_per_px=UM, laser_angle_deg=45, bit_depth=16)
        assert not dfw["ok"].any() and dfw["reason"].str.contains("contrast").all()


@pytest.mark.parametrize("bits", [10, 12, 14])
def test_saturation_at_the_true_full_scale(bits):
    """A clipped line in a deep frame: the Gaussian fit must leave out exactly the
    pixels at 2**bits - 1; it then meets the budget like an unclipped line."""
    full = 2 ** bits - 1
    f, tr = _small(0.8, bit_depth=bits, line_peak=600, noise_sigma=1)
    assert (f == full).sum() > 200  # the core clips at the true full scale
    m = measure_frame(f, ExtractOptions(GEO, method="gaussian"))
    assert m.ok and m.bit_depth == bits
    assert abs(m.fit.kappa_per_m - tr.kappa_per_m) <= _tol(tr.kappa_per_m)
    # the same line measured with the container's full scale keeps clipped pixels in
    # the Gaussian fit: the centre shifts by the pixel phase and the fit degrades
    mw = measure_frame(f, ExtractOptions(GEO, method="gaussian", bit_depth=16))
    assert m.fit.rms_m < mw.fit.rms_m or not mw.ok


def test_to_uint8_scales_by_depth():
    a = np.array([[0, 1023, 4095]], np.uint16)
    np.testing.assert_array_equal(to_uint8(a, 12), [[0, 64, 255]])
    np.testing.assert_array_equal(to_uint8(a, 10)[0, :2], [0, 255])


# ------------------------------------------------------------------ 2. ROI, fixed disk, no disk
def _flat_target(shape=(240, 320), col=150.3, tilt=0.02, bright=180, line=70, seed=0,
                 sigma=1.5, noise=2.0):
    """A bright flat target (no disk) with a straight laser line, 8 bit."""
    H, W = shape
    rr, cc = np.mgrid[0:H, 0:W].astype(float)
    centre = col + tilt * (rr - H / 2)
    img = bright * (1 - 0.3 * cc / W) + line * np.exp(-0.5 * ((cc - centre) / sigma) ** 2)
    img += np.random.default_rng(seed).normal(0, noise, img.shape)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def test_no_disk_with_roi_measures_a_straight_line():
    f = _flat_target()
    opts = ExtractOptions(GEO, no_disk=True, roi=Roi(100, 20, 120, 200))
    m = measure_frame(f, opts)
    assert m.ok, m.reason
    assert abs(m.kappa_per_px) * 200 ** 2 / 8 < 0.05  # sagitta of a straight line
    assert m.fit.slope == pytest.approx(0.02, abs=2e-3)
    # without the option, the disk search fails and says what to do
    m2 = measure_frame(f, ExtractOptions(GEO))
    assert not m2.ok and m2.reason.startswith("no disk") and "region of interest" in m2.reason
    assert "--" not in m2.reason  # the library names no command-line options


def test_roi_and_disk_outside_the_frame_are_errors():
    f, _ = _small()
    frames = ArrayFrames(f[None])
    with pytest.raises(ValueError, match="region of interest"):
        extract_kappa(frames, um_per_px=UM, laser_angle_deg=45, roi=Roi(0, 0, 100, 300))
    with pytest.raises(ValueError, match="outside"):
        extract_kappa(frames, um_per_px=UM, laser_angle_deg=45, disk_px=(400, 100, 50))
    with pytest.raises(ValueError, match="exclude"):
        ExtractOptions(GEO, no_disk=True, disk_px=(100, 100, 50))


# ------------------------------------------------------------------ 3. colour
def test_red_excess_finds_a_red_line_on_a_white_target():
    """A red line on a white target: nearly invisible in luminance, clear in red-excess."""
    grey = _flat_target(bright=200, line=0)
    img = np.dstack([grey, grey, grey]).astype(np.float64)
    _rr, cc = np.mgrid[0:240, 0:320].astype(float)
    stripe = np.exp(-0.5 * ((cc - 160.4) / 1.5) ** 2)
    img[..., 2] = np.minimum(img[..., 2] + 55 * stripe, 255)  # red up
    img[..., 1] -= 25 * stripe  # green and blue down: luminance about unchanged
    img[..., 0] -= 25 * stripe
    img = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    ex = to_grey(img, "red-excess")
    assert ex.dtype == np.uint8 and ex[:, 100].max() < 10 and ex[:, 160].min() > 60
    lum = to_grey(img, "luminance")
    assert np.abs(lum[:, 160].astype(int) - lum[:, 150]).max() < 15
    m = measure_frame(ex, ExtractOptions(GEO, no_disk=True, orientation="vertical"))
    assert m.ok and np.nanmedian(m.across_px) == pytest.approx(160.4, abs=0.1)
    with pytest.raises(ValueError, match="grey frames"):
        to_grey(grey, "red-excess")
    with pytest.raises(ValueError, match="grey frames"):
        ArrayFrames(np.stack([np.dstack([grey] * 3)]), channel="red")


# ------------------------------------------------------------------ real-looking scenes
@pytest.mark.parametrize("scene", ["bright-background", "uneven-light", "noisy", "jpeg"])
def test_real_looking_scenes(scene):
    kw = {}
    if scene == "bright-background":
        kw = {"background_level": 235, "disk_level": 70, "background_line_peak": 20}
    elif scene == "uneven-light":
        kw = {"gradient": (0.35, -0.25)}  # 5x brighter in one corner than the opposite one
    elif scene == "noisy":
        kw = {"noise_sigma": 12}
    f, tr = _small(1.0, **kw)
    if scene == "jpeg":
        _ok, buf = cv2.imencode(".jpg", f, [cv2.IMWRITE_JPEG_QUALITY, 75])
        f = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
    m = measure_frame(f, ExtractOptions(GEO))
    assert m.ok, m.reason
    assert abs(m.fit.kappa_per_m - tr.kappa_per_m) <= _tol(tr.kappa_per_m)


def test_kappa_per_px_is_the_image_curvature():
    """kappa_per_px = kappa_per_m * px / tan(alpha) for small slopes, whatever um_per_px."""
    f, tr = _small(1.2, noise_sigma=1)
    m = measure_frame(f, ExtractOptions(GEO))
    m2 = measure_frame(f, ExtractOptions(Geometry.from_degrees(37.0, 30.0)))
    assert m.kappa_per_px == pytest.approx(m2.kappa_per_px, rel=1e-9)
    assert m.kappa_per_px == pytest.approx(tr.kappa_per_m * UM * 1e-6, rel=0.03)


def test_red_line_across_a_checkerboard_target():
    """The public structured-light case: a red line across a flat black-and-white
    checkerboard. In luminance the squares' edges compete with the line; in
    red-excess the board vanishes and the straight line measures straight."""
    K = np.array([[600.0, 0, 320], [0, 600.0, 240], [0, 0, 1]])
    board = S.render_checkerboard((9, 6), 25.0, K, np.zeros(5), [0.05, -0.08, 0.02],
                                  [-110, -70, 420], shape=(480, 640), supersample=2)
    img = np.dstack([board] * 3).astype(np.float64)
    rr, cc = np.mgrid[0:480, 0:640].astype(float)
    centre = 300.2 + 0.08 * (rr - 240)
    stripe = np.exp(-0.5 * ((cc - centre) / 1.8) ** 2)
    img[..., 2] += 120 * stripe
    img[..., 1] -= 15 * stripe
    img[..., 0] -= 15 * stripe
    img += np.random.default_rng(0).normal(0, 2, img.shape)
    img = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    _ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 90])
    img = cv2.imdecode(buf, cv2.IMREAD_COLOR)
    ex = to_grey(img, "red-excess")
    roi = Roi(200, 60, 220, 360)
    m = measure_frame(ex, ExtractOptions(GEO, no_disk=True, roi=roi))
    assert m.ok, m.reason
    assert m.orientation == "vertical"
    assert abs(m.kappa_per_px) * 360 ** 2 / 8 < 0.1  # straight: sagitta under 0.1 px
    assert m.fit.slope == pytest.approx(0.08, abs=0.005)


def test_rim_kernel_agrees_with_numpy_reference():
    from imaging._rim_kernels import rim_points, rim_points_numpy
    f, _ = _small(0.5, gradient=(0.3, 0.2))
    for img in (f, f.astype(np.uint16) * 16, f.astype(np.float32) / 255):
        for cx, cy in ((127.5, 127.5), (110.0, 140.0)):  # rays leaving the frame too
            a = rim_points(img, cx, cy, 90.0, 50, 64)
            b = rim_points_numpy(img, cx, cy, 90.0, 50, 64)
            np.testing.assert_array_equal(np.isnan(a[0]), np.isnan(b[0]))
            np.testing.assert_allclose(a[0], b[0], atol=1e-6, equal_nan=True)
            np.testing.assert_allclose(a[1], b[1], rtol=1e-6, atol=1e-6)


def test_disk_under_strong_uneven_light():
    """Otsu's global threshold is biased by an illumination gradient (one corner five
    times brighter than the opposite one); the rim refinement is not."""
    from imaging.disk import find_disk
    f, _tr = _small(1.0, gradient=(0.35, -0.25), disk_centre_px=(130.2, 125.6))
    raw = find_disk(f, refine=False)
    d = find_disk(f)
    # the threshold's dark region runs into the dim corner and off the frame; the
    # circle through its visible outline (not its centroid) is within a px or so
    assert raw.ok and math.hypot(raw.cx_px - 130.2, raw.cy_px - 125.6) < 2
    assert not d.cut_by_edge
    assert math.hypot(d.cx_px - 130.2, d.cy_px - 125.6) < 0.3
    assert d.r_px == pytest.approx(114, abs=0.3)


def test_red_excess_keeps_a_clipped_white_core():
    """An overexposed red line: its core clips white (R = G = B = 255), where
    R - (G+B)/2 would vanish and split the line in two; the clipped core counts
    as full scale, so the line centre stays right."""
    H, W = 200, 240
    rr, cc = np.mgrid[0:H, 0:W].astype(float)
    centre = 120.3 + 0.05 * (rr - H / 2)
    u = (cc - centre) / 2.0
    img = np.empty((H, W, 3))
    img[..., 2] = 150 + 400 * np.exp(-0.5 * u ** 2)  # red: clips over a wide core
    img[..., 1] = 140 + 250 * np.exp(-0.5 * (u / 0.7) ** 2)  # green and blue clip at the centre
    img[..., 0] = 140 + 250 * np.exp(-0.5 * (u / 0.7) ** 2)
    img = np.clip(np.rint(img + np.random.default_rng(1).normal(0, 2, img.shape)), 0, 255)
    img = img.astype(np.uint8)
    assert (img[100, 119:122] == 255).all()  # white core
    ex = to_grey(img, "red-excess")
    assert ex[100, 120] == 255  # not a dip
    # the naive excess has a hole where the core clipped: the line splits in two
    f = img.astype(float)
    naive = np.clip(np.rint(f[..., 2] - (f[..., 1] + f[..., 0]) / 2), 0, 255).astype(np.uint8)
    assert naive[100, 120] < 10 and naive[100, 117] > 60
    m = measure_frame(ex, ExtractOptions(GEO, no_disk=True, orientation="vertical"))
    assert m.ok, m.reason
    truth = 120.3 + 0.05 * (m.along_px - H / 2)
    assert np.abs(m.across_px - truth).max() < 0.3


def test_truncated_video_gives_a_row_per_frame(tmp_path):
    """A video cut short (the container still counts every frame): the frames that
    cannot be decoded are flagged rows, the others are measured, with or without a pool."""
    stack = [_small(ak, seed=i)[0] for i, ak in enumerate(np.linspace(-1, 1, 12))]
    S.write_video(tmp_path / "v.avi", stack, 50.0)
    data = (tmp_path / "v.avi").read_bytes()
    (tmp_path / "cut.avi").write_bytes(data[: int(len(data) * 0.6)])
    frames = open_frames(tmp_path / "cut.avi")
    assert len(frames) == 12
    for jobs in (1, 2):
        df = extract_kappa(frames, um_per_px=UM, laser_angle_deg=45, jobs=jobs, chunk=4)
        assert list(df["frame"]) == list(range(12))
        ok = df["ok"].to_numpy()
        assert ok[:5].all() and not ok[-3:].any()
        assert df.loc[~df["ok"], "reason"].str.startswith("unreadable frame").all()
        assert df.loc[~df["ok"], "kappa_per_m"].isna().all()


def test_circle_fit_kernel_agrees_with_numpy_reference_and_drops_outliers():
    from imaging._rim_kernels import circle_fit, circle_fit_numpy
    rng = np.random.default_rng(3)
    th = np.linspace(0, 2 * np.pi, 72, endpoint=False)
    r = 100.0 + rng.normal(0, 0.1, th.size)
    r[5:9] += 15.0  # rays that hit the laser line instead of the rim
    px, py = 40.0 + r * np.cos(th), -7.0 + r * np.sin(th)
    ok = np.ones(th.size, bool)
    ok[20] = False
    a = circle_fit(px, py, ok, 38.0, -5.0)
    b = circle_fit_numpy(px, py, ok, 38.0, -5.0)
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9)
    assert a[0] == pytest.approx(40.0, abs=0.05) and a[1] == pytest.approx(-7.0, abs=0.05)
    assert a[2] == pytest.approx(100.0, abs=0.05)
    assert math.isnan(circle_fit(px[:5], py[:5], ok[:5], 0.0, 0.0)[0])
