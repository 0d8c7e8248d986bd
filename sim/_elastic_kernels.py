"""numba kernels for the sheet's elastic energies and forces (private).

Plain arrays only (layouts as in :mod:`sim.mesh`):

- ``points``    ``(N, 3)`` float64, current node positions;
- ``triangles`` ``(M, 3)`` int64, ``ref_inv`` ``(M, 2, 2)`` float64,
  ``ref_area`` ``(M,)`` float64;
- ``hinges``    ``(E, 4)`` int64 rows ``(i, j, k, l)``;
- ``out``       ``(N, 3)`` float64, preallocated; force kernels *add* into it
  (the caller zeroes it), so several kernels can accumulate into one array.

Energies (nondimensional, see :mod:`sim.params`):

- stretching ``W = coeff * sum_t A0_t (I_t - 3) / 2`` with
  ``I = tr C + 1/det C``, ``C = F^T F``, ``F = [x1-x0, x2-x0] @ ref_inv``;
- bending ``E_b = coeff * sum_e (1 - n1 . n2)`` over the hinges.

Forces are ``-dE/dX``. With ``P = dW/dF = coeff A0 (F - F C^-1 / det C)``
(3x2) and ``G = P @ ref_inv^T`` the forces on the triangle's nodes are
``-G[:,0]`` (node 1), ``-G[:,1]`` (node 2) and ``G[:,0] + G[:,1]`` (node 0).
For a hinge, ``d(n1.n2) = v1 . dN1 + v2 . dN2`` with ``N`` the unnormalised
normal and ``v1 = (n2 - c n1)/|N1|``; for ``N = a x b`` (``a = p1-p0``,
``b = p2-p0``), ``v . dN = da . (b x v) + db . (v x a)``.
"""

from __future__ import annotations

import numpy as np
from numba import prange

from ._numba_cache import njit

_JIT = dict(cache=True, fastmath=True, error_model="numpy")


@njit(cache=True, inline="always")
def _hinge_geometry(points, i, j, k, l):
    """Edge vectors and unnormalised normals of the hinge ``(i, j, k, l)``.

    ``a = j - i`` (the shared edge), ``b = k - i``, ``c = l - j``;
    ``N1 = a x b`` (triangle ``(i, j, k)``) and ``N2 = (i - j) x (l - j) = -a x c``
    (triangle ``(j, i, l)``). Returns the 15 components
    ``(ax, ay, az, bx, by, bz, cx, cy, cz, n1x, n1y, n1z, n2x, n2y, n2z)``;
    inlined into each hinge kernel, so it costs nothing over writing it out.
    """
    ax = points[j, 0] - points[i, 0]
    ay = points[j, 1] - points[i, 1]
    az = points[j, 2] - points[i, 2]
    bx = points[k, 0] - points[i, 0]
    by = points[k, 1] - points[i, 1]
    bz = points[k, 2] - points[i, 2]
    cx = points[l, 0] - points[j, 0]
    cy = points[l, 1] - points[j, 1]
    cz = points[l, 2] - points[j, 2]
    n1x = ay * bz - az * by
    n1y = az * bx - ax * bz
    n1z = ax * by - ay * bx
    n2x = -(ay * cz - az * cy)
    n2y = -(az * cx - ax * cz)
    n2z = -(ax * cy - ay * cx)
    return ax, ay, az, bx, by, bz, cx, cy, cz, n1x, n1y, n1z, n2x, n2y, n2z


@njit(**_JIT)
def stretching_energy_kernel(points, triangles, ref_inv, ref_area, coeff):
    """Neo-Hookean membrane energy (float)."""
    total = 0.0
    for t in range(triangles.shape[0]):
        i0 = triangles[t, 0]
        i1 = triangles[t, 1]
        i2 = triangles[t, 2]
        a00 = ref_inv[t, 0, 0]
        a01 = ref_inv[t, 0, 1]
        a10 = ref_inv[t, 1, 0]
        a11 = ref_inv[t, 1, 1]
        c00 = 0.0
        c01 = 0.0
        c11 = 0.0
        for d in range(3):
            e1 = points[i1, d] - points[i0, d]
            e2 = points[i2, d] - points[i0, d]
            f0 = e1 * a00 + e2 * a10
            f1 = e1 * a01 + e2 * a11
            c00 += f0 * f0
            c01 += f0 * f1
            c11 += f1 * f1
        det = c00 * c11 - c01 * c01
        total += ref_area[t] * (c00 + c11 + 1.0 / det - 3.0)
    return 0.5 * coeff * total


