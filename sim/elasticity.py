"""Elastic energies and forces of the triangulated sheet.

Two contributions, both nondimensional (see :mod:`sim.params`):

- **Stretching**: an incompressible neo-Hookean membrane on linear triangles,
  ``W = coeff * sum_t A0_t (I_t - 3) / 2`` with ``I = tr C + 1/det C``
  (``= lambda1^2 + lambda2^2 + 1/(lambda1 lambda2)^2``), ``C = F^T F`` and
  ``F = [x1-x0, x2-x0] @ ref_inv`` (3x2); ``coeff = 1/Ca``.
- **Bending**: dihedral springs over interior edges,
  ``E_b = coeff * sum_e (1 - cos theta_e)``, ``cos theta = n1 . n2`` of the two
  unit triangle normals; ``coeff = k_b/K_B / E_V`` (1.09/E_V in the paper).

Forces are ``-dE/dX`` (analytic, numba kernels in :mod:`sim._elastic_kernels`);
each public function has a plain NumPy reference (``_*_reference``) that the
tests compare with. Points are ``(N, 3)`` float64 in units of *a*; forces
``(N, 3)`` in units of ``eta gamma_dot a^2`` when the coefficients come from
:class:`sim.params.SheetParams`.

Non-finite points are not rejected here (the hot path does not scan its input);
they give non-finite forces, which the time stepper detects.
"""

from __future__ import annotations

import math

import numpy as np

from . import _elastic_kernels as _k
from .mesh import Mesh
from .params import SheetParams

__all__ = [
    "stretching_energy", "stretching_forces", "bending_energy", "bending_forces",
    "elastic_forces", "elastic_energy", "dihedral_angles", "area_ratio",
]


# --------------------------------------------------------------------------- validation
def _check_points(points, mesh: Mesh) -> np.ndarray:
    if not isinstance(mesh, Mesh):
        raise ValueError(f"mesh must be a sim.Mesh, got {type(mesh).__name__}")
    p = np.asarray(points)
    if p.shape != (mesh.n_nodes, 3):
        raise ValueError(f"points must have shape ({mesh.n_nodes}, 3), got {p.shape}")
    if p.dtype != np.float64 or not p.flags.c_contiguous:
        p = np.ascontiguousarray(p, dtype=np.float64)
    return p


def _check_coeff(name: str, coeff) -> float:
    try:
        c = float(coeff)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {coeff!r}") from None
    if not math.isfinite(c) or c < 0:
        raise ValueError(f"{name} must be finite and >= 0, got {coeff!r}")
    return c


def _check_out(out, n: int) -> np.ndarray:
    if out is None:
        return np.zeros((n, 3))
    if (not isinstance(out, np.ndarray) or out.shape != (n, 3) or out.dtype != np.float64
            or not out.flags.c_contiguous or not out.flags.writeable):
        raise ValueError(f"out must be a writeable C-contiguous float64 array of shape ({n}, 3)")
    out.fill(0.0)
    return out


# --------------------------------------------------------------------------- public API
def stretching_energy(points: np.ndarray, mesh: Mesh, coeff: float) -> float:
    """Neo-Hookean membrane energy.

    Parameters
    ----------
    points : (N, 3) float64
        Current node positions.
    mesh : Mesh
        Reference mesh (triangles, ``ref_inv``, ``ref_area``).
    coeff : float
        Shear modulus in simulation units (``SheetParams.stretch_coeff = 1/Ca``).

    Returns
    -------
    float
        ``coeff * sum_t A0_t (I_t - 3) / 2``.
    """
    p = _check_points(points, mesh)
    c = _check_coeff("coeff", coeff)
    return float(_k.stretching_energy_kernel(p, mesh.triangles, mesh.ref_inv, mesh.ref_area, c))


def stretching_forces(points: np.ndarray, mesh: Mesh, coeff: float, *,
                      out: np.ndarray | None = None) -> np.ndarray:
    """Neo-Hookean membrane forces ``-dW/dX``, shape (N, 3).

    ``out`` (N, 3) float64, if given, is overwritten and returned.
    """
    p = _check_points(points, mesh)
    c = _check_coeff("coeff", coeff)
    out = _check_out(out, mesh.n_nodes)
    _k.stretching_forces_kernel(p, mesh.triangles, mesh.ref_inv, mesh.ref_area, c, out)
    return out


