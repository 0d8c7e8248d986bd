"""``sheetlab extract`` end to end: the shipped sample video against its ground truth,
output formats, and one-line errors with exit code 2."""

import os
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pandas as pd
import pytest

from sheetlab.cli import main

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "data_samples" / "flapping_sample.avi"
TRUTH = ROOT / "data_samples" / "flapping_sample_truth.csv"
A = 11.4e-3


def _run(capsys, *argv):
    rc = main(["extract", *map(str, argv)])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def test_sample_video_matches_its_ground_truth(tmp_path, capsys):
    assert SAMPLE.stat().st_size <= 5 * 2 ** 20
    out = tmp_path / "kappa.csv"
    rc, _, err = _run(capsys, SAMPLE, "--um-per-px", 50, "--laser-angle", 45, "--radius-mm", 11.4,
                      "--shear-rate", 3.0, "--no-progress", "--out", out)
    assert rc == 0
    summary = err.strip().splitlines()
    assert len(summary) == 1
    assert "200 frames, 198 measured, 2 flagged" in summary[0]
    assert "no disk" in summary[0] and "no line" in summary[0]
    df = pd.read_csv(out, keep_default_na=False, na_values=[""])
    truth = pd.read_csv(TRUTH)
    assert list(df["frame"]) == list(truth["frame"])
    np.testing.assert_allclose(df["time_s"], truth["time_s"], atol=1e-9)
    np.testing.assert_allclose(df["strain"], truth["strain"], atol=1e-9)
    assert (df["ok"] == truth["ok"]).all()
    ok = truth["ok"].to_numpy()
    # the sample is a saddle (kappa_x = -0.3 kappa): a whole-line parabola reads its
    # mean curvature, within 0.05/a of the centre value over |a kappa| <= 1
    err_ak = np.abs(df["a_kappa"][ok] - truth["a_kappa"][ok])
    assert err_ak.max() < 0.05
    assert np.corrcoef(df["a_kappa"][ok], truth["a_kappa"][ok])[0, 1] > 0.999
    assert np.abs(df["height_m"][ok] - truth["height_m"][ok]).max() < 2 * 50e-6


def test_sample_video_centre_window_and_hdf5(tmp_path, capsys):
    """Same video, Gaussian estimator, HDF5 output, frames 20..40 only."""
    out = tmp_path / "kappa.h5"
    rc, _, _ = _run(capsys, SAMPLE, "--um-per-px", 50, "--tan-alpha", 1.0, "--method", "gaussian",
                    "--start", 20, "--stop", 40, "--flip-sign", "--fps", 20, "--no-progress",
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
    assert np.abs(-kappa * A - truth["a_kappa"].to_numpy()).max() < 0.05


def test_progress_bar_and_jobs(tmp_path, capsys):
    out = tmp_path / "k.csv"
    rc, _, err = _run(capsys, SAMPLE, "--um-per-px", 50, "--laser-angle", 45, "--jobs", 2,
                      "--stop", 30, "--out", out)
    assert rc == 0
    assert "frame" in err and err.strip().splitlines()[-1].count("30 frames") == 1
    df = pd.read_csv(out)
    assert len(df) == 30 and df["ok"].all()
    truth = pd.read_csv(TRUTH).iloc[:30]
    assert np.abs(df["kappa_per_m"] - truth["kappa_per_m"]).max() * A < 0.05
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
    rc, _, err = _run(capsys, src, "--um-per-px", 25, "--laser-angle", 45, "--no-progress",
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
    assert main(["extract", str(SAMPLE), *argv, "--out", str(tmp_path / "k.csv")]) == 2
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
