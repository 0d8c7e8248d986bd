"""Disk and rectangle meshes: counts, orientation, topology, geometric convergence."""

import numpy as np
import pytest

from sim.mesh import c2_partner, disk_mesh, rectangle_mesh, sheet_mesh, spiral_disk_mesh
from sim.params import SimConfig


@pytest.mark.parametrize("build", [disk_mesh, spiral_disk_mesh])
@pytest.mark.parametrize("n", [2, 3, 6, 12])
def test_disk_counts_and_topology(n, build):
    """Both triangulations: the same node and triangle counts, a topological disk, 8n rim nodes."""
    m = build(n)
    assert m.n_nodes == 1 + 4 * n * (n + 1)
    assert m.n_triangles == 8 * n * n
    # a disk is a topological disk: V - E + F = 1
    assert m.n_nodes - len(m.edges) + m.n_triangles == 1
    # each interior edge has exactly one hinge; the rim has 8n nodes at r = 1
    boundary = m.boundary_nodes
    assert len(boundary) == 8 * n
    np.testing.assert_allclose(np.hypot(*m.points[boundary, :2].T), 1.0)
    assert len(m.hinges) == len(m.edges) - 8 * n


def test_paper_resolution():
    m = disk_mesh(12)
    assert (m.n_nodes, m.n_triangles) == (625, 1152)
    assert m.centre == 0 and np.allclose(m.points[m.marker], [1, 0, 0])


@pytest.mark.parametrize("mesh", [disk_mesh(5), rectangle_mesh(2.0, 1.0, 9, 5)])
def test_triangles_counter_clockwise_and_reference_data(mesh):
    p, t = mesh.points, mesh.triangles
    d1, d2 = p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]]
    cz = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    assert np.all(cz > 0)
    np.testing.assert_allclose(mesh.ref_area, 0.5 * cz)
    # ref_inv inverts the reference edge matrix
    dm = np.stack([d1[:, :2], d2[:, :2]], axis=2)
    np.testing.assert_allclose(np.einsum("mij,mjk->mik", mesh.ref_inv, dm),
                               np.broadcast_to(np.eye(2), dm.shape), atol=1e-12)
    # hinge triangles (i, j, k) and (j, i, l) both exist with the mesh orientation
    tris = {tuple(np.roll(tr, s)) for tr in t.tolist() for s in range(3)}
    for i, j, k, l in mesh.hinges[:50]:
        assert (i, j, k) in tris and (j, i, l) in tris


def test_disk_area_converges_second_order():
    ns = np.array([4, 8, 16, 32])
    err = np.array([np.pi - disk_mesh(int(n)).total_ref_area for n in ns])
    slope = np.polyfit(np.log(ns), np.log(err), 1)[0]
    assert slope == pytest.approx(-2.0, abs=0.05)


def test_rectangle_symmetric_and_area():
    m = rectangle_mesh(2.0, 1.0, 21, 11)
    assert m.total_ref_area == pytest.approx(2.0)
    assert np.allclose(m.points[m.centre], 0)
    # mirror symmetry x -> -x maps the node set onto itself
    mirrored = m.points * [-1, 1, 1]
    d = np.linalg.norm(mirrored[:, None] - m.points[None], axis=2).min(axis=1)
    assert d.max() < 1e-12


@pytest.mark.parametrize("bad", [1, 0, -3])
def test_disk_rejects_too_few_rings(bad):
    with pytest.raises(ValueError, match="n_rings"):
        disk_mesh(bad)


# ------------------------------------------------------------------ spiral triangulation
@pytest.mark.parametrize("n", [2, 3, 6, 12])
def test_spiral_centre_marker_and_kind(n):
    """The spiral keeps the ring mesh's centre node, rim marker and records its kind."""
    m = spiral_disk_mesh(n)
    assert np.allclose(m.points[m.centre], 0) and np.allclose(m.points[m.marker], [1, 0, 0])
    assert m.shape["triangulation"] == "spiral"


def _min_angles(m):
    p = m.points[:, :2]
    t = m.triangles
    out = []
    for a, b, c in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        u, v = p[t[:, b]] - p[t[:, a]], p[t[:, c]] - p[t[:, a]]
        cos = (u * v).sum(1) / np.linalg.norm(u, axis=1) / np.linalg.norm(v, axis=1)
        out.append(np.degrees(np.arccos(cos)))
    return np.min(out, axis=0)


@pytest.mark.parametrize("n", [4, 8, 12, 16])
def test_spiral_is_positively_oriented_with_an_angle_bound(n):
    m = spiral_disk_mesh(n)
    p, t = m.points, m.triangles
    d1, d2 = p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]]
    cz = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    assert np.all(cz > 0)
    np.testing.assert_allclose(m.ref_area, 0.5 * cz)
    assert _min_angles(m).min() > 20.0
    # a node spacing like the ring mesh's, so n_rings means the same resolution
    assert m.spacing == pytest.approx(disk_mesh(n).spacing, rel=0.1)


def test_spiral_area_is_the_rim_polygon_and_converges_second_order():
    """The Delaunay triangulation covers the convex hull, the regular 8n-gon."""
    ns = np.array([4, 8, 16, 32])
    err = []
    for n in ns:
        m = spiral_disk_mesh(int(n))
        nb = 8 * n
        assert m.total_ref_area == pytest.approx(0.5 * nb * np.sin(2 * np.pi / nb), rel=1e-13)
        err.append(np.pi - m.total_ref_area)
    slope = np.polyfit(np.log(ns), np.log(err), 1)[0]
    assert slope == pytest.approx(-2.0, abs=0.05)


@pytest.mark.parametrize("build", [disk_mesh, spiral_disk_mesh])
def test_c2_partner_maps_nodes_and_triangles(build):
    """Both disks are symmetric under a half turn about z (the flow's symmetry that a
    tilt breaks); the spiral exactly, the ring mesh to round-off."""
    m = build(6)
    j = c2_partner(m)
    assert np.all(np.sort(j) == np.arange(m.n_nodes))
    np.testing.assert_allclose(m.points[j], -m.points * [1, 1, -1], atol=1e-15)
    tris = {tuple(sorted(tr)) for tr in m.triangles.tolist()}
    assert {tuple(sorted(tr)) for tr in j[m.triangles].tolist()} == tris
    if build is spiral_disk_mesh:
        np.testing.assert_array_equal(m.points[j, :2], -m.points[:, :2])


def test_c2_partner_refuses_an_asymmetric_mesh():
    with pytest.raises(ValueError, match="not symmetric"):
        c2_partner(rectangle_mesh(2.0, 1.0, 4, 3).__class__(
            **{**rectangle_mesh(2.0, 1.0, 4, 3).__dict__,
               "points": rectangle_mesh(2.0, 1.0, 4, 3).points + [0.1, 0, 0]}))


def test_sheet_mesh_and_config_select_the_triangulation():
    assert sheet_mesh("disk", 5, triangulation="spiral").shape["triangulation"] == "spiral"
    assert sheet_mesh("disk", 5).shape["triangulation"] == "rings"
    with pytest.raises(ValueError, match="triangulation"):
        sheet_mesh("disk", 5, triangulation="voronoi")
    assert SimConfig(triangulation="spiral").triangulation == "spiral"
    with pytest.raises(ValueError, match="triangulation must be one of rings, spiral"):
        SimConfig(triangulation="hex")
