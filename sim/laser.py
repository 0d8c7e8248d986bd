"""Synthetic laser-sheet intersections: the curve the camera would see on a mesh.

The laser sheet is the plane ``z = tan(alpha) (x - x0)`` of the lab frame: it
contains the y direction and is inclined at ``alpha`` to the undeformed disk
plane z = 0; the camera looks down z. On a flat disk it draws the line
x = x0; where the surface rises by dz the line moves by dz / tan(alpha)
towards +x. Imaging measures ``kappa = tan(alpha) x''(y) / (1 + z'^2)^{3/2}``
at the disk centre from the projected curve x(y).

The intersection is exact for the piecewise-linear mesh: on every triangle
edge whose end nodes lie on opposite sides of the plane, the crossing point is
linearly interpolated; each crossed triangle contributes one segment between
its two crossed edges, and segments are chained through their shared edges
into polylines. A node exactly on the plane is treated as lying just above it
(symbolic perturbation), so every triangle is crossed either twice or not at
all and the chaining stays consistent; the resulting zero-length pieces are
removed.

Units are whatever the mesh uses (``sim`` works in disk radii).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._validate import finite_positive

__all__ = ["LaserSheet", "intersect_mesh", "intersect_mesh_pieces", "plane_offset",
           "mesh_surface"]


@dataclass(frozen=True)
class LaserSheet:
    """The plane ``z = tan(angle) (x - x0)``.

    Parameters
    ----------
    angle_deg : float
        Inclination *alpha* to the plane z = 0, in degrees, 0 < alpha < 90.
    x0 : float
        Where the sheet meets z = 0 (the line's position on a flat disk), in
        mesh length units.
    """

    angle_deg: float = 45.0
    x0: float = 0.0

    def __post_init__(self):
        a, x0 = float(self.angle_deg), float(self.x0)
        if not (0.0 < a < 90.0):
            raise ValueError(f"laser angle_deg must be in (0, 90), got {self.angle_deg!r}")
        if not math.isfinite(x0):
            raise ValueError(f"laser x0 must be finite, got {self.x0!r}")
        object.__setattr__(self, "angle_deg", a)
        object.__setattr__(self, "x0", x0)

    @property
    def tan_alpha(self) -> float:
        return math.tan(math.radians(self.angle_deg))


def plane_offset(points: np.ndarray, sheet: LaserSheet) -> np.ndarray:
    """``z - tan(alpha) (x - x0)`` for each point, ``(N,)``: > 0 above the sheet."""
    p = np.asarray(points, dtype=np.float64)
    return p[:, 2] - sheet.tan_alpha * (p[:, 0] - sheet.x0)


def _validate(points, triangles) -> tuple[np.ndarray, np.ndarray]:
    p = np.asarray(points, dtype=np.float64)
    t = np.asarray(triangles)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"points must have shape (N, 3), got {p.shape}")
    if t.ndim != 2 or t.shape[1] != 3 or not np.issubdtype(t.dtype, np.integer):
        raise ValueError(f"triangles must be integers of shape (M, 3), got {t.dtype} {t.shape}")
    if t.size and (t.min() < 0 or t.max() >= p.shape[0]):
        raise ValueError("triangles refer to nodes outside points")
    if not np.all(np.isfinite(p)):
        raise ValueError("points contain non-finite values")
    return p, t.astype(np.int64, copy=False)


def _segments(p: np.ndarray, tri: np.ndarray, f: np.ndarray):
    """Crossing points (one per crossed edge) and the segment between them per triangle.

    Returns ``(xyz (U, 3), seg (S, 2))``: ``seg`` indexes rows of ``xyz``.
    """
    above = f >= 0.0  # a node on the plane counts as above it
    s = above[tri]  # (M, 3)
    crossed_tri = s.any(axis=1) & ~s.all(axis=1)
    t = tri[crossed_tri]
    s = s[crossed_tri]
    if t.shape[0] == 0:
        return np.empty((0, 3)), np.empty((0, 2), dtype=np.int64)
    a_idx = np.array([0, 1, 2])
    b_idx = np.array([1, 2, 0])
    ea, eb = t[:, a_idx], t[:, b_idx]  # (Mc, 3) edge end nodes
    cross = s[:, a_idx] != s[:, b_idx]  # exactly two True per row
    lo, hi = np.minimum(ea, eb)[cross], np.maximum(ea, eb)[cross]
    n = p.shape[0]
    keys = (lo * n + hi).reshape(-1, 2)  # row-major: the two crossed edges of each triangle
    uniq, inv = np.unique(keys, return_inverse=True)
    seg = inv.reshape(-1, 2)
    i, j = uniq // n, uniq % n
    w = f[i] / (f[i] - f[j])  # f[i], f[j] on opposite sides (zero counts as above)
    xyz = p[i] + w[:, None] * (p[j] - p[i])
    return xyz, seg


def _chain(n_nodes: int, seg: np.ndarray) -> list[tuple[list[int], bool]]:
    """Chain segments (pairs of node ids) into ``(node ids, closed)`` paths and cycles."""
    nbr = np.full((n_nodes, 2), -1, dtype=np.int64)
    deg = np.zeros(n_nodes, dtype=np.int64)
    for a, b in seg:
        for u, v in ((a, b), (b, a)):
            if deg[u] >= 2:
                raise ValueError("mesh is not a manifold along the laser line "
                                 "(an edge shared by more than two triangles)")
            nbr[u, deg[u]] = v
            deg[u] += 1
    seen = np.zeros(n_nodes, dtype=bool)
    pieces: list[tuple[list[int], bool]] = []
    starts = list(np.flatnonzero(deg == 1)) + list(np.flatnonzero(deg == 2))
    for s0 in starts:
        if seen[s0]:
            continue
        path = [int(s0)]
        seen[s0] = True
        prev, cur = -1, int(s0)
        while True:
            nxt = -1
            for k in range(deg[cur]):
                c = int(nbr[cur, k])
                if c != prev and not seen[c]:
                    nxt = c
                    break
            if nxt < 0:
                break
            path.append(nxt)
            seen[nxt] = True
            prev, cur = cur, nxt
        closed = len(path) > 2 and deg[path[0]] == 2 and path[0] in nbr[path[-1], :deg[path[-1]]]
        pieces.append((path, bool(closed)))
    return pieces


def _dedupe(xyz: np.ndarray) -> np.ndarray:
    if xyz.shape[0] < 2:
        return xyz
    scale = max(float(np.max(np.abs(xyz))), 1e-300)
    step = np.max(np.abs(np.diff(xyz, axis=0)), axis=1)
    keep = np.concatenate([[True], step > 1e-14 * scale])
    return xyz[keep]


def intersect_mesh_pieces(points, triangles, sheet: LaserSheet) -> list[np.ndarray]:
    """All connected pieces of the plane-mesh intersection, longest first.

    Parameters
    ----------
    points : (N, 3) array_like
        Node positions.
    triangles : (M, 3) int array_like
        Node indices of each triangle.
    sheet : LaserSheet

    Returns
    -------
    list of (K, 3) float64 arrays
        Each an ordered polyline; open pieces run from rim to rim, oriented so
        that y increases from the first point to the last; a closed piece
        starts at its lowest-y point (not repeated at the end).
    """
    if not isinstance(sheet, LaserSheet):
        raise ValueError("sheet must be a LaserSheet")
    p, tri = _validate(points, triangles)
    f = plane_offset(p, sheet)
    xyz, seg = _segments(p, tri, f)
    if seg.shape[0] == 0:
        return []
    pieces = []
    for path, closed in _chain(xyz.shape[0], seg):
        c = _dedupe(xyz[path])
        if c.shape[0] < 2:
            continue
        if closed:
            c = np.roll(c, -int(np.argmin(c[:, 1])), axis=0)
        elif c[-1, 1] < c[0, 1]:
            c = c[::-1]
        pieces.append(np.ascontiguousarray(c))
    pieces.sort(key=lambda c: -float(np.sum(np.linalg.norm(np.diff(c, axis=0), axis=1))))
    return pieces


def intersect_mesh(points, triangles, sheet: LaserSheet) -> np.ndarray:
    """The laser line on a mesh: the longest piece of the plane-mesh intersection.

    Parameters
    ----------
    points : (N, 3) array_like
        Node positions (lab frame).
    triangles : (M, 3) int array_like
        Node indices of each triangle.
    sheet : LaserSheet
        The laser plane ``z = tan(alpha) (x - x0)``.

    Returns
    -------
    (K, 3) float64
        Ordered polyline on the plane, y increasing from first to last point
        (see :func:`intersect_mesh_pieces`); ``(0, 3)`` when the plane misses
        the mesh.
    """
    pieces = intersect_mesh_pieces(points, triangles, sheet)
    return pieces[0] if pieces else np.empty((0, 3))


def mesh_surface(points, triangles, *, scale: float = 1.0, centre=(0.0, 0.0)):
    """The mesh as a height field seen from the camera: ``(height(x, y), inside(x, y))``.

    For rendering synthetic camera frames of a simulated disk (e.g. with
    :func:`imaging.synthetic.render_frame`, which takes exactly these two
    callables). ``height`` is the mesh's own piecewise-linear surface over its
    triangles projected on z = 0 (so its laser line is the one
    :func:`intersect_mesh` finds), valid while that projection does not fold;
    it returns 0 outside the disk. ``inside`` is True on the projected disk.

    Parameters
    ----------
    points : (N, 3) array_like
        Node positions (mesh units, e.g. disk radii).
    triangles : (M, 3) int array_like
    scale : float
        Length of one mesh unit in the caller's units (e.g. the disk radius in
        metres): both callables take and ``height`` returns the caller's units.
    centre : (float, float)
        Mesh (x, y) that maps to the caller's origin (e.g. the centre node's).
    """
    from matplotlib.tri import LinearTriInterpolator, Triangulation

    p, tri = _validate(points, triangles)
    scale = finite_positive("scale", scale)
    cx, cy = (float(c) for c in centre)
    triang = Triangulation(p[:, 0] - cx, p[:, 1] - cy, tri)
    interp = LinearTriInterpolator(triang, p[:, 2])
    finder = triang.get_trifinder()

    def height(x, y):
        z = interp(np.asarray(x, dtype=np.float64) / scale, np.asarray(y, dtype=np.float64) / scale)
        return scale * np.ma.filled(z.astype(np.float64), 0.0)

    def inside(x, y):
        return finder(np.asarray(x, dtype=np.float64) / scale,
                      np.asarray(y, dtype=np.float64) / scale) >= 0

    return height, inside
