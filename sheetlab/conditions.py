"""Physical conditions <-> the simulator's dimensionless numbers.

A disk of Young modulus *E*, thickness *h*, Poisson ratio *nu* and radius *a*
in a fluid of viscosity *eta* and density *rho* sheared at rate *gamma_dot*:

- bending stiffness  ``K_B = E h**3 / (12 (1 - nu**2))``        [N m]
- 2-D shear modulus  ``G   = E h / (2 (1 + nu))``               [N/m]
- elasto-viscous no. ``E_V = eta gamma_dot a**3 / K_B``
- capillary number   ``Ca  = eta gamma_dot a / G``
- Reynolds number    ``Re  = rho gamma_dot a**2 / eta``

:func:`estimate_conditions` takes every quantity with an optional one-sigma
uncertainty (:class:`sheetlab.uncertain.Quantity`), the material either as
(E, h, nu) or as (K_B, G), and returns a frozen :class:`ConditionsEstimate`
with E_V, Ca and Re and their propagated errors (first order; a Monte Carlo
check when an error is large). Given E_V and/or Ca as targets it solves for
the missing conditions instead (one unknown per target: the shear rate that
gives E_V, the radius, the viscosity, K_B and G, or E and h with nu known):
every relation is a product of powers, so the solve is linear in the logs.

The simulator assumes Stokes flow, so :func:`conditions` warns with
:class:`ReynoldsWarning` when ``Re`` exceeds ``re_max`` (default 0.1). Note that
the paper's own set-up reaches Re ~ 1 at its highest shear rates (E_V = 47
needs Re ~ 1.2): the warning is then a true statement about the experiment.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass

import numpy as np

__all__ = [
    "Material", "Fluid", "Conditions", "ReynoldsWarning", "conditions",
    "shear_rate_for_ev", "PAPER_MATERIAL", "PAPER_FLUID", "RE_MAX",
    "ConditionsEstimate", "estimate_conditions", "INPUT_NAMES",
]

#: Reynolds number above which :func:`conditions` warns (Stokes flow assumed).
RE_MAX = 0.1


class ReynoldsWarning(UserWarning):
    """The Reynolds number is not small: the Stokes-flow simulation may not apply."""


def _positive(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    return v


@dataclass(frozen=True)
class Material:
    """An elastic disk.

    Parameters
    ----------
    young_pa : float
        3-D Young modulus *E* [Pa].
    thickness_m : float
        Thickness *h* [m].
    poisson : float
        Poisson ratio *nu*, in (-1, 0.5].
    radius_m : float
        Disk radius *a* [m].
    """

    young_pa: float
    thickness_m: float
    poisson: float
    radius_m: float

    def __post_init__(self):
        for name in ("young_pa", "thickness_m", "radius_m"):
            object.__setattr__(self, name, _positive(name, getattr(self, name)))
        try:
            nu = float(self.poisson)
        except (TypeError, ValueError):
            raise ValueError(f"poisson must be a number, got {self.poisson!r}") from None
        if not (-1.0 < nu <= 0.5):
            raise ValueError(f"poisson must be in (-1, 0.5], got {self.poisson!r}")
        object.__setattr__(self, "poisson", nu)

    @property
    def bending_stiffness_n_m(self) -> float:
        """``K_B = E h^3 / (12 (1 - nu^2))`` [N m]."""
        return self.young_pa * self.thickness_m ** 3 / (12.0 * (1.0 - self.poisson ** 2))

    @property
    def shear_modulus_n_per_m(self) -> float:
        """2-D shear modulus ``G = E h / (2 (1 + nu))`` [N/m]."""
        return self.young_pa * self.thickness_m / (2.0 * (1.0 + self.poisson))


@dataclass(frozen=True)
class Fluid:
    """A Newtonian fluid: viscosity *eta* [Pa s] and density *rho* [kg/m^3]."""

    viscosity_pa_s: float
    density_kg_m3: float

    def __post_init__(self):
        for name in ("viscosity_pa_s", "density_kg_m3"):
            object.__setattr__(self, name, _positive(name, getattr(self, name)))


@dataclass(frozen=True)
class Conditions:
    """One experiment's dimensionless numbers and the scales behind them.

    Attributes
    ----------
    shear_rate_per_s : float
        Imposed shear rate *gamma_dot* [1/s].
    ev, ca, reynolds : float
        ``E_V``, ``Ca`` and ``Re`` (see the module docstring).
    bending_stiffness_n_m : float
        ``K_B`` [N m].
    shear_modulus_n_per_m : float
        ``G`` [N/m].
    radius_m : float
        Length scale *a* [m]; ``a * kappa`` is curvature in simulation units.
    time_scale_s : float
        ``1 / gamma_dot`` [s]: one strain unit of time.
    force_scale_n : float
        ``eta gamma_dot a^2`` [N], the simulator's force unit.
    """

    shear_rate_per_s: float
    ev: float
    ca: float
    reynolds: float
    bending_stiffness_n_m: float
    shear_modulus_n_per_m: float
    radius_m: float
    time_scale_s: float
    force_scale_n: float

    def as_dict(self) -> dict:
        return asdict(self)

    def sheet_params(self, kb_ratio: float = 1.09):
        """The matching :class:`sim.SheetParams` (``ev``, ``ca``, ``kb_ratio``)."""
        from sim.params import SheetParams

        return SheetParams(ev=self.ev, ca=self.ca, kb_ratio=kb_ratio)


def conditions(material: Material, fluid: Fluid, shear_rate_per_s: float, *,
               re_max: float = RE_MAX) -> Conditions:
    """Dimensionless numbers of a disk in shear flow.

    Parameters
    ----------
    material : Material
    fluid : Fluid
    shear_rate_per_s : float
        *gamma_dot* [1/s], > 0.
    re_max : float
        Warn (:class:`ReynoldsWarning`) when ``Re > re_max``.

    Returns
    -------
    Conditions
    """
    if not isinstance(material, Material) or not isinstance(fluid, Fluid):
        raise ValueError("conditions() needs a Material and a Fluid")
    gd = _positive("shear_rate_per_s", shear_rate_per_s)
    a, eta = material.radius_m, fluid.viscosity_pa_s
    kb, g = material.bending_stiffness_n_m, material.shear_modulus_n_per_m
    re = fluid.density_kg_m3 * gd * a ** 2 / eta
    if re > re_max:
        warnings.warn(f"Reynolds number {re:.3g} > {re_max:g}: inertia is not negligible "
                      "and the Stokes-flow simulation may not apply", ReynoldsWarning,
                      stacklevel=2)
    return Conditions(shear_rate_per_s=gd, ev=eta * gd * a ** 3 / kb, ca=eta * gd * a / g,
                      reynolds=re, bending_stiffness_n_m=kb, shear_modulus_n_per_m=g,
                      radius_m=a, time_scale_s=1.0 / gd, force_scale_n=eta * gd * a ** 2)


def shear_rate_for_ev(material: Material, fluid: Fluid, ev: float) -> float:
    """The shear rate [1/s] that gives elasto-viscous number *ev*: ``ev K_B / (eta a^3)``."""
    if not isinstance(material, Material) or not isinstance(fluid, Fluid):
        raise ValueError("shear_rate_for_ev() needs a Material and a Fluid")
    ev = _positive("ev", ev)
    return ev * material.bending_stiffness_n_m / (fluid.viscosity_pa_s * material.radius_m ** 3)


#: The paper's silicone-elastomer disk (E ~ 370 kPa, h ~ 180 um, nu ~ 0.5, a ~ 11.4 mm).
PAPER_MATERIAL = Material(young_pa=370e3, thickness_m=180e-6, poisson=0.5, radius_m=11.4e-3)
#: The paper's glycerol (eta ~ 1 Pa s, rho ~ 1.2e3 kg/m^3).
PAPER_FLUID = Fluid(viscosity_pa_s=1.0, density_kg_m3=1.2e3)


# --------------------------------------------------------------------------- with uncertainties

#: What :func:`estimate_conditions` takes (SI units, in the names).
INPUT_NAMES = ("viscosity_pa_s", "shear_rate_per_s", "radius_m", "density_kg_m3", "young_pa",
               "thickness_m", "poisson", "bending_stiffness_n_m", "shear_modulus_n_per_m")
#: What it returns beside the inputs.
OUTPUT_NAMES = ("ev", "ca", "reynolds", "bending_stiffness_n_m", "shear_modulus_n_per_m")
_TARGETS = ("ev", "ca")
_BASE = ("viscosity_pa_s", "shear_rate_per_s", "radius_m")


@dataclass(frozen=True)
class ConditionsEstimate:
    """E_V, Ca, Re and every condition behind them, each with its uncertainty.

    Attributes
    ----------
    quantities : dict of str -> Estimate
        Every input, every solved condition, ``bending_stiffness_n_m``,
        ``shear_modulus_n_per_m``, ``ev``, ``ca`` and ``reynolds`` (SI units;
        NaN where it cannot be formed, e.g. Re without a density).
    given : tuple of str
        The names that were inputs (targets ``ev``/``ca`` included).
    solved : tuple of str
        The conditions solved for from the targets.
    mc_samples : int
        Monte Carlo draws used for the check (0: not run).
    seed : int or None
        Seed of the Monte Carlo draws.
    notes : tuple of str
        Caveats: Re not small, first-order error off the Monte Carlo one.
    """

    quantities: dict
    given: tuple[str, ...]
    solved: tuple[str, ...]
    mc_samples: int
    seed: int | None
    notes: tuple[str, ...] = ()

    @property
    def ev(self):
        return self.quantities["ev"]

    @property
    def ca(self):
        return self.quantities["ca"]

    @property
    def reynolds(self):
        return self.quantities["reynolds"]

    def __getitem__(self, name: str):
        return self.quantities[name]

    def sheet_params(self, kb_ratio: float = 1.09):
        """The matching :class:`sim.SheetParams` at the central values."""
        from sim.params import SheetParams

        return SheetParams(ev=self.ev.value, ca=self.ca.value, kb_ratio=kb_ratio)

    def to_dict(self) -> dict:
        return {"quantities": {k: v.as_dict() for k, v in self.quantities.items()},
                "given": list(self.given), "solved": list(self.solved),
                "mc_samples": self.mc_samples, "seed": self.seed, "notes": list(self.notes)}


def _mode(names: set[str]) -> str:
    ehnu = names & {"young_pa", "thickness_m", "poisson"}
    direct = names & {"bending_stiffness_n_m", "shear_modulus_n_per_m"}
    if ehnu and direct:
        raise ValueError("give the material as young_pa, thickness_m, poisson or as "
                         "bending_stiffness_n_m, shear_modulus_n_per_m, not both")
    if ehnu and "poisson" not in names:
        raise ValueError("a material given by young_pa and thickness_m needs poisson")
    return "ehnu" if ehnu else "direct"


def _log_vars(mode: str) -> tuple[str, ...]:
    mat = ("young_pa", "thickness_m") if mode == "ehnu" else ("bending_stiffness_n_m",
                                                               "shear_modulus_n_per_m")
    return _BASE + mat


# ln(target) = row . ln(vars) + const(nu)
_ROWS = {"direct": {"ev": (1, 1, 3, -1, 0), "ca": (1, 1, 1, 0, -1)},
         "ehnu": {"ev": (1, 1, 3, -1, -3), "ca": (1, 1, 1, -1, -1)}}


def _const(mode: str, target: str, nu):
    if mode == "direct":
        return 0.0
    return np.log(12.0 * (1.0 - nu ** 2)) if target == "ev" else np.log(2.0 * (1.0 + nu))


def _plan(given: set[str], targets: tuple[str, ...]) -> tuple[str, tuple[str, ...], tuple]:
    """The material mode, the unknowns to solve for, and the outputs left undefined."""
    mode = _mode(given)
    lv = _log_vars(mode)
    unknown = [v for v in lv if v not in given]
    undefined = []
    if mode == "direct":  # K_B enters only E_V and G only Ca
        for v, t in (("bending_stiffness_n_m", "ev"), ("shear_modulus_n_per_m", "ca")):
            if v in unknown and t not in targets:
                unknown.remove(v)
                undefined.append(t)
    if not targets and unknown:
        raise ValueError(f"{', '.join(unknown)} missing (or give a target ev or ca to solve "
                         "for it)")
    if len(undefined) == 2:
        raise ValueError("the material is missing (young_pa, thickness_m, poisson or "
                         "bending_stiffness_n_m, shear_modulus_n_per_m)")
    if len(unknown) != len(targets):
        need = ", ".join(unknown) or "nothing"
        have = " and ".join(targets) or "no target"
        raise ValueError(f"{have} cannot fix {need}: give one target (ev, ca) per missing "
                         f"condition ({len(unknown)} missing)")
    if unknown:
        a = np.array([[_ROWS[mode][t][lv.index(u)] for u in unknown] for t in targets], float)
        if abs(np.linalg.det(a)) < 1e-12:
            raise ValueError(f"{' and '.join(unknown)} enter E_V and Ca in the same "
                             "combination: give one of them")
    return mode, tuple(unknown), tuple(undefined)


def _evaluate(x: dict, mode: str, unknown: tuple[str, ...], targets: tuple[str, ...],
              undefined: tuple[str, ...]) -> dict:
    """Every quantity (arrays over samples) from the inputs and targets."""
    lv = _log_vars(mode)
    n = next(iter(x.values())).shape
    nu = x.get("poisson", np.zeros(n))
    logs = {}
    with np.errstate(invalid="ignore", divide="ignore"):
        for v in lv:
            if v in x:
                logs[v] = np.log(x[v])
        if unknown:
            a = np.array([[_ROWS[mode][t][lv.index(u)] for u in unknown] for t in targets],
                         float)
            rhs = []
            for t in targets:
                r = np.log(x[t]) - _const(mode, t, nu)
                for j, v in enumerate(lv):
                    if v in logs:
                        r = r - _ROWS[mode][t][j] * logs[v]
                rhs.append(r)
            sol = np.linalg.solve(a, np.vstack(rhs))
            for u, row in zip(unknown, sol):
                logs[u] = row
        out = {v: np.exp(logs[v]) if v in logs else np.full(n, np.nan) for v in lv}
        out.update({k: x[k] for k in x if k not in out})
        eta, gd, a_ = out["viscosity_pa_s"], out["shear_rate_per_s"], out["radius_m"]
        if mode == "ehnu":
            e, h = out["young_pa"], out["thickness_m"]
            out["bending_stiffness_n_m"] = e * h ** 3 / (12.0 * (1.0 - nu ** 2))
            out["shear_modulus_n_per_m"] = e * h / (2.0 * (1.0 + nu))
        kb, g = out["bending_stiffness_n_m"], out["shear_modulus_n_per_m"]
        out["ev"] = eta * gd * a_ ** 3 / kb if "ev" not in undefined else np.full(n, np.nan)
        out["ca"] = eta * gd * a_ / g if "ca" not in undefined else np.full(n, np.nan)
        rho = x.get("density_kg_m3", np.full(n, np.nan))
        out["reynolds"] = rho * gd * a_ ** 2 / eta
    return out


def _valid(x: dict) -> np.ndarray:
    ok = np.ones(next(iter(x.values())).shape, dtype=bool)
    for k, v in x.items():
        ok &= (v > -1.0) & (v <= 0.5) if k == "poisson" else v > 0
    return ok


def estimate_conditions(*, ev=None, ca=None, monte_carlo: bool | str = "auto",
                        n_samples: int | None = None, seed: int | None = 0,
                        re_max: float = RE_MAX, **conditions_) -> ConditionsEstimate:
    """E_V, Ca, Re with uncertainties, or the conditions that give a target E_V/Ca.

    Parameters
    ----------
    ev, ca : Quantity, float, (value, err) or str, optional
        Targets: when given, the missing conditions are solved for (one per
        target); otherwise they are computed.
    **conditions_ : Quantity, float, (value, err) or str
        Any of :data:`INPUT_NAMES` (SI units: ``viscosity_pa_s``,
        ``shear_rate_per_s``, ``radius_m``, ``density_kg_m3``, ``young_pa``,
        ``thickness_m``, ``poisson``, ``bending_stiffness_n_m``,
        ``shear_modulus_n_per_m``), each with an optional one-sigma error.
        The material is (young_pa, thickness_m, poisson) or (K_B, G);
        ``density_kg_m3`` only enters Re.
    monte_carlo : bool or "auto"
        Check the first-order errors by Monte Carlo (``"auto"``: when some
        relative error exceeds :data:`sheetlab.uncertain.MC_REL_THRESHOLD`).
    n_samples : int, optional
        Monte Carlo draws (default :data:`sheetlab.uncertain.MC_SAMPLES`).
    seed : int or None
        Seed of the draws (recorded in the result).
    re_max : float
        A note when Re exceeds it (Stokes flow is assumed).

    Returns
    -------
    ConditionsEstimate

    Raises
    ------
    ValueError
        An unknown name, a value out of its domain, a material given both
        ways, or targets that do not fix the missing conditions.
    """
    from .uncertain import MC_SAMPLES, Quantity, propagate

    bad = sorted(set(conditions_) - set(INPUT_NAMES))
    if bad:
        raise ValueError(f"unknown condition {bad[0]!r} (known: {', '.join(INPUT_NAMES)})")
    q = {k: Quantity.of(v, name=k) for k, v in conditions_.items() if v is not None}
    targets = tuple(t for t, v in (("ev", ev), ("ca", ca)) if v is not None)
    for t, v in (("ev", ev), ("ca", ca)):
        if v is not None:
            q[t] = Quantity.of(v, name=t)
    for k, v in q.items():
        if k == "poisson":
            if not -1.0 < v.value <= 0.5:
                raise ValueError(f"poisson must be in (-1, 0.5], got {v.value:g}")
        elif not v.value > 0:
            raise ValueError(f"{k} must be > 0, got {v.value:g}")
    mode, unknown, undefined = _plan(set(q) - set(_TARGETS), targets)
    for need in _BASE:
        if need not in q and need not in unknown:
            raise ValueError(f"{need} is missing")
    res, n_mc = propagate(lambda x: _evaluate(x, mode, unknown, targets, undefined), q,
                          valid=_valid, monte_carlo=monte_carlo,
                          n_samples=n_samples or MC_SAMPLES, rng=seed)
    notes = []
    re = res["reynolds"].value
    if math.isfinite(re) and re > re_max:
        notes.append(f"Reynolds number {re:.3g} > {re_max:g}: inertia is not negligible and "
                     "the Stokes-flow simulation may not apply")
    for k in ("ev", "ca", *unknown):
        e = res[k]
        if not (n_mc and math.isfinite(e.err_mc) and e.err > 0):
            continue
        # the spread, or either side of the 68 % interval, 20 % off the linear error
        widths = (e.err_mc, e.hi_mc - e.value, e.value - e.lo_mc)
        if max(abs(w / e.err - 1.0) for w in widths) > 0.2:
            notes.append(f"{k}: the first-order error {e.err:.3g} misses the Monte Carlo "
                         f"spread (68% interval {e.lo_mc:.4g} to {e.hi_mc:.4g}, std "
                         f"{e.err_mc:.3g}): quote the interval")
    return ConditionsEstimate(quantities=res, given=tuple(q), solved=unknown, mc_samples=n_mc,
                              seed=seed, notes=tuple(notes))
