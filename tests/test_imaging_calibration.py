"""Camera and laser calibration against synthetic ground truth (issue 8), through the
command line: checkerboard views rendered through a known lens, a straight line on a flat
target seen through it, and a flat target at known heights."""

import json
import math

import cv2
import numpy as np
import pandas as pd
import pytest

from imaging import synthetic as S
from imaging._cv import points2
from imaging.calibration import (
    board_points,
    calibrate_camera,
    calibrate_from_corners,
    find_board,
    read_camera_file,
    read_laser_file,
)
from sheetlab.cli import main

K_TRUE = np.array([[620.0, 0.0, 322.5], [0.0, 615.0, 236.8], [0.0, 0.0, 1.0]])
D_TRUE = np.array([-0.28, 0.09, 0.0, 0.0, 0.0])
SHAPE = (480, 640)
PATTERN = (9, 6)
SQUARE = 20.0


def _poses(n, rng):
    """Board poses whose corners (and a square's margin) lie inside the frame."""
    out = []
    big = board_points((PATTERN[0] + 2, PATTERN[1] + 2), SQUARE) - [SQUARE, SQUARE, 0]
    while len(out) < n:
        rv = np.array([rng.uniform(-0.55, 0.55), rng.uniform(-0.55, 0.55),
                       rng.uniform(-0.4, 0.4)])
        tv = np.array([rng.uniform(-150, 40), rng.uniform(-110, 20), rng.uniform(240, 380)])
        p, _ = cv2.projectPoints(big, rv, tv, K_TRUE, D_TRUE)
        p = p.reshape(-1, 2)
        if p[:, 0].min() > 5 and p[:, 1].min() > 5 and p[:, 0].max() < SHAPE[1] - 5 \
                and p[:, 1].max() < SHAPE[0] - 5:
            out.append((rv, tv))
    return out


@pytest.fixture(scope="module")
def views(tmp_path_factory):
    d = tmp_path_factory.mktemp("board")
    rng = np.random.default_rng(8)
    poses = _poses(10, rng)
    for i, (rv, tv) in enumerate(poses):
        img = S.render_checkerboard(PATTERN, SQUARE, K_TRUE, D_TRUE, rv, tv, shape=SHAPE,
                                    supersample=2, noise_sigma=2.0, rng=rng)
        cv2.imwrite(str(d / f"view{i:02d}.png"), img)
    # one view without the board
    cv2.imwrite(str(d / "view99.png"), np.full(SHAPE, 120, np.uint8))
    return d, poses


def test_renderer_puts_corners_where_project_points_says(views):
    d, poses = views
    img = cv2.imread(str(d / "view00.png"), cv2.IMREAD_GRAYSCALE)
    c = find_board(img, PATTERN)
    truth, _ = cv2.projectPoints(board_points(PATTERN, SQUARE), *poses[0], K_TRUE, D_TRUE)
    err = np.linalg.norm(c.reshape(-1, 2) - truth.reshape(-1, 2), axis=1)
    assert err.max() < 0.25


def test_calibrate_camera_recovers_the_lens(views, tmp_path, capsys):
    d, _ = views
    out = tmp_path / "camera.yml"
    rc = main(["calibrate", "camera", str(d), "--pattern", "9x6", "--square-mm", "20",
               "--out", str(out)])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    line = cap.out.strip().splitlines()
    assert len(line) == 1 and line[0].startswith("sheetlab calibrate: camera: RMS")
    assert "10 of 11 views" in line[0]
    cal = read_camera_file(out)
    K, D = cal.camera_matrix, cal.dist_coeffs
    assert K[0, 0] == pytest.approx(K_TRUE[0, 0], rel=0.005)
    assert K[1, 1] == pytest.approx(K_TRUE[1, 1], rel=0.005)
    assert abs(K[0, 2] - K_TRUE[0, 2]) < 2 and abs(K[1, 2] - K_TRUE[1, 2]) < 2
    assert cal.image_size == (640, 480) and cal.rms_px < 0.3
    # the model is OpenCV's unless held-out views chose a simpler one, and says why
    assert cal.model in ("full", "k1k2p1p2", "k1k2") and "held-out" in cal.model_reason
    # the undistortion (ideal minus observed position) over the area the boards covered
    fs = cv2.FileStorage(str(out), cv2.FILE_STORAGE_READ)
    x0, y0, x1, y1 = fs.getNode("board_coverage_px").mat().ravel()
    assert "view99.png" in fs.getNode("rejected_images").string()
    assert fs.getNode("per_view_reprojection_errors").mat().size == 10
    fs.release()
    gx, gy = np.meshgrid(np.linspace(x0, x1, 40), np.linspace(y0, y1, 30))
    p = np.stack([gx.ravel(), gy.ravel()], 1).reshape(-1, 1, 2)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-12)
    shift_true = cv2.undistortPoints(p, K_TRUE, D_TRUE, P=K_TRUE, criteria=crit) - p
    shift_est = cv2.undistortPoints(p, K, D, P=K, criteria=crit) - p
    assert np.abs(shift_true).max() > 10  # a strong lens
    assert np.linalg.norm(shift_est - shift_true, axis=-1).max() < 0.3


