"""``sheetlab extract`` end to end: the shipped sample video against its ground truth,
output formats, and one-line errors with exit code 2."""

import importlib.util
import math
import os
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import pytest

from imaging.fit import fit_laser_line
from imaging.line import line_window
from sheetlab.cli import main

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "sheetlab" / "data" / "flapping_sample.avi"
TRUTH = ROOT / "sheetlab" / "data" / "flapping_sample_truth.csv"
A = 11.4e-3
PX = 50e-6


def budget(a_kappa_line):
    """Imaging budget (issue 3): 2% of a*kappa or 0.01, whichever is larger."""
    return np.maximum(0.02 * np.abs(np.asarray(a_kappa_line, float)), 0.01)


def _run(capsys, *argv):
    rc = main(["extract", *map(str, argv)])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def test_sample_video_matches_its_ground_truth(tmp_path, capsys):
    assert SAMPLE.stat().st_size <= 5 * 2 ** 20
    out = tmp_path / "kappa.csv"
    rc, out_text, err = _run(capsys, SAMPLE, "--um-per-px", 50, "--laser-angle", 45,
                             "--radius-mm", 11.4,
                      "--shear-rate", 3.0, "--quiet", "--out", out)
    assert rc == 0
    assert err == ""
    summary = out_text.strip().splitlines()
    assert len(summary) == 1 and summary[0].startswith("sheetlab extract: ")
    assert "200 frames, 198 measured, 2 flagged" in summary[0]
    assert "no disk" in summary[0] and "no line" in summary[0]
    df = pd.read_csv(out, keep_default_na=False, na_values=[""])
    truth = pd.read_csv(TRUTH)
    assert list(df["frame"]) == list(truth["frame"])
    np.testing.assert_allclose(df["time_s"], truth["time_s"], atol=1e-9)
    np.testing.assert_allclose(df["strain"], truth["strain"], atol=1e-9)
    assert (df["ok"] == truth["ok"]).all()
    ok = truth["ok"].to_numpy()
    # against what a perfect camera reads with the same whole-line parabola (the
    # saddle's bias against the centre value is checked on its own below)
    err_ak = np.abs(df["a_kappa"][ok] - truth["a_kappa_line"][ok])
    assert (err_ak <= budget(truth["a_kappa_line"][ok])).all()
    assert np.abs(df["height_m"][ok] - truth["height_m"][ok]).max() < 2 * 50e-6


