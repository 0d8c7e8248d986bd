"""Growth-rate fits and Richardson extrapolation (sheetlab.growth) on synthetic ground truth."""

from __future__ import annotations

import numpy as np
import pytest

from sheetlab.growth import fit_growth_rate, richardson


def test_noise_free_exponential_is_recovered_exactly():
    t = np.linspace(0, 300, 1201)
    g = fit_growth_rate(t, 1e-12 * np.exp(0.047 * t))
    assert g.ok and g.sigma == pytest.approx(0.047, rel=1e-10)
    assert g.sigma_err < 1e-10
    assert g.decades == pytest.approx(0.047 * 300 / np.log(10), rel=1e-9)


def test_window_skips_round_off_transient_and_saturation():
    """A flat round-off floor before and a saturated plateau after the growth are
    excluded by a_min / a_max, so the slope is that of the growing part only."""
    t = np.linspace(0, 800, 3201)
    a = np.maximum(1e-15, 1e-16 * np.exp(0.05 * t))
    a = a / (1 + a / 0.08)                      # logistic saturation at 0.08
    g = fit_growth_rate(t, a, a_min=1e-13, a_max=3e-3)
    assert g.ok and g.sigma == pytest.approx(0.05, rel=2e-3)
    assert 1e-13 < a[np.searchsorted(t, g.t_start)] and g.t_stop < t[np.argmax(a > 3e-3)]
    # without the ceiling the saturated plateau biases the slope low, by more
    # than the fit's own error bar
    biased = fit_growth_rate(t, a, a_min=1e-13)
    assert biased.sigma < 0.05 - biased.sigma_err


def test_oscillating_noisy_growth_error_bar_covers_the_truth():
    """exp(sigma t) modulated by the flapping cycle and multiplicative noise: the
    fitted sigma is within 3 sigma_err of the truth in nearly every realisation, and
    the correlation-corrected error is several times the white-noise one."""
    sigma, period = 0.04, 14.1
    t = np.arange(40.0, 400.0, 0.25)
    rng = np.random.default_rng(3)
    z, ratios = [], []
    for _ in range(200):
        mod = 1 + 0.6 * np.sin(2 * np.pi * t / period + rng.uniform(0, 2 * np.pi))
        a = 1e-8 * np.exp(sigma * t) * mod * np.exp(0.3 * rng.standard_normal(t.size))
        g = fit_growth_rate(t, a)
        z.append((g.sigma - sigma) / g.sigma_err)
        r = np.log(a) - np.polyval(np.polyfit(t, np.log(a), 1), t)
        white = np.sqrt(r @ r / (t.size - 2) / ((t - t.mean()) ** 2).sum())
        ratios.append(g.sigma_err / white)
    z = np.abs(np.array(z))
    assert np.mean(z < 3) > 0.97
    assert np.median(ratios) > 2.0
    assert np.mean(z < 1) > 0.5        # not hugely inflated either


def test_decay_and_too_little_growth():
    t = np.linspace(0, 100, 401)
    g = fit_growth_rate(t, np.exp(-0.1 * t))
    assert g.ok and g.sigma == pytest.approx(-0.1)
    flat = fit_growth_rate(t, 1e-6 * np.exp(1e-4 * t))
    assert not flat.ok and "decades" in flat.reason and flat.sigma == pytest.approx(1e-4)
    few = fit_growth_rate(t, np.exp(t), a_max=5.0)
    assert not few.ok and "samples" in few.reason


def test_growth_rejects_bad_input():
    with pytest.raises(ValueError, match="shape"):
        fit_growth_rate(np.arange(5.0), np.ones(4))
    with pytest.raises(ValueError, match="increasing"):
        fit_growth_rate(np.array([0.0, 2.0, 1.0]), np.ones(3))


@pytest.mark.parametrize("p", [1.0, 2.0, 1.5])
def test_richardson_recovers_the_limit_and_the_order(p):
    h = 1.0 / np.array([8, 10, 12, 16, 20])
    y = 14.6 - 3.0 * h ** p
    ex = richardson(h, y)
    assert ex.t0 == pytest.approx(14.6, abs=0.02 if p != 1.5 else 0.05)
    assert ex.p == pytest.approx(p, abs=0.02)
    # the error bar includes the spread of the p = 1 and p = 2 models
    assert ex.t0_err >= max(abs(v - ex.t0) for v in ex.models.values()) - 1e-12
    assert abs(ex.t0 - 14.6) <= ex.t0_err + 1e-9


def test_richardson_with_errors_and_three_points():
    h = 1.0 / np.array([8, 12, 16])
    rng = np.random.default_rng(0)
    y = 14.6 - 2.0 * h ** 2 + 1e-3 * rng.standard_normal(3)
    ex = richardson(h, y, np.full(3, 1e-3))
    assert np.isnan(ex.p) and abs(ex.t0 - 14.6) < 3 * ex.t0_err + 5e-3
    with pytest.raises(ValueError):
        richardson([0.1, 0.2], [1.0, 2.0])


@pytest.mark.parametrize("y_err, match", [([1e-3, -1e-3, 1e-3], "y_err"),
                                          ([1e-3, np.nan, 1e-3], "y_err"),
                                          ([1e-3, 1e-3], "y_err")])
def test_richardson_refuses_bad_errors(y_err, match):
    h = 1.0 / np.array([8, 12, 16])
    with pytest.raises(ValueError, match=match):
        richardson(h, 14.6 - 2.0 * h ** 2, y_err)


def test_richardson_refuses_non_finite_values():
    with pytest.raises(ValueError, match="finite"):
        richardson(1.0 / np.array([8, 12, 16]), [14.0, np.inf, 14.5])


def test_richardson_all_zero_errors_are_no_errors():
    h = 1.0 / np.array([8, 12, 16, 20])
    y = 14.6 - 2.0 * h ** 2 + np.array([0.0, 2e-3, -2e-3, 1e-3])
    a, b = richardson(h, y), richardson(h, y, np.zeros(4))
    assert a.t0 == b.t0 and a.t0_err == b.t0_err


def test_richardson_zero_error_is_an_exact_point():
    # a zero error pins the fit through that point (it is not dropped)
    h = 1.0 / np.array([8, 12, 16, 20])
    y = 14.6 - 2.0 * h ** 2
    y_noisy = y + np.array([0.0, 2e-3, -2e-3, 1e-3])
    ex = richardson(h, y_noisy, [0.0, 1e-3, 1e-3, 1e-3])
    coef_at_h0 = ex.t0 + ex.c * h[0] ** ex.p if np.isfinite(ex.p) else None
    assert coef_at_h0 is not None and abs(coef_at_h0 - y_noisy[0]) < 1e-6


def test_richardson_joint_series_share_the_limit():
    """Series at different epsilon/h converge to one T0 from both sides: the joint fit
    (own c per series, common T0 and p) recovers T0 and p exactly."""
    h1 = 1.0 / np.array([8, 10, 12, 16])
    h = np.concatenate([h1, h1, h1])
    g = np.repeat([0.2, 0.4, 0.8], 4)
    c = np.select([g == 0.2, g == 0.4, g == 0.8], [6.0, -3.0, -9.0])
    y = 14.6 + c * h ** 1.2
    ex = richardson(h, y, groups=g)
    assert ex.t0 == pytest.approx(14.6, abs=1e-6) and ex.p == pytest.approx(1.2, abs=0.02)
    assert ex.c == pytest.approx(6.0, rel=1e-3)
    with pytest.raises(ValueError, match="groups"):
        richardson(h, y, groups=g[:-1])
