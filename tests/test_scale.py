"""The O(n log n) paths that let compare and the period estimators answer on long records
(a 10**6-row table) give what the direct O(n^2) ones give (issue 24)."""

from __future__ import annotations

import numpy as np
import pytest

from sheetlab import periods
from sheetlab.compare import _pearson_all, _pearson_at


@pytest.mark.parametrize("ne, ns, ke0, ks0", [(500, 400, 0, 30), (300, 700, 50, 0),
                                             (1000, 1000, 0, 0)])
def test_all_lags_by_fft_equal_the_lag_by_lag_correlation(ne, ns, ke0, ks0, rng):
    e = np.sin(np.arange(ne) * 0.1) + 0.1 * rng.standard_normal(ne) + 5.0
    s = np.sin(np.arange(ns) * 0.1 + 0.3) + 0.1 * rng.standard_normal(ns) - 2.0
    lags = np.arange(-ns, ne + 1)
    direct = np.array([_pearson_at(e, ke0, s, ks0, int(lag), 8) for lag in lags])
    fast = _pearson_all(e, ke0, s, ks0, lags, 8)
    assert np.array_equal(np.isfinite(direct), np.isfinite(fast))
    ok = np.isfinite(direct)
    np.testing.assert_allclose(fast[ok], direct[ok], rtol=0, atol=1e-12)


def test_lombscargle_long_record_path_finds_the_same_period(rng, monkeypatch):
    t = np.sort(rng.uniform(0.0, 400.0, 3000))
    y = np.sin(2 * np.pi * t / 7.3) + 0.3 * np.sin(4 * np.pi * t / 7.3) \
        + 0.05 * rng.standard_normal(t.size)
    direct = periods.period_lombscargle(t, y)
    monkeypatch.setattr(periods, "_LS_DIRECT_WORK", 0.0)
    fast = periods.period_lombscargle(t, y)
    assert direct.ok and fast.ok
    assert abs(fast.period - direct.period) < 1e-6 * direct.period
    assert abs(fast.period - 7.3) < 3 * fast.period_err + 1e-3


@pytest.mark.parametrize("n_harm", [1, 3, 5])
def test_blocked_harmonic_fit_equals_the_full_least_squares(n_harm, rng, monkeypatch):
    monkeypatch.setattr(periods, "_BLOCK", 257)      # several blocks and a short last one
    t = np.sort(rng.uniform(0.0, 50.0, 2000))
    y = np.cos(2 * np.pi * t / 3.1) + 0.1 * rng.standard_normal(t.size) + 0.01 * t
    a = periods._harmonic_design(t, 1 / 3.1, n_harm)
    coef, *_ = np.linalg.lstsq(a, y, rcond=None)
    ref = float(np.sum((y - a @ coef) ** 2))
    assert abs(periods._harmonic_rss(t, y, 1 / 3.1, n_harm) - ref) < 1e-9 * ref
    w = 2 * np.pi / 3.1 * (t - t[0])
    for k in range(1, n_harm + 1):   # the recurrence gives the harmonics themselves
        np.testing.assert_allclose(a[:, 2 * k], np.cos(k * w), atol=1e-11)
        np.testing.assert_allclose(a[:, 2 * k + 1], np.sin(k * w), atol=1e-11)
