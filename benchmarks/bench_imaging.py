"""Imaging benchmark: frames/s and kappa error vs noise, line width and method at 1024 x 1024.

Synthetic frames at the experiment's resolution (25 um/px, disk radius
a = 11.4 mm = 456 px, sheet at 45 deg), C-shapes with a kappa drawn uniformly
in [-1.5, 1.5]/a, illumination gradient, blur 0.6 px and a laser line on the
background. For each setting the table gives the RMS and worst error of
``a kappa`` over the frames, and the extraction-plus-fit speed in one process
with one thread (OpenCV and numba single-threaded: per core). Also: decoding
speed of a 1 MP MJPG video (OpenCV), for reference.

Writes the table into the "## Imaging: speed and accuracy" section of
docs/performance.md (replacing only that section) and the chart
docs/imaging_speed_accuracy.png.

Run: ``python benchmarks/bench_imaging.py`` (about 1-2 minutes on 2 cores).
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import cv2
import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from _docs import replace_section

from imaging import synthetic as S
from imaging.extract import ExtractOptions, measure_frame
from imaging.geometry import Geometry

ROOT = Path(__file__).resolve().parents[1]
A = 11.4e-3
UM = 25.0
R_PX = A / (UM * 1e-6)
METHODS = ("centroid", "gaussian", "steger")
SECTION = "## Imaging: speed and accuracy"


def render_set(n, *, noise, line_sigma, peak=260.0, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for ak in rng.uniform(-1.5, 1.5, n):
        f, tr = S.render_frame(S.c_shape(ak / A, z0_m=rng.uniform(-5e-4, 5e-4)), shape=(1024, 1024),
                               um_per_px=UM, disk_radius_px=R_PX, line_sigma_px=line_sigma,
                               line_peak=peak, noise_sigma=noise, rng=rng, gradient=(0.1, -0.05),
                               blur_sigma_px=0.6, background_line_peak=60.0,
                               line_offset_m=rng.uniform(-2e-3, 2e-3),
                               disk_centre_px=(511.5 + rng.uniform(-20, 20), 511.5 + rng.uniform(-20, 20)))
        out.append((f, tr))
    return out


def evaluate(frames, method, line_sigma, *, orientation="vertical", time_it=False):
    opts = ExtractOptions(Geometry.from_degrees(UM, 45.0), method=method, line_sigma_px=line_sigma,
                          orientation=orientation)
    err, cerr, n_bad = [], [], 0
    for f, tr in frames:
        m = measure_frame(f, opts)
        if not m.ok:
            n_bad += 1
            continue
        err.append(A * (m.fit.kappa_per_m - tr.kappa_per_m))
        cerr.append(m.across_px - np.interp(m.along_px, tr.along_px, tr.across_px))
    err = np.asarray(err)
    cerr = np.concatenate(cerr) if cerr else np.empty(0)
    inl = np.abs(cerr) < 1.0  # points off by > 1 px are outliers (the robust fit drops them)
    c_rms = float(np.sqrt(np.mean(cerr[inl] ** 2))) if inl.any() else math.nan
    c_out = float(100 * (1 - inl.mean())) if cerr.size else math.nan
    fps = math.nan
    if time_it:  # best of 5 rounds: the machine is shared, the best round is the least disturbed
        best = math.inf
        for _ in range(5):
            t0 = time.perf_counter()
            for f, _ in frames:
                measure_frame(f, opts)
            best = min(best, (time.perf_counter() - t0) / len(frames))
        fps = 1.0 / best
    rms = float(np.sqrt(np.mean(err ** 2))) if err.size else math.nan
    worst = float(np.max(np.abs(err))) if err.size else math.nan
    return c_rms, c_out, rms, worst, n_bad, fps


def decode_fps(n=60):
    frames = render_set(4, noise=5.0, line_sigma=1.5, seed=9)
    with tempfile.TemporaryDirectory() as d:
        p = os.path.join(d, "v.avi")
        S.write_video(p, (frames[i % 4][0] for i in range(n)), 100.0, fourcc="MJPG")
        cap = cv2.VideoCapture(p)
        t0 = time.perf_counter()
        k = 0
        while True:
            ok, img = cap.read()
            if not ok:
                break
            cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
            k += 1
        dt = time.perf_counter() - t0
        cap.release()
    return k / dt


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=8, help="frames per setting (default 8)")
    ap.add_argument("--no-write", action="store_true", help="print only")
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)
    t_start = time.perf_counter()
    n = args.frames
    # warm-up (numba compile / cache load)
    warm = render_set(1, noise=5.0, line_sigma=1.5, seed=99)
    for m in METHODS:
        evaluate(warm, m, 1.5)

    rows = []  # (sweep, noise, width, method, centre_rms, outlier %, rms, worst, bad, fps)
    base = render_set(n, noise=5.0, line_sigma=1.5, seed=1)
    for m in METHODS + ("parabola3",):
        rows.append(("method", 5.0, 1.5, m) + evaluate(base, m, 1.5, time_it=True))
    auto = evaluate(base, "centroid", 1.5, orientation="auto", time_it=True)
    for noise in (0.0, 2.0, 10.0, 20.0):
        fr = render_set(n, noise=noise, line_sigma=1.5, seed=2)
        for m in METHODS:
            rows.append(("noise", noise, 1.5, m) + evaluate(fr, m, 1.5))
    for w in (1.0, 2.5, 4.0):
        fr = render_set(n, noise=5.0, line_sigma=w, seed=3)
        for m in METHODS:
            rows.append(("width", 5.0, w, m) + evaluate(fr, m, w))
    clipped = render_set(n, noise=5.0, line_sigma=1.5, peak=600.0, seed=4)
    for m in METHODS + ("parabola3",):
        rows.append(("clipped", 5.0, 1.5, m) + evaluate(clipped, m, 1.5))
    for peak in (40.0, 80.0):
        fr = render_set(n, noise=5.0, line_sigma=1.5, peak=peak, seed=5)
        for m in METHODS:
            rows.append((f"line peak {peak:g}", 5.0, 1.5, m) + evaluate(fr, m, 1.5))
    dec = decode_fps()
    elapsed = time.perf_counter() - t_start

    # ------------------------------------------------------------------ table
    hdr = ("| sweep | noise σ (grey) | line σ (px) | method | line-centre RMS (px) | "
           "points > 1 px off | RMS error a·κ | worst a·κ | flagged | frames/s (1 core) |\n"
           "|---|---|---|---|---|---|---|---|---|---|\n")
    body = ""
    for sw, noise, w, m, c_rms, c_out, rms, worst, bad, fps in rows:
        label = sw if sw != "clipped" else "clipped core (peak 600)"
        body += (f"| {label} | {noise:g} | {w:g} | {m} | {c_rms:.3f} | {c_out:.1f} % | {rms:.1e} | "
                 f"{worst:.1e} | {bad}/{n} | {'' if math.isnan(fps) else f'{fps:.0f}'} |\n")
    cpu = platform.processor() or platform.machine()
    fps_c = next(r[9] for r in rows if r[0] == "method" and r[3] == "centroid")
    text = f"""{SECTION}

