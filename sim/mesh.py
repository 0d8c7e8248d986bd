"""Triangulated sheet meshes and the reference data the elastic forces need.

Layouts (used throughout :mod:`sim`):

- ``points``    : ``(N, 3)`` float64, node positions in units of the disk radius *a*.
- ``triangles`` : ``(M, 3)`` int64, node indices, counter-clockwise seen from +z
  (reference normal +z).
- ``hinges``    : ``(E, 4)`` int64, one row per interior edge ``(i, j, k, l)``:
  the edge is ``i -> j``, ``k`` is the third node of the triangle ``(i, j, k)``
  and ``l`` the third node of the triangle ``(j, i, l)``. Both triangles keep
  the mesh orientation, so the dihedral angle is 0 on the flat reference.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Mesh", "disk_mesh", "spiral_disk_mesh", "rectangle_mesh", "sheet_mesh",
           "TRIANGULATIONS", "c2_partner"]

#: Triangulations of the disk (:func:`sheet_mesh`): concentric rings or a Vogel spiral.
TRIANGULATIONS = ("rings", "spiral")


@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangulated sheet in its (flat) reference configuration.

    Attributes
    ----------
    points : (N, 3) float64
        Reference node positions (lengths in units of *a*).
    triangles : (M, 3) int64
        Counter-clockwise triangles.
    hinges : (E, 4) int64
        Interior edges with their two opposite nodes (see module docstring).
    ref_inv : (M, 2, 2) float64
        Inverse of each triangle's reference edge matrix ``[X1-X0, X2-X0]``
        in the reference plane's (x, y) coordinates.
    ref_area : (M,) float64
        Reference triangle areas.
    centre : int
        Index of the node nearest the centre.
    marker : int
        Index of the marked rim node (the paper's red dot).
    spacing : float
        Characteristic node spacing *h* (mean interior edge length).
    kind : str
        ``"disk"`` or ``"rectangle"``.
    shape : dict
        The constructor's arguments (``n_rings``, or ``length``/``width``/...),
        and for a disk its ``triangulation`` (``"rings"`` or ``"spiral"``).
    """

    points: np.ndarray
    triangles: np.ndarray
    hinges: np.ndarray
    ref_inv: np.ndarray
    ref_area: np.ndarray
    centre: int
    marker: int
    spacing: float
    kind: str
    shape: dict = field(default_factory=dict)

    @property
    def n_nodes(self) -> int:
        return int(self.points.shape[0])

    @property
    def n_triangles(self) -> int:
        return int(self.triangles.shape[0])

    @property
    def edges(self) -> np.ndarray:
        """All unique edges, ``(n_edges, 2)`` int64 with ``i < j``."""
        t = self.triangles
        e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
        e.sort(axis=1)
        return np.unique(e, axis=0)

    @property
    def boundary_nodes(self) -> np.ndarray:
        """Indices of nodes on the boundary (edges used by one triangle)."""
        t = self.triangles
        e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
        e.sort(axis=1)
        uniq, counts = np.unique(e, axis=0, return_counts=True)
        return np.unique(uniq[counts == 1])

    @property
    def total_ref_area(self) -> float:
        return float(self.ref_area.sum())


def _finish(points2d: np.ndarray, triangles: np.ndarray, *, centre: int, marker: int,
            kind: str, shape: dict) -> Mesh:
    """Build hinges and reference data from a flat 2-D triangulation."""
    points2d = np.asarray(points2d, dtype=np.float64)
    triangles = np.asarray(triangles, dtype=np.int64)
    # orient counter-clockwise
    p = points2d
    d1 = p[triangles[:, 1]] - p[triangles[:, 0]]
    d2 = p[triangles[:, 2]] - p[triangles[:, 0]]
    cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    if np.any(np.abs(cross) < 1e-14):
        raise ValueError("degenerate triangle in mesh")
    flip = cross < 0
    triangles[flip] = triangles[flip][:, [0, 2, 1]]
    cross = np.abs(cross)

    dm = np.stack([d1, d2], axis=2)  # (M, 2, 2) columns are edges
    dm[flip] = np.stack([d2[flip], d1[flip]], axis=2)
    ref_inv = np.linalg.inv(dm)
    ref_area = 0.5 * cross

    # hinges: directed edge (i, j) of triangle (i, j, k) meets (j, i, l)
    opposite: dict[tuple[int, int], int] = {}
    for a, b, c in triangles:
        for i, j, k in ((a, b, c), (b, c, a), (c, a, b)):
            opposite[(int(i), int(j))] = int(k)
    hinges = []
    for (i, j), k in opposite.items():
        if i < j and (j, i) in opposite:
            hinges.append((i, j, k, opposite[(j, i)]))
    hinges_arr = np.array(sorted(hinges), dtype=np.int64).reshape(-1, 4)

    e = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    e.sort(axis=1)
    e = np.unique(e, axis=0)
    spacing = float(np.mean(np.linalg.norm(p[e[:, 0]] - p[e[:, 1]], axis=1)))

    points = np.zeros((p.shape[0], 3))
    points[:, :2] = p
    for arr in (points, triangles, hinges_arr, ref_inv, ref_area):
        arr.setflags(write=False)
    return Mesh(points=points, triangles=triangles, hinges=hinges_arr, ref_inv=ref_inv,
                ref_area=ref_area, centre=int(centre), marker=int(marker), spacing=spacing,
                kind=kind, shape=dict(shape))


