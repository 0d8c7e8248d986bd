"""``sheetlab render``: a simulated trajectory -> the camera video the experiment would film.

A thin shell over :func:`sheetlab.render.render_trajectory` and
:func:`sheetlab.render.write_rendering`: the video, a ground-truth table beside
it (the laser reading of the exact mesh intersection, same fit as the
experiment, and the mesh's true centre curvature) and the sidecar
``<stem>.json`` with the scales, which ``sheetlab extract`` and ``sheetlab
compare`` read.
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

#: Largest frame side, px (sheetlab.render.MAX_SIZE)
MAX_SIZE = 8192


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("render", help=HELP, description=HELP + "; writes <stem>_truth.csv "
                       "and the sidecar <stem>.json (pixel size, laser angle, frame rate, "
                       "radius, the simulation's E_V, Ca, n_rings) beside the video")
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
    p.add_argument("--frames", type=int_at_least("--frames", 1), default=None, metavar="N",
                   help="render only the first N saved frames (default: all)")
    p.add_argument("--noise", type=nonnegative("--noise"), default=3.0,
                   help="camera noise sigma, 8-bit grey levels (default 3)")
    p.add_argument("--seed", type=int, default=0, help="seed of the camera noise (default 0)")
    add_common_flags(p, writes=True)
    return p


def run(args) -> int:
    from ..render import render_trajectory, truth_path, write_rendering
    from ..sidecar import sidecar_path

    out = Path(args.out)
    if out.suffix.lower() != ".avi":
        raise UsageError(f"--out must be an .avi file, got {str(out)!r}")
    check_outputs([out, truth_path(out), sidecar_path(out)], overwrite=args.overwrite)
    try:
        r = render_trajectory(args.sim, radius_m=args.radius_mm * 1e-3,
                              um_per_px=args.um_per_px, laser_angle_deg=args.laser_angle,
                              shear_rate_per_s=args.shear_rate, size=args.size,
                              noise=args.noise, seed=args.seed, n_frames=args.frames,
                              progress=not args.quiet)
    except ValueError as exc:
        msg = str(exc)
        if "does not fit" in msg:
            msg += ": raise --um-per-px or --size"
        raise UsageError(msg) from None
    paths = write_rendering(r, out)
    summary("render", f"{len(r.frames)} frames of {args.size}x{args.size} px at {r.fps:.3g} "
            f"frames/s (shear rate {args.shear_rate:g} 1/s, {args.um_per_px:g} um/px, laser "
            f"{args.laser_angle:g} deg, noise {args.noise:g}, seed {args.seed}) -> "
            f"{', '.join(str(p) for p in paths)}")
    return 0
