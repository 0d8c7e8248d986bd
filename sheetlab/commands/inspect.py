"""``sheetlab inspect``: one frame's measurement and its overlay, for tuning extract's options."""

from __future__ import annotations

import math
import os
import tempfile

from .._cli_common import add_common_flags, check_outputs, int_at_least, summary
from ..errors import UsageError
from ._footage import (
    DISK_FLAGS_HINT,
    add_measure_options,
    compile_notice,
    excess_hint,
    measurement,
    roi_plan,
)

__all__ = ["add_parser", "run"]


def add_parser(subparsers):
    p = subparsers.add_parser(
        "inspect", help="measure one frame and draw what was found (tuning extract)",
        description="Measure one frame with extract's options, print the measurement and "
                    "write a PNG overlay: region of interest (yellow), disk (blue), candidate "
                    "line points not fitted (red), fitted points (green; orange: large "
                    "residual), fitted parabola (magenta), on pixel-coordinate axes with the "
                    "measurement above the frame.")
    add_measure_options(p)
    p.add_argument("--frame", type=int_at_least("--frame", 0), required=True,
                   help="frame number (0-based)")
    p.add_argument("--out", help="overlay PNG (default inspect_frame_<I>.png)")
    add_common_flags(p, writes=True)
    return p


def _fmt(v, unit, spec=".5g"):
    return "nan" if not math.isfinite(v) else f"{v:{spec}} {unit}"


def run(args) -> int:
    from imaging.extract import extract_kappa
    from imaging.frames import open_frames

    from .._atomic import commit

    (out,) = check_outputs([args.out or f"inspect_frame_{args.frame}.png"],
                           overwrite=args.overwrite, suffixes=(".png",))
    frames = open_frames(args.source, channel=args.channel)
    if args.frame >= len(frames):
        raise UsageError(f"--frame {args.frame} is past the last frame ({len(frames)} frames)")
    geo, opts = measurement(args, frames)
    compile_notice(args, "inspect")
    with tempfile.TemporaryDirectory(prefix=f".{out.stem}.part", dir=out.parent) as tmp:
        df = extract_kappa(frames, geo, opts, start=args.frame, stop=args.frame + 1,
                           rois=roi_plan(args)[1],
                           overlay_dir=tmp, overlay_every=1, overlay_axes=True)
        png = os.path.join(tmp, f"frame_{args.frame:06d}.png")
        have = os.path.exists(png)
        if have:
            commit(png, out)  # same folder: fsync and rename, never half-written
    r = df.iloc[0]
    if r["ok"]:
        what = (f"kappa {_fmt(r['kappa_per_m'], '1/m')} "
                f"+- {_fmt(r['kappa_err_per_m'], '1/m', '.2g')}, "
                f"kappa_per_px {_fmt(r['kappa_per_px'], '1/px', '.4g')}, height "
                f"{_fmt(r['height_m'] * 1e3, 'mm', '.4g')}, rms {r['fit_rms_px']:.2f} px, "
                f"{r['n_points']} points, {r['orientation']}, line angle "
                f"{r['line_angle_deg']:+.2f} deg")
    else:
        what = f"flagged: {r['reason']}"
        if str(r["reason"]).startswith("no disk"):
            what += f" [{DISK_FLAGS_HINT}{excess_hint(args.channel)}]"
    disk = ""
    if math.isfinite(r["disk_r_px"]):
        disk = f", disk ({r['disk_cx_px']:.1f}, {r['disk_cy_px']:.1f}) r {r['disk_r_px']:.1f} px"
    summary("inspect", f"frame {args.frame}: {what}{disk}, bit depth {r['bit_depth']}"
            + (f" -> {out}" if have else " (no overlay)"))
    return 0
