"""``sheetlab demo``: the whole toolkit on the bundled sample, in a few minutes.

A thin shell over :func:`sheetlab.pipeline.run_experiment` with the experiment of
the sample description (:func:`sheetlab.pipeline.sample_experiment`): extract
the kappa(t) table from the bundled synthetic video, turn the sample's physical
conditions into E_V, Ca, Re, simulate the matching disk at the documented
fidelity (docs/results.md, "Fidelity"), measure it with the same laser sheet
and fit, compare and write the report. When the sample names a ground-truth
table (``truth``), the extracted curvature is checked against it.
"""

from __future__ import annotations

import argparse
import time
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
from ..experiment_spec import DEMO_FIDELITY

HELP = "run extract -> conditions -> simulate -> compare on the bundled sample"

#: The bundled sample: package data (sheetlab/data/, made by
#: data_samples/make_sample_video.py), found through importlib.resources so the
#: demo runs after a regular install from any folder.
SAMPLE_NAME = "flapping_sample.json"

#: The documented fidelity (docs/results.md, "Fidelity"): the cheapest that keeps the
#: flapping period and max |a kappa| within 3 % of the finest run.
DEMO_N_RINGS = DEMO_FIDELITY["n_rings"]
DEMO_TOL = DEMO_FIDELITY["tol"]
#: Strain units simulated before the comparison window (the C-shape start
#: settles into flapping within about one period).
DEMO_TRANSIENT = 15.0


def sample_path() -> Path:
    """The bundled sample description (a file of the installed package)."""
    return Path(str(resources.files("sheetlab") / "data" / SAMPLE_NAME))


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("demo", help=HELP, description=HELP)
    p.add_argument("--out", default="demo_out", metavar="DIR",
                   help="output folder (default demo_out)")
    p.add_argument("--sample", default=None, metavar="JSON",
                   help="sample description (video, calibration, material, fluid; "
                   "default: the bundled sample)")
    p.add_argument("--n-rings", type=ranged("n_rings"), default=DEMO_N_RINGS,
                   help=f"simulation mesh rings (default {DEMO_N_RINGS}, the fidelity "
                   "chosen in docs/results.md)")
    p.add_argument("--tol", type=in_range("--tol", 1e-12, 1.0), default=DEMO_TOL,
                   help=f"RKC error tolerance (default {DEMO_TOL:g})")
    p.add_argument("--transient", type=at_most("--transient", nonnegative("--transient"), 1e3),
                   default=DEMO_TRANSIENT,
                   help=f"strain units simulated before the comparison window "
                   f"(default {DEMO_TRANSIENT:g})")
    add_common_flags(p, writes=True)
    return p


def _truth_check(exp_df, truth_path: Path) -> str:
    """The extracted a*kappa against the sample's ground truth, in words."""
    import numpy as np
    import pandas as pd

    tr = pd.read_csv(truth_path)
    m = exp_df.merge(tr, on="frame", suffixes=("", "_true"))
    m = m[m["ok"].astype(bool) & m["ok_true"].astype(bool)]
    msg = ""
    # a_kappa_line: what a perfect camera reads with the same whole-line fit;
    # a_kappa (centre curvature) differs from it by the laser method's own bias
    for col, what in (("a_kappa_line", "the exact laser line"),
                      ("a_kappa_true", "the centre curvature")):
        if col in m and len(m):
            err = (m["a_kappa"] - m[col]).to_numpy(float)
            msg += (f"; a*kappa against {what}: RMS error {np.sqrt(np.mean(err ** 2)):.4f}, "
                    f"max {np.abs(err).max():.4f}")
    return msg


def run(args) -> int:
    import json

    from ..pipeline import run_experiment, sample_experiment

    sample = Path(args.sample) if args.sample else sample_path()
    spec = sample_experiment(sample, n_rings=args.n_rings, tol=args.tol,
                             transient=args.transient)
    from .._atomic import atomic_dir

    final = output_dir(args.out, overwrite=args.overwrite, create=False)
    t0 = time.perf_counter()
    with atomic_dir(final) as tmp:  # the whole folder, or nothing
        res = run_experiment(spec, tmp, resume=False, progress=not args.quiet,
                             log=lambda s: info(args, f"sheetlab demo: {s}"))
        exp_df = res.table("experiment")
    meta = json.loads(sample.read_text())
    truth = meta.get("truth")
    if isinstance(truth, str) and truth and (sample.parent / truth).is_file():
        info(args, "sheetlab demo: extract" + _truth_check(exp_df, sample.parent / truth))
    for n in res.conditions.notes:
        info(args, f"sheetlab demo: note: {n}")
    c, cond = res.comparison, res.conditions
    summary("demo", f"done in {time.perf_counter() - t0:.0f} s; E_V = {cond.ev.value:.3g}, "
            f"Ca = {cond.ca.value:.3g}; period ratio sim/exp {c.period_ratio:.3f} +- "
            f"{c.period_ratio_err:.2g}, amplitude ratio {c.amplitude_ratio:.3f} +- "
            f"{c.amplitude_ratio_err:.2g} -> {final}/")
    return 0
