"""``sheetlab compare``: experimental vs simulated a kappa(strain) -> report.png + summary.json."""

from __future__ import annotations

import argparse
from pathlib import Path

from .._cli_common import add_common_flags, finite, in_range, laser_angle, output_dir, summary
from ..errors import UsageError

HELP = "compare an experimental kappa table with a simulation (HDF5 trajectory or kappa table)"

_H5 = (".h5", ".hdf5", ".hdf")


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("compare", help=HELP, description=HELP)
    p.add_argument("exp", metavar="EXP", help="experimental kappa table (CSV with strain, a_kappa)")
    p.add_argument("sim", metavar="SIM", help="simulation: HDF5 trajectory (read with the "
                   "synthetic laser sheet and imaging's fit) or a kappa table CSV")
    p.add_argument("--laser-angle", type=laser_angle(), default=None,
                   help="laser sheet inclination for HDF5 input, degrees (default: the "
                   "sidecar's, else 45)")
    p.add_argument("--sidecar", metavar="JSON",
                   help="the experiment video's sidecar (<stem>.json, from sheetlab render "
                   "or the bundled sample): its laser angle measures an HDF5 simulation, its "
                   "settings go into summary.json")
    p.add_argument("--laser-x0", type=finite("--laser-x0"), default=0.0,
                   help="where the laser sheet meets z = 0, units of a (default 0: the centre)")
    p.add_argument("--fit-halfwidth-frac", type=finite("--fit-halfwidth-frac"), default=1.0,
                   help="for HDF5 input: fit the laser line within this fraction of the "
                   "usable radius (default 1: the whole line, as imaging and the paper do)")
    p.add_argument("--rim-margin", type=finite("--rim-margin"), default=0.03,
                   help="for HDF5 input: fraction of the radius dropped at the rim (default "
                   "0.03, imaging's default)")
    p.add_argument("--max-shift", type=in_range("--max-shift", 0.0, 1e7), default=None,
                   help="largest strain shift tried in the alignment (default 0.6 period)")
    p.add_argument("--t-min", type=finite("--t-min"), default=None, metavar="STRAIN",
                   help="compare only from this strain on (both series; leaves a start-up "
                   "transient out of the periods; default: from the start)")
    p.add_argument("--t-max", type=finite("--t-max"), default=None, metavar="STRAIN",
                   help="compare only up to this strain (default: to the end)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    add_common_flags(p, writes=True)
    return p


def load_any(path: str, *, laser_angle_deg: float, x0: float, **fit):
    """A kappa table from a CSV, or read from an HDF5 trajectory."""
    from ..compare import load_kappa_table, load_sim_kappa

    if Path(path).suffix.lower() in _H5:
        return load_sim_kappa(path, laser_angle_deg=laser_angle_deg, x0=x0, **fit)
    return load_kappa_table(path)


def sim_setup(path: str) -> dict:
    """The run parameters of an HDF5 trajectory that change what is compared (E_V, the
    free surface, the sheet's shape and orientation); empty for a CSV table."""
    if Path(path).suffix.lower() not in _H5:
        return {}
    from ..trajectory_file import open_trajectory

    with open_trajectory(path) as (f, _):
        a = f.attrs
        out = {k: (a[k].tolist() if hasattr(a[k], "tolist") else a[k])
               for k in ("ev", "ca", "free_surface", "shape", "orientation") if k in a}
    # "none" is how the trajectory file stores a missing value (free space, no rotation)
    return {k: (None if isinstance(v, str) and v == "none" else v) for k, v in out.items()}


def _describe(setup: dict) -> str:
    h = setup.get("free_surface")
    parts = [f"free surface at H = {float(h):g} a" if h is not None else "free space"]
    if setup.get("shape") not in (None, "disk"):
        parts.append(str(setup["shape"]))
    return ", ".join(parts) if setup else ""


def run(args) -> int:
    import numpy as np

    from .._atomic import atomic_dir, write_json_atomic
    from ..compare import compare, kappa_series
    from ..plots import new_axes, plot_kappa_overlay, save_figure

    final = output_dir(args.out, overwrite=args.overwrite, create=False)  # before any work
    if not 0.0 < args.fit_halfwidth_frac <= 1.0:
        raise UsageError(f"--fit-halfwidth-frac must be in (0, 1], got {args.fit_halfwidth_frac}")
    if not 0.0 <= args.rim_margin < 1.0:
        raise UsageError(f"--rim-margin must be in [0, 1), got {args.rim_margin}")
    side = None
    if args.sidecar:
        from ..sidecar import read_sidecar

        side = read_sidecar(args.sidecar, required=True)
    if args.laser_angle is None:
        args.laser_angle = float(side["laser_angle_deg"]) \
            if side and "laser_angle_deg" in side else 45.0
    fit = {"rim_margin": args.rim_margin, "fit_halfwidth_frac": args.fit_halfwidth_frac}
    exp_df = load_any(args.exp, laser_angle_deg=args.laser_angle, x0=args.laser_x0, **fit)
    sim_df = load_any(args.sim, laser_angle_deg=args.laser_angle, x0=args.laser_x0, **fit)
    for label, path, df in (("EXP", args.exp, exp_df), ("SIM", args.sim, sim_df)):
        try:
            kappa_series(df, name=f"{label} {path}")
        except ValueError as exc:
            raise UsageError(str(exc)) from None
    setup = sim_setup(args.sim)
    try:
        c = compare(exp_df, sim_df, max_shift=args.max_shift, t_min=args.t_min,
                    t_max=args.t_max)
    except ValueError as exc:
        raise UsageError(f"cannot compare {args.exp} with {args.sim}: {exc}") from None
    record = {"experiment": str(args.exp), "simulation": str(args.sim),
               "laser_angle_deg": args.laser_angle, "laser_x0": args.laser_x0,
               "rim_margin": args.rim_margin, "fit_halfwidth_frac": args.fit_halfwidth_frac,
               "t_min": args.t_min, "t_max": args.t_max,
               "comparison": c.to_dict()}
    if setup:
        record["simulation_setup"] = setup
    if side:
        record["sidecar"] = {k: v for k, v in side.items() if not k.startswith("_")}
        record["sidecar_path"] = side["_path"]
    if "a_kappa_true" in sim_df.columns:
        ok = sim_df["ok"].astype(bool) if "ok" in sim_df.columns else True
        d = (sim_df["a_kappa"] - sim_df["a_kappa_true"])[ok].to_numpy(float)
        d = d[np.isfinite(d)]
        if d.size:
            record["laser_vs_true"] = {"rms": float(np.sqrt(np.mean(d * d))),
                                        "max_abs": float(np.max(np.abs(d))), "n": int(d.size)}
    ax = new_axes(figsize=(7.5, 4.2))
    plot_kappa_overlay(exp_df, sim_df, comparison=c, ax=ax)
    with atomic_dir(final) as out:  # the whole folder, or nothing
        save_figure(ax.figure, out / "report")
        write_json_atomic(out / "summary.json", record)
    pngs, js = [final / "report.png"], final / "summary.json"
    pe, ps = c.period_exp, c.period_sim
    fmt = lambda p: f"{p.period:.3g} +- {p.period_err:.2g}" if p.ok else f"none ({p.reason})"
    described = f" ({_describe(setup)})" if setup else ""
    summary("compare", f"{len(exp_df)} experimental rows, {len(sim_df)} simulated{described}; "
            f"period: "
            f"experiment {fmt(pe)}, simulation {fmt(ps)}; ratio sim/exp "
            + (f"{c.period_ratio:.4f} +- {c.period_ratio_err:.2g}"
               if np.isfinite(c.period_ratio) else "n/a")
            + f"; aligned by shifting the simulation {c.shift_strain:+.3f} strain (correlation "
            f"{c.correlation:.3f}); RMS amplitude ratio {c.amplitude_ratio:.3f} +- "
            f"{c.amplitude_ratio_err:.2g}; RMS difference "
            f"{c.rms_difference:.3f} ({c.rms_difference_rel:.0%}) -> {pngs[0]}, {js}")
    return 0
