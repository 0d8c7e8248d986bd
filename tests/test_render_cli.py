"""sim -> frames -> extract: `sheetlab render` closes the loop within the imaging budget."""

import numpy as np
import pandas as pd
import pytest

from sheetlab.cli import main


@pytest.fixture(scope="module")
def loop(tmp_path_factory):
    d = tmp_path_factory.mktemp("render")
    h5, avi, csv = d / "run.h5", d / "run.avi", d / "kappa.csv"
    assert main(["simulate", "--ev", "47", "--integrator", "rkc", "--tol", "1e-3", "--n-rings",
                 "6", "--t-end", "2", "--save-every", "0.5", "--perturbation", "c-shape",
                 "--amplitude", "0.15", "--quiet", "--out", str(h5)]) == 0
    assert main(["render", str(h5), "--out", str(avi), "--shear-rate", "2", "--seed", "3"]) == 0
    assert main(["extract", str(avi), "--um-per-px", "50", "--laser-angle", "45",
                 "--radius-mm", "11.4", "--shear-rate", "2", "--no-progress",
                 "--out", str(csv)]) == 0
    return pd.read_csv(csv), pd.read_csv(d / "run_truth.csv")


def test_extracted_kappa_matches_the_direct_laser_intersection(loop):
    ext, truth = loop
    assert len(ext) == len(truth) == 5
    np.testing.assert_allclose(ext["strain"], truth["strain"], atol=1e-9)
    ok = ext["ok"].to_numpy(bool) & truth["ok"].to_numpy(bool)
    assert ok.sum() >= 4
    err = np.abs(ext["a_kappa"][ok] - truth["a_kappa_laser"][ok])
    budget = np.maximum(0.02 * np.abs(truth["a_kappa_laser"][ok]), 0.01)
    assert (err <= budget).all()


def test_first_frame_reads_the_initial_c_shape(loop):
    """z = 0.15 y^2 -> centre curvature 0.30 / a, read by both the mesh and the camera."""
    ext, truth = loop
    assert truth["a_kappa_true"][0] == pytest.approx(0.30, rel=1e-6)
    assert ext["a_kappa"][0] == pytest.approx(0.30, abs=0.01)


def test_render_rejects_bad_input(tmp_path, capsys):
    assert main(["render", str(tmp_path / "none.h5"), "--out", str(tmp_path / "x.avi")]) == 2
    assert main(["render", str(tmp_path / "none.h5"), "--out", str(tmp_path / "x.mp3")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all("error" in line for line in err)
    assert list(tmp_path.iterdir()) == []
