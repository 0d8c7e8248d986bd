"""Issue 21's imaging defects, each against synthetic ground truth."""

import math

import numpy as np
import pytest

from imaging import synthetic as S
from imaging.disk import find_disk
from imaging.extract import extract_kappa
from imaging.fit import fit_laser_line
from imaging.frames import ArrayFrames
from imaging.line import line_window

UM = 100.0
PX = UM * 1e-6
R = 114.0
SHAPE = (256, 256)


def _bent_disk(i, n):
    """Frame ``i`` of ``n`` of a flapping-like disk seen from above: its outline
    foreshortened across the bend (an ellipse of axes R, q R) and its line no parabola
    (a quartic part), as the renderer of a simulation draws it."""
    ph = 2 * math.pi * i / n
    k = 9.0 * math.sin(ph)                  # 1/m along the line
    q4 = 4.0e5 * math.cos(ph)               # 1/m^3: a W-shaped part
    b = 1.0 - 0.09 * abs(math.sin(ph))      # foreshortening of the outline
    A = R * PX

    def h(x, y):
        return 0.5 * k * y * y + q4 * y ** 4

    def inside(x, y):
        return (x / A) ** 2 + (y / (b * A)) ** 2 <= 1.0

    f, tr = S.render_frame(h, shape=SHAPE, um_per_px=UM, disk_mask=inside, laser_angle_deg=45,
                           line_peak=300.0, disk_level=18, background_level=140,
                           background_line_peak=50, background_z_m=-4e-3, blur_sigma_px=0.5,
                           noise_sigma=3.0, rng=np.random.default_rng(i))
    return f, tr, b


def _exact_line_kappa(tr, r_px, cx, cy):
    """The same robust parabola on the exact line centre over the rows the extractor fits
    (within R - margin of the centre, default margin)."""
    k, _ = line_window(1.5)
    rm = r_px - max(min(3.0 * k, k + 10.0), 0.03 * r_px)
    al, ac = tr.along_px, tr.across_px
    use = (np.abs(al - cy) <= rm) & (np.hypot(al - cy, ac - cx) <= rm)
    fit = fit_laser_line(al[use] * PX, ac[use] * PX, tan_alpha=1.0, centre_along_m=cy * PX,
                         reference_across_m=cx * PX)
    return fit.kappa_per_m


@pytest.fixture(scope="module")
def bent():
    n = 12
    out = [_bent_disk(i, n) for i in range(n)]
    return np.stack([f for f, _, _ in out]), [tr for _, tr, _ in out], [b for *_, b in out]


def test_rendered_bent_disk_centre_is_found_within_a_pixel(bent):
    """The outline of a bent disk is no circle: the circle fit (and its robust
    least-median variant) took one side's arc and the centre wandered 20 px."""
    frames, truths, _ = bent
    for f, tr in zip(frames, truths, strict=True):
        d = find_disk(f)
        assert d.ok
        cx, cy = tr.disk_centre_px
        assert math.hypot(d.cx_px - cx, d.cy_px - cy) < 1.0, (d, tr.disk_centre_px)


def test_rendered_sequence_kappa_within_its_error_bars(bent):
    """No frame of the smooth (non-parabolic) line is flagged 'kink or step', and the
    extracted curvature matches the same fit on the exact line within two reported
    standard errors in at least 90 % of the frames."""
    frames, truths, bs = bent
    df = extract_kappa(ArrayFrames(frames), um_per_px=UM, laser_angle_deg=45)
    assert df["ok"].all(), df["reason"].tolist()
    hits = []
    for (_, row), tr, b in zip(df.iterrows(), truths, bs, strict=True):
        cx, cy = tr.disk_centre_px
        k_true = _exact_line_kappa(tr, R * math.sqrt(b), cx, cy)
        hits.append(abs(row["kappa_per_m"] - k_true) <= 2 * row["kappa_err_per_m"])
    assert np.mean(hits) >= 0.9, hits


