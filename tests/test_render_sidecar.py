"""render writes a sidecar (scales, simulation) that extract and compare read; the
library render function; frame counts."""

import json

import numpy as np
import pandas as pd
import pytest
from conftest import write_trajectory

from sheetlab.cli import main
from sheetlab.render import render_trajectory
from sheetlab.sidecar import read_sidecar, sidecar_path
from sim import disk_mesh


def c_shape_frames(mesh, amps):
    """C-shaped disks z = A y^2 (centre curvature 2A / a)."""
    p0 = mesh.points
    return np.stack([np.column_stack([p0[:, 0], p0[:, 1], a * p0[:, 1] ** 2]) for a in amps])


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    d = tmp_path_factory.mktemp("side")
    mesh = disk_mesh(6)
    amps = list(0.15 * np.cos(np.arange(12) * 0.6))
    h5 = write_trajectory(d / "run.h5", mesh, np.arange(12) * 0.5, c_shape_frames(mesh, amps),
                          attrs={"n_rings": 6})
    avi = d / "run.avi"
    assert main(["render", str(h5), "--out", str(avi), "--shear-rate", "2", "--seed", "3",
                 "--um-per-px", "60", "--laser-angle", "40", "--radius-mm", "10",
                 "--frames", "4", "--quiet"]) == 0
    return d, avi, amps


def test_sidecar_holds_the_scales_and_the_simulation(rendered):
    d, avi, _ = rendered
    side = json.loads(sidecar_path(avi).read_text())
    assert side["um_per_px"] == 60.0 and side["laser_angle_deg"] == 40.0
    assert side["tan_alpha"] == pytest.approx(np.tan(np.radians(40.0)))
    assert side["fps"] == pytest.approx(2.0 / 0.5) and side["n_frames"] == 4
    assert side["radius_mm"] == 10.0 and side["shear_rate_per_s"] == 2.0
    assert side["simulation"]["ev"] == 47.0 and side["simulation"]["n_rings"] == 6
    assert side["truth"] == "run_truth.csv" and side["video"] == "run.avi"
    assert len(pd.read_csv(d / side["truth"])) == 4


def test_extract_takes_the_scales_from_the_sidecar(rendered, capsys):
    d, avi, amps = rendered
    capsys.readouterr()
    assert main(["extract", str(avi), "--out", str(d / "k.csv")]) == 0
    err = capsys.readouterr().err
    assert "scales from the sidecar" in err and "um_per_px 60" in err
    k = pd.read_csv(d / "k.csv")
    # a_kappa and strain columns from the sidecar's radius and shear rate
    np.testing.assert_allclose(k["strain"], np.arange(4) * 0.5, atol=1e-9)
    assert k["ok"].all()
    np.testing.assert_allclose(k["a_kappa"], 2 * np.array(amps[:4]), atol=0.015)
    # the same as typing the scales
    assert main(["extract", str(avi), "--um-per-px", "60", "--laser-angle", "40",
                 "--radius-mm", "10", "--shear-rate", "2", "--quiet",
                 "--out", str(d / "k2.csv")]) == 0
    np.testing.assert_allclose(pd.read_csv(d / "k2.csv")["a_kappa"], k["a_kappa"])


def test_extract_without_sidecar_or_scales_is_one_line_exit_2(tmp_path, rendered, capsys):
    _, avi, _ = rendered
    lone = tmp_path / "lone.avi"
    lone.write_bytes(avi.read_bytes())
    assert main(["extract", str(lone), "--out", str(tmp_path / "k.csv")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--um-per-px is required" in err
    sidecar_path(lone).write_text("[1, 2]")
    assert main(["extract", str(lone), "--out", str(tmp_path / "k.csv")]) == 2
    assert "not a JSON object" in capsys.readouterr().err


def test_compare_reads_the_laser_angle_from_the_sidecar(rendered):
    d, avi, _ = rendered
    truth = pd.read_csv(d / "run_truth.csv").rename(columns={"a_kappa_laser": "a_kappa"})
    rows = pd.concat([truth.assign(strain=truth.strain + 2.0 * i) for i in range(4)])
    rows.to_csv(d / "exp.csv", index=False)
    assert main(["compare", str(d / "exp.csv"), str(d / "run.h5"), "--sidecar",
                 str(sidecar_path(avi)), "--out", str(d / "cmp"), "--quiet"]) == 0
    s = json.loads((d / "cmp" / "summary.json").read_text())
    assert s["laser_angle_deg"] == 40.0 and s["sidecar"]["um_per_px"] == 60.0


@pytest.mark.parametrize("n", ["0", "-2"])
def test_render_frame_count_must_be_positive(tmp_path, rendered, capsys, n):
    d, _, _ = rendered
    assert main(["render", str(d / "run.h5"), "--out", str(tmp_path / "x.avi"),
                 "--frames", n]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--frames" in err
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ValueError, match="frame count"):
        render_trajectory(d / "run.h5", n_frames=int(n))


def test_library_render_returns_frames_truth_and_meta(rendered):
    d, _, amps = rendered
    r = render_trajectory(d / "run.h5", size=256, um_per_px=100.0, radius_m=11.4e-3,
                          noise=0.0, n_frames=2)
    assert len(r.frames) == 2 and r.frames[0].shape == (256, 256)
    assert r.frames[0].dtype == np.uint8
    np.testing.assert_allclose(r.truth["a_kappa_true"], 2 * np.array(amps[:2]), rtol=1e-6)
    assert r.meta["render"]["seed"] == 0 and r.meta["n_frames"] == 2
    with pytest.raises(ValueError, match="does not fit"):
        render_trajectory(d / "run.h5", size=64)


def test_read_sidecar_rejects_bad_scales(tmp_path):
    (tmp_path / "v.json").write_text(json.dumps({"um_per_px": -1}))
    with pytest.raises(ValueError, match="um_per_px must be a positive number"):
        read_sidecar(tmp_path / "v.avi")
    assert read_sidecar(tmp_path / "none.avi") is None
