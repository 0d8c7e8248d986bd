"""Time one forward-Euler step at the paper's resolution and its parts.

n_rings = 12 (625 nodes, 1152 triangles), E_V = 47, Ca = 0.01, a C-shape
(dz0 = 0.1), default epsilon: the elastic forces, the Stokeslet sum
(:class:`sim.hydro.StokesletEvaluator`, float64 and float32), the whole
right-hand side (:meth:`sim.model.SheetModel.rhs`) and one
:class:`sim.integrators.ForwardEuler` step (rhs + guard + update), on one and
two numba threads. "right-hand side" is the default model's one compiled call
(:mod:`sim._rhs_kernels`, issue 11's "fused elastic-force + velocity pass");
"right-hand side by parts" the same sum through the parts one by one
(:meth:`sim.model.SheetModel.rhs_by_parts`, bit-identical). Also the cost of 800 strain units at the paper's
Delta t = 6e-5 that this implies.

Prints a table and writes it into the "## One time step at the paper's
resolution" section of docs/performance.md.

Usage (from the repository root; ~15 s)::

    python benchmarks/bench_step.py [--sustained 30] [--no-write]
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
sys.path.insert(0, str(ROOT / "benchmarks"))

import os as _os  # noqa: E402

if not ("OMP_WAIT_POLICY" in _os.environ or "GOMP_SPINCOUNT" in _os.environ):
    _os.environ["GOMP_SPINCOUNT"] = "100000"  # as the CLI does (sim.threads), before numba

import numba  # noqa: E402
import numpy as np  # noqa: E402
from _docs import replace_section  # noqa: E402
from bench_stokeslet import time_call  # noqa: E402

from sim.elasticity import elastic_forces  # noqa: E402
from sim.hydro import StokesletEvaluator  # noqa: E402
from sim.initial import initial_shape  # noqa: E402
from sim.integrators import ForwardEuler  # noqa: E402
from sim.mesh import disk_mesh  # noqa: E402
from sim.model import SheetModel  # noqa: E402
from sim.params import SheetParams  # noqa: E402

TITLE = "## One time step at the paper's resolution"


def measure() -> list[tuple[str, int, float]]:
    mesh = disk_mesh(12)
    params = SheetParams(ev=47.0, ca=0.01)
    y = initial_shape(mesh, "c-shape", 0.1)
    rows = []
    for threads in (1, 2):
        numba.set_num_threads(threads)
        model = SheetModel(mesh, params)
        model32 = SheetModel(mesh, params, precision="float32")
        f = elastic_forces(y, mesh, params)
        out = np.empty_like(y)
        ev64 = StokesletEvaluator(mesh.n_nodes, model.epsilon)
        ev32 = StokesletEvaluator(mesh.n_nodes, model.epsilon, precision="float32")
        euler = ForwardEuler()
        ref, got = model.rhs(0.0, y, np.empty_like(y)), model.rhs_by_parts(0.0, y, out)
        if not np.array_equal(ref, got):
            raise RuntimeError("the one-call right-hand side differs from the parts")
        for _ in range(400):  # let the evaluator's timed choice settle (parallel when faster)
            model.rhs(0.0, y, out)
        cases = [
            ("elastic forces", lambda: elastic_forces(y, mesh, params, out=out)),
            ("Stokeslet sum, float64", lambda: ev64(y, f, out)),
            ("Stokeslet sum, float32", lambda: ev32(y, f, out)),
            ("elastic forces, chunked (the time stepper's)",
             lambda: model.elastic.write_forces(0.0, y, out)),
            ("right-hand side, float64", lambda: model.rhs(0.0, y, out)),
            ("right-hand side by parts, float64", lambda: model.rhs_by_parts(0.0, y, out)),
            ("right-hand side, float32", lambda: model32.rhs(0.0, y, out)),
            ("forward Euler step, float64", lambda: euler.advance(model.rhs, 0.0, y, 6e-5)),
        ]
        for name, fn in cases:
            fn()
            med, _ = time_call(fn)
            rows.append((name, threads, med * 1e3))
    return rows


def sustained(seconds: float, block: float = 5.0) -> dict[int, list[float]]:
    """Right-hand side (float64) called back to back for ``seconds`` per thread count:
    ms per call in each ``block``-second block (what a long run sees, against the
    best-of timings above, which a short burst sees)."""
    mesh = disk_mesh(12)
    y = initial_shape(mesh, "c-shape", 0.1)
    out = {}
    for threads in (1, 2):
        numba.set_num_threads(threads)
        model = SheetModel(mesh, SheetParams(ev=47.0, ca=0.01))
        buf = np.empty_like(y)
        for _ in range(400):
            model.rhs(0.0, y, buf)
        blocks, t_start = [], time.perf_counter()
        while time.perf_counter() - t_start < seconds:
            t0, n = time.perf_counter(), 0
            while time.perf_counter() - t0 < block:
                model.rhs(0.0, y, buf)
                n += 1
            blocks.append(1e3 * (time.perf_counter() - t0) / n)
        out[threads] = blocks
    numba.set_num_threads(1)
    return out


def section(rows, sus: dict | None = None) -> str:
    load = os.getloadavg()[0]
    lines = [
        "n_rings = 12 (625 nodes, 1152 triangles), E_V = 47, Ca = 0.01, C-shape dz0 = 0.1, "
        "default ε. Machine: 2 cores (" + platform.machine() + "), 24 GB, no GPU; "
        f"numba {numba.__version__}; load average {load:.1f} at the start "
        "(above ~1 other jobs shared the cores and the numbers are noisy). "
        "Produced by `python benchmarks/bench_step.py`.", "",
        "| part | numba threads | median ms |", "|---|---:|---:|"]
    lines += [f"| {n} | {t} | {ms:.3f} |" for n, t, ms in rows]
    step = next(ms for n, t, ms in rows if n.startswith("forward Euler") and t == 1)
    steps = 800 / 6e-5
    lines += ["", f"One forward-Euler step takes {step:.2f} ms on one thread, so the paper's "
              f"800 strain units at Δt = 6e-5 ({steps:.3g} steps) would take "
              f"{steps * step / 3.6e6:.1f} hours; the default RKC does the same run at 0.3 % error "
              "in under two minutes (\"800 strain units at the paper's mesh\" below)."]
    if sus:
        lines += ["", "Sustained (`--sustained S`: the float64 right-hand side back to back for S "
                  "seconds per thread count, ms per call in 5-second blocks; a long run sees "
                  "these, a short burst the medians above):", "",
                  "| numba threads | blocks | median ms | min ms | max ms |",
                  "|---:|---:|---:|---:|---:|"]
        for t, b in sus.items():
            lines.append(f"| {t} | {len(b)} | {np.median(b):.3f} | {min(b):.3f} | {max(b):.3f} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-write", action="store_true", help="print only")
    ap.add_argument("--sustained", type=float, default=0.0, metavar="S",
                    help="also time S seconds of back-to-back calls per thread count")
    args = ap.parse_args(argv)
    rows = measure()
    text = section(rows, sustained(args.sustained) if args.sustained > 0 else None)
    print(text)
    if not args.no_write:
        replace_section(ROOT / "docs" / "performance.md", TITLE, text)
        print(f"wrote {TITLE!r} in docs/performance.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
