"""Options shared by the commands that measure real footage (extract, inspect, calibrate).

``--roi x,y,w,h`` (OpenCV's rectangle: left, top, width, height, px),
``--disk cx,cy,r`` (px), ``--no-disk``, ``--bit-depth N``, ``--channel``,
``--camera FILE`` (from ``sheetlab calibrate camera``) and ``--laser FILE``
(from ``sheetlab calibrate laser``): option types, adders and the translation
to :func:`imaging.extract.extract_kappa`'s keywords.
"""

from __future__ import annotations

import argparse
import math
import sys

from .._cli_common import at_most, in_range, laser_angle, physical, positive
from ..errors import UsageError

__all__ = ["DISK_FLAGS_HINT", "add_footage_options", "clipped_warning", "add_measure_options",
           "compile_notice", "disk_type",
           "excess_hint", "roll_warning", "width_warning",
           "measurement", "roi_plan", "roi_type", "single_roi"]

#: Largest pixel coordinate or size a flag takes (OpenCV works in 32-bit integers).
MAX_PX = 1e5

#: what the command line adds to a failed disk detection
DISK_FLAGS_HINT = "try --roi x,y,w,h, --disk cx,cy,r or --no-disk"


def _numbers(name, text, n, kind):
    parts = [t.strip() for t in text.split(",")]
    if len(parts) != n or not all(parts):
        raise argparse.ArgumentTypeError(f"{name} takes {n} comma-separated numbers, got {text!r}")
    try:
        vals = [kind(t) for t in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{name} takes {n} comma-separated {'integers' if kind is int else 'numbers'}, "
            f"got {text!r}") from None
    if not all(math.isfinite(v) for v in vals):
        raise argparse.ArgumentTypeError(f"{name} takes finite numbers, got {text!r}")
    return vals


def roi_type(text: str):
    """``x,y,w,h`` (px, OpenCV rectangle) or ``A-B:x,y,w,h`` (frames A to B inclusive)
    -> ``(range or None, Roi)``."""
    from imaging.roi import Roi
    rng = None
    if ":" in text:
        span, text = text.split(":", 1)
        try:
            a, b = (int(v) for v in span.split("-"))
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"--roi A-B:x,y,w,h takes a frame range A-B, got {span!r}") from None
        if not 0 <= a <= b:
            raise argparse.ArgumentTypeError(f"--roi frame range {span!r} needs 0 <= A <= B")
        rng = range(a, b + 1)
    try:
        roi = Roi.parse(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"--{exc}") from None
    if max(roi.x + roi.w, roi.y + roi.h) > MAX_PX:
        raise argparse.ArgumentTypeError(
            f"--roi x,y,w,h needs x + w, y + h <= {MAX_PX:g}, got {text!r}")
    return rng, roi


def single_roi(args):
    """The one --roi of a command that takes one (UsageError for several or a range)."""
    rois = getattr(args, "roi", None) or []
    if len(rois) > 1 or (rois and rois[0][0] is not None):
        raise UsageError("this command takes one --roi x,y,w,h (no frame range)")
    return rois[0][1] if rois else None


def roi_plan(args):
    """``(roi, rois)``: one region for every frame, or a list for extract_kappa's ``rois``."""
    rois = getattr(args, "roi", None) or []
    if len(rois) == 1 and rois[0][0] is None:
        return rois[0][1], None
    if not rois:
        return None, None
    return None, [r if rng is None else (rng, r) for rng, r in rois]


def disk_type(text: str) -> tuple[float, float, float]:
    """``cx,cy,r`` (px) with r > 0."""
    cx, cy, r = _numbers("--disk", text, 3, float)
    if not 0 < r <= MAX_PX or not (abs(cx) <= MAX_PX and abs(cy) <= MAX_PX):
        raise argparse.ArgumentTypeError(f"--disk cx,cy,r needs 0 < r <= {MAX_PX:g} and "
                                         f"|cx|, |cy| <= {MAX_PX:g} px, got {text!r}")
    return (cx, cy, r)


def add_footage_options(p: argparse.ArgumentParser, *, disk: bool = True) -> None:
    """``--roi``, ``--disk``/``--no-disk``, ``--bit-depth``, ``--camera``."""
    p.add_argument("--roi", type=roi_type, metavar="[A-B:]X,Y,W,H", action="append",
                   help="region of interest, px (left, top, width, height): disk detection "
                        "and measurement only there. Repeat it for several: with a frame "
                        "range A-B: (inclusive) a region holds for those frames; regions "
                        "without a range are tried in turn until one measures ok (a line that "
                        "moves between parts of the view); the table's roi column says which")
    if disk:
        g = p.add_mutually_exclusive_group()
        g.add_argument("--disk", type=disk_type, metavar="CX,CY,R",
                       help="fixed disk (centre and radius, px) instead of detecting it")
        g.add_argument("--no-disk", action="store_true",
                       help="measure the line over the region of interest without a disk "
                            "(flat targets, a disk filling the view)")
    p.add_argument("--bit-depth", type=int, choices=(8, 10, 12, 14, 16),
                   help="effective bit depth of integer frames (default: from the data, "
                        "e.g. 12 for a 12-bit camera's 16-bit files)")
    p.add_argument("--camera", metavar="CAMERA_YML",
                   help="camera calibration (sheetlab calibrate camera): the line points are "
                        "undistorted before the fit")