@pytest.mark.parametrize("kind", ["step", "kink"])
def test_a_real_kink_or_step_on_a_bent_disk_is_still_flagged(kind):
    A = R * PX

    def h(x, y):
        if kind == "step":
            return 2e-4 + 1.2e-3 * (y > 2e-3)
        return 2e-4 + 0.35 * np.abs(y - 1e-3)

    f, _ = S.render_frame(h, shape=SHAPE, um_per_px=UM,
                          disk_mask=lambda x, y: (x / A) ** 2 + (y / (0.92 * A)) ** 2 <= 1,
                          noise_sigma=1.0, rng=np.random.default_rng(0))
    df = extract_kappa(ArrayFrames(f[None]), um_per_px=UM, laser_angle_deg=45,
                       orientation="vertical")
    assert not df["ok"].iloc[0] and df["reason"].iloc[0].startswith("kink or step")


# ------------------------------------------------------------------ saturated colour core
def _red_line_frames(n=3, kappa_px=2e-3, sigma=2.0, shape=(240, 200)):
    """A red laser line (a parabola, across = x0 + kappa s^2 / 2) on a grey target whose
    core clips in red while green and blue go on rising: BGR ~ (253, 230, 255)."""
    H, W = shape
    y = np.arange(H, dtype=float)[:, None]
    x = np.arange(W, dtype=float)[None, :]
    out = []
    for i in range(n):
        x0 = 95.0 + 3.3 * i
        s = y - (H - 1) / 2
        xc = x0 + 0.5 * kappa_px * s * s
        slope = kappa_px * s
        d = (x - xc) / np.sqrt(1 + slope * slope)
        g = np.exp(-0.5 * (d / sigma) ** 2)
        bgr = np.stack([120 + 133 * g, 120 + 110 * g, 130 + 300 * g], -1)
        out.append(np.clip(np.rint(bgr), 0, 255).astype(np.uint8))
    return np.stack(out)


def test_saturated_red_excess_core_is_measured_right_or_flagged():
    """The red-excess of a core that clips in red has a hole in its middle: points jumped
    between the two edges and a frame was ok with a kappa 9x too large. Now the clipped
    core is a flat-topped line: every frame is ok and right, or flagged."""
    stack = _red_line_frames()
    core = stack[0, 120, 95]
    assert core[2] == 255 and 225 <= core[1] <= 235 and core[0] >= 250
    src = ArrayFrames(stack, channel="red-excess")
    assert src.clipped_core > 0.2  # the source knows the core clips
    df = extract_kappa(src, um_per_px=UM, laser_angle_deg=45, no_disk=True,
                       orientation="vertical")
    for _, r in df.iterrows():
        if r["ok"]:
            err = abs(r["kappa_per_px"] - 2e-3)
            assert err <= max(3 * r["kappa_err_per_m"] * PX, 5e-5), r.to_dict()
    assert df["ok"].any()
    # the grey image has no hole: across the core the excess stays at its edges' level
    g = src[0].astype(int)
    row = g[120, 80:111]
    assert row[12:19].min() >= 0.8 * row.max(), row.tolist()


def test_extract_warns_once_about_a_clipped_excess_core(tmp_path, capsys):
    import cv2

    from sheetlab.cli import main
    d = tmp_path / "red"
    d.mkdir()
    for i, f in enumerate(_red_line_frames()):
        cv2.imwrite(str(d / f"f{i}.png"), f)
    assert main(["extract", str(d), "--no-disk", "--channel", "red-excess",
                 "--orientation", "vertical", "--out", str(tmp_path / "k.csv"),
                 "--um-per-px", "100", "--laser-angle", "45"]) == 0
    err = capsys.readouterr().err
    assert err.count("clips in the red channel") == 1


# ------------------------------------------------------------------ advice checked
def test_line_sigma_advice_is_given_only_when_it_works():
    """"pass --line-sigma 9.0" once turned an ok frame into 'broken line': the advice is
    now re-measured first, and dropped when the frames it names do not measure ok."""
    import pandas as pd

    from sheetlab.commands._footage import width_warning
    df = pd.DataFrame({"frame": [0, 1, 2, 3], "ok": [True, False, False, True],
                       "line_sigma_est_px": [9.0, 9.1, 8.9, 9.0]})
    asked = []

    def works(sigma, sample):
        asked.append((sigma, sample))
        return True

    w = width_warning(df, 1.5, works)
    assert w.endswith("pass --line-sigma 9") and asked == [(9.0, [1, 2, 0])]
    w = width_warning(df, 1.5, lambda sigma, sample: False)
    assert "pass --line-sigma" not in w and "does not make the frames measure ok" in w
    assert "pass --line-sigma" not in width_warning(df, 1.5)