@njit(**_JIT)
def stretching_forces_kernel(points, triangles, ref_inv, ref_area, coeff, out):
    """Add the neo-Hookean forces ``-dW/dX`` into ``out`` (N, 3)."""
    for t in range(triangles.shape[0]):
        i0 = triangles[t, 0]
        i1 = triangles[t, 1]
        i2 = triangles[t, 2]
        a00 = ref_inv[t, 0, 0]
        a01 = ref_inv[t, 0, 1]
        a10 = ref_inv[t, 1, 0]
        a11 = ref_inv[t, 1, 1]
        ex1 = points[i1, 0] - points[i0, 0]
        ey1 = points[i1, 1] - points[i0, 1]
        ez1 = points[i1, 2] - points[i0, 2]
        ex2 = points[i2, 0] - points[i0, 0]
        ey2 = points[i2, 1] - points[i0, 1]
        ez2 = points[i2, 2] - points[i0, 2]
        # F = [e1, e2] @ ref_inv: columns u (= F[:,0]) and v (= F[:,1])
        ux = ex1 * a00 + ex2 * a10
        uy = ey1 * a00 + ey2 * a10
        uz = ez1 * a00 + ez2 * a10
        vx = ex1 * a01 + ex2 * a11
        vy = ey1 * a01 + ey2 * a11
        vz = ez1 * a01 + ez2 * a11
        c00 = ux * ux + uy * uy + uz * uz
        c01 = ux * vx + uy * vy + uz * vz
        c11 = vx * vx + vy * vy + vz * vz
        det = c00 * c11 - c01 * c01
        # F C^-1 / det C = F adj(C) / det^2
        s = 1.0 / (det * det)
        k00 = c11 * s
        k01 = -c01 * s
        k11 = c00 * s
        w = coeff * ref_area[t]
        # P = w (F - F K), columns p (0) and q (1)
        px = w * (ux - (ux * k00 + vx * k01))
        py = w * (uy - (uy * k00 + vy * k01))
        pz = w * (uz - (uz * k00 + vz * k01))
        qx = w * (vx - (ux * k01 + vx * k11))
        qy = w * (vy - (uy * k01 + vy * k11))
        qz = w * (vz - (uz * k01 + vz * k11))
        # G = P @ ref_inv^T: g1 = dW/dx1, g2 = dW/dx2
        g1x = px * a00 + qx * a01
        g1y = py * a00 + qy * a01
        g1z = pz * a00 + qz * a01
        g2x = px * a10 + qx * a11
        g2y = py * a10 + qy * a11
        g2z = pz * a10 + qz * a11
        out[i1, 0] -= g1x
        out[i1, 1] -= g1y
        out[i1, 2] -= g1z
        out[i2, 0] -= g2x
        out[i2, 1] -= g2y
        out[i2, 2] -= g2z
        out[i0, 0] += g1x + g2x
        out[i0, 1] += g1y + g2y
        out[i0, 2] += g1z + g2z


@njit(**_JIT)
def bending_energy_kernel(points, hinges, coeff):
    """Dihedral bending energy ``coeff * sum (1 - n1.n2)`` (float)."""
    total = 0.0
    for e in range(hinges.shape[0]):
        i = hinges[e, 0]
        j = hinges[e, 1]
        k = hinges[e, 2]
        l = hinges[e, 3]
        (ax, ay, az, bx, by, bz, cx, cy, cz,
         n1x, n1y, n1z, n2x, n2y, n2z) = _hinge_geometry(points, i, j, k, l)
        l1 = np.sqrt(n1x * n1x + n1y * n1y + n1z * n1z)
        l2 = np.sqrt(n2x * n2x + n2y * n2y + n2z * n2z)
        total += 1.0 - (n1x * n2x + n1y * n2y + n1z * n2z) / (l1 * l2)
    return coeff * total


