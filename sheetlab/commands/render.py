"""``sheetlab render``: a simulated trajectory -> the camera video the experiment would film.

Each saved frame of the trajectory is drawn by :func:`imaging.synthetic.render_frame`
(dark disk, laser line on the disk and on the background, blur, noise) from the
mesh's own height field (:func:`sim.laser.mesh_surface`), so that
``sheetlab extract`` on the result closes the loop sim -> frames -> kappa and
measures the laser method's own error. A ground-truth table is written beside
the video: the laser reading of the exact mesh intersection (same fit as the
experiment) and the mesh's true centre curvature.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from ..errors import UsageError
from .extract import _positive

HELP = "render a simulated trajectory as a synthetic laser-line camera video"


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("render", help=HELP, description=HELP)
    p.add_argument("sim", metavar="SIM.h5", help="HDF5 trajectory from sheetlab simulate")
    p.add_argument("--out", required=True, help="output video (.avi, MJPG)")
    p.add_argument("--radius-mm", type=_positive("--radius-mm"), default=11.4,
                   help="disk radius a, mm (default 11.4)")
    p.add_argument("--um-per-px", type=_positive("--um-per-px"), default=50.0,
                   help="pixel size, micrometres (default 50)")
    p.add_argument("--laser-angle", type=_positive("--laser-angle"), default=45.0,
                   help="laser sheet angle to the disk plane, degrees (default 45)")
    p.add_argument("--shear-rate", type=_positive("--shear-rate"), default=1.0,
                   help="shear rate, 1/s: sets the video's frame rate (default 1)")
    p.add_argument("--size", type=int, default=512, help="square frame size, px (default 512)")
    p.add_argument("--noise", type=float, default=3.0,
                   help="camera noise sigma, 8-bit grey levels (default 3)")
    p.add_argument("--seed", type=int, default=0, help="seed of the camera noise (default 0)")
    p.add_argument("--overwrite", action="store_true", help="replace existing outputs")
    return p


def run(args) -> int:
    import pandas as pd

    from imaging.synthetic import render_frame, write_video
    from sim.laser import LaserSheet, mesh_surface

    from ..compare import laser_kappa
    from ..trajectory_file import check_writable, open_trajectory

    if not 0 < args.laser_angle < 90:
        raise UsageError(f"--laser-angle must be in (0, 90) degrees, got {args.laser_angle}")
    if args.size < 32:
        raise UsageError(f"--size must be at least 32 px, got {args.size}")
    if not (args.noise >= 0 and math.isfinite(args.noise)):
        raise UsageError(f"--noise must be >= 0, got {args.noise}")
    out = Path(args.out)
    if out.suffix.lower() != ".avi":
        raise UsageError(f"--out must be an .avi file, got {str(out)!r}")
    truth_path = out.with_name(out.stem + "_truth.csv")
    for p in (out, truth_path):
        check_writable(p, overwrite=args.overwrite)
    a_m = args.radius_mm * 1e-3
    r_px = a_m / (args.um_per_px * 1e-6)
    if 1.05 * r_px > args.size / 2:
        raise UsageError(f"the disk ({2 * r_px:.0f} px across) does not fit a {args.size} px "
                         "frame: raise --um-per-px or --size")
    sheet = LaserSheet(args.laser_angle, 0.0)
    rng = np.random.default_rng(args.seed)

    with open_trajectory(args.sim) as (f, n):
        t = np.asarray(f["trajectory/t"][:n], dtype=np.float64)
        tri = np.asarray(f["mesh/triangles"][...], dtype=np.int64)
        centre = int(f["mesh"].attrs.get("centre", 0))
        obs = f.get("observables", {})
        k_true = (np.asarray(obs["kappa_y"][:n]) if "kappa_y" in obs else np.full(n, np.nan))
        dt_strain = float(np.median(np.diff(t))) if n > 1 else 1.0
        fps = args.shear_rate / dt_strain
        frames, rows = [], []
        for i in range(n):
            xyz = np.asarray(f["trajectory/points"][i], dtype=np.float64)
            c = (xyz[centre, 0], xyz[centre, 1])
            height, inside = mesh_surface(xyz, tri, scale=a_m, centre=c)
            # the camera sees the disk where it is; the sheet crosses z = 0 at x = 0 (lab)
            cx_px = args.size / 2 - 0.5 + c[0] * r_px
            cy_px = args.size / 2 - 0.5 + c[1] * r_px
            frame, _ = render_frame(height, shape=(args.size, args.size),
                                    um_per_px=args.um_per_px, disk_centre_px=(cx_px, cy_px),
                                    disk_mask=inside, laser_angle_deg=args.laser_angle,
                                    line_offset_m=-c[0] * a_m, line_sigma_px=1.5,
                                    line_peak=300.0, disk_level=18.0, background_level=140.0,
                                    background_line_peak=50.0, background_z_m=-0.4 * a_m,
                                    blur_sigma_px=0.5, noise_sigma=args.noise, rng=rng)
            frames.append(frame)
            fit = laser_kappa(xyz, tri, sheet, centre_xy=c)
            rows.append({"frame": i, "time_s": t[i] / args.shear_rate, "strain": t[i],
                         "a_kappa_laser": fit.kappa_per_m if fit.ok else np.nan,
                         "a_kappa_true": k_true[i], "ok": bool(fit.ok)})
    tmp_video = out.with_name(f".{out.stem}.part{out.suffix}")
    tmp_truth = truth_path.with_name(f".{truth_path.name}.part")
    try:
        write_video(tmp_video, frames, fps, fourcc="MJPG")
        pd.DataFrame(rows).to_csv(tmp_truth, index=False)
        tmp_video.replace(out)
        tmp_truth.replace(truth_path)
    finally:
        for p in (tmp_video, tmp_truth):
            if p.exists():
                p.unlink()
    print(f"sheetlab render: {n} frames of {args.size}x{args.size} px at {fps:.3g} frames/s "
          f"(shear rate {args.shear_rate:g} 1/s, {args.um_per_px:g} um/px, laser "
          f"{args.laser_angle:g} deg, noise {args.noise:g}, seed {args.seed}) -> {out}, "
          f"{truth_path}")
    return 0