def test_advice_that_would_break_a_small_disk_is_not_given(tmp_path, capsys):
    """A blurred line on a small disk: a wider --line-sigma widens the rim margin until
    the disk is too small, so the command does not advise it."""
    import cv2

    from sheetlab.cli import main
    for i in range(2):
        f, _ = S.render_frame(S.c_shape(20.0), shape=(128, 128), um_per_px=UM,
                              disk_radius_px=40, blur_sigma_px=4.0, noise_sigma=1.0,
                              rng=np.random.default_rng(i))
        cv2.imwrite(str(tmp_path / f"f{i}.png"), f)
    assert main(["extract", str(tmp_path), "--um-per-px", "100", "--laser-angle", "45",
                 "--out", str(tmp_path / "k.csv"), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "wider than --line-sigma" in err and "pass --line-sigma" not in err


# ------------------------------------------------------------------ alike frames, sigma
def test_noisy_alike_frames_get_the_same_flags_and_a_line_sigma():
    """Frames of one scene that differ only by their noise (a dim, noisy webcam-like line):
    the same verdict for all, and on every ok row a line sigma within 25 % of the truth,
    also where single rows are too noisy for it (the mean profile along the line)."""
    from imaging.line import estimate_line_sigma
    frames = [S.render_frame(S.c_shape(15.0), shape=(200, 200), um_per_px=UM,
                             disk_radius_px=85, line_peak=40, line_sigma_px=2.0,
                             noise_sigma=15.0, rng=np.random.default_rng(i))[0]
              for i in range(6)]
    df = extract_kappa(ArrayFrames(np.stack(frames)), um_per_px=UM, laser_angle_deg=45)
    assert df["ok"].all() or (~df["ok"]).all(), df[["ok", "reason"]]
    assert df.loc[df["ok"], "line_sigma_est_px"].notna().all()
    est = df["line_sigma_est_px"].dropna()
    assert len(est) == len(df) and np.all(np.abs(est - 2.0) < 0.5), est.tolist()
    # frame 0: single rows give no estimate; the row still has one
    rows = np.arange(40, 160)
    lo, hi = np.full(rows.size, 40), np.full(rows.size, 160)
    assert math.isnan(estimate_line_sigma(frames[0], rows, lo, hi))


# ------------------------------------------------------------------ numba cache, CLI
def test_numba_caches_outside_the_package_folders(tmp_path, monkeypatch):
    """A fresh cache folder: extract compiles (and says so on stderr, once), the compiled
    code lands under $XDG_CACHE_HOME/sheetlab/numba and nothing new under the package
    folders (an install's caches once shadowed a later editable install)."""
    import os
    import subprocess
    import sys
    import time
    from pathlib import Path

    import cv2

    import imaging
    import sim
    f, _ = S.render_frame(S.c_shape(20.0), shape=(128, 128), um_per_px=UM, disk_radius_px=50)
    d = tmp_path / "frames"
    d.mkdir()
    cv2.imwrite(str(d / "f.png"), f)
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["XDG_CACHE_HOME"] = str(tmp_path / "cache")
    env["PYTHONPATH"] = str(Path(imaging.__file__).parents[1])
    t0 = time.time() - 1.0
    argv = [sys.executable, "-m", "sheetlab", "extract", str(d), "--um-per-px", "100",
            "--laser-angle", "45", "--out", str(tmp_path / "k.csv")]
    r = subprocess.run(argv, env=env, capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stderr.count("compiling the numba kernels") == 1
    root = tmp_path / "cache" / "sheetlab" / "numba"
    assert any(p.name.startswith("line.") and p.suffix == ".nbi" for p in root.rglob("*"))
    for pkg in (imaging, sim):
        new = [p for p in Path(pkg.__file__).parent.rglob("*.nb[ic]")
               if p.stat().st_mtime >= t0]
        assert new == [], new
    # once: the cache is warm now, so the next run does not say it compiles
    import numba

    import imaging._numba_cache as nc
    from imaging import _rim_kernels, fit, line
    monkeypatch.setenv("XDG_CACHE_HOME", env["XDG_CACHE_HOME"])
    monkeypatch.setattr(numba.config, "CACHE_DIR", "")
    assert nc.cache_is_warm([m.__file__ for m in (line, fit, _rim_kernels)])


def test_sim_kernels_use_the_same_kind_of_locator(tmp_path, monkeypatch):
    """sim holds its own copy of the cache module (no import of imaging): its kernels'
    cache folder is under the user cache root too."""
    from pathlib import Path

    import sim._hydro_kernels as hk
    import sim._numba_cache as snc
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    import numba
    monkeypatch.setattr(numba.config, "CACHE_DIR", "")
    folder = Path(snc.cache_folder(hk.__file__))
    assert tmp_path in folder.parents
    disp = hk.stokeslet_serial
    assert isinstance(disp._cache, snc._Cache)
    assert "imaging" not in snc.__dict__


def _line_folder(tmp_path):
    import cv2
    K = np.array([[500.0, 0.0, 160.0], [0.0, 500.0, 120.0], [0.0, 0.0, 1.0]])
    img = S.render_line_through_lens(K, np.zeros(5), shape=(240, 320), point_px=(160.0, 120.0),
                                     noise_sigma=1.0, rng=np.random.default_rng(1))
    d = tmp_path / "line"
    d.mkdir()
    cv2.imwrite(str(d / "line.png"), img)
    return d


def test_no_disk_needs_no_scales_and_reports_kappa_per_px(tmp_path, capsys):
    import pandas as pd

    from sheetlab.cli import main
    d = _line_folder(tmp_path)
    out = tmp_path / "k.csv"
    assert main(["extract", str(d), "--no-disk", "--out", str(out), "--quiet"]) == 0
    t = pd.read_csv(out)
    assert t["ok"].all() and abs(t["kappa_per_px"].iloc[0]) < 1e-4  # a straight line
    assert t["kappa_per_m"].isna().all() and t["height_m"].isna().all()
    capsys.readouterr()
    # a disk measurement still needs them, in one line
    assert main(["extract", str(d), "--out", str(tmp_path / "j.csv")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--um-per-px is required" in err[0]
    assert main(["extract", str(d), "--um-per-px", "50", "--out", str(tmp_path / "j.csv")]) == 2
    assert "--laser-angle" in capsys.readouterr().err


def test_overlay_folder_is_created_and_inspect_draws_axes_off_the_frame(tmp_path, capsys):
    import cv2

    from sheetlab.cli import main
    d = _line_folder(tmp_path)
    ov = tmp_path / "new" / "overlays"
    assert main(["extract", str(d), "--no-disk", "--out", str(tmp_path / "k.csv"), "--quiet",
                 "--overlay", str(ov), "--overlay-every", "1"]) == 0
    assert (ov / "frame_000000.png").exists()
    png = tmp_path / "i.png"
    assert main(["inspect", str(d), "--no-disk", "--frame", "0", "--out", str(png),
                 "--quiet"]) == 0
    img = cv2.imread(str(png))
    H, W = 240, 320
    top, left = img.shape[0] - H, img.shape[1] - W
    assert top >= 25 and left > 0  # a band above the frame carries the text and the ticks
    raw = cv2.imread(str(d / "line.png"), cv2.IMREAD_GRAYSCALE)
    # the frame's top rows are not covered: the grey levels there are the frame's
    got = img[top:top + 25, left + 10:left + 140, 1].astype(int)
    assert np.abs(got - raw[:25, 10:140]).max() <= 1
    # tick labels: something white on the left margin and in the band
    assert (img[top:, :left] > 200).any() and (img[:top] > 200).any()
