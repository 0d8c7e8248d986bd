"""Observables on analytic shapes: exact curvatures, invariance, area ratio."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sim.initial import initial_shape
from sim.mesh import disk_mesh
from sim.observables import area_ratio, centre_curvatures, observables

MESH = disk_mesh(8)


def _shape(fz):
    p = np.array(MESH.points, copy=True)
    p[:, 2] = fz(p[:, 0], p[:, 1])
    return p


@pytest.mark.parametrize("c", [-0.4, 0.05, 0.3])
def test_quadratic_surfaces_exact_centre_curvatures(c):
    cyl = centre_curvatures(_shape(lambda x, y: c * y**2), MESH)
    assert cyl["kappa_y"] == pytest.approx(2 * c, rel=1e-10)
    assert cyl["kappa_x"] == pytest.approx(0, abs=1e-10)
    assert cyl["gaussian_curvature"] == pytest.approx(0, abs=1e-10)
    assert cyl["mean_curvature"] == pytest.approx(c, rel=1e-10)
    par = centre_curvatures(_shape(lambda x, y: c * (x**2 + y**2)), MESH)
    assert par["gaussian_curvature"] == pytest.approx(4 * c * c, rel=1e-10)
    assert par["mean_curvature"] == pytest.approx(2 * c, rel=1e-10)
    sad = centre_curvatures(_shape(lambda x, y: c * (y**2 - x**2)), MESH)
    assert sad["gaussian_curvature"] == pytest.approx(-4 * c * c, rel=1e-10)
    assert sad["kappa_y"] == pytest.approx(2 * c, rel=1e-10)
    assert sad["kappa_x"] == pytest.approx(-2 * c, rel=1e-10)


def test_c_shape_initial_condition_sign_convention():
    """C-shape z = dz0 y^2: centre below rim -> kappa_y = +2 dz0, delta_z = dz0."""
    p = initial_shape(MESH, "c-shape", 0.02)
    o = observables(p, MESH)
    assert o["kappa_y"] == pytest.approx(0.04, rel=1e-10)
    assert o["delta_z"] == pytest.approx(0.02, rel=1e-12)
    assert o["normal_z"] > 0.999


def test_cylinder_rotated_in_plane_gives_normal_curvature_along_lab_y():
    """Euler's theorem: a cylinder z = c v^2 rotated by phi about z has kappa_y = 2c cos^2 phi."""
    c, phi = 0.2, 0.6
    p = _shape(lambda x, y: c * (-np.sin(phi) * x + np.cos(phi) * y) ** 2)
    assert centre_curvatures(p, MESH)["kappa_y"] == pytest.approx(2 * c * np.cos(phi) ** 2,
                                                                  rel=1e-9)


def test_intrinsic_curvatures_invariant_under_rigid_motion():
    rng = np.random.default_rng(3)
    p = _shape(lambda x, y: 0.1 * x * y + 0.2 * y**2 - 0.05 * x**2)
    ref = centre_curvatures(p, MESH)
    rot = Rotation.from_rotvec(rng.normal(size=3) * 0.3).as_matrix()
    q = p @ rot.T + rng.normal(size=3)
    moved = centre_curvatures(q, MESH)
    for key in ("gaussian_curvature", "mean_curvature"):
        assert moved[key] == pytest.approx(ref[key], rel=1e-8)
    assert area_ratio(q, MESH) == pytest.approx(area_ratio(p, MESH), rel=1e-12)


def test_area_ratio_of_uniform_stretch():
    p = np.array(MESH.points, copy=True) * [1.1, 0.9, 1]
    assert area_ratio(p, MESH) == pytest.approx(0.99, rel=1e-12)


def test_random_perturbation_reproducible_and_bounded():
    a = initial_shape(MESH, "random", 1e-4, rng=7)
    b = initial_shape(MESH, "random", 1e-4, rng=7)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a[:, 2]).max() <= 1e-4 and np.ptp(a[:, 2]) > 1.5e-4
    np.testing.assert_array_equal(a[:, :2], MESH.points[:, :2])
    with pytest.raises(ValueError, match="rng"):
        initial_shape(MESH, "random", 1e-4)
