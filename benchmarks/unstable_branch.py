"""The unstable flapping branch (Fig. 3a's empty circles): docs/results/unstable_branch.csv.

For each E_V, :func:`sheetlab.unstable.bisect_unstable` brackets the C-shape
amplitude Δz0 between "decays" and "reaches flapping" to 10 % relative
(n_rings 8, Ca 0.01, RKC tol 1e-3), one E_V per worker.

Usage::

    python benchmarks/unstable_branch.py                  # E_V 12 14 18 24 30 38 47 55
    python benchmarks/unstable_branch.py --ev 12,14,18,24 --jobs 1

Rows are replaced per E_V (the others are kept); the ``probe_t_min`` column records
the probe rule (:data:`sheetlab.unstable.PROBE_T_MIN`) each row was bisected with
(empty: bisected before the rule existed).

Probe independence (issue 20 item 2): ``--probes 300,600,1200`` brackets each E_V
with probes of those lengths (:func:`sheetlab.unstable.unstable_branch_probes`) and
appends one row per E_V and probe length to docs/results/unstable_branch_probes.csv
(verdict "branch": the brackets share a point; "probe": they move with the probe;
``drift`` = d ln Δz0 / d t_probe). Resumable: an E_V and mesh already in that table
is skipped::

    nice -n 10 python benchmarks/unstable_branch.py --probes 300,600,1200 --ev 14 \
        --n-rings 12 --lo 1e-3 --rel 0.2
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import asdict
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sheetlab.sweep import save_table  # noqa: E402
from sheetlab.unstable import PROBE_T_MIN, unstable_branch, unstable_branch_probes  # noqa: E402

OUT = ROOT / "docs" / "results" / "unstable_branch.csv"
PROBES_OUT = ROOT / "docs" / "results" / "unstable_branch_probes.csv"


def run_probes(evs, t_probes, a) -> int:
    old = pd.read_csv(PROBES_OUT) if PROBES_OUT.exists() else None
    for ev in evs:
        if old is not None and ((old.ev == ev) & (old.n_rings == a.n_rings)).any():
            print(f"E_V {ev:g} n_rings {a.n_rings}: already in {PROBES_OUT.name}")
            continue
        t0 = time.perf_counter()
        r = unstable_branch_probes(ev, t_probes=t_probes, lo=a.lo, hi=a.hi, rel=a.rel,
                                   n_rings=a.n_rings)
        rows = pd.DataFrame([dict(ev=ev, n_rings=a.n_rings, t_probe=t, dz0_low=lo, dz0_high=hi,
                                  verdict=r.verdict, drift=r.drift, rel=a.rel,
                                  n_probes=r.n_probes, wall_s=time.perf_counter() - t0,
                                  note=r.note, probe_t_min=PROBE_T_MIN)
                             for t, lo, hi in zip(r.t_probes, r.lows, r.highs)])
        old = rows if old is None else pd.concat([old, rows], ignore_index=True)
        save_table(old, PROBES_OUT)      # after every E_V: a cut-short run keeps what it did
        print(rows.to_string(index=False))
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ev", default="12,14,18,24,30,38,47,55")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--t-probe", type=float, default=300.0)
    ap.add_argument("--rel", type=float, default=0.1)
    ap.add_argument("--lo", type=float, default=1e-5, help="initial bracket, decays (a)")
    ap.add_argument("--hi", type=float, default=0.3, help="initial bracket, flaps (a)")
    ap.add_argument("--n-rings", type=int, default=8)
    ap.add_argument("--out", default=str(OUT))
    ap.add_argument("--probes", default=None,
                    help="probe lengths, e.g. 300,600,1200: the probe-independence table")
    a = ap.parse_args(argv)
    evs = [float(v) for v in a.ev.split(",")]
    if a.probes:
        return run_probes(evs, tuple(float(v) for v in a.probes.split(",")), a)
    t0 = time.perf_counter()
    rows = unstable_branch(evs, max_workers=a.jobs, t_probe=a.t_probe, rel=a.rel,
                           n_rings=a.n_rings, lo=a.lo, hi=a.hi)
    # probe_t_min: the probe rule the row was bisected with (no "flaps" verdict before it)
    table = pd.DataFrame([asdict(r) | {"dz0_mid": r.dz0_mid, "probe_t_min": PROBE_T_MIN}
                          for r in rows])
    if Path(a.out).exists():     # keep the other E_V of an earlier run
        old = pd.read_csv(a.out)
        table = pd.concat([old[~old.ev.isin(evs)], table]).sort_values("ev")
    save_table(table, a.out)
    print(table.to_string(index=False))
    print(f"unstable_branch: {len(rows)} E_V in {time.perf_counter() - t0:.0f} s -> {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
