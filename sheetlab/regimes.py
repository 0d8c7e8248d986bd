"""Regimes of a sheet in shear flow, from a run's saved frames (the paper's Fig. 3a labels).

Three layers:

- :func:`odd_fraction`: the angular structure of one frame. The deflection
  ``w`` (distance of each node from the best-fit plane) is binned by reference
  radius (the rings of a ring mesh) and Fourier-transformed in the material
  angle ``theta`` ring by ring; the power of the azimuthal modes ``m`` is summed
  over rings (weighted by ring size). A C shape ``w ~ y**2 = r**2 (1 - cos 2 theta)/2``
  lives in ``m = 0, 2``; an S shape ``w ~ y**3`` (after the plane fit removed its
  linear part) lives in ``m = 1, 3``. The *odd fraction* is the share of the
  deflection energy ``sum(w**2)`` in odd ``m <= M_MAX``: ~0 for a C (or
  saddle), ~1 for an S, small for node-by-node noise. It is invariant to
  the in-plane rotation of the disk (a power spectrum) and to rigid tilts
  (the plane is removed first).
- :func:`settled`: is a run's regime settled already (used to end a run early
  when its case asks for it; the table says so in ``stop_reason``)?
- :func:`classify`: the regime of a reduced record (a row of a sweep table).

Criteria of :func:`classify`, applied in this order (constants below):

1. ``failed``: status not ``complete`` (blow-up or worker error) or non-finite
   late observables; the reason is the status.
2. ``reoriented``: the best-fit normal left the vorticity axis,
   ``|n_z| < REORIENTED_NZ`` at the last frame (the paper: the sheet ends flat
   with its normal in the flow plane, aligned with the flow).
3. ``flat/rolling``: late ``deflection < FLAT_DZ`` (the shape's own
   out-of-plane extent, ``ptp`` of the distance from the best-fit plane: the
   perturbation decayed and the disk rolls flat; a rigid tilt, which Δz counts,
   does not count here).
4. ``wiggling``: the late deflection is antisymmetric, median odd fraction
   ``> ODD_WIGGLE`` (S shape; its centre curvature is ~0; an S's best-fit
   plane is itself tilted, so this comes before the tilt test).
5. ``tilted``: the normal tilted (``hypot(n_x, n_y) > TILT_VISIBLE`` in the
   late window) without reorienting.
6. ``flapping``: symmetric (C-type) deflection whose centre curvature
   ``kappa_y`` is periodic (:func:`sheetlab.periods.estimate_period` ok) and
   alternates in sign (``|mean| < ONE_SIGNED * max|kappa_y|``).
7. ``irregular``: deformed, in plane, but neither of the above (the reason
   says which test failed).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

__all__ = ["REGIMES", "Regime", "classify", "odd_fraction", "AngularBasis", "settled",
           "FLAT_DZ", "REORIENTED_NZ", "ODD_WIGGLE", "ONE_SIGNED", "TILT_VISIBLE", "M_MAX",
           "SETTLE_WINDOW", "SETTLE_T_MIN"]

REGIMES = ("flat/rolling", "wiggling", "flapping", "reoriented", "tilted", "irregular",
           "failed")

#: late Δz (units of a) below this: flat (the paper's random start is 1e-4 a)
FLAT_DZ = 1e-3
#: |n_z| of the best-fit normal below this at the last frame: reoriented (> 60 degrees)
REORIENTED_NZ = 0.5
#: in-plane part of the normal above this in the late window: tilted
TILT_VISIBLE = 1e-2
#: median odd fraction of the late frames above this: antisymmetric (S), wiggling
ODD_WIGGLE = 0.5
#: |mean kappa_y| over the late window above this fraction of max |kappa_y|: one-signed
ONE_SIGNED = 0.5
#: highest azimuthal mode in :func:`odd_fraction`
M_MAX = 6
#: length (strain units) of each of the two windows compared by :func:`settled`
SETTLE_WINDOW = 100.0
#: no run is declared settled before this strain
SETTLE_T_MIN = 250.0


@dataclass(frozen=True)
class Regime:
    """A regime label and why (``reason`` is empty when the label says it all)."""

    regime: str
    reason: str = ""

    def __str__(self) -> str:
        return f"{self.regime} ({self.reason})" if self.reason else self.regime


class AngularBasis:
    """Ring binning and azimuthal Fourier basis of a reference mesh (built once per run).

    Parameters
    ----------
    ref_points : (N, 3) array
        Reference (flat) node positions, disk centred at the origin in z = 0.
    """

    def __init__(self, ref_points: np.ndarray):
        ref = np.asarray(ref_points, dtype=np.float64)
        r = np.hypot(ref[:, 0], ref[:, 1])
        radii = np.unique(np.round(r, 9))
        if radii.size > max(8, int(np.sqrt(r.size)) * 2):   # not a ring mesh: bin radii
            edges = np.linspace(0.0, r.max() + 1e-12, int(np.sqrt(r.size)) + 1)
            ring = np.clip(np.searchsorted(edges, r, side="right") - 1, 0, edges.size - 2)
        else:
            ring = np.searchsorted(radii, np.round(r, 9))
        theta = np.arctan2(ref[:, 1], ref[:, 0])
        m = np.arange(M_MAX + 1)
        self.n_rings = int(ring.max()) + 1
        self._ring = ring
        self._count = np.bincount(ring, minlength=self.n_rings).astype(float)
        self._phase = np.exp(-1j * np.outer(theta, m))          # (N, M+1)
        self._odd = (m % 2) == 1
        self._parseval = np.where(m == 0, 1.0, 2.0)   # +m and -m of a real signal
        self._energy = 0.0
        self.last_deflection = float("nan")   # ptp of w of the last frame given to power()

    def power(self, points: np.ndarray) -> np.ndarray:
        """Power of the azimuthal modes ``m = 0..M_MAX`` of the deflection, shape (M_MAX+1,).

        Normalised by Parseval (``m >= 1`` counts ``+m`` and ``-m``) so that the
        powers of a deflection made of these modes only sum to ``sum(w**2)``.
        """
        p = np.asarray(points, dtype=np.float64)
        c = p - p.mean(axis=0)
        _, _, vt = np.linalg.svd(c, full_matrices=False)
        w = c @ vt[2]                                          # distance from best-fit plane
        out = np.zeros(M_MAX + 1)
        self._energy = float(np.sum(w * w))
        self.last_deflection = float(np.ptp(w))
        for k in range(self.n_rings):
            sel = self._ring == k
            n = self._count[k]
            if n < 1:
                continue
            coef = (w[sel, None] * self._phase[sel]).sum(axis=0) / n
            if n < 2 * M_MAX + 1:          # a ring too small to resolve high m: only its mean
                coef[1:] = 0.0
            out += n * self._parseval * np.abs(coef) ** 2
        return out

    def odd_fraction(self, points: np.ndarray) -> float:
        """Share of the deflection's energy ``sum(w**2)`` in odd modes ``m <= M_MAX``.

        ~1 for an S shape, ~0 for a C or saddle, small for node-by-node noise
        (spread over all modes); NaN for an exactly flat sheet.
        """
        pw = self.power(points)
        tot = self._energy
        if not np.isfinite(tot) or tot <= 1e-300:
            return float("nan")
        return float(pw[self._odd].sum() / tot)


def odd_fraction(points: np.ndarray, ref_points: np.ndarray) -> float:
    """Odd-mode share of one frame's deflection (see :class:`AngularBasis`)."""
    return AngularBasis(ref_points).odd_fraction(points)


