"""The sheet's equation of motion, composed of parts: dX/dt = sum of velocity parts.

No-slip material nodes move with the fluid. The default model is

    dX/dt = u_inf(X) + M(X) F(X)

with two parts: the background flow (the imposed shear ``u_inf``, :class:`SimpleShear`) and
:class:`StokesletForces` (the regularized-Stokeslet velocity of the forces the
sheet exerts on the fluid; with a free surface, its image system is part of the
Stokeslet kernel, :class:`sim.hydro.StokesletEvaluator`). The forces are a list
of force terms (:class:`ElasticForces` by default). A new physical term is a new
object, not an edit of the core:

- a new *velocity* (e.g. a wall's image flow, a prescribed swirl): an object
  with ``add_velocity(t, y, out)`` in ``SheetModel(..., parts=[...])``;
- a new *force* on the fluid (e.g. gravity, an external torque): an object with
  ``add_forces(t, y, out)`` in ``SheetModel(..., forces=[...])``; it moves the
  sheet through the same Stokeslets.

Parts and force terms *add* into preallocated arrays: ``rhs(t, y, out)``
allocates nothing. The default model (elastic forces only, free space, simple
shear) runs its right-hand side as one compiled call (:mod:`sim._rhs_kernels`),
bit-identical to the parts called one by one. Nondimensional (a, 1/gamma_dot,
eta = 1).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from . import _elastic_kernels as _ek
from . import _rhs_kernels as _rk
from ._validate import finite_positive
from .hydro import StokesletEvaluator, default_epsilon
from .mesh import Mesh
from .params import SheetParams

__all__ = ["SimpleShear", "SheetModel", "VelocityPart", "ForceTerm", "StokesletForces",
           "ElasticForces"]


#: Fixed chunks of the elastic force sum (the same rounding for every thread count).
ELASTIC_CHUNKS = 4


class VelocityPart(Protocol):
    """A term of the node velocity: adds its velocity at ``y`` (N, 3) into ``out`` (N, 3)."""

    def add_velocity(self, t: float, y: np.ndarray, out: np.ndarray) -> None: ...


class ForceTerm(Protocol):
    """A force the sheet exerts on the fluid: adds it at ``y`` (N, 3) into ``out`` (N, 3)."""

    def add_forces(self, t: float, y: np.ndarray, out: np.ndarray) -> None: ...


@dataclass(frozen=True)
class SimpleShear:
    """Simple shear ``u = (rate * y, 0, 0)``: x flow, y gradient, z vorticity.

    A rigid body in it rotates about z at ``-rate/2`` (clockwise seen from +z).
    It is a :class:`VelocityPart` of the model (the background flow); another
    background flow is any object with the same ``add_velocity``.
    """

    rate: float = 1.0

    def add_velocity(self, t: float, y: np.ndarray, out: np.ndarray) -> None:
        """Add the background velocity at node positions ``y`` (N, 3) to ``out`` (N, 3)."""
        out[:, 0] += self.rate * y[:, 1]

    def velocity(self, points: np.ndarray) -> np.ndarray:
        """The background velocity at ``points`` (N, 3) (a fresh array)."""
        out = np.zeros_like(points)
        self.add_velocity(0.0, points, out)
        return out


def _state_and_out(y, out, n: int) -> np.ndarray:
    """Check ``out`` (writeable C-contiguous float64, (n, 3)); ``y`` as such an array."""
    shape = (n, 3)
    if (not isinstance(out, np.ndarray) or out.shape != shape or out.dtype != np.float64
            or not out.flags.c_contiguous or not out.flags.writeable):
        raise ValueError(f"out must be a writeable C-contiguous float64 array of shape {shape}")
    if not isinstance(y, np.ndarray) or y.dtype != np.float64 or not y.flags.c_contiguous:
        y = np.ascontiguousarray(y, dtype=np.float64)
    if y.shape != shape:
        raise ValueError(f"y must have shape {shape}, got {y.shape}")
    return y


class ElasticForces:
    """Stretching and bending forces of the sheet (:func:`sim.elasticity.elastic_forces`).

    The hot path runs the chunked kernels (:data:`ELASTIC_CHUNKS` fixed chunks of
    the triangles and hinges, summed in order), serial or on numba's threads as
    the Stokeslet evaluator it follows has chosen (:meth:`follow`); both give
    bit-identical forces.
    """

    def __init__(self, mesh: Mesh, params: SheetParams):
        self.mesh, self.params = mesh, params
        self._buf = np.zeros((mesh.n_nodes, 3))
        self._work = np.zeros((ELASTIC_CHUNKS, mesh.n_nodes, 3))
        self._evaluator: StokesletEvaluator | None = None

    def follow(self, evaluator: StokesletEvaluator) -> None:
        """Run parallel whenever ``evaluator`` last ran its Stokeslet sum parallel."""
        self._evaluator = evaluator

    def write_forces(self, t: float, y: np.ndarray, out: np.ndarray) -> None:
        """Write (not add) the forces into ``out``: the first term of a sum uses this."""
        m, p = self.mesh, self.params
        y = _state_and_out(y, out, m.n_nodes)
        par = self._evaluator is not None and self._evaluator.current_parallel
        kern = (_ek.elastic_forces_chunked_parallel if par
                else _ek.elastic_forces_chunked_serial)
        kern(y, m.triangles, m.ref_inv, m.ref_area, m.hinges, p.stretch_coeff,
             p.bend_coeff, self._work, out)

    def add_forces(self, t: float, y: np.ndarray, out: np.ndarray) -> None:
        self.write_forces(t, y, self._buf)
        out += self._buf


class StokesletForces:
    """Velocity of the force terms' sum through the regularized Stokeslets (with images).

    Parameters
    ----------
    evaluator : StokesletEvaluator
        The Stokeslet sum (precision, free-surface images) for the mesh's nodes.
    forces : sequence of ForceTerm
        Summed into one force array per call. A first term with a
        ``write_forces`` method writes instead of adding (no zeroing pass).
    """

    def __init__(self, evaluator: StokesletEvaluator, forces: Sequence[ForceTerm]):
        self.evaluator = evaluator
        self.forces = tuple(forces)
        n = evaluator.n_nodes
        self._f = np.zeros((n, 3))
        self._u = np.zeros((n, 3))
        self._write_first = bool(self.forces) and hasattr(self.forces[0], "write_forces")

    def total_forces(self, t: float, y: np.ndarray, out: np.ndarray) -> np.ndarray:
        """The summed force terms at ``y`` into ``out``."""
        terms = self.forces
        if self._write_first:
            terms[0].write_forces(t, y, out)
            terms = terms[1:]
        else:
            out.fill(0.0)
        for term in terms:
            term.add_forces(t, y, out)
        return out

    def write_velocity(self, t: float, y: np.ndarray, out: np.ndarray) -> None:
        """Write (not add) the velocity into ``out``: the first part of a sum uses this."""
        self.evaluator(y, self.total_forces(t, y, self._f), out)

    def add_velocity(self, t: float, y: np.ndarray, out: np.ndarray) -> None:
        self.evaluator(y, self.total_forces(t, y, self._f), self._u)
        out += self._u


class _OneCallRhs:
    """The default model's right-hand side as one compiled call (:mod:`sim._rhs_kernels`).

    Elastic forces, the pair-symmetric Stokeslet sum and the shear, with the
    evaluator's serial/parallel choice made for the whole call; the same kernels
    as the parts, in the same order, so the velocities are bit-identical.

    The first call checks that: numba's on-disk cache of the compiled call does not
    notice edits to the kernel files it calls (a stale cache after an upgrade), so
    the first call also runs ``reference`` (the parts) and, if the two differ in
    any bit, warns (``RuntimeWarning``) and sets ``disabled``: the model then uses
    the parts.
    """

    def __init__(self, mesh: Mesh, params: SheetParams, evaluator: StokesletEvaluator,
                 elastic: ElasticForces, rate: float, reference):
        n = mesh.n_nodes
        self.mesh, self.params, self.evaluator = mesh, params, evaluator
        self._reference = reference
        self.checked = False
        self.disabled = False
        self.rate = float(rate)
        self.precision = evaluator.precision
        dtype = np.float32 if self.precision == "float32" else np.float64
        eps = evaluator.epsilon
        self._eps2 = np.float32(eps * eps) if self.precision == "float32" else eps * eps
        self._f = np.zeros((n, 3))
        self._p = np.empty((3, n), dtype=dtype)
        self._fs = np.empty((3, n), dtype=dtype)
        self._ework = elastic._work
        self._swork, self._swork32 = evaluator.symmetric_work  # shared: one sum at a time
        self._shape = (n, 3)

    def __call__(self, y: np.ndarray, out: np.ndarray) -> None:
        y = _state_and_out(y, out, self._shape[0])
        self.evaluator.run_with_choice(self._run, y, out)
        if not self.checked:
            self.checked = True
            ref = self._reference(0.0, y, np.empty_like(out))
            if not np.array_equal(ref, out):
                warnings.warn("sim: the compiled one-call right-hand side differs from its "
                              "parts (a stale numba cache of sim._rhs_kernels?); using the "
                              "parts. Deleting sim/__pycache__ refreshes the cache.",
                              RuntimeWarning, stacklevel=3)
                self.disabled = True
                out[...] = ref

    def _run(self, parallel: bool, y: np.ndarray, out: np.ndarray) -> None:
        m, p = self.mesh, self.params
        if self.precision == "float32":
            _rk.sheet_rhs_f32(y, m.triangles, m.ref_inv, m.ref_area, m.hinges, p.stretch_coeff,
                              p.bend_coeff, self._ework, self._f, self._p, self._fs,
                              self._eps2, self._swork32, self._swork, parallel, out)
        else:
            _rk.sheet_rhs_f64(y, m.triangles, m.ref_inv, m.ref_area, m.hinges, p.stretch_coeff,
                              p.bend_coeff, self._ework, self._f, self._p, self._fs,
                              self._eps2, self._swork, parallel, out)
        out[:, 0] += self.rate * y[:, 1]       # the shear, as SimpleShear.add_velocity adds it


class SheetModel:
    """Right-hand side of the sheet dynamics: the sum of its velocity parts.

    Parameters
    ----------
    mesh : Mesh
        Reference mesh (sets the elastic reference state).
    params : SheetParams
        ``ev`` and ``ca``.
    epsilon : float, optional
        Stokeslet regularization; default :func:`sim.hydro.default_epsilon`.
    flow : VelocityPart, optional
        Background flow (unit :class:`SimpleShear` by default): any object with
        ``add_velocity(t, y, out)``.
    precision : {"float64", "float32"}
        Arithmetic of the Stokeslet sum (see :mod:`sim.hydro`).
    free_surface_z : float, optional
        Height of a flat free surface above the sheet (image Stokeslets,
        :func:`sim.hydro.free_surface_velocity_at`); ``None`` for free space.
    forces : sequence of ForceTerm, optional
        Extra forces on the fluid, added to the elastic forces.
    parts : sequence of VelocityPart, optional
        Extra velocity terms, added after the Stokeslet and background parts.

    Notes
    -----
    ``rhs(t, y, out)`` is the hot path: the first part writes ``out`` (the
    Stokeslet velocity of the elastic forces, written into a preallocated
    buffer), the others add into it; no allocation per call. With no extra
    forces or parts, in free space and simple shear (the default), it is one
    compiled call instead (``one_call``), bit-identical to :meth:`rhs_by_parts`
    for float64 ``y`` (a float32 ``y`` is cast to float64 first, where the parts
    would add the shear in float32). The choice is made here, from the
    arguments: the parts, the flow and the precision are fixed once the model is
    built.
    """

    def __init__(self, mesh: Mesh, params: SheetParams, *, epsilon: float | None = None,
                 flow: VelocityPart | None = None, precision: str = "float64",
                 free_surface_z: float | None = None, forces: Sequence[ForceTerm] = (),
                 parts: Sequence[VelocityPart] = ()):
        self.mesh = mesh
        self.params = params
        self.epsilon = finite_positive("epsilon",
                                       default_epsilon(mesh) if epsilon is None else epsilon)
        self.free_surface_z = free_surface_z
        self.elastic = ElasticForces(mesh, params)
        self.stokeslets = StokesletForces(
            StokesletEvaluator(mesh.n_nodes, self.epsilon, precision=precision,
                               free_surface_z=free_surface_z),
            [self.elastic, *forces])
        self.elastic.follow(self.stokeslets.evaluator)
        self.flow = SimpleShear() if flow is None else flow
        self.parts: tuple = (self.stokeslets, self.flow, *parts)
        self._rest = self.parts[1:]
        self.n_rhs = 0
        #: the one-call right-hand side, for the default composition only
        self.one_call = None
        evaluator = self.stokeslets.evaluator
        if (not forces and not parts and free_surface_z is None and evaluator.symmetric
                and type(self.flow) is SimpleShear):
            self.one_call = _OneCallRhs(mesh, params, evaluator, self.elastic, self.flow.rate,
                                        self.rhs_by_parts)

    def forces(self, y: np.ndarray) -> np.ndarray:
        """All forces on the fluid at configuration ``y`` (a fresh array)."""
        return self.stokeslets.total_forces(0.0, y, np.empty_like(y))

    def rhs(self, t: float, y: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Node velocities at configuration ``y`` (N, 3), written into ``out``."""
        if self.one_call is not None and not self.one_call.disabled:
            self.one_call(y, out)
        else:
            self.rhs_by_parts(t, y, out)
        self.n_rhs += 1
        return out

    def rhs_by_parts(self, t: float, y: np.ndarray, out: np.ndarray) -> np.ndarray:
        """:meth:`rhs` through the parts one by one (the reference of the one-call path)."""
        self.stokeslets.write_velocity(t, y, out)
        for part in self._rest:
            part.add_velocity(t, y, out)
        return out

    def velocity(self, y: np.ndarray, t: float = 0.0) -> np.ndarray:
        """Node velocities at ``y`` (a fresh array)."""
        return self.rhs(t, y, np.empty_like(y))
