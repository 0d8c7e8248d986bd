"""Time one regularized-Stokeslet evaluation (all N x N pairs) at N = 625 and 2601.

Kernels: float64 and float32, serial and ``parallel=True`` (prange), at one and two
numba threads, called through :class:`sim.hydro.StokesletEvaluator` (no allocation)
and through the public :func:`sim.stokeslet_velocity` (validation + struct-of-arrays
copies, serial/parallel chosen automatically). Float32's relative error against
float64 is measured on the same inputs, for random forces and for net-force-free
random forces (whose velocities cancel more, the harder case).

Prints a table, writes it into the "## Stokeslet kernel" section of
docs/performance.md (only that section) and a bar chart to docs/perf_stokeslet.png.

Usage (from the repository root; ~20 s)::

    python benchmarks/bench_stokeslet.py [--no-write]
"""

from __future__ import annotations

import argparse
import datetime as _dt
import os
import platform
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # run as a script from anywhere, without relying on the install

import os as _os  # noqa: E402

_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # as the CLI does (before numba)

import numba  # noqa: E402
import numpy as np  # noqa: E402
from _docs import replace_section  # noqa: E402  (benchmarks/ is the script's folder)

from sim.hydro import PARALLEL_MIN_PAIRS, StokesletEvaluator, default_epsilon, stokeslet_velocity  # noqa: E402
from sim.mesh import disk_mesh  # noqa: E402

TITLE = "## Stokeslet kernel"
RINGS = (12, 25)
TARGET_MS = 1.5          # issue 2: one evaluation at N = 625 on one thread


def time_call(fn, repeats: int = 9, min_seconds: float = 0.04) -> tuple[float, float]:
    """(median, min) seconds per call over ``repeats`` batches of >= ``min_seconds``."""
    fn()
    t0 = time.perf_counter()
    fn()
    one = max(time.perf_counter() - t0, 1e-6)
    reps = max(1, int(min_seconds / one))
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(reps):
            fn()
        ts.append((time.perf_counter() - t0) / reps)
    return float(np.median(ts)), float(np.min(ts))


def case(n_rings: int, rng: np.random.Generator):
    mesh = disk_mesh(n_rings)
    p = mesh.points.copy()
    p[:, 2] += 0.05 * mesh.spacing * rng.standard_normal(mesh.n_nodes)   # slightly rough sheet
    f = rng.standard_normal(p.shape)
    return mesh, p, f


def float32_errors(p, f, eps) -> tuple[float, float]:
    out = []
    for forces in (f, f - f.mean(axis=0)):
        u64 = stokeslet_velocity(p, forces, eps)
        u32 = stokeslet_velocity(p, forces, eps, precision="float32")
        out.append(float(np.linalg.norm(u32 - u64) / np.linalg.norm(u64)))
    return out[0], out[1]


def run(seed: int = 0) -> tuple[list[dict], dict]:
    rng = np.random.default_rng(seed)
    rows, errs = [], {}
    max_threads = numba.config.NUMBA_NUM_THREADS
    for nr in RINGS:
        mesh, p, f = case(nr, rng)
        n = mesh.n_nodes
        eps = default_epsilon(mesh)
        out = np.empty((n, 3))
        errs[n] = float32_errors(p, f, eps)
        for threads in (1, 2):
            if threads > max_threads:
                continue
            numba.set_num_threads(threads)
            for precision in ("float64", "float32"):
                for parallel in (False, True):
                    if threads > 1 and not parallel:
                        continue                      # the serial kernel ignores threads
                    ev = StokesletEvaluator(n, eps, precision=precision, parallel=parallel)
                    med, best = time_call(lambda: ev(p, f, out))
                    rows.append(dict(n=n, n_rings=nr, threads=threads, precision=precision,
                                     kernel="parallel" if parallel else "serial",
                                     median_ms=1e3 * med, min_ms=1e3 * best))
            med, best = time_call(lambda: stokeslet_velocity(p, f, eps, out=out))
            auto = "parallel" if (threads > 1 and n * n >= PARALLEL_MIN_PAIRS) else "serial"
            rows.append(dict(n=n, n_rings=nr, threads=threads, precision="float64",
                             kernel=f"public function (auto: {auto})",
                             median_ms=1e3 * med, min_ms=1e3 * best))
    numba.set_num_threads(max_threads)
    return rows, errs


def table_markdown(rows) -> str:
    base = {(r["n"], r["threads"]): r["median_ms"] for r in rows
            if r["precision"] == "float64" and r["kernel"] == "serial"}
    out = ["| N (n_rings) | threads | precision | kernel | median ms | min ms | speed-up vs float64 serial |",
           "|---:|---:|---|---|---:|---:|---:|"]
    for r in rows:
        ref = base[(r["n"], 1)]
        out.append(f"| {r['n']} ({r['n_rings']}) | {r['threads']} | {r['precision']} | {r['kernel']} | "
                   f"{r['median_ms']:.3f} | {r['min_ms']:.3f} | {ref / r['median_ms']:.2f}× |")
    return "\n".join(out)