def _f(rec: Mapping, key: str) -> float:
    try:
        v = float(rec.get(key, float("nan")))
    except (TypeError, ValueError):
        return float("nan")
    return v


def _true(v) -> bool:
    """True only for a real True (NaN, None, 'False' and missing are False)."""
    if isinstance(v, str):
        return v.strip().lower() == "true"
    try:
        return bool(v) and not (isinstance(v, float) and math.isnan(v))
    except (TypeError, ValueError):
        return False


def classify(rec: Mapping) -> Regime:
    """Regime of one reduced record (see the module docstring for the criteria).

    Parameters
    ----------
    rec : mapping
        A sweep row: ``status``, ``deflection``, ``normal_z_final``, ``tilt_max_late``,
        ``odd_fraction_late``, ``period_ok``, ``period_reason``, ``a_kappa_max_late``,
        ``a_kappa_mean_late``.
    """
    status = str(rec.get("status", "missing status"))
    if status != "complete":
        return Regime("failed", status)
    dz, nz = _f(rec, "deflection"), _f(rec, "normal_z_final")
    kmax, kmean = _f(rec, "a_kappa_max_late"), _f(rec, "a_kappa_mean_late")
    if not all(math.isfinite(v) for v in (dz, nz, kmax, kmean)):
        return Regime("failed", "non-finite late observables")
    if nz < REORIENTED_NZ:
        return Regime("reoriented", f"|n_z| = {nz:.2f}")
    if dz < FLAT_DZ:
        return Regime("flat/rolling")
    odd = _f(rec, "odd_fraction_late")
    if odd > ODD_WIGGLE:
        return Regime("wiggling")
    tilt = _f(rec, "tilt_max_late")
    if tilt > TILT_VISIBLE:
        t_tilt = _f(rec, "t_tilt")
        return Regime("tilted", f"tilt {tilt:.2g}" + (f" from t = {t_tilt:.0f}"
                                                      if math.isfinite(t_tilt) else ""))
    if not _true(rec.get("period_ok")):
        return Regime("irregular", f"not periodic: {rec.get('period_reason', '')}")
    if abs(kmean) > ONE_SIGNED * kmax:
        return Regime("irregular", "periodic but one-signed curvature (no flapping)")
    return Regime("flapping")


