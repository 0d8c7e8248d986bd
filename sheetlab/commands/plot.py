"""``sheetlab plot``: a simulation's observables against time and a snapshot of the disk."""

from __future__ import annotations

import argparse

from .._cli_common import add_common_flags, finite, laser_angle, output_dir, summary
from ..errors import UsageError

HELP = "plot a simulation trajectory: observables vs time and a disk snapshot with the laser line"


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("plot", help=HELP, description=HELP)
    p.add_argument("sim", metavar="SIM.h5", help="HDF5 trajectory from sheetlab simulate")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--frame", type=int, default=-1,
                   help="saved frame for the snapshot (default -1: the last)")
    p.add_argument("--laser-angle", type=laser_angle(), default=45.0, help="laser angle, degrees")
    p.add_argument("--laser-x0", type=finite("--laser-x0"), default=0.0,
                   help="laser x0, units of a")
    p.add_argument("--observables", default="delta_z,kappa_y,kappa_x,gaussian_curvature,"
                   "area_ratio", help="comma-separated observables to plot (those present)")
    add_common_flags(p, writes=True)
    return p


def read_frames(path: str, frame: int):
    """``(t, points_of_frame, triangles, observables dict)`` from a trajectory file."""
    import numpy as np

    from ..trajectory_file import open_trajectory

    with open_trajectory(path) as (f, n):
        t = np.asarray(f["trajectory/t"][:n], dtype=np.float64)
        if not -n <= frame < n:
            raise UsageError(f"--frame {frame} out of range (the file has {n} frames)")
        pts = np.asarray(f["trajectory/points"][frame % n], dtype=np.float64)
        tri = np.asarray(f["mesh/triangles"][...], dtype=np.int64)
        obs = {}
        for k, d in f.get("observables", {}).items():
            if d.shape[0] >= n:
                obs[k] = np.asarray(d[:n], dtype=np.float64)
    return t, pts, tri, obs


def run(args) -> int:
    from sim.laser import LaserSheet

    from .._atomic import atomic_dir
    from ..compare import load_sim_kappa
    from ..plots import new_axes, plot_disk_snapshot, plot_observables, save_figure

    final = output_dir(args.out, overwrite=args.overwrite, create=False)  # before any work
    sheet = LaserSheet(args.laser_angle, args.laser_x0)
    t, pts, tri, obs = read_frames(args.sim, args.frame)
    wanted = [k.strip() for k in args.observables.split(",") if k.strip()]
    shown = {k: obs[k] for k in wanted if k in obs}
    laser = load_sim_kappa(args.sim, laser_angle_deg=args.laser_angle, x0=args.laser_x0)
    shown["a_kappa (laser)"] = laser["a_kappa"].to_numpy(float)
    axes = plot_observables(t, shown)
    if "kappa_y" in shown:  # the laser's reading beside the true centre curvature
        axes[list(shown).index("kappa_y")].plot(t, shown["a_kappa (laser)"], ":", lw=1.0)
    ax = new_axes(figsize=(5.0, 4.2))
    frame = args.frame % t.size
    plot_disk_snapshot(pts, tri, sheet=sheet, ax=ax)
    ax.set_title(f"frame {frame}, strain {t[frame]:.2f}", fontsize=9)
    with atomic_dir(final) as out:  # the whole folder, or nothing
        save_figure(axes[0].figure, out / "observables")
        save_figure(ax.figure, out / "snapshot")
    a, b = [final / "observables.png"], [final / "snapshot.png"]
    missing = [k for k in wanted if k not in obs]
    summary("plot", f"{args.sim}: {t.size} frames, strain {t[0]:.2f}-{t[-1]:.2f}; plotted "
            f"{', '.join(shown)}" + (f" (not in file: {', '.join(missing)})" if missing else "")
            + f" -> {a[0]}, {b[0]} (and PDFs)")
    return 0
