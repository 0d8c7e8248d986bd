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
from conftest import hdf5_edits, write_trajectory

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


# -- issue 24: input files and flags with declared ranges and limits ----------------------

SAMPLE_AVI = os.path.join(os.path.dirname(__file__), "..", "sheetlab", "data",
                          "flapping_sample.avi")


@pytest.mark.parametrize("argv, words", [
    (["calibrate", "camera", "frames", "--pattern", "2x2", "--square-mm", "5", "--out",
      "c.yml"], ["--pattern", "3 to 200"]),
    (["calibrate", "camera", "frames", "--pattern", "9x6", "--square-mm", "1e308", "--out",
      "c.yml"], ["--square-mm"]),
    (["calibrate", "camera", "frames", "--pattern", "9x6", "--square-mm", "1e-308", "--out",
      "c.yml"], ["--square-mm"]),
    (["calibrate", "laser", "frames", "--heights-mm", "0,1", "--um-per-px", "50",
      "--line-sigma", "1e308", "--out", "l.json"], ["--line-sigma"]),
    (["calibrate", "laser", "frames", "--heights-mm", "0,1", "--um-per-px", "1e-308",
      "--out", "l.json"], ["--um-per-px"]),
    (["calibrate", "laser", "frames", "--heights-mm", "0,1e300", "--um-per-px", "50",
      "--out", "l.json"], ["--heights-mm"]),
    (["inspect", SAMPLE_AVI, "--um-per-px", "50", "--laser-angle", "45", "--frame", "0",
      "--disk", "256,256,1e9"], ["--disk"]),
    (["inspect", SAMPLE_AVI, "--um-per-px", "50", "--laser-angle", "45", "--frame", "0",
      "--roi", "0,0,99999999,5"], ["--roi"]),
    (["sweep", "--ev", "47", "--jobs", "99999999999999999999999", "--out", "s.csv"],
     ["--jobs"]),
    (["extract", SAMPLE_AVI, "--um-per-px", "50", "--laser-angle", "45", "--jobs", "100000",
      "--out", "k.csv"], ["--jobs"]),
    (["stability", "--ev", "1:1e15:1", "--out", "d"], ["--ev", "limit"]),
    (["stability", "--ev", "10:70:1e-9", "--out", "d"], ["--ev", "limit"]),
    (["stability", "--ev", "1:1e8:1", "--out", "d"], ["--ev", "limit"]),
    (["stability", "--ev", "47", "--steps", "1000000000", "--out", "d"], ["--steps"]),
    (["sweep", "--ev", "47", "--t-end", "1e6", "--save-every", "0.5", "--out", "s.csv"],
     ["case E_V = 47", "n frames", "--force-large"]),
    (["sweep", "--ev", ",".join(str(10 + k) for k in range(400)), "--seed",
      ",".join(str(k) for k in range(300)), "--out", "s.csv"], ["120,000 cases"]),
])
def test_flags_out_of_their_declared_range(tmp_path, capsys, monkeypatch, argv, words):
    """Checked before any file is read or OpenCV called: one line, exit 2, nothing written."""
    monkeypatch.chdir(tmp_path)
    code, out, err = run_cli(argv, capsys)
    assert code == 2, err
    one_line(err, *words)
    assert os.listdir(tmp_path) == []


def test_stability_past_its_estimate_is_refused_with_the_figure(tmp_path, capsys):
    code, _, err = run_cli(["stability", "--ev", "10:70:1", "--n-rings", "80", "--out",
                            tmp_path / "d"], capsys)
    assert code == 2
    one_line(err, "would take about", "GiB", "--force-large")
    assert not (tmp_path / "d").exists()


@pytest.mark.parametrize("table, modes", [
    ("not,a\ntable\x00\n", None),
    ("ev,n_rings\n10,2\n", None),
    (None, b"PK\x03\x04 truncated zip"),
])
def test_a_damaged_stability_resume_folder_is_one_line(tmp_path, capsys, table, modes):
    from sheetlab.stability import TABLE_COLUMNS

    d = tmp_path / "d"
    d.mkdir()
    if table is None:   # a good table, a damaged modes file
        row = {c: 0 for c in TABLE_COLUMNS}
        row.update(ev=10.0, n_rings=2, ca=0.01, eps_over_h=0.4, triangulation="rings",
                   bending_poisson="dihedral", propagator="rational", converged=True)
        pd.DataFrame([row]).to_csv(d / "stability.csv", index=False)
    else:
        (d / "stability.csv").write_text(table)
    if modes is not None:
        (d / "modes.npz").write_bytes(modes)
    code, _, err = run_cli(["stability", "--ev", "10,20", "--n-rings", "2", "--resume",
                            "--out", d, "--quiet"], capsys)
    assert code == 2, err
    one_line(err, "cannot resume")


