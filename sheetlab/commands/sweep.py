"""``sheetlab sweep``: a bifurcation sweep (E_V x perturbation) on a process pool or Dask.

The cases come from a specification file (``sheetlab sweep SPEC.toml``, see
:mod:`sheetlab.sweep_spec`) or from the flags (``--ev ... --amplitude ...``).
Each case runs :func:`sheetlab.sweep.run_case` in a spawn-started worker with one
numba thread (``--scheduler local`` / ``tcp://HOST:PORT``: on Dask workers); the
reduced records (late amplitude, period, tilt, regime, status) go to a CSV
table, rewritten atomically after every case. An existing ``--out`` is refused
unless ``--resume`` (finished rows are kept, the rest run) or ``--overwrite``
(start afresh). ``--plot`` draws max |a kappa| against E_V (the paper's Fig. 2d).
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
    jobs_flag,
    positive,
    summary,
)
from ..errors import UsageError
from ._fidelity import add_fidelity_flags, fidelity_choice

HELP = "run a sweep over E_V (and perturbation amplitudes/seeds) and tabulate the regimes"


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("sweep", help=HELP, description=HELP)
    p.add_argument("spec", nargs="?", default=None,
                   help="sweep specification (.toml); without it the flags below set the grid")
    p.add_argument("--ev", type=float_list, default=None, help="E_V values, e.g. 5,14,24,47")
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
    p.add_argument("--jobs", type=jobs_flag(), default=None,
                   help="worker processes (default: one per core, at most one per case)")
    p.add_argument("--scheduler", default=None,
                   help="run on Dask: 'local' (a LocalCluster of --jobs one-thread workers) or "
                        "the address tcp://HOST:PORT of a running scheduler (needs the 'dist' "
                        "extra)")
    p.add_argument("--out", required=True, help="output table (.csv)")
    p.add_argument("--plot", action="store_true", help="also write <out>.png/.pdf (Fig. 2d)")
    p.add_argument("--resume", action="store_true",
                   help="continue an existing table: keep its finished rows, run the rest")
    p.add_argument("--force-large", action="store_true",
                   help="run even when a case or the whole sweep is past the size limits")
    add_fidelity_flags(p)
    add_common_flags(p, writes=True)
    return p


_FLAG_DEFAULTS = dict(ca=0.01, perturbation="c-shape", amplitude=[0.1], seed=[0], n_rings=8,
                      t_end=800.0, tol=1e-3, save_every=0.5)


def _cases(args):
    from ..sweep import SweepCase
    from ..sweep_spec import load_sweep_spec

    if args.spec is not None:
        given = [k for k, v in _FLAG_DEFAULTS.items() if getattr(args, k) != v]
        if args.fidelity is not None:
            raise UsageError("--fidelity cannot be combined with a spec file (give the spec "
                             "a [fidelity] table)")
        if args.ev is not None or given:
            names = (["--ev"] if args.ev is not None else []) + \
                [f"--{k.replace('_', '-')}" for k in given]
            raise UsageError(f"{', '.join(names)} cannot be combined with a spec file "
                             "(set them in the spec)")
        try:
            return load_sweep_spec(args.spec).cases()
        except ValueError as exc:
            raise UsageError(str(exc)) from None
    if args.ev is None:
        raise UsageError("give a spec file or --ev")
    from sim.hydro import EPSILON_OVER_H

    from ..sweep import MAX_CASES

    n = len(args.ev) * len(args.amplitude) * len(args.seed)
    if n > MAX_CASES:
        raise UsageError(f"--ev, --amplitude and --seed make {n:,} cases (limit {MAX_CASES:,})")
    choice = fidelity_choice(args, eps_over_h=EPSILON_OVER_H,
                             given={"--n-rings": args.n_rings != _FLAG_DEFAULTS["n_rings"],
                                    "--tol": args.tol != _FLAG_DEFAULTS["tol"]})
    fid = {} if choice is None else dict(n_rings=choice.n_rings, tol=choice.tol,
                                         precision=choice.precision, fidelity=choice.record())
    return [SweepCase(**{**dict(ev=ev, ca=args.ca, perturbation=args.perturbation,
                                amplitude=amp, seed=seed, n_rings=args.n_rings,
                                t_end=args.t_end, integrator="rkc", tol=args.tol,
                                save_every=args.save_every), **fid})
            for ev in args.ev for amp in args.amplitude for seed in args.seed]


def run(args) -> int:
    import contextlib

    from ..sweep import dask_executor, run_sweep

    out = Path(args.out)
    if out.suffix.lower() != ".csv":
        raise UsageError(f"--out must be a .csv table, got {str(out)!r}")
    if args.resume and args.overwrite:
        raise UsageError("--resume and --overwrite exclude each other")
    figures = [out.with_suffix(".png"), out.with_suffix(".pdf")] if args.plot else []
    check_outputs([out, *figures], overwrite=args.overwrite or args.resume)
    cases = _cases(args)
    from ..sweep import check_sweep_cost

    check_sweep_cost(cases, None if getattr(args, "force_large", False) else "default")
    if out.exists() and args.overwrite:
        out.unlink()
    with contextlib.ExitStack() as stack:
        executor = None
        if args.scheduler is not None:
            try:
                executor = stack.enter_context(dask_executor(args.scheduler,
                                                             n_workers=args.jobs))
            except (ValueError, ImportError, OSError) as exc:
                raise UsageError(f"--scheduler: {exc}") from None
        try:
            table = run_sweep(cases, executor=executor, max_workers=args.jobs,
                              progress=not args.quiet, csv_path=out, resume=True)
        except ValueError as exc:
            raise UsageError(f"{exc} (use --overwrite to replace it)") from None
    if args.plot:
        from .._atomic import atomic_outputs
        from ..plots import new_axes, plot_kappa_max_vs_ev

        df = table.rename(columns={"a_kappa_max_late": "a_kappa_max"})
        df["flapping"] = df["regime"] == "flapping"
        ax = new_axes()
        plot_kappa_max_vs_ev(df, ax=ax)
        ax.set_title(f"{out.stem}: {len(df)} runs", fontsize=9)
        with atomic_outputs(figures) as tmps:
            ax.figure.savefig(tmps[0], format="png", dpi=150)
            ax.figure.savefig(tmps[1], format="pdf")
    done = (table["status"] == "complete").sum()
    counts = table["regime"].value_counts()
    regimes = ", ".join(f"{n} {r}" for r, n in counts.items())
    fid = cases[0].fidelity if cases else ""
    summary("sweep", f"{len(table)} cases, {done} complete ({regimes}) -> {out}"
            + (f" and {out.with_suffix('.png')}" if args.plot else "")
            + (f"; fidelity {fid.split(';')[0]}" if fid else ""))
    return 0
