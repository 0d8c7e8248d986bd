"""A simulated trajectory -> the camera video the experiment would film.

:func:`render_trajectory` draws each saved frame of a trajectory file with
:func:`imaging.synthetic.render_frame` (dark disk, laser line on the disk and
on the background, blur, noise) from the mesh's own height field
(:func:`sim.laser.mesh_surface`), and measures the exact mesh intersection
with the experiment's fit (:func:`sheetlab.compare.laser_kappa`) as the ground
truth. :func:`write_rendering` writes the video, the truth table
``<stem>_truth.csv`` and the sidecar ``<stem>.json`` (:mod:`sheetlab.sidecar`),
all three or none, so ``sheetlab extract`` on the video needs no scales typed
and closes the loop sim -> frames -> kappa.
"""

from __future__ import annotations

import math
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["Rendering", "render_trajectory", "write_rendering", "truth_path",
           "MAX_SIZE", "MAX_FRAME_BYTES", "FPS_RANGE"]

#: Largest frame side, px; frames in memory at most MAX_FRAME_BYTES; video frame
#: rates in FPS_RANGE (what OpenCV's FFmpeg AVI writer encodes: below 0.01 it cannot
#: open, above 1000 frames get duplicate timestamps and are dropped).
MAX_SIZE = 8192
MAX_FRAME_BYTES = 4 * 2**30
FPS_RANGE = (1e-2, 1e3)


@dataclass(frozen=True)
class Rendering:
    """A rendered video in memory.

    Attributes
    ----------
    frames : list of (size, size) uint8 ndarray
    truth : DataFrame
        ``frame, time_s, strain, a_kappa_laser`` (the exact mesh intersection
        through the experiment's fit), ``a_kappa_true`` (the mesh's centre
        curvature), ``ok``.
    fps : float
        Frame rate, 1/s: the shear rate over the strain between saved frames.
    meta : dict
        The sidecar's content (:mod:`sheetlab.sidecar`).
    """

    frames: list = field(repr=False)
    truth: pd.DataFrame = field(repr=False)
    fps: float
    meta: dict


def _positive(name, v, lo=0.0, hi=math.inf) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {v!r}") from None
    if not (math.isfinite(x) and lo < x <= hi):
        raise ValueError(f"{name} must be in ({lo:g}, {hi:g}], got {v!r}")
    return x


