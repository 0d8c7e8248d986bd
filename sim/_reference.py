"""Plain-NumPy reference implementations of the numba kernels (tests only).

Each function computes what a kernel in :mod:`sim._hydro_kernels` or
:mod:`sim._elastic_kernels` computes, written for clarity (O(T N) memory, no
loops); the tests check the kernels against them.
"""

from __future__ import annotations

import numpy as np

from .mesh import Mesh


def _stokeslet_velocity_reference(targets: np.ndarray, sources: np.ndarray, forces: np.ndarray,
                                  epsilon: float) -> np.ndarray:
    """Plain-NumPy regularized Stokeslet sum ``(T, 3)`` (O(T N) memory; tests only)."""
    r = targets[:, None, :] - sources[None, :, :]           # (T, N, 3)
    r2 = np.einsum("tnk,tnk->tn", r, r)
    e2 = epsilon * epsilon
    d3 = (r2 + e2) ** 1.5
    fr = np.einsum("tnk,nk->tn", r, forces)
    u = ((r2 + 2 * e2) / d3)[:, :, None] * forces[None, :, :] + (fr / d3)[:, :, None] * r
    return u.sum(axis=1) / (8 * np.pi)


def _mobility_matrix_reference(points: np.ndarray, epsilon: float) -> np.ndarray:
    """Plain-NumPy mobility ``(3N, 3N)``, node-major (tests only)."""
    n = points.shape[0]
    r = points[:, None, :] - points[None, :, :]             # (N, N, 3)
    r2 = np.einsum("ijk,ijk->ij", r, r)
    e2 = epsilon * epsilon
    d3 = (r2 + e2) ** 1.5
    g = ((r2 + 2 * e2) / d3)[:, :, None, None] * np.eye(3) + \
        r[:, :, :, None] * r[:, :, None, :] / d3[:, :, None, None]   # (N, N, 3, 3)
    return g.transpose(0, 2, 1, 3).reshape(3 * n, 3 * n) / (8 * np.pi)


def _deformation_gradients(points: np.ndarray, mesh: Mesh) -> np.ndarray:
    t = mesh.triangles
    d = np.stack([points[t[:, 1]] - points[t[:, 0]], points[t[:, 2]] - points[t[:, 0]]], axis=2)
    return d @ mesh.ref_inv  # (M, 3, 2)


def _stretching_energy_reference(points: np.ndarray, mesh: Mesh, coeff: float) -> float:
    F = _deformation_gradients(np.asarray(points, dtype=np.float64), mesh)
    C = np.swapaxes(F, 1, 2) @ F
    inv = np.trace(C, axis1=1, axis2=2) + 1.0 / np.linalg.det(C)
    return float(0.5 * coeff * np.sum(mesh.ref_area * (inv - 3.0)))


def _stretching_forces_reference(points: np.ndarray, mesh: Mesh, coeff: float) -> np.ndarray:
    points = np.asarray(points, dtype=np.float64)
    F = _deformation_gradients(points, mesh)
    C = np.swapaxes(F, 1, 2) @ F
    detC = np.linalg.det(C)
    P = coeff * mesh.ref_area[:, None, None] * (F - F @ np.linalg.inv(C) / detC[:, None, None])
    G = P @ np.swapaxes(mesh.ref_inv, 1, 2)  # dW/d[x1-x0, x2-x0], (M, 3, 2)
    t = mesh.triangles
    out = np.zeros_like(points)
    np.add.at(out, t[:, 1], -G[:, :, 0])
    np.add.at(out, t[:, 2], -G[:, :, 1])
    np.add.at(out, t[:, 0], G[:, :, 0] + G[:, :, 1])
    return out


def _hinge_normals(points: np.ndarray, mesh: Mesh):
    h = mesh.hinges
    i, j, k, l = h[:, 0], h[:, 1], h[:, 2], h[:, 3]
    a1, b1 = points[j] - points[i], points[k] - points[i]
    a2, b2 = points[i] - points[j], points[l] - points[j]
    N1, N2 = np.cross(a1, b1), np.cross(a2, b2)
    L1 = np.linalg.norm(N1, axis=1)[:, None]
    L2 = np.linalg.norm(N2, axis=1)[:, None]
    return (i, j, k, l), (a1, b1, a2, b2), (N1 / L1, N2 / L2), (L1, L2)


def _bending_energy_reference(points: np.ndarray, mesh: Mesh, coeff: float) -> float:
    _, _, (n1, n2), _ = _hinge_normals(np.asarray(points, dtype=np.float64), mesh)
    return float(coeff * np.sum(1.0 - np.sum(n1 * n2, axis=1)))


def _bending_forces_reference(points: np.ndarray, mesh: Mesh, coeff: float) -> np.ndarray:
    points = np.asarray(points, dtype=np.float64)
    (i, j, k, l), (a1, b1, a2, b2), (n1, n2), (L1, L2) = _hinge_normals(points, mesh)
    c = np.sum(n1 * n2, axis=1)[:, None]
    v1 = coeff * (n2 - c * n1) / L1
    v2 = coeff * (n1 - c * n2) / L2
    out = np.zeros_like(points)
    # triangle (p0, p1, p2) with N = (p1-p0) x (p2-p0): grad of v.N
    for (p0, p1, p2), a, b, v in (((i, j, k), a1, b1, v1), ((j, i, l), a2, b2, v2)):
        g1, g2 = np.cross(b, v), np.cross(v, a)
        np.add.at(out, p1, g1)
        np.add.at(out, p2, g2)
        np.add.at(out, p0, -g1 - g2)
    return out


def _dihedral_angles_reference(points: np.ndarray, mesh: Mesh) -> np.ndarray:
    _, (a1, _, _, _), (n1, n2), _ = _hinge_normals(np.asarray(points, dtype=np.float64), mesh)
    e = a1 / np.linalg.norm(a1, axis=1)[:, None]
    return np.arctan2(np.sum(np.cross(n2, n1) * e, axis=1), np.sum(n1 * n2, axis=1))
