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
from pathlib import Path

from .._cli_common import (
    add_common_flags,
    at_most,
    check_outputs,
    int_at_least,
    laser_angle,
    nonnegative,
    physical,
    summary,
)
from ..errors import UsageError

HELP = "render a simulated trajectory as a synthetic laser-line camera video"

#: Largest frame side, px; frames in memory at most MAX_FRAME_BYTES; video frame
#: rates in FPS_RANGE (what OpenCV's FFmpeg AVI writer encodes: below 0.01 it cannot
#: open, above 1000 frames get duplicate timestamps and are dropped).
MAX_SIZE = 8192
MAX_FRAME_BYTES = 4 * 2**30
FPS_RANGE = (1e-2, 1e3)


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("render", help=HELP, description=HELP)
    p.add_argument("sim", metavar="SIM.h5", help="HDF5 trajectory from sheetlab simulate")
    p.add_argument("--out", required=True, help="output video (.avi, MJPG)")
    p.add_argument("--radius-mm", type=physical("--radius-mm"), default=11.4,
                   help="disk radius a, mm (default 11.4)")
    p.add_argument("--um-per-px", type=physical("--um-per-px"), default=50.0,
                   help="pixel size, micrometres (default 50)")
    p.add_argument("--laser-angle", type=laser_angle(), default=45.0,
                   help="laser sheet angle to the disk plane, degrees (default 45)")
    p.add_argument("--shear-rate", type=physical("--shear-rate"), default=1.0,
                   help="shear rate, 1/s: sets the video's frame rate (default 1)")
    p.add_argument("--size", type=at_most("--size", int_at_least("--size", 32), MAX_SIZE),
                   default=512,
                   help="square frame size, px (default 512)")
    p.add_argument("--noise", type=nonnegative("--noise"), default=3.0,
                   help="camera noise sigma, 8-bit grey levels (default 3)")
    p.add_argument("--seed", type=int, default=0, help="seed of the camera noise (default 0)")
    add_common_flags(p, writes=True)
    return p


def run(args) -> int:
    import numpy as np
    import pandas as pd

    from imaging.synthetic import render_frame, write_video
    from sim.laser import LaserSheet, mesh_surface

    from .._atomic import atomic_outputs, verify_video
    from ..compare import laser_kappa
    from ..trajectory_file import open_trajectory

    out = Path(args.out)
    if out.suffix.lower() != ".avi":
        raise UsageError(f"--out must be an .avi file, got {str(out)!r}")
    truth_path = out.with_name(out.stem + "_truth.csv")
    check_outputs([out, truth_path], overwrite=args.overwrite)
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
        if not np.isfinite(t).all() or (n > 1 and not (np.diff(t) > 0).all()):
            raise UsageError(f"{args.sim}: the trajectory's times must be finite and "
                             "increase from frame to frame")
        dt_strain = float(np.median(np.diff(t))) if n > 1 else 1.0
        fps = args.shear_rate / dt_strain
        if not FPS_RANGE[0] <= fps <= FPS_RANGE[1]:
            raise UsageError(f"the video would run at {fps:.3g} frames/s (shear rate "
                             f"{args.shear_rate:g} 1/s over {dt_strain:.3g} strain per frame), "
                             f"outside [{FPS_RANGE[0]:g}, {FPS_RANGE[1]:g}]: change --shear-rate")
        need = n * args.size * args.size
        if need > MAX_FRAME_BYTES:
            raise UsageError(f"{n} frames of {args.size}x{args.size} px need "
                             f"{need / 2**30:.3g} GiB in memory (limit "
                             f"{MAX_FRAME_BYTES / 2**30:g} GiB): lower --size")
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
    with atomic_outputs([out, truth_path]) as (tmp_video, tmp_truth):
        write_video(tmp_video, frames, fps, fourcc="MJPG")
        verify_video(tmp_video, n, (args.size, args.size), name=out)  # a full disk truncates
        pd.DataFrame(rows).to_csv(tmp_truth, index=False)
    summary("render", f"{n} frames of {args.size}x{args.size} px at {fps:.3g} frames/s "
          f"(shear rate {args.shear_rate:g} 1/s, {args.um_per_px:g} um/px, laser "
          f"{args.laser_angle:g} deg, noise {args.noise:g}, seed {args.seed}) -> {out}, "
          f"{truth_path}")
    return 0
