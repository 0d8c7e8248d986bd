"""numba kernel of the flat disk's out-of-plane linearization (private; see :mod:`sim.rolling`).

Plain arrays only:

- ``x``, ``y``     ``(N,)`` float64, in-plane node positions (z = 0);
- ``fx``, ``fy``   ``(N,)`` float64, in-plane elastic forces of the base state;
- ``mzz``, ``g``   ``(N, N)`` float64, preallocated outputs;
- ``rowsum``       ``(N,)`` float64, preallocated output.

With ``r = x_i - x_j`` (in-plane) and ``s = r^2 + eps^2``:
``mzz[i, j] = (r^2 + 2 eps^2) / (8 pi s^1.5)`` (the regularized Stokeslet's zz
block) and ``g[i, j] = (f_j . r) / (8 pi s^1.5)`` (its ``(f . r) r_z`` term),
``rowsum[i] = sum_j g[i, j]``.
"""

from __future__ import annotations

import math

from ._numba_cache import njit


@njit(cache=True, fastmath=True, error_model="numpy")
def zz_mobility_and_prestress(x, y, fx, fy, eps2, mzz, g, rowsum):
    n = x.shape[0]
    c = 1.0 / (8.0 * math.pi)
    for i in range(n):
        acc = 0.0
        xi, yi = x[i], y[i]
        for j in range(n):
            dx = xi - x[j]
            dy = yi - y[j]
            r2 = dx * dx + dy * dy
            s = r2 + eps2
            inv = c / (s * math.sqrt(s))
            mzz[i, j] = (r2 + 2.0 * eps2) * inv
            gij = (dx * fx[j] + dy * fy[j]) * inv
            g[i, j] = gij
            acc += gij
        rowsum[i] = acc
