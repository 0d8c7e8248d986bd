"""The default settings on the paper's case: error over flapping, cost, and 800 strain units.

Case: E_V = 47, Ca = 0.01, n_rings = 12 (625 nodes), C-shape start Δz0 = 0.1 a, so the
disk flaps from the start. Every run goes through the simulator's own loop
(:func:`sim.run.run_simulation`, saves every 0.5 strain units, ``SimConfig``'s
defaults: RKC at tol 7.5e-5, damping 2).

1. Error over a flapping window of ``--window`` strain units (default 20): Δz(t) and
   the centre κ_y(t) against a tight RKC reference (tol 1e-7), as the largest deviation
   divided by the reference's range (the issue's "within 1 % of the range").
2. Cost of the four ways to evaluate (float64 or float32 pair terms, one or two numba
   threads; with two, the Stokeslet evaluator times serial against parallel and keeps
   the faster, :class:`sim.hydro.StokesletEvaluator`), interleaved round by round
   (best of ``--rounds``). Same steps and evaluations for all of them.
3. 800 strain units: extrapolated from the measured ``--long`` strain units (default
   100) of each variant, or measured in full (default float64 and float32, two
   threads) with ``--full800``.

Writes the section "## 800 strain units at the paper's mesh" of docs/performance.md.

Usage::

    python benchmarks/bench_default_run.py [--no-write] [--full800]
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sim.threads import apply_thread_settings  # noqa: E402

apply_thread_settings()  # as the command line does, before numba starts its threads

import numba  # noqa: E402
import numpy as np  # noqa: E402
from _docs import publish  # noqa: E402

from sim.params import DEFAULT_DAMPING, DEFAULT_TOL, SheetParams, SimConfig  # noqa: E402
from sim.run import MemoryWriter, run_simulation  # noqa: E402

DOC = ROOT / "docs" / "performance.md"
SECTION = "## 800 strain units at the paper's mesh"
PARAMS = SheetParams(ev=47.0, ca=0.01)
KEYS = ("delta_z", "kappa_y")
#: (precision, numba threads)
VARIANTS = (("float64", 1), ("float64", 2), ("float32", 1), ("float32", 2))


def label(v) -> str:
    return f"{v[0]}, {v[1]} thread{'s' if v[1] > 1 else ''}"


def config(t_end: float, **kw) -> SimConfig:
    return SimConfig(n_rings=12, t_end=t_end, amplitude=0.1, perturbation="c-shape", **kw)


def run_variant(variant, t_end: float, **kw):
    """One run of ``variant`` (precision, threads); (wall s, n_rhs, observables, kernel calls)."""
    precision, threads = variant
    w = MemoryWriter()
    numba.set_num_threads(threads)
    try:
        res = run_simulation(PARAMS, config(t_end, precision=precision, **kw), writer=w)
    finally:
        numba.set_num_threads(1)
    return res.wall_s, res.integrator["n_rhs"], w.arrays()[2], res.kernel_calls


def rel_error(obs, ref) -> dict:
    return {k: float(np.max(np.abs(obs[k] - ref[k])) / np.ptp(ref[k])) for k in KEYS}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--window", type=float, default=20.0)
    ap.add_argument("--long", type=float, default=100.0)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--full800", action="store_true", help="also run 800 units of the default")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args(argv)
    numba.set_num_threads(1)
    t_start = time.perf_counter()
    load0 = os.getloadavg()[0]
    for v in VARIANTS:  # compile / warm caches
        run_variant(v, 0.5)
    _, ref_rhs, ref, _ = run_variant(("float64", 1), args.window, tol=1e-7)
    print(f"reference (tol 1e-7) over {args.window:g}: {ref_rhs} rhs", flush=True)
    err, win = {}, {v: [] for v in VARIANTS}
    longw = {v: [] for v in VARIANTS}
    n_rhs, n_rhs_long, calls = {}, {}, {}
    for r in range(args.rounds):
        for v in VARIANTS:
            wall, nr, obs, _ = run_variant(v, args.window)
            win[v].append(wall)
            n_rhs[v] = nr
            err[v] = rel_error(obs, ref)
            print(f"round {r} {label(v)}: window {wall:.2f} s, {nr / args.window:.0f} rhs/unit, "
                  f"err {err[v]}", flush=True)
    for v in VARIANTS:
        wall, nr, _, kc = run_variant(v, args.long)
        longw[v].append(wall)
        n_rhs_long[v] = nr
        calls[v] = kc
        print(f"long {label(v)}: {args.long:g} units in {wall:.1f} s "
              f"({nr / args.long:.0f} rhs/unit, Stokeslet calls {kc})", flush=True)
    full = {}
    if args.full800:
        for v in (("float64", 2), ("float32", 2)):
            wall, nr, _, kc = run_variant(v, 800.0)
            full[v] = (wall, nr, kc)
            print(f"800 units, {label(v)}: {wall:.1f} s, {nr} rhs, {kc}", flush=True)
    load1 = os.getloadavg()[0]
    total = time.perf_counter() - t_start

    def share(kc) -> str:
        n = sum(kc.values())
        return f"{100 * kc.get('parallel', 0) / n:.0f} %" if n else "–"

    lines = [
        f"Produced by `python benchmarks/bench_default_run.py{' --full800' if full else ''}` "
        f"({time.strftime('%Y-%m-%d %H:%M')}, {total / 60:.1f} min in all). Machine: "
        f"{os.cpu_count()} cores, 24 GB, {platform.processor() or platform.machine()}, no GPU; "
        f"load average {load0:.1f} at the start and {load1:.1f} at the end (timings are best "
        f"of {args.rounds} interleaved rounds; with other jobs on the cores two threads gain "
        "less and the evaluator falls back to serial).", "",
        "Case: E_V = 47, Ca = 0.01, n_rings = 12 (625 nodes), C-shape Δz0 = 0.1 a (flapping "
        f"from the start), `SimConfig` defaults (RKC, tol {DEFAULT_TOL['rkc']:g}, damping "
        f"{DEFAULT_DAMPING:g}, saves every 0.5) through "
        f"`sim.run.run_simulation`. Error over the first {args.window:g} strain units: largest "
        "deviation of Δz(t) and κ_y(t) from an RKC run at tol 1e-7 (float64), over the "
        "reference's range. 'Parallel share': Stokeslet sums the evaluator ran on two "
        "threads (it times both and keeps the faster).",
        "",
        f"| precision, numba threads | rhs/strain unit | s/strain unit ({args.window:g}-unit "
        f"window, best) | s/strain unit ({args.long:g}-unit run) | parallel share | "
        "800 strain units (extrapolated) | error Δz | error κ_y |",
        "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for v in VARIANTS:
        pw = min(win[v]) / args.window
        pl = min(longw[v]) / args.long
        lines.append(f"| {label(v)} | {n_rhs_long[v] / args.long:.0f} | {pw:.3f} | {pl:.3f} | "
                     f"{share(calls[v])} | {800 * pl:.0f} s | {err[v]['delta_z']:.2e} | "
                     f"{err[v]['kappa_y']:.2e} |")
    base = min(longw[VARIANTS[0]])
    lines += ["", "Against float64 on one thread: " + ", ".join(
        f"{label(v)} {base / min(longw[v]):.2f}×" for v in VARIANTS[1:]) + " (same "
        f"{n_rhs_long[VARIANTS[0]] / args.long:.0f} evaluations per strain unit).", ""]
    for v, (wall, nr, kc) in full.items():
        e = max(err[v].values())
        flag = "" if v[0] == "float64" else " `--precision float32`,"
        lines.append(f"**800 strain units at n_rings 12: {wall:.0f} s at {100 * e:.2f} % "
                     f"error** ({label(v)},{flag} default settings otherwise, measured in full: "
                     f"`python benchmarks/bench_default_run.py --full800`; {nr / 800:.0f} rhs "
                     f"per strain unit, parallel share {share(kc)}).")
        lines.append("")
    text = "\n".join(lines) + "\n"
    publish(DOC, SECTION, text, write=not args.no_write)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
