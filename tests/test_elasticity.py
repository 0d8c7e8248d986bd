"""Physics checks of the sheet's elastic energies and forces (sim.elasticity)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize_scalar

from sim import _reference as ref
from sim import elasticity as el
from sim.mesh import Mesh, _finish, disk_mesh, rectangle_mesh, spiral_disk_mesh
from sim.params import SheetParams

MESHES = {
    "disk4": lambda: disk_mesh(4),
    "spiral4": lambda: spiral_disk_mesh(4),
    "rect": lambda: rectangle_mesh(1.5, 1.0, 7, 5),
}
ENERGIES = {
    "stretching": (el.stretching_energy, el.stretching_forces,
                   ref._stretching_energy_reference, ref._stretching_forces_reference),
    "bending": (el.bending_energy, el.bending_forces,
                ref._bending_energy_reference, ref._bending_forces_reference),
}


def deformed(mesh: Mesh, rng: np.random.Generator, bump: float = 0.15) -> np.ndarray:
    """Random in-plane stretch/shear, out-of-plane bumps and node noise."""
    p = mesh.points.copy()
    A = np.eye(2) + 0.2 * rng.uniform(-1, 1, (2, 2))
    p[:, :2] = p[:, :2] @ A.T
    k = rng.uniform(1.0, 3.0, 2)
    ph = rng.uniform(0, 2 * np.pi, 2)
    x, y = mesh.points[:, 0], mesh.points[:, 1]
    p[:, 2] = bump * (np.sin(k[0] * x + ph[0]) * np.cos(k[1] * y + ph[1]) + 0.5 * x * y)
    p += 0.05 * mesh.spacing * rng.standard_normal(p.shape)
    return p


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.standard_normal((3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


# --------------------------------------------------------------------------- gradients
@pytest.mark.parametrize("mesh_name", sorted(MESHES))
@pytest.mark.parametrize("energy", sorted(ENERGIES))
def test_forces_are_minus_energy_gradient(mesh_name, energy):
    """Analytic forces equal -dE/dX by central differences on every coordinate.

    h = 1e-6: truncation ~h^2 E''' and round-off ~1e-16 E/h are both far
    below the 1e-6 relative tolerance.
    """
    mesh = MESHES[mesh_name]()
    E, Fn, _, _ = ENERGIES[energy]
    rng = np.random.default_rng(11)
    for _ in range(2):
        p = deformed(mesh, rng)
        coeff = rng.uniform(0.5, 2.0)
        f = Fn(p, mesh, coeff)
        h = 1e-6
        g = np.empty_like(p)
        q = p.copy()
        for a in range(p.shape[0]):
            for d in range(3):
                q[a, d] = p[a, d] + h
                ep = E(q, mesh, coeff)
                q[a, d] = p[a, d] - h
                em = E(q, mesh, coeff)
                q[a, d] = p[a, d]
                g[a, d] = -(ep - em) / (2 * h)
        assert np.abs(f).max() > 1e-3 * coeff  # a genuinely loaded state
        assert np.abs(g - f).max() <= 1e-6 * np.abs(f).max()


def test_elastic_forces_gradient_along_random_directions_paper_mesh():
    """On the 625-node mesh: directional derivatives of the total energy."""
    mesh = disk_mesh(12)
    params = SheetParams(ev=30.0, ca=0.05)
    rng = np.random.default_rng(5)
    p = deformed(mesh, rng, bump=0.1)
    f = el.elastic_forces(p, mesh, params)
    h = 1e-6
    for _ in range(4):
        v = rng.standard_normal(p.shape)
        v /= np.linalg.norm(v)
        dE = (el.elastic_energy(p + h * v, mesh, params)
              - el.elastic_energy(p - h * v, mesh, params)) / (2 * h)
        assert abs(dE + np.sum(f * v)) <= 1e-6 * np.linalg.norm(f)


# --------------------------------------------------------------------------- references
@pytest.mark.parametrize("mesh_name", sorted(MESHES))
@pytest.mark.parametrize("energy", sorted(ENERGIES))
def test_kernels_match_numpy_reference(mesh_name, energy):
    mesh = MESHES[mesh_name]()
    E, Fn, Eref, Fref = ENERGIES[energy]
    rng = np.random.default_rng(3)
    p = deformed(mesh, rng)
    assert E(p, mesh, 1.7) == pytest.approx(Eref(p, mesh, 1.7), rel=1e-12)
    f, fr = Fn(p, mesh, 1.7), Fref(p, mesh, 1.7)
    assert np.abs(f - fr).max() <= 1e-12 * np.abs(fr).max()


def test_dihedral_angles_match_reference_and_energy():
    mesh = disk_mesh(6)
    p = deformed(mesh, np.random.default_rng(8))
    th = el.dihedral_angles(p, mesh)
    assert th.shape == (mesh.hinges.shape[0],)
    np.testing.assert_allclose(th, ref._dihedral_angles_reference(p, mesh), rtol=0, atol=1e-13)
    # E_b / k_b = sum (1 - cos theta)
    assert el.bending_energy(p, mesh, 1.0) == pytest.approx(np.sum(1 - np.cos(th)), rel=1e-12)


def test_dihedral_angle_sign_convention():
    """A cup z = kappa r^2/2 (kappa > 0) bends towards the normal: theta >= 0.

    On the Delaunay rectangle mesh the lifted paraboloid is convex, so no
    hinge is negative; flipping z flips every angle.
    """
    mesh = rectangle_mesh(2.0, 1.0, 11, 7)
    p = mesh.points.copy()
    p[:, 2] = 0.5 * 0.4 * (p[:, 0] ** 2 + p[:, 1] ** 2)
    th = el.dihedral_angles(p, mesh)
    assert th.min() >= -1e-12 and th.max() > 0.01
    p[:, 2] *= -1
    np.testing.assert_allclose(el.dihedral_angles(p, mesh), -th, atol=1e-14)


# --------------------------------------------------------------------------- invariants
@pytest.mark.parametrize("mesh_name", sorted(MESHES))
def test_reference_shape_is_stress_free(mesh_name):
    mesh = MESHES[mesh_name]()
    params = SheetParams(ev=10.0, ca=0.01)
    p = mesh.points
    assert abs(el.stretching_energy(p, mesh, 100.0)) < 1e-12
    assert abs(el.bending_energy(p, mesh, 1.0)) < 1e-14
    assert np.abs(el.elastic_forces(p, mesh, params)).max() < 1e-11
    np.testing.assert_array_equal(el.dihedral_angles(p, mesh), 0.0)
    assert el.area_ratio(p, mesh) == pytest.approx(1.0, abs=1e-14)


def test_in_plane_shapes_get_exactly_in_plane_forces():
    """A flat sheet (z = 0), however stretched in-plane, gets no z force at all,
    so a flat disk can stay flat to round-off."""
    mesh = disk_mesh(6)
    p = deformed(mesh, np.random.default_rng(4))
    p[:, 2] = 0.0
    f = el.elastic_forces(p, mesh, SheetParams(ev=1.0, ca=0.01))
    assert np.abs(f[:, :2]).max() > 1.0
    np.testing.assert_array_equal(f[:, 2], 0.0)


@pytest.mark.parametrize("mesh_name", sorted(MESHES))
def test_zero_net_force_and_torque(mesh_name):
    """Translation and rotation invariance imply sum F = 0 and sum X x F = 0."""
    mesh = MESHES[mesh_name]()
    rng = np.random.default_rng(17)
    params = SheetParams(ev=5.0, ca=0.1)
    for _ in range(3):
        p = deformed(mesh, rng) + rng.uniform(-2, 2, 3)  # off-origin on purpose
        for f in (el.stretching_forces(p, mesh, 1.0), el.bending_forces(p, mesh, 1.0),
                  el.elastic_forces(p, mesh, params)):
            scale = np.abs(f).sum()
            assert np.abs(f.sum(axis=0)).max() <= 1e-13 * scale
            arm = np.abs(p).max()
            assert np.abs(np.cross(p, f).sum(axis=0)).max() <= 1e-13 * arm * scale


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_rigid_motion_invariance(seed):
    """E(RX + t) = E(X) and F(RX + t) = R F(X) for proper rotations R."""
    rng = np.random.default_rng(seed)
    mesh = disk_mesh(4)
    params = SheetParams(ev=rng.uniform(1, 50), ca=rng.uniform(0.01, 1))
    p = deformed(mesh, rng)
    R = random_rotation(rng)
    q = p @ R.T + rng.uniform(-3, 3, 3)
    for E, Fn, c in ((el.stretching_energy, el.stretching_forces, params.stretch_coeff),
                     (el.bending_energy, el.bending_forces, params.bend_coeff)):
        assert E(q, mesh, c) == pytest.approx(E(p, mesh, c), rel=1e-10)
        fp, fq = Fn(p, mesh, c), Fn(q, mesh, c)
        assert np.abs(fq - fp @ R.T).max() <= 1e-10 * np.abs(fp).max()
    np.testing.assert_allclose(el.dihedral_angles(q, mesh), el.dihedral_angles(p, mesh),
                               atol=1e-10)
    assert el.area_ratio(q, mesh) == pytest.approx(el.area_ratio(p, mesh), rel=1e-12)


def test_area_ratio_of_homogeneous_stretch():
    mesh = disk_mesh(5)
    p = mesh.points * np.array([1.3, 0.8, 0.0])
    assert el.area_ratio(p, mesh) == pytest.approx(1.3 * 0.8, rel=1e-13)


# --------------------------------------------------------------------------- neo-Hookean tension
def single_triangle() -> Mesh:
    """Right triangle (0,0), (1,0), (0,1): shape-function gradients e_x, e_y."""
    pts = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    return Mesh(points=pts, triangles=np.array([[0, 1, 2]]), hinges=np.zeros((0, 4), np.int64),
                ref_inv=np.eye(2)[None], ref_area=np.array([0.5]), centre=0, marker=1,
                spacing=1.0, kind="triangle")


def nominal_tensions(G, l1, l2):
    """Principal nominal tensions of W = G/2 (l1^2 + l2^2 + (l1 l2)^-2 - 3).

    T1 = dW/dl1 = G (l1 - l1^-3 l2^-2),  T2 = dW/dl2 = G (l2 - l1^-2 l2^-3).
    """
    return G * (l1 - l1 ** -3 * l2 ** -2), G * (l2 - l1 ** -2 * l2 ** -3)


@pytest.mark.parametrize("l1, l2", [(1.3, 0.9), (0.8, 1.1), (1.5, 1.5 ** -0.5)])
def test_single_triangle_biaxial_stress(l1, l2):
    """Homogeneous F = diag(l1, l2) on one linear triangle.

    Nodal forces are f_a = -A0 P grad N_a with P = diag(T1, T2): node 1 carries
    -A0 T1 e_x, node 2 -A0 T2 e_y; the energy is A0 W(l1, l2) exactly.
    """
    G = 2.5
    mesh = single_triangle()
    p = mesh.points * np.array([l1, l2, 0.0])
    T1, T2 = nominal_tensions(G, l1, l2)
    W = G / 2 * (l1 ** 2 + l2 ** 2 + (l1 * l2) ** -2 - 3)
    assert el.stretching_energy(p, mesh, G) == pytest.approx(0.5 * W, rel=1e-13)
    f = el.stretching_forces(p, mesh, G)
    expected = 0.5 * np.array([[T1, T2, 0.0], [-T1, 0.0, 0.0], [0.0, -T2, 0.0]])
    np.testing.assert_allclose(f, expected, rtol=0, atol=1e-13 * G)


def test_uniaxial_tension_with_free_transverse_stretch():
    """Uniaxial stretch l1 with the transverse direction stress-free.

    dW/dl2 = 0 gives l2 = l1^(-1/2) and the nominal tension per unit reference
    width T1 = G (l1 - l1^-2). Check on a finite-element strip: minimise the
    energy over l2 (the strip's width), then compare the edge force.
    """
    G = 1.0 / 0.05
    mesh = rectangle_mesh(2.0, 1.0, 9, 5)
    x, y = mesh.points[:, 0], mesh.points[:, 1]
    right = np.isclose(x, 1.0)
    interior = ~(np.isclose(np.abs(x), 1.0) | np.isclose(np.abs(y), 0.5))
    for l1 in (0.85, 1.2, 1.6):
        def energy(l2, l1=l1):
            return el.stretching_energy(mesh.points * np.array([l1, l2, 0.0]), mesh, G)

        l2 = minimize_scalar(energy, bracket=(0.7, 1.0), tol=1e-12).x
        assert l2 == pytest.approx(l1 ** -0.5, rel=1e-6)
        f = el.stretching_forces(mesh.points * np.array([l1, l1 ** -0.5, 0.0]), mesh, G)
        # the body is in equilibrium inside; the right edge pulls back with -T1 * width
        assert np.abs(f[interior]).max() < 1e-11 * G
        assert f[right, 0].sum() == pytest.approx(-G * (l1 - l1 ** -2) * 1.0, rel=1e-12)
        assert np.abs(f[:, 1]).max() < 1e-11 * G  # transverse stress-free
        assert energy(l1 ** -0.5) == pytest.approx(
            2.0 * G / 2 * (l1 ** 2 + 2 / l1 - 3), rel=1e-12)


# --------------------------------------------------------------------------- bending calibration
def bend_cylinder(points: np.ndarray, kappa: float, phi: float = 0.0) -> np.ndarray:
    """Isometric map of the flat sheet onto a cylinder of curvature kappa.

    The cylinder axis makes the angle phi with x; the sheet bends towards +z.
    """
    c, s = np.cos(phi), np.sin(phi)
    u = c * points[:, 0] + s * points[:, 1]
    v = -s * points[:, 0] + c * points[:, 1]
    Y, Z = np.sin(kappa * v) / kappa, (1 - np.cos(kappa * v)) / kappa
    return np.column_stack([c * u - s * Y, s * u + c * Y, Z])


def kb_over_KB_cylinder(mesh: Mesh, kappa: float, phi: float = 0.0) -> float:
    """k_b/K_B implied by k_b sum(1 - cos theta) = (K_B/2) kappa^2 A."""
    e = el.bending_energy(bend_cylinder(mesh.points, kappa, phi), mesh, 1.0)
    return kappa ** 2 * mesh.total_ref_area / (2 * e)


def triangular_lattice(n: int) -> Mesh:
    """Equilateral triangulation of a rhombus-like patch, n x n nodes, unit width."""
    h = 1.0 / n
    pts = [((i + 0.5 * (j % 2)) * h, j * h * np.sqrt(3) / 2) for j in range(n) for i in range(n)]
    tris = []
    for j in range(n - 1):
        for i in range(n - 1):
            a, b, c, d = j * n + i, j * n + i + 1, (j + 1) * n + i, (j + 1) * n + i + 1
            tris += [(a, b, c), (b, d, c)] if j % 2 == 0 else [(a, b, d), (a, d, c)]
    return _finish(np.array(pts), np.array(tris), centre=0, marker=0, kind="lattice", shape={})


def test_equilateral_lattice_reproduces_seung_nelson_rigidity():
    """Dihedral springs on an equilateral lattice: K_B = (sqrt 3 / 2) k_b.

    Seung & Nelson (1988). Finite patches lack the rim hinges, an O(h) error,
    removed by Richardson extrapolation from n = 20 and 40.
    """
    kappa = 0.02
    r20 = kb_over_KB_cylinder(triangular_lattice(20), kappa)
    r40 = kb_over_KB_cylinder(triangular_lattice(40), kappa)
    assert 2 * r40 - r20 == pytest.approx(2 / np.sqrt(3), rel=0.01)


@pytest.fixture(scope="module")
def disk_calibration():
    kappa = 0.05
    return {n: kb_over_KB_cylinder(disk_mesh(n), kappa) for n in (8, 12, 16)}


def test_disk_cylinder_calibration_is_mesh_converged(disk_calibration):
    """k_b/K_B of the ring mesh on a cylinder: stable to < 1 % over n_rings 8-16.

    The measured value (0.948 at n_rings 12, docs/validation.md) differs from
    the paper's 1.09, which was calibrated on another mesh.
    """
    r = np.array(list(disk_calibration.values()))
    assert r.max() - r.min() < 0.01 * r.mean()
    assert disk_calibration[12] == pytest.approx(0.948, abs=0.005)


def test_disk_cylinder_calibration_is_isotropic_and_small_kappa_limit():
    """The 8-fold symmetric ring mesh has an isotropic quadratic bending response:
    the cylinder energy does not depend on the axis direction; at small kappa
    the ratio does not depend on kappa (1 - cos theta ~ theta^2/2, theta ~ kappa h)."""
    mesh = disk_mesh(12)
    r = [kb_over_KB_cylinder(mesh, 0.05, phi) for phi in np.linspace(0, np.pi / 4, 4)]
    assert np.ptp(r) < 1e-4 * r[0]
    assert kb_over_KB_cylinder(mesh, 0.01) == pytest.approx(r[0], rel=1e-4)


def test_disk_sphere_saddle_cylinder_consistency():
    """Isotropic quadratic energy E = A [c1 (2H)^2 + c2 K_G]:
    E(sphere) + E(saddle) = 4 E(cylinder) for z = kappa (x^2 + y^2)/2,
    kappa (x^2 - y^2)/2 and kappa y^2/2, up to O(kappa^2) corrections (measured
    -2.6e-5 at kappa = 0.01, -1.0e-4 at 0.02); the two saddle orientations
    kappa (x^2 - y^2)/2 and kappa x y have equal energies."""
    mesh = disk_mesh(12)
    kappa = 0.01
    x, y = mesh.points[:, 0], mesh.points[:, 1]

    def e(z):
        return el.bending_energy(np.column_stack([x, y, z]), mesh, 1.0)

    e_sph = e(kappa * (x ** 2 + y ** 2) / 2)
    e_sad = e(kappa * (x ** 2 - y ** 2) / 2)
    e_cyl = e(kappa * y ** 2 / 2)
    assert e_sph + e_sad == pytest.approx(4 * e_cyl, rel=1e-4)
    assert e(kappa * x * y) == pytest.approx(e_sad, rel=1e-8)


# --------------------------------------------------------------------------- API
def test_out_argument_is_overwritten_and_returned():
    mesh = disk_mesh(4)
    params = SheetParams(ev=20.0, ca=0.01)
    p = deformed(mesh, np.random.default_rng(2))
    expected = (el.stretching_forces(p, mesh, params.stretch_coeff)
                + el.bending_forces(p, mesh, params.bend_coeff))
    for fn, args in ((el.elastic_forces, (params,)),):
        out = np.full((mesh.n_nodes, 3), 1e30)
        assert fn(p, mesh, *args, out=out) is out
        np.testing.assert_allclose(out, expected, rtol=0, atol=1e-12 * np.abs(expected).max())
    for fn, c in ((el.stretching_forces, 1.3), (el.bending_forces, 0.7)):
        out = np.full((mesh.n_nodes, 3), -7.0)
        assert fn(p, mesh, c, out=out) is out
        np.testing.assert_array_equal(out, fn(p, mesh, c))
    assert el.elastic_energy(p, mesh, params) == pytest.approx(
        el.stretching_energy(p, mesh, params.stretch_coeff)
        + el.bending_energy(p, mesh, params.bend_coeff), rel=1e-14)


def test_bad_input_raises_value_error():
    mesh = disk_mesh(3)
    params = SheetParams(ev=20.0, ca=0.01)
    p = mesh.points.copy()
    with pytest.raises(ValueError, match="shape"):
        el.elastic_forces(p[:-1], mesh, params)
    with pytest.raises(ValueError, match="shape"):
        el.stretching_energy(p[:, :2], mesh, 1.0)
    with pytest.raises(ValueError, match="coeff"):
        el.bending_forces(p, mesh, -1.0)
    with pytest.raises(ValueError, match="coeff"):
        el.stretching_forces(p, mesh, float("nan"))
    with pytest.raises(ValueError, match="out"):
        el.elastic_forces(p, mesh, params, out=np.zeros((mesh.n_nodes, 3), np.float32))
    with pytest.raises(ValueError, match="out"):
        el.bending_forces(p, mesh, 1.0, out=np.zeros((3, mesh.n_nodes)).T)
    with pytest.raises(ValueError, match="params"):
        el.elastic_forces(p, mesh, 1.0)
    with pytest.raises(ValueError, match="mesh"):
        el.dihedral_angles(p, "disk")


@pytest.mark.parametrize("n_rings", [3, 8])
def test_model_chunked_forces_match_reference_serial_equals_parallel(n_rings):
    """The time stepper's chunked kernels: the NumPy reference to round-off, bit-identical
    serial and parallel, and free of net force and torque."""
    from sim import _elastic_kernels as ek
    from sim.model import ELASTIC_CHUNKS, SheetModel

    mesh = disk_mesh(n_rings)
    rng = np.random.default_rng(n_rings)
    y = mesh.points + 0.05 * rng.standard_normal(mesh.points.shape)
    params = SheetParams(ev=20.0, ca=0.02)
    args = (y, mesh.triangles, mesh.ref_inv, mesh.ref_area, mesh.hinges,
            params.stretch_coeff, params.bend_coeff, np.zeros((ELASTIC_CHUNKS, mesh.n_nodes, 3)))
    a, b = np.empty_like(y), np.empty_like(y)
    ek.elastic_forces_chunked_serial(*args, a)
    ek.elastic_forces_chunked_parallel(*args, b)
    assert np.array_equal(a, b)
    want = (ref._stretching_forces_reference(y, mesh, params.stretch_coeff)
            + ref._bending_forces_reference(y, mesh, params.bend_coeff))
    np.testing.assert_allclose(a, want, rtol=0, atol=1e-12 * np.abs(want).max())
    scale = np.abs(a).max()
    assert np.abs(a.sum(axis=0)).max() < 1e-12 * scale
    assert np.abs(np.cross(y, a).sum(axis=0)).max() < 1e-12 * scale
    model_forces = SheetModel(mesh, params).forces(y)
    assert np.array_equal(model_forces, a)


def test_model_elastic_forces_any_layout_same_forces_bad_out_refused():
    """A non-contiguous or float32 state gives the same chunked forces; a wrong ``out``
    or node count is a ValueError, not an out-of-bounds read."""
    from sim.model import SheetModel

    mesh = disk_mesh(4)
    rng = np.random.default_rng(3)
    y = mesh.points + 0.05 * rng.standard_normal(mesh.points.shape)
    model = SheetModel(mesh, SheetParams(ev=20.0, ca=0.02))
    want = model.forces(y)
    out = np.empty_like(y)
    model.elastic.write_forces(0.0, np.asfortranarray(y), out)
    assert np.array_equal(out, want)
    for bad_out in (np.empty(y.shape, np.float32), np.empty((3, mesh.n_nodes)).T,
                    np.empty((mesh.n_nodes + 1, 3))):
        with pytest.raises(ValueError, match="out"):
            model.elastic.write_forces(0.0, y, bad_out)
    ro = np.empty_like(y)
    ro.flags.writeable = False
    with pytest.raises(ValueError, match="out"):
        model.elastic.write_forces(0.0, y, ro)
    with pytest.raises(ValueError, match="shape"):
        model.elastic.write_forces(0.0, y[:-1], out)
