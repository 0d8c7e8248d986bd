"""Tumbling of a rectangular sheet: orientation angle, centre-line curvature, Jeffery orbits.

Lab frame of :class:`sim.model.SimpleShear` (x flow, y gradient, z vorticity,
unit shear rate). The long axis of a rectangle (:func:`sim.mesh.sheet_mesh`)
is tracked by its angle ``phi`` in the flow-gradient plane, counted from the
flow direction towards the gradient direction; a rigid body turns clockwise
seen from +z, so ``phi`` decreases.

Jeffery (1922): an axisymmetric body of aspect ratio ``r`` with its axis in the
flow-gradient plane turns at ``dphi/dt = -(r**2 sin**2 phi + cos**2 phi) / (r**2 + 1)``
and its angle goes once round (2 pi) in ``T = 2 pi (r + 1/r)``. The same law,
with an *equivalent* aspect ratio, holds for any body with two mirror planes
turning about an axis along the vorticity; ``r**2`` is then the ratio of the
turning rates with the long axis across and along the flow, which is how
:func:`equivalent_aspect_ratio` measures it.

A sheet of zero hydrodynamic thickness whose plane contains the vorticity
(the paper's tumbling-rectangle start) is the limit ``r -> inf``: the normal
velocity of a flat sheet is the background flow's alone (in-plane forces make
no normal flow in the plane of a regularized-Stokeslet sheet), so
``dphi/dt = -sin**2 phi`` and ``cot phi = cot phi0 + t`` exactly; such a sheet
makes a single half turn through the compressional quadrant and then aligns
with the flow.
"""

from __future__ import annotations

import math

import numpy as np

from .mesh import Mesh

__all__ = [
    "centreline",
    "centreline_curvature",
    "equivalent_aspect_ratio",
    "half_turn_time",
    "jeffery_period",
    "jeffery_rate",
    "long_axis_angle",
    "rate_at",
]


def centreline(mesh: Mesh) -> np.ndarray:
    """Indices of the rectangle's nodes on its long centre line (reference y = 0), by x."""
    if mesh.kind != "rectangle":
        raise ValueError(f"a centre line needs a rectangle mesh, got {mesh.kind!r}")
    idx = np.flatnonzero(np.abs(mesh.points[:, 1]) < 1e-12)
    if idx.size < 3:
        raise ValueError("the rectangle has no centre line of nodes (use an odd ny)")
    return idx[np.argsort(mesh.points[idx, 0])]


def long_axis_angle(points: np.ndarray, mesh: Mesh) -> float:
    """Angle (radians, in (-pi, pi]) of the end-to-end vector of the centre line,
    projected on the flow-gradient plane, from +x towards +y."""
    c = centreline(mesh)
    d = points[c[-1]] - points[c[0]]
    return float(math.atan2(d[1], d[0]))


def centreline_curvature(points: np.ndarray, mesh: Mesh) -> np.ndarray:
    """Out-of-plane curvature ``kappa(s)`` (1/a) at the interior centre-line nodes.

    The deflection ``w(s)`` is taken along the unit normal of the sheet's
    least-squares plane, ``s`` along the end-to-end direction projected on that
    plane; ``kappa = w'' / (1 + w'**2)**1.5`` by three-point differences on the
    (non-uniform) nodes. Zero for a flat sheet whatever its orientation and
    in-plane strain; ``1/R`` for a centre line bent on a cylinder of radius R
    about the width axis (to O(h**2)).

    Returns
    -------
    (n - 2,) float64, signed (positive: concave towards the plane normal).
    """
    c = centreline(mesh)
    p = np.asarray(points, dtype=np.float64)
    q = p - p.mean(axis=0)
    _, _, vt = np.linalg.svd(q, full_matrices=False)
    n = vt[2]
    e = p[c[-1]] - p[c[0]]
    e = e - (e @ n) * n
    e /= np.linalg.norm(e)
    x = p[c] - p[c].mean(axis=0)
    s, w = x @ e, x @ n
    ds = np.diff(s)
    slope = np.diff(w) / ds
    w2 = 2.0 * np.diff(slope) / (s[2:] - s[:-2])
    w1 = (w[2:] - w[:-2]) / (s[2:] - s[:-2])
    return w2 / (1.0 + w1 * w1) ** 1.5


def jeffery_rate(phi, r: float):
    """Jeffery's ``dphi/dt`` (unit shear rate) at angle ``phi`` (radians); ``r = inf`` allowed."""
    phi = np.asarray(phi, dtype=np.float64)
    if math.isinf(r):
        return -np.sin(phi) ** 2
    return -(r * r * np.sin(phi) ** 2 + np.cos(phi) ** 2) / (r * r + 1.0)


def jeffery_period(r: float) -> float:
    """Jeffery's period ``2 pi (r + 1/r)`` (strain units) for the angle to go once round."""
    r = float(r)
    if not math.isfinite(r) or r <= 0:
        raise ValueError(f"aspect ratio must be finite and > 0, got {r!r}")
    return 2.0 * math.pi * (r + 1.0 / r)


def equivalent_aspect_ratio(rate_along_flow: float, rate_across_flow: float) -> float:
    """``r = sqrt(rate(phi = 90 deg) / rate(phi = 0))`` from Jeffery's law (signs ignored)."""
    a, b = abs(float(rate_along_flow)), abs(float(rate_across_flow))
    if not (a > 0 and math.isfinite(a) and math.isfinite(b)):
        raise ValueError("turning rates must be finite, the one along the flow > 0")
    return math.sqrt(b / a)


def _crossing(t: np.ndarray, phi: np.ndarray, target: float) -> tuple[int, slice]:
    """First step ``k`` where the decreasing ``phi`` crosses ``target``, and the four saved
    points around it (the cubic's support)."""
    k = np.flatnonzero((phi[:-1] >= target) & (phi[1:] < target))
    if k.size == 0:
        raise ValueError(f"phi(t) never crosses {target:g}")
    k = int(k[0])
    lo = max(0, min(k - 1, len(t) - 4))
    return k, slice(lo, lo + 4)


def rate_at(t: np.ndarray, phi: np.ndarray, target: float) -> float:
    """``dphi/dt`` where the unwrapped ``phi(t)`` (decreasing) first crosses ``target``.

    A cubic through the four saved points around the crossing is
    differentiated there (error O(dt_save**3) on smooth data).
    """
    t, phi = np.asarray(t, float), np.asarray(phi, float)
    _, sl = _crossing(t, phi, target)
    tc = np.interp(-target, -phi[sl], t[sl])
    coef = np.polyfit(t[sl] - tc, phi[sl], 3)
    return float(coef[-2])


def half_turn_time(t: np.ndarray, phi: np.ndarray, start: float) -> float:
    """Time for the unwrapped, decreasing ``phi(t)`` to go from ``start`` to ``start - pi``
    (cubic interpolation; half of Jeffery's period for a body with a two-fold axis)."""
    t, phi = np.asarray(t, float), np.asarray(phi, float)

    def cross(target):
        k, sl = _crossing(t, phi, target)
        roots = np.roots(np.polyfit(t[sl], phi[sl] - target, 3))
        roots = roots[np.isreal(roots)].real
        return float(roots[np.argmin(np.abs(roots - t[k]))])

    return cross(start - math.pi) - cross(start)
