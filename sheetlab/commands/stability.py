"""``sheetlab stability``: Floquet stability of the rolling flat disk over E_V.

Writes into ``--out DIR``: ``stability.csv`` (one row per E_V and mode),
``thresholds.csv`` (where each mode turns unstable), ``modes.npz`` (leading
mode shapes), ``stability.png`` (growth rates against E_V) and
``modes.png`` (the shapes of M1-M3 just above their thresholds, as the
paper's Fig. 3b). An existing ``stability.csv`` is resumed (its E_V are
skipped) unless ``--overwrite``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from ..errors import UsageError

HELP = "Floquet stability of the rolling disk: growth rates, thresholds and mode shapes"


def _ev_list(text: str) -> list[float]:
    """``a:b:step`` (inclusive) or comma-separated numbers."""
    try:
        if ":" in text:
            a, b, s = (float(v) for v in text.split(":"))
            if not (s > 0 and b >= a):
                raise ValueError
            vals = list(np.round(np.arange(a, b + 0.5 * s, s), 9))
        else:
            vals = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected START:STOP:STEP or comma-separated numbers, got {text!r}") from None
    if not vals or not all(np.isfinite(v) and v > 0 for v in vals):
        raise argparse.ArgumentTypeError(f"E_V values must be finite and > 0, got {text!r}")
    return [float(v) for v in vals]


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("stability", help=HELP, description=HELP)
    p.add_argument("--ev", type=_ev_list, required=True,
                   help="E_V values: START:STOP:STEP (inclusive) or a comma list")
    p.add_argument("--n-rings", type=int, default=12, help="disk mesh rings (default 12)")
    p.add_argument("--ca", type=float, default=0.01, help="capillary number (default 0.01)")
    p.add_argument("--modes", type=int, default=6, help="modes per E_V (default 6)")
    p.add_argument("--steps", type=int, default=16,
                   help="exponential-midpoint steps per T/8 (default 16)")
    p.add_argument("--out", required=True, help="output directory (created if missing)")
    p.add_argument("--overwrite", action="store_true",
                   help="start afresh instead of resuming an existing table")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    return p


def run(args) -> int:
    from sim.mesh import disk_mesh

    from ..stability import (
        plot_growth_rates,
        plot_mode_shapes,
        run_stability,
        thresholds,
    )

    if args.n_rings < 2:
        raise UsageError(f"--n-rings must be >= 2, got {args.n_rings}")
    if not (np.isfinite(args.ca) and args.ca > 0):
        raise UsageError(f"--ca must be finite and > 0, got {args.ca}")
    if not 1 <= args.modes <= 20:
        raise UsageError(f"--modes must be in 1..20, got {args.modes}")
    if args.steps < 1:
        raise UsageError(f"--steps must be >= 1, got {args.steps}")
    n_nodes = 1 + 4 * args.n_rings * (args.n_rings + 1)
    if 2 * args.modes + 1 >= n_nodes - 1:
        raise UsageError(f"--modes {args.modes} is too many for {n_nodes} nodes")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {str(out)!r} exists and is not a directory")
    if not out.parent.is_dir():
        raise UsageError(f"directory {str(out.parent)!r} does not exist")
    out.mkdir(exist_ok=True)
    if args.overwrite:
        for name in ("stability.csv", "modes.npz", "thresholds.csv", "base.npz"):
            (out / name).unlink(missing_ok=True)

    def log(msg):
        if not args.quiet:
            print(f"sheetlab stability: {msg}", file=sys.stderr, flush=True)

    table = run_stability(args.ev, out_dir=out, n_rings=args.n_rings, ca=args.ca,
                          n_modes=args.modes, n_steps=args.steps, log=log)
    thr = thresholds(table)
    thr.to_csv(out / "thresholds.csv", index=False)

    ax = plot_growth_rates(table)
    ax.set_title(f"Floquet growth rates, n_rings {args.n_rings}, Ca {args.ca:g}", fontsize=9)
    ax.figure.savefig(out / "stability.png", dpi=130)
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
        axes = plot_mode_shapes(points, disk_mesh(args.n_rings).triangles, picks, titles)
        axes[0].figure.savefig(out / "modes.png", dpi=130)
    ranks = thr[thr.kind == "rank"]
    summary = ", ".join(f"{r['name']} ({r['shape'] or '?'}) "
                        + (f"{r.ev_cross:.1f}" if np.isfinite(r.ev_cross) else f"[{r.note}]")
                        for _, r in ranks.iterrows())
    print(f"sheetlab stability: {table.ev.nunique()} E_V, thresholds {summary} -> {out}")
    return 0
