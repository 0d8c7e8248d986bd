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

from .._cli_common import (
    add_common_flags,
    check_outputs,
    float_list,
    int_at_least,
    int_list,
    positive,
    summary,
)
from ..errors import UsageError

HELP = "run a sweep over E_V (and perturbation amplitudes/seeds) and tabulate the regimes"


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("sweep", help=HELP, description=HELP)
    p.add_argument("--ev", type=float_list, required=True, help="E_V values, e.g. 5,14,24,47")
    p.add_argument("--ca", type=positive("--ca"), default=0.01,
                   help="capillary number (default 0.01)")
    p.add_argument("--perturbation", choices=("c-shape", "random", "flat"), default="c-shape")
    p.add_argument("--amplitude", type=float_list, default=[0.1],
                   help="perturbation amplitudes (comma-separated, default 0.1)")
    p.add_argument("--seed", type=int_list, default=[0], help="seeds (comma-separated, default 0)")
    p.add_argument("--n-rings", type=int_at_least("--n-rings", 2), default=8,
                   help="mesh rings (default 8)")
    p.add_argument("--t-end", type=positive("--t-end"), default=800.0,
                   help="strain units per case (default 800, as in the paper)")
    p.add_argument("--tol", type=positive("--tol"), default=1e-3,
                   help="RKC tolerance (default 1e-3)")
    p.add_argument("--save-every", type=positive("--save-every"), default=0.5,
                   help="strain units between frames")
    p.add_argument("--jobs", type=int_at_least("--jobs", 1), default=None,
                   help="worker processes (default: one per core, at most one per case)")
    p.add_argument("--out", required=True, help="output table (.csv)")
    p.add_argument("--plot", action="store_true", help="also write <out>.png/.pdf (Fig. 2d)")
    add_common_flags(p, writes=True)
    return p


def run(args) -> int:
    from .._atomic import atomic_outputs
    from ..sweep import SweepCase, run_sweep

    out = Path(args.out)
    if out.suffix.lower() != ".csv":
        raise UsageError(f"--out must be a .csv table, got {str(out)!r}")
    figures = [out.with_suffix(".png"), out.with_suffix(".pdf")] if args.plot else []
    check_outputs([out, *figures], overwrite=args.overwrite)
    cases = [SweepCase(ev=ev, ca=args.ca, perturbation=args.perturbation, amplitude=amp,
                       seed=seed, n_rings=args.n_rings, t_end=args.t_end, integrator="rkc",
                       tol=args.tol, save_every=args.save_every)
             for ev in args.ev for amp in args.amplitude for seed in args.seed]
    table = run_sweep(cases, max_workers=args.jobs, progress=not args.quiet)
    with atomic_outputs([out, *figures]) as tmps:  # the table and its figure, or nothing
        table.to_csv(tmps[0], index=False)
        if args.plot:
            from ..plots import new_axes, plot_kappa_max_vs_ev

            df = table.rename(columns={"a_kappa_max_late": "a_kappa_max"})
            df["flapping"] = df["period_ok"].astype(bool)
            ax = new_axes()
            plot_kappa_max_vs_ev(df, ax=ax)
            ax.set_title(f"Ca = {args.ca:g}, {args.perturbation}, n_rings = {args.n_rings}, "
                         f"{args.t_end:g} strain units", fontsize=9)
            ax.figure.savefig(tmps[1], format="png", dpi=150)
            ax.figure.savefig(tmps[2], format="pdf")
    done = (table["status"] == "complete").sum()
    periodic = table["period_ok"].astype(bool).sum()
    summary("sweep", f"{len(table)} cases, {done} complete, {periodic} periodic over the "
          f"last half -> {out}" + (f" and {out.with_suffix('.png')}" if args.plot else ""))
    return 0