def add_measure_options(p: argparse.ArgumentParser) -> None:
    """The measurement options extract and inspect share (source, scale, laser, line, footage)."""
    from imaging._channels import CHANNELS
    p.add_argument("source", metavar="VIDEO_OR_FOLDER",
                   help="video file (avi, mp4, ...), multi-page TIFF, or folder of images")
    p.add_argument("--um-per-px", type=physical("--um-per-px"),
                   help="pixel size in the object plane, micrometres (required unless "
                        "--no-disk: without it only kappa_per_px is computed)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--laser-angle", type=laser_angle(),
                   help="angle of the laser sheet to the disk plane in the fluid, degrees")
    g.add_argument("--tan-alpha", type=in_range("--tan-alpha", 1e-3, 1e3),
                   help="tan of that angle (e.g. from a flat-target calibration)")
    g.add_argument("--laser", metavar="LASER_JSON",
                   help="laser calibration (sheetlab calibrate laser): its tan(alpha)")
    p.add_argument("--method", choices=("centroid", "gaussian", "steger"), default="centroid",
                   help="line-centre estimator (default centroid)")
    p.add_argument("--fit", dest="fit_method", choices=("irls", "ransac"), default="irls",
                   help="robust parabola fit (default irls)")
    p.add_argument("--line-sigma", type=at_most("--line-sigma", positive("--line-sigma"), 100.0),
                   default=1.5,
                   help="Gaussian sigma of the line across it, px (default 1.5)")
    p.add_argument("--orientation", choices=("auto", "vertical", "horizontal"), default="auto",
                   help="direction the line runs in the image (default auto)")
    p.add_argument("--channel", choices=CHANNELS, default="luminance",
                   help="colour frames: luminance, one channel, or a channel's excess over the "
                        "other two (red-excess = R - (G+B)/2: a red line on a white target)")
    p.add_argument("--flip-sign", action="store_true",
                   help="mirrored set-up: flip the sign of kappa and height")
    p.add_argument("--roll", type=in_range("--roll", -44.9, 44.9), default=0.0, metavar="DEG",
                   help="camera roll, degrees: angle of the laser line on a flat target (or "
                        "the disk at rest: the table's line_angle_deg) from the image's "
                        "vertical (horizontal) axis; the line is fitted in the sheet's frame "
                        "(default 0)")
    add_footage_options(p)


def measurement(args, frames):
    """``(Geometry, ExtractOptions)`` for :func:`imaging.extract.extract_kappa` from the
    measurement options.

    The geometry comes from :meth:`imaging.geometry.Geometry.from_files` (``--camera``,
    ``--laser`` read and checked there: ValueError, one line, for a missing or
    malformed file or a camera for other frames). The pixel size and the sheet
    angle are required unless ``--no-disk`` (UsageError): without them only
    ``kappa_per_px`` is computed.
    """
    from imaging.geometry import Geometry
    from imaging.options import ExtractOptions

    check_scales(args)
    shape = _first_shape(frames) if getattr(args, "camera", None) else None
    geo = Geometry.from_files(camera=getattr(args, "camera", None) or None,
                              laser=getattr(args, "laser", None) or None,
                              um_per_px=args.um_per_px, laser_angle_deg=args.laser_angle,
                              tan_alpha=args.tan_alpha, flip_sign=args.flip_sign,
                              frame_shape=shape, no_disk=bool(getattr(args, "no_disk", False)))
    opts = ExtractOptions(geo, method=args.method, line_sigma_px=args.line_sigma,
                          orientation=args.orientation, fit_method=args.fit_method,
                          roi=roi_plan(args)[0], disk_px=getattr(args, "disk", None),
                          no_disk=bool(getattr(args, "no_disk", False)),
                          bit_depth=getattr(args, "bit_depth", None),
                          roll_deg=float(getattr(args, "roll", 0.0) or 0.0))
    return geo, opts


