"""Laser-sheet intersection of analytic surfaces on a fine disk mesh.

Along the laser sheet z = T (x - x0) (T = tan alpha) a surface z = S(x, y)
draws the curve x(y) with T (x - x0) = S(x, y). Differentiating twice at
y = 0 where S_y = 0 (so x' = 0): T x'' = S_yy + S_x x'', hence the camera's
curvature there is

    kappa_laser = T x'' = S_yy T / (T - S_x)      at (x_c, 0).

- cylinder   S = k y^2/2:          S_x = 0          -> kappa_laser = k for any x0;
- paraboloid S = k (x^2 + y^2)/2:  S_x = k x_c      -> k T / (T - k x_c);
- saddle     S = k (y^2 - x^2)/2:  S_x = -k x_c     -> k T / (T + k x_c);

with x_c the root of T (x - x0) = S(x, 0) nearest x0. For x0 = 0 (x_c = 0)
all three give the surface's curvature along y, k; off centre the laser
method reads the slope-amplified S_yy T/(T - S_x), not k.
"""

import numpy as np
import pytest

from imaging.fit import fit_laser_line
from sim import disk_mesh
from sim.laser import LaserSheet, intersect_mesh, intersect_mesh_pieces, plane_offset

K = 0.8  # a kappa = 0.8, inside the experiment's range
SURFACES = {
    "paraboloid": lambda x, y: K * (x * x + y * y) / 2,
    "cylinder": lambda x, y: K * y * y / 2,
    "saddle": lambda x, y: K * (y * y - x * x) / 2,
}


def exact_x(name, y, x0, T):
    """The analytic laser curve x(y) (root of T (x - x0) = S(x, y) nearest x0)."""
    if name == "cylinder":
        return x0 + K * y * y / (2 * T)
    if name == "paraboloid":
        return (T - np.sqrt(T * T - 2 * K * (T * x0 + K * y * y / 2))) / K
    return (-T + np.sqrt(T * T + 2 * K * (T * x0 + K * y * y / 2))) / K


def kappa_laser(name, x0, T):
    xc = exact_x(name, 0.0, x0, T)
    return {"cylinder": K, "paraboloid": K * T / (T - K * xc), "saddle": K * T / (T + K * xc)}[name]


@pytest.fixture(scope="module")
def mesh():
    return disk_mesh(60)


def surface(mesh, name):
    p = mesh.points.copy()
    p[:, 2] = SURFACES[name](p[:, 0], p[:, 1])
    return p


def max_edge(mesh):
    e = mesh.edges
    return float(np.max(np.linalg.norm(mesh.points[e[:, 0]] - mesh.points[e[:, 1]], axis=1)))


CASES = [(n, x0, a) for n in SURFACES for x0 in (0.0, 0.3, -0.3) for a in (45.0, 60.0)]


@pytest.mark.parametrize("name, x0, angle", CASES)
def test_points_on_plane_and_on_surface(mesh, name, x0, angle):
    sheet = LaserSheet(angle, x0)
    c = intersect_mesh(surface(mesh, name), mesh.triangles, sheet)
    assert c.shape[1] == 3 and c.shape[0] > 100
    # exactly on the plane (linear interpolation of a linear function)
    assert np.max(np.abs(plane_offset(c, sheet))) < 1e-13
    # on the piecewise-linear surface: a chord of a quadratic surface departs from it
    # by at most |e^T H e|/8 <= K |e|^2 / 8 for an edge e
    dev = np.abs(c[:, 2] - SURFACES[name](c[:, 0], c[:, 1]))
    assert np.max(dev) <= K * max_edge(mesh) ** 2 / 8 + 1e-14
    # one ordered curve from rim to rim, y increasing
    assert np.all(np.diff(c[:, 1]) > 0)
    r_end = np.hypot(c[[0, -1], 0], c[[0, -1], 1])
    assert np.all(r_end > np.cos(np.pi / (8 * 60))) and np.all(r_end <= 1 + 1e-12)


