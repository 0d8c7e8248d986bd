"""The one 3x3 parabola solve of imaging against numpy.linalg.solve."""

import numpy as np
from numba import njit

from imaging._parabola import solve_normal3


@njit(cache=False)
def _call(s, t):
    return solve_normal3(s[0], s[1], s[2], s[3], s[4], t[0], t[1], t[2])


def test_solves_weighted_least_squares_like_numpy(rng):
    for _ in range(20):
        u = rng.uniform(-3, 3, 50)
        w = rng.uniform(0.1, 2.0, 50)
        y = 0.3 - 1.2 * u + 0.7 * u ** 2 + 0.01 * rng.standard_normal(50)
        s = np.array([np.sum(w * u ** k) for k in range(5)])
        t = np.array([np.sum(w * y * u ** k) for k in range(3)])
        a = np.array([[s[i + j] for j in range(3)] for i in range(3)])
        np.testing.assert_allclose(_call(s, t), np.linalg.solve(a, t), rtol=1e-10, atol=1e-12)


def test_exact_parabola_and_singular_system():
    u = np.linspace(-1, 1, 7)
    y = 2.0 + 0.5 * u - 3.0 * u ** 2
    s = np.array([np.sum(u ** k) for k in range(5)])
    t = np.array([np.sum(y * u ** k) for k in range(3)])
    np.testing.assert_allclose(_call(s, t), (2.0, 0.5, -3.0), rtol=1e-12, atol=1e-12)
    # two distinct abscissae cannot fix a parabola: det = 0 -> NaNs, not garbage
    u2 = np.array([0.0, 0.0, 1.0, 1.0])
    s2 = np.array([np.sum(u2 ** k) for k in range(5)])
    assert np.isnan(_call(s2, np.ones(3))).all()
