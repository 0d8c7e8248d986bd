"""Experiment vs simulation: align two a(kappa)(gamma_dot t) series and say how they agree.

Both series are in strain units ``gamma_dot t`` and dimensionless curvature
``a kappa``. :func:`compare_series`

1. estimates each series' period (:func:`sheetlab.periods.estimate_period`)
   and amplitude (:func:`sheetlab.periods.amplitude`);
2. puts both on one uniform strain grid (the finer of the two median
   spacings; linear interpolation, so short gaps are bridged) and finds the
   shift of the simulation that maximises the Pearson correlation over the
   overlap, within ``max_shift`` (default 0.6 of the longer period: the phase
   is only defined modulo a period), refined to a fraction of a grid step by
   a parabola through the correlation peak;
3. reports, on the experiment's own samples inside the aligned overlap, the
   RMS difference ``exp - sim(x - shift)`` and the RMS amplitude ratio.

A strain window ``t_min <= strain <= t_max`` (both series) keeps a start-up
transient out of the periods and the alignment. Ratios are simulation over
experiment, each with a one-sigma error: the period ratio's from the period
estimators' errors (which carry the per-frame noise through the fit's
residual); the RMS amplitude ratio's from the per-frame errors (columns
``a_kappa_err``, or ``kappa_err_per_m`` scaled by ``a_kappa / kappa_per_m``;
without them the noise is estimated from the scatter of the fourth
differences), the RMS values corrected for the noise's own contribution
(``mean(y^2) - mean(sigma^2)``). The result is one frozen
:class:`Comparison` with :meth:`Comparison.to_dict` / :meth:`Comparison.to_json`.

:func:`load_kappa_table` reads a kappa table (imaging's CSV: rows with
``ok == False`` dropped) and :func:`load_sim_kappa` measures a simulation's
HDF5 trajectory with the synthetic laser sheet and imaging's own fit.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ._atomic import write_json_atomic
from .errors import InputError
from .periods import Amplitude, PeriodEstimate, amplitude, estimate_period

__all__ = ["Comparison", "compare", "compare_series", "kappa_series", "kappa_errors",
           "noise_from_differences", "load_kappa_table",
           "load_sim_kappa", "laser_kappa", "align_shift", "write_json_atomic"]


@dataclass(frozen=True)
class Comparison:
    """How a simulated a(kappa)(strain) agrees with an experimental one.

    Attributes
    ----------
    shift_strain : float
        Strain added to the simulation's strain to overlay it on the
        experiment (``sim(x - shift)`` matches ``exp(x)``).
    correlation : float
        Pearson correlation of the aligned series over the overlap.
    overlap_strain : tuple of float
        ``(lo, hi)`` strain interval where both aligned series exist.
    n_overlap : int
        Experimental samples inside the overlap.
    grid_step : float
        Strain step of the common grid used for the cross-correlation.
    period_exp, period_sim : PeriodEstimate
        Each series' period (strain units) or the reason it has none.
    period_ratio, period_ratio_err : float
        ``P_sim / P_exp`` and its one-sigma error (NaN unless both periodic).
    amplitude_exp, amplitude_sim : Amplitude
        max |a kappa|, peak-to-peak and RMS of each full series.
    amplitude_ratio : float
        RMS(sim) / RMS(exp) over the aligned overlap, each over the whole cycles
        of its own period that fit in it, each corrected for its noise.
    max_abs_ratio : float
        max |a kappa| of the simulation over that of the experiment (full series).
    rms_difference : float
        RMS of ``exp - sim(x - shift)`` over the overlap (units of a kappa).
    rms_difference_rel : float
        ``rms_difference`` over the experiment's RMS in the overlap.
    notes : tuple of str
        Caveats (e.g. a series that is not periodic).
    amplitude_ratio_err : float
        One-sigma error of ``amplitude_ratio`` from the per-frame errors.
    window_strain : tuple of float
        ``(t_min, t_max)`` strain window applied to both series (NaN: open end).
    """

    shift_strain: float
    correlation: float
    overlap_strain: tuple[float, float]
    n_overlap: int
    grid_step: float
    period_exp: PeriodEstimate
    period_sim: PeriodEstimate
    period_ratio: float
    period_ratio_err: float
    amplitude_exp: Amplitude
    amplitude_sim: Amplitude
    amplitude_ratio: float
    max_abs_ratio: float
    rms_difference: float
    rms_difference_rel: float
    notes: tuple[str, ...] = field(default_factory=tuple)
    amplitude_ratio_err: float = math.nan
    window_strain: tuple[float, float] = (math.nan, math.nan)

    def to_dict(self) -> dict:
        """Plain JSON-ready dict (nested dataclasses as dicts, NaN as None)."""
        return _jsonable(asdict(self))

    def to_json(self, path) -> Path:
        """Write :meth:`to_dict` as JSON, atomically (temporary name, then ``os.replace``)."""
        return write_json_atomic(path, self.to_dict())


def _jsonable(v):
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(v) else None
    return v


# --------------------------------------------------------------------------- inputs

def _ok_mask(col: pd.Series) -> np.ndarray:
    if col.dtype == bool:
        return col.to_numpy()
    s = col.astype(str).str.strip().str.lower()
    return s.isin(("true", "1", "1.0", "yes")).to_numpy()


#: Largest |strain| and |a kappa| a kappa table may hold (beyond: not a measurement).
MAX_ABS_STRAIN = 1e7
MAX_ABS_KAPPA = 1e6
#: Largest strain grid the alignment builds (points).
MAX_GRID = 10_000_000


def kappa_errors(df: pd.DataFrame) -> np.ndarray:
    """Per-row one-sigma error of ``a_kappa`` (NaN where the table does not say).

    ``a_kappa_err`` when present; else ``kappa_err_per_m * a_kappa / kappa_per_m``
    (the radius the table's ``a_kappa`` was scaled by).
    """
    n = len(df)
    if "a_kappa_err" in df.columns:
        return pd.to_numeric(df["a_kappa_err"], errors="coerce").to_numpy(dtype=np.float64)
    if {"kappa_err_per_m", "kappa_per_m", "a_kappa"} <= set(df.columns):
        k = pd.to_numeric(df["kappa_per_m"], errors="coerce").to_numpy(dtype=np.float64)
        ak = pd.to_numeric(df["a_kappa"], errors="coerce").to_numpy(dtype=np.float64)
        ke = pd.to_numeric(df["kappa_err_per_m"], errors="coerce").to_numpy(dtype=np.float64)
        good = np.isfinite(k) & np.isfinite(ak) & (np.abs(k) > 0)
        if not good.any():
            return np.full(n, np.nan)
        return ke * float(np.median(ak[good] / k[good]))
    return np.full(n, np.nan)


def kappa_series(df: pd.DataFrame, *, name: str = "series",
                 with_err: bool = False) -> tuple[np.ndarray, ...]:
    """``(strain, a_kappa)`` of a kappa table: ``ok == False`` and non-finite rows
    dropped, sorted by strain, repeated strains removed; with ``with_err``
    also the rows' errors (:func:`kappa_errors`, NaN where unknown).

    Raises ``ValueError`` (naming *name*) for a missing column or fewer than 8
    usable rows.
    """
    if not isinstance(df, pd.DataFrame):
        raise ValueError(f"{name}: expected a DataFrame, got {type(df).__name__}")
    missing = [c for c in ("strain", "a_kappa") if c not in df.columns]
    if missing:
        raise ValueError(f"{name}: missing column(s) {', '.join(missing)} "
                         "(a kappa table needs strain and a_kappa)")
    keep = np.ones(len(df), dtype=bool)
    if "ok" in df.columns:
        keep &= _ok_mask(df["ok"])
    x = pd.to_numeric(df["strain"], errors="coerce").to_numpy(dtype=np.float64)
    y = pd.to_numeric(df["a_kappa"], errors="coerce").to_numpy(dtype=np.float64)
    keep &= np.isfinite(x) & np.isfinite(y)
    err = kappa_errors(df)[keep]
    x, y = x[keep], y[keep]
    if x.size and (np.abs(x).max() > MAX_ABS_STRAIN or np.abs(y).max() > MAX_ABS_KAPPA):
        raise ValueError(f"{name}: strain must lie within +-{MAX_ABS_STRAIN:g} and a_kappa "
                         f"within +-{MAX_ABS_KAPPA:g} (got up to {np.abs(x).max():.3g} and "
                         f"{np.abs(y).max():.3g})")
    order = np.argsort(x, kind="stable")
    x, y, err = x[order], y[order], err[order]
    if x.size:
        uniq = np.concatenate([[True], np.diff(x) > 0])
        x, y, err = x[uniq], y[uniq], err[uniq]
    if x.size < 8:
        raise ValueError(f"{name}: only {x.size} usable rows (need >= 8 with ok and finite "
                         "strain, a_kappa)")
    return (x, y, err) if with_err else (x, y)


def load_kappa_table(path) -> pd.DataFrame:
    """Read a kappa table CSV; :class:`~sheetlab.errors.InputError` if it cannot be read."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{str(p)!r}: no such file")
    try:
        df = pd.read_csv(p)
    except (pd.errors.EmptyDataError, pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise InputError(f"{str(p)!r}: not a readable CSV table "
                         f"({str(exc).splitlines()[0]})") from None
    if df.empty:
        raise InputError(f"{str(p)!r}: the table has no rows")
    return df


def laser_kappa(points, triangles, sheet, *, centre_xy=None, rim_margin: float = 0.03,
                fit_halfwidth_frac: float = 1.0):
    """Measure one mesh as the camera would: laser line -> imaging's fit.

    The line (:func:`sim.laser.intersect_mesh`) is restricted as imaging
    restricts camera points: within ``R - margin`` of the disk centre, with
    ``R`` the radius of the circle of the disk's projected area and
    ``margin = rim_margin * R`` (imaging's default margin is 3% of the radius),
    and, for ``fit_halfwidth_frac < 1``, within that fraction of ``R - margin``
    along the line. It is then fitted by :func:`imaging.fit.fit_laser_line`
    (along = y, across = x, evaluated at the centre's y).

    Parameters
    ----------
    points : (N, 3) array_like
        Node positions, units of *a* (so the curvature comes out as a kappa).
    triangles : (M, 3) int array_like
    sheet : sim.laser.LaserSheet
    centre_xy : (float, float), optional
        Disk centre seen from the camera; default the mean of the nodes' (x, y).
    rim_margin : float
        Fraction of the radius dropped at the rim, in [0, 1).
    fit_halfwidth_frac : float
        In (0, 1]; 1 fits the whole line, as in the paper.

    Returns
    -------
    imaging.fit.LineFit
        ``kappa_per_m`` is then curvature in 1/(mesh unit).
    """
    from imaging.fit import LineFit, fit_laser_line
    from sim.laser import intersect_mesh

    if not 0.0 <= rim_margin < 1.0:
        raise ValueError(f"rim_margin must be in [0, 1), got {rim_margin}")
    if not 0.0 < fit_halfwidth_frac <= 1.0:
        raise ValueError(f"fit_halfwidth_frac must be in (0, 1], got {fit_halfwidth_frac}")
    p = np.asarray(points, dtype=np.float64)
    tri = np.asarray(triangles, dtype=np.int64)
    xc, yc = (p[:, 0].mean(), p[:, 1].mean()) if centre_xy is None else map(float, centre_xy)
    line = intersect_mesh(p, tri, sheet)
    if line.shape[0] == 0:
        return LineFit(False, "laser sheet misses the disk")
    e1, e2 = p[tri[:, 1]] - p[tri[:, 0]], p[tri[:, 2]] - p[tri[:, 0]]
    area = 0.5 * float(np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]).sum())
    rm = math.sqrt(area / math.pi) * (1.0 - rim_margin)
    keep = np.hypot(line[:, 0] - xc, line[:, 1] - yc) <= rm
    if fit_halfwidth_frac < 1.0:
        keep &= np.abs(line[:, 1] - yc) <= fit_halfwidth_frac * rm
    line = line[keep]
    return fit_laser_line(line[:, 1], line[:, 0], tan_alpha=sheet.tan_alpha,
                          centre_along_m=yc, reference_across_m=sheet.x0)


