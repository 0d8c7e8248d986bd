"""``sheetlab calibrate camera|laser``: a camera model from checkerboard views, or the
laser sheet's tan(alpha) from a flat target at known heights."""

from __future__ import annotations

import argparse
import math
import os
import sys

from .._cli_common import add_common_flags, check_outputs, in_range, info, physical, summary
from ..errors import UsageError
from ._footage import add_footage_options, single_roi

__all__ = ["add_parser", "run"]

#: Declared ranges of the numeric flags (checked before OpenCV sees them).
MAX_CORNERS = 200                 # inner corners per row or column
SQUARE_MM = (1e-3, 1e4)           # checkerboard square, mm
LINE_SIGMA_PX = (0.2, 100.0)      # the laser line's Gaussian sigma, px
HEIGHT_MM = 1e4                   # |target height|, mm


def _pattern(text: str) -> tuple[int, int]:
    parts = text.lower().split("x")
    try:
        cols, rows = (int(v) for v in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--pattern must be COLSxROWS inner corners, e.g. 9x6, got {text!r}") from None
    if not (3 <= cols <= MAX_CORNERS and 3 <= rows <= MAX_CORNERS):  # OpenCV asserts > 2
        raise argparse.ArgumentTypeError(
            f"--pattern needs 3 to {MAX_CORNERS} inner corners each way, got {text!r}")
    return cols, rows


def _heights(text: str) -> list[float]:
    try:
        vals = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--heights-mm takes comma-separated numbers, got {text!r}") from None
    if len(vals) < 2:
        raise argparse.ArgumentTypeError("--heights-mm needs at least two heights")
    if not all(math.isfinite(v) and abs(v) <= HEIGHT_MM for v in vals):
        raise argparse.ArgumentTypeError(
            f"--heights-mm must be finite and within +-{HEIGHT_MM:g} mm, got {text!r}")
    return vals


def add_parser(subparsers):
    p = subparsers.add_parser(
        "calibrate", help="camera (checkerboard) or laser-sheet (flat target) calibration",
        description="Calibrate the camera from checkerboard views (sheetlab calibrate camera) "
                    "or the laser sheet's angle from a flat target at known heights "
                    "(sheetlab calibrate laser); use the results with extract --camera / "
                    "--laser.")
    sub = p.add_subparsers(dest="target", metavar="{camera,laser}", parser_class=type(p))
    sub.required = True
    c = sub.add_parser(
        "camera", help="camera matrix and lens distortion from checkerboard views",
        description="Find a checkerboard's inner corners in each view, run OpenCV's "
                    "calibrateCamera and write an OpenCV FileStorage YAML (camera_matrix, "
                    "distortion_coefficients, image_width, image_height, "
                    "avg_reprojection_error, per-view errors, the intrinsics' standard "
                    "deviations, used and rejected views). Distortion model: OpenCV's own "
                    "(k1, k2, p1, p2, k3) unless a nested simpler one reprojects views left "
                    "out of the fit better (--model auto); the choice and its reason are "
                    "recorded.")
    c.add_argument("frames", metavar="FRAMES", help="folder of images, video or TIFF stack")
    c.add_argument("--pattern", type=_pattern, required=True, metavar="COLSxROWS",
                   help="inner corners per row and per column (OpenCV patternSize), e.g. 9x6")
    c.add_argument("--square-mm", type=in_range("--square-mm", *SQUARE_MM), required=True,
                   help="side of one square, mm")
    c.add_argument("--model", choices=("auto", "full", "k1k2p1p2", "k1k2"), default="auto",
                   help="distortion terms: auto (default: full unless held-out views choose "
                        "k1k2p1p2 or k1k2), full (k1, k2, p1, p2, k3), k1k2p1p2, k1k2")
    c.add_argument("--bit-depth", type=int, choices=(8, 10, 12, 14, 16),
                   help="effective bit depth of integer frames (default: the dtype's)")
    c.add_argument("--out", required=True, help="camera file, .yml/.yaml (or .xml)")
    add_common_flags(c, writes=True)
    c.set_defaults(_calibrate=_camera)

    la = sub.add_parser(
        "laser", help="tan(alpha) of the laser sheet from a flat target at known heights",
        description="One frame per height of a flat target: the line's across position per "
                    "height, fitted by a straight line, gives tan(alpha) = dz/d(across) with "
                    "its standard error and the residuals; written as JSON for extract --laser.")
    la.add_argument("frames", metavar="FRAMES",
                    help="folder of images (natural name order), video or TIFF stack: one "
                         "frame per height")
    la.add_argument("--heights-mm", type=_heights, required=True, metavar="H1,H2,...",
                    help="target height of each frame, mm")
    la.add_argument("--um-per-px", type=physical("--um-per-px"), required=True,
                    help="pixel size in the object plane, micrometres")
    la.add_argument("--method", choices=("centroid", "gaussian"), default="centroid",
                    help="line-centre estimator (default centroid)")
    la.add_argument("--line-sigma", type=in_range("--line-sigma", *LINE_SIGMA_PX), default=1.5,
                    help="Gaussian sigma of the line across it, px (default 1.5)")
    la.add_argument("--orientation", choices=("auto", "vertical", "horizontal"), default="auto")
    from imaging._channels import CHANNELS
    la.add_argument("--channel", choices=CHANNELS, default="luminance",
                    help="colour frames: luminance, a channel, or its excess (red-excess)")
    la.add_argument("--flip-sign", action="store_true",
                    help="mirrored set-up: the line moves towards -across as the target rises")
    add_footage_options(la, disk=False)
    la.add_argument("--out", required=True, help="laser calibration file, .json")
    add_common_flags(la, writes=True)
    la.set_defaults(_calibrate=_laser)
    return p


def _names(frames):
    files = getattr(frames, "files", None)
    if files:
        return [os.path.basename(f) for f in files]
    return [f"frame {i}" for i in range(len(frames))]


def _camera(args) -> int:
    from imaging.calibration import calibrate_camera, write_camera_file
    from imaging.frames import open_frames

    from .._atomic import atomic_output

    (out,) = check_outputs([args.out], overwrite=args.overwrite,
                           suffixes=(".yml", ".yaml", ".xml"))
    frames = open_frames(args.frames)
    cal = calibrate_camera(frames, args.pattern, args.square_mm, names=_names(frames),
                           model=args.model, bit_depth=args.bit_depth)
    for name, e in zip(cal.used, cal.per_view_errors_px, strict=True):
        info(args, f"  {name}: reprojection error {e:.3f} px")
    for name in cal.rejected:
        info(args, f"  {name}: no {args.pattern[0]}x{args.pattern[1]} board found (rejected)")
    info(args, f"  distortion model {cal.model}: {cal.model_reason}")
    with atomic_output(out) as tmp:
        write_camera_file(tmp, cal)
    K, D, sd = cal.camera_matrix, cal.dist_coeffs, cal.std_intrinsics
    summary("calibrate", f"camera: RMS reprojection error {cal.rms_px:.3f} px over "
          f"{len(cal.used)} of {len(cal.used) + len(cal.rejected)} views; fx {K[0, 0]:.2f} +- "
          f"{sd[0]:.2f}, fy {K[1, 1]:.2f} +- {sd[1]:.2f}, cx {K[0, 2]:.2f} +- {sd[2]:.2f}, cy "
          f"{K[1, 2]:.2f} +- {sd[3]:.2f} px; k1 {D[0]:.4g}, k2 {D[1]:.4g}, p1 {D[2]:.3g}, "
          f"p2 {D[3]:.3g}, k3 {D[4]:.3g} ({cal.model}) -> {out}")
    return 0


def _laser(args) -> int:
    from imaging.calibration import write_laser_file
    from imaging.frames import open_frames
    from imaging.geometry import calibrate_laser

    from .._atomic import atomic_output

    (out,) = check_outputs([args.out], overwrite=args.overwrite, suffixes=(".json",))
    if args.camera:
        raise UsageError("calibrate laser does not take --camera (measure the flat target "
                         "in the frame's pixels)")
    frames = open_frames(args.frames, channel=args.channel)
    if len(frames) != len(args.heights_mm):
        raise UsageError(f"{len(frames)} frames but {len(args.heights_mm)} heights in "
                         "--heights-mm")
    cal = calibrate_laser(frames, args.heights_mm, um_per_px=args.um_per_px, method=args.method,
                          line_sigma_px=args.line_sigma, orientation=args.orientation,
                          roi=single_roi(args), sign=-1 if args.flip_sign else 1,
                          bit_depth=args.bit_depth)
    for name, h, a, r in zip(_names(frames), cal.heights_mm, cal.across_px, cal.residuals_px,
                             strict=True):
        info(args, f"  {name}: height {h:g} mm, line at {a:.3f} px, residual {r:+.3f} px")
    with atomic_output(out) as tmp:
        write_laser_file(tmp, cal)
    summary("calibrate", f"laser: tan(alpha) = {cal.tan_alpha:.5f} +- "
          f"{cal.tan_alpha_err:.5f} (alpha = {cal.alpha_deg:.3f} deg), rms residual "
          f"{cal.rms_px:.3f} px over {len(cal.heights_mm)} heights -> {out}")
    return 0


def run(args) -> int:
    if not getattr(args, "_calibrate", None):
        print("sheetlab calibrate: error: say what to calibrate: camera or laser",
              file=sys.stderr)
        return 2
    return args._calibrate(args)