def _nested(depth: int, leaf="1") -> str:
    return "[" * depth + leaf + "]" * depth


@pytest.mark.parametrize("text, words", [
    ("[sheet]\nev = " + _nested(5000) + "\n", ["deeper"]),
    ("[sheet]\nev = " + _nested(20) + "\n", ["deeper"]),
    ('[sheet]\nev = "' + "x" * 5000 + '"\n', ["5000 characters"]),
    ("[sheet]\nev = 1" + "0" * 400 + "\n", ["ev must be a number"]),
])
def test_a_hostile_config_toml_is_one_line(tmp_path, capsys, text, words):
    cfg = tmp_path / "c.toml"
    cfg.write_text(text)
    code, _, err = run_cli([*TINY, "--config", cfg, "--out", tmp_path / "o.h5"], capsys)
    assert code == 2, err
    one_line(err, *words)
    assert len(err) < 400


def test_a_huge_toml_is_refused_before_it_is_parsed(tmp_path, capsys):
    spec = tmp_path / "s.toml"
    spec.write_text("# " + "x" * (2 << 20) + "\n")
    code, _, err = run_cli(["sweep", spec, "--out", tmp_path / "s.csv"], capsys)
    assert code == 2
    one_line(err, "bytes (limit")


def test_a_sweep_spec_of_a_billion_cases_is_counted_not_built(tmp_path, capsys):
    axis = "[" + ", ".join(str(10 + k) for k in range(1000)) + "]"
    spec = tmp_path / "s.toml"
    cas = "[" + ", ".join(f"{0.001 * (k + 1):g}" for k in range(1000)) + "]"
    spec.write_text(f"[grid]\nev = {axis}\nca = {cas}\nn_rings = [3, 4, 5, 6, 7, 8, 9, 10]\n"
                    "[start.flat]\n")
    code, _, err = run_cli(["sweep", spec, "--out", tmp_path / "s.csv"], capsys)
    assert code == 2
    one_line(err, "8,000,000 cases (limit 100,000)")
    assert os.listdir(tmp_path) == ["s.toml"]


# -- calibration files -------------------------------------------------------------------

def _laser(tmp_path, text: str):
    p = tmp_path / "l.json"
    p.write_text(text)
    return p


GOOD_LASER = {"tan_alpha": 1.0, "tan_alpha_err": 0.01, "alpha_deg": 45.0, "across0_px": 10.0,
              "orientation": "vertical", "heights_mm": [0.0, 1.0], "across_px": [10.0, 30.0],
              "residuals_px": [0.0, 0.0], "rms_px": 0.0, "um_per_px": 50.0, "sign": 1}


@pytest.mark.parametrize("change, word", [
    ({"tan_alpha": 1e308}, "tan_alpha must be in"),
    ({"tan_alpha": "1"}, "tan_alpha must be a number"),
    ({"tan_alpha": [1.0]}, "tan_alpha must be a number"),
    ({"heights_mm": 3.0}, "heights_mm must be a list"),
    ({"heights_mm": [0.0, "x"]}, "numbers only"),
    ({"um_per_px": 1e-308}, "um_per_px must be in"),
    ({"sign": 2}, "sign must be 1 or -1"),
    ({"orientation": ["vertical"]}, "orientation"),
])
def test_laser_files_with_values_out_of_range_or_of_the_wrong_type(tmp_path, change, word):
    from imaging.calibration import read_laser_file

    with pytest.raises(ValueError, match=word):
        read_laser_file(_laser(tmp_path, json.dumps({**GOOD_LASER, **change})))


@pytest.mark.parametrize("text", [
    '{"tan_alpha": Infinity}', '{"tan_alpha": NaN}', '{"tan_alpha": 1e400}',
    '{"tan_alpha": 1' + "0" * 400 + '}', '{"tan_alpha": 1, "heights_mm": ' + _nested(100000)
    + '}', _nested(100000)])
def test_laser_files_with_infinities_or_deep_nesting(tmp_path, text):
    from imaging.calibration import read_laser_file

    with pytest.raises(ValueError, match="laser calibration file"):
        read_laser_file(_laser(tmp_path, text))