def test_too_few_views_is_one_line(views, tmp_path, capsys):
    d, _ = views
    few = tmp_path / "few"
    few.mkdir()
    for name in ("view00.png", "view01.png", "view99.png"):
        (few / name).write_bytes((d / name).read_bytes())
    rc = main(["calibrate", "camera", str(few), "--pattern", "9x6", "--square-mm", "20",
               "--out", str(tmp_path / "c.yml")])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "only 2 of 3 views" in err
    assert not (tmp_path / "c.yml").exists()


def test_straight_line_through_the_lens_is_straight_with_camera(views, tmp_path, capsys):
    """A straight line on a flat target seen through the lens: sagitta < 0.1 px with the
    calibration, clearly more without."""
    d, _ = views
    cam = tmp_path / "camera.yml"
    assert main(["calibrate", "camera", str(d), "--pattern", "9x6", "--square-mm", "20",
                 "--out", str(cam), "--quiet"]) == 0
    img = S.render_line_through_lens(K_TRUE, D_TRUE, shape=SHAPE, point_px=(520.0, 240.0),
                                     direction=(0.05, 1.0), noise_sigma=1.0,
                                     rng=np.random.default_rng(2))
    folder = tmp_path / "line"
    folder.mkdir()
    cv2.imwrite(str(folder / "line.png"), img)
    capsys.readouterr()
    sag = {}
    for with_cam in (True, False):
        out = tmp_path / f"k{with_cam}.csv"
        argv = ["extract", str(folder), "--um-per-px", "50", "--laser-angle", "45",
                "--no-disk", "--roi", "440,40,160,400", "--out", str(out), "--no-progress"]
        if with_cam:
            argv += ["--camera", str(cam)]
        assert main(argv) == 0, capsys.readouterr().err
        df = pd.read_csv(out)
        assert df["ok"].all(), df["reason"].tolist()
        sag[with_cam] = abs(df["kappa_per_px"].iloc[0]) * 400 ** 2 / 8
    assert sag[True] < 0.1
    assert sag[False] > 1.0  # the lens bows the line by pixels


def _flat_target_frames(heights_mm, tan_alpha, um_per_px, shape=(200, 300), seed=0):
    """Frames of a flat plate at known heights: the line moves by z / tan(alpha)."""
    alpha = math.degrees(math.atan(tan_alpha))
    rng = np.random.default_rng(seed)
    frames = []
    for h in heights_mm:
        f, _ = S.render_frame(S.flat(h * 1e-3), shape=shape, um_per_px=um_per_px,
                              disk_mask=lambda x, y: np.ones(np.shape(x)),
                              laser_angle_deg=alpha, line_offset_m=-3e-3, line_peak=150,
                              disk_level=60, noise_sigma=2.0, rng=rng, background_line_peak=0)
        frames.append(f)
    return frames


