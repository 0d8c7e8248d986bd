"""sim: regularized-Stokeslet simulation of a triangulated elastic sheet in shear flow.

Nondimensional throughout: lengths in disk radii *a*, time in ``1/gamma_dot``,
viscosity 1, forces in ``eta gamma_dot a**2``. See :mod:`sim.params`.
"""

from .mesh import Mesh, disk_mesh, rectangle_mesh
from .params import SheetParams, SimConfig

__all__ = ["Mesh", "disk_mesh", "rectangle_mesh", "SheetParams", "SimConfig"]
