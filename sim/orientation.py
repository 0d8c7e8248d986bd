"""Initial orientation of the sheet: a rigid rotation of the reference sheet.

The reference mesh always lies in the plane z = 0 (normal +z). A run may start
from that sheet rotated rigidly about the origin (the sheet's centre). The
rotation is given as three angles in degrees, ``(rx, ry, rz)``: rotate about
the lab x axis by ``rx``, then about the lab y axis by ``ry``, then about the
lab z axis by ``rz`` (extrinsic x-y-z), i.e. ``R = Rz(rz) @ Ry(ry) @ Rx(rx)``,
each right-handed (counter-clockwise seen from the axis' positive end).

Lab frame (:class:`sim.model.SimpleShear`): x flow, y gradient, z vorticity.
Example, the paper's tumbling rectangle (long edge along the reference x axis):
``(90, 0, -10)`` stands the sheet in the flow-vorticity plane (its width along z,
its normal along -y), then turns it 10 degrees about the vorticity axis, so the
long edge lies in the flow-gradient plane at 10 degrees from the flow direction,
tilted into the compressional quadrant (the sheet rotates clockwise seen from +z).

The elastic energy depends on the configuration only through edge lengths,
triangle metrics and dihedral angles, so the rotated reference is an exact
equilibrium (zero energy, zero force; tested).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["axis_rotation", "check_orientation", "orient", "rotation_matrix"]


def check_orientation(orientation) -> tuple[float, float, float]:
    """Validate ``(rx, ry, rz)`` (degrees, finite) and return it as floats."""
    try:
        vals = tuple(float(v) for v in orientation)
    except (TypeError, ValueError):
        raise ValueError(f"orientation must be three angles in degrees (rx, ry, rz), "
                         f"got {orientation!r}") from None
    if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
        raise ValueError(f"orientation must be three finite angles in degrees (rx, ry, rz), "
                         f"got {orientation!r}")
    return vals


def axis_rotation(axis: int, angle_deg: float) -> np.ndarray:
    """Right-handed rotation ``(3, 3)`` by ``angle_deg`` about lab axis 0, 1 or 2."""
    c, s = math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    r = np.eye(3)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


def rotation_matrix(orientation) -> np.ndarray:
    """``R = Rz(rz) @ Ry(ry) @ Rx(rx)`` (3, 3) for ``orientation = (rx, ry, rz)`` in degrees."""
    rx, ry, rz = check_orientation(orientation)
    return axis_rotation(2, rz) @ axis_rotation(1, ry) @ axis_rotation(0, rx)


def orient(points: np.ndarray, orientation) -> np.ndarray:
    """Rotate node positions ``(N, 3)`` about the origin; ``None`` returns a copy."""
    p = np.array(points, dtype=np.float64, copy=True)
    if orientation is None:
        return p
    return p @ rotation_matrix(orientation).T