def test_calibrate_laser_recovers_tan_alpha(tmp_path, capsys):
    ta = math.tan(math.radians(38.0))
    heights = [0.0, 0.5, 1.0, 1.5, 2.0, 2.5]
    d = tmp_path / "flat"
    d.mkdir()
    for i, f in enumerate(_flat_target_frames(heights, ta, 25.0)):
        cv2.imwrite(str(d / f"h{i}.png"), f)
    out = tmp_path / "laser.json"
    rc = main(["calibrate", "laser", str(d), "--heights-mm", ",".join(map(str, heights)),
               "--um-per-px", "25", "--out", str(out), "--quiet"])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    assert cap.out.startswith("sheetlab calibrate: laser: tan(alpha) =")
    cal = read_laser_file(out)
    assert cal.tan_alpha == pytest.approx(ta, rel=0.005)
    assert abs(cal.tan_alpha - ta) < 5 * cal.tan_alpha_err + 1e-4
    assert len(cal.residuals_px) == 6 and cal.rms_px < 0.1
    d2 = json.loads(out.read_text())
    assert set(d2) >= {"tan_alpha", "tan_alpha_err", "residuals_px", "heights_mm"}
    # extract --laser uses it: the same numbers as --tan-alpha
    f, _ = S.render_frame(S.c_shape(40.0), shape=(256, 256), um_per_px=100, disk_radius_px=114,
                          noise_sigma=2, rng=np.random.default_rng(3), laser_angle_deg=38.0)
    fd = tmp_path / "one"
    fd.mkdir()
    cv2.imwrite(str(fd / "f.png"), f)
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    assert main(["extract", str(fd), "--um-per-px", "100", "--laser", str(out), "--out", str(a),
                 "--no-progress"]) == 0
    assert main(["extract", str(fd), "--um-per-px", "100", "--tan-alpha", repr(cal.tan_alpha),
                 "--out", str(b), "--no-progress"]) == 0
    ka, kb = pd.read_csv(a)["kappa_per_m"].iloc[0], pd.read_csv(b)["kappa_per_m"].iloc[0]
    assert ka == kb and ka == pytest.approx(40.0, rel=0.03)


def test_calibration_api_refuses_bad_input():
    with pytest.raises(ValueError, match="at least 2x2"):
        calibrate_camera([np.zeros((50, 50), np.uint8)] * 3, (1, 5), 10.0)
    with pytest.raises(ValueError, match="only 0 of 3"):
        calibrate_camera([np.zeros((50, 50), np.uint8)] * 3, (9, 6), 10.0)


# ---------------------------------------------------------------- issue 21: corner shapes, model
K_LENS = np.array([[800.0, 0.0, 331.0], [0.0, 790.0, 228.0], [0.0, 0.0, 1.0]])
D_LENS = np.array([-0.21, 0.12, 1.5e-3, -1.0e-3, -0.05])


def _corner_views(n=14, noise_px=0.1, seed=21):
    """Board corners projected by a known camera (``cv2.projectPoints``), with noise."""
    rng = np.random.default_rng(seed)
    obj = board_points(PATTERN, SQUARE)
    objp, imgp = [], []
    while len(objp) < n:
        rv = np.array([rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6), rng.uniform(-0.5, 0.5)])
        tv = np.array([rng.uniform(-170, 10), rng.uniform(-120, 0), rng.uniform(280, 420)])
        p, _ = cv2.projectPoints(obj, rv, tv, K_LENS, D_LENS)
        p = p.reshape(-1, 2)
        if p.min() > 5 and p[:, 0].max() < SHAPE[1] - 5 and p[:, 1].max() < SHAPE[0] - 5:
            objp.append(obj)
            imgp.append((p + rng.normal(0, noise_px, p.shape)).astype(np.float32))
    return objp, imgp


@pytest.mark.parametrize("layout", ["n12", "n2"])
def test_per_view_errors_do_not_broadcast_for_either_corner_layout(layout):
    """OpenCV 4 gives corners as (n, 1, 2), OpenCV 5 partly as (n, 2): a subtraction of
    the two broadcast to n x n and reported 100+ px per view next to a 0.1 px RMS."""
    objp, imgp = _corner_views()
    pts = [p.reshape(-1, 1, 2) if layout == "n12" else p.reshape(-1, 2) for p in imgp]
    r = calibrate_from_corners(objp, pts, (SHAPE[1], SHAPE[0]), model="full")
    e = np.asarray(r["per_view_errors_px"])
    assert e.shape == (len(objp),)
    assert r["rms_px"] < 0.2 and e.max() < 0.25  # the noise is 0.1 px per coordinate
    assert np.sqrt(np.mean(e ** 2)) == pytest.approx(r["rms_px"], rel=0.1)


