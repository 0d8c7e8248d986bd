"""Issue 14: every hostile case found, with its expected outcome.

Bad input is one line on stderr and exit 2 (a blow-up exit 3), no traceback, no
temporary file, nothing outside the named outputs created or replaced.
"""

from __future__ import annotations

import json
import math
import os
import socket
import stat

import numpy as np
import pandas as pd
import pytest
from conftest import write_trajectory

from sheetlab._atomic import check_writable
from sheetlab.cli import main
from sheetlab.errors import InputError

SAMPLE_TRUTH = os.path.join(os.path.dirname(__file__), "..", "sheetlab", "data",
                            "flapping_sample_truth.csv")
SAMPLE_JSON = os.path.join(os.path.dirname(__file__), "..", "sheetlab", "data",
                           "flapping_sample.json")
TINY = ["simulate", "--ev", "20", "--n-rings", "3", "--t-end", "0.01", "--quiet"]


def run_cli(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err.strip()


def one_line(err: str, *words):
    assert "Traceback" not in err
    assert len(err.splitlines()) == 1, err
    for w in words:
        assert w in err, (w, err)


def no_temp(folder):
    left = [p for p in os.listdir(folder) if ".part" in p or p.startswith(".sheetlab-probe")]
    assert not left, left


# -- outputs only where asked ------------------------------------------------------------

@pytest.fixture
def specials(tmp_path):
    """A FIFO, a socket, links to them and to /dev/null, a dangling link."""
    fifo = tmp_path / "fifo.h5"
    os.mkfifo(fifo)
    sock_path = tmp_path / "sock.h5"
    s = socket.socket(socket.AF_UNIX)
    s.bind(str(sock_path))
    (tmp_path / "to_fifo.h5").symlink_to(fifo)
    (tmp_path / "to_null.h5").symlink_to("/dev/null")
    (tmp_path / "dangling.h5").symlink_to(tmp_path / "nowhere" / "x.h5")
    yield tmp_path
    s.close()


@pytest.mark.parametrize("name, kind", [("fifo.h5", "FIFO"), ("sock.h5", "socket"),
                                        ("to_fifo.h5", "FIFO"),
                                        ("to_null.h5", "character device"),
                                        ("dangling.h5", "dangling")])
def test_special_files_refused_as_outputs(specials, name, kind, capsys):
    path = specials / name
    with pytest.raises(InputError, match=kind):
        check_writable(path, overwrite=True)
    before = {p.name: os.lstat(p).st_mode for p in specials.iterdir()}
    code, _, err = run_cli([*TINY, "--out", path, "--overwrite"], capsys)
    assert code == 2
    one_line(err, kind)
    assert {p.name: os.lstat(p).st_mode for p in specials.iterdir()} == before  # untouched
    no_temp(specials)


def test_device_node_refused(capsys):
    code, _, err = run_cli([*TINY, "--out", "/dev/null", "--overwrite"], capsys)
    assert code == 2
    one_line(err, "character device")
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)


# -- the 13 tracebacks ------------------------------------------------------------------

def _toml(tmp_path, run_line):
    p = tmp_path / "c.toml"
    p.write_text(f"[sheet]\nev = 20.0\n[run]\n{run_line}\n")
    return p


@pytest.mark.parametrize("argv, words", [
    (["extract", SAMPLE_TRUTH, "--um-per-px", "1e308", "--laser-angle", "45"], ["um-per-px"]),
    ([*TINY, "--t-end", "1e308"], ["t_end"]),
    ([*TINY, "--seed", "100000000000000000000"], ["seed"]),
    (["render", "SIM", "--size", "100000"], ["--size"]),
    (["render", "SIM", "--shear-rate", "1e308"], ["--shear-rate"]),
    (["demo", "--transient", "1e308"], ["--transient"]),
    (["compare", SAMPLE_TRUTH, SAMPLE_TRUTH, "--max-shift", "1e308"], ["--max-shift"]),
])
def test_absurd_numbers_one_line_exit_2(tmp_path, argv, words, capsys, short_trajectory):
    argv = [short_trajectory if a == "SIM" else a for a in argv]
    out = tmp_path / ("o.avi" if "render" in argv else "o.csv" if "extract" in argv
                      else "o" if argv[0] in ("demo", "compare") else "o.h5")
    code, _, err = run_cli([*argv, "--out", out], capsys)
    assert code == 2
    one_line(err, *words)
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("line, key", [("n_rings = inf", "n_rings"), ("seed = inf", "seed"),
                                       ("n_rings = [4]", "n_rings"),
                                       ("amplitude = [1]", "amplitude"),
                                       ('seed = "x"', "[run] seed"),
                                       ("save_every = nan", "save_every")])
