"""Accuracy figures of the real-footage features (issue 8), against synthetic ground truth.

Bit depth (10/12/14-bit frames in uint16 vs 8-bit), camera calibration from
checkerboard views rendered through a known lens, a straight line seen through
that lens with and without undistortion, laser-sheet calibration from a flat
target at known heights, and real-looking scenes. The same set-ups as
tests/test_imaging_real.py and tests/test_imaging_calibration.py, with the
figures printed.

Writes the "## Imaging on real footage" section of docs/validation.md.

Run: ``python benchmarks/validate_imaging_footage.py`` (about half a minute).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import cv2
import numpy as np
from _docs import replace_section

from imaging import synthetic as S
from imaging.calibration import board_points, calibrate_camera
from imaging.extract import ExtractOptions, measure_frame
from imaging.geometry import Geometry, calibrate_laser
from imaging.roi import Roi

ROOT = Path(__file__).resolve().parents[1]
A = 11.4e-3
UM = 100.0
GEO = Geometry.from_degrees(UM, 45.0)
K_TRUE = np.array([[620.0, 0.0, 322.5], [0.0, 615.0, 236.8], [0.0, 0.0, 1.0]])
D_TRUE = np.array([-0.28, 0.09, 0.0, 0.0, 0.0])
SHAPE = (480, 640)


def _small(ak, rng, **kw):
    args = {"shape": (256, 256), "um_per_px": UM, "disk_radius_px": 114, "noise_sigma": 3, "rng": rng}
    args.update(kw)
    return S.render_frame(S.c_shape(ak / A), **args)


def bit_depth_rows():
    rows = []
    for bits in (8, 10, 12, 14):
        rng = np.random.default_rng(bits)
        worst = 0.0
        for ak in (0.0, 0.5, 1.0, -1.5):
            f, tr = _small(ak, rng, bit_depth=bits)
            m = measure_frame(f, ExtractOptions(GEO))
            assert m.ok, m.reason
            worst = max(worst, abs(m.fit.kappa_per_m - tr.kappa_per_m) * A)
        f, tr = _small(0.8, rng, bit_depth=bits, line_peak=600, noise_sigma=1)
        m = measure_frame(f, ExtractOptions(GEO, method="gaussian"))
        rows.append((bits, worst, m.bit_depth, abs(m.fit.kappa_per_m - tr.kappa_per_m) * A))
    return rows


def camera_figures():
    rng = np.random.default_rng(8)
    big = board_points((11, 8), 20.0) - [20.0, 20.0, 0]
    views = []
    while len(views) < 10:
        rv = np.array([rng.uniform(-0.55, 0.55), rng.uniform(-0.55, 0.55), rng.uniform(-0.4, 0.4)])
        tv = np.array([rng.uniform(-150, 40), rng.uniform(-110, 20), rng.uniform(240, 380)])
        p, _ = cv2.projectPoints(big, rv, tv, K_TRUE, D_TRUE)
        p = p.reshape(-1, 2)
        if p[:, 0].min() > 5 and p[:, 1].min() > 5 and p[:, 0].max() < 635 and p[:, 1].max() < 475:
            views.append(S.render_checkerboard((9, 6), 20.0, K_TRUE, D_TRUE, rv, tv, shape=SHAPE,
                                               supersample=2, noise_sigma=2.0, rng=rng))
    cal = calibrate_camera(views, (9, 6), 20.0)
    K, D = cal.camera_matrix, cal.dist_coeffs
    x0, y0, x1, y1 = cal.covered_px
    gx, gy = np.meshgrid(np.linspace(x0, x1, 40), np.linspace(y0, y1, 30))
    p = np.stack([gx.ravel(), gy.ravel()], 1).reshape(-1, 1, 2)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-12)
    st = cv2.undistortPoints(p, K_TRUE, D_TRUE, P=K_TRUE, criteria=crit) - p
    se = cv2.undistortPoints(p, K, D, P=K, criteria=crit) - p
    und_err = float(np.linalg.norm(se - st, axis=-1).max())
    img = S.render_line_through_lens(K_TRUE, D_TRUE, shape=SHAPE, point_px=(520.0, 240.0),
                                     direction=(0.05, 1.0), noise_sigma=1.0,
                                     rng=np.random.default_rng(2))
    sag = {}
    for name, kd in (("with", (K, D)), ("without", (None, None))):
        g = Geometry(50.0, 1.0, 1, kd[0], kd[1])
        m = measure_frame(img, ExtractOptions(g, no_disk=True, roi=Roi(440, 40, 160, 400)))
        assert m.ok, m.reason
        sag[name] = abs(m.kappa_per_px) * 400 ** 2 / 8
    return {"fx": K[0, 0] / K_TRUE[0, 0] - 1, "fy": K[1, 1] / K_TRUE[1, 1] - 1,
                "cx": K[0, 2] - K_TRUE[0, 2], "cy": K[1, 2] - K_TRUE[1, 2], "k1": D[0], "k2": D[1],
                "rms": cal.rms_px, "und": und_err, "shift": float(np.abs(st).max()), "sag": sag,
                "n": len(cal.used)}


def laser_figures():
    ta = math.tan(math.radians(38.0))
    heights = [0.0, 0.5, 1.0, 1.5, 2.0, 2.5]
    rng = np.random.default_rng(0)
    frames = [S.render_frame(S.flat(h * 1e-3), shape=(200, 300), um_per_px=25.0,
                             disk_mask=lambda x, y: np.ones(np.shape(x)), laser_angle_deg=38.0,
                             line_offset_m=-3e-3, line_peak=150, disk_level=60, noise_sigma=2.0,
                             rng=rng, background_line_peak=0)[0] for h in heights]
    cal = calibrate_laser(frames, heights, um_per_px=25.0)
    return {"rel": cal.tan_alpha / ta - 1, "err": cal.tan_alpha_err / ta, "rms": cal.rms_px}


def scene_rows():
    rows = []
    for scene, kw in (("bright background (235), grey disk (70)",
                       {"background_level": 235, "disk_level": 70, "background_line_peak": 20}),
                      ("uneven light (gradient 0.35, -0.25 per radius)",
                       {"gradient": (0.35, -0.25)}),
                      ("noise sigma 12 grey levels", {"noise_sigma": 12}),
                      ("JPEG quality 75", {})):
        worst = 0.0
        for i, ak in enumerate((0.0, 1.0, -1.0)):
            f, tr = _small(ak, np.random.default_rng(i), **kw)
            if scene.startswith("JPEG"):
                _, buf = cv2.imencode(".jpg", f, [cv2.IMWRITE_JPEG_QUALITY, 75])
                f = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
            m = measure_frame(f, ExtractOptions(GEO))
            assert m.ok, (scene, m.reason)
            worst = max(worst, abs(m.fit.kappa_per_m - tr.kappa_per_m) * A)
        rows.append((scene, worst))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-docs", action="store_true")
    args = ap.parse_args(argv)
    bd = bit_depth_rows()
    cam = camera_figures()
    las = laser_figures()
    sc = scene_rows()
    bd_tab = "\n".join(f"| {b} | {w:.1e} | {d} | {g:.1e} |" for b, w, d, g in bd)
    sc_tab = "\n".join(f"| {s} | {w:.1e} |" for s, w in sc)
    text = f"""Produced by `python benchmarks/validate_imaging_footage.py` (the set-ups of
`tests/test_imaging_real.py` and `tests/test_imaging_calibration.py`, figures printed);
budget for a·κ: max(2 %, 0.01). 256 × 256 frames, 100 µm/px, disk radius 114 px.

