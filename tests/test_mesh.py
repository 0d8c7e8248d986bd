"""Disk and rectangle meshes: counts, orientation, topology, geometric convergence."""

import numpy as np
import pytest

from sim.mesh import disk_mesh, rectangle_mesh


@pytest.mark.parametrize("n", [2, 3, 6, 12])
def test_disk_counts_and_topology(n):
    m = disk_mesh(n)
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