def test_toml_values_name_the_key(tmp_path, line, key, capsys):
    cfg = _toml(tmp_path, line)
    code, _, err = run_cli(["simulate", "--config", cfg, "--out", tmp_path / "o.h5"], capsys)
    assert code == 2
    one_line(err, key, "must be")
    assert sorted(os.listdir(tmp_path)) == ["c.toml"]


def test_compare_huge_strain_values(tmp_path, capsys):
    df = pd.read_csv(SAMPLE_TRUTH)
    df["strain"] *= 1e300
    huge = tmp_path / "huge.csv"
    df.to_csv(huge, index=False)
    code, _, err = run_cli(["compare", huge, SAMPLE_TRUTH, "--out", tmp_path / "c"], capsys)
    assert code == 2
    one_line(err, "strain must lie within")
    assert sorted(os.listdir(tmp_path)) == ["huge.csv"]


@pytest.mark.parametrize("times, word", [(np.zeros(4), "increase"),
                                         (np.array([3.0, 2.0, 1.0, 0.0]), "increase")])
def test_render_needs_increasing_times(tmp_path, tiny_mesh, times, word, capsys):
    pts = np.repeat(tiny_mesh.points[None], len(times), axis=0)
    sim = write_trajectory(tmp_path / "t.h5", tiny_mesh, times, pts)
    code, _, err = run_cli(["render", sim, "--out", tmp_path / "v.avi", "--quiet"], capsys)
    assert code == 2
    one_line(err, word)
    assert sorted(os.listdir(tmp_path)) == ["t.h5"]


def test_demo_unknown_material_key(tmp_path, capsys):
    with open(SAMPLE_JSON) as fh:
        meta = json.load(fh)
    meta["material"]["colour"] = "red"
    meta["video"] = os.path.abspath(os.path.join(os.path.dirname(SAMPLE_JSON), meta["video"]))
    bad = tmp_path / "s.json"
    bad.write_text(json.dumps(meta))
    code, _, err = run_cli(["demo", "--sample", bad, "--out", tmp_path / "d", "--quiet"], capsys)
    assert code == 2
    one_line(err, "colour")
    assert sorted(os.listdir(tmp_path)) == ["s.json"]


# -- no end -----------------------------------------------------------------------------

@pytest.mark.parametrize("extra, words", [
    (["--save-every", "1e-300"], ["save_every", "t_end"]),
    (["--integrator", "euler", "--dt", "1e-320"], ["dt"]),
    (["--n-rings", "300"], ["n_rings", "[2, 200]"]),
])
def test_runs_without_end_refused(tmp_path, extra, words, capsys):
    code, _, err = run_cli([*TINY, *extra, "--out", tmp_path / "o.h5"], capsys)
    assert code == 2
    one_line(err, *words)
    assert os.listdir(tmp_path) == []


def test_large_run_refused_with_estimate_and_the_lifting_option(tmp_path, capsys):
    """n_rings = 200 (160,801 nodes) with fixed Euler steps: refused before any mesh is built."""
    code, _, err = run_cli(["simulate", "--ev", "20", "--n-rings", "200", "--integrator",
                            "euler", "--out", tmp_path / "o.h5"], capsys)
    assert code == 2
    one_line(err, "160,801 nodes", "steps", "memory", "--force-large")
    assert os.listdir(tmp_path) == []


# -- faults -----------------------------------------------------------------------------