Machine: 2 cores, 24 GB, no GPU ({cpu}); load average {os.getloadavg()[0]:.1f} at the end
(above ~1 other jobs shared the cores); each speed is the best of 5 rounds over the {n} frames. Produced by `python benchmarks/bench_imaging.py`
(total {elapsed:.0f} s). Frames: 1024 × 1024, 25 µm/px, disk radius 456 px, sheet at 45°,
C-shapes with a·κ uniform in [−1.5, 1.5], line peak 260 grey levels over the disk
(clips at 255 in the core), {n} frames per setting. Speed is `measure_frame`
(disk segmentation + line centres + robust fit) in one process with OpenCV and numba
on one thread, orientation given; with orientation auto-detected on every frame the
centroid pipeline runs at {auto[5]:.0f} frames/s (`extract_kappa` detects it once).
Decoding a 1 MP MJPG video with OpenCV alone runs at {dec:.0f} frames/s, so for real
videos decoding, not measuring, is the bottleneck; `--jobs N` spreads both.

Per-column centroid: **{fps_c:.0f} frames/s per core** (target ≥ 1000: a 100 fps video
is measured ≥ 10× faster than filmed).

{hdr}{body}
What Steger buys for its cost (5 Gaussian-derivative filters over a band around the
line, ~6–9× the per-row time): about half the line-centre scatter (it also smooths
along the line) and no stray points at low contrast or high noise, where the per-row
estimators leave a few rows (< 0.5 %) off the line for the robust fit to drop. In
a·κ it hardly shows: per-row scatter averages out over ~800 points, and all three
stay at 10⁻⁵–10⁻⁴, far inside the 2 % (0.01/a) budget. The 3-point parabola is as
fast as the centroid, fine on an unclipped line, and off by ~1 px on a clipped core
(`clipped` rows); that bias is mostly common to all rows, so it shifts the height more
than it bends κ.

![accuracy vs speed](imaging_speed_accuracy.png)
"""
    print(text)
    if args.no_write:
        return 0
    # ------------------------------------------------------------------ chart
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    ax = axes[0]
    for sw, _noise, _w, m, c_rms, _c_out, rms, _worst, _bad, fps in rows:
        if sw == "method":
            ax.scatter(1e3 / fps, c_rms, s=40)
            ax.annotate(f"{m}\n(a·κ RMS {rms:.1e})", (1e3 / fps, c_rms), textcoords="offset points",
                        xytext=(6, -4), fontsize=8)
    ax.set_xscale("log")
    ax.set_xlabel("time per 1 MP frame, ms (1 core, machine shared)")
    ax.set_ylabel("line-centre RMS error, px (noise σ = 5)")
    ax.set_ylim(bottom=0)
    ax.set_title("accuracy vs speed")
    ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax = axes[1]
    for m in METHODS:
        pts = sorted([(r[1], r[6]) for r in rows if r[3] == m and r[0] in ("noise", "method")])
        ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", label=m)
    ax.set_xlabel("noise σ, grey levels")
    ax.set_ylabel("RMS error of a·κ")
    ax.set_yscale("log")
    ax.legend()
    ax.set_title("κ error vs noise (line σ = 1.5 px)")
    fig.tight_layout()
    fig.savefig(ROOT / "docs" / "imaging_speed_accuracy.png", dpi=110)
    plt.close(fig)
    replace_section(ROOT / "docs" / "performance.md", SECTION, text.split("\n", 1)[1])
    return 0


if __name__ == "__main__":
    sys.exit(main())
