"""``sheetlab stability``: Floquet stability of the rolling flat disk over E_V.

Writes into ``--out DIR``: ``stability.csv`` (one row per E_V and mode),
``thresholds.csv`` (where each mode turns unstable), ``modes.npz`` (leading
mode shapes), ``stability.png`` (growth rates against E_V) and
``modes.png`` (the shapes of M1-M3 just above their thresholds, as the
paper's Fig. 3b). An existing output folder is refused unless ``--resume``
(its table's E_V are skipped, the cached base state reused) or ``--overwrite``
(start afresh).
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

import numpy as np

from .._cli_common import add_common_flags, info, int_at_least, output_dir, positive, summary
from ..errors import UsageError
from ._fidelity import add_fidelity_flags, fidelity_choice

HELP = "Floquet stability of the rolling disk: growth rates, thresholds and mode shapes"


#: Most E_V values one command takes (each is a Floquet computation of seconds to minutes).
MAX_EV_VALUES = 10_000
#: Seconds per step and per N**3 (an LU per step of the out-of-plane map), and per N**2 for
#: the base state, from the cost table of docs/performance.md ("Floquet stability: cost",
#: n_rings 24 on a shared 2-core machine): an upper bound, not a promise.
_SECONDS_PER_STEP_N3 = 1.3e-10
_SECONDS_BASE_PER_N2 = 2.5e-4
#: Work refused without --force-large: estimated seconds of all E_V, and memory.
MAX_SECONDS = 7 * 24 * 3600.0
MAX_MEMORY_BYTES = 8 * 2**30


def estimate(n_ev: int, n_rings: int, steps: int, *, sectors: int = 1) -> tuple[float, float]:
    """Estimated seconds and peak bytes of a stability run on a ring mesh of ``n_rings``.

    Per E_V ``steps * sectors`` factorizations of (N, N) matrices, kept for the
    eigensolver (N nodes: the map acts on the out-of-plane displacements), and
    one base state of N nodes.
    """
    n = float(1 + 4 * n_rings * (n_rings + 1))
    k = steps * sectors
    return (n_ev * k * n ** 3 * _SECONDS_PER_STEP_N3 + n ** 2 * _SECONDS_BASE_PER_N2,
            (k + 6) * n ** 2 * 8)


def _ev_list(text: str) -> list[float]:
    """``a:b:step`` (inclusive) or comma-separated numbers."""
    try:
        if ":" in text:
            a, b, s = (float(v) for v in text.split(":"))
            if not (s > 0 and b >= a):
                raise ValueError
            count = (b - a) / s + 1
            if not np.isfinite(count) or count > MAX_EV_VALUES:
                raise argparse.ArgumentTypeError(
                    f"--ev {text} makes {count:.3g} values (limit {MAX_EV_VALUES:,})")
            vals = list(np.round(np.arange(a, b + 0.5 * s, s), 9))
        else:
            vals = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected START:STOP:STEP or comma-separated numbers, got {text!r}") from None
    if not vals or not all(np.isfinite(v) and v > 0 for v in vals):
        raise argparse.ArgumentTypeError(f"E_V values must be finite and > 0, got {text!r}")
    if len(vals) > MAX_EV_VALUES:
        raise argparse.ArgumentTypeError(f"--ev gives {len(vals)} values (limit "
                                         f"{MAX_EV_VALUES:,})")
    return [float(v) for v in vals]


def _poisson(text: str) -> float:
    try:
        nu = float(text)
    except ValueError:
        nu = float("nan")
    if not (np.isfinite(nu) and -1.0 < nu <= 0.5):
        raise argparse.ArgumentTypeError(f"--bending-poisson must be in (-1, 0.5], got {text!r}")
    return nu


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("stability", help=HELP, description=HELP)
    p.add_argument("--ev", type=_ev_list, required=True,
                   help="E_V values: START:STOP:STEP (inclusive) or a comma list")
    p.add_argument("--n-rings", type=int_at_least("--n-rings", 2, 200), default=12,
                   help="disk mesh rings (default 12)")
    p.add_argument("--ca", type=positive("--ca"), default=0.01,
                   help="capillary number (default 0.01)")
    p.add_argument("--modes", type=int_at_least("--modes", 1), default=6,
                   help="modes per E_V, 1..20 (default 6)")
    p.add_argument("--steps", type=int_at_least("--steps", 1, 4096), default=16,
                   help="exponential-midpoint steps per T/8 (default 16)")
    p.add_argument("--eps-over-h", type=positive("--eps-over-h"), default=0.4,
                   help="Stokeslet regularization over the mean edge length (default 0.4)")
    p.add_argument("--propagator", choices=("rational", "dense"), default="rational",
                   help="each step's exponential: 'rational' (an LU per step, default) or "
                        "'dense' (expm, the reference)")
    p.add_argument("--triangulation", choices=("rings", "spiral"), default="rings",
                   help="disk mesh: 'rings' (T/8 map, default) or 'spiral' (no 1/8 "
                        "symmetry: the full-period map, 8x the work)")
    p.add_argument("--bending-poisson", type=_poisson, default=None, metavar="NU",
                   help="bend as a plate of Poisson ratio NU in (-1, 0.5] (a rim term added "
                        "to the dihedral energy, whose own ratio is near -0.25); default: "
                        "the simulator's dihedral energy")
    p.add_argument("--threads", type=int_at_least("--threads", 1), default=1,
                   help="BLAS threads of the factorizations (default 1)")
    p.add_argument("--out", required=True, help="output directory (created if missing)")
    p.add_argument("--resume", action="store_true",
                   help="continue the table in an existing --out (skip its E_V)")
    p.add_argument("--force-large", action="store_true",
                   help="run even when the estimated time or memory is past the limits")
    add_fidelity_flags(p)
    add_common_flags(p, writes=True)
    return p


def run(args) -> int:
    from sim.mesh import sheet_mesh

    from .._atomic import atomic_output
    from ..stability import (
        plot_growth_rates,
        plot_mode_shapes,
        run_stability,
        thresholds,
    )

    if args.resume and args.overwrite:
        raise UsageError("--resume and --overwrite exclude each other")
    from sim.hydro import EPSILON_OVER_H

    if args.fidelity is not None and args.quantity not in (None, "threshold", "growth_rate"):
        raise UsageError(f"--quantity {args.quantity}: stability answers threshold or "
                         "growth_rate")
    choice = fidelity_choice(args, eps_over_h=EPSILON_OVER_H,
                             given={"--n-rings": args.n_rings != 12})
    if choice is not None:
        args.n_rings = choice.n_rings
    if args.modes > 20:
        raise UsageError(f"--modes must be in 1..20, got {args.modes}")
    n_nodes = 1 + 4 * args.n_rings * (args.n_rings + 1)
    if 2 * args.modes + 1 >= n_nodes - 1:
        raise UsageError(f"--modes {args.modes} is too many for {n_nodes} nodes")
    seconds, memory = estimate(len(args.ev), args.n_rings, args.steps,
                               sectors=1 if args.triangulation == "rings" else 8)
    if not args.force_large and (seconds > MAX_SECONDS or memory > MAX_MEMORY_BYTES):
        from sim.errors import ResourceLimitError

        raise ResourceLimitError(
            f"{len(args.ev)} E_V at n_rings {args.n_rings} with {args.steps} steps would take "
            f"about {seconds / 3600:.3g} h and {memory / 2**30:.3g} GiB (limits "
            f"{MAX_SECONDS / 3600:g} h, {MAX_MEMORY_BYTES / 2**30:g} GiB)", None)
    log_estimate = f"estimated {seconds / 60:.3g} min, {memory / 2**30:.2g} GiB"
    created = not Path(args.out).exists()
    out = output_dir(args.out, overwrite=args.overwrite or args.resume)
    if args.overwrite:
        for name in ("stability.csv", "modes.npz", "thresholds.csv", "base.npz"):
            (out / name).unlink(missing_ok=True)

    def log(msg):
        info(args, f"sheetlab stability: {msg}")

    log(f"{len(args.ev)} E_V, {log_estimate} (an upper estimate)")
    if choice is not None:
        import json

        log(choice.describe())
        with atomic_output(out / "fidelity.json") as tmp:
            Path(tmp).write_text(json.dumps(choice.as_attrs(), indent=1) + "\n")

    try:
        table = run_stability(args.ev, out_dir=out, n_rings=args.n_rings, ca=args.ca,
                              n_modes=args.modes, n_steps=args.steps,
                              eps_over_h=args.eps_over_h, propagator=args.propagator,
                              threads=args.threads, triangulation=args.triangulation,
                              bending_poisson=args.bending_poisson,
                              log=log)
    except BaseException:
        # a folder this run created and that holds no finished E_V is removed; a
        # table with finished rows stays, for --resume
        if created and not (out / "stability.csv").exists():
            shutil.rmtree(out, ignore_errors=True)
        raise
    thr = thresholds(table)
    with atomic_output(out / "thresholds.csv") as tmp:
        thr.to_csv(tmp, index=False)

    ax = plot_growth_rates(table)
    ax.set_title(f"Floquet growth rates, n_rings {args.n_rings}, Ca {args.ca:g}", fontsize=9)
    with atomic_output(out / "stability.png") as tmp:
        ax.figure.savefig(tmp, dpi=130, format="png")
    with np.load(out / "modes.npz") as z:
        m_ev, shapes, points = z["ev"], z["shapes"], z["points"]
    picks, titles = [], []
    for _, row in thr[thr.kind == "rank"].iterrows():
        if np.isfinite(row.ev_hi):
            k = int(row["name"][1:])
            i = int(np.argmin(np.abs(m_ev - row.ev_hi)))
            picks.append(shapes[i, k - 1])
            titles.append(f"{row['name']} ({row['shape']}), $E_V$ = {m_ev[i]:g}")
    if picks:
        tri = sheet_mesh("disk", n_rings=args.n_rings, triangulation=args.triangulation)
        axes = plot_mode_shapes(points, tri.triangles, picks, titles)
        with atomic_output(out / "modes.png") as tmp:
            axes[0].figure.savefig(tmp, dpi=130, format="png")
    ranks = thr[thr.kind == "rank"]
    crossed = ", ".join(f"{r['name']} ({r['shape'] or '?'}) "
                        + (f"{r.ev_cross:.1f}" if np.isfinite(r.ev_cross) else f"[{r.note}]")
                        for _, r in ranks.iterrows())
    summary("stability", f"{table.ev.nunique()} E_V, thresholds {crossed} -> {out}"
            + ("" if choice is None else f"; fidelity auto: n_rings {choice.n_rings} for "
               f"{choice.quantity} to {choice.accuracy:g} (shown {choice.error:.3g})"))
    return 0