def disk_mesh(n_rings: int = 12) -> Mesh:
    """Unit disk of concentric rings: one centre node, ``8k`` nodes on ring ``k``.

    ``n_rings = 12`` gives 625 nodes and 1152 triangles, the paper's resolution.
    In general ``N = 1 + 4 n (n + 1)`` and ``M = 8 n**2``.

    Parameters
    ----------
    n_rings : int
        Number of rings, >= 2.

    Returns
    -------
    Mesh
        Flat disk in the plane z = 0, radius 1; the marker is the rim node at
        (1, 0, 0).
    """
    n_rings = int(n_rings)
    if n_rings < 2:
        raise ValueError(f"n_rings must be >= 2, got {n_rings}")
    pts = [(0.0, 0.0)]
    ring_start = [0]
    for k in range(1, n_rings + 1):
        ring_start.append(len(pts))
        th = 2.0 * np.pi * np.arange(8 * k) / (8 * k)
        r = k / n_rings
        pts.extend(zip(r * np.cos(th), r * np.sin(th)))
    tris = []
    for j in range(8):
        tris.append((0, 1 + j, 1 + (j + 1) % 8))
    for k in range(2, n_rings + 1):
        n_in, n_out = 8 * (k - 1), 8 * k
        s_in, s_out = ring_start[k - 1], ring_start[k]
        i = o = 0
        # merge the two rings by angle (exact integer comparison of the next
        # fractional angles (i+1)/n_in and (o+1)/n_out); ties advance the outer ring
        while i < n_in or o < n_out:
            outer_first = o < n_out and (i >= n_in or (o + 1) * n_in <= (i + 1) * n_out)
            if outer_first:
                tris.append((s_in + i % n_in, s_out + o, s_out + (o + 1) % n_out))
                o += 1
            else:
                tris.append((s_in + i, s_out + o % n_out, s_in + (i + 1) % n_in))
                i += 1
    return _finish(np.array(pts), np.array(tris), centre=0, marker=ring_start[n_rings],
                   kind="disk", shape={"n_rings": n_rings, "triangulation": "rings"})


#: Gap between the outermost interior spiral node and the rim, in units of
#: ``1 / n_rings`` (0.5 gives the best smallest angle over n_rings 4-16).
_SPIRAL_RIM_GAP = 0.5


