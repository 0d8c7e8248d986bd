"""sim: regularized-Stokeslet simulation of a triangulated elastic sheet in shear flow.

Nondimensional throughout: lengths in disk radii *a*, time in ``1/gamma_dot``,
viscosity 1, forces in ``eta gamma_dot a**2``. See :mod:`sim.params`.

The data path: parameters (:mod:`~sim.params`) -> mesh (:mod:`~sim.mesh`) ->
forces (:mod:`~sim.elasticity`) -> velocities (:mod:`~sim.hydro`,
:mod:`~sim.model`) -> trajectory (:mod:`~sim.integrators`, :mod:`~sim.rkc`,
:mod:`~sim.run`) -> observables (:mod:`~sim.observables`) and laser
intersections (:mod:`~sim.laser`).
"""

from .elasticity import bending_energy, elastic_energy, elastic_forces, stretching_energy
from .hydro import (StokesletEvaluator, default_epsilon, mobility_matrix, rigid_disk_drag,
                    stokeslet_velocity, stokeslet_velocity_at)
from .initial import initial_shape
from .laser import LaserSheet, intersect_mesh
from .mesh import Mesh, disk_mesh, rectangle_mesh
from .model import SheetModel, SimpleShear
from .observables import observables
from .params import SheetParams, SimConfig
from .run import MemoryWriter, SimulationBlowup, run_simulation

__all__ = ["Mesh", "disk_mesh", "rectangle_mesh", "SheetParams", "SimConfig",
           "stokeslet_velocity", "stokeslet_velocity_at", "mobility_matrix", "default_epsilon",
           "rigid_disk_drag", "StokesletEvaluator", "elastic_forces", "elastic_energy",
           "stretching_energy", "bending_energy", "initial_shape", "SheetModel", "SimpleShear",
           "observables", "run_simulation", "MemoryWriter", "SimulationBlowup", "LaserSheet",
           "intersect_mesh"]