def load_sim_kappa(path, *, laser_angle_deg: float = 45.0, x0: float = 0.0,
                   rim_margin: float = 0.03, fit_halfwidth_frac: float = 1.0) -> pd.DataFrame:
    """Measure a simulated trajectory the way the experiment is read.

    Each saved frame of the HDF5 trajectory (``/trajectory/t`` (T,),
    ``/trajectory/points`` (T, N, 3), ``/mesh/triangles`` (M, 3), optionally
    ``/observables/kappa_y`` (T,), all lengths in units of *a*) is cut by the
    laser sheet ``z = tan(alpha) (x - x0)`` and read by
    :func:`laser_kappa` (imaging's own fit), centred on the centre node
    (``/mesh`` attribute ``centre``; the mean of the nodes when absent).

    Returns
    -------
    pandas.DataFrame
        ``frame, strain, a_kappa, a_kappa_err, height, a_kappa_true, ok, reason``
        (``a_kappa_true`` is ``kappa_y`` from the file, signed like the laser
        reading by the lab +z axis, NaN when absent).
    """
    from sim.laser import LaserSheet

    from .trajectory_file import open_trajectory

    sheet = LaserSheet(laser_angle_deg, x0)
    with open_trajectory(path) as (f, n):
        t = np.asarray(f["trajectory/t"][:n], dtype=np.float64)
        pts = f["trajectory/points"]
        tri = np.asarray(f["mesh/triangles"][...], dtype=np.int64)
        centre = f["mesh"].attrs.get("centre", None)
        obs = f.get("observables", {})
        true = np.full(n, np.nan)
        if "kappa_y" in obs and obs["kappa_y"].shape[0] >= n:
            true = np.asarray(obs["kappa_y"][:n], dtype=np.float64)
            # kappa_y is signed by the material normal, the laser by the lab +z:
            # put the true value in the lab's convention (they differ once the disk turns over)
            if "normal_z" in obs and obs["normal_z"].shape[0] >= n:
                true = true * np.where(np.asarray(obs["normal_z"][:n]) < 0, -1.0, 1.0)
        rows = []
        for i in range(n):
            xyz = np.asarray(pts[i], dtype=np.float64)
            cxy = None if centre is None else (xyz[int(centre), 0], xyz[int(centre), 1])
            fit = laser_kappa(xyz, tri, sheet, centre_xy=cxy, rim_margin=rim_margin,
                              fit_halfwidth_frac=fit_halfwidth_frac)
            rows.append((i, t[i], fit.kappa_per_m, fit.kappa_err_per_m, fit.height_m, true[i],
                         bool(fit.ok), fit.reason))
    return pd.DataFrame(rows, columns=["frame", "strain", "a_kappa", "a_kappa_err", "height",
                                       "a_kappa_true", "ok", "reason"])


