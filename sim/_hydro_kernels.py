"""Private numba kernels for regularized Stokeslets (Cortez, Fauci & Medovikov 2005).

Free space, viscosity 1, the ``1/(8 pi)`` included::

    u(x_t) = sum_s [(r**2 + 2 eps**2) f_s + (f_s . r) r] / (8 pi (r**2 + eps**2)**1.5),
    r = x_t - x_s.

All kernels take *struct-of-arrays* inputs (separate contiguous 1-D ``x, y, z``
and ``fx, fy, fz`` arrays) so that the inner loop over sources is a unit-stride
reduction that LLVM vectorizes, and write into a preallocated ``(T, 3)`` output
(written once per target, outside the inner loop). The ``s == t`` term is
included: it is finite (``f / (4 pi eps)``).

Validation lives in :mod:`sim.hydro`; these functions trust their inputs.

Kernels
-------
- ``stokeslet_serial`` / ``stokeslet_parallel``: float64 throughout
  (``parallel=True``, ``prange`` over targets).
- ``stokeslet_f32_serial`` / ``stokeslet_f32_parallel``: positions, forces and
  the per-pair arithmetic in float32; per target, the sources are summed in
  float32 over blocks of ``F32_BLOCK`` and the block sums added in float64
  (rather than widening every term to float64, which halves the SIMD width).
- ``stokeslet_sym_serial`` / ``stokeslet_sym_parallel``: float64, targets = sources
  (the sheet's own velocities). The Stokeslet tensor is even in ``r``, so each pair
  ``i < j`` is evaluated once and used for both nodes: the inner loop over
  ``j > i`` reduces into node ``i`` and adds into the struct-of-arrays
  accumulators of node ``j`` (unit stride, so it still vectorizes, where an
  ``(N, 3)`` scatter does not). Half the divisions and square roots of
  ``stokeslet_serial``.
  The parallel form splits the triangular row range into chunks of equal pair
  counts, one private accumulator per chunk, summed at the end.
- ``stokeslet_sym_f32_serial``: the pair-symmetric sum with float32 pair terms and
  float64 accumulation (tiles of ``F32_BLOCK`` x ``F32_BLOCK`` pairs summed in
  float32, then added in float64).
- ``mobility_fill``: the dense ``(3N, 3N)`` node-major mobility matrix.
"""

from __future__ import annotations

import math

# Threading settings (a bounded OpenMP spin, GOMP_SPINCOUNT) are
# applied by the command line, not at import: sim.threads.apply_thread_settings.
import numpy as np
from numba import prange

from ._numba_cache import njit

__all__ = ["stokeslet_serial", "stokeslet_parallel", "stokeslet_f32_serial",
           "stokeslet_f32_parallel", "stokeslet_sym_serial", "stokeslet_sym_parallel",
           "stokeslet_sym_f32_serial", "sym_row_split", "mobility_fill", "F32_BLOCK"]

_C = 1.0 / (8.0 * math.pi)


@njit(cache=True, fastmath=True, error_model="numpy", inline="always")
def _one_target(xt, yt, zt, sx, sy, sz, fx, fy, fz, eps2):
    ax = 0.0
    ay = 0.0
    az = 0.0
    for j in range(sx.shape[0]):
        dx = xt - sx[j]
        dy = yt - sy[j]
        dz = zt - sz[j]
        d2 = dx * dx + dy * dy + dz * dz + eps2
        inv = 1.0 / d2
        h3 = inv * np.sqrt(inv)
        a = (d2 + eps2) * h3
        b = (fx[j] * dx + fy[j] * dy + fz[j] * dz) * h3
        ax += a * fx[j] + b * dx
        ay += a * fy[j] + b * dy
        az += a * fz[j] + b * dz
    return ax, ay, az


