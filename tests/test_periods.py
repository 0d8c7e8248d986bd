"""Period estimators against signals of known period; "not periodic" as a result.

The period is 15.1 (the paper's flapping period in strain units), sampled at
0.5 strain units over 8 periods, like a simulation saved every 0.5; the short
records span 4 periods (the bundled sample video), where the truth must also
lie within 3 reported standard errors, and the errors are checked for
calibration over many random draws.
"""

import re

import numpy as np
import pytest
from scipy.signal import sawtooth

from sheetlab.periods import METHODS, amplitude, estimate_period, period_fft, periodicity_problem

P = 15.1
ALL = METHODS + ("auto",)


def wave(kind, t):
    w = 2 * np.pi * t / P
    if kind == "sine":
        return np.sin(w + 0.3)
    if kind == "skewed":  # sin x + 0.5 sin 2x: one flat zero, asymmetric lobes
        return np.sin(w) + 0.5 * np.sin(2 * w)
    if kind == "sawtooth":  # asymmetric triangle wave: rise 80%, fall 20% of the cycle
        return sawtooth(w, 0.8)
    raise AssertionError(kind)


def samples(case, rng):
    t = np.arange(0.0, 8 * P, 0.5)
    if case == "dropped":  # 5% of the frames missing at random
        t = t[rng.random(t.size) > 0.05]
    elif case == "uneven":
        t = np.sort(rng.uniform(0.0, 8 * P, t.size))
    return t


@pytest.mark.parametrize("method", ALL)
@pytest.mark.parametrize("kind", ["sine", "skewed", "sawtooth"])
@pytest.mark.parametrize("case", ["clean", "noisy", "dropped", "uneven"])
def test_known_period_within_half_percent(method, kind, case):
    rng = np.random.default_rng(100 * len(kind) + len(case))  # a fixed seed per case
    t = samples(case, rng)
    y = wave(kind, t)
    if case != "clean":
        y = y + 0.05 * rng.standard_normal(t.size)  # 5% of the amplitude
    r = estimate_period(t, y, method)
    assert r.ok, r.reason
    assert r.period == pytest.approx(P, rel=5e-3)
    assert r.reason == ""
    assert 0 < r.period_err < 5e-3 * P
    assert r.n_cycles == pytest.approx((t[-1] - t[0]) / P, rel=5e-3)


def short_samples(case, rng, period=P, n=202):
    """4 periods, ``n`` samples: uniform, 5% dropped at random, or uneven."""
    t = np.arange(n) * (4 * period / n) + rng.uniform(0.0, 4 * period / n)
    if case == "dropped":
        t = t[rng.random(t.size) > 0.05]
    elif case == "uneven":
        t = np.sort(rng.uniform(0.0, 4 * period, n))
    return t


@pytest.mark.parametrize("method", ALL)
@pytest.mark.parametrize("kind", ["sine", "skewed", "sawtooth"])
@pytest.mark.parametrize("case", ["clean", "noisy", "dropped", "uneven"])
def test_four_cycles_within_half_percent_and_three_sigma(method, kind, case):
    rng = np.random.default_rng(1000 + 100 * len(kind) + len(case))
    t = short_samples(case, rng)
    y = wave(kind, t)
    if case != "clean":
        y = y + 0.05 * rng.standard_normal(t.size)
    r = estimate_period(t, y, method)
    assert r.ok, r.reason
    assert r.period == pytest.approx(P, rel=5e-3)
    assert 0 < r.period_err < 5e-3 * P
    assert abs(r.period - P) <= 3 * r.period_err


@pytest.mark.parametrize("noise", [0.0, 0.05])
@pytest.mark.parametrize("method", ALL)
def test_review_case_short_sine(method, noise):
    """The review's case: P = 5, 4 cycles, 200 samples. The windowed FFT peak
    (0.03% off) and the autocorrelation peaks (0.7% off) are biased on so short
    a record, and the clean zero crossings' scatter is ~1e-15; after the
    least-squares refinement and with the honest errors the truth is within 3 sigma."""
    rng = np.random.default_rng(5)
    t = np.linspace(0.0, 20.0, 200)
    y = np.sin(2 * np.pi * t / 5.0 + 0.3) + noise * rng.standard_normal(t.size)
    r = estimate_period(t, y, method)
    assert r.ok, r.reason
    # clean: least squares to the optimiser's precision; the straight-line
    # crossings carry the sine's curvature across the band (2e-5 here)
    clean_rtol = 1e-4 if method == "zero_crossings" else 1e-6
    assert r.period == pytest.approx(5.0, rel=clean_rtol if noise == 0 else 5e-3)
    assert abs(r.period - 5.0) <= 3 * r.period_err
    # an error at the optimiser's precision, not at the rounding of the arithmetic
    assert r.period_err >= 1e-8 * 5.0


def _draws(kind, case, n_draws):
    """Random 4-cycle records: period 4..16, 120..260 samples, random phase, 5% noise."""
    for d in range(n_draws):
        rng = np.random.default_rng([17, len(kind), len(case), d])
        period = rng.uniform(4.0, 16.0)
        t = short_samples(case, rng, period, int(rng.integers(120, 261)))
        w = 2 * np.pi * t / period + rng.uniform(0, 2 * np.pi)
        y = np.sin(w) if kind == "sine" else np.sin(w) + 0.5 * np.sin(2 * w)
        yield period, t, y + 0.05 * rng.standard_normal(t.size)


