"""``sheetlab extract``: a video (or image folder, or TIFF stack) -> kappa(t) table."""

from __future__ import annotations

import sys
from pathlib import Path

from .._cli_common import (
    add_common_flags,
    check_outputs,
    int_at_least,
    jobs_flag,
    physical,
    summary,
)
from ..errors import UsageError
from ._footage import (
    DISK_FLAGS_HINT,
    add_measure_options,
    clipped_warning,
    compile_notice,
    excess_hint,
    measurement,
    roi_plan,
    roll_warning,
    width_warning,
)

__all__ = ["add_parser", "run"]


def add_parser(subparsers):
    p = subparsers.add_parser(
        "extract", help="measure the disk's curvature kappa(t) from a laser-line video",
        description="Measure the curvature kappa (1/m) and height of a dark disk along a "
                    "laser line, frame by frame, and write a CSV (or HDF5) table with "
                    "columns frame, time_s, [strain], kappa_per_m, kappa_err_per_m, "
                    "[a_kappa], kappa_per_px, height_m, height_err_m, fit_rms_px, "
                    "line_angle_deg, line_sigma_est_px, n_points, ok, "
                    "reason, ..., bit_depth. For real footage: --roi, --disk or --no-disk "
                    "say where to look; --camera and --laser take the files of sheetlab "
                    "calibrate; sheetlab inspect tunes the options on one frame.")
    add_measure_options(p)
    _scales_from_sidecar(p)
    p.add_argument("--fps", type=physical("--fps"), help="frame rate (default: from the file)")
    p.add_argument("--radius-mm", type=physical("--radius-mm"),
                   help="disk radius a, mm: adds the column a_kappa")
    p.add_argument("--shear-rate", type=physical("--shear-rate"),
                   help="shear rate, 1/s: adds the column strain")
    p.add_argument("--overlay", metavar="DIR",
                   help="write PNG overlays (region, disk, line points, fitted parabola) of "
                        "every --overlay-every-th frame and of every flagged one into DIR "
                        "(created if missing)")
    p.add_argument("--overlay-every", type=int_at_least("--overlay-every", 1), default=10,
                   help="overlay every N-th frame (default 10)")
    p.add_argument("--jobs", type=jobs_flag(), default=1,
                   help="worker processes (default 1)")
    p.add_argument("--start", type=int_at_least("--start", 0), default=0, help="first frame")
    p.add_argument("--stop", type=int_at_least("--stop", 1), default=None,
                   help="stop before this frame")
    p.add_argument("--out", required=True, help="output table: .csv, or .h5 for HDF5")
    add_common_flags(p, writes=True)
    p.add_argument("--no-progress", action="store_true", dest="quiet",
                   help="deprecated alias of --quiet")
    return p


#: extract's options a video's sidecar (sheetlab.sidecar) can supply: dest -> sidecar key
_SIDECAR = {"um_per_px": "um_per_px", "laser_angle": "laser_angle_deg", "fps": "fps",
            "radius_mm": "radius_mm", "shear_rate": "shear_rate_per_s"}


def _scales_from_sidecar(p) -> None:
    """--um-per-px and the laser options become optional: a video's sidecar
    (``<stem>.json``, written by ``sheetlab render``) may supply them."""
    for a in p._actions:
        if a.dest == "um_per_px":
            a.required = False
            a.help += " (default: from the video's sidecar <stem>.json, if any)"
    for g in p._mutually_exclusive_groups:
        if any(a.dest == "laser_angle" for a in g._group_actions):
            g.required = False


def _apply_sidecar(args) -> str:
    """Fill the options the user did not pass from the source's sidecar; what was
    taken, in words ("" when nothing)."""
    from ..sidecar import read_sidecar

    have_laser = any(getattr(args, k, None) is not None
                     for k in ("laser_angle", "tan_alpha", "laser"))
    missing = [d for d in _SIDECAR if getattr(args, d) is None
               and not (d == "laser_angle" and have_laser)]
    if not missing:
        return ""
    meta = read_sidecar(args.source)
    taken = []
    if meta is not None:
        for d in missing:
            key = _SIDECAR[d]
            if key in meta:
                setattr(args, d, float(meta[key]))
                taken.append(f"{key} {meta[key]:g}")
        if args.laser_angle is None and not have_laser and "tan_alpha" in meta:
            args.tan_alpha = float(meta["tan_alpha"])
            taken.append(f"tan_alpha {meta['tan_alpha']:g}")
    if getattr(args, "no_disk", False):   # only kappa_per_px means something: no scales needed
        return f"{meta['_path']}: {', '.join(taken)}" if taken else ""
    if args.um_per_px is None:
        raise UsageError("--um-per-px is required (the video has no sidecar that gives it)")
    if args.laser_angle is None and args.tan_alpha is None and args.laser is None:
        raise UsageError("one of --laser-angle, --tan-alpha or --laser is required (the video "
                         "has no sidecar that gives it)")
    return f"{meta['_path']}: {', '.join(taken)}" if taken else ""