@njit(cache=True, fastmath=True, error_model="numpy")
def stokeslet_serial(tx, ty, tz, sx, sy, sz, fx, fy, fz, eps2, out):
    """Velocities at targets ``(tx, ty, tz)`` into ``out`` ``(T, 3)``; one thread."""
    for i in range(tx.shape[0]):
        ax, ay, az = _one_target(tx[i], ty[i], tz[i], sx, sy, sz, fx, fy, fz, eps2)
        out[i, 0] = _C * ax
        out[i, 1] = _C * ay
        out[i, 2] = _C * az


@njit(cache=True, fastmath=True, error_model="numpy", parallel=True)
def stokeslet_parallel(tx, ty, tz, sx, sy, sz, fx, fy, fz, eps2, out):
    """As :func:`stokeslet_serial`, targets split over numba threads."""
    for i in prange(tx.shape[0]):
        ax, ay, az = _one_target(tx[i], ty[i], tz[i], sx, sy, sz, fx, fy, fz, eps2)
        out[i, 0] = _C * ax
        out[i, 1] = _C * ay
        out[i, 2] = _C * az


#: Float32 partial sums cover at most this many sources before being added in float64.
F32_BLOCK = 512


@njit(cache=True, fastmath=True, error_model="numpy")
def _block_f32(xt, yt, zt, sx, sy, sz, fx, fy, fz, eps2, j0, j1):
    # every operand is float32 (eps2 and the constants included) so the loop
    # runs at float32 SIMD width; the vectorized reduction keeps one partial
    # sum per lane, so each float32 partial sum holds only a few dozen terms
    one = np.float32(1.0)
    bx = np.float32(0.0)
    by = np.float32(0.0)
    bz = np.float32(0.0)
    # unsigned offsets: no negative-index wraparound check, so LLVM vectorizes
    for k in range(np.uint64(j1 - j0)):
        j = np.uint64(j0) + k
        dx = xt - sx[j]
        dy = yt - sy[j]
        dz = zt - sz[j]
        d2 = dx * dx + dy * dy + dz * dz + eps2
        inv = one / d2
        h3 = inv * np.sqrt(inv)
        a = (d2 + eps2) * h3
        b = (fx[j] * dx + fy[j] * dy + fz[j] * dz) * h3
        bx += a * fx[j] + b * dx
        by += a * fy[j] + b * dy
        bz += a * fz[j] + b * dz
    return bx, by, bz


@njit(cache=True, fastmath=True, error_model="numpy")
def _one_target_f32(xt, yt, zt, sx, sy, sz, fx, fy, fz, eps2):
    n = sx.shape[0]
    ax = 0.0
    ay = 0.0
    az = 0.0
    for j0 in range(0, n, F32_BLOCK):
        j1 = min(j0 + F32_BLOCK, n)
        bx, by, bz = _block_f32(xt, yt, zt, sx, sy, sz, fx, fy, fz, eps2, j0, j1)
        ax += np.float64(bx)
        ay += np.float64(by)
        az += np.float64(bz)
    return ax, ay, az


@njit(cache=True, fastmath=True, error_model="numpy")
def stokeslet_f32_serial(tx, ty, tz, sx, sy, sz, fx, fy, fz, eps2, out):
    """Float32 inputs (``eps2`` a ``np.float32``), float64 sums, float64 ``out``."""
    for i in range(tx.shape[0]):
        ax, ay, az = _one_target_f32(tx[i], ty[i], tz[i], sx, sy, sz, fx, fy, fz, eps2)
        out[i, 0] = _C * ax
        out[i, 1] = _C * ay
        out[i, 2] = _C * az


@njit(cache=True, fastmath=True, error_model="numpy", parallel=True)
def stokeslet_f32_parallel(tx, ty, tz, sx, sy, sz, fx, fy, fz, eps2, out):
    """As :func:`stokeslet_f32_serial`, targets split over numba threads."""
    for i in prange(tx.shape[0]):
        ax, ay, az = _one_target_f32(tx[i], ty[i], tz[i], sx, sy, sz, fx, fy, fz, eps2)
        out[i, 0] = _C * ax
        out[i, 1] = _C * ay
        out[i, 2] = _C * az


