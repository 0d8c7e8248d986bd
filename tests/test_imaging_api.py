"""The imaging library API (issue 23): frames as a Sequence, one Roi, Geometry from the
calibration files, extract_kappa(frames, geometry, options), annotate on the user's axes,
and the table's attrs."""

import math

import numpy as np
import pytest

from imaging import synthetic as S
from imaging.calibration import CameraCalibration, write_camera_file, write_laser_file
from imaging.extract import extract_kappa
from imaging.frames import ArrayFrames, as_frames
from imaging.geometry import Geometry
from imaging.measure import measure_frame
from imaging.options import ExtractOptions
from imaging.roi import Roi

UM = 100.0


@pytest.fixture(scope="module")
def stack():
    return np.stack([S.render_frame(S.c_shape(k), shape=(128, 128), um_per_px=UM,
                                    disk_radius_px=50, noise_sigma=1.0,
                                    rng=np.random.default_rng(i))[0]
                     for i, k in enumerate((10.0, 20.0, -15.0, 5.0))])


def test_frames_are_a_sequence_with_lazy_slices(stack):
    f = as_frames(stack, fps=4.0)
    assert len(f) == 4 and f.fps == 4.0
    np.testing.assert_array_equal(f[-1], stack[3])
    s = f[1:4:2]
    assert len(s) == 2 and s.fps == 4.0
    np.testing.assert_array_equal(s[1], stack[3])
    np.testing.assert_array_equal(s[-1], stack[3])
    with pytest.raises(IndexError):
        s[2]
    with pytest.raises(TypeError):
        f[1.5]
    # a list of arrays (a pims reader is such a sequence) plugs in too
    lst = as_frames(list(stack))
    np.testing.assert_array_equal(lst[2], stack[2])


def test_a_numpy_stack_or_a_slice_gives_the_same_table(stack):
    geo = Geometry.from_files(um_per_px=UM, laser_angle_deg=45)
    whole = extract_kappa(stack, geo, ExtractOptions())
    part = extract_kappa(ArrayFrames(stack)[1:3], geo, ExtractOptions())
    assert whole["ok"].all()
    np.testing.assert_allclose(part["kappa_per_m"], whole["kappa_per_m"][1:3])
    np.testing.assert_allclose(whole["kappa_per_m"], [10, 20, -15, 5], atol=0.3)
    # the keyword form is the same measurement
    kw = extract_kappa(stack, um_per_px=UM, laser_angle_deg=45)
    np.testing.assert_array_equal(kw["kappa_per_m"], whole["kappa_per_m"])


def test_roi_is_one_type_in_the_command_line_convention(stack):
    r = Roi(10, 5, 100, 110)
    assert (r.rows, r.cols) == (slice(5, 115), slice(10, 110)) and r.text == "10,5,100,110"
    assert Roi.parse("10,5,100,110") == r
    with pytest.raises(ValueError, match="not inside"):
        Roi(50, 0, 100, 10).check((128, 128))
    with pytest.raises(ValueError, match="w, h >= 1"):
        Roi(0, 0, 0, 5)
    with pytest.raises(ValueError, match="imaging.Roi"):
        ExtractOptions(roi=(0, 100, 0, 100))  # the old (row0, row1, col0, col1) tuple
    m = measure_frame(stack[0], ExtractOptions(Geometry(UM, 1.0), roi=r))
    assert m.ok and m.roi == r


def test_geometry_from_files_reads_the_calibration(tmp_path, stack):
    from imaging.calibration import LaserCalibration
    K = np.array([[300.0, 0, 63.5], [0, 300.0, 63.5], [0, 0, 1]])
    cam = tmp_path / "cam.yml"
    write_camera_file(cam, CameraCalibration(K, np.zeros(5), (128, 128), 0.1, model="full"))
    las = tmp_path / "laser.json"
    write_laser_file(las, LaserCalibration(0.8, 0.01, 38.66, 0.0, "vertical", (0.0, 1.0),
                                           (0.0, 12.5), (0.0, 0.0), 0.0, UM))
    geo = Geometry.from_files(camera=cam, laser=las, um_per_px=UM, frame_shape=(128, 128))
    assert geo.tan_alpha == 0.8 and geo.camera_model == "full"
    np.testing.assert_array_equal(geo.camera_matrix, K)
    df = extract_kappa(stack[:1], geo, ExtractOptions(roi=Roi(0, 0, 128, 128)))
    a = df.attrs
    assert a["tan_alpha"] == 0.8 and a["um_per_px"] == UM and a["roi"] == "0,0,128,128"
    assert a["camera_file"] == str(cam) and len(a["camera_sha256"]) == 64
    assert a["laser_file"] == str(las) and a["channel"] == "luminance"
    with pytest.raises(ValueError, match="is for 128x128 px frames"):
        Geometry.from_files(camera=cam, um_per_px=UM, laser_angle_deg=45,
                            frame_shape=(64, 64))
    with pytest.raises(ValueError, match="exactly one of the laser file"):
        Geometry.from_files(laser=las, laser_angle_deg=45, um_per_px=UM)


