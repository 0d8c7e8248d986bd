"""Does the early stop of a flat run change its regime? The same case to the full 800 strain units.

For each case of ``docs/results/bifurcation_meshes.csv`` that ended early as
flat/rolling (``stop_reason`` "settled ..."), reruns it with ``early_stop = False``
into ``docs/results/early_stop_check.csv`` (resumable: finished rows are kept) and
prints both regimes and deflections side by side. ``--ev`` and ``--n-rings``
restrict the cases (the budget rarely allows all).

Usage::

    nice -n 10 python benchmarks/early_stop_check.py --ev 17 --n-rings 12
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sheetlab.sweep import SweepCase, run_sweep  # noqa: E402

RES = ROOT / "docs" / "results"
OUT = RES / "early_stop_check.csv"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ev", type=float, nargs="*", default=None)
    ap.add_argument("--n-rings", type=int, nargs="*", default=None)
    a = ap.parse_args(argv)
    d = pd.read_csv(RES / "bifurcation_meshes.csv")
    d = d[d.stop_reason.fillna("").str.startswith("settled") & (d.regime == "flat/rolling")]
    if a.ev:
        d = d[d.ev.isin(a.ev)]
    if a.n_rings:
        d = d[d.n_rings.isin(a.n_rings)]
    cases = [replace(SweepCase(ev=r.ev, ca=r.ca, perturbation=r.perturbation,
                               amplitude=r.amplitude, seed=int(r.seed), n_rings=int(r.n_rings),
                               t_end=r.t_end, integrator=r.integrator, tol=r.tol, dt=r.dt,
                               save_every=r.save_every, precision=r.precision),
                     early_stop=False) for r in d.itertuples()]
    if not cases:
        print("no early-stopped flat case matches")
        return 0
    full = run_sweep(cases, max_workers=1, csv_path=OUT, resume=True, progress=True)
    for r in d.itertuples():
        f = full[(full.ev == r.ev) & (full.n_rings == r.n_rings)]
        if len(f):
            print(f"E_V {r.ev:g} n_rings {r.n_rings}: early stop at t = {r.t_reached:g} "
                  f"{r.regime} (deflection {r.deflection:.2g}); full 800: {f.regime.iloc[0]} "
                  f"(deflection {f.deflection.iloc[0]:.2g})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
