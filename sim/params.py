"""Validated, frozen parameter sets for the simulator.

Everything inside :mod:`sim` is nondimensional: lengths in disk radii *a*,
time in ``1/gamma_dot``, viscosity ``eta = 1``, forces in ``eta gamma_dot a**2``.
A sheet is then set by two numbers:

- ``ca = eta gamma_dot a / G``   (capillary number, in-plane stretching),
- ``ev = eta gamma_dot a**3 / K_B`` (elasto-viscous number, bending).

In these units the neo-Hookean energy carries the factor ``1/ca`` and the
dihedral bending energy the factor ``kb_ratio / ev`` (``k_b = 1.09 K_B``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

from .ranges import RANGES, check, check_relations

__all__ = ["SheetParams", "SimConfig", "PERTURBATIONS", "INTEGRATOR_NAMES"]

PERTURBATIONS = RANGES["perturbation"].choices
#: The time integrators of :data:`sim.integrators.INTEGRATORS` (checked there).
INTEGRATOR_NAMES = RANGES["integrator"].choices




@dataclass(frozen=True)
class SheetParams:
    """Material of the sheet, in dimensionless form (ranges: :data:`sim.ranges.RANGES`).

    Parameters
    ----------
    ev : float
        Elasto-viscous number ``eta gamma_dot a^3 / K_B`` (> 0).
    ca : float
        Capillary number ``eta gamma_dot a / G`` (> 0).
    kb_ratio : float
        Dihedral constant over bending stiffness, ``k_b / K_B`` (the paper's 1.09).
    """

    ev: float
    ca: float
    kb_ratio: float = 1.09

    def __post_init__(self):
        for f in fields(self):  # ranges declared once, in sim.ranges
            object.__setattr__(self, f.name, check(f.name, getattr(self, f.name)))

    @property
    def stretch_coeff(self) -> float:
        """Prefactor of the neo-Hookean energy, ``1/ca``."""
        return 1.0 / self.ca

    @property
    def bend_coeff(self) -> float:
        """Dihedral constant in simulation units, ``kb_ratio/ev``."""
        return self.kb_ratio / self.ev


@dataclass(frozen=True)
class SimConfig:
    """One simulation run: mesh, regularization, integrator, initial shape, output.

    Every field's type and range is declared in :data:`sim.ranges.RANGES` and
    checked at construction (``ValueError`` naming the field and its range);
    ``dt`` and ``save_every`` must also be at least ``t_end * 1e-9``.

    Parameters
    ----------
    n_rings : int
        Disk mesh rings (>= 2); 12 is the paper's mesh.
    t_end : float
        Final time in strain units (> 0).
    dt : float
        Time step (> 0); for adaptive integrators the first step.
    integrator : str
        Name of a registered integrator (see :data:`sim.integrators.INTEGRATORS`).
    perturbation : str
        ``"flat"``, ``"random"`` (random out-of-plane node displacements of size
        ``amplitude``) or ``"c-shape"`` (``z = amplitude * y**2``).
    amplitude : float
        Size of the perturbation in units of *a* (>= 0).
    seed : int
        Seed for the random perturbation (recorded in outputs).
    save_every : float
        Strain units between saved frames (> 0).
    epsilon : float or None
        Stokeslet regularization; ``None`` means :func:`sim.default_epsilon`.
    tol : float or None
        Error tolerance for adaptive integrators; ``None`` for fixed steps.
    precision : {"float64", "float32"}
        Arithmetic of the Stokeslet sum (float32: about 2x faster, relative
        error ~3e-7 per evaluation, far below any step's error; docs/performance.md).
    free_surface : float or None
        Height (units of a, > 0) of a flat free surface above the initial sheet
        plane z = 0, modelled by image Stokeslets; ``None`` for free space.
    """

    n_rings: int = 12
    t_end: float = 50.0
    dt: float = 6e-5
    integrator: str = "euler"
    perturbation: str = "c-shape"
    amplitude: float = 1e-4
    seed: int = 0
    save_every: float = 0.5
    epsilon: float | None = None
    tol: float | None = None
    precision: str = "float64"
    free_surface: float | None = None

    def __post_init__(self):
        for f in fields(self):  # ranges declared once, in sim.ranges
            if f.name in RANGES:
                object.__setattr__(self, f.name, check(f.name, getattr(self, f.name)))
        check_relations(self.t_end, dt=self.dt, save_every=self.save_every)

    def as_dict(self) -> dict:
        return asdict(self)
