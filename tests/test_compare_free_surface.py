"""`sheetlab compare` with a free-surface simulation: the laser sees the surface's asymmetry."""

import json

import numpy as np
import pytest

from sheetlab.cli import main
from sheetlab.compare import load_sim_kappa


@pytest.fixture(scope="module")
def fs_run(tmp_path_factory):
    """A real run: a flat disk (E_V 47) 0.5 a below a free surface, bending into a C."""
    d = tmp_path_factory.mktemp("fs")
    out = d / "fs.h5"
    assert main(["simulate", "--ev", "47", "--n-rings", "4", "--t-end", "3", "--integrator",
                 "rkc", "--tol", "1e-5", "--dt", "1e-3", "--perturbation", "flat",
                 "--free-surface", "0.5", "--save-every", "0.25", "--quiet",
                 "--out", str(out)]) == 0
    return out


def test_laser_reads_the_negative_curvature_of_the_surface(fs_run):
    """The laser measurement (imaging's fit of the 45-degree line) of the free-surface
    run follows the simulation's own centre curvature and is negative (rim away
    from the surface), as in the paper's experiments."""
    df = load_sim_kappa(fs_run)
    late = df[df["strain"] >= 1.0]
    assert late["ok"].all()
    assert (late["a_kappa"] < -0.05).all()
    # the laser fits the whole line, the true value is the centre's (which bends more,
    # so the laser reads ~0.7 of it here): same sign, growing together
    assert (late["a_kappa_true"] < 0).all()
    assert np.all(np.diff(late["a_kappa"]) < 0) and np.all(np.diff(late["a_kappa_true"]) < 0)
    assert np.corrcoef(late["a_kappa"], late["a_kappa_true"])[0, 1] > 0.99


def test_cli_compare_takes_a_free_surface_run_and_records_it(fs_run, tmp_path, capsys):
    """Comparing the run with its own laser table: a perfect match, and the summary
    records the surface height the simulation was run with."""
    exp = tmp_path / "exp.csv"
    load_sim_kappa(fs_run)[["strain", "a_kappa", "ok"]].to_csv(exp, index=False)
    out = tmp_path / "rep"
    assert main(["compare", str(exp), str(fs_run), "--out", str(out)]) == 0
    stdout = capsys.readouterr().out
    assert "free surface at H = 0.5 a" in stdout
    s = json.loads((out / "summary.json").read_text())
    assert s["simulation_setup"]["free_surface"] == 0.5
    assert s["simulation_setup"]["ev"] == 47.0
    c = s["comparison"]
    assert c["rms_difference"] < 1e-12 and c["correlation"] == pytest.approx(1.0)


def _laser_series(h, t_end=60.0):
    from sheetlab.compare import laser_kappa
    from sim.laser import LaserSheet
    from sim.mesh import disk_mesh
    from sim.params import SheetParams, SimConfig
    from sim.run import MemoryWriter, run_simulation

    cfg = SimConfig(n_rings=8, t_end=t_end, dt=1e-3, integrator="rkc", tol=1e-3,
                    perturbation="c-shape", amplitude=0.1, save_every=0.25, free_surface=h,
                    precision="float32")
    w = MemoryWriter()
    run_simulation(SheetParams(ev=47.0, ca=0.01), cfg, writer=w)
    t, pts, _ = w.arrays()
    mesh, sheet = disk_mesh(8), LaserSheet(45.0, 0.0)
    k = np.array([laser_kappa(p, mesh.triangles, sheet,
                              centre_xy=(p[mesh.centre, 0], p[mesh.centre, 1])).kappa_per_m
                  for p in pts])
    late = t >= 20.0
    return k[late]


@pytest.mark.slow
def test_flapping_is_biased_towards_negative_kappa_below_a_surface():
    """The paper's hypothesis for the experiments' asymmetry (E_V 47, C-shape start):
    with a surface 1 a above the disk it still flaps (kappa changes sign) but spends
    more time, and reaches further, at kappa < 0; 4 a away it is within 0.02 of the
    free-space flapping (benchmarks/free_surface_study.py has the full table)."""
    near, far, free = _laser_series(1.0), _laser_series(4.0), _laser_series(None)
    assert near.max() > 0.2 and near.min() < -0.2               # flapping, not a fixed C
    assert near.mean() < -0.1 and np.mean(near < 0) > 0.55
    assert abs(near.min()) > 1.5 * near.max()
    assert abs(free.mean()) < 0.1 and abs(free.min()) < 1.1 * free.max()
    assert abs(far.mean() - free.mean()) < 0.02
    assert abs(far.min() - free.min()) < 0.02 and abs(far.max() - free.max()) < 0.02
