"""Issue 21's imaging fixes, before and after, on synthetic ground truth.

Prints three tables (the figures of docs/validation.md, "Issue 21: imaging fixes"):

1. per-view reprojection errors of a camera calibration from corners projected by a
   known camera (cv2.projectPoints, 0.15 px noise), with the corner layout of OpenCV 4
   ((n, 1, 2)) and 5 ((n, 2)): the old subtraction against the new one;
2. the principal point of the k1, k2 model and of the default model against the truth,
   with the reported standard deviations;
3. a red laser line whose core clips in red (BGR ~ 253, 230, 255) measured with
   ``red-excess``: the old channel (a hole in the core) against the new one.

Run: ``python benchmarks/validate_imaging_issue21.py`` (a few seconds).
"""

from __future__ import annotations

import numpy as np

from imaging._cv import cv2, project_points
from imaging.calibration import board_points, calibrate_from_corners
from imaging.extract import extract_kappa
from imaging.frames import ArrayFrames, to_grey

K = np.array([[800.0, 0.0, 331.0], [0.0, 790.0, 228.0], [0.0, 0.0, 1.0]])
D = np.array([-0.21, 0.12, 1.5e-3, -1.0e-3, -0.05])
SIZE = (640, 480)


def views(n=16, noise=0.15, seed=5):
    rng = np.random.default_rng(seed)
    obj = board_points((9, 6), 20.0)
    objp, imgp = [], []
    while len(objp) < n:
        rv = rng.uniform([-0.6, -0.6, -0.5], [0.6, 0.6, 0.5])
        tv = rng.uniform([-170, -120, 280], [10, 0, 420])
        p = project_points(obj, rv, tv, K, D)
        if p.min() > 5 and p[:, 0].max() < SIZE[0] - 5 and p[:, 1].max() < SIZE[1] - 5:
            objp.append(obj)
            imgp.append(p + rng.normal(0, noise, p.shape))
    return objp, imgp


def table_corner_layout():
    objp, imgp = views()
    r = calibrate_from_corners(objp, imgp, SIZE, model="full")
    _, _, _, rv, tv = cv2.calibrateCamera([o.reshape(-1, 1, 3).astype(np.float32) for o in objp],
                                          [p.reshape(-1, 1, 2).astype(np.float32) for p in imgp],
                                          SIZE, None, None)
    old = []
    for o, p, a, b in zip(objp, imgp, rv, tv, strict=True):
        proj, _ = cv2.projectPoints(o, a, b, r["camera_matrix"], r["dist_coeffs"])
        old.append(float(np.sqrt(np.mean(np.sum((proj - p.reshape(-1, 2)) ** 2, axis=-1)))))
    print("1. per-view reprojection error, px (16 views, 0.15 px noise)")
    print(f"   old, corners (n, 2) against projections (n, 1, 2): "
          f"{min(old):.1f} .. {max(old):.1f}")
    e = r["per_view_errors_px"]
    print(f"   new, one (n, 2) layout:                             {min(e):.3f} .. {max(e):.3f}"
          f" (overall RMS {r['rms_px']:.3f})")


def table_principal_point():
    objp, imgp = views()
    print("2. principal point (truth cx 331.0, cy 228.0 px), +- reported standard deviation")
    for model in ("k1k2", "auto"):
        r = calibrate_from_corners(objp, imgp, SIZE, model=model)
        Kf, sd = r["camera_matrix"], r["std_intrinsics"]
        print(f"   {model:5s} -> {r['model']:9s} cx {Kf[0, 2]:7.2f} +- {sd[2]:.2f}, "
              f"cy {Kf[1, 2]:7.2f} +- {sd[3]:.2f}")


def _old_red_excess(img):
    ex = img[:, :, 2].astype(np.float32) - 0.5 * (img[:, :, 0].astype(np.float32)
                                                  + img[:, :, 1].astype(np.float32))
    np.maximum(ex, 0, out=ex)
    ex[np.all(img >= 255, axis=2)] = 255
    return np.rint(ex).astype(np.uint8)


def table_saturated_core():
    H, W = 240, 200
    y = np.arange(H, dtype=float)[:, None]
    x = np.arange(W, dtype=float)[None, :]
    kpx = 2e-3
    stack = []
    for i in range(8):
        s = y - (H - 1) / 2
        d = (x - (95.0 + 3.3 * i + 0.5 * kpx * s * s)) / np.sqrt(1 + (kpx * s) ** 2)
        g = np.exp(-0.5 * (d / 2.0) ** 2)
        stack.append(np.clip(np.rint(np.stack([120 + 133 * g, 120 + 110 * g, 130 + 300 * g],
                                              -1)), 0, 255).astype(np.uint8))
    stack = np.stack(stack)
    print(f"3. red line clipped in red (core BGR {tuple(int(v) for v in stack[0, 120, 95])}), "
          f"true kappa {kpx:g} 1/px, 8 frames")
    for name, grey in (("old red-excess", np.stack([_old_red_excess(f) for f in stack])),
                       ("new red-excess", np.stack([to_grey(f, "red-excess") for f in stack]))):
        df = extract_kappa(ArrayFrames(grey), um_per_px=None, no_disk=True,
                           orientation="vertical")
        ok = df["ok"].to_numpy(bool)
        k = df.loc[ok, "kappa_per_px"]
        wrong = int((np.abs(k - kpx) > 0.1 * kpx).sum())
        print(f"   {name}: {ok.sum()} ok, {wrong} of them off by > 10 %; kappa "
              f"{k.min() if ok.any() else np.nan:.4g} .. {k.max() if ok.any() else np.nan:.4g}")


if __name__ == "__main__":
    table_corner_layout()
    table_principal_point()
    table_saturated_core()
