"""extract / inspect on real-footage options (issue 8): one-line errors with exit code 2,
overlays, inspect's one-frame report."""

import cv2
import numpy as np
import pandas as pd
import pytest

from imaging import synthetic as S
from sheetlab.cli import main

A = 11.4e-3


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    d = tmp_path_factory.mktemp("frames")
    rng = np.random.default_rng(4)
    for i, ak in enumerate([0.2, 0.5, 0.8, 1.1]):
        f, _ = S.render_frame(S.c_shape(ak / A), shape=(256, 256), um_per_px=100,
                              disk_radius_px=114, noise_sigma=3, rng=rng)
        cv2.imwrite(str(d / f"f{i}.png"), f)
    f[:] = 0  # a black frame: flagged
    cv2.imwrite(str(d / "f4.png"), f)
    return d


BASE = ["--um-per-px", "100", "--laser-angle", "45", "--no-progress"]


def _err(capsys, argv):
    rc = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    return rc, err


@pytest.mark.parametrize("extra, msg", [
    (["--roi", "10,10,50"], "--roi takes 4"),
    (["--roi", "a,b,c,d"], "--roi takes 4"),
    (["--roi", "10,10,0,5"], "w, h >= 1"),
    (["--roi", "200,200,100,100"], "not inside"),
    (["--disk", "1,2"], "--disk takes 3"),
    (["--disk", "100,100,-3"], "0 < r"),
    (["--disk", "400,100,30"], "outside"),
    (["--disk", "100,100,30", "--no-disk"], "not allowed with"),
    (["--camera", "missing.yml"], "no such camera file"),
    (["--channel", "red"], "grey frames"),
    (["--channel", "red-excess"], "grey frames"),
    (["--laser", "missing.json"], "not allowed with"),
    (["--bit-depth", "11"], "invalid choice"),
])
def test_bad_options_are_one_line_exit_2(folder, tmp_path, capsys, extra, msg):
    out = tmp_path / "k.csv"
    rc, err = _err(capsys, ["extract", str(folder), *BASE, "--out", str(out), *extra])
    assert rc == 2 and len(err) == 1 and msg in err[0], err
    assert not out.exists()


def test_malformed_camera_and_laser_files(folder, tmp_path, capsys):
    bad = tmp_path / "bad.yml"
    bad.write_text("%YAML:1.0\n---\nimage_width: 640\n")
    rc, err = _err(capsys, ["extract", str(folder), *BASE, "--out", str(tmp_path / "k.csv"),
                            "--camera", str(bad)])
    assert rc == 2 and len(err) == 1 and "camera_matrix" in err[0]
    junk = tmp_path / "junk.yml"
    junk.write_bytes(b"\x00\x01 not yaml {{{")
    rc, err = _err(capsys, ["extract", str(folder), *BASE, "--out", str(tmp_path / "k.csv"),
                            "--camera", str(junk)])
    assert rc == 2 and len(err) == 1 and "camera file" in err[0]
    wrong = tmp_path / "wrong.yml"
    fs = cv2.FileStorage(str(wrong), cv2.FILE_STORAGE_WRITE)
    fs.write("camera_matrix", np.eye(3) * 500)
    fs.write("distortion_coefficients", np.zeros((1, 5)))
    fs.write("image_width", 640)
    fs.write("image_height", 480)
    fs.release()
    rc, err = _err(capsys, ["extract", str(folder), *BASE, "--out", str(tmp_path / "k.csv"),
                            "--camera", str(wrong)])
    assert rc == 2 and len(err) == 1 and "640x480" in err[0] and "256x256" in err[0]
    rc, err = _err(capsys, ["extract", str(folder), "--um-per-px", "100", "--laser",
                            str(tmp_path / "none.json"), "--out", str(tmp_path / "k.csv")])
    assert rc == 2 and len(err) == 1 and "no such laser" in err[0]
    lj = tmp_path / "l.json"
    lj.write_text('{"tan_alpha": "x"}')
    rc, err = _err(capsys, ["extract", str(folder), "--um-per-px", "100", "--laser", str(lj),
                            "--out", str(tmp_path / "k.csv")])
    assert rc == 2 and len(err) == 1 and "tan_alpha" in err[0]


def test_overlays_every_nth_and_every_flagged(folder, tmp_path, capsys):
    ov = tmp_path / "ov"
    ov.mkdir()
    out = tmp_path / "k.csv"
    assert main(["extract", str(folder), *BASE, "--out", str(out), "--overlay", str(ov),
                 "--overlay-every", "3"]) == 0
    err = capsys.readouterr().out  # the summary line
    assert "try --roi" in err  # the flagged black frame: the CLI names the options
    df = pd.read_csv(out)
    assert "kappa_per_px" in df and (df["bit_depth"] == 8).all()
    names = sorted(p.name for p in ov.iterdir())
    assert names == ["frame_000000.png", "frame_000003.png", "frame_000004.png"]
    img = cv2.imread(str(ov / "frame_000000.png"))
    assert img.shape == (256, 256, 3)
    # the fitted parabola (magenta) and the disk (blue) are drawn
    mag = (img[..., 0] > 200) & (img[..., 1] < 80) & (img[..., 2] > 200)
    assert mag.sum() > 50


def test_inspect_prints_one_frame(folder, tmp_path, capsys):
    out = tmp_path / "i.png"
    rc = main(["inspect", str(folder), "--frame", "2", "--um-per-px", "100", "--laser-angle",
               "45", "--out", str(out)])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    line = cap.out.strip().splitlines()
    assert len(line) == 1 and line[0].startswith("sheetlab inspect: frame 2: kappa")
    assert out.exists()
    rc = main(["inspect", str(folder), "--frame", "4", "--um-per-px", "100", "--laser-angle",
               "45", "--out", str(tmp_path / "j.png")])
    cap = capsys.readouterr()
    assert rc == 0 and "flagged: no disk" in cap.out and "--no-disk" in cap.out
    rc = main(["inspect", str(folder), "--frame", "9", "--um-per-px", "100", "--laser-angle",
               "45", "--out", str(tmp_path / "k.png")])
    assert rc == 2 and "past the last frame" in capsys.readouterr().err


@pytest.mark.parametrize("argv, msg", [
    (["camera", "{d}", "--pattern", "9by6", "--square-mm", "20", "--out", "{o}.yml"],
     "COLSxROWS"),
    (["camera", "{d}", "--pattern", "9x6", "--square-mm", "-1", "--out", "{o}.yml"],
     "must be in"),
    (["camera", "{d}", "--pattern", "9x6", "--square-mm", "20", "--out", "{o}.txt"],
     ".yml"),
    (["camera", "{d}", "--pattern", "9x6", "--square-mm", "20", "--out", "{o}.yml"],
     "only 0 of 5 views"),
    (["laser", "{d}", "--heights-mm", "0,1", "--um-per-px", "25", "--out", "{o}.json"],
     "5 frames but 2 heights"),
    (["laser", "{d}", "--heights-mm", "1", "--um-per-px", "25", "--out", "{o}.json"],
     "at least two"),
    (["laser", "{d}", "--heights-mm", "0,1,2,3,4", "--um-per-px", "25", "--out", "{o}.json",
      "--roi", "0,0,9999,10"], "not inside"),
])
def test_calibrate_bad_input_is_one_line_exit_2(folder, tmp_path, capsys, argv, msg):
    argv = [a.format(d=folder, o=tmp_path / "cal") for a in argv]
    rc, err = _err(capsys, ["calibrate", *argv])
    assert rc == 2 and len(err) == 1 and msg in err[0], err
    assert not any(tmp_path.iterdir())
