"""Sweep throughput: cost of the bifurcation grid's runs and 1 -> 2 workers on a LocalCluster.

Writes the "## Sweeps: runs per hour and worker scaling" section of docs/performance.md:

- from docs/results/bifurcation.csv (the Fig. 3a grid at n_rings 8, 800 strain units,
  early stop): wall time per run by regime, runs per hour per worker, the share of
  strain units the early stop saved, and the projected wall time of the full grid;
- a scaling check: the same small batch (4 C-shape runs, n_rings 6, 100 strain units)
  on a Dask LocalCluster of 1 and of 2 one-thread workers, best of ``--repeat``.

Usage::

    python benchmarks/bench_sweep.py [--repeat 2]
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _docs import replace_section  # noqa: E402

from sheetlab.sweep import SweepCase, dask_executor, run_sweep  # noqa: E402
from sheetlab.sweep_spec import load_sweep_spec  # noqa: E402

PERF = ROOT / "docs" / "performance.md"
TABLE = ROOT / "docs" / "results" / "bifurcation.csv"
SPEC = ROOT / "docs" / "results" / "bifurcation.toml"
SECTION = "## Sweeps: runs per hour and worker scaling"


def scaling(repeat: int) -> dict[int, float]:
    def batch(k):   # Dask caches identical tasks (pure keys): every batch differs slightly
        return [SweepCase(ev=24.0 + i + 1e-3 * k, perturbation="c-shape", amplitude=0.1,
                          n_rings=6, t_end=100.0, save_every=0.25) for i in range(4)]

    best = {}
    for n in (1, 2):
        with dask_executor("local", n_workers=n) as ex:
            run_sweep(batch(100 + n)[:n], executor=ex, progress=False)   # warm the workers
            times = []
            for k in range(repeat):
                t0 = time.perf_counter()
                run_sweep(batch(10 * n + k), executor=ex, progress=False)
                times.append(time.perf_counter() - t0)
        best[n] = min(times)
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2)
    a = ap.parse_args(argv)
    df = pd.read_csv(TABLE)
    n_spec = len(load_sweep_spec(SPEC).cases())
    by = df.groupby("regime")["wall_s"].agg(["count", "median", "max"])
    mean = df.wall_s.mean()
    strain = df.t_reached.sum() / (len(df) * 800.0)
    best = scaling(a.repeat)
    load = os.getloadavg()[0]
    rows = "\n".join(f"| {r} | {int(c)} | {m:.0f} | {x:.0f} |" for r, (c, m, x) in by.iterrows())
    body = f"""Command: `python benchmarks/bench_sweep.py` (machine: {platform.machine()},
{os.cpu_count()} cores, 24 GB, no GPU, Python {platform.python_version()}; **shared** with
~5 other engineers' jobs, load average {load:.1f} at the end, so every time here is
inflated and only indicative).

Cost of the Fig. 3a grid's runs (docs/results/bifurcation.csv: {len(df)} of the spec's
{n_spec} runs, n_rings 8, RKC tol 1e-3, float64, 800 strain units with early stop;
`--jobs 1`, nice 5):

| regime | runs | median wall (s) | max wall (s) |
|---|---:|---:|---:|
{rows}

Mean {mean:.0f} s per run, i.e. **{3600 / mean:.0f} runs per hour per worker** on this
shared machine; the early stop ran {100 * strain:.0f} % of the asked strain units. The full
grid of {n_spec} runs is then {n_spec * mean / 3600:.1f} worker-hours
({n_spec * mean / 3600 / 2:.1f} h on 2 free cores).

Scaling, the same 4 runs (n_rings 6, 100 strain units) on a Dask LocalCluster of one-thread
worker processes, best of {a.repeat}:

| workers | wall (s) | speed-up |
|---:|---:|---:|
| 1 | {best[1]:.1f} | 1.00 |
| 2 | {best[2]:.1f} | {best[1] / best[2]:.2f} |

With the cores shared, 2 workers cannot reach 2x here; independent runs have no
communication, so on free cores the speed-up is bounded only by the longest run.
"""
    replace_section(PERF, SECTION, body)
    print(f"bench_sweep: {3600 / mean:.0f} runs/h/worker; LocalCluster 1 -> 2 workers "
          f"{best[1]:.1f} -> {best[2]:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
