"""Features of an a kappa(strain) record that the inference compares: regime, period, waveform.

A record is reduced to its **regime** (:func:`regime_of`: ``"flat"``,
``"flapping"`` or ``"irregular"``) and, when it flaps, to a few numbers that do
not depend on where the record starts (so the experiment's start time and phase
need no alignment):

- ``period``: :func:`sheetlab.periods.estimate_period` (strain units);
- the harmonic fit ``y = c0 + sum_k Re(C_k exp(i k w t))``, ``k = 1..K`` at
  ``w = 2 pi / period`` (linear least squares on the samples), which gives
  ``a1 = |C_1|`` (the fundamental's amplitude of a kappa), ``mean = c0``, and
  the shape of the wave relative to its fundamental,
  ``h_k = C_k conj(C_1)^k / |C_1|^(k+1)`` (a complex ratio whose modulus is
  ``|C_k| / |C_1|`` and whose argument is the phase of harmonic *k* against
  *k* times the fundamental's), as ``h2_re, h2_im, h3_re, h3_im``;
- ``max_abs`` (max |a kappa|) and ``neg_share`` (share of samples with a kappa < 0).

:func:`features` returns a :class:`FeatureSet` with the values and their
covariance: the harmonic coefficients' least-squares covariance (residual
variance inflated by the residuals' lag-1 correlation), propagated to every
feature by draws, and the period's error from the estimator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .periods import estimate_period

__all__ = ["FeatureSet", "features", "regime_of", "FEATURE_NAMES", "FLAT_KAPPA", "N_HARMONICS",
           "fundamental_amplitude"]

#: Every feature :func:`features` computes, in order.
FEATURE_NAMES = ("period", "a1", "mean", "h2_re", "h2_im", "h3_re", "h3_im", "max_abs",
                 "neg_share")
#: A record whose 95th percentile of |a kappa| is below this is flat (not flapping).
FLAT_KAPPA = 0.05
#: Harmonics in the waveform fit.
N_HARMONICS = 4
_DRAWS = 400


@dataclass(frozen=True)
class FeatureSet:
    """Features of one record.

    Attributes
    ----------
    regime : str
        ``"flat"``, ``"flapping"`` or ``"irregular"``.
    reason : str
        Why (the period estimator's reason for a record that is not periodic).
    values : dict
        Feature name -> value (empty unless flapping).
    cov : (F, F) ndarray
        Covariance of ``values`` in :data:`FEATURE_NAMES` order (NaN-free when flapping).
    n_samples : int
    span : float
        Strain covered by the record.
    """

    regime: str
    reason: str
    values: dict = field(default_factory=dict)
    cov: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    n_samples: int = 0
    span: float = 0.0

    def vector(self, names) -> np.ndarray:
        return np.array([self.values[n] for n in names], dtype=float)

    def covariance(self, names) -> np.ndarray:
        idx = [FEATURE_NAMES.index(n) for n in names]
        return self.cov[np.ix_(idx, idx)]

    def std(self, names) -> np.ndarray:
        return np.sqrt(np.diag(self.covariance(names)))


def _design(t: np.ndarray, w: float, k: int) -> np.ndarray:
    cols = [np.ones_like(t)]
    for j in range(1, k + 1):
        cols += [np.cos(j * w * t), np.sin(j * w * t)]
    return np.column_stack(cols)


def _from_coeffs(beta: np.ndarray) -> np.ndarray:
    """(..., 1 + 2K) coefficients -> (..., 5): a1, mean, h2 (re, im), h3 (re, im)."""
    c = beta[..., 1::2] - 1j * beta[..., 2::2]       # C_k = a_k - i b_k
    c1 = c[..., 0]
    a1 = np.abs(c1)
    out = [a1, beta[..., 0].real]
    for k in (2, 3):
        h = c[..., k - 1] * np.conj(c1) ** k / np.where(a1 > 0, a1, np.nan) ** (k + 1)
        out += [h.real, h.imag]
    return np.stack(out, axis=-1)


def fundamental_amplitude(t, y, period: float) -> float:
    """``|C_1|`` of the harmonic fit at a given period (NaN with too few samples)."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    x = _design(t, 2.0 * math.pi / period, N_HARMONICS)
    if t.size < 2 * x.shape[1]:
        return math.nan
    beta, *_ = np.linalg.lstsq(x, y, rcond=None)
    return float(np.hypot(beta[1], beta[2]))


def regime_of(t, y, *, flat_kappa: float = FLAT_KAPPA):
    """``(regime, reason, period_estimate)`` of a record (see the module docstring)."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    q95 = float(np.quantile(np.abs(y), 0.95)) if y.size else 0.0
    if q95 < flat_kappa:
        return "flat", f"95 % of |a kappa| below {flat_kappa:g} ({q95:.3g})", None
    try:
        est = estimate_period(t, y)
    except ValueError as exc:
        return "irregular", f"no period ({exc})", None
    if not est.ok:
        return "irregular", est.reason or "not periodic", est
    return "flapping", "", est


def features(t, y, *, flat_kappa: float = FLAT_KAPPA, rng=None) -> FeatureSet:
    """Regime and features of the record ``(t, y)`` (strain, a kappa; sorted, finite).

    Parameters
    ----------
    t, y : (n,) array_like
    flat_kappa : float
        Flat threshold on the 95th percentile of |a kappa|.
    rng : numpy.random.Generator or int, optional
        For the draws that propagate the fit's covariance (default seed 0).
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.shape != y.shape or t.ndim != 1:
        raise ValueError("t and y must be 1-D arrays of one length")
    span = float(t[-1] - t[0]) if t.size else 0.0
    regime, reason, est = regime_of(t, y, flat_kappa=flat_kappa)
    nf = len(FEATURE_NAMES)
    if regime != "flapping":
        return FeatureSet(regime, reason, {}, np.full((nf, nf), np.nan), int(t.size), span)
    period, perr = float(est.period), float(est.period_err)
    w = 2.0 * math.pi / period
    x = _design(t - t[0], w, N_HARMONICS)
    beta, *_ = np.linalg.lstsq(x, y, rcond=None)
    res = y - x @ beta
    dof = max(1, t.size - x.shape[1])
    s2 = float(res @ res) / dof
    r1 = float(np.corrcoef(res[:-1], res[1:])[0, 1]) if res.size > 3 and np.std(res) > 0 else 0.0
    r1 = min(max(r1, 0.0), 0.95)
    s2 *= (1.0 + r1) / (1.0 - r1)                    # fewer independent residuals
    cov_b = s2 * np.linalg.pinv(x.T @ x)
    rng = np.random.default_rng(0 if rng is None else rng)
    draws = rng.multivariate_normal(beta, cov_b, size=_DRAWS, method="eigh")
    shape_f = _from_coeffs(beta)
    shape_d = _from_coeffs(draws)
    vals = {"period": period, "a1": shape_f[0], "mean": shape_f[1], "h2_re": shape_f[2],
            "h2_im": shape_f[3], "h3_re": shape_f[4], "h3_im": shape_f[5],
            "max_abs": float(np.max(np.abs(y))), "neg_share": float(np.mean(y < 0))}
    cov = np.zeros((nf, nf))
    cov[0, 0] = perr ** 2
    cov[1:7, 1:7] = np.cov(shape_d, rowvar=False)
    # max |a kappa| and the share below zero: the residual noise of one sample / of the
    # crossings (a sample's scatter and the crossing times' scatter)
    cov[7, 7] = s2
    slope = np.abs(np.gradient(x @ beta, t))
    near = np.abs(x @ beta) < 2 * math.sqrt(s2)
    n_cross = max(1.0, 2.0 * span / period)
    dt_cross = math.sqrt(s2) / max(float(np.median(slope[near])) if near.any() else 1.0, 1e-12)
    cov[8, 8] = (dt_cross / period) ** 2 / n_cross
    vals = {k: float(v) for k, v in vals.items()}
    return FeatureSet("flapping", "", vals, cov, int(t.size), span)