@njit(cache=True, fastmath=True, error_model="numpy")
def _sym_rows(x, y, z, fx, fy, fz, eps2, ux, uy, uz, i0, i1):
    # pairs (i, j > i) for rows i0 <= i < i1, added into ux, uy, uz (no 1/(8 pi))
    n = x.shape[0]
    for i in range(i0, i1):
        xi = x[i]
        yi = y[i]
        zi = z[i]
        fxi = fx[i]
        fyi = fy[i]
        fzi = fz[i]
        ax = 0.0
        ay = 0.0
        az = 0.0
        # unsigned offsets: no negative-index wraparound check, so LLVM vectorizes
        for k in range(np.uint64(n - i - 1)):
            j = np.uint64(i + 1) + k
            dx = xi - x[j]
            dy = yi - y[j]
            dz = zi - z[j]
            d2 = dx * dx + dy * dy + dz * dz + eps2
            inv = 1.0 / d2
            h3 = inv * np.sqrt(inv)
            a = (d2 + eps2) * h3
            bj = (fx[j] * dx + fy[j] * dy + fz[j] * dz) * h3
            bi = (fxi * dx + fyi * dy + fzi * dz) * h3
            ax += a * fx[j] + bj * dx
            ay += a * fy[j] + bj * dy
            az += a * fz[j] + bj * dz
            ux[j] += a * fxi + bi * dx
            uy[j] += a * fyi + bi * dy
            uz[j] += a * fzi + bi * dz
        ux[i] += ax
        uy[i] += ay
        uz[i] += az


@njit(cache=True)
def sym_row_split(n, n_chunks):
    """Row bounds ``(n_chunks + 1,)`` splitting the pairs ``i < j < n`` into equal counts.

    Rows before ``r`` hold ``r n - r (r + 1) / 2`` pairs; the bound for the
    fraction ``c / n_chunks`` solves that quadratic for ``r``.
    """
    b = np.empty(n_chunks + 1, dtype=np.int64)
    tot = 0.5 * n * (n - 1)
    b[0] = 0
    for c in range(1, n_chunks):
        q = (n - 0.5) ** 2 - 2.0 * tot * c / n_chunks
        r = int(np.rint(n - 0.5 - np.sqrt(max(q, 0.0))))
        b[c] = min(max(r, b[c - 1]), n)
    b[n_chunks] = n
    return b


@njit(cache=True, fastmath=True, error_model="numpy")
def _sym_chunk(x, y, z, fx, fy, fz, eps2, work, c, i0, i1):
    # chunk c of the pair triangle (rows i0 <= i < i1) into its own accumulator work[c]
    for k in range(3):
        for i in range(x.shape[0]):
            work[c, k, i] = 0.0
    _sym_rows(x, y, z, fx, fy, fz, eps2, work[c, 0], work[c, 1], work[c, 2], i0, i1)


@njit(cache=True, fastmath=True, error_model="numpy")
def _sym_reduce(fx, fy, fz, s, work, i, out):
    # self term plus the chunks' sums, in chunk order (the same for every thread count)
    ax = s * fx[i]
    ay = s * fy[i]
    az = s * fz[i]
    for c in range(work.shape[0]):
        ax += work[c, 0, i]
        ay += work[c, 1, i]
        az += work[c, 2, i]
    out[i, 0] = _C * ax
    out[i, 1] = _C * ay
    out[i, 2] = _C * az