def settled(t: np.ndarray, obs: Mapping[str, np.ndarray], odd: np.ndarray,
            deflection: np.ndarray, *, t_end: float) -> str | None:
    """Whether a run's regime is settled at its last frame, and as what.

    Compares two consecutive windows of :data:`SETTLE_WINDOW` strain units
    ending at ``t[-1]`` (never before :data:`SETTLE_T_MIN`):

    - ``"flat/rolling"``: the deflection (shape extent, see :func:`classify`)
      below ``FLAT_DZ / 10`` over the last window and, extrapolated to ``t_end``
      at its window-to-window growth (if it grows), still below it;
    - ``"reoriented"``: ``|n_z| < 0.1`` over the whole last window;
    - ``"flapping"`` / ``"wiggling"``: both windows have the same regime, the
      same max |a kappa_y| and max Δz within 2 %, (flapping) the same period
      within 1 %, and the normal's tilt, extrapolated to ``t_end`` at its
      window-to-window growth, stays below ``TILT_VISIBLE / 10`` (an
      out-of-plane tilt instability growing from round-off would change the
      verdict before ``t_end``).

    Returns the regime name, or None when the run must go on.
    """
    from .periods import estimate_period

    t = np.asarray(t)
    if t.size < 10 or t[-1] < max(SETTLE_T_MIN, 2 * SETTLE_WINDOW):
        return None
    w2 = t >= t[-1] - SETTLE_WINDOW
    w1 = (t >= t[-1] - 2 * SETTLE_WINDOW) & ~w2
    dz = np.asarray(obs["delta_z"])
    dw = np.asarray(deflection)
    nz = np.abs(np.asarray(obs["normal_z"]))
    if not np.all(np.isfinite(dz[w1 | w2])):
        return None
    if np.all(np.isfinite(dw[w1 | w2])) and dw[w2].max() < FLAT_DZ / 10:
        g = max(1.0, dw[w2].max() / max(dw[w1].max(), 1e-300))
        if dw[w2].max() * g ** ((t_end - t[-1]) / SETTLE_WINDOW) < FLAT_DZ / 10:
            return "flat/rolling"
    if np.all(nz[w2] < 0.1):
        return "reoriented"
    tilt = np.hypot(np.asarray(obs["normal_x"]), np.asarray(obs["normal_y"]))
    growth = max(1.0, tilt[w2].max() / max(tilt[w1].max(), 1e-300))
    if tilt[w2].max() * growth ** ((t_end - t[-1]) / SETTLE_WINDOW) > TILT_VISIBLE / 10:
        return None
    ky = np.asarray(obs["kappa_y"])

    def close(a, b, rel):
        return abs(a - b) <= rel * max(abs(a), abs(b))

    if not (close(np.abs(ky[w1]).max(), np.abs(ky[w2]).max(), 0.02)
            and close(dz[w1].max(), dz[w2].max(), 0.02)):
        return None
    odd1, odd2 = np.nanmedian(odd[w1]), np.nanmedian(odd[w2])
    if odd1 > ODD_WIGGLE and odd2 > ODD_WIGGLE:
        return "wiggling"
    if odd1 > ODD_WIGGLE or odd2 > ODD_WIGGLE:
        return None
    try:
        e1, e2 = estimate_period(t[w1], ky[w1]), estimate_period(t[w2], ky[w2])
    except ValueError:
        return None
    if not (e1.ok and e2.ok and close(e1.period, e2.period, 0.01)):
        return None
    if abs(ky[w2].mean()) > ONE_SIGNED * np.abs(ky[w2]).max():
        return None
    return "flapping"
