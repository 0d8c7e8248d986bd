"""Which disk is this? The posterior over E_V (and Ca) from an observed a kappa(strain) record.

The forward model is a library of simulations (:mod:`sheetlab.simlibrary`)
read through the laser sheet as the experiment is (:func:`sheetlab.simlibrary.laser_series`)
and reduced to phase-free features (:mod:`sheetlab.features`); an
:class:`~sheetlab.emulator.Emulator` interpolates them across (E_V, Ca). The
likelihood of the observed features ``f`` at ``theta = (E_V, Ca)`` is Gaussian,

    ``-2 log L = (f - m(theta))^T S^-1 (f - m(theta)) + log det S``,
    ``S = C_obs + diag(s_model^2 + s_emu(theta)^2)``,

with ``C_obs`` the record's feature covariance, ``s_emu`` the emulator's
leave-one-out error and ``s_model`` the discretization error of the library's
mesh (:class:`ModelError`: ``scale`` times the difference between the
library's mesh and a finer one at a few points; ``scale = 3`` is the
Richardson estimate of the coarse mesh's error against h -> 0 for a first-order
method with the ratio of mesh sizes 8/12, which reproduces the converged
period of docs/results.md, "Explaining the differences"). The prior is uniform
in log E_V and log Ca over the library's range. Outside the E_V range where the
library flaps (its boundaries set half-way between library points of different
regime) a flapping record has likelihood zero.

A record that does not flap gives no posterior but the E_V range over which
the library shows the same regime (:attr:`InferenceResult.regime_range`).

:func:`infer` is the one library call behind ``sheetlab infer``; it returns a
frozen :class:`InferenceResult`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

import numpy as np
import pandas as pd

from .emulator import Emulator
from .features import FEATURE_NAMES, FeatureSet, features, fundamental_amplitude
from .simlibrary import DEFAULT_FIDELITY, RunSettings, SimLibrary, laser_series

__all__ = ["InferenceResult", "LibraryDesign", "ModelError", "PhysicalConditions", "Posterior",
           "infer", "infer_features", "series_from_table", "log_likelihood", "posterior_grid",
           "credible_interval", "library_features", "model_error_from_pairs", "DEFAULT_FEATURES",
           "DEFAULT_EV_GRID", "DEFAULT_CA_GRID", "MIN_SPAN", "TRANSIENT"]

#: Library E_V and Ca used when none is given.
DEFAULT_EV_GRID = (10.0, 12.0, 14.0, 16.0, 18.0, 21.0, 24.0, 28.0, 33.0, 39.0, 46.0, 54.0)
DEFAULT_CA_GRID = (0.005, 0.01, 0.02)
#: Where the library's mesh is compared with n_rings 12 (the model error).
DEFAULT_MESH_CHECKS = ((18.0, 0.01), (33.0, 0.01), (24.0, 0.005), (24.0, 0.02))
#: Features the likelihood uses by default (docs/validation.md, "Inference": their
#: sensitivity to E_V and Ca against their errors).
DEFAULT_FEATURES = ("period", "a1", "h3_re", "h3_im", "mean")
#: Strain units of each simulation dropped as the start-up transient.
TRANSIENT = 50.0
#: Shortest record (strain units) the inference accepts (about three flapping periods).
MIN_SPAN = 40.0
#: Largest change of a library run's fundamental amplitude between the halves of its
#: feature window for it to count as settled flapping (else "transient").
MAX_DRIFT = 0.03
_RELATIVE = ("period", "a1", "max_abs")  # features whose model error scales with the value


# --------------------------------------------------------------------------- input

def series_from_table(df: pd.DataFrame, *, shear_rate_per_s: float | None = None,
                      radius_m: float | None = None, t_min: float | None = None,
                      t_max: float | None = None, name: str = "table"):
    """``(strain, a_kappa, a_kappa_err or None)`` of a kappa table, flagged rows dropped.

    Time: ``strain``, else ``time_s`` times ``shear_rate_per_s``. Curvature:
    ``a_kappa``, else ``kappa_per_m`` times ``radius_m``. Raises ``ValueError``
    (one line, naming the problem) for a table without a time or curvature
    column, with every row flagged, or shorter than :data:`MIN_SPAN`.
    """
    from .compare import _ok_mask

    if not isinstance(df, pd.DataFrame) or df.empty:
        raise ValueError(f"{name}: the table has no rows")
    cols = set(df.columns)
    if "strain" in cols:
        x = pd.to_numeric(df["strain"], errors="coerce").to_numpy(float)
    elif "time_s" in cols and shear_rate_per_s is not None:
        x = pd.to_numeric(df["time_s"], errors="coerce").to_numpy(float) * shear_rate_per_s
    elif "time_s" in cols:
        raise ValueError(f"{name}: has time_s but no strain column; give the shear rate "
                         "to convert time to strain")
    else:
        raise ValueError(f"{name}: no time column (strain, or time_s with a shear rate)")
    if "a_kappa" in cols:
        y = pd.to_numeric(df["a_kappa"], errors="coerce").to_numpy(float)
        err = (pd.to_numeric(df["a_kappa_err"], errors="coerce").to_numpy(float)
               if "a_kappa_err" in cols else None)
    elif "kappa_per_m" in cols and radius_m is not None:
        y = pd.to_numeric(df["kappa_per_m"], errors="coerce").to_numpy(float) * radius_m
        err = (pd.to_numeric(df["kappa_err_per_m"], errors="coerce").to_numpy(float) * radius_m
               if "kappa_err_per_m" in cols else None)
    else:
        raise ValueError(f"{name}: no curvature column (a_kappa, or kappa_per_m with a radius)")
    keep = np.isfinite(x) & np.isfinite(y)
    if "ok" in cols:
        ok = _ok_mask(df["ok"])
        if not ok.any():
            raise ValueError(f"{name}: all {len(df)} rows are flagged (ok = False)")
        keep &= ok
    if t_min is not None:
        keep &= x >= t_min
    if t_max is not None:
        keep &= x <= t_max
    x, y = x[keep], y[keep]
    err = None if err is None else err[keep]
    order = np.argsort(x, kind="stable")
    x, y = x[order], y[order]
    err = None if err is None else err[order]
    if x.size:
        u = np.concatenate([[True], np.diff(x) > 0])
        x, y = x[u], y[u]
        err = None if err is None else err[u]
    span = float(x[-1] - x[0]) if x.size else 0.0
    if x.size < 16 or span < MIN_SPAN:
        raise ValueError(f"{name}: too short: {x.size} usable rows over {span:.3g} strain "
                         f"units (need >= 16 rows over >= {MIN_SPAN:g}, about three "
                         "flapping periods)")
    return x, y, err


# --------------------------------------------------------------------------- library

@dataclass(frozen=True)
class LibraryDesign:
    """Which simulations make the forward model.

    Parameters
    ----------
    ev_grid, ca_grid : tuple of float
        The library's E_V and Ca.
    n_rings, tol, precision : the fidelity (default :data:`sheetlab.simlibrary.DEFAULT_FIDELITY`).
    t_end, save_every : float
        Strain units per run (features use ``t >= TRANSIENT``) and between frames.
    mesh_checks : tuple of (E_V, Ca)
        Where the model error is estimated against ``check_n_rings``.
    check_n_rings : int
    laser_angle_deg, laser_x0 : the laser sheet the simulations are read through.
    """

    ev_grid: tuple = DEFAULT_EV_GRID
    ca_grid: tuple = DEFAULT_CA_GRID
    n_rings: int = DEFAULT_FIDELITY["n_rings"]
    tol: float = DEFAULT_FIDELITY["tol"]
    precision: str = DEFAULT_FIDELITY["precision"]
    t_end: float = 200.0
    save_every: float = 0.25
    mesh_checks: tuple = DEFAULT_MESH_CHECKS
    check_n_rings: int = 12
    laser_angle_deg: float = 45.0
    laser_x0: float = 0.0

    def __post_init__(self):
        for name in ("ev_grid", "ca_grid"):
            g = tuple(sorted(float(v) for v in getattr(self, name)))
            if len(g) < 1 or any(v <= 0 for v in g) or len(set(g)) != len(g):
                raise ValueError(f"{name} must hold distinct positive numbers, got {g}")
            object.__setattr__(self, name, g)
        if len(self.ev_grid) < 4:
            raise ValueError("ev_grid needs at least 4 values")
        if self.t_end < TRANSIENT + MIN_SPAN:
            raise ValueError(f"t_end must be >= {TRANSIENT + MIN_SPAN:g}")
        object.__setattr__(self, "mesh_checks",
                           tuple((float(e), float(c)) for e, c in self.mesh_checks))

    def settings(self, ev: float, ca: float, n_rings: int | None = None) -> RunSettings:
        return RunSettings(ev=ev, ca=ca, n_rings=n_rings or self.n_rings, tol=self.tol,
                           precision=self.precision, t_end=self.t_end,
                           save_every=self.save_every)

    def grid(self, cas: Sequence[float]) -> list[RunSettings]:
        return [self.settings(e, c) for c in cas for e in self.ev_grid]

    def checks(self) -> list[tuple[RunSettings, RunSettings]]:
        return [(self.settings(e, c), self.settings(e, c, self.check_n_rings))
                for e, c in self.mesh_checks]

    def fidelity(self) -> dict:
        return {"n_rings": self.n_rings, "tol": self.tol, "precision": self.precision,
                "t_end": self.t_end, "save_every": self.save_every, "transient": TRANSIENT,
                "source": DEFAULT_FIDELITY["source"]}


def _entry_features(entry, design: LibraryDesign, library: SimLibrary | None) -> FeatureSet:
    read = library.laser if library is not None else laser_series
    t, k = read(entry, laser_angle_deg=design.laser_angle_deg, x0=design.laser_x0)
    if not entry.ok or t.size < 16:
        return FeatureSet("irregular", f"run {entry.status}")
    sel = t >= TRANSIENT
    fs = features(t[sel], k[sel])
    if fs.regime == "irregular" and ("grows" in fs.reason or "decays" in fs.reason):
        return FeatureSet("transient", f"{fs.reason} (not yet on its limit cycle)")
    if fs.regime == "flapping":  # still on its way to the limit cycle?
        mid = 0.5 * (t[sel][0] + t[sel][-1])
        a1 = [fundamental_amplitude(t[m], k[m], fs.values["period"])
              for m in (sel & (t < mid), t >= mid)]
        drift = abs(a1[1] - a1[0]) / fs.values["a1"]
        if not drift <= MAX_DRIFT:
            return FeatureSet("transient", f"the amplitude changes by {100 * drift:.0f} % "
                              f"between the halves of t = {TRANSIENT:g}-{t[-1]:g} (not yet on "
                              "its limit cycle)")
    if fs.regime == "flapping" and np.max(entry.tilt[entry.t >= TRANSIENT]) > 0.01:
        return FeatureSet("tilted", "the disk's normal tilts by > 0.01 (out of the "
                          "flow-gradient plane)")
    return fs


def library_features(entries, design: LibraryDesign,
                     library: SimLibrary | None = None) -> pd.DataFrame:
    """One row per entry: ``ev, ca, n_rings, regime, reason`` and :data:`FEATURE_NAMES`
    (the laser readings cached in ``library`` when given)."""
    rows = []
    for e in entries:
        fs = _entry_features(e, design, library)
        row = {"ev": e.settings.ev, "ca": e.settings.ca, "n_rings": e.settings.n_rings,
               "regime": fs.regime, "reason": fs.reason, "key": e.key}
        row.update({n: fs.values.get(n, np.nan) for n in FEATURE_NAMES})
        rows.append(row)
    return pd.DataFrame(rows)


@dataclass(frozen=True)
class ModelError:
    """Discretization error of the library's features (one-sigma).

    ``sigma(f) = scale * rms(f_fine - f_coarse)`` over the mesh checks, relative
    to the value for :data:`_RELATIVE` features (``rel``) and absolute for the
    others (``abs``).
    """

    rel: dict
    abs: dict
    scale: float
    n_pairs: int
    coarse_n_rings: int
    fine_n_rings: int

    def sigma(self, name: str, value):
        if name in self.rel:
            return self.scale * self.rel[name] * np.abs(value)
        return self.scale * self.abs.get(name, 0.0) * np.ones_like(np.asarray(value, float))

    def to_dict(self) -> dict:
        return asdict(self)


def model_error_from_pairs(coarse: pd.DataFrame, fine: pd.DataFrame, *, scale: float = 3.0,
                           coarse_n_rings: int = 8, fine_n_rings: int = 12) -> ModelError:
    """:class:`ModelError` from library-feature rows of the same (E_V, Ca) at two meshes."""
    ok = (coarse["regime"].to_numpy() == "flapping") & (fine["regime"].to_numpy() == "flapping")
    if not ok.any():
        raise ValueError("no mesh check flaps on both meshes: cannot estimate the model error")
    rel, ab = {}, {}
    for n in FEATURE_NAMES:
        c = coarse[n].to_numpy(float)[ok]
        f = fine[n].to_numpy(float)[ok]
        if n in _RELATIVE:
            rel[n] = float(np.sqrt(np.mean(((f - c) / c) ** 2)))
        else:
            ab[n] = float(np.sqrt(np.mean((f - c) ** 2)))
    return ModelError(rel, ab, float(scale), int(ok.sum()), coarse_n_rings, fine_n_rings)


# --------------------------------------------------------------------------- likelihood

def log_likelihood(obs: np.ndarray, obs_cov: np.ndarray, model: np.ndarray,
                   model_var: np.ndarray) -> np.ndarray:
    """Gaussian log-likelihood of observed features at many model points.

    Parameters
    ----------
    obs : (F,) ndarray
    obs_cov : (F, F) ndarray
    model : (m, F) ndarray
        Predicted features.
    model_var : (m, F) ndarray
        Variance of each prediction (emulator and discretization), added to the diagonal.

    Returns
    -------
    (m,) ndarray (up to a constant)
    """
    obs = np.asarray(obs, float)
    model = np.atleast_2d(np.asarray(model, float))
    var = np.atleast_2d(np.asarray(model_var, float))
    f = obs.size
    s = np.asarray(obs_cov, float)[None] + var[:, :, None] * np.eye(f)[None]
    r = obs[None] - model
    out = np.full(model.shape[0], -np.inf)
    try:
        c = np.linalg.cholesky(s)
        good = np.ones(model.shape[0], bool)
    except np.linalg.LinAlgError:  # some matrix not positive definite: one at a time
        c = np.zeros_like(s)
        good = np.zeros(model.shape[0], bool)
        for i in range(model.shape[0]):
            try:
                c[i] = np.linalg.cholesky(s[i])
                good[i] = True
            except np.linalg.LinAlgError:
                pass
    z = np.linalg.solve(c[good], r[good][:, :, None])[:, :, 0]
    logdet = np.sum(np.log(np.diagonal(c[good], axis1=1, axis2=2)), axis=1)
    out[good] = -0.5 * np.sum(z * z, axis=1) - logdet
    return out


@dataclass(frozen=True)
class Posterior:
    """A posterior on a grid in (E_V, Ca).

    Attributes
    ----------
    ev : (n,) ndarray
    ca : (k,) ndarray
        One value when Ca is fixed.
    log_like : (k, n) ndarray
    density : (k, n) ndarray
        Posterior mass per grid cell (sums to 1); prior uniform in log E_V, log Ca
        on a grid even in the logs.
    """

    ev: np.ndarray
    ca: np.ndarray
    log_like: np.ndarray
    density: np.ndarray

    @property
    def ev_marginal(self) -> np.ndarray:
        return self.density.sum(axis=0)

    @property
    def ca_marginal(self) -> np.ndarray:
        return self.density.sum(axis=1)

    def table(self) -> pd.DataFrame:
        ev, ca = np.meshgrid(self.ev, self.ca)
        return pd.DataFrame({"ev": ev.ravel(), "ca": ca.ravel(),
                             "log_likelihood": self.log_like.ravel(),
                             "posterior": self.density.ravel()})


def posterior_grid(emulator, obs: FeatureSet, names: Sequence[str], ev: np.ndarray,
                   ca: np.ndarray, *, model_error: ModelError | None = None,
                   domain=None) -> Posterior:
    """The posterior on the grid ``ev x ca`` (both even in log) for features ``names``.

    ``emulator`` is anything with ``predict(ev, ca)`` and ``error(ev, ca)``
    returning (m, F) arrays in the order of ``emulator.names``; ``domain(ev,
    ca) -> bool`` marks where the model flaps (elsewhere the likelihood is zero).
    """
    names = list(names)
    idx = [list(emulator.names).index(n) for n in names]
    ev = np.asarray(ev, float)
    ca = np.asarray(ca, float)
    E, C = np.meshgrid(ev, ca)
    pred = emulator.predict(E.ravel(), C.ravel())[:, idx]
    var = emulator.error(E.ravel(), C.ravel())[:, idx] ** 2
    if model_error is not None:
        for j, n in enumerate(names):
            var[:, j] += model_error.sigma(n, pred[:, j]) ** 2
    ll = log_likelihood(obs.vector(names), obs.covariance(names), pred, var)
    if domain is not None:
        ll = np.where(domain(E.ravel(), C.ravel()), ll, -np.inf)
    ll = ll.reshape(E.shape)
    if not np.isfinite(ll).any():
        raise ValueError("the likelihood is zero everywhere on the grid")
    w = np.exp(ll - np.max(ll))
    return Posterior(ev, ca, ll, w / w.sum())


def credible_interval(x: np.ndarray, mass: np.ndarray, level: float = 0.9):
    """``(median, lo, hi)`` of an equal-tailed interval of a gridded distribution.

    ``x`` is sorted (a grid even in log x: the cells' mass is ``mass``); the CDF is
    interpolated linearly in log x between cell centres.
    """
    x = np.asarray(x, float)
    m = np.asarray(mass, float)
    m = m / m.sum()
    lx = np.log(x)
    cdf = np.cumsum(m) - 0.5 * m
    q = [0.5, (1 - level) / 2, (1 + level) / 2]
    return tuple(float(np.exp(np.interp(p, cdf, lx))) for p in q)


# --------------------------------------------------------------------------- physical

@dataclass(frozen=True)
class PhysicalConditions:
    """Experimental conditions, each a value with its one-sigma error (0: exact).

    Parameters
    ----------
    radius_m, shear_rate_per_s, viscosity_pa_s : (value, sigma)
    thickness_m : (value, sigma) or None
        With it, the Young modulus follows too.
    poisson : float
    """

    radius_m: tuple
    shear_rate_per_s: tuple
    viscosity_pa_s: tuple
    thickness_m: tuple | None = None
    poisson: float = 0.5

    def __post_init__(self):
        for name in ("radius_m", "shear_rate_per_s", "viscosity_pa_s", "thickness_m"):
            v = getattr(self, name)
            if v is None and name == "thickness_m":
                continue
            val, sig = (float(v[0]), float(v[1])) if isinstance(v, (tuple, list)) else \
                (float(v), 0.0)
            if not (val > 0 and math.isfinite(val) and sig >= 0 and math.isfinite(sig)):
                raise ValueError(f"{name} must be a positive value with an error >= 0, got {v!r}")
            object.__setattr__(self, name, (val, sig))
        if not -1.0 < float(self.poisson) <= 0.5:
            raise ValueError(f"poisson must be in (-1, 0.5], got {self.poisson!r}")


def physical_intervals(cond: PhysicalConditions, ev_draws: np.ndarray, ca_draws: np.ndarray,
                       *, level: float = 0.9, rng=None) -> dict:
    """K_B, G (and E with a thickness) from E_V, Ca draws and the conditions' errors.

    The definitions are those of :mod:`sheetlab.conditions` inverted:
    ``K_B = eta gdot a^3 / E_V``, ``G = eta gdot a / Ca``,
    ``E = 12 (1 - nu^2) K_B / h^3``; the conditions' errors are Gaussian,
    drawn independently of the posterior.
    """
    rng = np.random.default_rng(rng)
    n = ev_draws.size

    def draw(p):
        v = rng.normal(p[0], p[1], n) if p[1] > 0 else np.full(n, p[0])
        return np.clip(v, 1e-3 * p[0], None)

    a, gd, eta = draw(cond.radius_m), draw(cond.shear_rate_per_s), draw(cond.viscosity_pa_s)
    kb = eta * gd * a ** 3 / ev_draws
    g = eta * gd * a / ca_draws
    out = {"bending_stiffness_n_m": kb, "shear_modulus_n_per_m": g}
    if cond.thickness_m is not None:
        h = draw(cond.thickness_m)
        out["young_pa"] = 12.0 * (1.0 - cond.poisson ** 2) * kb / h ** 3
    lo, hi = 100 * (1 - level) / 2, 100 * (1 + level) / 2
    return {k: {"median": float(np.median(v)), "lo": float(np.percentile(v, lo)),
                "hi": float(np.percentile(v, hi))} for k, v in out.items()}


# --------------------------------------------------------------------------- result

@dataclass(frozen=True)
class InferenceResult:
    """What a record says about E_V (and Ca).

    Attributes
    ----------
    regime : str
        The record's regime (``flat``, ``flapping``, ``irregular``).
    ev, ev_lo, ev_hi : float
        Posterior median and the ``level`` equal-tailed interval (flapping), or the
        range of E_V over which the library shows the record's regime (else;
        NaN where the library has no such entry).
    ca, ca_lo, ca_hi : float
        The same for Ca (``ca_lo == ca_hi == ca`` when Ca was given).
    level : float
    ca_free : bool
    posterior : Posterior or None
    observed : dict
        The record's features and their one-sigma errors.
    features_used : tuple of str
    identifiability : str
        How well the data separate E_V from Ca (or pin E_V); "" when nothing to say.
    ridge : tuple
        ``(slope, intercept)`` of log E_V against log Ca along the posterior's ridge
        (``--ca free``), else empty.
    physical : dict
        K_B, G (and E) medians and intervals, SI units (empty without conditions).
    fidelity : dict
    model_error : dict
    emulator_loo : dict
        RMS leave-one-out error per feature.
    n_simulations : int
        Library entries behind the answer (mesh checks included).
    library : pandas.DataFrame
        The library's features, one row per entry.
    notes : tuple of str
    """

    regime: str
    reason: str
    ev: float
    ev_lo: float
    ev_hi: float
    ca: float
    ca_lo: float
    ca_hi: float
    level: float
    ca_free: bool
    posterior: Posterior | None
    observed: dict
    features_used: tuple
    identifiability: str
    ridge: tuple
    physical: dict
    fidelity: dict
    model_error: dict
    emulator_loo: dict
    n_simulations: int
    library: pd.DataFrame = field(repr=False)
    notes: tuple = ()

    def to_dict(self) -> dict:
        from .compare import _jsonable

        d = {k: getattr(self, k) for k in (
            "regime", "reason", "ev", "ev_lo", "ev_hi", "ca", "ca_lo", "ca_hi", "level",
            "ca_free", "observed", "features_used", "identifiability", "ridge", "physical",
            "fidelity", "model_error", "emulator_loo", "n_simulations", "notes")}
        return _jsonable(d)

    def summary(self) -> str:
        pct = f"{100 * self.level:g} %"
        if self.regime != "flapping":
            if not math.isnan(self.ev_lo):
                rng = (f"E_V <= {self.ev_hi:.3g}" if self.ev_lo == 0 else
                       f"E_V >= {self.ev_lo:.3g}" if math.isinf(self.ev_hi) else
                       f"E_V in [{self.ev_lo:.3g}, {self.ev_hi:.3g}]")
                s = (f"not flapping ({self.regime}): {rng} (the library's {self.regime} "
                     f"range at Ca {self.ca:g}, known to its E_V spacing)")
            else:
                s = (f"not flapping ({self.regime}): no library run at Ca {self.ca:g} shows "
                     "this regime")
        else:
            s = f"E_V = {self.ev:.3g} [{self.ev_lo:.3g}, {self.ev_hi:.3g}] ({pct})"
            s += (f", Ca = {self.ca:.3g} [{self.ca_lo:.3g}, {self.ca_hi:.3g}]" if self.ca_free
                  else f" at Ca {self.ca:g}")
        for key, label, unit in (("bending_stiffness_n_m", "K_B", "N m"),
                                 ("shear_modulus_n_per_m", "G", "N/m"),
                                 ("young_pa", "E", "Pa")):
            if key in self.physical:
                p = self.physical[key]
                s += f"; {label} = {p['median']:.3g} [{p['lo']:.3g}, {p['hi']:.3g}] {unit}"
        if self.identifiability:
            s += f"; {self.identifiability}"
        s += "".join(f"; {n.split(':')[0]}" for n in self.notes if n.startswith("poor fit"))
        return s


# --------------------------------------------------------------------------- orchestration

def _domain(lib: pd.DataFrame, cas: Sequence[float]):
    """``(domain(ev, ca) -> bool, {ca: (lo, hi)})``: where the library flaps, per Ca row."""
    bounds = {}
    for c in cas:
        row = lib[np.isclose(lib["ca"], c) & (lib["n_rings"] == lib["n_rings"].min())]
        row = row.sort_values("ev")
        ev = row["ev"].to_numpy(float)
        fl = row["regime"].to_numpy() == "flapping"
        if not fl.any():
            continue
        i0, i1 = np.flatnonzero(fl)[[0, -1]]
        lo = ev[0] if i0 == 0 else math.sqrt(ev[i0 - 1] * ev[i0])
        hi = ev[-1] if i1 == ev.size - 1 else math.sqrt(ev[i1] * ev[i1 + 1])
        bounds[float(c)] = (float(lo), float(hi))
    if not bounds:
        raise ValueError("no library run flaps: the model gives no flapping at these Ca")
    bc = np.array(sorted(bounds))
    blo = np.log([bounds[c][0] for c in bc])
    bhi = np.log([bounds[c][1] for c in bc])

    def domain(ev, ca):
        lc = np.log(np.clip(ca, bc[0], bc[-1]))
        lo = np.interp(lc, np.log(bc), blo)
        hi = np.interp(lc, np.log(bc), bhi)
        le = np.log(ev)
        return (le >= lo - 1e-9) & (le <= hi + 1e-9)

    return domain, bounds


def _regime_range(lib: pd.DataFrame, regime: str, ca: float):
    row = lib[np.isclose(lib["ca"], ca) & (lib["n_rings"] == lib["n_rings"].min())]
    row = row.sort_values("ev")
    ev = row["ev"].to_numpy(float)
    reg = row["regime"].to_numpy()
    same = (reg == regime) if regime != "irregular" else np.isin(reg, ("irregular", "tilted"))
    if not same.any():
        return math.nan, math.nan
    i0, i1 = np.flatnonzero(same)[[0, -1]]
    # open-ended at the library's edges: flat below its lowest E_V, irregular above its highest
    lo = 0.0 if i0 == 0 else math.sqrt(ev[i0 - 1] * ev[i0])
    hi = math.inf if i1 == ev.size - 1 else math.sqrt(ev[i1] * ev[i1 + 1])
    return float(lo), float(hi)


def _ridge(post: Posterior):
    """Slope/intercept of log E_V vs log Ca along the conditional modes, and the correlation."""
    le, lc = np.log(post.ev), np.log(post.ca)
    d = post.density
    pc = d.sum(axis=1)
    modes = np.array([le[np.argmax(r)] for r in d])
    w = pc / pc.sum()
    keep = w > 1e-4
    if keep.sum() < 3:
        return (), math.nan
    slope, icpt = np.polyfit(lc[keep], modes[keep], 1, w=np.sqrt(w[keep]))
    E, C = np.meshgrid(le, lc)
    me, mc = float((d * E).sum()), float((d * C).sum())
    ve, vc = float((d * (E - me) ** 2).sum()), float((d * (C - mc) ** 2).sum())
    cov = float((d * (E - me) * (C - mc)).sum())
    rho = cov / math.sqrt(ve * vc) if ve > 0 and vc > 0 else math.nan
    return (float(slope), float(icpt)), rho


def infer_features(obs: FeatureSet, lib: pd.DataFrame, *, ca: float | None,
                   model_error: ModelError | None, names: Sequence[str] = DEFAULT_FEATURES,
                   level: float = 0.9, n_ev: int = 400, n_ca: int = 60,
                   conditions: PhysicalConditions | None = None, fidelity: dict | None = None,
                   n_simulations: int = 0, rng=None) -> InferenceResult:
    """The posterior from observed features and a library's feature table (no simulation).

    Parameters
    ----------
    obs : FeatureSet
        The record's features (:func:`sheetlab.features.features`).
    lib : DataFrame
        :func:`library_features` rows of the library's mesh (mesh checks may be included;
        only the coarsest mesh is used).
    ca : float or None
        Fixed Ca (a value of the library's Ca), or None for the joint posterior.
    """
    if not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level}")
    names = tuple(names)
    bad = [n for n in names if n not in FEATURE_NAMES]
    if bad:
        raise ValueError(f"unknown feature(s) {', '.join(bad)}; known: {', '.join(FEATURE_NAMES)}")
    base = lib[lib["n_rings"] == lib["n_rings"].min()]
    cas = sorted(set(base["ca"].round(12)))
    if ca is not None:
        match = [c for c in cas if math.isclose(c, ca, rel_tol=1e-9)]
        if not match:
            have = ", ".join(f"{c:g}" for c in cas)
            raise ValueError(f"Ca {ca:g} is not in the library (Ca {have})")
        base = base[np.isclose(base["ca"], match[0])]
        cas = [match[0]]
    obs_d = {n: {"value": obs.values.get(n, math.nan),
                 "sigma": float(np.sqrt(obs.cov[i, i])) if obs.cov.size else math.nan}
             for i, n in enumerate(FEATURE_NAMES)}
    common = dict(level=level, ca_free=ca is None, observed=obs_d, features_used=names,
                  fidelity=fidelity or {}, model_error=model_error.to_dict() if model_error
                  else {}, n_simulations=int(n_simulations), library=lib)
    ca_ref = cas[0] if ca is not None else float(np.exp(np.mean(np.log(cas))))
    if obs.regime != "flapping":
        lo, hi = _regime_range(base, obs.regime, ca_ref if ca is not None else cas[len(cas) // 2])
        return InferenceResult(regime=obs.regime, reason=obs.reason, ev=math.nan, ev_lo=lo,
                               ev_hi=hi, ca=ca_ref, ca_lo=ca_ref, ca_hi=ca_ref, posterior=None,
                               identifiability="", ridge=(), physical={}, emulator_loo={},
                               notes=("regime boundaries are known to the library's E_V "
                                      "spacing and depend on the mesh (n_rings 8)",), **common)
    fl = base[base["regime"] == "flapping"]
    if len(fl) < 3:
        raise ValueError(f"only {len(fl)} library runs flap at these Ca: too few for an emulator")
    emu = Emulator(fl["ev"].to_numpy(), fl["ca"].to_numpy(), fl[list(FEATURE_NAMES)].to_numpy(),
                   FEATURE_NAMES)
    domain, bounds = _domain(base, cas)
    ev_grid = np.exp(np.linspace(np.log(base["ev"].min()), np.log(base["ev"].max()), n_ev))
    ca_grid = (np.array(cas) if ca is not None
               else np.exp(np.linspace(np.log(cas[0]), np.log(cas[-1]), n_ca)))
    post = posterior_grid(emu, obs, names, ev_grid, ca_grid, model_error=model_error,
                          domain=domain)
    med, lo, hi = credible_interval(post.ev, post.ev_marginal, level)
    if ca is None:
        cmed, clo, chi = credible_interval(post.ca, post.ca_marginal, level)
    else:
        cmed = clo = chi = ca_ref
    notes, ident, ridge = [], "", ()
    flap_lo = min(b[0] for b in bounds.values())
    flap_hi = max(b[1] for b in bounds.values())
    if math.log(hi / lo) > 0.8 * math.log(flap_hi / flap_lo):
        ident = (f"E_V is not pinned: the {100 * level:g} % interval spans most of the "
                 f"flapping range ({flap_lo:.3g}-{flap_hi:.3g})")
    if ca is None:
        ridge, rho = _ridge(post)
        if ridge and math.isfinite(rho) and abs(rho) > 0.6:
            ident = ((ident + "; ") if ident else "") + (
                f"E_V and Ca are not separated (posterior correlation of their logs "
                f"{rho:+.2f}; ridge E_V ~ Ca^{ridge[0]:.2g})")
    # how well the best grid point fits: chi^2 of the features there
    j = np.unravel_index(np.argmax(post.log_like), post.log_like.shape)
    idx = [FEATURE_NAMES.index(n) for n in names]
    e_b, c_b = post.ev[j[1]], post.ca[j[0]]
    m_b = emu.predict([e_b], [c_b])[0, idx]
    v_b = emu.error([e_b], [c_b])[0, idx] ** 2
    if model_error is not None:
        v_b = v_b + np.array([model_error.sigma(n, m) ** 2 for n, m in zip(names, m_b)])
    r_b = obs.vector(names) - m_b
    chi2 = float(r_b @ np.linalg.solve(obs.covariance(names) + np.diag(v_b), r_b))
    from scipy.stats import chi2 as _chi2

    p_fit = float(_chi2.sf(chi2, len(names)))
    if p_fit < 0.01:
        notes.append(f"poor fit: the best library point leaves chi^2 = {chi2:.3g} for "
                     f"{len(names)} features (p = {p_fit:.2g}): the record is not one the "
                     "model at this mesh produces within its errors")
    loo = {n: float(np.sqrt(np.nanmean(emu.loo[:, i] ** 2))) for i, n in enumerate(FEATURE_NAMES)}
    phys = {}
    if conditions is not None:
        rng = np.random.default_rng(rng)
        flat = post.density.ravel()
        pick = rng.choice(flat.size, size=20000, p=flat)
        E, C = np.meshgrid(post.ev, post.ca)
        # jitter within the grid cell (log-uniform), so draws are not stuck on nodes
        dle = np.log(post.ev[1] / post.ev[0]) if post.ev.size > 1 else 0.0
        ev_d = E.ravel()[pick] * np.exp(rng.uniform(-0.5, 0.5, pick.size) * dle)
        ca_d = C.ravel()[pick]
        phys = physical_intervals(conditions, ev_d, ca_d, level=level, rng=rng)
    return InferenceResult(regime="flapping", reason="", ev=med, ev_lo=lo, ev_hi=hi, ca=cmed,
                           ca_lo=clo, ca_hi=chi, posterior=post, identifiability=ident,
                           ridge=tuple(ridge), physical=phys, emulator_loo=loo,
                           notes=tuple(notes), **common)


def infer(table: pd.DataFrame, *, ca: float | None = 0.01, library: SimLibrary | None = None,
          design: LibraryDesign | None = None, names: Sequence[str] = DEFAULT_FEATURES,
          level: float = 0.9, model_error_scale: float = 3.0,
          conditions: PhysicalConditions | None = None, shear_rate_per_s: float | None = None,
          radius_m: float | None = None, t_min: float | None = None, t_max: float | None = None,
          executor=None, max_workers: int = 1, progress: bool = False,
          rng=None) -> InferenceResult:
    """Posterior over E_V (at ``ca``) or over (E_V, Ca) (``ca=None``) from a kappa table.

    Parameters
    ----------
    table : DataFrame
        A kappa table (see :func:`series_from_table`).
    ca : float or None
        Ca of the experiment; None for the joint posterior over the library's Ca.
        A Ca outside the library's grid adds a row of simulations at that Ca.
    library : SimLibrary, optional
        The cache (default :func:`sheetlab.simlibrary.default_root`).
    design : LibraryDesign, optional
    names : features used by the likelihood.
    level : float
        Credible level of the intervals.
    model_error_scale : float
        Multiplies the mesh difference (3: the error against h -> 0).
    conditions : PhysicalConditions, optional
        With it, K_B, G (and E) intervals.
    shear_rate_per_s, radius_m : float, optional
        To read ``time_s`` and ``kappa_per_m`` columns (default from ``conditions``).
    t_min, t_max : float, optional
        Strain window of the record.
    executor, max_workers : where missing simulations run (:meth:`SimLibrary.ensure`).
    """
    library = library or SimLibrary()
    design = design or LibraryDesign()
    if conditions is not None:
        shear_rate_per_s = shear_rate_per_s or conditions.shear_rate_per_s[0]
        radius_m = radius_m or conditions.radius_m[0]
    x, y, err = series_from_table(table, shear_rate_per_s=shear_rate_per_s, radius_m=radius_m,
                                  t_min=t_min, t_max=t_max)
    obs = features(x, y, rng=rng)
    if err is not None and obs.regime == "flapping":
        pass  # the fit's residual scatter already holds the per-frame noise
    if ca is not None and ca <= 0:
        raise ValueError(f"Ca must be > 0, got {ca}")
    cas = list(design.ca_grid)
    if ca is not None and not any(math.isclose(c, ca, rel_tol=1e-9) for c in cas):
        cas = [float(ca)]
    elif ca is not None:
        cas = [c for c in cas if math.isclose(c, ca, rel_tol=1e-9)]
    grid = design.grid(cas)
    checks = design.checks()
    settings = grid + [s for pair in checks for s in pair]
    entries = library.ensure(settings, executor=executor, max_workers=max_workers,
                             progress=progress)
    lib = library_features(entries[:len(grid)], design, library)
    chk = library_features(entries[len(grid):], design, library)
    me = model_error_from_pairs(chk.iloc[0::2].reset_index(drop=True),
                                chk.iloc[1::2].reset_index(drop=True), scale=model_error_scale,
                                coarse_n_rings=design.n_rings, fine_n_rings=design.check_n_rings)
    return infer_features(obs, lib, ca=ca, model_error=me, names=names, level=level,
                          conditions=conditions, fidelity=design.fidelity(),
                          n_simulations=len({e.key for e in entries}), rng=rng)