@njit(**_JIT)
def bending_forces_kernel(points, hinges, coeff, out):
    """Add the dihedral bending forces ``-dE_b/dX`` into ``out`` (N, 3)."""
    for e in range(hinges.shape[0]):
        i = hinges[e, 0]
        j = hinges[e, 1]
        k = hinges[e, 2]
        l = hinges[e, 3]
        # triangle 1 = (i, j, k): a1 = j - i, b1 = k - i; triangle 2 = (j, i, l):
        # a2 = i - j = -a1, b2 = l - j
        (a1x, a1y, a1z, b1x, b1y, b1z, b2x, b2y, b2z,
         n1x, n1y, n1z, n2x, n2y, n2z) = _hinge_geometry(points, i, j, k, l)
        a2x = -a1x
        a2y = -a1y
        a2z = -a1z
        r1 = 1.0 / np.sqrt(n1x * n1x + n1y * n1y + n1z * n1z)
        r2 = 1.0 / np.sqrt(n2x * n2x + n2y * n2y + n2z * n2z)
        n1x *= r1
        n1y *= r1
        n1z *= r1
        n2x *= r2
        n2y *= r2
        n2z *= r2
        c = n1x * n2x + n1y * n2y + n1z * n2z
        # force = -dE/dX = coeff * d(n1.n2)/dX
        v1x = coeff * (n2x - c * n1x) * r1
        v1y = coeff * (n2y - c * n1y) * r1
        v1z = coeff * (n2z - c * n1z) * r1
        v2x = coeff * (n1x - c * n2x) * r2
        v2y = coeff * (n1y - c * n2y) * r2
        v2z = coeff * (n1z - c * n2z) * r2
        # triangle 1: grad wrt j (p1) = b1 x v1, wrt k (p2) = v1 x a1
        gjx = b1y * v1z - b1z * v1y
        gjy = b1z * v1x - b1x * v1z
        gjz = b1x * v1y - b1y * v1x
        gkx = v1y * a1z - v1z * a1y
        gky = v1z * a1x - v1x * a1z
        gkz = v1x * a1y - v1y * a1x
        # triangle 2: p0 = j, p1 = i (grad b2 x v2), p2 = l (grad v2 x a2)
        hix = b2y * v2z - b2z * v2y
        hiy = b2z * v2x - b2x * v2z
        hiz = b2x * v2y - b2y * v2x
        hlx = v2y * a2z - v2z * a2y
        hly = v2z * a2x - v2x * a2z
        hlz = v2x * a2y - v2y * a2x
        out[j, 0] += gjx - hix - hlx
        out[j, 1] += gjy - hiy - hly
        out[j, 2] += gjz - hiz - hlz
        out[k, 0] += gkx
        out[k, 1] += gky
        out[k, 2] += gkz
        out[i, 0] += hix - gjx - gkx
        out[i, 1] += hiy - gjy - gky
        out[i, 2] += hiz - gjz - gkz
        out[l, 0] += hlx
        out[l, 1] += hly
        out[l, 2] += hlz


@njit(**_JIT)
def elastic_forces_kernel(points, triangles, ref_inv, ref_area, hinges,
                          stretch_coeff, bend_coeff, out):
    """Zero ``out`` (N, 3) and write the total elastic force into it."""
    for n in range(out.shape[0]):
        out[n, 0] = 0.0
        out[n, 1] = 0.0
        out[n, 2] = 0.0
    stretching_forces_kernel(points, triangles, ref_inv, ref_area, stretch_coeff, out)
    bending_forces_kernel(points, hinges, bend_coeff, out)