def test_a_good_laser_file_still_reads(tmp_path):
    from imaging.calibration import read_laser_file

    cal = read_laser_file(_laser(tmp_path, json.dumps(GOOD_LASER)))
    assert cal.tan_alpha == 1.0 and cal.heights_mm == (0.0, 1.0) and cal.sign == 1


def _camera(tmp_path, *, w=640.0, h=480.0, k1=0.01, f=800.0):
    from imaging._cv import cv2

    p = tmp_path / "c.yml"
    fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_WRITE)
    fs.write("camera_matrix", np.array([[f, 0, 320.0], [0, f, 240.0], [0, 0, 1.0]]))
    fs.write("distortion_coefficients", np.array([[k1, 0, 0, 0, 0]], float))
    fs.write("image_width", w)
    fs.write("image_height", h)
    fs.write("avg_reprojection_error", 0.2)
    fs.release()
    return p


@pytest.mark.parametrize("kw, word", [
    (dict(w=math.inf), "image_width"), (dict(h=1e12), "image_width"),
    (dict(w=640.5), "whole numbers"), (dict(k1=1e300), "distortion coefficients"),
    (dict(f=1e300), "focal lengths"), (dict(f=1e-3), "focal lengths")])
def test_camera_files_with_values_out_of_range(tmp_path, kw, word):
    from imaging.calibration import read_camera_file

    with pytest.raises(ValueError, match=word):
        read_camera_file(_camera(tmp_path, **kw))
    assert read_camera_file(_camera(tmp_path / ".." / tmp_path.name)).image_size == (640, 480)


# -- HDF5 trajectories of the wrong layout ------------------------------------------------

def _layouts():
    drop, attr, replace = hdf5_edits()

    return {
        "no trajectory group": (drop("trajectory"), "no /trajectory/t"),
        "no triangles": (drop("mesh/triangles"), "no /mesh/triangles"),
        "points of rank 2": (replace("trajectory/points", np.zeros((3, 37))), "dimensions"),
        "t of rank 2": (replace("trajectory/t", np.zeros((3, 1))), "dimensions"),
        "bytes n_saved": (attr("n_saved", b"3"), "n_saved"),
        "text n_saved": (attr("n_saved", "3"), "n_saved"),
        "negative n_saved": (attr("n_saved", -3), "no frames"),
        "zero-length t": (replace("trajectory/t", np.zeros(0)), "no frames"),
        "triangles of text": (replace("mesh/triangles", np.array([[b"a", b"b", b"c"]])),
                              "not numbers"),
        "triangles out of range": (replace("mesh/triangles", np.array([[0, 1, 10**6]])),
                                   "outside"),
        "float triangles": (replace("mesh/triangles", np.array([[0.0, 1.0, 2.0]])),
                            "integers"),
        "centre out of range": (attr("centre", 10**6, "mesh"), "centre"),
        "centre an array": (attr("centre", np.arange(3), "mesh"), "centre"),
        "short observable": (replace("observables/kappa_y", np.zeros(1)), "kappa_y"),
        "sparse 1e9 frames": (lambda f: (f["trajectory/t"].resize((10**9,)),
                                         f["trajectory/points"].resize(10**9, axis=0),
                                         f.attrs.__setitem__("n_saved", 10**9)), "GiB"),
    }


@pytest.mark.parametrize("name", list(_layouts()))
def test_trajectory_layouts_are_checked_before_use(tmp_path, tiny_mesh, capsys, name):
    import h5py

    change, word = _layouts()[name]
    path = tmp_path / "t.h5"
    pts = np.repeat(tiny_mesh.points[None], 3, axis=0)
    write_trajectory(path, tiny_mesh, [0.0, 0.5, 1.0], pts)
    with h5py.File(path, "r+") as f:
        if name == "sparse 1e9 frames":
            for k in list(f["observables"]):
                del f[f"observables/{k}"]
        change(f)
    from sheetlab.trajectory_file import open_trajectory

    with pytest.raises(InputError, match=word):
        with open_trajectory(path):
            pass
    for argv in (["plot", path, "--out", tmp_path / "p"],
                 ["render", path, "--um-per-px", "100", "--laser-angle", "45",
                  "--out", tmp_path / "r.avi"]):
        code, _, err = run_cli(argv, capsys)
        assert code == 2, (argv[0], err)
        one_line(err)
    assert sorted(os.listdir(tmp_path)) == ["t.h5"]