@pytest.mark.parametrize("name, x0, angle", CASES)
def test_local_curvature_along_line(mesh, name, x0, angle):
    """A local quartic x(y) over |y| <= 0.3 gives tan(alpha) x''(0) = kappa_laser."""
    T = np.tan(np.radians(angle))
    c = intersect_mesh(surface(mesh, name), mesh.triangles, LaserSheet(angle, x0))
    sel = np.abs(c[:, 1]) <= 0.3
    coef = np.polyfit(c[sel, 1], c[sel, 0], 4)
    assert T * 2 * coef[-3] == pytest.approx(kappa_laser(name, x0, T), rel=5e-3)
    if x0 != 0 and name != "cylinder":
        # off centre the laser does not read the surface's curvature k
        assert abs(kappa_laser(name, x0, T) / K - 1) > 0.1


@pytest.mark.parametrize("name, x0, angle", CASES)
def test_imaging_fit_of_intersection_equals_fit_of_exact_curve(mesh, name, x0, angle):
    """The experiment's own fit (imaging.fit.fit_laser_line), applied to the mesh
    intersection and to the exact curve at the same y, agrees: the discretization
    costs < 0.1%. (The whole-line parabola is itself biased against the local
    kappa_laser for the paraboloid and saddle; see docs/validation.md.)"""
    T = np.tan(np.radians(angle))
    c = intersect_mesh(surface(mesh, name), mesh.triangles, LaserSheet(angle, x0))
    got = fit_laser_line(c[:, 1], c[:, 0], tan_alpha=T, reference_across_m=x0)
    ref = fit_laser_line(c[:, 1], exact_x(name, c[:, 1], x0, T), tan_alpha=T,
                         reference_across_m=x0)
    assert got.ok and ref.ok
    assert got.kappa_per_m == pytest.approx(ref.kappa_per_m, rel=1e-3)
    assert got.height_m == pytest.approx(ref.height_m, abs=1e-4)
    # for a window small enough the same fit approaches kappa_laser
    sel = np.abs(c[:, 1]) <= 0.15
    loc = fit_laser_line(c[sel, 1], c[sel, 0], tan_alpha=T, reference_across_m=x0)
    assert loc.kappa_per_m == pytest.approx(kappa_laser(name, x0, T), rel=1.5e-2)
    if name == "cylinder":  # x(y) is exactly a parabola: the whole-line fit is exact
        assert got.kappa_per_m == pytest.approx(K, rel=1e-3)


def test_flat_disk_through_nodes(mesh):
    """x0 = 0 passes exactly through a row of nodes: no duplicate points, one piece."""
    p = mesh.points.copy()
    p[np.abs(p[:, 0]) < 1e-12, 0] = 0.0  # cos(pi/2) is not exactly 0: put those nodes on x = 0
    on = p[p[:, 0] == 0]
    assert on.shape[0] == 2 * 60 + 1
    pieces = intersect_mesh_pieces(p, mesh.triangles, LaserSheet(45.0, 0.0))
    assert len(pieces) == 1
    c = pieces[0]
    assert np.all(c[:, 0] == 0) and np.all(c[:, 2] == 0)
    assert np.all(np.diff(c[:, 1]) > 0)
    # the polyline is exactly the row of nodes on the plane, each once
    assert np.array_equal(np.sort(on[:, 1]), c[:, 1])


def test_closed_piece_and_miss():
    """A bump piercing a shallow sheet that clears the flat disk: one closed loop."""
    m = disk_mesh(24)
    p = m.points.copy()
    p[:, 2] = 0.5 * np.exp(-(p[:, 0] ** 2 + p[:, 1] ** 2) / 0.05)
    sheet = LaserSheet(10.0, -1.2)  # z = 0.176 (x + 1.2) > 0 on the disk, 0.21 at the top
    pieces = intersect_mesh_pieces(p, m.triangles, sheet)
    assert len(pieces) == 1
    c = pieces[0]
    assert np.max(np.abs(plane_offset(c, sheet))) < 1e-13
    assert np.argmin(c[:, 1]) == 0  # a closed piece starts at its lowest y
    steps = np.linalg.norm(np.diff(np.vstack([c, c[:1]]), axis=0), axis=1)
    assert steps.max() < 2 * max_edge(m)  # closing step as short as the others
    assert abs(c[:, 0].mean()) < 0.1 and abs(c[:, 1].mean()) < 0.05
    assert intersect_mesh(m.points, m.triangles, LaserSheet(45.0, 3.0)).shape == (0, 3)


