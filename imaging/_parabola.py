"""The one 3x3 solve behind every parabola fit in :mod:`imaging` (numba, inlined).

Weighted least squares for ``y = b0 + b1 u + b2 u^2`` reduces to the symmetric
normal equations with moments ``s_k = sum w u^k`` (k = 0..4) and
``t_k = sum w y u^k`` (k = 0..2); :func:`solve_normal3` solves them by Cramer's
rule. It is used by the line fit of :mod:`imaging.fit` and by the Gaussian
(log-parabola) line centre of :mod:`imaging.line`; tests check it against
``numpy.linalg.solve``.
"""

from __future__ import annotations

import numpy as np

from ._numba_cache import njit

__all__ = ["solve_normal3"]


@njit(cache=True, inline="always")
def solve_normal3(s00, s01, s02, s03, s04, t0, t1, t2):
    """``(b0, b1, b2)`` of the normal equations; NaNs if the system is singular."""
    det = (s00 * (s02 * s04 - s03 * s03) - s01 * (s01 * s04 - s03 * s02)
           + s02 * (s01 * s03 - s02 * s02))
    if det == 0.0 or not np.isfinite(det):
        return np.nan, np.nan, np.nan
    b0 = (t0 * (s02 * s04 - s03 * s03) - s01 * (t1 * s04 - s03 * t2)
          + s02 * (t1 * s03 - s02 * t2)) / det
    b1 = (s00 * (t1 * s04 - t2 * s03) - t0 * (s01 * s04 - s03 * s02)
          + s02 * (s01 * t2 - t1 * s02)) / det
    b2 = (s00 * (s02 * t2 - s03 * t1) - s01 * (s01 * t2 - t1 * s02)
          + t0 * (s01 * s03 - s02 * s02)) / det
    return b0, b1, b2
