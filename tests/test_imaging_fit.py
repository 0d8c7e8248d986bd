"""Robust parabola fit of laser-line points (imaging.fit) and the geometry helpers."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from imaging import fit as F
from imaging import geometry as G
from imaging import synthetic as S

A = 11.4e-3
TA = 1.0  # tan 45 deg


def _line(kappa, *, tan_alpha=TA, tilt=0.0, z0=0.0, n=800, noise_m=0.0, rng=None):
    """Points of the intersection of z = z0 + tilt*y + kappa y^2/2 with the sheet."""
    y = np.linspace(-0.9 * A, 0.9 * A, n)
    z = z0 + tilt * y + 0.5 * kappa * y * y
    x = z / tan_alpha
    if noise_m:
        x = x + rng.normal(0, noise_m, n)
    return y, x


@pytest.mark.parametrize("method", ["irls", "ransac"])
@pytest.mark.parametrize("ak", [0.0, 0.7, -1.5])
def test_exact_parabola_recovered(method, ak):
    y, x = _line(ak / A, tan_alpha=0.8, z0=2e-4)
    f = F.fit_laser_line(y, x, tan_alpha=0.8, method=method)
    assert f.ok and f.reason == ""
    assert f.kappa_per_m == pytest.approx(ak / A, abs=1e-9 / A)
    assert f.height_m == pytest.approx(2e-4, abs=1e-12)
    assert f.n_points == f.n_total == y.size
    assert f.rms_m < 1e-12


def test_slope_enters_through_the_curvature_formula():
    """z = t y + k y^2/2: curvature at y = 0 is k / (1 + t^2)^(3/2), slope t."""
    k, t = 0.9 / A, 0.6
    y, x = _line(k, tan_alpha=1.7, tilt=t)
    f = F.fit_laser_line(y, x, tan_alpha=1.7)
    assert f.kappa_per_m == pytest.approx(k / (1 + t * t) ** 1.5, rel=1e-10)
    assert f.slope == pytest.approx(t, rel=1e-10)
    # off-centre evaluation: slope at y0 is t + k y0, curvature k/(1+slope^2)^1.5
    y0 = 3e-3
    f2 = F.fit_laser_line(y, x, tan_alpha=1.7, centre_along_m=y0)
    s = t + k * y0
    assert f2.kappa_per_m == pytest.approx(k / (1 + s * s) ** 1.5, rel=1e-10)
    assert f2.height_m == pytest.approx(t * y0 + 0.5 * k * y0 ** 2, rel=1e-10)


def test_sign_convention_and_flip():
    y, x = _line(1.0 / A)  # rim above centre: concave up
    assert F.fit_laser_line(y, x, tan_alpha=TA).kappa_per_m > 0
    f = F.fit_laser_line(y, x, tan_alpha=TA, sign=-1)
    assert f.kappa_per_m == pytest.approx(-1.0 / A)


def test_reference_sets_height_zero():
    y, x = _line(0.5 / A, z0=1e-3)
    f = F.fit_laser_line(y, x, tan_alpha=TA, reference_across_m=1e-3 / TA)
    assert f.height_m == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("method", ["irls", "ransac"])
def test_gross_outliers_rejected(method):
    """~20 % of the points, on one part of the line, are reflections: the robust fits
    recover kappa to the noise level; plain least squares does not."""
    rng = np.random.default_rng(0)
    px = 25e-6
    y, x = _line(0.8 / A, noise_m=0.03 * px, rng=rng)
    bad = (rng.random(y.size) < 0.7) & (y > 0.3 * A) & (y < 0.8 * A)  # a reflection patch
    x_bad = x.copy()
    x_bad[bad] += rng.uniform(5, 40, bad.sum()) * px
    f = F.fit_laser_line(y, x_bad, tan_alpha=TA, method=method, rng=np.random.default_rng(1))
    assert f.ok
    assert abs(f.kappa_per_m - 0.8 / A) < 5 * f.kappa_err_per_m + 1e-4 / A
    assert f.n_points == pytest.approx((~bad).sum(), abs=5)
    ls = np.polyfit(y, x_bad, 2)[0] * 2 * TA
    assert abs(ls - 0.8 / A) > 0.015 / A
    assert abs(f.kappa_per_m - 0.8 / A) < 0.001 / A


def test_standard_error_matches_scatter():
    """kappa_err and height_err agree with the Monte-Carlo scatter (within 15 %)."""
    rng = np.random.default_rng(2)
    px = 25e-6
    ks, hs, ke, he = [], [], [], []
    for _ in range(300):
        y, x = _line(0.5 / A, noise_m=0.05 * px, rng=rng, n=400)
        f = F.fit_laser_line(y, x, tan_alpha=TA)
        ks.append(f.kappa_per_m)
        hs.append(f.height_m)
        ke.append(f.kappa_err_per_m)
        he.append(f.height_err_m)
    assert np.std(ks) == pytest.approx(np.mean(ke), rel=0.15)
    assert np.std(hs) == pytest.approx(np.mean(he), rel=0.15)
    assert abs(np.mean(ks) - 0.5 / A) < 4 * np.std(ks) / math.sqrt(300)


def test_irls_kernel_matches_numpy_reference():
    rng = np.random.default_rng(3)
    u = np.sort(rng.uniform(-1, 1, 300))
    y = 0.3 - 0.2 * u + 0.7 * u * u + rng.normal(0, 0.01, u.size)
    y[::7] += rng.uniform(0.2, 1.0, y[::7].size)
    w = np.empty_like(u)
    b0, b1, b2, sc = F._irls_parabola(u, y, 3, 30, 1e-12, w)
    b, sc_ref, w_ref = F._irls_parabola_numpy(u, y, 3, 30, 1e-12)
    np.testing.assert_allclose([b0, b1, b2], b, rtol=1e-9, atol=1e-12)
    assert sc == pytest.approx(sc_ref, rel=1e-9)
    np.testing.assert_allclose(w, w_ref, atol=1e-9)


def test_failures_are_explicit():
    y, x = _line(0.5 / A)
    f = F.fit_laser_line(y[:5], x[:5], tan_alpha=TA)
    assert not f.ok and "too few" in f.reason and math.isnan(f.kappa_per_m)
    f = F.fit_laser_line(y[y > 0], x[y > 0], tan_alpha=TA)
    assert not f.ok and "both sides" in f.reason
    f = F.fit_laser_line(np.zeros(50), np.arange(50.0), tan_alpha=TA, require_bracket=False)
    assert not f.ok
    nan = np.full(40, np.nan)
    f = F.fit_laser_line(nan, nan, tan_alpha=TA)
    assert not f.ok and f.n_total == 0


def test_validation():
    y, x = _line(0.0)
    with pytest.raises(ValueError, match="tan_alpha"):
        F.fit_laser_line(y, x, tan_alpha=0.0)
    with pytest.raises(ValueError, match="sign"):
        F.fit_laser_line(y, x, tan_alpha=1.0, sign=2)
    with pytest.raises(ValueError, match="method"):
        F.fit_laser_line(y, x, tan_alpha=1.0, method="lsq")
    with pytest.raises(ValueError, match="length"):
        F.fit_laser_line(y, x[:-1], tan_alpha=1.0)


# ------------------------------------------------------------------ synthetic ground truth
def test_true_kappa_of_analytic_surfaces():
    ta = math.tan(math.radians(40))
    k, z0, s = S.true_kappa(S.c_shape(1.2 / A, z0_m=1e-4), tan_alpha=ta)
    assert k == pytest.approx(1.2 / A, rel=1e-8) and z0 == pytest.approx(1e-4) and abs(s) < 1e-8
    k, _, s = S.true_kappa(S.c_shape(1.0 / A, tilt_y=0.5), tan_alpha=ta)
    assert s == pytest.approx(0.5, rel=1e-8)
    assert k == pytest.approx((1.0 / A) / 1.25 ** 1.5, rel=1e-6)
    # horizontal line: curvature along x
    k, _, _ = S.true_kappa(S.c_shape(-0.8 / A, axis="x"), tan_alpha=ta, orientation="horizontal")
    assert k == pytest.approx(-0.8 / A, rel=1e-8)


def test_line_truth_solves_the_implicit_intersection():
    """On a saddle the line's across position enters the height: check c = c0 + h(c, y)/tan."""
    ta = 1.3
    h = S.saddle(1.0 / A, -0.4 / A, z0_m=3e-4)
    y = np.linspace(-A, A, 101)
    c = S.line_truth(h, y, tan_alpha=ta, across0_m=1e-3)
    np.testing.assert_allclose(c, 1e-3 + h(c, y) / ta, atol=1e-14)


