"""Physical conditions <-> the simulator's dimensionless numbers.

A disk of Young modulus *E*, thickness *h*, Poisson ratio *nu* and radius *a*
in a fluid of viscosity *eta* and density *rho* sheared at rate *gamma_dot*:

- bending stiffness  ``K_B = E h**3 / (12 (1 - nu**2))``        [N m]
- 2-D shear modulus  ``G   = E h / (2 (1 + nu))``               [N/m]
- elasto-viscous no. ``E_V = eta gamma_dot a**3 / K_B``
- capillary number   ``Ca  = eta gamma_dot a / G``
- Reynolds number    ``Re  = rho gamma_dot a**2 / eta``

The simulator assumes Stokes flow, so :func:`conditions` warns with
:class:`ReynoldsWarning` when ``Re`` exceeds ``re_max`` (default 0.1). Note that
the paper's own set-up reaches Re ~ 1 at its highest shear rates (E_V = 47
needs Re ~ 1.2): the warning is then a true statement about the experiment.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass

__all__ = [
    "Material", "Fluid", "Conditions", "ReynoldsWarning", "conditions",
    "shear_rate_for_ev", "PAPER_MATERIAL", "PAPER_FLUID", "RE_MAX",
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
