"""The default settings on the paper's case: error over flapping, cost, and 800 strain units.

Case: E_V = 47, Ca = 0.01, n_rings = 12 (625 nodes), C-shape start Δz0 = 0.1 a, so the
disk flaps from the start. Every run goes through the simulator's own loop
(:func:`sim.run.run_simulation`, saves every 0.5 strain units, ``SimConfig``'s
defaults: RKC at tol 1e-4).

1. Error over a flapping window of ``--window`` strain units (default 20): Δz(t) and
   the centre κ_y(t) against a tight RKC reference (tol 1e-7), as the largest deviation
   divided by the reference's range (the issue's "within 1 % of the range").
2. Cost, old against new kernel, in the same run, interleaved round by round (best of
   ``--rounds``): the one-sided float64 Stokeslet kernel of before (patched into
   ``sim.model`` for that variant only), the pair-symmetric float64 kernel (the new
   default) and the float32 kernel. Same steps and evaluations for all three.
3. 800 strain units: extrapolated from the measured ``--long`` strain units (default
   100) of each variant, or measured in full with ``--full800``.

Writes the section "## 800 strain units at the paper's mesh" of docs/performance.md.

Usage::

    python benchmarks/bench_default_run.py [--no-write] [--full800]
"""

from __future__ import annotations

import argparse
import functools
import os
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numba  # noqa: E402
import numpy as np  # noqa: E402
from _docs import replace_section  # noqa: E402

import sim.model  # noqa: E402
from sim.hydro import StokesletEvaluator  # noqa: E402
from sim.params import SheetParams, SimConfig  # noqa: E402
from sim.run import MemoryWriter, run_simulation  # noqa: E402

DOC = ROOT / "docs" / "performance.md"
SECTION = "## 800 strain units at the paper's mesh"
PARAMS = SheetParams(ev=47.0, ca=0.01)
KEYS = ("delta_z", "kappa_y")
VARIANTS = ("old: one-sided float64", "new: symmetric float64", "new: float32")


def config(t_end: float, **kw) -> SimConfig:
    return SimConfig(n_rings=12, t_end=t_end, amplitude=0.1, perturbation="c-shape", **kw)


def run_variant(variant: str, t_end: float, **kw):
    """One run of ``variant``; (wall seconds, n_rhs, observables)."""
    precision = "float32" if "float32" in variant else "float64"
    w = MemoryWriter()
    original = sim.model.StokesletEvaluator
    if variant.startswith("old"):
        sim.model.StokesletEvaluator = functools.partial(StokesletEvaluator, symmetric=False)
    try:
        res = run_simulation(PARAMS, config(t_end, precision=precision, **kw), writer=w)
    finally:
        sim.model.StokesletEvaluator = original
    return res.wall_s, res.integrator["n_rhs"], w.arrays()[2]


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
    _, ref_rhs, ref = run_variant("new: symmetric float64", args.window, tol=1e-7)
    print(f"reference (tol 1e-7) over {args.window:g}: {ref_rhs} rhs", flush=True)
    err, win = {}, {v: [] for v in VARIANTS}
    longw = {v: [] for v in VARIANTS}
    n_rhs, n_rhs_long = {}, {}
    for r in range(args.rounds):
        for v in VARIANTS:
            wall, nr, obs = run_variant(v, args.window)
            win[v].append(wall)
            n_rhs[v] = nr
            err[v] = rel_error(obs, ref)
            print(f"round {r} {v}: window {wall:.2f} s, {nr / args.window:.0f} rhs/unit, "
                  f"err {err[v]}", flush=True)
    for v in VARIANTS:
        wall, nr, _ = run_variant(v, args.long)
        longw[v].append(wall)
        n_rhs_long[v] = nr
        print(f"long {v}: {args.long:g} units in {wall:.1f} s ({nr / args.long:.0f} rhs/unit)",
              flush=True)
    full = None
    if args.full800:
        wall, nr, _ = run_variant("new: symmetric float64", 800.0)
        full = (wall, nr)
        print(f"800 units, default float64: {wall:.1f} s, {nr} rhs", flush=True)
    load1 = os.getloadavg()[0]
    total = time.perf_counter() - t_start

    lines = [
        f"Produced by `python benchmarks/bench_default_run.py{' --full800' if full else ''}` "
        f"({time.strftime('%Y-%m-%d %H:%M')}, {total / 60:.1f} min in all). Machine: "
        f"{os.cpu_count()} cores, 24 GB, {platform.processor() or platform.machine()}, no GPU, "
        f"numba threads = 1; shared with other engineers' jobs, load average {load0:.1f} at "
        f"the start and {load1:.1f} at the end (timings are best of {args.rounds} "
        "interleaved rounds; above a load of 2 every figure is slower than on a quiet machine, "
        "the ratios less so).", "",
        "Case: E_V = 47, Ca = 0.01, n_rings = 12 (625 nodes), C-shape Δz0 = 0.1 a (flapping "
        "from the start), `SimConfig` defaults (RKC, tol 1e-4, saves every 0.5) through "
        f"`sim.run.run_simulation`. Error over the first {args.window:g} strain units: largest "
        "deviation of Δz(t) and κ_y(t) from an RKC run at tol 1e-7, over the reference's range.",
        "",
        f"| Stokeslet kernel | rhs/strain unit | s/strain unit ({args.window:g}-unit window, best) | "
        f"s/strain unit ({args.long:g}-unit run) | 800 strain units (extrapolated) | "
        "error Δz | error κ_y |",
        "|---|---:|---:|---:|---:|---:|---:|"]
    for v in VARIANTS:
        pw = min(win[v]) / args.window
        pl = min(longw[v]) / args.long
        lines.append(f"| {v} | {n_rhs_long[v] / args.long:.0f} | {pw:.3f} | {pl:.3f} | "
                     f"{800 * pl:.0f} s | {err[v]['delta_z']:.2e} | {err[v]['kappa_y']:.2e} |")
    old = min(longw[VARIANTS[0]])
    new = min(longw[VARIANTS[1]])
    f32 = min(longw[VARIANTS[2]])
    e_new = max(err[VARIANTS[1]].values())
    e_f32 = max(err[VARIANTS[2]].values())
    lines += ["", f"Old kernel → new: {old / new:.2f}× faster per strain unit (float64), "
              f"{old / f32:.2f}× with float32, the same {n_rhs_long[VARIANTS[1]] / args.long:.0f} "
              "evaluations per strain unit (the integrator is unchanged).", ""]
    if full:
        lines.append(f"**800 strain units at n_rings 12: {full[0]:.0f} s at "
                     f"{100 * e_new:.2f} % error** (default settings, float64, measured in full: "
                     f"`python benchmarks/bench_default_run.py --full800`; {full[1] / 800:.0f} "
                     "rhs per strain unit).")
    lines.append(f"**800 strain units at n_rings 12: ≈ {800 * new / args.long:.0f} s at "
                 f"{100 * e_new:.2f} % error** (default float64; extrapolated ×{800 / args.long:g} "
                 f"from the measured {args.long:g}-unit run), ≈ {800 * f32 / args.long:.0f} s "
                 f"at {100 * e_f32:.2f} % with `--precision float32`.")
    text = "\n".join(lines) + "\n"
    print(text)
    if not args.no_write:
        replace_section(DOC, SECTION, text)
        print(f"wrote {SECTION!r} in {DOC}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