def _sample_script():
    spec = importlib.util.spec_from_file_location(
        "make_sample_video", ROOT / "data_samples" / "make_sample_video.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


TAN_ALPHA = math.tan(math.radians(45.0))


def _exact_line(ky, kx, z0, cx, cy):
    """The sheet/saddle intersection in closed form, on the rows the extractor fits.

    With the sheet z = tan(alpha) x and the surface z = z0 + (kx x^2 + ky s^2)/2
    (s along the line, x across), the curve in the (s, z) plane solves
    z = w + q z^2 / 2, w = z0 + ky s^2 / 2, q = kx / tan(alpha)^2, so
    z = 2 w / (1 + sqrt(1 - 2 q w)). Returns s and x (m from the centre) of the
    rows within R - margin of the centre and inside that circle.
    """
    q = kx / TAN_ALPHA ** 2
    R = A / PX
    k, _ = line_window(1.5)
    rm = R - max(3.0 * k, 0.03 * R)  # the extractor's default rim margin
    rows = np.arange(512.0)
    s = (rows - cy) * PX
    w = z0 + 0.5 * ky * s * s
    x = 2.0 * w / (1.0 + np.sqrt(1.0 - 2.0 * q * w)) / TAN_ALPHA
    use = (rows >= np.ceil(cy - rm)) & (rows <= np.floor(cy + rm)) & (np.hypot(s, x) <= rm * PX)
    return s[use], x[use]


def _robust_kappa(s, x, cx, cy):
    fit = fit_laser_line(s + cy * PX, x + cx * PX, tan_alpha=TAN_ALPHA, centre_along_m=cy * PX,
                         reference_across_m=cx * PX)
    assert fit.ok
    return fit.kappa_per_m


def _lsq_kappa(s, x):
    """Plain least-squares parabola z(s) = tan(alpha) x(s); its curvature at s = 0."""
    c2, c1, _ = np.polyfit(s, TAN_ALPHA * x, 2)
    return 2.0 * c2 / (1.0 + c1 * c1) ** 1.5


def test_sample_truth_is_the_saddle_geometry():
    """Every frame's truth columns from the closed-form intersection (:func:`_exact_line`):
    the centre curvature ky / sqrt(1 - 2 q z0) and height, and the whole-line reading
    (the same robust fit on the exact curve) -- independent of the renderer's
    fixed-point line and of its finite-difference centre curvature."""
    mod = _sample_script()
    truth = pd.read_csv(TRUTH)
    for i, tr in truth.iterrows():
        p = mod.frame_params(i)
        ky, kx, z0 = p["kappa_y_per_m"], p["kappa_x_per_m"], p["z0_m"]
        q = kx / TAN_ALPHA ** 2
        assert A * ky / math.sqrt(1.0 - 2.0 * q * z0) == pytest.approx(tr["a_kappa"], abs=1e-7)
        assert 2.0 * z0 / (1.0 + math.sqrt(1.0 - 2.0 * q * z0)) == pytest.approx(
            tr["height_m"], abs=1e-12)
        s, x = _exact_line(ky, kx, z0, p["cx_px"], p["cy_px"])
        assert A * _robust_kappa(s, x, p["cx_px"], p["cy_px"]) == pytest.approx(
            tr["a_kappa_line"], abs=1e-9)


def test_whole_line_bias_is_the_across_curvature():
    """Why the whole-line reading differs from the centre value on this saddle.

    A parabola fitted over |s| <= L also reads the curve's quartic part: least
    squares over an even, uniform sample projects s^4 -> (6/7) L^2 s^2, and
    z = w + q w^2 / 2 + ..., so to leading order the reading is biased by
    (3/14) q ky^2 L^2, i.e.
    a dkappa = (3/14) (kx/ky) (L/a)^2 (a ky)^3 / tan(alpha)^2: about
    -0.044 (a kappa)^3 here (kx = -0.3 ky, L = 0.86-0.93 a). Checked: no bias
    on a cylinder (kx = 0); the leading order is the small-curvature limit of
    the exact least-squares reading; the robust (IRLS) reading is that
    least-squares one with weights near one on these smooth residuals (their
    effect measured at 2.2-2.7%); for the sample's frames the bias has the
    saddle's sign (a smaller |kappa|)."""
    cx, cy = 255.5, 257.0
    for ak in (0.3, 1.0):  # a cylinder: the parabola reads the exact centre curvature
        s, x = _exact_line(ak / A, 0.0, 2e-4, cx, cy)
        assert A * _robust_kappa(s, x, cx, cy) == pytest.approx(ak, abs=1e-9)
    for ak in (0.01, 0.02):  # small curvature: the exact bias -> the leading order
        ky = ak / A
        s, x = _exact_line(ky, -0.3 * ky, 0.0, cx, cy)
        p4 = np.polyfit(s, s ** 4, 2)[0]  # the rows' projection of s^4 on s^2, ~ (6/7) L^2
        assert p4 == pytest.approx((6 / 7) * np.max(np.abs(s)) ** 2, rel=0.01)
        lead = 0.25 * (-0.3 * ky / TAN_ALPHA ** 2) * ky ** 2 * p4
        assert _lsq_kappa(s, x) - ky == pytest.approx(lead, rel=2e-3)
    mod = _sample_script()
    truth = pd.read_csv(TRUTH)
    for i, tr in truth.iterrows():
        p = mod.frame_params(i)
        if abs(tr["a_kappa"]) < 0.2:
            continue
        s, x = _exact_line(p["kappa_y_per_m"], p["kappa_x_per_m"], p["z0_m"], p["cx_px"],
                           p["cy_px"])
        bias = tr["a_kappa_line"] - tr["a_kappa"]
        assert bias == pytest.approx(A * _lsq_kappa(s, x) - tr["a_kappa"], rel=0.05)
        assert bias * tr["a_kappa"] < 0


def test_sample_video_centre_window_and_hdf5(tmp_path, capsys):
    """Same video, Gaussian estimator, HDF5 output, frames 20..40 only."""
    out = tmp_path / "kappa.h5"
    rc, _, _ = _run(capsys, SAMPLE, "--um-per-px", 50, "--tan-alpha", 1.0, "--method", "gaussian",
                    "--start", 20, "--stop", 40, "--flip-sign", "--fps", 20, "--quiet",
                    "--out", out)
    assert rc == 0
    truth = pd.read_csv(TRUTH).iloc[20:40]
    with h5py.File(out) as f:
        g = f["kappa"]
        frame = g["frame"][:]
        kappa = g["kappa_per_m"][:]
        np.testing.assert_allclose(g["time_s"][:], frame / 20.0)  # --fps overrides the file
        assert g.attrs["sign"] == -1
        assert g["reason"].dtype.kind == "O"
    assert list(frame) == list(range(20, 40))
    # flipped sign
    ak_line = truth["a_kappa_line"].to_numpy()
    assert (np.abs(-kappa * A - ak_line) <= budget(ak_line)).all()


def test_progress_bar_and_jobs(tmp_path, capsys):
    out = tmp_path / "k.csv"
    rc, stdout, err = _run(capsys, SAMPLE, "--um-per-px", 50, "--laser-angle", 45, "--jobs", 2,
                           "--stop", 30, "--out", out)
    assert rc == 0
    assert "frame/s" in err  # the progress bar, on stderr
    assert stdout.count("\n") == 1 and stdout.startswith("sheetlab extract: 30 frames")
    df = pd.read_csv(out)
    assert len(df) == 30 and df["ok"].all()
    truth = pd.read_csv(TRUTH).iloc[:30]
    assert (np.abs(df["kappa_per_m"] - truth["kappa_line_per_m"]) * A
            <= budget(truth["a_kappa_line"])).all()
    assert not list(tmp_path.glob(".*tmp"))  # temporary file renamed away


@pytest.mark.parametrize("case", ["missing", "empty", "unsupported", "corrupt", "bad_out",
                                  "start_past_end"])
def test_bad_input_is_one_line_exit_2(tmp_path, capsys, case):
    src = SAMPLE
    out = tmp_path / "k.csv"
    extra = []
    if case == "missing":
        src = tmp_path / "nope.avi"
    elif case == "empty":
        src = tmp_path / "empty"
        src.mkdir()
    elif case == "unsupported":
        src = tmp_path / "video.xyz"
        src.write_bytes(b"0" * 100)
    elif case == "corrupt":
        src = tmp_path / "broken.mp4"
        src.write_bytes(os.urandom(2000))
    elif case == "bad_out":
        out = tmp_path / "k.parquet"
    elif case == "start_past_end":
        extra = ["--start", "1000"]
    rc, _, err = _run(capsys, src, "--um-per-px", 25, "--laser-angle", 45, "--quiet",
                      "--out", out, *extra)
    assert rc == 2
    lines = [ln for ln in err.splitlines() if ln.startswith("sheetlab")]
    assert len(lines) == 1 and lines[0].startswith("sheetlab extract: error:")
    assert "Traceback" not in err
    assert not out.exists()


@pytest.mark.parametrize("argv", [["--um-per-px", "-3", "--laser-angle", "45"],
                                  ["--um-per-px", "abc", "--laser-angle", "45"],
                                  ["--um-per-px", "25", "--laser-angle", "45", "--jobs", "0"],
                                  ["--um-per-px", "25"]])
def test_bad_numbers_exit_2(tmp_path, capsys, argv):
    import shutil

    video = tmp_path / "v.avi"  # a copy without the sample's sidecar (it has the laser angle)
    shutil.copyfile(SAMPLE, video)
    assert main(["extract", str(video), *argv, "--out", str(tmp_path / "k.csv")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "error" in err[0]


def test_laser_angle_out_of_range_exit_2(tmp_path, capsys):
    rc, _, err = _run(capsys, SAMPLE, "--um-per-px", 25, "--laser-angle", 95, "--out",
                      tmp_path / "k.csv")
    assert rc == 2 and "angle" in err


def test_subprocess_missing_file_exit_2(tmp_path):
    r = subprocess.run([sys.executable, "-m", "sheetlab", "extract", str(tmp_path / "x.avi"),
                        "--um-per-px", "25", "--laser-angle", "45", "--out",
                        str(tmp_path / "k.csv")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "no such file" in r.stderr
    assert "Traceback" not in r.stderr


def test_existing_output_is_kept_unless_overwrite(tmp_path, capsys):
    out = tmp_path / "kappa.csv"
    out.write_text("keep me\n")
    args = (SAMPLE, "--um-per-px", 50, "--laser-angle", 45, "--stop", 3, "--no-progress",
            "--out", out)
    rc, _, err = _run(capsys, *args)
    assert rc == 2 and "--overwrite" in err and len(err.strip().splitlines()) == 1
    assert out.read_text() == "keep me\n"
    rc, _, _ = _run(capsys, *args, "--overwrite")
    assert rc == 0 and len(pd.read_csv(out)) == 3


def test_a_csv_table_carries_its_settings_beside_it(tmp_path):
    import json

    from sheetlab.cli import main

    out = tmp_path / "k.csv"
    assert main(["extract", str(SAMPLE), "--um-per-px", "50", "--laser-angle", "45",
                 "--stop", "3", "--out", str(out), "--quiet"]) == 0
    meta = json.loads((tmp_path / "k.meta.json").read_text())
    assert meta["um_per_px"] == 50.0 and abs(meta["tan_alpha"] - 1.0) < 1e-12
    assert main(["extract", str(SAMPLE), "--um-per-px", "50", "--laser-angle", "45",
                 "--stop", "3", "--out", str(out), "--quiet"]) == 2     # both are outputs