def check_scales(args) -> None:
    """--um-per-px and one of --laser-angle, --tan-alpha, --laser, unless --no-disk."""
    if getattr(args, "no_disk", False):
        return
    if args.um_per_px is None:
        raise UsageError("--um-per-px is required (only --no-disk measures without a pixel "
                         "size: kappa_per_px)")
    if args.laser_angle is None and args.tan_alpha is None and not args.laser:
        raise UsageError("one of --laser-angle, --tan-alpha or --laser is required (only "
                         "--no-disk measures without the sheet angle: kappa_per_px)")


def _first_shape(frames):
    from imaging.frames import UnreadableFrame
    for i in range(min(len(frames), 16)):
        try:
            return frames[i].shape
        except UnreadableFrame:
            continue
    return None


#: share of the line's pixels clipped in the chosen channel above which extract warns
CLIPPED_CORE_WARN = 0.05


def clipped_warning(frames, channel: str) -> str:
    """A warning when a ``*-excess`` channel's laser core clips in the first frame (the
    excess would have a hole there; it is read as a flat-topped line instead). ""
    when there is nothing to say."""
    share = float(getattr(frames, "clipped_core", 0.0))
    if not share > CLIPPED_CORE_WARN:
        return ""
    return (f"the laser core clips in the {channel[:-7]} channel ({100 * share:.0f} % of the "
            f"line's pixels in the first frame): {channel} is read as a flat-topped line "
            "there; lower the exposure or the laser power for better centres")


def compile_notice(args, command: str) -> None:
    """Say on stderr (once, unless ``--quiet``) that numba compiles the kernels first,
    when their cache is cold: the first run is otherwise silent for many seconds."""
    import imaging._numba_cache as nc
    from imaging import _rim_kernels, fit, line

    files = [m.__file__ for m in (line, fit, _rim_kernels)]  # (_parabola's is inlined)
    if not getattr(args, "quiet", False) and not nc.cache_is_warm(files):
        print(f"sheetlab {command}: compiling the numba kernels (first run only; cached in "
              f"{nc.cache_root()})", file=sys.stderr, flush=True)


def excess_hint(channel: str) -> str:
    """What to add to a failed disk detection on a ``*-excess`` channel ("" otherwise)."""
    if channel.endswith("-excess"):
        return (f"; the {channel} channel shows only the laser, not a dark disk on a light "
                f"background: give --disk, or use --channel {channel[:-7]} or luminance")
    return ""


#: median |line angle| at the disk centre (degrees) above which extract suspects a roll
ROLL_WARN_DEG = 2.0


def roll_warning(df, roll_deg: float) -> str:
    """A warning when the line leans at the disk centre in most frames while no roll is
    set: a camera roll makes a parabola fitted across the image rows read the wrong
    curvature (a*kappa off ~0.02 at 5 degrees). "" when there is nothing to say."""
    if roll_deg or "line_angle_deg" not in df or not df["ok"].any():
        return ""
    med = float(df.loc[df["ok"], "line_angle_deg"].median())
    if abs(med) <= ROLL_WARN_DEG:
        return ""
    return (f"the laser line leans {med:+.1f} degrees at the disk centre (median over the "
            "measured frames); if the camera is rolled, not the disk tilted, pass --roll "
            "with the line's angle on a flat target or the disk at rest")


def width_warning(df, line_sigma: float, remeasure=None) -> str:
    """A warning when the line is much wider than ``--line-sigma`` in most frames: the
    window (3 sigma) then cuts the line's profile (a*kappa error 0.3 of the budget at
    a sigma of 4 px with the default 1.5, frames lost beyond 6 px).

    The advice "pass --line-sigma S" is given only when it is checked:
    ``remeasure(S, frames)`` (frame numbers: up to three flagged frames and one
    one that was ok) must return True, i.e. with that sigma those frames measure ok.
    Without ``remeasure``, or when it fails, the warning names the width only.
    "" when there is nothing to say.
    """
    from imaging.measure import WIDE_LINE_FACTOR

    if "line_sigma_est_px" not in df:
        return ""
    est = df["line_sigma_est_px"].dropna()
    if est.empty:
        return ""
    med = float(est.median())
    if not med > WIDE_LINE_FACTOR * line_sigma:
        return ""
    text = (f"the laser line is wider than --line-sigma {line_sigma:g}: its sigma is about "
            f"{med:.1f} px (median over the frames)")
    new = round(med, 1)
    ok = df["ok"].to_numpy(bool)
    sample = [int(f) for f in df.loc[~ok, "frame"].head(3)] + \
        [int(f) for f in df.loc[ok, "frame"].head(1)]
    if remeasure is not None and sample and remeasure(new, sample):
        return f"{text}; pass --line-sigma {new:g}"
    return f"{text}; a wider --line-sigma ({new:g}) does not make the frames measure ok either"