def render_trajectory(path: str | os.PathLike, *, radius_m: float = 11.4e-3,
                      um_per_px: float = 50.0, laser_angle_deg: float = 45.0,
                      shear_rate_per_s: float = 1.0, size: int = 512, noise: float = 3.0,
                      seed: int = 0, n_frames: int | None = None,
                      progress: bool = False) -> Rendering:
    """Render a trajectory file as laser-line camera frames.

    Parameters
    ----------
    path : path-like
        HDF5 trajectory (``sheetlab simulate``), lengths in units of *a*.
    radius_m : float
        Disk radius *a*, m.
    um_per_px : float
        Pixel size in the object plane, µm.
    laser_angle_deg : float
        Laser sheet angle to the disk plane, degrees in (0, 90); the sheet
        meets z = 0 at the lab's x = 0.
    shear_rate_per_s : float
        Sets the frame rate: ``fps = shear_rate / (strain between frames)``.
    size : int
        Square frame side, px, in [32, MAX_SIZE].
    noise : float
        Camera noise sigma, 8-bit grey levels, >= 0.
    seed : int
        Seed of the camera noise (recorded in ``meta``).
    n_frames : int, optional
        Render only the first *n_frames* saved frames (>= 1; default all).
    progress : bool
        A tqdm bar on stderr.

    Returns
    -------
    Rendering

    Raises
    ------
    ValueError
        Bad options, a disk that does not fit the frame, a frame rate outside
        FPS_RANGE, frames over MAX_FRAME_BYTES, times that do not increase.
    """
    from tqdm import tqdm

    from imaging.synthetic import render_frame
    from sim.laser import LaserSheet, mesh_surface

    from .compare import laser_kappa
    from .trajectory_file import open_trajectory

    a_m = _positive("radius_m", radius_m)
    um = _positive("um_per_px", um_per_px)
    angle = _positive("laser_angle_deg", laser_angle_deg, 0.0, 89.9)
    gd = _positive("shear_rate_per_s", shear_rate_per_s)
    if isinstance(size, bool) or not isinstance(size, int | np.integer) \
            or not 32 <= size <= MAX_SIZE:
        raise ValueError(f"size must be an integer in [32, {MAX_SIZE}], got {size!r}")
    if not (math.isfinite(float(noise)) and float(noise) >= 0):
        raise ValueError(f"noise must be finite and >= 0, got {noise!r}")
    if n_frames is not None and (isinstance(n_frames, bool) or int(n_frames) != n_frames
                                 or n_frames < 1):
        raise ValueError(f"the frame count must be an integer >= 1, got {n_frames!r}")
    r_px = a_m / (um * 1e-6)
    if 1.05 * r_px > size / 2:
        raise ValueError(f"the disk ({2 * r_px:.0f} px across) does not fit a {size} px frame "
                         "(a larger pixel size or frame needed)")
    sheet = LaserSheet(angle, 0.0)
    rng = np.random.default_rng(seed)
    with open_trajectory(path) as (f, n_all):
        n = n_all if n_frames is None else min(int(n_frames), n_all)
        t = np.asarray(f["trajectory/t"][:n], dtype=np.float64)
        tri = np.asarray(f["mesh/triangles"][...], dtype=np.int64)
        centre = int(f["mesh"].attrs.get("centre", 0))
        obs = f.get("observables", {})
        k_true = (np.asarray(obs["kappa_y"][:n]) if "kappa_y" in obs else np.full(n, np.nan))
        attrs = {k: (v.item() if hasattr(v, "item") else v) for k, v in f.attrs.items()}
        if not np.isfinite(t).all() or (n > 1 and not (np.diff(t) > 0).all()):
            raise ValueError(f"{path}: the trajectory's times must be finite and increase "
                             "from frame to frame")
        dt_strain = float(np.median(np.diff(t))) if n > 1 else 1.0
        fps = gd / dt_strain
        if not FPS_RANGE[0] <= fps <= FPS_RANGE[1]:
            raise ValueError(f"the video would run at {fps:.3g} frames/s (shear rate {gd:g} "
                             f"1/s over {dt_strain:.3g} strain per frame), outside "
                             f"[{FPS_RANGE[0]:g}, {FPS_RANGE[1]:g}]: change the shear rate")
        need = n * size * size
        if need > MAX_FRAME_BYTES:
            raise ValueError(f"{n} frames of {size}x{size} px need {need / 2**30:.3g} GiB in "
                             f"memory (limit {MAX_FRAME_BYTES / 2**30:g} GiB)")
        frames, rows = [], []
        for i in tqdm(range(n), desc="render", unit="frame", file=sys.stderr,
                      disable=not progress, leave=False):
            xyz = np.asarray(f["trajectory/points"][i], dtype=np.float64)
            c = (xyz[centre, 0], xyz[centre, 1])
            height, inside = mesh_surface(xyz, tri, scale=a_m, centre=c)
            # the camera sees the disk where it is; the sheet crosses z = 0 at x = 0 (lab)
            frame, _ = render_frame(height, shape=(size, size), um_per_px=um,
                                    disk_centre_px=(size / 2 - 0.5 + c[0] * r_px,
                                                    size / 2 - 0.5 + c[1] * r_px),
                                    disk_mask=inside, laser_angle_deg=angle,
                                    line_offset_m=-c[0] * a_m, line_sigma_px=1.5,
                                    line_peak=300.0, disk_level=18.0, background_level=140.0,
                                    background_line_peak=50.0, background_z_m=-0.4 * a_m,
                                    blur_sigma_px=0.5, noise_sigma=float(noise), rng=rng)
            frames.append(frame)
            fit = laser_kappa(xyz, tri, sheet, centre_xy=c)
            rows.append({"frame": i, "time_s": t[i] / gd, "strain": t[i],
                         "a_kappa_laser": fit.kappa_per_m if fit.ok else np.nan,
                         "a_kappa_true": k_true[i], "ok": bool(fit.ok)})
    sim = {k: attrs[k] for k in ("ev", "ca", "n_rings", "kb_ratio", "tol", "integrator")
           if k in attrs}
    meta = {"sheetlab_sidecar": 1, "um_per_px": um, "laser_angle_deg": angle,
            "tan_alpha": math.tan(math.radians(angle)), "fps": fps, "n_frames": n,
            "radius_mm": a_m * 1e3, "shear_rate_per_s": gd,
            "simulation": {**sim, "source": str(Path(path).resolve())},
            "render": {"size_px": int(size), "noise": float(noise), "seed": seed,
                       "disk_radius_px": r_px}}
    return Rendering(frames=frames, truth=pd.DataFrame(rows), fps=fps, meta=meta)


def truth_path(video: str | os.PathLike) -> Path:
    """``<stem>_truth.csv`` beside a video."""
    p = Path(video)
    return p.with_name(p.stem + "_truth.csv")


def write_rendering(rendering: Rendering, video: str | os.PathLike) -> list[Path]:
    """Write the video (MJPG ``.avi``), ``<stem>_truth.csv`` and the sidecar
    ``<stem>.json``, all or none; returns the three paths."""
    import json

    from imaging.synthetic import write_video

    from ._atomic import atomic_outputs, verify_video
    from .sidecar import sidecar_path

    out = Path(video)
    if out.suffix.lower() != ".avi":
        raise ValueError(f"the video must be an .avi file, got {str(out)!r}")
    paths = [out, truth_path(out), sidecar_path(out)]
    meta = {**rendering.meta, "video": out.name, "truth": paths[1].name}
    with atomic_outputs(paths) as (tmp_video, tmp_truth, tmp_side):
        write_video(tmp_video, rendering.frames, rendering.fps, fourcc="MJPG")
        # read back before committing: a full disk truncates a video silently
        verify_video(tmp_video, len(rendering.frames), rendering.frames[0].shape[:2], name=out)
        rendering.truth.to_csv(tmp_truth, index=False)
        tmp_side.write_text(json.dumps(meta, indent=2, allow_nan=False) + "\n")
    return paths