def spiral_disk_mesh(n_rings: int = 12) -> Mesh:
    """Unit disk triangulated from a Vogel (sunflower) spiral: a differently built mesh.

    The same node count as :func:`disk_mesh` (``N = 1 + 4 n (n + 1)``, ``M = 8 n**2``
    triangles) but no rings: a centre node, ``8 n`` rim nodes equally spaced on the
    unit circle (the ring mesh's rim spacing), and ``N - 8 n - 1`` interior nodes on
    a two-armed Vogel spiral (``r_k = r_max sqrt((k - 1/2) / K)``, ``theta_k = k``
    times the golden angle, ``k = 1..K``, each node with its mirror image through
    the centre, ``r_max = 1 - 0.5 / n``), joined by the Delaunay triangulation
    (:class:`scipy.spatial.Delaunay`). Node ``i`` and node :func:`c2_partner`
    ``(i)`` are exact negatives, so the mesh keeps the shear flow's symmetry of a
    rotation by 180 degrees about the disk's axis (which a tilt of the disk breaks)
    exactly, while it has none of the ring mesh's eightfold structure. The smallest
    triangle angle is about 21-23 degrees (the ring mesh's: 35-45).

    Parameters
    ----------
    n_rings : int
        Resolution, >= 2: the node spacing is about that of ``disk_mesh(n_rings)``.

    Returns
    -------
    Mesh
        Flat disk in z = 0, radius 1; the centre node is at the origin and the
        marker is the rim node at (1, 0, 0).
    """
    from scipy.spatial import Delaunay

    n_rings = int(n_rings)
    if n_rings < 2:
        raise ValueError(f"n_rings must be >= 2, got {n_rings}")
    n_total = 1 + 4 * n_rings * (n_rings + 1)
    n_rim = 8 * n_rings
    k_half = (n_total - n_rim - 1) // 2
    k = np.arange(1, k_half + 1)
    r = (1.0 - _SPIRAL_RIM_GAP / n_rings) * np.sqrt((k - 0.5) / k_half)
    th = k * np.pi * (3.0 - np.sqrt(5.0))
    half = np.column_stack([r * np.cos(th), r * np.sin(th)])
    tb = 2.0 * np.pi * np.arange(n_rim // 2) / n_rim
    rim = np.column_stack([np.cos(tb), np.sin(tb)])
    pts = np.vstack([[[0.0, 0.0]], half, -half, rim, -rim])
    tris = np.array(Delaunay(pts).simplices, dtype=np.int64)
    marker = 1 + 2 * k_half
    return _finish(pts, tris, centre=0, marker=marker, kind="disk",
                   shape={"n_rings": n_rings, "triangulation": "spiral"})


def c2_partner(mesh: Mesh) -> np.ndarray:
    """Index of each node's image under a rotation by 180 degrees about z, ``(N,)`` int64.

    For a mesh whose reference nodes are symmetric under ``(x, y) -> (-x, -y)``
    (the ring and spiral disks); the partner is the nearest node to ``-X_i``.

    Raises
    ------
    ValueError
        The node set is not symmetric (some ``-X_i`` has no node within 1e-9).
    """
    p = mesh.points[:, :2]
    from scipy.spatial import cKDTree

    d, j = cKDTree(p).query(-p)
    if np.max(d) > 1e-9:
        raise ValueError("the mesh's nodes are not symmetric under a rotation by 180 degrees")
    return j.astype(np.int64)


def rectangle_mesh(length: float = 2.0, width: float = 1.0, nx: int = 21, ny: int = 11) -> Mesh:
    """Flat rectangle ``[-L/2, L/2] x [-W/2, W/2]`` on an ``nx x ny`` node grid.

    Cells are split into two triangles along alternating diagonals (a "union
    jack" pattern), so the mesh has the rectangle's mirror symmetries.

    Parameters
    ----------
    length, width : float
        Side lengths in units of *a* (for the tumbling-rectangle case *a* is
        the half-length, so ``length = 2``).
    nx, ny : int
        Nodes along the length and the width, each >= 2.
    """
    if not (np.isfinite(length) and np.isfinite(width)) or length <= 0 or width <= 0:
        raise ValueError("rectangle length and width must be finite and > 0")
    nx, ny = int(nx), int(ny)
    if nx < 2 or ny < 2:
        raise ValueError("rectangle needs nx, ny >= 2")
    xs = np.linspace(-length / 2, length / 2, nx)
    ys = np.linspace(-width / 2, width / 2, ny)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    pts = np.column_stack([X.ravel(), Y.ravel()])

    def idx(i, j):
        return i * ny + j

    tris = []
    for i in range(nx - 1):
        for j in range(ny - 1):
            a, b, c, d = idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)
            if (i + j) % 2 == 0:
                tris += [(a, b, c), (a, c, d)]
            else:
                tris += [(a, b, d), (b, c, d)]
    centre = int(np.argmin(np.hypot(pts[:, 0], pts[:, 1])))
    marker = idx(nx - 1, ny // 2)
    return _finish(pts, np.array(tris), centre=centre, marker=marker, kind="rectangle",
                   shape={"length": float(length), "width": float(width), "nx": nx, "ny": ny})


def sheet_mesh(shape: str = "disk", n_rings: int = 12, aspect_ratio: float = 2.0,
               triangulation: str = "rings") -> Mesh:
    """The mesh a :class:`sim.params.SimConfig` asks for (``shape``, ``n_rings``,
    ``aspect_ratio``, ``triangulation``).

    ``"disk"``: :func:`disk_mesh` ``(n_rings)`` for ``triangulation="rings"``,
    :func:`spiral_disk_mesh` ``(n_rings)`` for ``"spiral"`` (ignored for the
    rectangle). ``"rectangle"``: length 2 (the half-length is the unit *a*), width
    ``2 / aspect_ratio``, on a grid of
    ``2 n_rings + 1`` nodes along the length and ``2 round(n_rings / aspect_ratio) + 1``
    (at least 3) across, so the node spacing is about ``1 / n_rings`` like the
    disk's rings and there is a centre line of nodes along the length.
    """
    if triangulation not in TRIANGULATIONS:
        raise ValueError(f"triangulation must be one of {', '.join(TRIANGULATIONS)}, "
                         f"got {triangulation!r}")
    if shape == "disk":
        return disk_mesh(n_rings) if triangulation == "rings" else spiral_disk_mesh(n_rings)
    if shape != "rectangle":
        raise ValueError(f"shape must be 'disk' or 'rectangle', got {shape!r}")
    n_rings = int(n_rings)
    if n_rings < 2:
        raise ValueError(f"n_rings must be >= 2, got {n_rings}")
    ar = float(aspect_ratio)
    if not np.isfinite(ar) or ar < 1:
        raise ValueError(f"aspect_ratio must be finite and >= 1, got {aspect_ratio!r}")
    ny = 2 * max(1, round(n_rings / ar)) + 1
    return rectangle_mesh(2.0, 2.0 / ar, 2 * n_rings + 1, ny)
