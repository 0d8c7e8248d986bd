"""Sub-pixel line centres against synthetic ground truth (imaging.line)."""

import math

import numpy as np
import pytest

from imaging import line as L
from imaging import synthetic as S

PX_UM = 25.0
PX = PX_UM * 1e-6


def _straight_frames(offsets_px, *, peak, noise, rng, sigma=1.5, bits=8, shape=(160, 160)):
    """Vertical straight lines at sub-pixel offsets; returns (frames, true centre col)."""
    out = []
    for off in offsets_px:
        f, tr = S.render_frame(S.flat(0.0), shape=shape, um_per_px=PX_UM, disk_radius_px=75,
                               line_offset_m=off * PX, line_sigma_px=sigma, line_peak=peak,
                               noise_sigma=noise, rng=rng, background_line_peak=0.0,
                               bit_depth=bits)
        out.append((f, tr.across_px[0]))
    return out


def _errors(frames, method, sigma=1.5):
    errs = []
    for f, truth in frames:
        rows = np.arange(30, 130)
        lo = np.full(rows.size, 45)
        hi = np.full(rows.size, 115)
        pos, _ = L.row_line_points(f, 30, lo, hi, method=method, line_sigma_px=sigma)
        errs.append(pos - truth)
    return np.concatenate(errs)


OFFSETS = np.linspace(-0.5, 0.5, 10, endpoint=False) + 0.037


@pytest.mark.parametrize("method", ["centroid", "gaussian"])
def test_row_centre_rms_at_noise_5(method):
    """Issue: RMS error <= 0.05 px at noise sigma = 5 grey levels, Gaussian line sigma 1.5 px."""
    rng = np.random.default_rng(1)
    e = _errors(_straight_frames(OFFSETS, peak=200, noise=5.0, rng=rng), method)
    assert np.isfinite(e).all()
    assert math.sqrt(np.mean(e ** 2)) <= 0.05
    assert abs(e.mean()) <= 0.01


def test_row_centre_noise_free_is_nearly_exact():
    rng = np.random.default_rng(0)
    fr = _straight_frames(OFFSETS, peak=200, noise=0.0, rng=rng)
    assert np.max(np.abs(_errors(fr, "gaussian"))) < 0.005
    # the thresholded centroid has a small pixel-locking error, far inside the budget
    assert np.max(np.abs(_errors(fr, "centroid"))) < 0.03


@pytest.mark.parametrize("method", ["centroid", "gaussian"])
def test_clipped_core_unbiased(method):
    """Core clipped at full scale (peak 2x the headroom): bias <= 0.05 px."""
    rng = np.random.default_rng(2)
    fr = _straight_frames(OFFSETS, peak=470, noise=5.0, rng=rng)
    assert (fr[0][0] == 255).sum() > 0  # really clipped
    e = _errors(fr, method)
    assert np.isfinite(e).mean() > 0.95
    # bias per sub-pixel phase (averaged over rows), worst phase
    per_phase = e.reshape(len(OFFSETS), -1)
    assert np.max(np.abs(np.nanmean(per_phase, axis=1))) <= 0.05


def test_three_point_argmax_fit_is_biased_when_clipped():
    """Contrast: the 3-point parabola around the argmax is biased on a clipped core."""
    rng = np.random.default_rng(2)
    fr = _straight_frames(OFFSETS, peak=470, noise=0.0, rng=rng)
    e = _errors(fr, "parabola3").reshape(len(OFFSETS), -1)
    assert np.max(np.abs(np.nanmean(e, axis=1))) > 0.3
    # ... while on an unclipped line it is fine
    fr = _straight_frames(OFFSETS, peak=200, noise=0.0, rng=rng)
    assert np.max(np.abs(_errors(fr, "parabola3"))) < 0.05


def test_sixteen_bit_same_accuracy():
    rng = np.random.default_rng(3)
    fr = _straight_frames(OFFSETS[:5], peak=200, noise=5.0, rng=rng, bits=16)
    assert fr[0][0].dtype == np.uint16
    e = _errors(fr, "gaussian")
    assert math.sqrt(np.mean(e ** 2)) <= 0.05


@pytest.mark.parametrize("method", ["centroid", "gaussian", "parabola3"])
@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float32])
def test_kernel_matches_numpy_reference(method, dtype):
    rng = np.random.default_rng(4)
    fr = _straight_frames([0.3], peak=300, noise=6.0, rng=rng)[0][0]
    img = fr.astype(dtype) * (257 if dtype == np.uint16 else 1)
    rows = 40
    lo = rng.integers(20, 60, rows)
    hi = rng.integers(90, 150, rows)
    sat = L.saturation_level(img.dtype)
    k, bgw = L.line_window(1.5)
    thr = L.DEFAULT_THR[method]
    pos = np.empty(rows)
    amp = np.empty(rows)
    L._row_peaks(img, 50, lo.astype(np.int64), hi.astype(np.int64), k, bgw, sat,
                 L.METHODS[method], thr, pos, amp)
    pr, ar = L._row_peaks_numpy(img, 50, lo, hi, k, bgw, sat, L.METHODS[method], thr)
    np.testing.assert_allclose(pos, pr, rtol=0, atol=1e-9, equal_nan=True)
    np.testing.assert_allclose(amp, ar, rtol=1e-9, atol=1e-6)