@njit(**_JIT)
def _elastic_chunk(points, triangles, ref_inv, ref_area, hinges, stretch_coeff, bend_coeff,
                   work, c):
    # chunk c of C: its share of the triangles and hinges, into its own work[c] (N, 3)
    nc = work.shape[0]
    nt = triangles.shape[0]
    nh = hinges.shape[0]
    t0 = (nt * c) // nc
    t1 = (nt * (c + 1)) // nc
    h0 = (nh * c) // nc
    h1 = (nh * (c + 1)) // nc
    w = work[c]
    for n in range(w.shape[0]):
        w[n, 0] = 0.0
        w[n, 1] = 0.0
        w[n, 2] = 0.0
    stretching_forces_kernel(points, triangles[t0:t1], ref_inv[t0:t1], ref_area[t0:t1],
                             stretch_coeff, w)
    bending_forces_kernel(points, hinges[h0:h1], bend_coeff, w)


@njit(**_JIT)
def _elastic_reduce(work, n, out):
    ax = 0.0
    ay = 0.0
    az = 0.0
    for c in range(work.shape[0]):
        ax += work[c, n, 0]
        ay += work[c, n, 1]
        az += work[c, n, 2]
    out[n, 0] = ax
    out[n, 1] = ay
    out[n, 2] = az


@njit(**_JIT)
def elastic_forces_chunked_serial(points, triangles, ref_inv, ref_area, hinges,
                                  stretch_coeff, bend_coeff, work, out):
    """Write the total elastic force into ``out`` (N, 3), in C chunks.

    ``work`` ``(C, N, 3)``: chunk ``c`` adds the forces of its share of the
    triangles and hinges into ``work[c]``; the chunks are summed in order.
    :func:`elastic_forces_chunked_parallel` runs the chunks on threads and
    gives bit-identical results.
    """
    for c in range(work.shape[0]):
        _elastic_chunk(points, triangles, ref_inv, ref_area, hinges, stretch_coeff,
                       bend_coeff, work, c)
    for n in range(out.shape[0]):
        _elastic_reduce(work, n, out)


@njit(cache=True, fastmath=True, error_model="numpy", parallel=True)
def elastic_forces_chunked_parallel(points, triangles, ref_inv, ref_area, hinges,
                                    stretch_coeff, bend_coeff, work, out):
    """As :func:`elastic_forces_chunked_serial` (bit-identical), chunks on numba's threads."""
    for c in prange(work.shape[0]):
        _elastic_chunk(points, triangles, ref_inv, ref_area, hinges, stretch_coeff,
                       bend_coeff, work, c)
    for n in prange(out.shape[0]):
        _elastic_reduce(work, n, out)


@njit(**_JIT)
def dihedral_angles_kernel(points, hinges, out):
    """Signed dihedral angles (E,) into ``out``; > 0 where the sheet bends
    towards its normal (``theta = atan2((n2 x n1) . e_hat, n1 . n2)``)."""
    for e in range(hinges.shape[0]):
        i = hinges[e, 0]
        j = hinges[e, 1]
        k = hinges[e, 2]
        l = hinges[e, 3]
        (ax, ay, az, bx, by, bz, cx, cy, cz,
         n1x, n1y, n1z, n2x, n2y, n2z) = _hinge_geometry(points, i, j, k, l)
        r1 = 1.0 / np.sqrt(n1x * n1x + n1y * n1y + n1z * n1z)
        r2 = 1.0 / np.sqrt(n2x * n2x + n2y * n2y + n2z * n2z)
        ra = 1.0 / np.sqrt(ax * ax + ay * ay + az * az)
        cos_t = (n1x * n2x + n1y * n2y + n1z * n2z) * r1 * r2
        # (n2 x n1) . a_hat
        sx = n2y * n1z - n2z * n1y
        sy = n2z * n1x - n2x * n1z
        sz = n2x * n1y - n2y * n1x
        sin_t = (sx * ax + sy * ay + sz * az) * r1 * r2 * ra
        out[e] = np.arctan2(sin_t, cos_t)