def bending_energy(points: np.ndarray, mesh: Mesh, coeff: float) -> float:
    """Dihedral bending energy ``coeff * sum_e (1 - cos theta_e)``.

    Parameters
    ----------
    points : (N, 3) float64
        Current node positions.
    mesh : Mesh
        Mesh whose ``hinges`` (E, 4) define the interior edges.
    coeff : float
        Dihedral constant in simulation units (``SheetParams.bend_coeff``).
    """
    p = _check_points(points, mesh)
    c = _check_coeff("coeff", coeff)
    return float(_k.bending_energy_kernel(p, mesh.hinges, c))


def bending_forces(points: np.ndarray, mesh: Mesh, coeff: float, *,
                   out: np.ndarray | None = None) -> np.ndarray:
    """Dihedral bending forces ``-dE_b/dX``, shape (N, 3).

    ``out`` (N, 3) float64, if given, is overwritten and returned.
    """
    p = _check_points(points, mesh)
    c = _check_coeff("coeff", coeff)
    out = _check_out(out, mesh.n_nodes)
    _k.bending_forces_kernel(p, mesh.hinges, c, out)
    return out


def elastic_forces(points: np.ndarray, mesh: Mesh, params: SheetParams, *,
                   out: np.ndarray | None = None) -> np.ndarray:
    """Total elastic force ``-d(W + E_b)/dX`` on every node, shape (N, 3).

    The simulator's hot path: with a float64 C-contiguous ``points`` and a
    preallocated ``out`` it allocates nothing (one fused numba call).

    Parameters
    ----------
    points : (N, 3) float64
        Current node positions (units of *a*).
    mesh : Mesh
        Reference mesh.
    params : SheetParams
        Supplies ``stretch_coeff = 1/Ca`` and ``bend_coeff = kb_ratio/E_V``.
    out : (N, 3) float64, optional
        Overwritten with the result and returned.

    Returns
    -------
    (N, 3) float64
        Forces in units of ``eta gamma_dot a^2``.
    """
    if not isinstance(params, SheetParams):
        raise ValueError(f"params must be a sim.SheetParams, got {type(params).__name__}")
    p = _check_points(points, mesh)
    n = mesh.n_nodes
    if out is None:
        out = np.empty((n, 3))
    elif (not isinstance(out, np.ndarray) or out.shape != (n, 3) or out.dtype != np.float64
          or not out.flags.c_contiguous or not out.flags.writeable):
        raise ValueError(f"out must be a writeable C-contiguous float64 array of shape ({n}, 3)")
    _k.elastic_forces_kernel(p, mesh.triangles, mesh.ref_inv, mesh.ref_area, mesh.hinges,
                             params.stretch_coeff, params.bend_coeff, out)
    return out


def elastic_energy(points: np.ndarray, mesh: Mesh, params: SheetParams) -> float:
    """Total elastic energy ``W + E_b`` (units of ``eta gamma_dot a^3``)."""
    if not isinstance(params, SheetParams):
        raise ValueError(f"params must be a sim.SheetParams, got {type(params).__name__}")
    return (stretching_energy(points, mesh, params.stretch_coeff)
            + bending_energy(points, mesh, params.bend_coeff))


def dihedral_angles(points: np.ndarray, mesh: Mesh) -> np.ndarray:
    """Signed dihedral angle of every hinge, shape (E,), radians in (-pi, pi].

    ``theta = atan2((n2 x n1) . e_hat, n1 . n2)`` with ``e_hat`` along the hinge
    edge ``i -> j``: positive where the sheet bends towards its normal (a
    surface ``z = kappa y^2 / 2`` with ``kappa > 0`` has ``theta >= 0``), zero
    on the flat reference.
    """
    p = _check_points(points, mesh)
    out = np.empty(mesh.hinges.shape[0])
    _k.dihedral_angles_kernel(p, mesh.hinges, out)
    return out


def area_ratio(points: np.ndarray, mesh: Mesh) -> float:
    """Current total area over the reference area, ``A / A0``."""
    p = _check_points(points, mesh)
    t = mesh.triangles
    cross = np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]])
    return float(0.5 * np.linalg.norm(cross, axis=1).sum() / mesh.total_ref_area)
