"""`sheetlab simulate`: bad input, blow-up handling, and the HDF5 file it writes."""

import subprocess
import sys

import h5py
import numpy as np
import pytest

from sheetlab.cli import main
from sheetlab.trajectory_file import read_trajectory
from sim.observables import OBSERVABLES

FAST = ["--n-rings", "3", "--t-end", "0.2", "--dt", "2e-3", "--save-every", "0.1", "--quiet"]


@pytest.mark.parametrize("bad, word", [
    (["--ev", "0"], "ev"), (["--ev", "-1"], "ev"), (["--ev", "5", "--ca", "0"], "ca"),
    (["--ev", "5", "--dt=-1e-3"], "dt"), (["--ev", "5", "--n-rings", "1"], "n_rings"),
    (["--ev", "nan"], "ev"), (["--ev", "inf"], "ev"), (["--ev", "5", "--t-end", "nan"], "t_end"),
    (["--ca", "0.01"], "--ev"),
])
def test_bad_numbers_one_line_exit_2_no_file(tmp_path, capsys, bad, word):
    out = tmp_path / "run.h5"
    code = main(["simulate", *FAST, *bad, "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and word in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_unwritable_output_path(tmp_path, capsys):
    out = tmp_path / "no_such_dir" / "run.h5"
    assert main(["simulate", "--ev", "5", *FAST, "--out", str(out)]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert not out.parent.exists()


def test_existing_output_needs_overwrite(tmp_path, capsys):
    out = tmp_path / "run.h5"
    out.write_text("keep me")
    assert main(["simulate", "--ev", "5", *FAST, "--out", str(out)]) == 2
    assert out.read_text() == "keep me"


def test_config_unknown_key_is_an_error(tmp_path, capsys):
    cfg = tmp_path / "run.toml"
    cfg.write_text("[sheet]\nev = 5\n[run]\nn_rings = 3\ntimestep = 1e-3\n")
    assert main(["simulate", "--config", str(cfg), "--out", str(tmp_path / "r.h5")]) == 2
    assert "timestep" in capsys.readouterr().err


def test_subprocess_bad_input_has_no_traceback(tmp_path):
    r = subprocess.run([sys.executable, "-m", "sheetlab", "simulate", "--ev", "-2",
                        "--out", str(tmp_path / "x.h5")], capture_output=True, text=True)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_file_layout_and_parameters_recorded(tmp_path, capsys):
    out = tmp_path / "run.h5"
    cfg = tmp_path / "run.toml"
    cfg.write_text("[sheet]\nev = 5.0\nca = 0.02\n[run]\nperturbation = 'random'\n"
                   "amplitude = 1e-3\nseed = 11\n")
    assert main(["simulate", "--config", str(cfg), *FAST, "--out", str(out)]) == 0
    assert "frames" in capsys.readouterr().out
    d = read_trajectory(out)
    a = d["attrs"]
    assert a["status"] == "complete" and a["ev"] == 5.0 and a["ca"] == 0.02
    assert a["seed"] == 11 and a["perturbation"] == "random" and a["n_rings"] == 3
    # the default integrator, with its default tolerance and damping recorded
    from sim.params import DEFAULT_DAMPING, DEFAULT_TOL
    assert a["epsilon"] > 0 and a["integrator"] == "rkc" and a["tol"] == DEFAULT_TOL["rkc"]
    assert a["damping"] == DEFAULT_DAMPING and a["integrator_damping"] == DEFAULT_DAMPING
    assert a["integrator_adaptive"] == 1 and a["integrator_n_rhs"] > 0
    np.testing.assert_allclose(d["t"], [0, 0.1, 0.2], atol=1e-12)
    assert d["points"].shape == (3, d["points0"].shape[0], 3)
    assert set(d["observables"]) == set(OBSERVABLES)
    # the seed reproduces the random initial shape
    from sim.initial import initial_shape
    from sim.mesh import disk_mesh
    np.testing.assert_array_equal(d["points"][0],
                                  initial_shape(disk_mesh(3), "random", 1e-3, rng=11))


def test_blowup_detected_named_and_file_valid(tmp_path, capsys):
    """Forward Euler far above its stability limit: stop, name the cause, keep the file."""
    out = tmp_path / "run.h5"
    code = main(["simulate", "--ev", "5", "--ca", "0.001", "--n-rings", "4", "--t-end", "5",
                 "--integrator", "euler", "--dt", "0.05", "--save-every", "0.05",
                 "--perturbation", "random",
                 "--amplitude", "1e-3", "--quiet", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 3
    assert "blew up" in err and "--dt" in err
    with h5py.File(out, "r") as f:
        assert f.attrs["status"] == "blew-up"
        n = int(f.attrs["n_saved"])
        assert f.attrs["safe_dt"] < 0.05
        pts = f["trajectory/points"][:n]
        assert np.isfinite(pts).all() and np.ptp(pts[-1][:, 2]) <= 10


def test_paper_scheme_is_euler_at_its_default_step(tmp_path, capsys):
    """``--integrator euler`` without ``--dt`` is the paper's forward Euler at 6e-5."""
    out = tmp_path / "run.h5"
    assert main(["simulate", "--ev", "5", "--n-rings", "3", "--t-end", "0.006",
                 "--save-every", "0.003", "--integrator", "euler", "--quiet",
                 "--out", str(out)]) == 0
    a = read_trajectory(out)["attrs"]
    assert a["integrator"] == "euler" and a["dt"] == 6e-5 and a["integrator_n_rhs"] == 100


@pytest.mark.parametrize("bad", ["0", "x", "100000"])
def test_bad_thread_count_one_line_exit_2(tmp_path, capsys, bad):
    code = main(["simulate", "--ev", "5", *FAST, "--threads", bad, "--out",
                 str(tmp_path / "r.h5")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "--threads" in err
    assert list(tmp_path.iterdir()) == []


def test_thread_count_does_not_change_the_trajectory(tmp_path, capsys):
    """Serial and parallel kernels are bit-identical, so 1 and 2 threads write the same run."""
    import numba

    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs two numba threads (NUMBA_NUM_THREADS caps them at 1)")
    before = numba.get_num_threads()
    runs = []
    for threads in ("1", "2"):
        out = tmp_path / f"t{threads}.h5"
        assert main(["simulate", "--ev", "30", "--n-rings", "6", "--t-end", "0.5",
                     "--perturbation", "c-shape", "--amplitude", "0.1", "--threads", threads,
                     "--quiet", "--out", str(out)]) == 0
        runs.append(read_trajectory(out)["points"])
    assert numba.get_num_threads() == before          # restored
    assert np.array_equal(runs[0], runs[1])


@pytest.mark.parametrize("how", ["flag", "config"])
def test_spiral_triangulation_reaches_the_file(tmp_path, capsys, how):
    """--triangulation (or [run] triangulation) builds the spiral mesh, records the
    choice and stores the spiral's reference nodes; a bad choice is refused."""
    from sim.mesh import spiral_disk_mesh

    out = tmp_path / "run.h5"
    if how == "flag":
        args = ["--ev", "5", "--triangulation", "spiral"]
    else:
        cfg = tmp_path / "run.toml"
        cfg.write_text("[sheet]\nev = 5.0\n[run]\ntriangulation = 'spiral'\n")
        args = ["--config", str(cfg)]
    assert main(["simulate", *args, *FAST, "--out", str(out)]) == 0
    d = read_trajectory(out)
    assert d["attrs"]["triangulation"] == "spiral"
    np.testing.assert_array_equal(d["points0"], spiral_disk_mesh(3).points)
    capsys.readouterr()
    assert main(["simulate", "--ev", "5", "--triangulation", "hex", *FAST,
                 "--out", str(tmp_path / "bad.h5")]) == 2


def test_killed_writer_leaves_only_saved_frames_readable(tmp_path):
    """A writer that never closes (a killed run) leaves its growth reserve in the file;
    readers see exactly the n_saved frames, and a closed file has no reserve."""
    from sheetlab.trajectory_file import TrajectoryWriter
    from sim.mesh import disk_mesh
    from sim.observables import observables

    mesh = disk_mesh(3)
    obs = observables(mesh.points, mesh)
    for close in (False, True):
        path = tmp_path / f"run_{close}.h5"
        w = TrajectoryWriter(path, mesh, {"ev": 5.0})
        for i in range(3):
            w.save(0.5 * i, mesh.points + 0.01 * i, obs)
        if close:
            w.close()
        else:
            w._f.close()                       # as if killed: no trim, status "running"
        d = read_trajectory(path)
        assert d["points"].shape[0] == 3 and list(d["t"]) == [0.0, 0.5, 1.0]
        np.testing.assert_array_equal(d["points"][2], mesh.points + 0.02)
        with h5py.File(path, "r") as f:
            rows = f["trajectory/points"].shape[0]
            assert (rows == 3) if close else (rows > 3)
            assert f.attrs["status"] == ("complete" if close else "running")


def test_damping_flag(tmp_path, capsys):
    """--damping reaches the integrator and is recorded; an explicit --tol keeps damping 10;
    a damping for a fixed-step integrator, or out of range, is a one-line error (exit 2)."""
    out = tmp_path / "d.h5"
    assert main(["simulate", "--ev", "47", *FAST, "--damping", "3", "--out", str(out)]) == 0
    a = read_trajectory(out)["attrs"]
    assert a["damping"] == 3.0 and a["integrator_damping"] == 3.0
    out2 = tmp_path / "t.h5"
    assert main(["simulate", "--ev", "47", *FAST, "--tol", "1e-3", "--out", str(out2)]) == 0
    assert read_trajectory(out2)["attrs"]["integrator_damping"] == 10.0
    capsys.readouterr()
    for bad in (["--damping", "0"], ["--integrator", "euler", "--damping", "2"]):
        assert main(["simulate", "--ev", "47", *FAST, *bad,
                     "--out", str(tmp_path / "x.h5")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "damping" in err[0] and "Traceback" not in err[0]
        assert not (tmp_path / "x.h5").exists()
