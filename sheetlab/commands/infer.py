"""``sheetlab infer``: an experiment's kappa table -> the posterior over E_V (and Ca), K_B and G.

The forward model is a cached library of simulations (:mod:`sheetlab.simlibrary`,
``--library``; missing runs are computed on the local pool, ``--jobs``, or on
Dask, ``--scheduler``). Writes ``posterior.csv`` (the grid), ``summary.json``
(the answer, the features, the fidelity and the model error) and ``infer.png``
(the record against the best and edge library runs; the posterior) into ``--out``.
"""

from __future__ import annotations

import argparse
import math
import re

from .._cli_common import (
    add_common_flags,
    float_list,
    in_range,
    info,
    int_at_least,
    laser_angle,
    nonnegative,
    output_dir,
    summary,
)
from ..errors import UsageError

HELP = "infer E_V (and Ca, K_B, G) from an experiment's kappa table"

_PM = re.compile(r"^\s*([^+:±]+?)\s*(?:(?:\+-|\+/-|±|:)\s*([^%]+?)\s*(%)?)?\s*$")


def value_error(name: str, lo: float = 1e-12, hi: float = 1e12):
    """Argparse type: ``VALUE`` or ``VALUE+-SIGMA`` (also ``±``, or ``SIGMA%`` of the value)."""
    def conv(text: str):
        m = _PM.match(text)
        try:
            v = float(m.group(1)) if m else math.nan
            s = float(m.group(2)) if m and m.group(2) else 0.0
        except ValueError:
            v = math.nan
        if not (math.isfinite(v) and lo <= v <= hi and math.isfinite(s) and s >= 0):
            raise argparse.ArgumentTypeError(f"{name} must be VALUE or VALUE+-SIGMA with VALUE "
                                             f"in [{lo:g}, {hi:g}], got {text!r}")
        if m.group(3):
            s = s / 100.0 * v
        return (v, s)
    return conv


def ca_value(text: str):
    if text.strip().lower() == "free":
        return None
    return in_range("--ca", 1e-5, 10.0)(text)


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("infer", help=HELP, description=HELP)
    p.add_argument("table", metavar="KAPPA_TABLE",
                   help="kappa table CSV (strain or time_s; a_kappa or kappa_per_m; ok honoured)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--ca", type=ca_value, default=0.01,
                   help="capillary number of the experiment, or 'free' for the joint posterior "
                        "over (E_V, Ca) (default 0.01)")
    p.add_argument("--radius-mm", type=value_error("--radius-mm", 1e-3, 1e4), default=None,
                   help="disk radius a, mm, as VALUE or VALUE+-SIGMA (reads kappa_per_m; with "
                        "--shear-rate and --viscosity gives K_B and G)")
    p.add_argument("--shear-rate", type=value_error("--shear-rate", 1e-9, 1e6), default=None,
                   help="shear rate, 1/s, VALUE or VALUE+-SIGMA (reads time_s)")
    p.add_argument("--viscosity", type=value_error("--viscosity", 1e-9, 1e9), default=None,
                   help="fluid viscosity, Pa s, VALUE or VALUE+-SIGMA")
    p.add_argument("--thickness-um", type=value_error("--thickness-um", 1e-6, 1e7), default=None,
                   help="sheet thickness, micrometres, VALUE or VALUE+-SIGMA (adds Young's "
                        "modulus)")
    p.add_argument("--poisson", type=in_range("--poisson", -0.999, 0.5), default=0.5,
                   help="Poisson ratio for Young's modulus (default 0.5)")
    p.add_argument("--laser-angle", type=laser_angle(), default=45.0,
                   help="laser sheet angle of the record, degrees: the simulations are read "
                        "through the same sheet (default 45)")
    p.add_argument("--level", type=in_range("--level", 0.5, 0.999), default=0.9,
                   help="credible level of the intervals (default 0.9)")
    p.add_argument("--t-min", type=nonnegative("--t-min"), default=None,
                   help="use the record from this strain on (drop a start-up transient)")
    p.add_argument("--t-max", type=nonnegative("--t-max"), default=None,
                   help="use the record up to this strain")
    p.add_argument("--features", default=None,
                   help="comma-separated features for the likelihood (default "
                        "period,a1,h3_re,h3_im,mean)")
    p.add_argument("--model-error-scale", type=nonnegative("--model-error-scale"), default=3.0,
                   help="discretization error = this times the n_rings 8 vs 12 difference "
                        "(default 3: the coarse mesh's error against the continuum)")
    p.add_argument("--library", default=None, metavar="DIR",
                   help="simulation cache (default $SHEETLAB_LIBRARY or "
                        "~/.cache/sheetlab/simlibrary)")
    p.add_argument("--ev-grid", type=float_list, default=None,
                   help="library E_V values (default 10,12,14,16,18,21,24,28,33,39,46,54)")
    p.add_argument("--ca-grid", type=float_list, default=None,
                   help="library Ca values for --ca free (default 0.005,0.01,0.02)")
    p.add_argument("--n-rings", type=int_at_least("--n-rings", 2), default=8,
                   help="library mesh (default 8, the documented fidelity for period and "
                        "amplitude)")
    p.add_argument("--check-n-rings", type=int_at_least("--check-n-rings", 2), default=12,
                   help="finer mesh of the model-error check (default 12)")
    p.add_argument("--t-end", type=in_range("--t-end", 90.0, 1e5), default=200.0,
                   help="strain units per library run (default 200)")
    p.add_argument("--save-every", type=in_range("--save-every", 0.01, 5.0), default=0.25,
                   help="strain units between a library run's frames (default 0.25)")
    p.add_argument("--jobs", type=int_at_least("--jobs", 1), default=1,
                   help="worker processes for missing simulations (default 1)")
    p.add_argument("--scheduler", default=None,
                   help="run missing simulations on Dask: 'local' or tcp://HOST:PORT "
                        "(needs the 'dist' extra)")
    add_common_flags(p, writes=True)
    return p


