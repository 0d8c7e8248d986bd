"""Continuum limits of mesh series (sheetlab.continuum) on series of known limit and order."""

from __future__ import annotations

import numpy as np
import pytest

from sheetlab.continuum import continuum_limit

H = 1.0 / np.array([8.0, 12.0, 16.0, 20.0, 24.0])


@pytest.mark.parametrize("p", [0.5, 1.0, 2.0])
def test_exact_power_series_recovers_limit_and_order(p):
    y = 5.0 + 2.0 * H ** p
    res = continuum_limit(H, y)
    assert abs(res.value - 5.0) < 1e-9
    assert abs(res.order - p) < 0.011
    assert res.error < 1e-6                     # the data reject every other form
    assert res.h_min == pytest.approx(H.min()) and res.n_points == 5


@pytest.mark.parametrize("terms", [(2.0, 0.5, 3.0, 1.0), (1.0, 1.0, 1.0, 2.0),
                                   (2.0, 1.0, -6.0, 2.0), (2.0, 2.0, 1.0, 3.0)])
def test_two_term_series_is_inside_the_bar(terms):
    # y = y0 + a h^p + b h^q (monotone on these meshes): no single power fits exactly,
    # and the bar must still hold the limit
    a, p, b, q = terms
    y = 5.0 + a * H ** p + b * H ** q
    res = continuum_limit(H, y)
    lo, hi = res.interval
    assert lo <= 5.0 <= hi
    assert res.error < 3.0 * abs(y[-1] - 5.0)


def test_a_higher_order_series_beats_the_finest_mesh():
    y = 5.0 + 2.0 * H ** 2 + H ** 3
    res = continuum_limit(H, y)
    assert res.interval[0] <= 5.0 <= res.interval[1]
    assert res.error < 0.1 * abs(y[-1] - 5.0)


def test_two_points_give_the_spread_of_the_fixed_orders():
    y = 5.0 + 2.0 * H[-2:] ** 0.5
    res = continuum_limit(H[-2:], y)
    assert len(res.candidates) == 3
    assert res.interval[0] <= 5.0 <= res.interval[1]
    vals = list(res.candidates.values())
    assert res.error >= (max(vals) - min(vals)) / 2 - 1e-12


def test_noisy_series_coverage():
    rng = np.random.default_rng(2)
    hits, n = 0, 100
    for _ in range(n):
        p = rng.uniform(0.5, 2.0)
        sig = 0.01
        y = 3.0 + rng.uniform(0.5, 2.0) * H ** p + sig * rng.standard_normal(H.size)
        res = continuum_limit(H, y, y_err=np.full(H.size, sig))
        hits += res.interval[0] <= 3.0 <= res.interval[1]
    assert hits / n >= 0.85


def test_bad_input():
    with pytest.raises(ValueError):
        continuum_limit([0.1], [1.0])
    with pytest.raises(ValueError):
        continuum_limit([0.1, -0.2], [1.0, 2.0])
    with pytest.raises(ValueError):
        continuum_limit([0.1, 0.1, 0.2], [1.0, 2.0, 3.0])
    with pytest.raises(ValueError):
        continuum_limit([0.1, 0.2], [1.0, np.nan])
    with pytest.raises(ValueError):
        continuum_limit([0.1, 0.2], [1.0, 2.0], y_err=[0.1, -1.0])


def _runs():
    """A mesh series at eps/h 0.4, eps/h series on two meshes, h refined at fixed eps."""
    h, e = [], []
    for n in (8, 12, 16, 20, 24):
        h.append(1.0 / n), e.append(0.4 / n)
    for n in (12, 16):
        for r in (0.2, 0.8):
            h.append(1.0 / n), e.append(r / n)
    for n in (8, 16, 20):
        h.append(1.0 / n), e.append(0.4 / 12)
    return np.array(h), np.array(e)


@pytest.mark.parametrize("p, q", [(0.5, 1.0), (1.0, 2.0), (0.75, 1.5)])
def test_two_length_limit_separates_mesh_and_regularization(p, q):
    from sheetlab.continuum import continuum_limit_2d

    h, e = _runs()
    y = 0.03 + 0.4 * e ** p - 0.8 * h ** q
    res = continuum_limit_2d(h, e, y)
    assert res.interval[0] <= 0.03 <= res.interval[1]
    assert abs(res.value - 0.03) < 1e-3
    # the one-length extrapolation of the eps/h = 0.4 series alone mixes the two
    # errors; the two-length fit is at least as close
    one = continuum_limit(h[:5], y[:5])
    assert abs(res.value - 0.03) <= abs(one.value - 0.03) + 1e-9
    with pytest.raises(ValueError):
        continuum_limit_2d(h[:5], e[:5], y[:5])


def test_input_errors_reach_the_bar():
    # two equal values with errors 0.5: the limit is uncertain by at least the errors
    res = continuum_limit([0.1, 0.05], [1.0, 1.0], y_err=[0.5, 0.5])
    assert res.error >= 0.5
    h = np.array([0.125, 0.1, 0.0833, 0.0625, 0.05])
    res = continuum_limit(h, 2.0 + 3.0 * h, y_err=np.full(5, 0.5))
    assert res.error >= 0.5


@pytest.mark.parametrize("y", [
    5.0 + 2.0 * H ** 0.3,                          # an order below the bound
    5.0 + 2.0 * H ** 0.5 * np.log(1.0 / H),       # not a power law
    np.array([13.0, 18.9, 27.6, 41.3, 51.3]),     # steps that do not shrink like any order
])
def test_series_outside_the_asymptotic_range_are_flagged(y):
    res = continuum_limit(H, y)
    assert not res.asymptotic and res.note


def test_a_sign_change_is_flagged():
    res = continuum_limit(H, 5.0 + np.array([0.1, -0.05, 0.03, -0.01, 0.005]))
    assert not res.asymptotic and "sign" in res.note
    res = continuum_limit(H, 5.0 + 2.0 * H)
    assert res.asymptotic and res.note == ""
