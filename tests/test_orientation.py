"""Initial orientation: a rigid rotation of the reference sheet, and the rectangle shape."""

import h5py
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from sheetlab.cli import main
from sim.elasticity import dihedral_angles, elastic_energy, elastic_forces
from sim.mesh import disk_mesh, sheet_mesh
from sim.orientation import orient, rotation_matrix
from sim.params import SheetParams, SimConfig
from sim.run import MemoryWriter, run_simulation

PARAMS = SheetParams(ev=5.0, ca=0.01)
ANGLES = [(90.0, 0.0, -10.0), (33.0, -71.0, 128.0), (0.0, 0.0, 45.0)]


@pytest.mark.parametrize("angles", ANGLES)
def test_rotation_is_extrinsic_xyz_and_proper(angles):
    r = rotation_matrix(angles)
    np.testing.assert_allclose(r, Rotation.from_euler("xyz", angles, degrees=True).as_matrix(),
                               atol=1e-14)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-14)
    assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-14)


def test_paper_rectangle_orientation():
    """(90, 0, -10): long edge in the flow-gradient plane at -10 deg from the flow, width
    along the vorticity, normal in the flow-gradient plane."""
    r = rotation_matrix((90, 0, -10))
    c, s = np.cos(np.radians(10)), np.sin(np.radians(10))
    np.testing.assert_allclose(r @ [1, 0, 0], [c, -s, 0], atol=1e-15)
    np.testing.assert_allclose(r @ [0, 1, 0], [0, 0, 1], atol=1e-15)
    np.testing.assert_allclose(r @ [0, 0, 1], [-s, -c, 0], atol=1e-15)


@pytest.mark.parametrize("shape", ["disk", "rectangle"])
@pytest.mark.parametrize("angles", ANGLES)
def test_rotated_reference_is_stress_free(shape, angles):
    """Zero energy, zero force and flat hinges at the rotated reference, to roundoff
    (the neo-Hookean density sums O(1) terms per triangle: ~1e-14 unrotated too);
    a strain of only 1e-5 costs 1e4 times more energy."""
    mesh = sheet_mesh(shape, 4, 2.0)
    x = orient(mesh.points, angles)
    assert abs(elastic_energy(x, mesh, PARAMS)) < 1e-13
    assert np.abs(elastic_forces(x, mesh, PARAMS)).max() < 1e-12
    assert np.abs(dihedral_angles(x, mesh)).max() < 1e-14
    strained = orient(mesh.points * [1 + 1e-5, 1, 1], angles)
    assert elastic_energy(strained, mesh, PARAMS) > 1e-9


@pytest.mark.parametrize("angles", ANGLES)
def test_forces_rotate_with_the_sheet(angles):
    """Frame indifference: F(R x) = R F(x) and E(R x) = E(x) for a deformed sheet."""
    mesh = disk_mesh(4)
    rng = np.random.default_rng(3)
    x = mesh.points + 0.05 * rng.normal(size=mesh.points.shape)
    r = rotation_matrix(angles)
    e0, e1 = elastic_energy(x, mesh, PARAMS), elastic_energy(x @ r.T, mesh, PARAMS)
    assert e0 > 1.0 and e1 == pytest.approx(e0, rel=1e-12)
    f0, f1 = elastic_forces(x, mesh, PARAMS), elastic_forces(x @ r.T, mesh, PARAMS)
    np.testing.assert_allclose(f1, f0 @ r.T, atol=1e-11 * np.abs(f0).max())


@pytest.mark.parametrize("bad", [(1.0, 2.0), (0.0, np.nan, 0.0), "abc", (1, 2, 3, 4)])
def test_bad_orientation(bad):
    with pytest.raises(ValueError, match="orientation"):
        SimConfig(orientation=bad)


@pytest.mark.parametrize("kw, word", [({"shape": "square"}, "shape"),
                                      ({"aspect_ratio": 0.5}, "aspect_ratio"),
                                      ({"aspect_ratio": np.inf}, "aspect_ratio")])
def test_bad_shape(kw, word):
    with pytest.raises(ValueError, match=word):
        SimConfig(**kw)


def test_rectangle_mesh_geometry():
    m = sheet_mesh("rectangle", 6, 2.0)
    ext = np.ptp(m.points, axis=0)
    assert ext[0] == pytest.approx(2.0) and ext[1] == pytest.approx(1.0)
    assert m.total_ref_area == pytest.approx(2.0)
    assert m.n_nodes == 13 * 7 and abs(m.spacing - 1 / 6) < 0.3 / 6


def test_run_starts_from_the_rotated_perturbed_sheet():
    mesh = sheet_mesh("rectangle", 3, 2.0)
    cfg = SimConfig(n_rings=3, t_end=0.01, dt=1e-3, integrator="rkc", tol=1e-4,
                    perturbation="c-shape", amplitude=0.05, shape="rectangle",
                    orientation=(90, 0, -10), save_every=0.01)
    w = MemoryWriter()
    run_simulation(PARAMS, cfg, writer=w)
    x0 = mesh.points.copy()
    x0[:, 2] += 0.05 * x0[:, 1] ** 2
    np.testing.assert_allclose(w.points[0], x0 @ rotation_matrix((90, 0, -10)).T, atol=1e-15)


def test_cli_records_shape_and_orientation(tmp_path, capsys):
    out = tmp_path / "rect.h5"
    code = main(["simulate", "--ev", "1", "--shape", "rectangle", "--aspect-ratio", "2",
                 "--orientation", "90,0,-10", "--n-rings", "3", "--t-end", "0.02",
                 "--integrator", "rkc", "--tol", "1e-3", "--dt", "1e-3", "--save-every",
                 "0.01", "--perturbation", "flat", "--quiet", "--out", str(out)])
    assert code == 0
    out_line = capsys.readouterr().out
    assert out_line.startswith("sheetlab simulate: ") and "centre-line max |a*kappa|=" in out_line
    with h5py.File(out) as f:
        assert f.attrs["shape"] == "rectangle" and f.attrs["aspect_ratio"] == 2.0
        np.testing.assert_array_equal(f.attrs["orientation"], [90.0, 0.0, -10.0])
        assert f["mesh"].attrs["kind"] == "rectangle"
        p0 = f["trajectory/points"][0]
    np.testing.assert_allclose(p0, orient(sheet_mesh("rectangle", 3, 2.0).points, (90, 0, -10)))


@pytest.mark.parametrize("bad", ["90,0", "a,b,c", "1,2,nan"])
def test_cli_bad_orientation_one_line_exit_2(tmp_path, capsys, bad):
    out = tmp_path / "r.h5"
    code = main(["simulate", "--ev", "1", f"--orientation={bad}", "--t-end", "0.01",
                 "--quiet", "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "orientation" in err
    assert not out.exists()


def test_toml_config_takes_shape_and_orientation(tmp_path):
    from sheetlab.config import load_run_config

    p = tmp_path / "run.toml"
    p.write_text('[sheet]\nev = 3.0\n[run]\nshape = "rectangle"\naspect_ratio = 3.0\n'
                 'orientation = [90, 0, -10]\nperturbation = "c-shape-x"\n')
    _, run = load_run_config(p)
    cfg = SimConfig(**run)
    assert cfg.orientation == (90.0, 0.0, -10.0) and cfg.shape == "rectangle"
    m = sheet_mesh(cfg.shape, cfg.n_rings, cfg.aspect_ratio)
    assert np.ptp(m.points, axis=0)[:2] == pytest.approx([2.0, 2.0 / 3.0])