@njit(cache=True, fastmath=True, error_model="numpy")
def stokeslet_sym_serial(x, y, z, fx, fy, fz, eps2, work, out):
    """Velocities at the sources themselves into ``out`` ``(N, 3)``.

    ``work`` ``(C, 3, N)``: the pair triangle is cut into C chunks of equal pair
    counts (:func:`sym_row_split`), each summed into its own accumulator, and the
    accumulators are added in chunk order. :func:`stokeslet_sym_parallel` runs
    the same chunks on threads, so both give bit-identical results for a given C.
    """
    n = x.shape[0]
    bounds = sym_row_split(n, work.shape[0])
    for c in range(work.shape[0]):
        _sym_chunk(x, y, z, fx, fy, fz, eps2, work, c, bounds[c], bounds[c + 1])
    s = 2.0 / np.sqrt(eps2)  # self term (r = 0): 2 eps**2 / eps**3
    for i in range(n):
        _sym_reduce(fx, fy, fz, s, work, i, out)


@njit(cache=True, fastmath=True, error_model="numpy", parallel=True)
def stokeslet_sym_parallel(x, y, z, fx, fy, fz, eps2, work, out):
    """As :func:`stokeslet_sym_serial` (bit-identical), the chunks on numba's threads."""
    n = x.shape[0]
    bounds = sym_row_split(n, work.shape[0])
    for c in prange(work.shape[0]):
        _sym_chunk(x, y, z, fx, fy, fz, eps2, work, c, bounds[c], bounds[c + 1])
    s = 2.0 / np.sqrt(eps2)
    for i in prange(n):
        _sym_reduce(fx, fy, fz, s, work, i, out)


@njit(cache=True, fastmath=True, error_model="numpy")
def _sym_tile_f32(x, y, z, fx, fy, fz, eps2, vx, vy, vz, i0, i1, j0, j1):
    # pairs (i, j): i0 <= i < i1, max(i + 1, j0) <= j < j1, all float32; row sums
    # into v[i], column terms into v[j] (float32 partial sums of < F32_BLOCK terms)
    one = np.float32(1.0)
    for i in range(i0, i1):
        xi = x[i]
        yi = y[i]
        zi = z[i]
        fxi = fx[i]
        fyi = fy[i]
        fzi = fz[i]
        ax = np.float32(0.0)
        ay = np.float32(0.0)
        az = np.float32(0.0)
        js = max(i + 1, j0)
        for k in range(np.uint64(max(j1 - js, 0))):
            j = np.uint64(js) + k
            dx = xi - x[j]
            dy = yi - y[j]
            dz = zi - z[j]
            d2 = dx * dx + dy * dy + dz * dz + eps2
            inv = one / d2
            h3 = inv * np.sqrt(inv)
            a = (d2 + eps2) * h3
            bj = (fx[j] * dx + fy[j] * dy + fz[j] * dz) * h3
            bi = (fxi * dx + fyi * dy + fzi * dz) * h3
            ax += a * fx[j] + bj * dx
            ay += a * fy[j] + bj * dy
            az += a * fz[j] + bj * dz
            vx[j] += a * fxi + bi * dx
            vy[j] += a * fyi + bi * dy
            vz[j] += a * fzi + bi * dz
        vx[i] += ax
        vy[i] += ay
        vz[i] += az


@njit(cache=True, fastmath=True, error_model="numpy")
def _sym_chunk_f32(x, y, z, fx, fy, fz, eps2, work32, work, c, i0, i1):
    # rows i0 <= i < i1 in blocks of <= F32_BLOCK rows, columns in tiles of
    # F32_BLOCK: every float32 partial sum holds fewer than F32_BLOCK terms and
    # is added per tile into the chunk's float64 accumulator work[c]
    n = x.shape[0]
    for k in range(3):
        for i in range(n):
            work[c, k, i] = 0.0
    v = work32[c]
    for r0 in range(i0, i1, F32_BLOCK):
        r1 = min(r0 + F32_BLOCK, i1)
        for j0 in range(r0, n, F32_BLOCK):
            j1 = min(j0 + F32_BLOCK, n)
            for k in range(r0, r1):         # the rows' and the columns' ranges (they
                v[0, k] = 0.0                # overlap on the diagonal tile only)
                v[1, k] = 0.0
                v[2, k] = 0.0
            for k in range(max(j0, r1), j1):
                v[0, k] = 0.0
                v[1, k] = 0.0
                v[2, k] = 0.0
            _sym_tile_f32(x, y, z, fx, fy, fz, eps2, v[0], v[1], v[2], r0, r1, j0, j1)
            for k in range(r0, r1):
                work[c, 0, k] += v[0, k]
                work[c, 1, k] += v[1, k]
                work[c, 2, k] += v[2, k]
            for k in range(max(j0, r1), j1):
                work[c, 0, k] += v[0, k]
                work[c, 1, k] += v[1, k]
                work[c, 2, k] += v[2, k]