@pytest.mark.parametrize("method", METHODS)
def test_errors_are_calibrated_on_short_noisy_records(method):
    """|P - P_true| / err over 180 random 4-cycle records (sine and skewed wave;
    noisy, dropped, uneven): the least-squares estimators' errors are the
    Cramer-Rao-like white-noise errors, so about 68% of draws fall within 1 sigma
    and all but a few in 1000 within 3; the zero-crossing error also holds the
    crossings' own bias (its distance to the least-squares period), so it is
    conservative. Every draw is within 0.5% of the truth."""
    z, rel, err = [], [], []
    for kind in ("sine", "skewed"):
        for case in ("noisy", "dropped", "uneven"):
            for period, t, y in _draws(kind, case, 30):
                r = estimate_period(t, y, method)
                assert r.ok, r.reason
                z.append(abs(r.period - period) / r.period_err)
                rel.append(abs(r.period / period - 1))
                err.append(r.period_err / period)
    z = np.asarray(z)
    assert np.max(rel) < 5e-3
    assert np.mean(z <= 3) >= 0.97
    assert np.median(err) < 2e-3  # useful, not inflated: 0.07% (LSQ) / 0.16% (crossings)
    if method == "zero_crossings":
        assert np.mean(z <= 1) >= 0.68
    else:  # calibrated: 68% within 1 sigma (a binomial 180 draws: +-0.035)
        assert 0.55 <= np.mean(z <= 1) <= 0.82
        assert np.median(z) == pytest.approx(0.674, abs=0.15)


@pytest.mark.parametrize("method", ALL)
def test_nan_samples_are_gaps(method):
    rng = np.random.default_rng(7)
    t = np.arange(0.0, 8 * P, 0.5)
    y = wave("sine", t)
    y[rng.random(t.size) < 0.05] = np.nan
    r = estimate_period(t, y, method)
    assert r.ok and r.period == pytest.approx(P, rel=5e-3)


T = np.arange(0.0, 8 * P, 0.5)
NOT_PERIODIC = {
    "decaying": (np.exp(-T / 40) * np.sin(2 * np.pi * T / P), "decays"),
    "growing": (np.exp(T / 60) * np.sin(2 * np.pi * T / P), "grows"),
    "drifting": (np.sin(2 * np.pi * T / P) + 0.02 * T, "drift|crossings"),
    # flapping that stops half way (the disk reorients and leaves the plane)
    "stops": (np.where(T < 4 * P, np.sin(2 * np.pi * T / P), 0.0), "decays|crossing"),
    "flat": (np.full(T.size, 0.3), "flat"),
    "too_few_cycles": (np.sin(2 * np.pi * T / (4 * P)), "too few|crossings|cycles"),
    # any reason will do for noise: which check trips first depends on the draw
    "white_noise": (np.random.default_rng(3).standard_normal(T.size), "."),
}


@pytest.mark.parametrize("method", ALL)
@pytest.mark.parametrize("name", sorted(NOT_PERIODIC))
def test_not_periodic_is_a_reason(method, name):
    y, pattern = NOT_PERIODIC[name]
    r = estimate_period(T, y, method)
    assert not r.ok
    assert np.isnan(r.period) and np.isnan(r.period_err)
    assert r.reason
    assert re.search(pattern, r.reason), r.reason


def test_mild_noise_is_not_a_trend():
    # a 3% amplitude modulation at random is below the 20% trend threshold
    rng = np.random.default_rng(11)
    y = (1 + 0.03 * rng.standard_normal(T.size)) * np.sin(2 * np.pi * T / P)
    assert periodicity_problem(T, y, P) == ""
    assert "decays" in periodicity_problem(T, np.exp(-T / 200) * np.sin(2 * np.pi * T / P), P)


def test_auto_prefers_fundamental_over_strong_harmonic():
    # harmonic twice as strong as the fundamental: the FFT peak is at P/2
    y = 0.5 * np.sin(2 * np.pi * T / P) + np.sin(4 * np.pi * T / P + 0.4)
    assert period_fft(T, y).period == pytest.approx(P / 2, rel=5e-3)
    r = estimate_period(T, y)
    assert r.ok and r.period == pytest.approx(P, rel=5e-3)


def test_amplitude_of_a_sine():
    t = np.linspace(0, 10 * P, 20001)
    y = 0.8 * np.sin(2 * np.pi * t / P)
    a = amplitude(y)
    assert a.max_abs == pytest.approx(0.8, rel=1e-6)
    assert a.peak_to_peak == pytest.approx(1.6, rel=1e-6)
    assert a.rms == pytest.approx(0.8 / np.sqrt(2), rel=1e-3)
    assert a.n == t.size
    assert amplitude([np.nan, -2.0, 1.0]).max_abs == 2.0


def test_boundary_errors():
    with pytest.raises(ValueError, match="equal length"):
        estimate_period([1, 2, 3], [1, 2])
    with pytest.raises(ValueError, match="repeated"):
        estimate_period([0, 1, 1, 2, 3, 4, 5, 6, 7], np.arange(9.0))
    with pytest.raises(ValueError, match="unknown period method"):
        estimate_period(T, np.sin(T), "magic")
    with pytest.raises(ValueError, match="finite sample"):
        amplitude([np.nan])
    assert estimate_period([0, 1, 2], [0, 1, 0]).reason.startswith("too few samples")
