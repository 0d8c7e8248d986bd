"""The sheet's equation of motion: dX/dt = u_inf(X) + M(X) F(X).

No-slip material nodes move with the fluid: the background flow plus the
regularized-Stokeslet velocity of the elastic forces the sheet exerts on the
fluid. Nondimensional (a, 1/gamma_dot, eta = 1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .elasticity import elastic_forces
from .hydro import StokesletEvaluator, default_epsilon
from .mesh import Mesh
from .params import SheetParams

__all__ = ["SimpleShear", "SheetModel"]


@dataclass(frozen=True)
class SimpleShear:
    """Simple shear ``u = (rate * y, 0, 0)``: x flow, y gradient, z vorticity.

    A rigid body in it rotates about z at ``-rate/2`` (clockwise seen from +z).
    """

    rate: float = 1.0

    def add_velocity(self, points: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Add the background velocity at ``points`` (N, 3) to ``out`` (N, 3)."""
        out[:, 0] += self.rate * points[:, 1]
        return out

    def velocity(self, points: np.ndarray) -> np.ndarray:
        return self.add_velocity(points, np.zeros_like(points))


class SheetModel:
    """Right-hand side of the sheet dynamics, with its work arrays.

    Parameters
    ----------
    mesh : Mesh
        Reference mesh (sets the elastic reference state).
    params : SheetParams
        ``ev`` and ``ca``.
    epsilon : float, optional
        Stokeslet regularization; default :func:`sim.hydro.default_epsilon`.
    flow : SimpleShear, optional
        Background flow (unit simple shear by default).
    precision : {"float64", "float32"}
        Arithmetic of the Stokeslet sum (see :mod:`sim.hydro`).
    free_surface_z : float, optional
        Height of a flat free surface above the sheet (image Stokeslets,
        :func:`sim.hydro.free_surface_velocity_at`); ``None`` for free space.

    Notes
    -----
    ``rhs(t, y, out)`` is the hot path: elastic forces into a preallocated
    buffer, then the Stokeslet sum into ``out``, then the background flow; no
    allocation per call.
    """

    def __init__(self, mesh: Mesh, params: SheetParams, *, epsilon: float | None = None,
                 flow: SimpleShear | None = None, precision: str = "float64",
                 free_surface_z: float | None = None):
        self.mesh = mesh
        self.params = params
        self.epsilon = float(default_epsilon(mesh) if epsilon is None else epsilon)
        if not np.isfinite(self.epsilon) or self.epsilon <= 0:
            raise ValueError(f"epsilon must be finite and > 0, got {epsilon}")
        self.flow = SimpleShear() if flow is None else flow
        self._forces = np.zeros((mesh.n_nodes, 3))
        self.free_surface_z = free_surface_z
        self._stokeslet = StokesletEvaluator(mesh.n_nodes, self.epsilon, precision=precision,
                                             free_surface_z=free_surface_z)
        self.n_rhs = 0

    def forces(self, y: np.ndarray) -> np.ndarray:
        """Elastic forces on the fluid at configuration ``y`` (a fresh array)."""
        return elastic_forces(y, self.mesh, self.params).copy()

    def rhs(self, t: float, y: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Node velocities at configuration ``y`` (N, 3), written into ``out``."""
        elastic_forces(y, self.mesh, self.params, out=self._forces)
        self._stokeslet(y, self._forces, out)
        self.flow.add_velocity(y, out)
        self.n_rhs += 1
        return out

    def velocity(self, y: np.ndarray, t: float = 0.0) -> np.ndarray:
        """Node velocities at ``y`` (a fresh array)."""
        return self.rhs(t, y, np.empty_like(y))
