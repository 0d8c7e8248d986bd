"""``sheetlab sweep``: a bifurcation sweep (E_V x perturbation) on a process pool.

Each case runs :func:`sheetlab.sweep.run_case` in a spawn-started worker with one
numba thread; the reduced records (late amplitude, period, tilt, status) go to a
CSV table, and ``--plot`` draws max |a kappa| against E_V with the
experimental flapping band (the paper's Fig. 2d). A Dask cluster is used from
Python: ``run_sweep(cases, executor=Client(...).get_executor())``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import UsageError

HELP = "run a sweep over E_V (and perturbation amplitudes/seeds) and tabulate the regimes"


def _floats(text: str) -> list[float]:
    try:
        vals = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") \
            from None
    if not vals:
        raise argparse.ArgumentTypeError("expected at least one number")
    return vals


def _ints(text: str) -> list[int]:
    try:
        return [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") \
            from None


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("sweep", help=HELP, description=HELP)
    p.add_argument("--ev", type=_floats, required=True, help="E_V values, e.g. 5,14,24,47")
    p.add_argument("--ca", type=float, default=0.01, help="capillary number (default 0.01)")
    p.add_argument("--perturbation", choices=("c-shape", "random", "flat"), default="c-shape")
    p.add_argument("--amplitude", type=_floats, default=[0.1],
                   help="perturbation amplitudes (comma-separated, default 0.1)")
    p.add_argument("--seed", type=_ints, default=[0], help="seeds (comma-separated, default 0)")
    p.add_argument("--n-rings", type=int, default=8, help="mesh rings (default 8)")
    p.add_argument("--t-end", type=float, default=800.0,
                   help="strain units per case (default 800, as in the paper)")
    p.add_argument("--tol", type=float, default=1e-3, help="RKC tolerance (default 1e-3)")
    p.add_argument("--save-every", type=float, default=0.5, help="strain units between frames")
    p.add_argument("--jobs", type=int, default=None,
                   help="worker processes (default: one per core, at most one per case)")
    p.add_argument("--out", required=True, help="output table (.csv)")
    p.add_argument("--plot", action="store_true", help="also write <out>.png/.pdf (Fig. 2d)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing table")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def run(args) -> int:
    from ..sweep import SweepCase, run_sweep
    from ..trajectory_file import check_writable

    out = Path(args.out)
    if out.suffix.lower() != ".csv":
        raise UsageError(f"--out must be a .csv table, got {str(out)!r}")
    check_writable(out, overwrite=args.overwrite)
    if args.jobs is not None and args.jobs < 1:
        raise UsageError(f"--jobs must be >= 1, got {args.jobs}")
    cases = [SweepCase(ev=ev, ca=args.ca, perturbation=args.perturbation, amplitude=amp,
                       seed=seed, n_rings=args.n_rings, t_end=args.t_end, integrator="rkc",
                       tol=args.tol, save_every=args.save_every)
             for ev in args.ev for amp in args.amplitude for seed in args.seed]
    table = run_sweep(cases, max_workers=args.jobs, progress=not args.quiet, csv_path=out)
    if args.plot:
        from ..plots import new_axes, plot_kappa_max_vs_ev, save_figure

        df = table.rename(columns={"a_kappa_max_late": "a_kappa_max"})
        df["flapping"] = df["period_ok"].astype(bool)
        ax = new_axes()
        plot_kappa_max_vs_ev(df, ax=ax)
        ax.set_title(f"Ca = {args.ca:g}, {args.perturbation}, n_rings = {args.n_rings}, "
                     f"{args.t_end:g} strain units", fontsize=9)
        save_figure(ax.figure, out.with_suffix(""))
    done = (table["status"] == "complete").sum()
    periodic = table["period_ok"].astype(bool).sum()
    print(f"sheetlab sweep: {len(table)} cases, {done} complete, {periodic} periodic over the "
          f"last half -> {out}" + (f" and {out.with_suffix('.png')}" if args.plot else ""))
    return 0
