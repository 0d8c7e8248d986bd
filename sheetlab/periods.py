"""Period and amplitude of an oscillating signal such as a(kappa)(gamma_dot t).

Four estimators, each returning a frozen :class:`PeriodEstimate`:

- :func:`period_zero_crossings`: upward crossings of the mean-removed signal
  with hysteresis, each located by a local straight-line fit; the period is the
  slope of crossing time against cycle index (any sampling, gaps allowed).
- :func:`period_fft`: Hann-windowed, zero-padded FFT peak refined by a parabola
  on the log-magnitude (uniform samples; small gaps are linearly interpolated).
- :func:`period_autocorrelation`: peaks of the unbiased autocorrelation,
  each refined by a parabola; the period is the slope of peak lag against
  peak number.
- :func:`period_lombscargle`: Lomb-Scargle periodogram peak
  (:func:`scipy.signal.lombscargle`), for gappy or unevenly sampled data.

"Not periodic" is a result, not a number: every estimator answers
``ok=False`` with a ``reason`` for a flat signal, fewer than ``MIN_CYCLES``
cycles, or a cycle-by-cycle amplitude or mean that changes by more than
``MAX_TREND`` (a fraction of the mean cycle amplitude) over the record
(decay, growth, drift, or a disk that reoriented and stopped flapping).

Cost, for n samples: the FFT and autocorrelation estimators are O(n log n);
zero crossings O(n); Lomb-Scargle O(n x frequencies) on short records and,
past :data:`_LS_DIRECT_WORK`, O(n log n) (its coarse peak from an FFT of the
record interpolated onto an even grid, refined on the raw samples); the
least-squares refinement and the periodicity checks are O(n) per evaluation
(a few dozen evaluations) plus an O(n log n) sort.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.signal import lombscargle

__all__ = [
    "PeriodEstimate", "Amplitude", "amplitude", "estimate_period", "period_zero_crossings",
    "period_fft", "period_autocorrelation", "period_lombscargle", "periodicity_problem",
    "METHODS", "MIN_CYCLES", "MAX_TREND", "MIN_EXPLAINED",
]

#: Fewer cycles than this in the record: "not periodic (too few cycles)".
MIN_CYCLES = 2.5
#: Largest change of the cycle amplitude or mean over the record, as a fraction
#: of the mean cycle amplitude, still counted as periodic.
MAX_TREND = 0.2
#: Smallest fraction of the variance a periodic model (fundamental and up to 5
#: harmonics plus a linear trend) must explain for the signal to count as periodic.
MIN_EXPLAINED = 0.5
#: Hysteresis of the zero-crossing detector, in units of the signal's std.
_HYSTERESIS = 0.25

METHODS = ("zero_crossings", "fft", "autocorrelation", "lombscargle")


@dataclass(frozen=True)
class PeriodEstimate:
    """A period, or the reason there is none.

    Attributes
    ----------
    ok : bool
        True when the signal is periodic and its period was found.
    period : float
        Period in the units of ``t`` (NaN when not ok).
    period_err : float
        One-sigma uncertainty of ``period`` (NaN when not ok).
    method : str
        The estimator that produced it.
    n_cycles : float
        Record length over period (NaN when unknown).
    reason : str
        Empty when ok; otherwise why the signal is not periodic.
    """

    ok: bool
    period: float
    period_err: float
    method: str
    n_cycles: float
    reason: str = ""

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Amplitude:
    """Amplitude measures of a signal: max |y|, peak-to-peak, RMS (about zero), samples."""

    max_abs: float
    peak_to_peak: float
    rms: float
    n: int

    def as_dict(self) -> dict:
        return asdict(self)


def amplitude(y) -> Amplitude:
    """Max ``|y|``, ``max(y) - min(y)`` and ``sqrt(mean(y**2))`` of the finite samples of *y*."""
    y = np.asarray(y, dtype=np.float64).ravel()
    y = y[np.isfinite(y)]
    if y.size == 0:
        raise ValueError("amplitude needs at least one finite sample")
    return Amplitude(max_abs=float(np.max(np.abs(y))), peak_to_peak=float(np.ptp(y)),
                     rms=float(np.sqrt(np.mean(y * y))), n=int(y.size))


# --------------------------------------------------------------------------- helpers

def _prepare(t, y) -> tuple[np.ndarray, np.ndarray]:
    """Validate, drop non-finite samples, sort by time, reject duplicate times."""
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if t.ndim != 1 or y.ndim != 1 or t.shape != y.shape:
        raise ValueError(f"t and y must be 1-D of equal length, got {t.shape} and {y.shape}")
    keep = np.isfinite(t) & np.isfinite(y)
    t, y = t[keep], y[keep]
    order = np.argsort(t, kind="stable")
    t, y = t[order], y[order]
    if t.size >= 2 and np.any(np.diff(t) <= 0):
        raise ValueError("t has repeated values")
    return t, y


def _fail(method: str, reason: str, n_cycles: float = np.nan) -> PeriodEstimate:
    return PeriodEstimate(ok=False, period=np.nan, period_err=np.nan, method=method,
                          n_cycles=float(n_cycles), reason=reason)


def _flat_reason(t: np.ndarray, y: np.ndarray) -> str:
    if t.size < 8:
        return f"too few samples ({t.size} < 8)"
    scale = max(float(np.max(np.abs(y))), np.finfo(float).tiny)
    if float(np.std(y)) <= 1e-9 * scale or float(np.std(y)) == 0.0:
        return "flat signal"
    return ""


def _is_uniform(t: np.ndarray, rtol: float = 1e-6) -> bool:
    d = np.diff(t)
    return bool(np.all(np.abs(d - d.mean()) <= rtol * d.mean()))


def _uniform(t: np.ndarray, y: np.ndarray) -> tuple[float, np.ndarray]:
    """Samples on a uniform grid at the median spacing (linear interpolation over gaps)."""
    if _is_uniform(t):
        return float(np.mean(np.diff(t))), y
    dt = float(np.median(np.diff(t)))
    n = int(np.floor((t[-1] - t[0]) / dt)) + 1
    return dt, np.interp(t[0] + dt * np.arange(n), t, y)


def _detrend(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    return y - np.polyval(np.polyfit(t - t[0], y, 1), t - t[0])


def _n_harmonics(t: np.ndarray, period: float) -> int:
    """Harmonics in the periodic model: up to 5, fewer when a cycle has few samples."""
    per_cycle = t.size * period / max(t[-1] - t[0], np.finfo(float).tiny)
    return int(np.clip(np.floor(per_cycle / 2.0) - 1, 1, 5))


def _harmonic_design(t: np.ndarray, f: float, n_harm: int) -> np.ndarray:
    """(n, 2 + 2 n_harm) columns: 1, the scaled time, cos(k w), sin(k w) for k = 1..n_harm."""
    n = t.size
    a = np.empty((n, 2 + 2 * n_harm))
    _fill_design(a, t - t[0], f, max(t[-1] - t[0], np.finfo(float).tiny), n_harm)
    return a


def _fill_design(a: np.ndarray, tau: np.ndarray, f: float, span: float, n_harm: int) -> None:
    """Write the design columns of times ``tau`` (from the record's start) into ``a``;
    the harmonics by the angle-addition recurrence from cos w, sin w (two trig calls)."""
    w = 2.0 * np.pi * f * tau
    a[:, 0] = 1.0
    np.divide(tau, span, out=a[:, 1])
    c1, s1 = np.cos(w), np.sin(w)
    a[:, 2], a[:, 3] = c1, s1
    for k in range(2, n_harm + 1):
        ck, sk = a[:, 2 * k - 2], a[:, 2 * k - 1]
        np.subtract(ck * c1, sk * s1, out=a[:, 2 * k])
        np.add(sk * c1, ck * s1, out=a[:, 2 * k + 1])


#: Samples per block of :func:`_harmonic_rss` (bounds its memory on long records).
_BLOCK = 1 << 16


def _harmonic_rss(t: np.ndarray, y: np.ndarray, f: float, n_harm: int) -> float:
    """Residual sum of squares of the best periodic model (K harmonics + linear trend).

    O(n) time and O(block) memory: the normal equations of the few columns are
    summed block by block and solved by least squares (rank-deficient when a
    harmonic aliases); the residual is then formed from the samples, block by
    block, so a near-exact fit keeps its precision.
    """
    p = 2 + 2 * n_harm
    span = max(t[-1] - t[0], np.finfo(float).tiny)
    tau = t - t[0]
    g = np.zeros((p, p))
    b = np.zeros(p)
    buf = np.empty((min(_BLOCK, t.size), p))
    for i in range(0, t.size, _BLOCK):
        a = buf[: min(_BLOCK, t.size - i)]
        _fill_design(a, tau[i:i + _BLOCK], f, span, n_harm)
        g += a.T @ a
        b += a.T @ y[i:i + _BLOCK]
    coef, *_ = np.linalg.lstsq(g, b, rcond=None)
    rss = 0.0
    for i in range(0, t.size, _BLOCK):
        a = buf[: min(_BLOCK, t.size - i)]
        _fill_design(a, tau[i:i + _BLOCK], f, span, n_harm)
        res = y[i:i + _BLOCK] - a @ coef
        rss += float(res @ res)
    return rss


def _harmonic_refine(t: np.ndarray, y: np.ndarray, f0: float) -> float:
    """Frequency minimising the periodic model's residual, within a quarter
    of the record's resolution ``1/T`` of *f0* (nonlinear least squares)."""
    from scipy.optimize import minimize_scalar

    span = t[-1] - t[0]
    n_harm = _n_harmonics(t, 1.0 / f0)
    half = 0.25 / span
    res = minimize_scalar(lambda f: _harmonic_rss(t, y, f, n_harm),
                          bounds=(f0 - half, f0 + half), method="bounded",
                          options={"xatol": 1e-9 / span})
    return float(res.x) if res.success else f0


#: Relative precision of a refined period: the bounded Brent search of
#: :func:`_harmonic_refine` stops within ``sqrt(eps) |f|`` (plus ``xatol``).
_REFINE_RTOL = 4.0 * np.sqrt(np.finfo(float).eps)


def _stat_err(t: np.ndarray, y: np.ndarray, period: float) -> float:
    """One-sigma error of *period* from the curvature of the periodic model's
    residual: ``var(f) = 2 s^2 / RSS''(f)``, ``s^2 = RSS / (n - p)``
    (the least-squares, Cramer-Rao-like error for white noise)."""
    f = 1.0 / period
    n_harm = _n_harmonics(t, period)
    h = 1e-3 / (t[-1] - t[0])
    r0 = _harmonic_rss(t, y, f, n_harm)
    curv = (_harmonic_rss(t, y, f + h, n_harm) - 2.0 * r0
            + _harmonic_rss(t, y, f - h, n_harm)) / h ** 2
    dof = t.size - (2 * n_harm + 2)
    if curv <= 0 or dof <= 0:
        return np.inf
    sigma_f = np.sqrt(2.0 * (r0 / dof) / curv)
    return float(sigma_f * period ** 2)


def _period_err(t: np.ndarray, y: np.ndarray, period: float) -> float:
    """One-sigma error of a least-squares refined *period*: the statistical
    error (:func:`_stat_err`) combined with the refinement's precision
    (``_REFINE_RTOL * period``), so that a noise-free signal does not claim
    an error below what the search resolved."""
    return float(np.hypot(_stat_err(t, y, period), _REFINE_RTOL * period))


def _refined(t: np.ndarray, y: np.ndarray, period: float) -> tuple[float, float]:
    """*period* refined by least squares on the periodic model, and its error.

    The refined period is the periodic model's best fit near *period*; the
    error is :func:`_period_err` at it, plus the distance to *period* when
    the search ended at its bound (a start too far off to trust the fit)."""
    span = t[-1] - t[0]
    f0 = 1.0 / period
    f = _harmonic_refine(t, y, f0)
    p_ref = 1.0 / f
    err = _period_err(t, y, p_ref)
    if abs(f - f0) > 0.24 / span:  # stopped at the edge of the search window
        err = float(np.hypot(err, p_ref - period))
    return p_ref, err


def _explained(t: np.ndarray, y: np.ndarray, period: float) -> float:
    """Fraction of the variance of *y* that the periodic model at *period* explains."""
    rss = _harmonic_rss(t, y, 1.0 / period, _n_harmonics(t, period))
    tss = float(np.sum((y - y.mean()) ** 2))
    return 1.0 - rss / tss if tss > 0 else 0.0


def periodicity_problem(t, y, period: float) -> str:
    """Why *y(t)* is not periodic with *period*, or ``""`` when it is.

    Checks, in order: fewer than :data:`MIN_CYCLES` cycles; fewer than 4
    samples per cycle; then splits the record into whole cycles (each
    interpolated onto 64 even times) and fits a straight line to the cycle
    amplitudes (RMS about the cycle mean, times sqrt 2) and to the cycle
    means against time. A change of either over the record larger than
    :data:`MAX_TREND` times the mean cycle amplitude means decay/growth
    (amplitude) or drift (mean). Last, a periodic model at
    *period* (fundamental, up to 5 harmonics, linear trend) must explain at
    least :data:`MIN_EXPLAINED` of the variance (this rejects noise).
    """
    t, y = _prepare(t, y)
    if not np.isfinite(period) or period <= 0:
        return "no period found"
    span = t[-1] - t[0]
    n_cycles = span / period
    if n_cycles < MIN_CYCLES:
        return f"too few cycles ({n_cycles:.2f} < {MIN_CYCLES})"
    if t.size / n_cycles < 4:
        return f"undersampled ({t.size / n_cycles:.1f} samples per cycle < 4)"
    n_whole = int(np.floor(n_cycles))
    # each whole cycle, linearly interpolated onto 64 evenly spaced times, so
    # that uneven or gappy sampling does not weight parts of a cycle unevenly
    phase = (np.arange(64) + 0.5) / 64
    amps, means, centres = [], [], []
    edges = t[0] + np.arange(n_whole + 1) * period
    counts = np.diff(np.searchsorted(t, edges, side="left"))   # samples per cycle, O(n log n)
    for c in range(n_whole):
        lo = edges[c]
        if counts[c] < 4:
            continue
        yc = np.interp(lo + phase * period, t, y)
        means.append(yc.mean())
        amps.append(np.sqrt(2.0) * yc.std())
        centres.append(lo + 0.5 * period)
    if len(amps) < 2:
        return "too few well-sampled cycles"
    amps, means, centres = map(np.asarray, (amps, means, centres))
    scale = float(amps.mean())
    if scale <= 0:
        return "flat signal"
    along = centres[-1] - centres[0]
    amp_change = np.polyfit(centres, amps, 1)[0] * along
    mean_change = np.polyfit(centres, means, 1)[0] * along
    if abs(amp_change) > MAX_TREND * scale:
        kind = "decays" if amp_change < 0 else "grows"
        return (f"amplitude {kind} by {abs(amp_change) / scale:.0%} of its mean over "
                f"{len(amps)} cycles (decay, growth or reorientation)")
    if abs(mean_change) > MAX_TREND * scale:
        return (f"mean drifts by {abs(mean_change) / scale:.0%} of the amplitude over "
                f"{len(amps)} cycles")
    r2 = _explained(t, y, period)
    if r2 < MIN_EXPLAINED:
        return (f"a periodic model explains only {r2:.0%} of the variance "
                f"(< {MIN_EXPLAINED:.0%}): noise, not a periodic signal")
    return ""


def _finish(method: str, t: np.ndarray, y: np.ndarray, period: float,
            err: float) -> PeriodEstimate:
    n_cycles = (t[-1] - t[0]) / period if np.isfinite(period) and period > 0 else np.nan
    why = periodicity_problem(t, y, period)
    if why:
        return _fail(method, why, n_cycles)
    return PeriodEstimate(ok=True, period=float(period), period_err=float(err), method=method,
                          n_cycles=float(n_cycles), reason="")


# --------------------------------------------------------------------------- estimators

def _crossings(t: np.ndarray, y0: np.ndarray, h: float, sign: int) -> tuple[np.ndarray, np.ndarray]:
    """Zero crossings of *y0* in direction *sign* (+1 upward, -1 downward) with
    hysteresis *h*: times, and each time's variance per unit noise variance.

    A crossing is the root of a straight line fitted to the samples from the
    last one beyond ``-sign h`` to the first one beyond ``+sign h``; its
    variance is ``(1/m + (tc - tm)^2 / Sxx) / b^2`` times the noise variance
    (``m`` samples, mean time ``tm``, line slope ``b``).
    """
    z = sign * y0
    times, lev = [], []
    # the samples beyond the hysteresis band, labelled -1 (below -h) or +1 (above +h):
    # a crossing is a +1 right after a -1, fitted from that -1 (the last one below)
    ext = np.flatnonzero((z < -h) | (z > h))
    lab = z[ext] > h
    ups = np.flatnonzero(lab[1:] & ~lab[:-1]) + 1
    for c in ups:
        last_low, i = int(ext[c - 1]), int(ext[c])
        ts, zs = t[last_low:i + 1], z[last_low:i + 1]
        tm = ts.mean()
        if ts.size >= 3:
            b, a = np.polyfit(ts - tm, zs, 1)
            tc = tm - a / b if b > 0 else np.nan
        else:
            b = (zs[1] - zs[0]) / (ts[1] - ts[0])
            tc = ts[0] - zs[0] / b
        if np.isfinite(tc):
            times.append(tc)
            sxx = float(np.sum((ts - tm) ** 2))
            lev.append((1.0 / ts.size + (tc - tm) ** 2 / sxx) / b ** 2)
    return np.asarray(times, dtype=np.float64), np.asarray(lev, dtype=np.float64)


def period_zero_crossings(t, y) -> PeriodEstimate:
    """Period from interpolated zero crossings of ``y - mean(y)``.

    A crossing counts only when the signal goes from below ``-h`` to above
    ``+h`` (upward) or from above ``+h`` to below ``-h`` (downward),
    ``h = 0.25 std``, so noise near zero does not add crossings; its time is
    the root of a straight line fitted to the samples inside the band
    ``|y| < h`` around it. The period is the common slope of crossing time
    against cycle index for the upward and the downward crossings (one
    intercept each: an asymmetric wave's downward crossing is not half a
    period after its upward one), weighted by each crossing's timing
    precision (a steep crossing is timed better than a shallow one).

    Its error combines in quadrature the slope's standard error -- the larger
    of the one from the crossings' scatter about the lines and the one
    propagated from each crossing's timing error (the noise level of the
    periodic model's residual over the local line's slope; the scatter of a
    few crossings has few degrees of freedom and can be zero by coincidence)
    -- with the distance to the least-squares period of the periodic model
    (:func:`_refined`), which is how the straight-line crossings' own bias
    (the signal's curvature across the band at each sampling phase) shows.

    Parameters
    ----------
    t, y : (n,) array_like
        Sample times (any order, any spacing) and values; non-finite samples
        are dropped.
    """
    method = "zero_crossings"
    t, y = _prepare(t, y)
    why = _flat_reason(t, y)
    if why:
        return _fail(method, why)
    y0 = y - y.mean()
    h = _HYSTERESIS * y0.std()
    up, lev_up = _crossings(t, y0, h, +1)
    down, lev_down = _crossings(t, y0, h, -1)
    if up.size < 3:
        return _fail(method, f"{up.size} upward zero crossings (< 3): not periodic")
    slope0 = float(np.polyfit(np.arange(up.size), up, 1)[0])
    # the scatter of crossing intervals: a chaotic or multi-periodic signal
    for c in (up, down):
        if c.size >= 4 and np.std(np.diff(c)) > 0.25 * slope0:
            return _fail(method, "crossing intervals vary by more than 25%: not periodic",
                         (t[-1] - t[0]) / slope0)
    if not slope0 > 0:
        return _fail(method, "crossings do not advance in time: not periodic")
    if down.size < 2:  # a lone downward crossing only costs a degree of freedom
        down, lev_down = down[:0], lev_down[:0]
    c = np.concatenate([up, down])
    lev = np.concatenate([lev_up, lev_down])
    x = np.zeros((c.size, 3))
    x[:, 0] = np.concatenate([np.arange(up.size), np.arange(down.size)])
    x[: up.size, 1] = 1.0
    x[up.size:, 2] = 1.0
    x = x[:, : 3 if down.size else 2]
    w = 1.0 / lev
    xtwx_inv = np.linalg.inv(x.T @ (w[:, None] * x))
    coef = xtwx_inv @ (x.T @ (w * c))
    slope = float(coef[0])
    res = c - x @ coef
    dof = c.size - x.shape[1]
    se_scatter = (np.sqrt(xtwx_inv[0, 0] * float(w @ res ** 2) / dof) if dof > 0
                  else 0.0)
    # each crossing's timing error from the noise level of the periodic model
    p_ref, _ = _refined(t, y, slope)
    n_harm = _n_harmonics(t, p_ref)
    s2 = _harmonic_rss(t, y, 1.0 / p_ref, n_harm) / max(t.size - (2 * n_harm + 2), 1)
    se_noise = np.sqrt(max(s2, 0.0) * xtwx_inv[0, 0])
    err = float(np.hypot(np.hypot(max(se_scatter, se_noise), slope - p_ref),
                         _REFINE_RTOL * slope))
    return _finish(method, t, y, slope, err)


def _parabolic_peak(v: np.ndarray, i: int) -> float:
    """Sub-sample offset of the vertex of the parabola through v[i-1], v[i], v[i+1]."""
    a, b, c = v[i - 1], v[i], v[i + 1]
    den = a - 2.0 * b + c
    return 0.0 if den == 0 else 0.5 * (a - c) / den


def period_fft(t, y, *, pad: int = 8) -> PeriodEstimate:
    """Period from the FFT peak with sub-bin refinement.

    The (linearly detrended) signal is put on a uniform grid (linear
    interpolation over missing samples), Hann-windowed, zero-padded to
    ``pad`` times its length; the largest non-DC peak is refined by a
    parabola on the log-magnitude. The error comes from the curvature of
    a periodic model's residual in frequency (see :func:`_period_err`; the
    periodicity checks are :func:`periodicity_problem`).
    """
    method = "fft"
    t, y = _prepare(t, y)
    why = _flat_reason(t, y)
    if why:
        return _fail(method, why)
    dt, yu = _uniform(t, y)
    tu = t[0] + dt * np.arange(yu.size)
    yd = _detrend(tu, yu) * np.hanning(yu.size)
    nfft = int(2 ** np.ceil(np.log2(pad * yu.size)))
    mag = np.abs(np.fft.rfft(yd, nfft))
    # skip the window's DC main lobe (2 bins of the unpadded record)
    lo = 2 * nfft // yu.size + 1
    if mag.size - 1 <= lo + 1:
        return _fail(method, "record too short for an FFT")
    i = lo + int(np.argmax(mag[lo:-1]))
    logm = np.log(np.maximum(mag[i - 1:i + 2], np.finfo(float).tiny))
    f = (i + _parabolic_peak(logm, 1)) / (nfft * dt)
    # the windowed peak of a few-cycle record is biased (the window's
    # leakage from the negative frequency, the interpolation over gaps):
    # refine by least squares on the periodic model, on the original samples
    period, err = _refined(t, y, 1.0 / f)
    return _finish(method, t, y, period, err)


def period_autocorrelation(t, y) -> PeriodEstimate:
    """Period from the peaks of the unbiased autocorrelation.

    On a uniform grid (as :func:`period_fft`), the autocorrelation
    ``r(k) = sum y_i y_{i+k} / (n - k)`` of the detrended signal is computed by
    FFT for lags up to half the record. Its first maximum after it first goes
    negative gives a rough period ``P``; the maxima near ``P, 2P, ...`` are
    refined by parabolas, and the period is the slope of peak lag against
    peak number. The error is the periodic model's (as for
    :func:`period_fft`): the peaks' own scatter understates it, since
    neighbouring lags share most of their samples.
    """
    method = "autocorrelation"
    t, y = _prepare(t, y)
    why = _flat_reason(t, y)
    if why:
        return _fail(method, why)
    dt, yu = _uniform(t, y)
    tu = t[0] + dt * np.arange(yu.size)
    yd = _detrend(tu, yu)
    n = yd.size
    nfft = int(2 ** np.ceil(np.log2(2 * n)))
    spec = np.fft.rfft(yd, nfft)
    r = np.fft.irfft(spec * np.conj(spec), nfft)[: n // 2 + 1] / (n - np.arange(n // 2 + 1))
    neg = np.flatnonzero(r < 0)
    if neg.size == 0:
        return _fail(method, "autocorrelation never negative: not periodic")
    k0 = int(neg[0])
    if k0 >= r.size - 2:
        return _fail(method, "too few cycles for the autocorrelation")
    pos = k0 + np.flatnonzero(r[k0:] > 0)
    if pos.size == 0:
        return _fail(method, "no autocorrelation peak: not periodic")
    lobe_end = np.flatnonzero(r[pos[0]:] < 0)  # the first positive lobe after k0
    stop = pos[0] + (int(lobe_end[0]) if lobe_end.size else r.size - pos[0])
    first = int(pos[0]) + int(np.argmax(r[pos[0]:stop]))
    if first >= r.size - 1:
        return _fail(method, "too few cycles for the autocorrelation")
    rough = first + _parabolic_peak(r, first)
    lags, nums = [], []
    m = 1
    while True:
        centre = int(round(m * rough))
        half = max(1, int(round(0.25 * rough)))
        lo, hi = max(centre - half, 1), min(centre + half, r.size - 2)
        if lo >= hi or centre > r.size - 2:
            break
        j = lo + int(np.argmax(r[lo:hi + 1]))
        if 0 < j < r.size - 1 and r[j] > 0:
            lags.append(j + _parabolic_peak(r, j))
            nums.append(m)
        m += 1
    lags_a, nums_a = np.asarray(lags, float), np.asarray(nums, float)
    if lags_a.size >= 2:
        slope = float(np.polyfit(nums_a, lags_a, 1)[0])
    else:
        slope = rough
    # the lags of a short record's autocorrelation peaks are biased (about
    # 0.7% at 4 cycles: the overlap shrinks with the lag) and, sharing most of
    # their samples, their scatter understates the error: refine by least
    # squares on the periodic model and take its error
    period, err = _refined(t, y, slope * dt)
    return _finish(method, t, y, period, err)


#: Largest ``samples x frequencies`` of a direct Lomb-Scargle periodogram; a longer
#: record finds its coarse peak by :func:`_coarse_peak_resampled` instead.
_LS_DIRECT_WORK = 2e7


def _coarse_peak_resampled(t: np.ndarray, yd: np.ndarray, fmax: float, oversample: int) -> float:
    """The periodogram's peak frequency of a long uneven record, in O(n log n).

    The record is interpolated linearly onto an even grid at its median spacing
    (gaps are bridged, which only adds power at low frequencies) and the peak of
    the zero-padded FFT above half a cycle per record is returned; the caller
    refines it on the raw samples (a local Lomb-Scargle grid, then least squares).
    """
    dt = 0.5 / fmax
    n = int(np.floor((t[-1] - t[0]) / dt)) + 1
    grid = t[0] + dt * np.arange(n)
    yu = np.interp(grid, t, yd)
    nfft = int(2 ** np.ceil(np.log2(max(oversample, 2) * n)))
    mag = np.abs(np.fft.rfft(yu - yu.mean(), nfft))
    freqs = np.arange(mag.size) / (nfft * dt)
    lo = int(np.searchsorted(freqs, 0.5 / (t[-1] - t[0])))
    i = lo + int(np.argmax(mag[lo:-1]))
    return float(freqs[i])


def period_lombscargle(t, y, *, oversample: int = 10) -> PeriodEstimate:
    """Period from the Lomb-Scargle periodogram (any sampling, gaps allowed).

    The detrended signal's periodogram is evaluated on a frequency grid from
    half a cycle per record to the Nyquist frequency of the median spacing,
    ``oversample`` points per ``1/T``; the peak is refined by a parabola on
    a 20x finer local grid, then by nonlinear least squares on a periodic
    model (fundamental, harmonics, linear trend), so harmonics of a
    non-sinusoidal wave do not bias it. Error: from the curvature of that
    model's residual (Cramer-Rao-like for white noise).
    """
    method = "lombscargle"
    t, y = _prepare(t, y)
    why = _flat_reason(t, y)
    if why:
        return _fail(method, why)
    span = t[-1] - t[0]
    yd = _detrend(t, y)
    df = 1.0 / (oversample * span)
    fmax = 0.5 / float(np.median(np.diff(t)))
    freqs = np.arange(0.5 / span, fmax, df)
    if freqs.size < 3:
        return _fail(method, "record too short for a periodogram")
    if float(t.size) * freqs.size <= _LS_DIRECT_WORK:
        p = lombscargle(t - t[0], yd, 2.0 * np.pi * freqs)
        f_peak = freqs[int(np.argmax(p[1:-1])) + 1]
    else:  # a long record: the coarse peak from an FFT of it on an even grid, O(n log n)
        f_peak = _coarse_peak_resampled(t, yd, fmax, oversample)
    fine = f_peak + df * np.linspace(-1.0, 1.0, 41)
    pf = lombscargle(t - t[0], yd, 2.0 * np.pi * fine)
    j = int(np.clip(np.argmax(pf), 1, fine.size - 2))
    f = fine[j] + _parabolic_peak(pf, j) * (fine[1] - fine[0])
    # the periodogram models one sinusoid: harmonics leak into its peak, so
    # refine by least squares on the multi-harmonic model
    period, err = _refined(t, y, 1.0 / f)
    return _finish(method, t, y, period, err)


_ESTIMATORS = {
    "zero_crossings": period_zero_crossings,
    "fft": period_fft,
    "autocorrelation": period_autocorrelation,
    "lombscargle": period_lombscargle,
}


def estimate_period(t, y, method: str = "auto") -> PeriodEstimate:
    """Period of *y(t)* by one estimator, or ``"auto"``.

    ``"auto"`` uses :func:`period_fft` for uniform samples and
    :func:`period_lombscargle` otherwise. A spectral peak can be a harmonic
    (a wave whose second harmonic is stronger than its fundamental), so it
    then tries 2 and 3 times that period: if a periodic model there leaves
    less than half the unexplained variance (and explains at least 5% more),
    that multiple, refined by least squares, is the period. The result is
    cross-checked with :func:`period_zero_crossings`; if either is not ok, the
    result is not ok with its reason.

    Parameters
    ----------
    t, y : (n,) array_like
        Sample times and values.
    method : str
        ``"auto"`` or one of :data:`METHODS`.
    """
    if method != "auto":
        if method not in _ESTIMATORS:
            raise ValueError(f"unknown period method {method!r}; use auto or "
                             + ", ".join(METHODS))
        return _ESTIMATORS[method](t, y)
    tt, yy = _prepare(t, y)
    uniform = tt.size >= 2 and _is_uniform(tt)
    spectral = period_fft(tt, yy) if uniform else period_lombscargle(tt, yy)
    if not spectral.ok:
        return spectral
    r1 = _explained(tt, yy, spectral.period)
    for m in (2, 3):
        pm = m * spectral.period
        if (tt[-1] - tt[0]) / pm < MIN_CYCLES:
            break
        rm = _explained(tt, yy, pm)
        if 1.0 - rm < 0.5 * (1.0 - r1) and rm > r1 + 0.05:
            pm, err = _refined(tt, yy, pm)
            spectral = _finish(spectral.method, tt, yy, pm, err)
            break
    if not spectral.ok:
        return spectral
    zc = period_zero_crossings(tt, yy)
    if not zc.ok:
        return zc
    return spectral