def test_points2_normalises_every_layout():
    a = np.arange(12.0).reshape(6, 2)
    for shaped in (a, a.reshape(6, 1, 2), a.reshape(1, 6, 2)):
        np.testing.assert_array_equal(points2(shaped), a)
    with pytest.raises(ValueError, match="image points"):
        points2(np.zeros((4, 3)))


def test_intrinsics_recovered_within_their_reported_uncertainty():
    """Known camera with tangential terms: the default model (OpenCV's, unless the data
    choose a simpler one) recovers fx, fy, cx, cy within 3 reported standard deviations,
    and the deviations are reported (> 0)."""
    objp, imgp = _corner_views(n=16, noise_px=0.15, seed=5)
    r = calibrate_from_corners(objp, imgp, (SHAPE[1], SHAPE[0]))
    # the tangential terms are resolved and kept (k3 = -0.05 may not be, over these views)
    assert r["model"] in ("full", "k1k2p1p2"), r["model_reason"]
    K, sd = r["camera_matrix"], np.asarray(r["std_intrinsics"])
    assert (sd[:4] > 0).all() and (sd[:4] < 2.0).all()
    truth = (K_LENS[0, 0], K_LENS[1, 1], K_LENS[0, 2], K_LENS[1, 2])
    got = (K[0, 0], K[1, 1], K[0, 2], K[1, 2])
    for t, g, s in zip(truth, got, sd[:4], strict=True):
        assert abs(g - t) < 3 * s, (t, g, s)
    # the k1, k2 model on the same data: the principal point moves off the truth by more
    # than its error bars (the 17 px shift in cy on real photographs)
    r2 = calibrate_from_corners(objp, imgp, (SHAPE[1], SHAPE[0]), model="k1k2")
    off = abs(r2["camera_matrix"][1, 2] - K_LENS[1, 2]) / r2["std_intrinsics"][3]
    assert off > 2
    held = dict(r["heldout_px"])
    assert set(held) == {"full", "k1k2p1p2", "k1k2"} and held["full"] < held["k1k2"]


def test_held_out_views_choose_the_simpler_model_without_tangential_terms():
    """Data from a radial-only lens: p1, p2, k3 are not resolved and left-out views are
    reprojected no worse without them, so the k1, k2 model is chosen, with the reason;
    its principal point is within 3 sigma."""
    rng = np.random.default_rng(9)
    obj = board_points(PATTERN, SQUARE)
    objp, imgp = [], []
    for rv, tv in _poses(12, rng):
        p, _ = cv2.projectPoints(obj, rv, tv, K_TRUE, D_TRUE)
        objp.append(obj)
        imgp.append(p.reshape(-1, 2) + rng.normal(0, 0.1, (obj.shape[0], 2)))
    r = calibrate_from_corners(objp, imgp, (SHAPE[1], SHAPE[0]))
    assert r["model"] == "k1k2", r["model_reason"]
    assert "not resolved" in r["model_reason"] and "held-out" in r["model_reason"]
    K, sd = r["camera_matrix"], r["std_intrinsics"]
    assert abs(K[0, 2] - K_TRUE[0, 2]) < 3 * sd[2] and abs(K[1, 2] - K_TRUE[1, 2]) < 3 * sd[3]


def test_camera_file_carries_the_uncertainty_and_the_model_choice(views, tmp_path, capsys):
    d, _ = views
    out = tmp_path / "camera.yml"
    assert main(["calibrate", "camera", str(d), "--pattern", "9x6", "--square-mm", "20",
                 "--out", str(out)]) == 0
    cap = capsys.readouterr()
    assert "cx " in cap.out and "+-" in cap.out
    errs = [float(t.split("reprojection error ")[1].split()[0])
            for t in cap.err.splitlines() if ": reprojection error" in t]
    assert len(errs) == 10 and max(errs) < 0.5  # per view, not an n x n broadcast
    cal = read_camera_file(out)
    sd = np.asarray(cal.std_intrinsics[:4])
    assert np.isfinite(sd).all() and (sd > 0).all()
    assert "held-out" in cal.model_reason
    fs = cv2.FileStorage(str(out), cv2.FILE_STORAGE_READ)
    assert fs.getNode("heldout_reprojection_errors").mat().size == 3
    fs.release()