def run(args) -> int:
    import contextlib

    from .._atomic import atomic_dir, write_json_atomic
    from ..compare import load_kappa_table
    from ..infer import DEFAULT_FEATURES, LibraryDesign, PhysicalConditions, infer
    from ..infer_plot import library_curves, plot_posterior, plot_record_vs_runs
    from ..plots import new_axes, save_figure
    from ..simlibrary import SimLibrary
    from ..sweep import dask_executor

    final = output_dir(args.out, overwrite=args.overwrite, create=False)
    df = load_kappa_table(args.table)
    names = tuple(f.strip() for f in args.features.split(",") if f.strip()) \
        if args.features else DEFAULT_FEATURES
    kw = {}
    if args.ev_grid:
        kw["ev_grid"] = tuple(args.ev_grid)
    if args.ca_grid:
        kw["ca_grid"] = tuple(args.ca_grid)
    try:
        design = LibraryDesign(n_rings=args.n_rings, check_n_rings=args.check_n_rings,
                               t_end=args.t_end, save_every=args.save_every,
                               laser_angle_deg=args.laser_angle, **kw)
        library = SimLibrary(args.library)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    cond = None
    if args.radius_mm and args.shear_rate and args.viscosity:
        r = args.radius_mm
        h = args.thickness_um
        cond = PhysicalConditions(radius_m=(r[0] * 1e-3, r[1] * 1e-3),
                                  shear_rate_per_s=args.shear_rate,
                                  viscosity_pa_s=args.viscosity,
                                  thickness_m=None if h is None else (h[0] * 1e-6, h[1] * 1e-6),
                                  poisson=args.poisson)
    with contextlib.ExitStack() as stack:
        executor = None
        if args.scheduler is not None:
            try:
                executor = stack.enter_context(dask_executor(args.scheduler, n_workers=args.jobs))
            except (ValueError, ImportError, OSError) as exc:
                raise UsageError(f"--scheduler: {exc}") from None
        try:
            res = infer(df, ca=args.ca, library=library, design=design, names=names,
                        level=args.level, model_error_scale=args.model_error_scale,
                        conditions=cond,
                        shear_rate_per_s=args.shear_rate[0] if args.shear_rate else None,
                        radius_m=args.radius_mm[0] * 1e-3 if args.radius_mm else None,
                        t_min=args.t_min, t_max=args.t_max, executor=executor,
                        max_workers=args.jobs, progress=not args.quiet)
        except ValueError as exc:
            raise UsageError(f"{args.table}: {exc}" if not str(exc).startswith("table")
                             else f"{args.table}{str(exc)[5:]}") from None
    info(args, f"infer: {res.n_simulations} simulations behind the answer")
    from ..infer import series_from_table

    x, y, _ = series_from_table(df, shear_rate_per_s=args.shear_rate[0] if args.shear_rate
                                else None, radius_m=args.radius_mm[0] * 1e-3 if args.radius_mm
                                else None, t_min=args.t_min, t_max=args.t_max)
    axes = new_axes(1, 2, figsize=(11, 3.8), width_ratios=[2.2, 1])
    plot_record_vs_runs(x, y, library_curves(res, library, design), ax=axes[0, 0]
                        if axes.ndim == 2 else axes[0])
    plot_posterior(res, ax=axes[0, 1] if axes.ndim == 2 else axes[1])
    record = {"table": str(args.table), "laser_angle_deg": args.laser_angle,
              "library": str(library.root), "result": res.to_dict()}
    with atomic_dir(final) as out:
        if res.posterior is not None:
            res.posterior.table().to_csv(out / "posterior.csv", index=False)
        res.library.to_csv(out / "library.csv", index=False)
        write_json_atomic(out / "summary.json", record)
        fig = axes.flat[0].figure
        save_figure(fig, out / "infer")
    summary("infer", f"{res.summary()} ({res.n_simulations} simulations, n_rings "
            f"{design.n_rings}) -> {final}")
    return 0
