"""``sheetlab experiment``: one experiment file -> extract, conditions, matching simulation,
comparison, report (a thin shell over :func:`sheetlab.pipeline.run_experiment`)."""

from __future__ import annotations

import argparse

from .._cli_common import add_common_flags, info, output_dir, summary
from ..errors import UsageError

HELP = ("run an experiment file (TOML): footage -> kappa table -> conditions -> matching "
        "simulation -> comparison -> report")


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("experiment", help=HELP, description=HELP + ". Each stage's product "
                       "is kept in DIR/stages under a key of its settings: --resume reuses "
                       "the unchanged ones, so a changed setting reruns only what depends on "
                       "it. The file's format: sheetlab.experiment_spec (an example: "
                       "data_samples/flapping_sample_experiment.toml).")
    p.add_argument("spec", metavar="EXP.toml", help="the experiment file")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--resume", action="store_true",
                   help="reuse the stages of an earlier run in DIR whose settings are unchanged")
    add_common_flags(p, writes=True)
    return p


def run(args) -> int:
    from ..experiment_spec import load_experiment
    from ..pipeline import run_experiment

    spec = load_experiment(args.spec)  # before any work: a bad file is one line, exit 2
    if args.resume and args.overwrite:
        raise UsageError("--resume and --overwrite exclude each other (--overwrite reruns "
                         "every stage)")
    from .._atomic import atomic_dir

    final = output_dir(args.out, overwrite=args.overwrite or args.resume, create=False)
    log = lambda s: info(args, f"sheetlab experiment: {s}")
    if args.resume:  # in place: each stage folder and each report file is written whole
        res = run_experiment(spec, final, resume=True, progress=not args.quiet, log=log)
    else:  # a fresh run: the whole folder, or nothing
        with atomic_dir(final) as tmp:
            res = run_experiment(spec, tmp, resume=False, progress=not args.quiet, log=log)
    for n in res.conditions.notes:
        info(args, f"sheetlab experiment: note: {n}")
    c = res.comparison
    ratio = (f"period ratio sim/exp {c.period_ratio:.3f} +- {c.period_ratio_err:.2g}"
             if c.period_ratio == c.period_ratio else
             f"no period ratio ({'; '.join(c.notes)})")
    reused = [s.name for s in res.stages if not s.ran]
    summary("experiment", f"E_V = {res.conditions.ev}, Ca = {res.conditions.ca.value:.3g}; "
            f"{ratio}; RMS amplitude ratio {c.amplitude_ratio:.3f} +- "
            f"{c.amplitude_ratio_err:.2g}; stages run: {', '.join(res.ran) or 'none'}"
            + (f" (reused: {', '.join(reused)})" if reused else "")
            + f" -> {final / 'report.png'}, {final / 'summary.json'}")
    return 0
