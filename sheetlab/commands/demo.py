"""``sheetlab demo``: the whole toolkit on the bundled sample, in a few minutes.

1. extract a kappa(t) table from the bundled synthetic video (``imaging``);
2. turn the sample's physical conditions into E_V, Ca, Re (``sheetlab.conditions``);
3. simulate the matching disk at the cheapest fidelity that serves (``sim``;
   the choice is justified in docs/results.md, "Fidelity");
4. measure the simulation with the same synthetic laser sheet and fit, align it
   with the experiment and write the report (``sheetlab.compare``).
"""

from __future__ import annotations

import argparse
import json
import time
import warnings
from importlib import resources
from pathlib import Path

from .._cli_common import (
    add_common_flags,
    at_most,
    in_range,
    info,
    nonnegative,
    output_dir,
    ranged,
    summary,
)
from ..errors import UsageError

HELP = "run extract -> conditions -> simulate -> compare on the bundled sample"

#: The bundled sample: package data (sheetlab/data/, made by
#: data_samples/make_sample_video.py), found through importlib.resources so the
#: demo runs after a regular install from any folder.
SAMPLE_NAME = "flapping_sample.json"


def sample_path() -> Path:
    """The bundled sample description (a file of the installed package)."""
    return Path(str(resources.files("sheetlab") / "data" / SAMPLE_NAME))

#: Cheapest fidelity that keeps the flapping period and amplitude within a few
#: per cent of the finest run (docs/results.md, "Fidelity").
DEMO_N_RINGS = 8
DEMO_TOL = 1e-3
#: Strain units simulated before the comparison window (the C-shape start
#: settles into flapping within about one period).
DEMO_TRANSIENT = 15.0


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("demo", help=HELP, description=HELP)
    p.add_argument("--out", default="demo_out", metavar="DIR",
                   help="output folder (default demo_out)")
    p.add_argument("--sample", default=None, metavar="JSON",
                   help="sample description (video, calibration, material, fluid; "
                   "default: the bundled sample)")
    p.add_argument("--n-rings", type=ranged("n_rings"), default=DEMO_N_RINGS,
                   help=f"simulation mesh rings (default {DEMO_N_RINGS})")
    p.add_argument("--tol", type=in_range("--tol", 1e-12, 1.0), default=DEMO_TOL,
                   help=f"RKC error tolerance (default {DEMO_TOL:g})")
    p.add_argument("--transient", type=at_most("--transient", nonnegative("--transient"), 1e3),
                   default=DEMO_TRANSIENT,
                   help=f"strain units simulated before the comparison window "
                   f"(default {DEMO_TRANSIENT:g})")
    add_common_flags(p, writes=True)
    return p