@njit(cache=True, fastmath=True, error_model="numpy")
def stokeslet_sym_f32_serial(x, y, z, fx, fy, fz, eps2, work32, work, out):
    """Pair-symmetric float32 terms, float64 sums: velocities at the sources into ``out``.

    Float32 inputs (``eps2`` a ``np.float32``); ``work32`` ``(C, 3, N)`` float32
    and ``work`` ``(C, 3, N)`` float64 scratch, one per chunk of the pair
    triangle (:func:`sym_row_split`). Inside a chunk the rows go in blocks of at
    most ``F32_BLOCK`` and the columns in tiles of ``F32_BLOCK``; every float32
    partial sum (a row's, or a column's, within a tile) holds fewer than
    ``F32_BLOCK`` terms and is added into the chunk's float64 accumulator.
    :func:`stokeslet_sym_f32_parallel` gives bit-identical results.
    """
    n = x.shape[0]
    bounds = sym_row_split(n, work.shape[0])
    for c in range(work.shape[0]):
        _sym_chunk_f32(x, y, z, fx, fy, fz, eps2, work32, work, c, bounds[c], bounds[c + 1])
    s = 2.0 / np.sqrt(np.float64(eps2))
    for i in range(n):
        _sym_reduce(fx, fy, fz, s, work, i, out)


@njit(cache=True, fastmath=True, error_model="numpy", parallel=True)
def stokeslet_sym_f32_parallel(x, y, z, fx, fy, fz, eps2, work32, work, out):
    """As :func:`stokeslet_sym_f32_serial` (bit-identical), the chunks on numba's threads."""
    n = x.shape[0]
    bounds = sym_row_split(n, work.shape[0])
    for c in prange(work.shape[0]):
        _sym_chunk_f32(x, y, z, fx, fy, fz, eps2, work32, work, c, bounds[c], bounds[c + 1])
    s = 2.0 / np.sqrt(np.float64(eps2))
    for i in prange(n):
        _sym_reduce(fx, fy, fz, s, work, i, out)


@njit(cache=True, fastmath=True, error_model="numpy", parallel=True)
def mobility_fill(x, y, z, eps2, out):
    """Dense mobility into ``out`` ``(3N, 3N)``: ``out[3i+k, 3j+l] = G_kl(x_i - x_j)``."""
    n = x.shape[0]
    for i in prange(n):
        for j in range(n):
            dx = x[i] - x[j]
            dy = y[i] - y[j]
            dz = z[i] - z[j]
            d2 = dx * dx + dy * dy + dz * dz + eps2
            inv = 1.0 / d2
            h3 = _C * inv * np.sqrt(inv)
            a = (d2 + eps2) * h3
            r0 = 3 * i
            c0 = 3 * j
            out[r0, c0] = a + dx * dx * h3
            out[r0, c0 + 1] = dx * dy * h3
            out[r0, c0 + 2] = dx * dz * h3
            out[r0 + 1, c0] = dy * dx * h3
            out[r0 + 1, c0 + 1] = a + dy * dy * h3
            out[r0 + 1, c0 + 2] = dy * dz * h3
            out[r0 + 2, c0] = dz * dx * h3
            out[r0 + 2, c0 + 1] = dz * dy * h3
            out[r0 + 2, c0 + 2] = a + dz * dz * h3
