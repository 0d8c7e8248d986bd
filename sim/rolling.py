"""The rolling flat disk and its out-of-plane linearization (for Floquet analysis).

Base state
----------
A flat disk (z = 0) in the shear plane stays flat (z -> -z symmetry): it rolls
about z, stretched slightly by the flow (the in-plane prestress). In the lab
frame its shape is steady and only the material turns, so the state repeats
up to a relabelling of the nodes: the ring mesh (:func:`sim.mesh.disk_mesh`)
maps onto itself under a turn of 2 pi / 8, and after ``tau = T / 8`` the node
``i`` stands where node ``perm[i]`` stood at ``t0`` (``T`` the material
period; 4 pi for a rigid disk). :func:`rolling_base_state` integrates the
in-plane dynamics from the reference disk until the transient has decayed,
measures ``tau`` from the marker node's angle, checks the relabelling
(``defect``), and keeps the trajectory over the window (a cubic spline
gives the states the exponential midpoint rule of :mod:`sim.floquet` needs).

Linearization
-------------
At linear order about a flat state ``X`` the out-of-plane displacements
``z`` decouple from the in-plane ones and obey ``dz/dt = J(X) z`` with::

    J = -M_zz H_zz + C,
    M_zz[i, j] = (r^2 + 2 eps^2) / (8 pi (r^2 + eps^2)^1.5)      (in-plane r = x_i - x_j)
    C z|_i     = sum_j g_ij (z_i - z_j),  g_ij = (f_j . r_ij) / (8 pi (r^2 + eps^2)^1.5)

``f`` the base state's in-plane elastic forces (the Stokeslet's ``(f.r) r_z``
term) and ``H_zz`` the elastic energy's z-Hessian at ``X``: per triangle
``coeff A0 D S D^T`` with ``S = I - C0^{-1} / det C0`` (``C0`` the in-plane
Cauchy--Green tensor; the neo-Hookean tension, zero on the reference) and per
hinge ``k_b g g^T`` with ``g`` the jump of the in-plane gradient of the
piecewise-linear ``z`` across the edge (``1 - cos theta = |g|^2 / 2``).
:func:`z_jacobian` assembles it; :func:`z_jacobian_fd` takes it column by
column from the full model by a one-sided difference (exact to
``O(delta^2)`` by the symmetry), the reference the tests compare with.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse
from scipy.interpolate import CubicSpline

from ._rolling_kernels import zz_mobility_and_prestress
from .elasticity import elastic_forces
from .floquet import PeriodMap, exponential_midpoint_steps
from .hydro import default_epsilon
from .mesh import Mesh
from .model import SheetModel
from .params import SheetParams, SimConfig
from .plate import bending_hessian, poisson_correction
from .run import MemoryWriter, run_simulation

__all__ = [
    "SECTORS",
    "RollingBase",
    "rigid_modes",
    "rolling_base_state",
    "rolling_period_map",
    "sector_permutation",
    "z_jacobian",
    "z_jacobian_fd",
]

#: The ring mesh's rotational symmetry order (ring k has 8 k nodes).
SECTORS = 8


def sector_permutation(mesh: Mesh, turns: int = 1) -> np.ndarray:
    """Relabelling of a clockwise turn by ``turns * 2 pi / 8``.

    Returns ``perm`` (N,) with ``R points[i] == points[perm[i]]``, ``R`` the turn by
    ``-turns * 2 pi / 8`` about z (the sense the disk rolls in, under a shear
    ``u = y e_x``). Raises ``ValueError`` if the turned mesh is not the mesh.
    """
    if mesh.kind != "disk":
        raise ValueError("the sector symmetry needs a disk mesh")
    a = -turns * 2.0 * np.pi / SECTORS
    p = mesh.points[:, :2]
    rot = p @ np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]])
    d2 = ((rot[:, None, :] - p[None, :, :]) ** 2).sum(axis=2)
    perm = np.argmin(d2, axis=1)
    if (not np.allclose(d2[np.arange(len(p)), perm], 0.0, atol=1e-20)
            or len(np.unique(perm)) != len(p)):
        raise ValueError("the mesh does not map onto itself under a 1/8 turn")
    tri = {tuple(sorted(t)) for t in mesh.triangles.tolist()}
    if {tuple(sorted(perm[t])) for t in mesh.triangles.tolist()} != tri:
        raise ValueError("the 1/8 turn does not map triangles onto triangles")
    return perm


@dataclass(frozen=True, eq=False)
class RollingBase:
    """The rolling flat disk from ``t0`` over a bit more than ``n_sectors`` 1/8 turns.

    The flat state carries no bending, so it depends on Ca and the mesh but
    not on E_V: one base state serves a whole E_V sweep.

    Attributes
    ----------
    mesh, params, epsilon
        The model (``params.ev`` is irrelevant to the flat state).
    t0 : float
        Start of the window (after the transient).
    tau : float
        Time of a 1/8 turn of the material (``T / 8``).
    n_sectors : int
        Sectors the stored trajectory spans (1: the reduced map; 8: a full period).
    times : (S,) float
        Saved times, ``t0`` first, spacing ``save_every``.
    states : (S, N, 3)
        Saved states (cubic-spline interpolated by :meth:`state`).
    perm : (N,) int
        ``X(t0 + tau)[i] == X(t0)[perm[i]]`` (:func:`sector_permutation`).
    defect : float
        ``max |X(t0 + tau) - X(t0)[perm]|`` (0 on an exact relative periodic orbit).
    n_rhs : int
        Right-hand-side evaluations the base state cost.
    """

    mesh: Mesh
    params: SheetParams
    epsilon: float
    t0: float
    tau: float
    n_sectors: int
    times: np.ndarray
    states: np.ndarray
    perm: np.ndarray
    defect: float
    n_rhs: int

    @property
    def period(self) -> float:
        """The material period ``T = 8 tau``."""
        return SECTORS * self.tau

    @property
    def start(self) -> np.ndarray:
        """The state at ``t0``, (N, 3)."""
        return self.states[0]

    def state(self, t: float) -> np.ndarray:
        """The state at time ``t`` in the stored range (cubic spline), (N, 3)."""
        if not self.times[0] - 1e-12 <= t <= self.times[-1] + 1e-12:
            raise ValueError(f"t = {t} is outside the stored base state")
        return self._spline()(t)

    def _spline(self):
        sp = self.__dict__.get("_sp")
        if sp is None:
            sp = CubicSpline(self.times, self.states, axis=0)
            object.__setattr__(self, "_sp", sp)
        return sp


def _integrate(params, mesh, y0, t0, t_end, save_every, tol, epsilon):
    cfg = SimConfig(n_rings=mesh.shape.get("n_rings", 2), t_end=t_end, dt=1e-3, integrator="rkc",
                    tol=tol, save_every=save_every, epsilon=epsilon, perturbation="flat")
    w = MemoryWriter()
    res = run_simulation(params, cfg, writer=w, mesh=mesh, y0=y0, t0=t0)
    t, pts, _ = w.arrays()
    return t, pts, res.integrator.get("n_rhs", 0)


def _angle(p: np.ndarray) -> float:
    return math.atan2(p[1], p[0])


def rolling_base_state(params: SheetParams, mesh: Mesh, *, n_sectors: int = 1,
                       relax: float = 4.0, tol: float = 1e-7, save_every: float = 0.02,
                       epsilon: float | None = None) -> RollingBase:
    """The flat rolling state: transient, ``tau``, and the trajectory over the window.

    Parameters
    ----------
    params : SheetParams
    mesh : Mesh
        A disk mesh. On one with the ring mesh's 8-fold symmetry ``tau`` is the
        time of the 1/8 turn that relabels it onto itself; on any other (e.g.
        :func:`sim.mesh.spiral_disk_mesh`) only ``n_sectors = 8`` is possible,
        ``perm`` is the identity and ``tau`` is an eighth of the time the marker
        takes for a full turn.
    n_sectors : int
        1 for the symmetry-reduced map, 8 for the full period.
    relax : float
        Strain units integrated from the reference disk before ``t0`` (the
        in-plane transient decays at a rate ~ 1/Ca; ``defect`` measures what is left).
    tol : float
        RKC tolerance of the base-state integration.
    save_every : float
        Spacing of the stored states (interpolated by a cubic spline).
    epsilon : float, optional
        Stokeslet regularization (default :func:`sim.hydro.default_epsilon`).
    """
    if int(n_sectors) != n_sectors or not 1 <= n_sectors <= SECTORS:
        raise ValueError(f"n_sectors must be an integer in 1..{SECTORS}, got {n_sectors!r}")
    eps = float(default_epsilon(mesh) if epsilon is None else epsilon)
    try:
        perm = sector_permutation(mesh)
        symmetric = True
    except ValueError:
        if n_sectors != SECTORS:
            raise ValueError("this mesh has no 1/8-turn symmetry: use n_sectors = 8 "
                             "(the full-period map)") from None
        perm, symmetric = np.arange(mesh.n_nodes), False
    # 1. transient
    _, pts, n1 = _integrate(params, mesh, mesh.points, 0.0, relax, relax, tol, eps)
    t0, y0 = relax, pts[-1]
    # 2. a bit more than the window; tau: the marker reaches the angle perm[marker]
    #    had at t0 (a clockwise 1/8 turn; rigid disk: angular speed 1/2, tau = pi/2)
    guess = 2.0 * np.pi / SECTORS * 2.0
    t, pts, n2 = _integrate(params, mesh, y0, t0, (n_sectors + 0.1) * guess, save_every, tol, eps)
    m = mesh.marker
    ang = np.unwrap([_angle(p[m]) for p in pts])
    if symmetric:
        tgt = ang[0] + ((_angle(y0[perm[m]]) - ang[0] + np.pi) % (2 * np.pi) - np.pi)
    else:  # no relabelling: the marker's own full turn is the period
        tgt = ang[0] - 2.0 * np.pi
    if not ang[-1] < tgt:
        raise ValueError(f"the disk did not turn by {n_sectors}/8 within 1.1 rigid-disk "
                         "sectors per eighth")
    tau = float(CubicSpline(t - t0, ang - tgt).solve(0.0, extrapolate=False)[0])
    if not symmetric:
        tau /= SECTORS
    base = RollingBase(mesh=mesh, params=params, epsilon=eps, t0=t0, tau=tau,
                       n_sectors=int(n_sectors), times=t, states=pts, perm=perm, defect=0.0,
                       n_rhs=int(n1 + n2))
    span = tau * (1 if symmetric else SECTORS)
    defect = float(np.abs(base.state(t0 + span) - y0[perm]).max())
    object.__setattr__(base, "defect", defect)
    return base


def z_jacobian(points: np.ndarray, mesh: Mesh, params: SheetParams, epsilon: float, *,
               bending_poisson: float | None = None) -> np.ndarray:
    """``J = d(dz/dt)/dz`` at a flat state (see module docstring), (N, N).

    Parameters
    ----------
    points : (N, 3) float64
        A flat configuration (z = 0), units of *a*.
    mesh, params : the model.
    epsilon : float
        Stokeslet regularization.
    bending_poisson : float, optional
        Bend as a plate of this Poisson ratio (:func:`sim.plate.poisson_correction`,
        a rim term added to the dihedral Hessian); ``None``: the dihedral energy as
        the simulator has it (an effective ratio near -0.25, :func:`sim.plate.plate_constants`).
    """
    p = np.asarray(points, dtype=np.float64)
    if p.shape != (mesh.n_nodes, 3):
        raise ValueError(f"points must have shape ({mesh.n_nodes}, 3)")
    if np.abs(p[:, 2]).max() > 1e-12:
        raise ValueError("z_jacobian linearizes about a flat state (z = 0)")
    n = mesh.n_nodes
    xy = p[:, :2]
    # elastic z-Hessian: stretching (prestress tension) ...
    tri = mesh.triangles
    e = np.stack([xy[tri[:, 1]] - xy[tri[:, 0]], xy[tri[:, 2]] - xy[tri[:, 0]]], axis=2)
    f = e @ mesh.ref_inv                                     # (M, 2, 2) in-plane F
    c0 = np.swapaxes(f, 1, 2) @ f
    det = np.linalg.det(c0)
    s = np.eye(2) - np.linalg.inv(c0) / det[:, None, None]   # (M, 2, 2)
    base = np.array([[-1.0, -1.0], [1.0, 0.0], [0.0, 1.0]])
    d = base[None] @ mesh.ref_inv                            # (M, 3, 2): z_tri -> F_z
    ht = params.stretch_coeff * mesh.ref_area[:, None, None] * (d @ s @ np.swapaxes(d, 1, 2))
    stretch = scipy.sparse.coo_matrix(
        (ht.ravel(), (np.broadcast_to(tri[:, :, None], ht.shape).ravel(),
                      np.broadcast_to(tri[:, None, :], ht.shape).ravel())), shape=(n, n)).tocsr()
    # ... and bending (sim.plate: the dihedral hinges, optionally with the Poisson ratio set)
    bend = bending_hessian(xy, mesh, params.bend_coeff)
    if bending_poisson is not None:
        bend = bend + poisson_correction(xy, mesh, bend, bending_poisson)
    # sparse (a node couples to its neighbours and theirs): the product with the dense
    # mobility costs O(n nnz), not O(n^3)
    hess = (stretch + bend).tocsr()
    # mobility and the prestress term of the Stokeslet (one pass, sim._rolling_kernels)
    fxy = elastic_forces(p, mesh, params)[:, :2]
    mzz, gij = np.empty((n, n)), np.empty((n, n))
    rowsum = np.empty(n)
    zz_mobility_and_prestress(np.ascontiguousarray(xy[:, 0]), np.ascontiguousarray(xy[:, 1]),
                              np.ascontiguousarray(fxy[:, 0]), np.ascontiguousarray(fxy[:, 1]),
                              float(epsilon) ** 2, mzz, gij, rowsum)
    # M H = (H M)^T: both symmetric
    jac = (hess @ mzz).T
    np.negative(jac, out=jac)
    jac -= gij
    jac[np.diag_indices(n)] += rowsum
    return jac


def _zz_mobility_and_prestress_reference(xy: np.ndarray, fxy: np.ndarray, epsilon: float):
    """NumPy reference of :func:`sim._rolling_kernels.zz_mobility_and_prestress`."""
    r = xy[:, None, :] - xy[None, :, :]
    r2 = (r ** 2).sum(axis=2)
    eps2 = epsilon * epsilon
    inv = 1.0 / (8.0 * np.pi * (r2 + eps2) ** 1.5)
    mzz = (r2 + 2.0 * eps2) * inv
    gij = np.einsum("ijk,jk->ij", r, fxy) * inv
    return mzz, gij, gij.sum(axis=1)


def z_jacobian_fd(points: np.ndarray, model: SheetModel, delta: float = 1e-6) -> np.ndarray:
    """``J`` column by column from the full model: ``rhs_z(X + delta e_j e_z) / delta``.

    One-sided, yet exact to ``O(delta^2)``: at a flat state ``rhs_z`` is odd in z.
    Costs N right-hand-side evaluations.
    """
    p = np.array(points, dtype=np.float64, copy=True)
    n = p.shape[0]
    out = np.empty((n, n))
    buf = np.empty_like(p)
    base_z = model.rhs(0.0, p, buf)[:, 2].copy()
    for c in range(n):
        p[c, 2] += delta
        out[:, c] = (model.rhs(0.0, p, buf)[:, 2] - base_z) / delta
        p[c, 2] -= delta
    return out


def rigid_modes(points: np.ndarray) -> np.ndarray:
    """(N, 3) z-fields of the rigid motions out of the plane: 1, x, y (translation, tilts)."""
    return np.column_stack([np.ones(len(points)), points[:, 0], points[:, 1]])


def rolling_period_map(base: RollingBase, params: SheetParams | None = None, *,
                       n_steps: int = 16, jacobian: str = "analytic", delta: float = 1e-6,
                       project: bool = True, propagator: str = "rational",
                       bending_poisson: float | None = None) -> PeriodMap:
    """The out-of-plane period map over the base state's window.

    Over one sector the map ends with the relabelling ``z -> z[perm^-1]``
    (so its 8th power is the full-period map); over 8 sectors no relabelling
    is needed (``perm^8`` is the identity).

    Parameters
    ----------
    base : RollingBase
    params : SheetParams, optional
        The sheet (E_V, Ca); default ``base.params``. Its Ca must be the base's.
    n_steps : int
        Exponential-midpoint steps per sector.
    jacobian : {"analytic", "fd"}
        :func:`z_jacobian`, or :func:`z_jacobian_fd` with ``delta``.
    project : bool
        Project out the rigid modes at ``t0`` (:func:`rigid_modes`).
    propagator : {"rational", "dense"}
        How each step's exponential is applied (:func:`sim.floquet.exponential_midpoint_steps`):
        ``"rational"`` (an LU per step, the default) or ``"dense"`` (``expm``, the reference).
    bending_poisson : float, optional
        See :func:`z_jacobian` (analytic Jacobian only).
    """
    params = base.params if params is None else params
    if params.ca != base.params.ca or params.kb_ratio != base.params.kb_ratio:
        raise ValueError("the base state was computed for another Ca")
    if jacobian not in ("analytic", "fd"):
        raise ValueError(f"jacobian must be 'analytic' or 'fd', got {jacobian!r}")
    if bending_poisson is not None and jacobian != "analytic":
        raise ValueError("bending_poisson needs the analytic Jacobian")
    model = SheetModel(base.mesh, params, epsilon=base.epsilon) if jacobian == "fd" else None

    def jac(t):
        x = base.state(t)
        x[:, 2] = 0.0
        if jacobian == "analytic":
            return z_jacobian(x, base.mesh, params, base.epsilon,
                              bending_poisson=bending_poisson)
        return z_jacobian_fd(x, model, delta)

    n_tot = int(n_steps) * base.n_sectors
    steps = exponential_midpoint_steps(jac, base.t0, base.tau * base.n_sectors, n_tot,
                                       propagator=propagator)
    relabel = None
    if base.n_sectors % SECTORS:
        # X(t0 + tau)[i] = X(t0)[perm[i]]: the value at node i belongs to old node perm[i]
        relabel = _power(base.perm, base.n_sectors)
    return PeriodMap(steps, base.tau * base.n_sectors, relabel=relabel,
                     project_out=rigid_modes(base.start) if project else None)


def _power(perm: np.ndarray, k: int) -> np.ndarray:
    out = np.arange(len(perm))
    for _ in range(k):
        out = perm[out]
    return out