def test_validation():
    m = disk_mesh(3)
    with pytest.raises(ValueError, match="angle"):
        LaserSheet(90.0)
    with pytest.raises(ValueError, match="x0"):
        LaserSheet(45.0, float("inf"))
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        intersect_mesh(m.points[:, :2], m.triangles, LaserSheet())
    with pytest.raises(ValueError, match="outside"):
        intersect_mesh(m.points, m.triangles + 1000, LaserSheet())
    with pytest.raises(ValueError, match="LaserSheet"):
        intersect_mesh(m.points, m.triangles, 45.0)


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_SMALL = disk_mesh(6)


@settings(max_examples=40, deadline=None)
@given(a=st.floats(-0.5, 0.5), b=st.floats(-0.5, 0.5), c=st.floats(-0.3, 0.3),
       angle=st.floats(20.0, 80.0), x0=st.floats(-0.5, 0.5), snap=st.booleans())
def test_tilted_flat_disk_gives_a_straight_line(a, b, c, angle, x0, snap):
    """A plane z = a x + b y + c meets the sheet in a straight line: every point of the
    polyline is on both planes and on one straight line (also when nodes sit exactly on
    the sheet)."""
    p = _SMALL.points.copy()
    sheet = LaserSheet(angle, x0)
    p[:, 2] = a * p[:, 0] + b * p[:, 1] + c
    if snap:  # put the nodes nearest the sheet exactly on it
        near = np.abs(plane_offset(p, sheet)) < 0.05
        p[near, 2] = sheet.tan_alpha * (p[near, 0] - x0)
    pieces = intersect_mesh_pieces(p, _SMALL.triangles, sheet)
    for q in pieces:
        assert np.max(np.abs(plane_offset(q, sheet))) < 1e-12
        if q.shape[0] >= 3 and not snap:
            d = q - q[0]
            u = (q[-1] - q[0]) / np.linalg.norm(q[-1] - q[0])
            assert np.max(np.linalg.norm(d - np.outer(d @ u, u), axis=1)) < 1e-12
            assert np.max(np.abs(q[:, 2] - (a * q[:, 0] + b * q[:, 1] + c))) < 1e-12
        steps = np.linalg.norm(np.diff(q, axis=0), axis=1)
        assert np.all(steps > 0)  # no repeated points


def test_mesh_surface_is_the_mesh_and_carries_the_same_line():
    """The height field handed to the frame renderer is the mesh's own PL surface:
    at the nodes it returns z, and the laser line solved on it (imaging's
    line_truth) is the polyline intersect_mesh finds."""
    from imaging.synthetic import line_truth
    from sim.laser import mesh_surface

    m = disk_mesh(12)
    p = m.points.copy()
    p[:, 2] = 0.3 * p[:, 1] ** 2 - 0.1 * p[:, 0] ** 2 + 0.05 * p[:, 0]
    a = 11.4e-3  # metres per mesh unit
    height, inside = mesh_surface(p, m.triangles, scale=a)
    assert np.allclose(height(a * p[:, 0] * 0.999, a * p[:, 1] * 0.999),
                       a * (0.3 * (0.999 * p[:, 1]) ** 2 - 0.1 * (0.999 * p[:, 0]) ** 2
                            + 0.05 * 0.999 * p[:, 0]), atol=a * 0.3 * m.spacing ** 2)
    interior = np.hypot(p[:, 0], p[:, 1]) < 0.99
    assert np.allclose(height(a * p[interior, 0], a * p[interior, 1]), a * p[interior, 2],
                       rtol=0, atol=1e-15)
    assert inside(0.0, 0.0) and not inside(1.01 * a, 0.0)
    sheet = LaserSheet(45.0, 0.1)
    c = intersect_mesh(p, m.triangles, sheet)
    inner = np.hypot(c[:, 0], c[:, 1]) < 0.95  # the fixed-point iteration stays on the disk
    across = line_truth(height, a * c[inner, 1], tan_alpha=sheet.tan_alpha,
                        across0_m=a * sheet.x0)
    assert np.max(np.abs(across - a * c[inner, 0])) < 1e-12