def test_tracked_search_equals_full_search_on_a_curved_line():
    rng = np.random.default_rng(5)
    f, tr = S.render_frame(S.c_shape(1.2 / 11.4e-3), shape=(600, 600), um_per_px=PX_UM,
                           disk_radius_px=280, noise_sigma=5, rng=rng)
    rows = np.arange(40, 560)
    half = np.sqrt(np.maximum(270 ** 2 - (rows - 299.5) ** 2, 0))
    lo = np.ceil(299.5 - half).astype(np.int64)
    hi = (np.floor(299.5 + half) + 1).astype(np.int64)
    p_full, a_full = L.row_line_points(f, 40, lo, hi)
    p_tr, a_tr = L.row_line_points(f, 40, lo, hi, track=True, min_amp=20)
    np.testing.assert_array_equal(p_full, p_tr)
    np.testing.assert_array_equal(a_full, a_tr)
    ok = np.isfinite(p_full) & (a_full > 50)  # rows where the line is on the disk
    assert ok.mean() > 0.8
    assert np.sqrt(np.mean((p_full[ok] - tr.across_px[rows][ok]) ** 2)) < 0.06


def test_tracker_ignores_a_brighter_spot_elsewhere_on_the_row():
    rng = np.random.default_rng(6)
    f, tr = S.render_frame(S.flat(0.0), shape=(200, 200), um_per_px=PX_UM, disk_radius_px=95,
                           line_sigma_px=1.5, line_peak=150, noise_sigma=2, rng=rng,
                           background_line_peak=0)
    f = f.copy()
    f[120:124, 60:64] = 255  # a reflection, brighter than the line
    rows = np.arange(20, 180)
    lo = np.full(rows.size, 30)
    hi = np.full(rows.size, 170)
    p_full, _ = L.row_line_points(f, 20, lo, hi)
    p_tr, _ = L.row_line_points(f, 20, lo, hi, track=True, min_amp=20)
    hit = np.arange(120, 124) - 20
    assert np.all(np.abs(p_full[hit] - 61.5) < 2)  # the plain search jumps to the spot
    assert np.all(np.abs(p_tr[hit] - tr.across_px[0]) < 0.2)


def test_steger_straight_and_slanted_lines():
    rng = np.random.default_rng(7)
    # vertical line at a half-pixel position: every row keeps a point
    f, tr = S.render_frame(S.flat(0.0), shape=(120, 120), um_per_px=PX_UM, disk_radius_px=58,
                           line_offset_m=0.5 * PX, line_peak=200, noise_sigma=5, rng=rng,
                           background_line_peak=0)
    band = f[20:100, 40:80]
    r, c, _ = L.steger_line_points(band, sigma=1.5)
    assert r.size == 80
    e = c + 40 - tr.across_px[0]
    assert math.sqrt(np.mean(e ** 2)) < 0.05
    # slanted line: tilt dz/dy = t moves the line by y t / tan(alpha) across
    h = S.c_shape(0.0, tilt_y=0.5)
    f, tr = S.render_frame(h, shape=(160, 160), um_per_px=PX_UM, disk_radius_px=78,
                           line_peak=200, noise_sigma=5, rng=rng, background_line_peak=0)
    band = f[30:130, :]
    mask = np.zeros(band.shape, bool)
    mask[:, 20:140] = True
    r, c, _ = L.steger_line_points(band, sigma=1.5, mask=mask)
    assert r.size > 90
    truth = np.interp(r + 30, tr.along_px, tr.across_px)
    # error across the line = along-row error * cos(angle)
    e = (c - truth) / math.sqrt(1 + 0.5 ** 2)
    assert math.sqrt(np.mean(e ** 2)) < 0.05


def test_steger_on_clipped_core_needs_the_scale_of_the_clipped_width():
    """Steger on a clipped line: with sigma = the unclipped line's sigma the
    flat top gives a phase-dependent bias of ~0.07 px; with sigma from the
    clipped width (Steger's sigma >= w/sqrt(3) for a bar of half-width w ~ 4 px)
    the bias is within 0.05 px."""
    rng = np.random.default_rng(8)
    worst = {}
    for sig in (1.5, 3.0):
        errs = []
        for off in OFFSETS:
            f, tr = S.render_frame(S.flat(0.0), shape=(100, 100), um_per_px=PX_UM,
                                   disk_radius_px=48, line_offset_m=off * PX, line_peak=470,
                                   noise_sigma=0, rng=rng, background_line_peak=0)
            r, c, _ = L.steger_line_points(f[20:80, 30:70], sigma=sig)
            errs.append(np.mean(c + 30 - tr.across_px[0]))
        worst[sig] = np.max(np.abs(errs))
    assert worst[3.0] < 0.05
    assert worst[1.5] > worst[3.0]


def test_orientation_detection():
    for orient in ("vertical", "horizontal"):
        f, _ = S.render_frame(S.c_shape(0.5 / 11.4e-3, axis="y" if orient == "vertical" else "x"),
                              shape=(256, 256), um_per_px=100, disk_radius_px=114,
                              orientation=orient)
        m = np.zeros((64, 64), np.uint8)
        import cv2
        cv2.circle(m, (32, 32), 25, 1, -1)
        assert L.detect_orientation(f[::4, ::4], m) == orient
    dark = np.full((64, 64), 20, np.uint8)
    assert L.detect_orientation(dark) == ""


def test_validation_errors():
    img = np.zeros((10, 10), np.uint8)
    with pytest.raises(ValueError, match="method"):
        L.row_line_points(img, 0, np.zeros(2, int), np.full(2, 10), method="steger")
    with pytest.raises(ValueError, match="2-D"):
        L.row_line_points(np.zeros((2, 2, 2)), 0, np.zeros(1, int), np.ones(1, int))
    with pytest.raises(ValueError, match="outside"):
        L.row_line_points(img, 5, np.zeros(8, int), np.full(8, 10))
    with pytest.raises(ValueError, match="line_sigma_px"):
        L.line_window(0.0)