**Bit depth.** Frames of a 10-, 12- or 14-bit camera in 16-bit containers: the depth
is found from the data (the largest value over 8 frames spread over the range, rounded
up to 8/10/12/14/16) or given (`--bit-depth`); every grey-level threshold (disk
contrast, line contrast) is given in 8-bit levels and scaled by (2^b − 1)/255, and the
saturation level is 2^b − 1. Read with 65535 as full scale, the same 10- and 12-bit
frames are all flagged `no disk: contrast … below 20` (tested).

| bits | worst \\|Δ(a·κ)\\| (a·κ ∈ 0, 0.5, 1, −1.5) | depth found | clipped line (peak 600/255 of full scale), Gaussian fit: \\|Δ(a·κ)\\| |
|---|---|---|---|
{bd_tab}

**Camera calibration** (`sheetlab calibrate camera`): 10 checkerboard views (9 × 6
inner corners, 20 mm squares) rendered through fx = 620, fy = 615, cx = 322.5,
cy = 236.8 px, k1 = −0.28, k2 = 0.09 (640 × 480, 2 × 2 supersampling, noise σ = 2;
`imaging.synthetic.render_checkerboard` inverse-maps every sub-pixel through the lens
onto the board). Recovered: fx {cam['fx']:+.2%}, fy {cam['fy']:+.2%}, cx {cam['cx']:+.2f} px,
cy {cam['cy']:+.2f} px, k1 = {cam['k1']:.4f}, k2 = {cam['k2']:.4f}; RMS reprojection error
{cam['rms']:.3f} px over {cam['n']} views. The undistortion (ideal minus observed position)
over the area the boards covered differs from the true one by at most {cam['und']:.3f} px,
where the lens itself moves points by up to {cam['shift']:.0f} px. Model: k1, k2 only
(`CALIB_FIX_K3 | CALIB_ZERO_TANGENT_DIST`; `--model full` frees p1, p2, k3), because a k3
fitted to boards in the middle of the frame grows like r⁶ outside it.

