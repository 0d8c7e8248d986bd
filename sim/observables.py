"""Observables of a sheet configuration, computed at every save.

All lengths in units of *a*, curvatures in ``1/a``. Sign convention (shared with
:mod:`imaging`): a curvature is positive when the sheet is concave towards its
material normal, i.e. for the flat-start disk (normal +z) when its centre lies
below its rim (``z = c y**2`` with ``c > 0`` has ``kappa_y = 2c``).
"""

from __future__ import annotations

import numpy as np

from .mesh import Mesh

__all__ = ["OBSERVABLES", "observables", "centre_curvatures", "material_normal",
           "best_fit_normal", "area_ratio", "CENTRE_FIT_RADIUS"]

#: Radius (units of a) of the neighbourhood of the centre node used for the
#: quadratic fit of the centre curvatures; coarse meshes use at least
#: ``2.05 * mesh.spacing`` (the first two rings).
CENTRE_FIT_RADIUS = 0.3

#: names of the scalar observables returned by :func:`observables`, in order
OBSERVABLES = ("delta_z", "kappa_y", "kappa_x", "gaussian_curvature", "mean_curvature",
               "area_ratio", "normal_x", "normal_y", "normal_z", "marker_x", "marker_y",
               "marker_z", "centre_z")


def _triangle_normals(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Area-weighted (unnormalised, length = 2 area) triangle normals, (M, 3)."""
    p0, p1, p2 = (points[triangles[:, k]] for k in range(3))
    return np.cross(p1 - p0, p2 - p0)


def area_ratio(points: np.ndarray, mesh: Mesh) -> float:
    """Current area over reference area, A/A0."""
    n = _triangle_normals(points, mesh.triangles)
    return float(0.5 * np.linalg.norm(n, axis=1).sum() / mesh.ref_area.sum())


def material_normal(points: np.ndarray, mesh: Mesh) -> np.ndarray:
    """Unit mean of the triangle normals (follows the material orientation)."""
    n = _triangle_normals(points, mesh.triangles).sum(axis=0)
    return n / np.linalg.norm(n)


def best_fit_normal(points: np.ndarray, mesh: Mesh) -> np.ndarray:
    """Unit normal of the least-squares plane through all nodes, oriented like
    the material normal (so it does not flip sign arbitrarily between saves)."""
    c = points - points.mean(axis=0)
    _, _, vt = np.linalg.svd(c, full_matrices=False)
    n = vt[2]
    if n @ material_normal(points, mesh) < 0:
        n = -n
    return n


def centre_curvatures(points: np.ndarray, mesh: Mesh, *, radius: float | None = None
                      ) -> dict[str, float]:
    """Curvatures at the centre node from a local quadratic fit.

    The nodes within ``radius`` (reference distance; default
    :data:`CENTRE_FIT_RADIUS`, at least two rings) of the centre node are
    expressed in a local frame: normal ``n`` = material normal of that patch,
    ``e1`` = the lab x axis projected on the tangent plane, ``e2 = n x e1``
    (close to the lab y axis for a sheet near the flow-gradient plane). The
    height ``h(u, v) = c0 + c1 u + c2 v + c3 u^2 + c4 u v + c5 v^2`` is fitted
    by least squares on centred, scaled coordinates, and

    - ``kappa_y = h_vv / (1 + h_v^2)^{3/2}`` (normal curvature along e2, what the
      laser line measures), ``kappa_x`` likewise along e1;
    - Gaussian ``K = (h_uu h_vv - h_uv^2) / (1 + h_u^2 + h_v^2)^2``;
    - mean ``H`` from the first and second fundamental forms.

    Returns
    -------
    dict with ``kappa_y, kappa_x, gaussian_curvature, mean_curvature`` (1/a).
    """
    if radius is None:
        radius = max(CENTRE_FIT_RADIUS, 2.05 * mesh.spacing)
    ref = mesh.points
    c = mesh.centre
    sel = np.linalg.norm(ref - ref[c], axis=1) <= radius + 1e-12
    if sel.sum() < 6:
        raise ValueError("too few nodes near the centre for a quadratic fit")
    idx = np.flatnonzero(sel)
    # patch normal from the patch's triangles
    tri_sel = np.all(sel[mesh.triangles], axis=1)
    tri = mesh.triangles[tri_sel] if tri_sel.any() else mesh.triangles
    n = _triangle_normals(points, tri).sum(axis=0)
    n /= np.linalg.norm(n)
    ex = np.array([1.0, 0.0, 0.0])
    e1 = ex - (ex @ n) * n
    if np.linalg.norm(e1) < 1e-8:  # normal along x: fall back to lab y
        ey = np.array([0.0, 1.0, 0.0])
        e1 = ey - (ey @ n) * n
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    d = points[idx] - points[c]
    u, v, h = d @ e1, d @ e2, d @ n
    s = max(np.abs(u).max(), np.abs(v).max())
    us, vs = u / s, v / s
    A = np.column_stack([np.ones_like(us), us, vs, us * us, us * vs, vs * vs])
    coef, *_ = np.linalg.lstsq(A, h, rcond=None)
    hu, hv = coef[1] / s, coef[2] / s
    huu, huv, hvv = 2 * coef[3] / s**2, coef[4] / s**2, 2 * coef[5] / s**2
    g = 1.0 + hu * hu + hv * hv
    E, F, G = 1 + hu * hu, hu * hv, 1 + hv * hv
    L, M, N = huu / np.sqrt(g), huv / np.sqrt(g), hvv / np.sqrt(g)
    return {
        "kappa_y": float(hvv / (1 + hv * hv) ** 1.5),
        "kappa_x": float(huu / (1 + hu * hu) ** 1.5),
        "gaussian_curvature": float((huu * hvv - huv * huv) / g**2),
        "mean_curvature": float((E * N - 2 * F * M + G * L) / (2 * (E * G - F * F))),
    }


def observables(points: np.ndarray, mesh: Mesh) -> dict[str, float]:
    """All scalar observables of one configuration (names in :data:`OBSERVABLES`).

    - ``delta_z``: ``max z - min z`` over the nodes (the paper's Δz);
    - centre curvatures (see :func:`centre_curvatures`);
    - ``area_ratio``: A/A0;
    - ``normal_*``: unit normal of the best-fit plane;
    - ``marker_*``: position of the marked rim node (the paper's red dot);
    - ``centre_z``: height of the centre node.
    """
    out = {"delta_z": float(np.ptp(points[:, 2]))}
    out.update(centre_curvatures(points, mesh))
    out["area_ratio"] = area_ratio(points, mesh)
    n = best_fit_normal(points, mesh)
    out["normal_x"], out["normal_y"], out["normal_z"] = (float(v) for v in n)
    m = points[mesh.marker]
    out["marker_x"], out["marker_y"], out["marker_z"] = (float(v) for v in m)
    out["centre_z"] = float(points[mesh.centre, 2])
    return {k: out[k] for k in OBSERVABLES}
