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

__all__ = ["SheetParams", "SimConfig", "PERTURBATIONS", "SHAPES", "INTEGRATOR_NAMES",
           "DEFAULT_DT", "DEFAULT_TOL", "DEFAULT_DAMPING", "EXPLICIT_TOL_DAMPING"]

PERTURBATIONS = RANGES["perturbation"].choices
SHAPES = RANGES["shape"].choices
#: The time integrators of :data:`sim.integrators.INTEGRATORS` (checked there).
INTEGRATOR_NAMES = RANGES["integrator"].choices

#: Step (first step for adaptive integrators) when ``SimConfig.dt`` is None.
DEFAULT_DT = {"euler": 6e-5, "heun": 6e-5, "rkc": 1e-3}

#: Tolerance when ``SimConfig.tol`` is None: RKC at 7.5e-5 with damping 2 keeps Δz
#: and κ within 0.31 % of their range over flapping (tests/test_rkc_sheet.py, slow test).
DEFAULT_TOL = {"rkc": 7.5e-5}

#: RKC's damping with the default tolerance: the pair (7.5e-5, 2) has the error of
#: (1e-4, 10), the earlier default, at E_V = 10, 47 and 200 with 6-10 % fewer
#: evaluations (docs/performance.md, "Fewer evaluations: fourth order and damping").
DEFAULT_DAMPING = 2.0

#: RKC's damping with an explicit tolerance: the value every stored result
#: (docs/results/) and every resumable sweep table was made with, and the robust
#: one when a step is forced (it damps the stiff in-plane modes far more).
EXPLICIT_TOL_DAMPING = 10.0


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
    dt : float or None
        Time step (> 0); for adaptive integrators the first step. ``None``
        (default): :data:`DEFAULT_DT` of the integrator (the paper's 6e-5 for
        ``euler`` and ``heun``, a first step of 1e-3 for ``rkc``).
    integrator : str
        Name of a registered integrator (see :data:`sim.integrators.INTEGRATORS`).
        Default ``"rkc"`` at ``tol = 7.5e-5`` and damping 2: Δz and κ within
        1 % of their range against a tight reference over flapping (0.30 %;
        docs/performance.md, "Time integration" and "800 strain units") with
        ~50x fewer evaluations than ``euler`` at the paper's ``dt = 6e-5``,
        which ``integrator="euler", dt=6e-5`` reproduces.
    perturbation : str
        ``"flat"``, ``"random"`` (random out-of-plane node displacements of size
        ``amplitude``), ``"c-shape"`` (``z = amplitude * y**2``) or
        ``"c-shape-x"`` (``z = amplitude * x**2``: bent along the rectangle's length),
        in the reference frame (before ``orientation``).
    amplitude : float
        Size of the perturbation in units of *a* (>= 0).
    seed : int
        Seed for the random perturbation (recorded in outputs).
    save_every : float
        Strain units between saved frames (> 0).
    epsilon : float or None
        Stokeslet regularization; ``None`` means :func:`sim.default_epsilon`.
    tol : float or None
        Error tolerance for adaptive integrators (``rtol = atol = tol``, local
        error per strain unit). ``None`` (default) means :data:`DEFAULT_TOL`
        for ``rkc`` (resolved here, so it is recorded) and nothing for the
        fixed-step ``euler`` and ``heun``. Fixed-step RKC: pass
        ``integrator_options={"rtol": None, "atol": None}`` to
        :func:`sim.run.run_simulation`.
    damping : float or None
        RKC's damping ``epsilon`` (:class:`sim.rkc.RKC`; rkc only). ``None``
        (default): :data:`DEFAULT_DAMPING` (2) when ``tol`` is defaulted too, the
        pair with the fewest evaluations at equal error; :data:`EXPLICIT_TOL_DAMPING` (10)
        with an explicit ``tol``, the setting of every stored result. Resolved
        here, so it is recorded; a copy through :meth:`as_dict` keeps the
        resolved value (pass ``damping=None`` with a new ``tol`` to resolve it
        again). Fixed-step RKC (``integrator_options={"rtol": None, "atol": None}``)
        is most robust at damping 10: pass it (``damping=10``) when steps are forced.
    precision : {"float64", "float32"}
        Arithmetic of the Stokeslet sum (float32: faster, relative error ~3e-7
        per evaluation, far below any step's error, but a
        mode that grows from round-off, such as the tilt at E_V = 47, starts
        from a far larger seed; docs/performance.md).
    free_surface : float or None
        Height (units of a, > 0) of a flat free surface above the initial sheet
        plane z = 0, modelled by image Stokeslets; ``None`` for free space.
    shape : {"disk", "rectangle"}
        The sheet: the unit disk, or a rectangle of length 2 (so *a* is its
        half-length, as in the paper's tumbling validation) and width
        ``2 / aspect_ratio`` (:func:`sim.mesh.sheet_mesh`; ``n_rings`` sets the
        resolution, node spacing ``1 / n_rings`` in both cases).
    aspect_ratio : float
        Length over width of the rectangle (>= 1; ignored for the disk).
    triangulation : {"rings", "spiral"}
        How the disk is meshed (:func:`sim.mesh.sheet_mesh`): concentric rings
        (default) or a Vogel spiral with the same node count; ignored for the rectangle.
    orientation : (3,) tuple of float or None
        Rigid rotation of the initial sheet, angles in degrees ``(rx, ry, rz)``
        about the lab x, then y, then z axes (:mod:`sim.orientation`);
        ``None`` keeps it in the flow-gradient plane.
    """

    n_rings: int = 12
    t_end: float = 50.0
    dt: float | None = None
    integrator: str = "rkc"
    perturbation: str = "c-shape"
    amplitude: float = 1e-4
    seed: int = 0
    save_every: float = 0.5
    epsilon: float | None = None
    tol: float | None = None
    damping: float | None = None
    precision: str = "float64"
    free_surface: float | None = None
    shape: str = "disk"
    aspect_ratio: float = 2.0
    orientation: tuple | None = None
    triangulation: str = "rings"

    def __post_init__(self):
        # the integrator first: the defaults of dt and tol depend on it
        object.__setattr__(self, "integrator", check("integrator", self.integrator))
        if self.dt is None:
            object.__setattr__(self, "dt", DEFAULT_DT.get(self.integrator, 1e-3))
        tol_defaulted = self.tol is None
        if self.tol is None and self.integrator in DEFAULT_TOL:
            object.__setattr__(self, "tol", DEFAULT_TOL[self.integrator])
        if self.integrator == "rkc":
            if self.damping is None:
                object.__setattr__(self, "damping", DEFAULT_DAMPING if tol_defaulted
                                   else EXPLICIT_TOL_DAMPING)
        elif self.damping is not None:
            raise ValueError(f"damping applies to the rkc integrator only, not "
                             f"{self.integrator!r}")
        for f in fields(self):  # ranges declared once, in sim.ranges
            if f.name in RANGES:
                object.__setattr__(self, f.name, check(f.name, getattr(self, f.name)))
        check_relations(self.t_end, dt=self.dt, save_every=self.save_every)
        if self.orientation is not None:
            from .orientation import check_orientation

            object.__setattr__(self, "orientation", check_orientation(self.orientation))

    def as_dict(self) -> dict:
        return asdict(self)
