"""The dihedral bending energy read as a Kirchhoff plate, and its Poisson ratio changed.

For small out-of-plane displacements ``w`` of a flat sheet a Kirchhoff plate
stores ``E = K/2 int [(lap w)^2 - 2 (1 - nu) det(grad grad w)] dA``. The
sheet's dihedral energy (:mod:`sim.elasticity`, hinges ``k_b (1 - n1.n2)``) is
quadratic in ``w`` at a flat state, ``E = w^T H_b w / 2``
(:func:`bending_hessian`), and behaves as a plate with an effective stiffness
and Poisson ratio that the triangulation sets, not the material:
:func:`plate_constants` reads them off the energies of a cylinder
``w = x^2/2`` (``E = K pi / 2`` on the unit disk) and a saddle ``w = x y``
(``E = K (1 - nu) pi``).

The Gaussian term ``G(w) = int det(grad grad w) dA`` is a null Lagrangian:
``G = 1/2 oint (w_x dw_y - w_y dw_x)``, the signed area swept by the gradient
along the rim. With the rim triangles' (constant) gradients ``g_k`` in order
along the rim it is ``G = 1/2 sum_k g_k x g_(k+1)`` (:func:`gauss_area_hessian`,
``G = w^T H_G w / 2``), exact for a piecewise-linear ``w`` whose rim gradient
turns between those values. Adding ``K (nu' - nu) H_G`` to ``H_b`` leaves
``K`` (a cylinder has ``G = 0``) and sets the Poisson ratio to ``nu'``
(:func:`poisson_correction`): the only force it adds acts on the rim, where a
plate's Gaussian stiffness acts.

Arrays: ``xy`` (N, 2) float64 node positions of the flat state; returned
Hessians are ``scipy.sparse`` (N, N) CSR matrices in the model's energy units.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse

from .mesh import Mesh

__all__ = ["bending_hessian", "gauss_area_hessian", "plate_constants", "poisson_correction"]

_BASE = np.array([[-1.0, -1.0], [1.0, 0.0], [0.0, 1.0]])


def _grad_op(xy: np.ndarray, a, b, c) -> np.ndarray:
    """(E, 3, 2): z at the nodes (a, b, c) of each triangle -> its in-plane gradient."""
    m = np.stack([xy[b] - xy[a], xy[c] - xy[a]], axis=2)
    return _BASE[None] @ np.linalg.inv(m)


def _sparse(blocks: np.ndarray, nodes: np.ndarray, n: int) -> scipy.sparse.csr_matrix:
    rows = np.broadcast_to(nodes[:, :, None], blocks.shape).ravel()
    cols = np.broadcast_to(nodes[:, None, :], blocks.shape).ravel()
    return scipy.sparse.coo_matrix((blocks.ravel(), (rows, cols)), shape=(n, n)).tocsr()


def bending_hessian(xy: np.ndarray, mesh: Mesh, bend_coeff: float) -> scipy.sparse.csr_matrix:
    """z-Hessian of the dihedral energy at a flat state, (N, N) sparse.

    Per hinge ``(i, j, k, l)``: ``k_b g g^T`` with ``g`` the jump of the in-plane
    gradient of the piecewise-linear ``z`` across the edge
    (``1 - cos theta = |g|^2 / 2`` to second order).
    """
    hg = mesh.hinges
    i, j, k, l_ = hg[:, 0], hg[:, 1], hg[:, 2], hg[:, 3]
    g1, g2 = _grad_op(xy, i, j, k), _grad_op(xy, j, i, l_)
    g = np.zeros((len(hg), 4, 2))                             # nodes (i, j, k, l)
    g[:, 0] += g1[:, 0] - g2[:, 1]
    g[:, 1] += g1[:, 1] - g2[:, 0]
    g[:, 2] += g1[:, 2]
    g[:, 3] -= g2[:, 2]
    return _sparse(bend_coeff * (g @ np.swapaxes(g, 1, 2)), hg, mesh.n_nodes)


def _rim_triangles(xy: np.ndarray, mesh: Mesh) -> np.ndarray:
    """Triangles with an edge on the boundary, in order of angle along the rim."""
    tri = mesh.triangles
    edges = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    uniq, count = np.unique(edges, axis=0, return_counts=True)
    boundary = {tuple(e) for e in uniq[count == 1]}
    m = len(tri)
    owner = [t % m for t, e in enumerate(edges) if tuple(e) in boundary]
    owner = np.array(sorted(set(owner)))
    c = xy[tri[owner]].mean(axis=1)
    return owner[np.argsort(np.arctan2(c[:, 1], c[:, 0]))]


def gauss_area_hessian(xy: np.ndarray, mesh: Mesh) -> scipy.sparse.csr_matrix:
    """``H_G`` with ``w^T H_G w / 2 = 1/2 sum_k g_k x g_(k+1)`` over the rim triangles, (N, N).

    ``g_k`` is the gradient of the piecewise-linear ``w`` on the k-th rim
    triangle (counter-clockwise); the sum approximates ``int det(grad grad w) dA``
    (``-pi`` for ``w = x y`` and ``+pi`` for ``w = (x^2 + y^2) / 2`` on the unit disk).
    """
    if mesh.kind != "disk":
        raise ValueError("the Gauss-map area is implemented for disk meshes")
    tri = mesh.triangles
    rim = _rim_triangles(xy, mesh)
    ops = _grad_op(xy, tri[rim, 0], tri[rim, 1], tri[rim, 2])   # (R, 3, 2)
    jmat = np.array([[0.0, 1.0], [-1.0, 0.0]])                   # a x b = a^T J b
    nxt = np.roll(np.arange(len(rim)), -1)
    # (D_k w)^T J (D_k+1 w): the 3x3 block between the nodes of k and of k+1, symmetrised
    blk = ops @ jmat @ np.swapaxes(ops[nxt], 1, 2)               # (R, 3, 3)
    nodes_k, nodes_n = tri[rim], tri[rim[nxt]]
    rows = np.broadcast_to(nodes_k[:, :, None], blk.shape).ravel()
    cols = np.broadcast_to(nodes_n[:, None, :], blk.shape).ravel()
    a = scipy.sparse.coo_matrix((blk.ravel(), (rows, cols)), shape=(mesh.n_nodes,) * 2).tocsr()
    return (0.5 * (a + a.T)).tocsr()


def plate_constants(xy: np.ndarray, hess: scipy.sparse.spmatrix) -> tuple[float, float]:
    """``(K, nu)`` of a quadratic bending energy ``w^T hess w / 2`` on the unit disk.

    ``K = 2 E(x^2/2) / pi`` (the mean over the cylinders along x and y) and
    ``nu = 1 - E(x y) / (K pi)``.
    """
    x, y = xy[:, 0], xy[:, 1]

    def energy(w):
        return 0.5 * float(w @ (hess @ w))

    k = (energy(0.5 * x * x) + energy(0.5 * y * y)) / math.pi
    return k, 1.0 - energy(x * y) / (k * math.pi)


def poisson_correction(xy: np.ndarray, mesh: Mesh, hess_bend: scipy.sparse.spmatrix,
                       nu: float) -> scipy.sparse.csr_matrix:
    """``c H_G``: added to ``hess_bend`` it gives a plate of Poisson ratio ``nu``.

    ``c`` solves ``plate_constants(xy, hess_bend + c H_G)[1] == nu`` (linear in
    ``c``: the saddle and cylinder energies are linear in it), so the corrected
    energy has the ratio ``nu`` exactly by :func:`plate_constants`' definition;
    ``K`` moves by the discrete Gaussian term of the cylinders (``O(h)``, 2 % at
    ``n_rings`` 12).
    """
    if not (math.isfinite(nu) and -1.0 < nu <= 0.5):
        raise ValueError(f"a plate's Poisson ratio lies in (-1, 1/2], got {nu!r}")
    hg = gauss_area_hessian(xy, mesh)
    x, y = xy[:, 0], xy[:, 1]

    def quad(h, w):
        return 0.5 * float(w @ (h @ w))

    cyl = (0.5 * x * x, 0.5 * y * y)
    e_c = sum(quad(hess_bend, w) for w in cyl)
    g_c = sum(quad(hg, w) for w in cyl)
    e_s, g_s = quad(hess_bend, x * y), quad(hg, x * y)
    c = ((1.0 - nu) * e_c - e_s) / (g_s - (1.0 - nu) * g_c)
    return c * hg
