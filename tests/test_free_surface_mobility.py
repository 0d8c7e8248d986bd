"""A rigid sphere of blobs near a free surface: the method-of-images wall correction.

For a sphere of radius a whose centre is a distance h below a flat free surface
(no penetration, no shear stress), the image system of a point force is a
Stokeslet at the mirror point, tangential force unchanged, normal force
reversed. Its flow at the sphere, ``F/(8 pi eta 2h) (I + e_z e_z)`` contracted
with the image force, gives to leading order in a/h (Brenner 1961 for the
normal motion; Lee, Chadwick & Leal 1979 with viscosity ratio 0)::

    parallel:       mu / mu_0 = 1 + (3/8) a/h + O((a/h)^3)   (drag decreases)
    towards it:     mu / mu_0 = 1 - (3/4) a/h + O((a/h)^3)   (drag increases)

(for a no-slip wall the coefficients are -9/16 and -9/8). The next terms are the
images of the sphere's finite size, O((a/h)^3), so ``(mu/mu_0 - 1) h/a`` tends
to the coefficient with an O((a/h)^2) error. The test solves the rigid-body
problem M F = U of a shell of regularized blobs with the production image
kernel :func:`sim.hydro.free_surface_velocity_at`, with a = the cluster's own
hydrodynamic radius (free-space drag / 6 pi).
"""

import numpy as np
import pytest

from sim.hydro import free_surface_velocity_at, mobility_matrix

N = 200


def _fibonacci_sphere(n):
    k = np.arange(n) + 0.5
    z = 1 - 2 * k / n
    r = np.sqrt(1 - z * z)
    th = np.pi * (1 + 5**0.5) * k
    return np.column_stack([r * np.cos(th), r * np.sin(th), z])


POINTS = _fibonacci_sphere(N)
_D = np.linalg.norm(POINTS[:, None] - POINTS[None], axis=2)
np.fill_diagonal(_D, np.inf)
EPS = 0.5 * _D.min(axis=1).mean()


def _surface_mobility(h):
    """(3N, 3N) mobility below a free surface at z = h, column by column."""
    m = np.empty((3 * N, 3 * N))
    f = np.zeros((N, 3))
    for j in range(N):
        for k in range(3):
            f[j, k] = 1.0
            m[:, 3 * j + k] = free_surface_velocity_at(POINTS, POINTS, f, EPS, h).ravel()
            f[j, k] = 0.0
    return m


def _drag(m, u):
    return np.linalg.solve(m, np.tile(u, N)).reshape(N, 3).sum(axis=0)


@pytest.fixture(scope="module")
def mobilities():
    m0 = mobility_matrix(POINTS, EPS)
    d0x, d0z = _drag(m0, [1, 0, 0])[0], _drag(m0, [0, 0, 1])[2]
    a = d0x / (6 * np.pi)
    out = {}
    for h in (1.5, 4.0, 8.0, 16.0):
        m = _surface_mobility(h)
        out[h] = (m, d0x / _drag(m, [1, 0, 0])[0], d0z / _drag(m, [0, 0, 1])[2])
    return a, d0x, d0z, out


def test_cluster_is_sphere_like(mobilities):
    a, d0x, d0z, _ = mobilities
    assert d0z == pytest.approx(d0x, rel=1e-3)    # isotropic drag
    assert a == pytest.approx(1.0, abs=0.05)       # hydrodynamic radius ~ the shell's


def test_image_mobility_is_symmetric(mobilities):
    """Reciprocity survives the image system (it is a self-adjoint reflection)."""
    m = mobilities[3][4.0][0]
    assert np.abs(m - m.T).max() < 1e-12 * np.abs(m).max()


@pytest.mark.parametrize("which, coeff", [(1, 3 / 8), (2, -3 / 4)])
def test_leading_order_image_correction(mobilities, which, coeff):
    """(mu/mu_0 - 1) h/a -> +3/8 parallel, -3/4 normal, with an O((a/h)^2) error."""
    a, _, _, out = mobilities
    err = [abs((out[h][which] - 1) * h / a - coeff) for h in (4.0, 8.0, 16.0)]
    assert err[0] < 0.02 * abs(coeff)
    assert err[1] < err[0] / 2.5 and err[2] < err[1] / 2.5   # ~ h^-2


def test_trend_near_the_surface_and_free_space_far_away(mobilities):
    """Close to the surface (h = 1.5 a) a parallel translation is easier and a normal
    one harder than in free space; both corrections shrink monotonically as h grows,
    recovering free space (as 1/h)."""
    _, _, _, out = mobilities
    hs = sorted(out)
    par = np.array([out[h][1] for h in hs])
    nor = np.array([out[h][2] for h in hs])
    assert par[0] > 1.2 and nor[0] < 0.55
    assert np.all(np.diff(par) < 0) and np.all(np.diff(nor) > 0)
    assert abs(par[-1] - 1) < 0.03 and abs(nor[-1] - 1) < 0.06
