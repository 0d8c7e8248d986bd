"""Validation of the Stokeslet discretization against exact rigid-disk drag.

Not used by a simulation run (so :mod:`sim` does not import :mod:`scipy.linalg`):
the rigid-disk drag of a mesh translating at unit speed (one dense Cholesky
solve of the mobility), and the error table over meshes and ``epsilon / h``
that ``benchmarks/hydro_validation_table.py`` writes into docs/validation.md.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from .hydro import DISK_DRAG_BROADSIDE, DISK_DRAG_EDGEWISE, _as_epsilon, mobility_matrix
from .mesh import Mesh

__all__ = ["rigid_disk_forces", "rigid_disk_drag", "drag_error_table"]


def _direction(direction) -> np.ndarray:
    if isinstance(direction, str):
        named = {"broadside": (0.0, 0.0, 1.0), "edgewise": (1.0, 0.0, 0.0)}
        if direction not in named:
            raise ValueError(f"direction must be 'broadside', 'edgewise' or a 3-vector, "
                             f"got {direction!r}")
        return np.array(named[direction])
    d = np.asarray(direction, dtype=np.float64)
    if d.shape != (3,) or not np.all(np.isfinite(d)) or not np.any(d):
        raise ValueError(f"direction must be a finite non-zero 3-vector, got {direction!r}")
    return d / np.linalg.norm(d)


def _translation_forces(points: np.ndarray, eps: float, dirs: list[np.ndarray]) -> np.ndarray:
    """Forces ``(D, N, 3)`` translating ``points`` rigidly along each unit vector; one Cholesky."""
    m = mobility_matrix(points, eps)
    n = points.shape[0]
    rhs = np.stack([np.tile(u, n) for u in dirs], axis=1)        # (3N, D)
    fac = scipy.linalg.cho_factor(m, overwrite_a=True, check_finite=False)
    f = scipy.linalg.cho_solve(fac, rhs, check_finite=False)
    return f.T.reshape(len(dirs), n, 3)


def rigid_disk_forces(mesh: Mesh, epsilon: float, direction) -> np.ndarray:
    """Node forces ``(N, 3)`` that translate the mesh rigidly at unit speed.

    Solves ``M f = U`` (``U`` the same unit vector at every node) by Cholesky.
    ``direction`` is ``"broadside"`` (+z, normal to the flat disk),
    ``"edgewise"`` (+x) or a 3-vector (normalized here).
    """
    return _translation_forces(mesh.points, _as_epsilon(epsilon), [_direction(direction)])[0]


def rigid_disk_drag(mesh: Mesh, epsilon: float, direction) -> float:
    """Total drag on the rigidly translating (flat) mesh at unit speed, eta = 1.

    Parameters
    ----------
    mesh : Mesh
        Usually ``disk_mesh(n_rings)`` (radius 1).
    epsilon : float
        Regularization length, > 0.
    direction : {"broadside", "edgewise"} or (3,) array_like
        Translation direction: broadside = +z (normal), edgewise = +x (in plane).

    Returns
    -------
    float
        ``|sum_j f_j|`` in units of ``eta a U``. Exact for the unit disk:
        16 broadside (:data:`DISK_DRAG_BROADSIDE`), 32/3 edgewise
        (:data:`DISK_DRAG_EDGEWISE`).
    """
    return float(np.linalg.norm(rigid_disk_forces(mesh, epsilon, direction).sum(axis=0)))


def drag_error_table(n_rings_list=(4, 6, 8, 12, 16), eps_over_h_list=(0.25, 0.5, 0.75, 1.0)
                     ) -> list[dict]:
    """Relative errors of the rigid-disk drag over meshes and ``epsilon / h``.

    Returns
    -------
    list of dict
        One row per ``(n_rings, eps_over_h)`` with keys ``n_rings``, ``n_nodes``,
        ``h``, ``eps_over_h``, ``epsilon``, ``broadside``, ``edgewise`` (the drags)
        and ``err_broadside``, ``err_edgewise`` (signed, ``drag / exact - 1``).
    """
    from .mesh import disk_mesh

    rows = []
    for nr in n_rings_list:
        mesh = disk_mesh(nr)
        for c in eps_over_h_list:
            eps = c * mesh.spacing
            f = _translation_forces(mesh.points, eps,
                                    [_direction("broadside"), _direction("edgewise")])
            fb, fe = (float(np.linalg.norm(fk.sum(axis=0))) for fk in f)
            rows.append(dict(n_rings=int(nr), n_nodes=mesh.n_nodes, h=mesh.spacing,
                             eps_over_h=float(c), epsilon=eps, broadside=fb, edgewise=fe,
                             err_broadside=fb / DISK_DRAG_BROADSIDE - 1.0,
                             err_edgewise=fe / DISK_DRAG_EDGEWISE - 1.0))
    return rows