def meta_path(out: Path) -> Path:
    """``<stem>.meta.json`` beside a CSV kappa table: the settings that made it."""
    return out.with_name(out.stem + ".meta.json")


def _write(df, out: Path) -> None:
    """The table as CSV (with its settings, ``df.attrs``, in ``<stem>.meta.json`` beside it;
    both or neither), or as HDF5 (group ``kappa``, one dataset per column, the settings as
    the group's attributes)."""
    from .._atomic import atomic_output, atomic_outputs, hdf5_file

    if out.suffix.lower() == ".csv":
        import json

        meta = {k: v for k, v in df.attrs.items() if v is not None}
        with atomic_outputs([out, meta_path(out)]) as (tmp, tmp_meta):
            df.to_csv(tmp, index=False)
            Path(tmp_meta).write_text(json.dumps(meta, indent=1, default=str) + "\n")
        return
    with atomic_output(out) as tmp:
        import h5py
        import numpy as np

        with hdf5_file(tmp, name=out) as f:   # a failed write (full disk): OSError, no crash
            grp = f.create_group("kappa")
            for col in df.columns:
                v = df[col].to_numpy()
                if v.dtype == object:
                    v = np.asarray(v.astype(str), dtype=h5py.string_dtype())
                grp.create_dataset(col, data=v)
            for k, v in df.attrs.items():
                if v is not None:
                    grp.attrs[k] = v


def run(args) -> int:
    from imaging.extract import extract_kappa
    from imaging.frames import open_frames

    out = Path(args.out)
    if out.suffix.lower() not in (".csv", ".h5", ".hdf5"):
        raise UsageError(f"--out must end in .csv or .h5, got {out.name}")
    check_outputs([out] + ([meta_path(out)] if out.suffix.lower() == ".csv" else []),
                  overwrite=args.overwrite)
    from_sidecar = _apply_sidecar(args)
    if from_sidecar and not args.quiet:
        print(f"sheetlab extract: scales from the sidecar {from_sidecar}", file=sys.stderr,
              flush=True)
    frames = open_frames(args.source, fps=args.fps, channel=args.channel)
    geo, opts = measurement(args, frames)
    w = clipped_warning(frames, args.channel)
    if w:
        print(f"sheetlab extract: warning: {w}", file=sys.stderr, flush=True)
    if args.overlay is not None:
        ov = Path(args.overlay)
        if ov.exists() and not ov.is_dir():
            raise UsageError(f"--overlay {args.overlay} exists and is not a folder")
        try:
            ov.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UsageError(f"cannot create the --overlay folder {args.overlay}: "
                             f"{exc.strerror}") from None
    compile_notice(args, "extract")
    n = len(frames)
    if args.start >= n:
        raise UsageError(f"--start {args.start} is past the last frame ({n} frames)")
    if args.stop is not None and args.stop <= args.start:
        raise UsageError(f"--stop {args.stop} must be after --start {args.start}")
    df = extract_kappa(
        frames, geo, opts, start=args.start, stop=args.stop, jobs=args.jobs,
        rois=roi_plan(args)[1],
        shear_rate=args.shear_rate,
        radius_m=None if args.radius_mm is None else args.radius_mm * 1e-3,
        progress=not args.quiet, overlay_dir=args.overlay, overlay_every=args.overlay_every)
    _write(df, out)
    n_ok = int(df["ok"].sum())
    bad = df.loc[~df["ok"], "reason"]
    why = ""
    if len(bad):
        counts = (bad.str.replace(r"\s*\(.*\)$", "", regex=True)
                  .str.replace(r"[:].*$", "", regex=True).value_counts())
        why = " (" + "; ".join(f"{c} {r}" for r, c in counts.items()) + ")"
    if bad.str.startswith("no disk").any():
        why += f" [no disk: {DISK_FLAGS_HINT}{excess_hint(args.channel)}]"
    def remeasure(sigma, sample):
        """The advice checked: with this sigma, every sampled frame measures ok."""
        from dataclasses import replace
        for i in sample:
            r = extract_kappa(frames, geo, replace(opts, line_sigma_px=sigma), start=i,
                              stop=i + 1)
            if not bool(r["ok"].iloc[0]):
                return False
        return True

    for w in (roll_warning(df, args.roll), width_warning(df, args.line_sigma, remeasure)):
        if w:
            print(f"sheetlab extract: warning: {w}", file=sys.stderr, flush=True)
    cal = "".join(f", {k} {v}" for k, v in (("camera", args.camera), ("laser", args.laser)) if v)
    summary("extract", f"{len(df)} frames, {n_ok} measured, {len(bad)} flagged{why}"
            f" (bit depth {df.attrs.get('bit_depth')}{cal}) -> {out}")
    return 0