def chart(rows, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sel = [r for r in rows if not r["kernel"].startswith("public")]
    fig, axes = plt.subplots(1, len(RINGS), figsize=(10, 3.6))
    for ax, nr in zip(np.atleast_1d(axes), RINGS):
        rs = [r for r in sel if r["n_rings"] == nr]
        labels = [f"{r['precision'][-2:]} {r['kernel'][:3]}\n{r['threads']} thr" for r in rs]
        ax.bar(range(len(rs)), [r["median_ms"] for r in rs],
               color=["tab:blue" if r["precision"] == "float64" else "tab:orange" for r in rs])
        ax.set_xticks(range(len(rs)), labels, fontsize=8)
        ax.set_yscale("log")
        ax.set_ylabel("ms per evaluation (median, log)")
        ax.set_title(f"N = {rs[0]['n']} (n_rings = {nr})")
        if nr == 12:
            ax.axhline(TARGET_MS, color="k", ls="--", lw=1, label=f"target {TARGET_MS} ms")
            ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def section(rows, errs, seconds, load0, load1) -> str:
    r625 = {(r["threads"], r["precision"], r["kernel"]): r["median_ms"] for r in rows if r["n"] == 625}
    err_lines = "\n".join(f"| {n} | {a:.1e} | {b:.1e} |" for n, (a, b) in errs.items())
    return f"""\
One evaluation of the regularized-Stokeslet sum (all N² pairs, the self term included)
at the default ε, forces random (seeded), points on a slightly rough disk. Machine:
{os.cpu_count()} cores ({platform.processor() or platform.machine()}, Intel Xeon with AVX-512), 24 GB, no GPU;
numba {numba.__version__}, NumPy {np.__version__}. Load average {load0:.1f} before,
{load1:.1f} after (above ~1 other jobs shared the two cores: the figures, the two-thread
ones most, are then noisy).
Produced by `python benchmarks/bench_stokeslet.py` ({seconds:.0f} s, {_dt.date.today().isoformat()}).

{table_markdown(rows)}

At the paper's N = 625 one float64 evaluation takes {r625[(1, 'float64', 'serial')]:.2f} ms on one
thread (target ≤ {TARGET_MS} ms) and {r625[(2, 'float64', 'parallel')]:.2f} ms on two in this run.
For comparison, the same kernels measured during development at a lower load (load
average ≈ 0.2–2.6, 15:17–15:22 on 2026-12-13, an ad-hoc timing loop, min of 5 batches):
float64 0.59 ms serial and 0.30 ms on two threads at N = 625, 10.2 ms and 5.2 ms at
N = 2601; float32 serial 0.22 ms (N = 625) and 3.1 ms (N = 2601).

Float32 (`stokeslet_velocity(..., precision="float32")`): positions, forces and pair
arithmetic in float32, source blocks of 512 summed in float32 (SIMD lanes keep
separate partial sums) and the block sums added in float64. Relative error
‖u₃₂ − u₆₄‖ / ‖u₆₄‖ on the same inputs:

| N | random forces | net-force-free random forces |
|---:|---:|---:|
{err_lines}

Kernel notes (measured while building it; `sim/_hydro_kernels.py`):
- Struct-of-arrays inputs and a unit-stride inner loop over sources; LLVM vectorizes it
  with 256-bit registers (4 doubles / 8 floats). The float64 loop is bound by the
  vector division and square root.
- The symmetric pair trick (each pair once, scattering into both nodes) took 1.06 ms
  against 0.59 ms at N = 625: the scatter defeats vectorization, so it is not used.
- Float32 with every term widened to float64 inside the loop was only 1.4× faster than
  float64 (the widening halves the SIMD width); the blocked float32 sum is 2–3×.
- A float64 1/√ from a float32 estimate plus two Newton steps was 15% faster than
  division + sqrt at round-off accuracy; not adopted (small gain).
- Serial vs parallel: the public function uses the prange kernel when
  `numba.get_num_threads() > 1` and T·N ≥ {PARALLEL_MIN_PAIRS} (≈ 90 nodes); they broke even
  near N = 64 in a separate sweep (≈ 15 µs each, most of it call overhead).
- The public function's extra cost over `StokesletEvaluator` is input validation and
  the struct-of-arrays copies (a few µs at N = 625).
- Threads on a loaded machine: numba's OpenMP layer (`omp` here) spins its workers by
  default, and when the load exceeds the cores each fork–join waits a scheduler tick
  for a parked worker: at N = 625 the two-thread kernel took 15 ms against 1.2 ms
  serial (load ≈ 4). With passive waiting it took ≈ 1.2 ms under the same load, so
  the command line (`sim.threads.apply_thread_settings`) and these benchmarks set
  `OMP_WAIT_POLICY=PASSIVE` unless the user has set it (it applies to the whole
  process's OpenMP runtime; importing `sim` sets nothing). On a busy shared machine
  `numba.set_num_threads(1)` is still the better choice: two threads gain nothing there.

![Stokeslet kernel timings](perf_stokeslet.png)
"""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-write", action="store_true", help="print only")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    rows, errs = run(args.seed)
    seconds = time.perf_counter() - t0
    load1 = os.getloadavg()[0]
    print(table_markdown(rows))
    for n, (a, b) in errs.items():
        print(f"float32 relative error N={n}: random {a:.2e}, net-force-free {b:.2e}")
    print(f"{seconds:.1f} s, load average {load0:.1f} -> {load1:.1f}")
    if not args.no_write:
        docs = ROOT / "docs"
        chart(rows, docs / "perf_stokeslet.png")
        replace_section(docs / "performance.md", TITLE, section(rows, errs, seconds, load0, load1))
        print(f"wrote {TITLE!r} in {docs / 'performance.md'} and {docs / 'perf_stokeslet.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
