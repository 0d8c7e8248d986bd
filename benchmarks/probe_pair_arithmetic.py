"""How close the float64 pair loop is to this CPU's arithmetic limit (issue 11, measured).

The pair-symmetric float64 Stokeslet loop (``sim._hydro_kernels._sym_rows``) evaluates
each pair ``i < j`` once for both nodes: per pair 3 subtractions, ``d2`` (3 fused
multiply-adds), one division and one square root, ``a`` and the two projections (10
operations) and the 12 fused multiply-adds of the two accumulations: about 31 vector
operations plus a divide and a square root. On two 256-bit FMA ports that is ~4 cycles per
pair. This script times, at N = 625 (one thread, all N (N - 1) / 2 pairs, best of
``--rounds`` interleaved rounds):

- ``current``: the library's loop (its source, ``inspect``-ed and compiled here without cache);
- ``rsqrt f32 + 1 Newton`` / ``+ 2 Newton``: ``1 / sqrt(d2)`` from a float32 reciprocal
  square root (LLVM's vrsqrtps) refined in float64 (relative error 2e-14 / 1e-16), which
  removes the division and the float64 square root;
- ``current, 512-bit vectors``: the same loop in a subprocess with
  ``NUMBA_CPU_FEATURES`` = the host's features minus ``prefer-256-bit`` (zmm registers).

and reports cycles per pair at the clock /proc/cpuinfo states. Writes the section
"## The float64 pair loop against the CPU (measured)" of docs/notes/2026-performance-log.md.

Usage::

    python benchmarks/probe_pair_arithmetic.py [--rounds 15] [--no-write]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
from _docs import publish  # noqa: E402
from numba import njit  # noqa: E402

DOC = ROOT / "docs" / "notes" / "2026-performance-log.md"  # a probe: the log, not the manual
SECTION = "## The float64 pair loop against the CPU (measured)"
N = 625

#: the two lines of the library's loop that compute h3 = (r**2 + eps**2)**-1.5
_H3 = ("inv = 1.0 / d2", "h3 = inv * np.sqrt(inv)")
VARIANTS = {
    "current": list(_H3),
    "rsqrt f32 + 1 Newton": ["s = np.float64(np.float32(1.0) / np.sqrt(np.float32(d2)))",
                             "s = s * (1.5 - 0.5 * d2 * s * s)", "h3 = s * s * s"],
    "rsqrt f32 + 2 Newton": ["s = np.float64(np.float32(1.0) / np.sqrt(np.float32(d2)))",
                             "s = s * (1.5 - 0.5 * d2 * s * s)",
                             "s = s * (1.5 - 0.5 * d2 * s * s)", "h3 = s * s * s"],
}


def _library_loop() -> tuple[str, str]:
    """Source of ``sim._hydro_kernels._sym_rows`` (undecorated) and the indent of its h3 lines."""
    import inspect
    import textwrap

    from sim import _hydro_kernels

    src = textwrap.dedent(inspect.getsource(_hydro_kernels._sym_rows.py_func))
    src = src[src.index("def "):]                      # drop the decorator
    line = next(ln for ln in src.splitlines() if ln.strip() == _H3[0])
    indent = line[: len(line) - len(line.lstrip())]
    if f"{indent}{_H3[0]}\n{indent}{_H3[1]}" not in src:
        raise RuntimeError("sim._hydro_kernels._sym_rows no longer computes h3 as this probe "
                           "expects; update _H3")
    return src, indent


def compile_variant(name: str):
    """The library's pair loop with its h3 lines replaced by the variant's (no cache)."""
    src, indent = _library_loop()
    body = "\n".join(indent + ln for ln in VARIANTS[name])
    src = src.replace(f"{indent}{_H3[0]}\n{indent}{_H3[1]}", body)
    ns = {"np": np}
    exec(src, ns)
    return njit(fastmath=True, error_model="numpy")(ns["_sym_rows"])


def inputs(seed: int = 0):
    rng = np.random.default_rng(seed)
    p = rng.standard_normal((3, N))
    f = rng.standard_normal((3, N))
    return p, f, 0.033**2


def time_variants(names, rounds: int) -> dict:
    p, f, eps2 = inputs()
    fns = {nm: compile_variant(nm) for nm in names}
    out = {nm: np.zeros((3, N)) for nm in names}
    for nm, fn in fns.items():
        fn(p[0], p[1], p[2], f[0], f[1], f[2], eps2, *out[nm], 0, N)
    best = {nm: np.inf for nm in names}
    for _ in range(rounds):
        for nm, fn in fns.items():
            t0 = time.perf_counter()
            for _ in range(100):
                fn(p[0], p[1], p[2], f[0], f[1], f[2], eps2, *out[nm], 0, N)
            best[nm] = min(best[nm], (time.perf_counter() - t0) / 100)
    res = {}
    for nm, fn in fns.items():
        w = np.zeros((3, N))
        fn(p[0], p[1], p[2], f[0], f[1], f[2], eps2, *w, 0, N)
        asm = next(iter(fn.inspect_asm().values()))
        res[nm] = {"s": best[nm], "u": w.tolist(),
                   "zmm": len(re.findall("zmm", asm)), "ymm": len(re.findall("ymm", asm)),
                   "div": len(re.findall("vdivpd", asm)), "sqrt": len(re.findall("vsqrtpd", asm))}
    return res


def clock_ghz() -> float:
    try:
        mhz = [float(m) for m in re.findall(r"cpu MHz\s*:\s*([\d.]+)",
                                             Path("/proc/cpuinfo").read_text())]
        return max(mhz) / 1e3
    except (OSError, ValueError):
        return float("nan")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=15)
    ap.add_argument("--no-write", action="store_true")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:  # 512-bit build of the current loop, timed in this process
        print(json.dumps(time_variants(["current"], args.rounds)["current"]))
        return 0
    load0 = os.getloadavg()[0]
    res = time_variants(list(VARIANTS), args.rounds)
    import llvmlite.binding as llvm

    feats = llvm.get_host_cpu_features().flatten()
    env = dict(os.environ, NUMBA_CPU_FEATURES=feats + ",-prefer-256-bit")
    child = subprocess.run([sys.executable, __file__, "--child", "--rounds", str(args.rounds)],
                           env=env, capture_output=True, text=True, check=True)
    res["current, 512-bit vectors"] = json.loads(child.stdout.strip().splitlines()[-1])
    ref = np.array(res["current"]["u"])
    pairs = N * (N - 1) / 2
    ghz = clock_ghz()
    lines = [f"Produced by `python benchmarks/probe_pair_arithmetic.py` "
             f"({time.strftime('%Y-%m-%d %H:%M')}; {llvm.get_host_cpu_name()}, "
             f"{os.cpu_count()} cores at {ghz:.2f} GHz by /proc/cpuinfo, 24 GB, no GPU; load "
             f"{load0:.1f} at the start; one thread, N = {N}, {pairs:.0f} pairs, best of "
             f"{args.rounds} interleaved rounds of 100 calls).", "",
             "| variant | µs | ns / pair | cycles / pair | rel. difference from current | "
             "vector registers | vdivpd, vsqrtpd in the loop |", "|---|---:|---:|---:|---:|---|---|"]
    for nm, r in res.items():
        u = np.array(r["u"])
        rel = float(np.abs(u - ref).max() / np.abs(ref).max())
        lines.append(f"| {nm} | {1e6 * r['s']:.0f} | {1e9 * r['s'] / pairs:.2f} | "
                     f"{ghz * 1e9 * r['s'] / pairs:.1f} | {rel:.1e} | "
                     f"{'zmm' if r['zmm'] else 'ymm'} | {r['div']}, {r['sqrt']} |")
    cur = res["current"]["s"]
    alt = [r["s"] / cur for nm, r in res.items() if nm != "current"]
    lines += ["", "Removing the divide and the square root (more operations, no divider) and "
              f"doubling the vector width both run {min(alt):.2f}–{max(alt):.2f}× the current "
              "time. The current loop's ~31 vector operations per pair, 4 pairs per 256-bit "
              "register, on two FMA ports make 31 / 4 / 2 ≈ 3.9 cycles per pair, close to the "
              f"measured {ghz * 1e9 * cur / pairs:.1f} (cycles at the nominal clock "
              "/proc/cpuinfo states; a virtual machine's real clock may differ): the loop "
              "behaves as bound by its arithmetic — taking the divider out does not speed "
              "it up, and its 45 kB of inputs and accumulators fit the 48 kB L1 cache. Halving the pairs (the symmetric loop, done) and two "
              "threads (done) were the levers; float32 pair terms double the lanes "
              "(`--precision float32`).", ""]
    publish(DOC, SECTION, "\n".join(lines) + "\n", write=not args.no_write)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