def test_calibration_recovers_tan_alpha_from_a_flat_target():
    """A flat plate at known heights, with a sheet refracted to 41.3 deg in the fluid."""
    rng = np.random.default_rng(4)
    alpha = 41.3
    heights = np.array([-1.0, -0.5, 0.0, 0.5, 1.0, 1.5]) * 1e-3
    frames = []
    for z in heights:
        f, _ = S.render_frame(S.flat(z), shape=(200, 240), um_per_px=25,
                              disk_mask=lambda X, Y: np.ones(X.shape, bool),
                              laser_angle_deg=alpha, line_offset_m=-0.5e-3, line_peak=180,
                              noise_sigma=5, rng=rng)
        frames.append(f)
    cal = G.calibrate_from_frames(frames, heights, um_per_px=25)
    assert cal.tan_alpha == pytest.approx(math.tan(math.radians(alpha)), rel=2e-3)
    assert cal.alpha_deg == pytest.approx(alpha, abs=0.1)
    assert cal.tan_alpha_err < 2e-3
    # across0: the line position at z = 0 (frame centre col 119.5 - 20 px), in metres
    assert cal.across0_m == pytest.approx((119.5 - 20) * 25e-6, abs=0.05 * 25e-6)


def test_calibration_validation():
    with pytest.raises(ValueError, match="two different"):
        G.calibrate_tan_alpha([1.0, 2.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="sign"):
        G.calibrate_tan_alpha([1.0, 0.0], [0.0, 1.0])  # moves the wrong way for sign +1


def test_undistort_points_inverts_the_opencv_model():
    import cv2
    K = np.array([[900.0, 0, 512], [0, 905.0, 500], [0, 0, 1]])
    D = np.array([-0.12, 0.05, 1e-3, -5e-4, 0.0])
    rng = np.random.default_rng(5)
    und = rng.uniform(100, 900, (50, 2))
    # distort: normalised coordinates -> projectPoints with the distortion model
    norm = (und - K[:2, 2]) / np.diag(K)[:2]
    obj = np.concatenate([norm, np.ones((50, 1))], axis=1)
    dist, _ = cv2.projectPoints(obj, np.zeros(3), np.zeros(3), K, D)
    dist = dist.reshape(-1, 2)
    c, r = G.undistort_points(dist[:, 0], dist[:, 1], K, D)
    np.testing.assert_allclose(np.stack([c, r], 1), und, atol=1e-3)


def test_geometry_validation():
    with pytest.raises(ValueError, match="laser angle"):
        G.Geometry.from_degrees(25, 95)
    with pytest.raises(ValueError, match="um_per_px"):
        G.Geometry(0.0, 1.0)
    with pytest.raises(ValueError, match="both"):
        G.Geometry(25.0, 1.0, camera_matrix=np.eye(3))
    g = G.Geometry.from_degrees(25, 45, flip_sign=True)
    assert g.sign == -1 and g.tan_alpha == pytest.approx(1.0) and g.px_m == pytest.approx(25e-6)



@settings(max_examples=40, deadline=None)
@given(c0=st.floats(-5e-3, 5e-3), c1=st.floats(-1.0, 1.0), ak=st.floats(-1.5, 1.5),
       ta=st.floats(0.3, 3.0), yc=st.floats(-3e-3, 3e-3), sign=st.sampled_from([1, -1]))
def test_any_exact_parabola_is_recovered(c0, c1, ak, ta, yc, sign):
    """Property: for points exactly on across = c0 + c1 s + c2 s^2 the fit returns
    those coefficients and the closed-form kappa, height and slope."""
    c2 = ak / A / (2 * ta)
    y = np.linspace(-A, A, 300) + yc
    s = y - yc
    x = c0 + c1 * s + c2 * s * s
    f = F.fit_laser_line(y, x, tan_alpha=ta, centre_along_m=yc, sign=sign)
    assert f.ok
    np.testing.assert_allclose(f.coeffs, (c0, c1, c2), rtol=1e-7, atol=1e-10)
    T = ta * c1
    assert f.kappa_per_m == pytest.approx(sign * 2 * c2 * ta / (1 + T * T) ** 1.5,
                                          rel=1e-6, abs=1e-8 / A)
    assert f.height_m == pytest.approx(sign * ta * c0, rel=1e-7, abs=1e-12)
    assert f.slope == pytest.approx(sign * T, rel=1e-7, abs=1e-10)