# --------------------------------------------------------------------------- alignment

def _on_grid(x: np.ndarray, y: np.ndarray, g0: float, dx: float) -> tuple[int, np.ndarray]:
    """Samples of y(x) on the grid ``g0 + k dx`` inside [x0, x1]: first index, values."""
    k0 = int(math.ceil((x[0] - g0) / dx - 1e-9))
    k1 = int(math.floor((x[-1] - g0) / dx + 1e-9))
    k = np.arange(k0, k1 + 1)
    return k0, np.interp(g0 + k * dx, x, y)


#: Largest ``lags x samples`` correlated lag by lag; beyond it :func:`_pearson_all`.
_DIRECT_WORK = 2e7


def _pearson_all(e: np.ndarray, ke0: int, s: np.ndarray, ks0: int, lags: np.ndarray,
                 min_overlap: int) -> np.ndarray:
    """:func:`_pearson_at` for every lag at once: the overlap sums from prefix sums and
    the cross products from one zero-padded FFT, O(n log n) (equal to it up to rounding)."""
    e = e - e.mean()          # Pearson ignores constants; centring keeps the sums small
    s = s - s.mean()
    ne, ns = e.size, s.size
    n = int(2 ** np.ceil(np.log2(ne + ns)))
    r = np.fft.irfft(np.conj(np.fft.rfft(e, n)) * np.fft.rfft(s, n), n)  # sum_i e[i] s[i+d]
    ce, ce2 = (np.concatenate(([0.0], np.cumsum(v))) for v in (e, e * e))
    cs, cs2 = (np.concatenate(([0.0], np.cumsum(v))) for v in (s, s * s))
    d = ke0 - ks0 - np.asarray(lags, dtype=np.int64)
    i0 = np.clip(-d, 0, ne)
    i1 = np.clip(np.minimum(ne, ns - d), 0, ne)
    m = i1 - i0
    ok = m >= min_overlap
    i1 = np.where(ok, i1, i0)
    j0, j1 = np.clip(i0 + d, 0, ns), np.clip(i1 + d, 0, ns)
    mm = np.where(ok, m, 1).astype(float)
    sa, saa = ce[i1] - ce[i0], ce2[i1] - ce2[i0]
    sb, sbb = cs[j1] - cs[j0], cs2[j1] - cs2[j0]
    cov = r[d % n] - sa * sb / mm
    den = np.sqrt(np.maximum(saa - sa * sa / mm, 0.0) * np.maximum(sbb - sb * sb / mm, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.where(ok & (den > 0), cov / np.where(den > 0, den, 1.0), -np.inf)
    return c


def _pearson_at(e: np.ndarray, ke0: int, s: np.ndarray, ks0: int, lag: int,
                min_overlap: int) -> float:
    """Pearson correlation of e[k] with s[k - lag] over their common indices k."""
    lo = max(ke0, ks0 + lag)
    hi = min(ke0 + e.size, ks0 + lag + s.size)
    if hi - lo < min_overlap:
        return -np.inf
    a = e[lo - ke0:hi - ke0]
    b = s[lo - ks0 - lag:hi - ks0 - lag]
    a = a - a.mean()
    b = b - b.mean()
    den = math.sqrt(float(a @ a) * float(b @ b))
    return float(a @ b) / den if den > 0 else -np.inf


def align_shift(xe, ye, xs, ys, *, max_shift: float, centre: float = 0.0,
                grid_step: float | None = None) -> tuple[float, float, float]:
    """Shift of the simulation maximising its correlation with the experiment.

    Parameters
    ----------
    xe, ye, xs, ys : (n,) ndarray
        Sorted experimental and simulated strains and a kappa values.
    max_shift : float
        Search ``centre - max_shift <= shift <= centre + max_shift``.
    centre : float
        Middle of the search window (strain).
    grid_step : float, optional
        Grid spacing; default the finer of the two median spacings.

    Returns
    -------
    (shift, correlation, grid_step)
        ``sim(x - shift)`` best matches ``exp(x)``. Of the correlation maxima
        within 0.02 of the best (periodic series repeat one period apart), the
        one nearest ``centre`` is taken and refined by a parabola through it
        and its neighbours.
    """
    dx = grid_step or min(float(np.median(np.diff(xe))), float(np.median(np.diff(xs))))
    if not (dx > 0 and math.isfinite(dx)):
        raise ValueError("cannot build a strain grid (non-increasing strain)")
    g0 = min(xe[0], xs[0])
    span = max(xe[-1], xs[-1]) - g0
    if span / dx > MAX_GRID:
        raise ValueError(f"the strain grid would have {span / dx:.3g} points (strain span "
                         f"{span:.3g} at step {dx:.3g}; at most {MAX_GRID:g})")
    max_shift = min(max_shift, span + dx)  # a larger shift has no overlap anyway
    ke0, e = _on_grid(xe, ye, g0, dx)
    ks0, s = _on_grid(xs, ys, g0, dx)
    min_overlap = max(8, int(0.5 * min(e.size, s.size)))
    lags = np.arange(int(math.floor((centre - max_shift) / dx)),
                     int(math.ceil((centre + max_shift) / dx)) + 1)
    if float(lags.size) * min(e.size, s.size) <= _DIRECT_WORK:
        c = np.array([_pearson_at(e, ke0, s, ks0, int(L), min_overlap) for L in lags])
    else:  # a long record: every lag at once by FFT, O(n log n)
        c = _pearson_all(e, ke0, s, ks0, lags, min_overlap)
    if not np.any(np.isfinite(c)):
        raise ValueError("the two series do not overlap enough to be aligned "
                         f"(need {min_overlap} common grid points within the shift window)")
    # a periodic pair correlates almost equally one period apart: among the
    # maxima within 0.02 of the best, take the one nearest the window centre
    best = float(np.max(c))
    interior = np.flatnonzero((c[1:-1] >= c[:-2]) & (c[1:-1] >= c[2:])) + 1
    cand = [j for j in interior if c[j] >= best - 0.02] or [int(np.argmax(c))]
    i = int(min(cand, key=lambda j: abs(lags[j] * dx - centre)))
    off = 0.0
    if 0 < i < c.size - 1 and np.all(np.isfinite(c[i - 1:i + 2])):
        den = c[i - 1] - 2 * c[i] + c[i + 1]
        if den < 0:
            off = float(np.clip(0.5 * (c[i - 1] - c[i + 1]) / den, -0.5, 0.5))
    return (lags[i] + off) * dx, float(c[i]), dx


def noise_from_differences(y) -> float:
    """White-noise sigma of a smooth, finely sampled signal: the RMS of its fourth
    differences over ``sqrt(70)`` (a smooth curve adds its fourth derivative times
    ``dx**4``, negligible at a few tens of samples per period)."""
    y = np.asarray(y, dtype=np.float64)
    if y.size < 6:
        return math.nan
    d4 = np.diff(y, 4)
    return float(np.sqrt(np.mean(d4 * d4) / 70.0))


def _errors(y: np.ndarray, err) -> np.ndarray:
    """Per-sample errors: the given ones, with NaNs (or a missing array) replaced by
    the noise seen in the fourth differences."""
    e = np.full(y.shape, np.nan) if err is None else np.asarray(err, dtype=np.float64)
    if e.shape != y.shape:
        raise ValueError(f"errors have shape {e.shape}, values {y.shape}")
    bad = ~(np.isfinite(e) & (e >= 0))
    if bad.any():
        e = e.copy()
        e[bad] = noise_from_differences(y)
    return e


def _window(x, y, err, t_min, t_max, name):
    lo = -np.inf if t_min is None else float(t_min)
    hi = np.inf if t_max is None else float(t_max)
    sel = (x >= lo) & (x <= hi)
    if int(sel.sum()) < 8:
        raise ValueError(f"{name}: only {int(sel.sum())} samples in the strain window "
                         f"[{lo:g}, {hi:g}] (need >= 8)")
    return x[sel], y[sel], err[sel]


def _rms_ratio(a, sa, b, sb) -> tuple[float, float]:
    """RMS(b)/RMS(a), each noise-corrected, and its first-order one-sigma error."""
    if a.size < 2 or b.size < 2:
        return math.nan, math.nan
    ms_a = float(np.mean(a * a) - np.mean(sa * sa))
    ms_b = float(np.mean(b * b) - np.mean(sb * sb))
    if not (ms_a > 0 and ms_b > 0):
        return math.nan, math.nan
    ra, rb = math.sqrt(ms_a), math.sqrt(ms_b)
    # d rms / d y_i = y_i / (n rms)
    va = float(np.sum((a * sa) ** 2)) / (a.size * ra) ** 2
    vb = float(np.sum((b * sb) ** 2)) / (b.size * rb) ** 2
    r = rb / ra
    return r, r * math.sqrt(va / ra ** 2 + vb / rb ** 2)


def _whole_cycles(x, lo, hi, p: PeriodEstimate) -> np.ndarray:
    """Samples of x in [lo, lo + k P) for the most whole periods k that fit (all of
    [lo, hi] when not periodic or shorter than a period)."""
    if p.ok and hi - lo >= p.period:
        return x < lo + math.floor((hi - lo) / p.period) * p.period
    return np.ones(x.size, dtype=bool)


def compare_series(xe, ye, xs, ys, *, max_shift: float | None = None,
                   shift_centre: float = 0.0, period_method: str = "auto",
                   ye_err=None, ys_err=None, t_min: float | None = None,
                   t_max: float | None = None) -> Comparison:
    """Compare a simulated ``(xs, ys)`` with an experimental ``(xe, ye)`` a kappa(strain).

    Parameters
    ----------
    xe, ye : (n,) array_like
        Experimental strain and a kappa.
    xs, ys : (m,) array_like
        Simulated strain and a kappa.
    ye_err, ys_err : (n,), (m,) array_like, optional
        One-sigma errors of the samples (NaN or None: estimated from the
        series' own fourth differences).
    t_min, t_max : float, optional
        Strain window applied to both series before anything else (a
        start-up transient left out).
    max_shift : float, optional
        Half-width of the shift search (strain); default 0.6 of the longer
        period when both are periodic, else a quarter of the shorter record.
    shift_centre : float
        Middle of the shift search.
    period_method : str
        Passed to :func:`sheetlab.periods.estimate_period`.
    """
    if t_min is not None and t_max is not None and not float(t_min) < float(t_max):
        raise ValueError(f"the strain window needs t_min < t_max, got {t_min} and {t_max}")
    series = []
    for label, x, y, err in (("experiment", xe, ye, ye_err), ("simulation", xs, ys, ys_err)):
        d = {"strain": x, "a_kappa": y}
        if err is not None:
            d["a_kappa_err"] = err
        x, y, e = kappa_series(pd.DataFrame(d), name=label, with_err=True)
        series.append(_window(x, y, e, t_min, t_max, label))
    (xe, ye, ee), (xs, ys, es) = series
    ee, es = _errors(ye, ee), _errors(ys, es)
    pe = estimate_period(xe, ye, period_method)
    ps = estimate_period(xs, ys, period_method)
    notes = []
    for label, p in (("experiment", pe), ("simulation", ps)):
        if not p.ok:
            notes.append(f"{label} not periodic: {p.reason}")
    if pe.ok and ps.ok:
        ratio = ps.period / pe.period
        ratio_err = ratio * math.hypot(ps.period_err / ps.period, pe.period_err / pe.period)
    else:
        ratio = ratio_err = math.nan
    if max_shift is None:
        max_shift = (0.6 * max(pe.period, ps.period) if pe.ok and ps.ok
                     else 0.25 * min(xe[-1] - xe[0], xs[-1] - xs[0]))
    if not (max_shift >= 0 and math.isfinite(max_shift)):
        raise ValueError(f"max_shift must be finite and >= 0, got {max_shift}")
    shift, corr, dx = align_shift(xe, ye, xs, ys, max_shift=max_shift, centre=shift_centre)
    lo, hi = max(xe[0], xs[0] + shift), min(xe[-1], xs[-1] + shift)
    sel = (xe >= lo) & (xe <= hi)
    a = ye[sel]
    b = np.interp(xe[sel] - shift, xs, ys)
    rms_e = float(np.sqrt(np.mean(a * a)))
    diff = float(np.sqrt(np.mean((a - b) ** 2)))
    # each RMS over whole cycles of its own period (a part cycle at the end would
    # bias a ratio of two series with different periods by ~1/(cycles in the overlap))
    xo = xe[sel]
    ke = _whole_cycles(xo, lo, hi, pe)
    ks = _whole_cycles(xo, lo, hi, ps)
    amp_ratio, amp_err = _rms_ratio(a[ke], ee[sel][ke], b[ks],
                                    np.interp(xo[ks] - shift, xs, es))
    ae, asim = amplitude(ye), amplitude(ys)
    return Comparison(
        shift_strain=float(shift), correlation=corr, overlap_strain=(float(lo), float(hi)),
        n_overlap=int(sel.sum()), grid_step=float(dx), period_exp=pe, period_sim=ps,
        period_ratio=float(ratio), period_ratio_err=float(ratio_err),
        amplitude_exp=ae, amplitude_sim=asim,
        amplitude_ratio=amp_ratio,
        max_abs_ratio=asim.max_abs / ae.max_abs if ae.max_abs > 0 else math.nan,
        rms_difference=diff, rms_difference_rel=diff / rms_e if rms_e > 0 else math.nan,
        notes=tuple(notes), amplitude_ratio_err=float(amp_err),
        window_strain=(math.nan if t_min is None else float(t_min),
                       math.nan if t_max is None else float(t_max)))


def compare(exp_df: pd.DataFrame, sim_df: pd.DataFrame, **kwargs) -> Comparison:
    """:func:`compare_series` on two kappa tables (``strain``, ``a_kappa``; ``ok``
    honoured; per-frame errors from :func:`kappa_errors`)."""
    xe, ye, ee = kappa_series(exp_df, name="experiment", with_err=True)
    xs, ys, es = kappa_series(sim_df, name="simulation", with_err=True)
    return compare_series(xe, ye, xs, ys, ye_err=ee, ys_err=es, **kwargs)