def test_ctrl_c_during_first_save_leaves_nothing(tmp_path, capsys, monkeypatch):
    import sheetlab.trajectory_file as tf

    def interrupted(tmp, path, **kw):
        raise KeyboardInterrupt

    monkeypatch.setattr(tf, "commit", interrupted)
    code, _, err = run_cli([*TINY, "--out", tmp_path / "o.h5"], capsys)
    assert code == 130
    one_line(err, "interrupted")
    assert os.listdir(tmp_path) == []


# -- misleading messages ------------------------------------------------------------------

@pytest.mark.parametrize("extra, key", [(["--epsilon", "1e-12"], "epsilon"),
                                        (["--epsilon", "1e308"], "epsilon"),
                                        (["--free-surface", "1e160"], "free_surface"),
                                        (["--kb-ratio", "1e308"], "kb_ratio"),
                                        (["--amplitude", "1e308"], "amplitude")])
def test_absurd_physics_is_bad_input_not_a_blowup(tmp_path, extra, key, capsys):
    code, _, err = run_cli([*TINY, *extra, "--out", tmp_path / "o.h5"], capsys)
    assert code == 2
    one_line(err, key, "must be")
    assert "--dt" not in err
    assert os.listdir(tmp_path) == []


def test_no_step_advice_where_no_step_helps(tmp_path, capsys):
    """The smallest allowed epsilon blows up; the stable step (~1e-8) would need more
    steps than any run may take, so the message gives no "--dt" advice."""
    out = tmp_path / "o.h5"
    code, _, err = run_cli(["simulate", "--ev", "20", "--n-rings", "3", "--t-end", "1",
                            "--integrator", "euler", "--epsilon", "1e-6", "--quiet",
                            "--out", out], capsys)
    assert code == 3
    one_line(err, "blew up", "below any usable step")
    assert "--dt" not in err and "--tol" not in err
    import h5py

    with h5py.File(out) as f:
        assert f.attrs["status"] == "blew-up"
    no_temp(tmp_path)


def test_sweep_empty_seed_list(tmp_path, capsys):
    code, _, err = run_cli(["sweep", "--ev", "5", "--seed", "", "--out", tmp_path / "s.csv"],
                           capsys)
    assert code == 2
    one_line(err, "--seed")
    assert os.listdir(tmp_path) == []


# -- Python API ---------------------------------------------------------------------------

def test_simconfig_rejects_at_construction():
    from sim.params import SheetParams, SimConfig

    for kw, name in [({"integrator": "bogus"}, "integrator"), ({"n_rings": [4]}, "n_rings"),
                     ({"n_rings": 2.5}, "n_rings"), ({"seed": math.inf}, "seed"),
                     ({"seed": "x"}, "seed"), ({"t_end": "5"}, "t_end"),
                     ({"amplitude": True}, "amplitude"), ({"precision": 64}, "precision"),
                     ({"dt": 1e-320}, "dt")]:
        with pytest.raises(ValueError, match=name):
            SimConfig(**kw)
    with pytest.raises(ValueError, match="ev"):
        SheetParams(ev=np.inf, ca=0.01)
    with pytest.raises(ValueError, match="ca"):
        SheetParams(ev=1.0, ca=[0.01])


def test_run_simulation_rejects_bad_t0_and_types(tiny_mesh):
    from sim.params import SheetParams, SimConfig
    from sim.run import run_simulation

    p, c = SheetParams(ev=20.0, ca=0.01), SimConfig(n_rings=3, t_end=0.01)
    for t0 in (math.nan, math.inf, "x", None):
        with pytest.raises(ValueError, match="t0"):
            run_simulation(p, c, mesh=tiny_mesh, t0=t0)
    with pytest.raises(ValueError, match="config"):
        run_simulation(p, {"n_rings": 3}, mesh=tiny_mesh)
    with pytest.raises(ValueError, match="y0"):
        run_simulation(p, c, mesh=tiny_mesh, y0=[["a"]])