def test_annotate_draws_on_the_users_axes(stack):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    geo = Geometry(UM, 1.0)
    m = measure_frame(stack[1], ExtractOptions(geo))
    fig, ax = plt.subplots()
    from imaging import annotate
    out = annotate(m, stack[1], ax=ax, px_m=geo.px_m)
    assert out is ax and len(ax.lines) == 3 and len(ax.patches) == 1
    assert ax.get_xlabel() == "column, px" and "kappa" in ax.get_title()
    row = extract_kappa(stack[1:2], geo, ExtractOptions()).iloc[0]
    ax2 = annotate(row, stack[1])
    c = ax2.patches[0]
    assert math.isclose(c.center[0], row["disk_cx_px"]) and math.isclose(c.radius,
                                                                         row["disk_r_px"])
    plt.close("all")


def _jumping_line(n=6, kappa_px=1.5e-3, shape=(200, 360)):
    """A curved line (across = x0 + kappa s^2 / 2) that lies in the left half of the view
    in the first half of the frames and in the right half afterwards."""
    H, W = shape
    y = np.arange(H, dtype=float)[:, None]
    x = np.arange(W, dtype=float)[None, :]
    rng = np.random.default_rng(0)
    out = []
    for i in range(n):
        x0 = 80.0 + 0.3 * i if i < n // 2 else 270.0 - 0.3 * i
        s = y - (H - 1) / 2
        d = (x - (x0 + 0.5 * kappa_px * s * s)) / np.sqrt(1 + (kappa_px * s) ** 2)
        img = 30 + 150 * np.exp(-0.5 * (d / 1.5) ** 2) + rng.normal(0, 1.0, (H, W))
        out.append(np.clip(np.rint(img), 0, 255).astype(np.uint8))
    return np.stack(out)


LEFT, RIGHT = Roi(20, 10, 150, 180), Roi(190, 10, 150, 180)


def test_several_rois_follow_a_line_that_jumps():
    stack = _jumping_line()
    df = extract_kappa(stack, no_disk=True, um_per_px=None, orientation="vertical",
                       rois=[LEFT, RIGHT])
    assert df["ok"].all(), df["reason"].tolist()
    assert df["roi"].tolist() == [LEFT.text] * 3 + [RIGHT.text] * 3
    np.testing.assert_allclose(df["kappa_per_px"], 1.5e-3, rtol=0.03)
    assert df.attrs["roi"] == f"{LEFT.text}; {RIGHT.text}"
    # one region for all: the frames where the line is elsewhere are flagged, not wrong
    one = extract_kappa(stack, no_disk=True, um_per_px=None, orientation="vertical",
                        roi=LEFT)
    assert one["ok"].tolist() == [True] * 3 + [False] * 3


def test_roi_per_frame_range_on_the_command_line(tmp_path, capsys):
    import cv2
    import pandas as pd

    from sheetlab.cli import main
    d = tmp_path / "jump"
    d.mkdir()
    for i, f in enumerate(_jumping_line()):
        cv2.imwrite(str(d / f"f{i}.png"), f)
    out = tmp_path / "k.csv"
    assert main(["extract", str(d), "--no-disk", "--orientation", "vertical", "--quiet",
                 "--roi", f"0-2:{LEFT.text}", "--roi", f"3-5:{RIGHT.text}",
                 "--out", str(out)]) == 0
    t = pd.read_csv(out)
    assert t["ok"].all() and t["roi"].tolist() == [LEFT.text] * 3 + [RIGHT.text] * 3
    capsys.readouterr()
    assert main(["extract", str(d), "--no-disk", "--roi", "0-4:1,1,5,5", "--roi",
                 "3-5:1,1,5,5", "--out", str(tmp_path / "j.csv")]) == 2
    assert "overlap" in capsys.readouterr().err