def _load_sample(path: str) -> tuple[dict, Path]:
    p = Path(path)
    if not p.is_file():
        raise UsageError(f"sample description {str(p)!r} not found")
    try:
        meta = json.loads(p.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise UsageError(f"cannot read sample description {str(p)!r}: {exc}") from None
    if not isinstance(meta, dict):
        raise UsageError(f"sample description {str(p)!r} is not a JSON object")
    need = ("video", "um_per_px", "laser_angle_deg", "fps", "radius_mm", "shear_rate_per_s",
            "material", "fluid")
    missing = [k for k in need if k not in meta]
    if missing:
        raise UsageError(f"sample description {str(p)!r} lacks {', '.join(missing)}")
    from dataclasses import fields

    from ..conditions import Fluid, Material

    for key, cls, skip in (("material", Material, {"radius_m"}), ("fluid", Fluid, set())):
        allowed = {f.name for f in fields(cls)} - skip
        table = meta[key]
        if not isinstance(table, dict):
            raise UsageError(f"sample description {str(p)!r}: {key} must be a table of "
                             f"{', '.join(sorted(allowed))}")
        wrong = sorted(set(table) ^ allowed)
        if wrong:
            raise UsageError(f"sample description {str(p)!r}: {key} needs exactly the keys "
                             f"{', '.join(sorted(allowed))} (wrong or missing: "
                             f"{', '.join(wrong)})")
    for key in ("um_per_px", "laser_angle_deg", "fps", "radius_mm", "shear_rate_per_s"):
        v = meta[key]
        if isinstance(v, bool) or not isinstance(v, int | float) or not 0 < v < 1e9:
            raise UsageError(f"sample description {str(p)!r}: {key} must be a positive "
                             f"number, got {v!r}")
    if not isinstance(meta["video"], str):
        raise UsageError(f"sample description {str(p)!r}: video must be a file name")
    video = (p.parent / meta["video"]).resolve()
    if not video.is_file():
        raise UsageError(f"sample video {str(video)!r} not found")
    return meta, video


def _step(args, i: int, text: str) -> None:
    info(args, f"[{i}/4] {text}")


def run(args) -> int:
    from sim.params import SimConfig

    from .._atomic import atomic_dir

    sample = Path(args.sample) if args.sample else sample_path()
    meta, video = _load_sample(sample)
    SimConfig(n_rings=args.n_rings, tol=args.tol, integrator="rkc")  # validate early
    final = output_dir(args.out, overwrite=args.overwrite, create=False)
    t_all = time.perf_counter()
    with atomic_dir(final) as out:  # the whole folder, or nothing
        result = _run_in(args, out, final, meta, video, sample, t_all)
    summary("demo", f"done in {time.perf_counter() - t_all:.0f} s; {result} -> {final}/")
    return 0


def _run_in(args, out: Path, final: Path, meta: dict, video: Path, sample: Path,
            t_all: float) -> str:
    """The four steps, writing into ``out``; returns the comparison in a few words."""
    import numpy as np

    from imaging import extract_kappa, open_frames
    from sim.errors import SimulationBlowup
    from sim.mesh import disk_mesh
    from sim.params import SimConfig

    from .. import __version__
    from .._atomic import write_json_atomic
    from ..compare import compare, load_sim_kappa
    from ..conditions import Fluid, Material, ReynoldsWarning, conditions
    from ..plots import new_axes, plot_kappa_overlay, plot_observables, save_figure
    from ..runner import simulate_to_file
    from ..trajectory_file import read_trajectory

    # 1. extract ---------------------------------------------------------------------
    t0 = time.perf_counter()
    frames = open_frames(str(video), fps=float(meta["fps"]))
    exp_df = extract_kappa(frames, um_per_px=float(meta["um_per_px"]),
                           laser_angle_deg=float(meta["laser_angle_deg"]),
                           shear_rate=float(meta["shear_rate_per_s"]),
                           radius_m=float(meta["radius_mm"]) * 1e-3, progress=not args.quiet)
    exp_csv = out / "kappa_experiment.csv"
    exp_df.to_csv(exp_csv, index=False)
    ok = exp_df["ok"].astype(bool)
    flagged = exp_df.loc[~ok, "reason"].value_counts().to_dict()
    msg = (f"extract: {video.name}: {len(exp_df)} frames, {int(ok.sum())} measured"
           + (f", flagged {', '.join(f'{n} {r}' for r, n in flagged.items())}" if flagged else "")
           + f" -> {final / exp_csv.name} ({time.perf_counter() - t0:.1f} s)")
    truth = video.with_name(meta.get("truth", ""))
    if meta.get("truth") and truth.is_file():
        import pandas as pd

        tr = pd.read_csv(truth)
        m = exp_df.merge(tr, on="frame", suffixes=("", "_true"))
        m = m[m["ok"].astype(bool) & m["ok_true"].astype(bool)]
        # a_kappa_line: what a perfect camera reads with the same whole-line fit;
        # a_kappa (centre curvature) differs from it by the laser method's own bias
        for col, what in (("a_kappa_line", "the exact laser line"),
                          ("a_kappa_true", "the centre curvature")):
            if col in m:
                err = (m["a_kappa"] - m[col]).to_numpy(float)
                msg += (f"\n      a*kappa against {what}: RMS error "
                        f"{np.sqrt(np.mean(err ** 2)):.4f}, max {np.abs(err).max():.4f}")
    _step(args, 1, msg)

    # 2. conditions ------------------------------------------------------------------
    mat = Material(radius_m=float(meta["radius_mm"]) * 1e-3, **meta["material"])
    fluid = Fluid(**meta["fluid"])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ReynoldsWarning)
        cond = conditions(mat, fluid, float(meta["shear_rate_per_s"]))
    re_note = f" ({caught[0].message})" if caught else ""
    _step(args, 2, f"conditions: E = {mat.young_pa / 1e3:.3g} kPa, "
             f"h = {mat.thickness_m * 1e6:.3g} um, "
             f"a = {mat.radius_m * 1e3:.3g} mm, eta = {fluid.viscosity_pa_s:g} Pa s, "
             f"shear rate {cond.shear_rate_per_s:g} 1/s -> E_V = {cond.ev:.3g}, "
             f"Ca = {cond.ca:.3g}, Re = {cond.reynolds:.2g}{re_note}")

    # 3. simulate --------------------------------------------------------------------
    t0 = time.perf_counter()
    span = float(np.nanmax(exp_df.loc[ok, "strain"]))
    params = cond.sheet_params()
    cfg = SimConfig(n_rings=args.n_rings, t_end=args.transient + span, dt=1e-3,
                    integrator="rkc", tol=args.tol, perturbation="c-shape", amplitude=0.1,
                    save_every=0.25)
    mesh = disk_mesh(cfg.n_rings)
    h5 = out / "simulation.h5"
    try:
        res = simulate_to_file(params, cfg, h5, mesh=mesh, overwrite=True,
                               progress=not args.quiet, extra_attrs={"source": "sheetlab demo"})
    except SimulationBlowup as exc:
        raise UsageError(f"the demo simulation failed: {exc}") from None
    _step(args, 3, f"simulate: E_V = {params.ev:.3g}, Ca = {params.ca:.3g}, "
             f"n_rings = {cfg.n_rings} "
             f"({mesh.n_nodes} nodes), RKC tol {cfg.tol:g}, C-shape start dz0 = 0.1 a, "
             f"{cfg.t_end:.1f} strain units ({args.transient:g} transient) in "
             f"{time.perf_counter() - t0:.1f} s, {res.integrator['n_rhs']} rhs evaluations "
             f"-> {final / h5.name}")

    # 4. compare ---------------------------------------------------------------------
    sim_df = load_sim_kappa(h5, laser_angle_deg=float(meta["laser_angle_deg"]))
    sim_df["strain"] = sim_df["strain"] - args.transient
    sim_df = sim_df[sim_df["strain"] >= 0].reset_index(drop=True)
    c = compare(exp_df, sim_df)
    ax = new_axes(figsize=(7.5, 4.2))
    plot_kappa_overlay(exp_df, sim_df, comparison=c, ax=ax)
    ax.set_title(f"sheetlab demo, E_V = {cond.ev:.3g}, Ca = {cond.ca:.2g}: {ax.get_title()}",
                 fontsize=9)
    pngs = save_figure(ax.figure, out / "report")
    traj = read_trajectory(h5)
    keys = ["delta_z", "kappa_y", "gaussian_curvature", "area_ratio", "normal_z"]
    axes = plot_observables(traj["t"], {k: traj["observables"][k] for k in keys})
    save_figure(axes[0].figure, out / "simulation_observables")
    record = {"sheetlab_version": __version__, "sample": str(sample.resolve()),
               "conditions": cond.as_dict(),
               "simulation": {**cfg.as_dict(), "ev": params.ev, "ca": params.ca,
                              "transient_strain": args.transient, "wall_s": res.wall_s,
                              "integrator": res.integrator},
               "extract": {"frames": int(len(exp_df)), "measured": int(ok.sum()),
                           "flagged": {str(k): int(v) for k, v in flagged.items()}},
               "comparison": c.to_dict()}
    js = write_json_atomic(out / "summary.json", record)
    pe, ps = c.period_exp, c.period_sim
    fmt = lambda p: f"{p.period:.3g} +- {p.period_err:.2g}" if p.ok else f"none ({p.reason})"
    _step(args, 4, f"compare: period (strain units) experiment {fmt(pe)}, simulation {fmt(ps)}, "
             f"ratio sim/exp {c.period_ratio:.3f}; amplitude ratio {c.amplitude_ratio:.3f}; "
             f"phase-aligned RMS difference of a*kappa {c.rms_difference:.3f} "
             f"-> {final / pngs[0].name}, {final / js.name}")
    return (f"period ratio sim/exp {c.period_ratio:.3f}, amplitude ratio "
            f"{c.amplitude_ratio:.3f}")