def test_stokeslet_evaluator_checks_out_and_free_surface(tiny_mesh):
    from sim.hydro import StokesletEvaluator

    n = tiny_mesh.n_nodes
    ev = StokesletEvaluator(n, 0.1)
    pts, f = tiny_mesh.points.copy(), np.ones((n, 3))
    with pytest.raises(ValueError, match="out"):
        ev(pts, f, np.zeros((n, 3), dtype=np.int64))
    with pytest.raises(ValueError, match="points"):
        ev(pts[:, :2], f, np.zeros((n, 3)))
    with pytest.raises(ValueError, match="forces"):
        ev(pts, f.tolist(), np.zeros((n, 3)))
    below = StokesletEvaluator(n, 0.1, free_surface_z=-0.5)  # the sheet is at z = 0
    with pytest.raises(ValueError, match="free surface"):
        below(pts, f, np.zeros((n, 3)))


def test_free_surface_below_the_sheet_refused(tiny_mesh):
    from sim.params import SheetParams, SimConfig
    from sim.run import run_simulation

    with pytest.raises(ValueError, match="free_surface"):
        SimConfig(free_surface=-1.0)
    c = SimConfig(n_rings=3, t_end=0.01, free_surface=0.05, perturbation="c-shape",
                  amplitude=0.1)  # the rim of the C reaches z = 0.1 > 0.05
    with pytest.raises(ValueError, match="free surface"):
        run_simulation(SheetParams(ev=20.0, ca=0.01), c, mesh=tiny_mesh)


def test_output_folder_with_a_fifo_inside(tmp_path, capsys):
    """--overwrite into a folder whose report.png is a FIFO: refused, nothing moved in."""
    out = tmp_path / "c"
    out.mkdir()
    os.mkfifo(out / "report.png")
    code, _, err = run_cli(["compare", SAMPLE_TRUTH, SAMPLE_TRUTH, "--quiet", "--overwrite",
                            "--out", out], capsys)
    assert code == 2
    one_line(err, "FIFO")
    assert os.listdir(out) == ["report.png"] and stat.S_ISFIFO(os.lstat(out / "report.png").st_mode)
    assert sorted(os.listdir(tmp_path)) == ["c"]


def test_imaging_frames_of_any_dtype():
    """float16 frames are measured like float32 ones; non-numeric frames are a ValueError
    naming the frame; a nested list is read as an array (int64, measured like the uint8
    frame, not an AttributeError)."""
    import cv2

    from imaging import Geometry, find_disk, measure_frame
    from imaging.extract import ExtractOptions

    cap = cv2.VideoCapture(os.path.join(os.path.dirname(SAMPLE_JSON), "flapping_sample.avi"))
    for _ in range(10):
        ok, bgr = cap.read()
    cap.release()
    grey = bgr[:, :, 0]
    opts = ExtractOptions(geometry=Geometry(um_per_px=50.0, tan_alpha=1.0))
    m32 = measure_frame(grey.astype(np.float32) / 255, opts)
    m16 = measure_frame(grey.astype(np.float16) / 255, opts)
    assert m32.ok and m16.ok
    assert m16.fit.kappa_per_m == pytest.approx(m32.fit.kappa_per_m, rel=0.02)
    for bad in (grey.astype(np.complex64), grey.astype(object), grey > 0):
        with pytest.raises(ValueError, match="frame"):
            measure_frame(bad, opts)
    # a nested list is read as an int64 array, whose effective bit depth (8 here) comes
    # from the data like any integer frame's: the same disk as the uint8 frame
    d_list, d_u8 = find_disk(grey.tolist()), find_disk(grey)
    assert d_list.ok and d_u8.ok
    assert (d_list.cx_px, d_list.cy_px, d_list.r_px) == pytest.approx(
        (d_u8.cx_px, d_u8.cy_px, d_u8.r_px), abs=1e-9)


def test_non_finite_rhs_in_the_spectral_radius_is_a_numerical_failure():
    """A right-hand side that overflows is an arithmetic failure (a blow-up, exit 3),
    not bad input (exit 2)."""
    from sim.stability import spectral_radius

    def rhs(t, y, out):
        out[...] = np.where(y == 1.0, 0.0, np.inf)  # finite at y, overflows next to it
        return out

    with pytest.raises(FloatingPointError, match="non-finite"):
        spectral_radius(rhs, 0.0, np.ones((4, 3)))