**A straight line through that lens** (`render_line_through_lens`, a line 200 px
right of the centre, 400 px long, measured with `--no-disk --roi`): sagitta
{cam['sag']['with']:.3f} px with `--camera`, {cam['sag']['without']:.2f} px without (the lens
bows it).

**Laser calibration** (`sheetlab calibrate laser`): six frames of a flat target at
0 … 2.5 mm, sheet at 38°, 25 µm/px, noise σ = 2: tan α off by {las['rel']:+.3%}
(standard error {las['err']:.3%}), residual RMS {las['rms']:.3f} px.

**Real-looking scenes** (disk detected automatically, C-shapes a·κ ∈ 0, 1, −1):

| scene | worst \\|Δ(a·κ)\\| |
|---|---|
{sc_tab}

Under the uneven light (one corner five times brighter than the opposite one) Otsu's
global threshold alone puts the disk centre more than 3 px off (13 px here, a·κ then off
by ~1e-2 through the slope at the wrong centre); the rim refinement
(`imaging.disk.refine_rim`: steepest rise along 72 radial rays, robust circle fit) puts
it within 0.3 px (tested), and costs about 0.2 ms a 1 MP frame.

**Bad frames.** A folder with a truncated and an empty image among good frames gives a
row per file; those two are `ok = False` with `unreadable frame: …` / `empty file: …`,
the others are measured (also with `--jobs 2`); frames of different sizes are an
error; a run fails only when no frame can be read. Every flagged row has NaN κ, error,
`kappa_per_px`, height and fit RMS. Reasons tell apart `too few line points`, `broken
line: gap …`, `kink or step: …` (a run of ≥ 15 % of the points off the parabola, or a
poor fit whose residual signs fail a runs test at z < −4), `poor fit: noisy line`, and
`saturated line …` (most searched rows at full scale)."""
    print(text)
    if not args.no_docs:
        replace_section(ROOT / "docs" / "validation.md", "## Imaging on real footage", text,
                        header="# Validation\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
