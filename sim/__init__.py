"""sim: regularized-Stokeslet simulation of a triangulated elastic sheet in shear flow.

Nondimensional throughout: lengths in disk radii *a*, time in ``1/gamma_dot``,
viscosity 1, forces in ``eta gamma_dot a**2``. See :mod:`sim.params`.

The data path: parameters (:mod:`~sim.params`) -> mesh (:mod:`~sim.mesh`) ->
forces (:mod:`~sim.elasticity`) -> velocities (:mod:`~sim.hydro`,
:mod:`~sim.model`) -> trajectory (:mod:`~sim.integrators`, :mod:`~sim.rkc`,
:mod:`~sim.run`) -> observables (:mod:`~sim.observables`) and laser
intersections (:mod:`~sim.laser`).
"""

import importlib

#: public name -> submodule; loaded on first use (PEP 562), so ``import sim`` and
#: ``import sim.params`` are cheap and ``sheetlab --help`` does not start numba.
_EXPORTS = {
    "Mesh": "mesh", "disk_mesh": "mesh", "rectangle_mesh": "mesh",
    "SheetParams": "params", "SimConfig": "params",
    "stokeslet_velocity": "hydro", "stokeslet_velocity_at": "hydro",
    "mobility_matrix": "hydro", "default_epsilon": "hydro", "StokesletEvaluator": "hydro",
    "rigid_disk_drag": "validation",
    "elastic_forces": "elasticity", "elastic_energy": "elasticity",
    "stretching_energy": "elasticity", "bending_energy": "elasticity",
    "initial_shape": "initial", "SheetModel": "model", "SimpleShear": "model",
    "observables": "observables", "run_simulation": "run", "MemoryWriter": "run",
    "SimError": "errors", "SimulationBlowup": "errors", "InstabilityError": "errors",
    "LaserSheet": "laser", "intersect_mesh": "laser",
}

__all__ = list(_EXPORTS)


def __getattr__(name: str):
    try:
        mod = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'sim' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(f".{mod}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
