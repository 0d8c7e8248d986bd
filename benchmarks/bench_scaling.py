"""Scale: direct regularized-Stokeslet summation against a fast multipole code.

Times one evaluation of the sheet's own velocities (a slightly bent, rough disk;
seeded random forces with zero net force) with the public
:class:`sim.hydro.StokesletEvaluator` (float64 and float32, pair-symmetric, one and
two numba threads) for n_rings 6 ... 48 (N = 169 ... 9409) and on larger meshes of
the same family (N up to ~80,000), against the Flatiron FMM3D library
(``fmm3dpy``, optional: not a dependency of the project; ``pip install fmm3dpy``).

FMM3D sums *singular* Stokeslets (``stfmm3d``; the 1/(8 pi) included, self term
omitted). The regularized sum is recovered as

    u_reg = FMM_singular + f_i / (4 pi eps)                   (self term)
            + eps**2 * K2 f   (one Laplace-dipole FMM, gradient: lfmm3d)
            + near correction over pairs with r < c eps  (cKDTree + numba),

where ``G_reg = G_sing + eps**2 K2 + O(eps**4 / r**5)`` with
``8 pi K2 f = f / (2 r**3) - 3 (f . r) r / (2 r**5)``; without the ``eps**2`` term the
neglected tail decays only like ``eps**2 / r**3`` (error ~ 1/c**2). Accuracy of each
variant is measured against the direct float64 regularized sum.

All variants of one N are timed interleaved, round by round, and the minimum and
median over the rounds are reported (the 2 cores are shared with other jobs).
Prints the tables, writes the "## Scale: direct summation against a fast multipole
code" section of docs/performance.md and docs/perf_scaling.png.

Usage (from the repository root; ~6 min; two threads need ``NUMBA_NUM_THREADS=2``)::

    NUMBA_NUM_THREADS=2 python benchmarks/bench_scaling.py [--no-write] [--quick]
        [--fmm3d-path DIR]   # a local fmm3dpy build, e.g. one compiled with -march=native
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

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # as the CLI does (before numba starts)

import numba  # noqa: E402
import numpy as np  # noqa: E402
from _docs import replace_section, time_interleaved  # noqa: E402  (benchmarks/ is the script's folder)
from scipy.spatial import cKDTree  # noqa: E402

from sim.hydro import StokesletEvaluator, default_epsilon  # noqa: E402
from sim.mesh import disk_mesh  # noqa: E402

fmm3dpy = None               # optional: imported in main() (--fmm3d-path), see _import_fmm

TITLE = "## Scale: direct summation against a fast multipole code"
RINGS = (6, 8, 12, 16, 24, 32, 40, 48)
LARGE_RINGS = (72, 100, 141)          # N = 20,881 / 40,401 / 80,089 (same mesh family)
FMM_PRECISIONS = (1e-3, 1e-6, 1e-9)
NEAR_C = (4, 6, 8, 12, 16, 20)        # near-correction radii, in units of eps
LARGE_N = 20000                       # N from which both costs are in their large-N regime
TARGET_ERR = 1e-6                     # "as accurate as float32 direct" (~3e-7 measured)
RHS_PER_STRAIN = 400                  # RKC at tol 1e-4, n_rings 12 (section "Time integration")
FOUR_PI = 4.0 * np.pi
EIGHT_PI = 8.0 * np.pi


# ----------------------------------------------------------------------------- the case

def case(n_rings: int, rng: np.random.Generator):
    """Points (N, 3) of a bent, slightly rough disk; net-force-free random forces; eps."""
    mesh = disk_mesh(n_rings)
    p = mesh.points.copy()
    p[:, 2] = 0.1 * p[:, 0] ** 2 + 0.05 * mesh.spacing * rng.standard_normal(mesh.n_nodes)
    f = rng.standard_normal(p.shape)
    f -= f.mean(axis=0)
    return p, f, default_epsilon(mesh)


# ----------------------------------------------------------------------------- FMM route

@numba.njit(cache=True, fastmath=True, error_model="numpy")
def near_correction(p, f, eps, pi, pj, with_eps2, out):
    """Add ``(G_reg - G_sing [- eps**2 K2]) f`` over the pairs (pi[k], pj[k]) to ``out``.

    Both directions of each pair; ``with_eps2`` also subtracts the eps**2 term that
    the Laplace-dipole FMM adds. ``out`` (N, 3) is updated in place.
    """
    e2 = eps * eps
    c = 1.0 / (8.0 * np.pi)
    for k in range(pi.shape[0]):
        i = pi[k]
        j = pj[k]
        dx = p[i, 0] - p[j, 0]
        dy = p[i, 1] - p[j, 1]
        dz = p[i, 2] - p[j, 2]
        r2 = dx * dx + dy * dy + dz * dz
        d = r2 + e2
        id3 = 1.0 / (d * np.sqrt(d))
        ir2 = 1.0 / r2
        ir = np.sqrt(ir2)
        ir3 = ir * ir2
        # scalar coefficients of f and of (f . r) r
        a = (r2 + 2.0 * e2) * id3 - ir
        b = id3 - ir3
        if with_eps2:
            a -= 0.5 * e2 * ir3
            b += 1.5 * e2 * ir3 * ir2
        a *= c
        b *= c
        frj = f[j, 0] * dx + f[j, 1] * dy + f[j, 2] * dz
        fri = f[i, 0] * dx + f[i, 1] * dy + f[i, 2] * dz
        out[i, 0] += a * f[j, 0] + b * frj * dx
        out[i, 1] += a * f[j, 1] + b * frj * dy
        out[i, 2] += a * f[j, 2] + b * frj * dz
        out[j, 0] += a * f[i, 0] + b * fri * dx
        out[j, 1] += a * f[i, 1] + b * fri * dy
        out[j, 2] += a * f[i, 2] + b * fri * dz


def fmm_singular(p, f, prec):
    """Singular Stokeslet sum at the nodes (self term omitted), FMM3D; (N, 3)."""
    out = fmm3dpy.stfmm3d(eps=prec, sources=np.ascontiguousarray(p.T),
                          stoklet=np.ascontiguousarray(f.T), ifppreg=1)
    return out.pot.reshape(3, -1).T


def fmm_eps2_term(p, f, eps, prec):
    """``eps**2 K2 f`` summed (self omitted) by one Laplace-dipole FMM with gradients.

    lfmm3d's dipole potential is ``v . grad_y (1 / 4 pi |x - y|)``, so its gradient is
    ``-H(1/r) v / (4 pi)``; ``8 pi K2 f = -H(1/r) f / 2`` gives the factor eps**2 / 4.
    """
    out = fmm3dpy.lfmm3d(eps=prec, sources=np.ascontiguousarray(p.T),
                         dipvec=np.ascontiguousarray(f.T), pg=2)
    return 0.25 * eps * eps * out.grad.reshape(3, -1).T


def near_pairs(p, radius):
    """(K, 2) index pairs i < j closer than ``radius`` (cKDTree built on the spot)."""
    return cKDTree(p).query_pairs(radius, output_type="ndarray")


def near_step(p, f, eps, c, with_eps2, out):
    pr = near_pairs(p, c * eps)
    near_correction(p, f, eps, pr[:, 0], pr[:, 1], with_eps2, out)
    return pr.shape[0]


def fmm_regularized(p, f, eps, prec, c, *, with_eps2=True, parts=None):
    """The regularized sum by FMM + self term [+ eps**2 FMM] + near correction; (N, 3)."""
    u = fmm_singular(p, f, prec) if parts is None else parts[0].copy()
    u += f / (FOUR_PI * eps)
    if with_eps2:
        u += fmm_eps2_term(p, f, eps, prec) if parts is None else parts[1]
    if c:
        near_step(p, f, eps, c, with_eps2, u)
    return u


# ----------------------------------------------------------------------------- timing

def rounds_for(n: int, quick: bool) -> int:
    r = 15 if n <= 2500 else 7 if n <= 10000 else 3
    return max(2, r // 3) if quick else r


def direct_fns(p, f, eps, threads_max):
    """{(label, threads): callable} for the direct evaluator variants."""
    n = p.shape[0]
    fns = {}
    for label, precision, parallel, threads in (("float64", "float64", False, 1),
                                                ("float32", "float32", False, 1),
                                                ("float64", "float64", True, 2),
                                                ("float32", "float32", True, 2)):
        if threads > threads_max:
            continue
        numba.set_num_threads(threads)
        ev = StokesletEvaluator(n, eps, precision=precision, parallel=parallel)
        o = np.empty((n, 3))

        def fn(ev=ev, o=o, threads=threads):
            numba.set_num_threads(threads)
            ev(p, f, o)
        fns[(f"direct {label}", threads)] = fn
    numba.set_num_threads(1)
    return fns


def fmm_fns(p, f, eps, c_star, large):
    """{(label, 1): callable} for the FMM pieces and the assembled regularized sum."""
    n = p.shape[0]
    fns = {}
    for prec in (1e-3,) if large else FMM_PRECISIONS:
        fns[(f"FMM singular {prec:.0e}", 1)] = lambda prec=prec: fmm_singular(p, f, prec)
    fns[("FMM eps2 term 1e-06", 1)] = lambda: fmm_eps2_term(p, f, eps, 1e-6)
    o = np.zeros((n, 3))
    for c in (c_star,) if large else (4, 8, c_star):
        fns[(f"near c={c}", 1)] = lambda c=c: near_step(p, f, eps, c, True, o)
    fns[(f"FMM regularized 1e-06 c={c_star}", 1)] = lambda: fmm_regularized(p, f, eps, 1e-6,
                                                                            c_star)
    return fns


def run_timings(rings, large_rings, c_star, seed, quick, threads_max):
    rows = []
    for nr in tuple(rings) + tuple(large_rings):
        rng = np.random.default_rng([seed, nr])
        p, f, eps = case(nr, rng)
        n = p.shape[0]
        large = nr in large_rings
        fns = direct_fns(p, f, eps, 1 if large else threads_max)
        if fmm3dpy is not None:
            fns.update(fmm_fns(p, f, eps, c_star, large))
        t0 = time.perf_counter()
        res = time_interleaved(fns, rounds_for(n, quick), min_seconds=0.02)
        rows.append({"n": n, "n_rings": nr, "eps": eps, "times": res,
                     "rounds": rounds_for(n, quick), "pairs_per_node": {
                         c: 2.0 * near_pairs(p, c * eps).shape[0] / n for c in (4, 8, c_star)}})
        best = {k[0]: v[1] for k, v in res.items()}
        print(f"N={n:6d} (n_rings {nr:3d}) {time.perf_counter() - t0:6.1f} s  "
              + "  ".join(f"{k}: {1e3 * v:.2f} ms" for k, v in best.items()
                          if k.startswith(("direct float", "FMM reg"))), flush=True)
    numba.set_num_threads(threads_max)
    return rows


# ----------------------------------------------------------------------------- accuracy

def run_accuracy(rings, seed):
    """Relative errors ||u - u_direct64|| / ||u_direct64|| of each route, per N."""
    out = {}
    for nr in rings:
        rng = np.random.default_rng([seed, nr])
        p, f, eps = case(nr, rng)
        n = p.shape[0]
        numba.set_num_threads(1)
        u64 = StokesletEvaluator(n, eps)(p, f, np.empty((n, 3)))
        u32 = StokesletEvaluator(n, eps, precision="float32")(p, f, np.empty((n, 3)))
        norm = np.linalg.norm(u64)

        def err(u, u64=u64, norm=norm):
            return float(np.linalg.norm(u - u64) / norm)

        e = {"float32 direct": err(u32)}
        if fmm3dpy is not None:
            ref = (fmm_singular(p, f, 1e-12), fmm_eps2_term(p, f, eps, 1e-12))
            e["singular FMM + self term, no correction"] = err(
                fmm_regularized(p, f, eps, 0, 0, with_eps2=False, parts=ref))
            e["singular FMM + eps² term, no near correction"] = err(
                fmm_regularized(p, f, eps, 0, 0, parts=ref))
            for c in NEAR_C:
                e[f"plain near correction c={c}"] = err(
                    fmm_regularized(p, f, eps, 0, c, with_eps2=False, parts=ref))
            for c in NEAR_C:
                e[f"eps² term + near correction c={c}"] = err(
                    fmm_regularized(p, f, eps, 0, c, parts=ref))
            for prec in FMM_PRECISIONS:
                e[f"FMM precision {prec:.0e} alone (vs 1e-12)"] = float(
                    np.linalg.norm(fmm_singular(p, f, prec) - ref[0]) / norm)
            for prec in FMM_PRECISIONS:
                for c in (8, 16, 20):
                    e[f"assembled, precision {prec:.0e}, c={c}"] = err(
                        fmm_regularized(p, f, eps, prec, c))
        out[n] = (nr, e)
        print(f"accuracy N={n}: " + ", ".join(f"{k} {v:.1e}" for k, v in e.items()),
              flush=True)
    return out


def choose_c(acc) -> int:
    """Smallest near radius whose assembled error at FMM precision 1e-6 is <= TARGET_ERR
    on every N measured (the largest tried otherwise)."""
    for c in (8, 16, 20):
        if all(e.get(f"assembled, precision 1e-06, c={c}", np.inf) <= TARGET_ERR
               for _, e in acc.values()):
            return c
    return 20


# ----------------------------------------------------------------------------- report

def fit_power(ns, ts):
    """Least-squares slope and prefactor of log t = log a + k log N."""
    k, loga = np.polyfit(np.log(ns), np.log(ts), 1)
    return float(k), float(np.exp(loga))


def analyse(rows, c_star):
    """Fits and crossovers from the min times (seconds)."""
    def series(key):
        pts = [(r["n"], r["times"][key][1]) for r in rows if key in r["times"]]
        return np.array([q[0] for q in pts]), np.array([q[1] for q in pts])

    res = {}
    for key in (("direct float64", 1), ("direct float32", 1), ("direct float64", 2),
                ("direct float32", 2)):
        ns, ts = series(key)
        big = ns >= 2000
        if big.sum() >= 2:
            k, _ = fit_power(ns[big], ts[big])
            # t = a N^2 in the large-N regime (arrays out of cache): the largest N measured
            huge = ns >= LARGE_N if (ns >= LARGE_N).any() else big
            a = ts[huge] / ns[huge] ** 2
            res[key] = {"slope": k, "a2": float(np.median(a)), "a2_lo": float(a.min()),
                        "a2_hi": float(a.max())}
    fkey = (f"FMM regularized 1e-06 c={c_star}", 1)
    ns, ts = series(fkey)
    if len(ns) >= 2:
        big = ns >= 9000
        k, _ = fit_power(ns[big] if big.sum() >= 2 else ns, ts[big] if big.sum() >= 2 else ts)
        huge = ns >= LARGE_N if (ns >= LARGE_N).any() else big
        per_node = ts[huge] / ns[huge] if huge.any() else ts[-1:] / ns[-1:]
        b1 = float(np.median(per_node))            # seconds per node at the largest N
        res["fmm"] = {"slope": k, "b1": b1, "b1_lo": float(per_node.min()),
                      "b1_hi": float(per_node.max()), "key": fkey}
        for key in list(res):
            if key == "fmm":
                continue
            res[key]["crossover"] = b1 / res[key]["a2"]     # a N^2 = b N
            res[key]["crossover_low"] = res["fmm"]["b1_lo"] / res[key]["a2_hi"]
            res[key]["crossover_high"] = res["fmm"]["b1_hi"] / res[key]["a2_lo"]
            measured = [r["n"] for r in rows if key in r["times"] and fkey in r["times"]
                        and r["times"][fkey][1] < r["times"][key][1]]
            res[key]["measured_crossover"] = min(measured) if measured else None
        ns1, ts1 = series(("FMM singular 1e-03", 1))
        huge1 = ns1 >= LARGE_N if (ns1 >= LARGE_N).any() else ns1 >= ns1.max()
        res["fmm_cheapest_b1"] = float((ts1[huge1] / ns1[huge1]).min())
    return res


def _c_slope(acc, prefix: str) -> float:
    """-d log(error) / d log(c) of the near-correction rows at the largest N."""
    e = acc[max(acc)][1]
    cs = [c for c in NEAR_C if f"{prefix} c={c}" in e]
    if len(cs) < 2:
        return float("nan")
    return -fit_power(cs, [e[f"{prefix} c={c}"] for c in cs])[0]


def _sig(x: float) -> str:
    """Two significant figures with thousands separators: 291891 -> '290,000'."""
    return f"{float(f'{x:.2g}'):,.0f}"


def fmt_ms(t):
    return "–" if t is None else f"{1e3 * t[1]:.3g} / {1e3 * t[0]:.3g}"


def table_times(rows, c_star) -> str:
    cols = [("direct float64", 1), ("direct float32", 1), ("direct float64", 2),
            ("direct float32", 2), ("FMM singular 1e-03", 1), ("FMM singular 1e-06", 1),
            ("FMM singular 1e-09", 1), ("FMM eps2 term 1e-06", 1), (f"near c={c_star}", 1),
            (f"FMM regularized 1e-06 c={c_star}", 1)]
    heads = ["direct f64, 1 thr", "direct f32, 1 thr", "direct f64, 2 thr",
             "direct f32, 2 thr", "FMM sing. 1e-3", "FMM sing. 1e-6",
             "FMM sing. 1e-9", "FMM ε² term 1e-6", f"near c={c_star}",
             f"**FMM regularized** (1e-6, ε², c={c_star})"]
    out = ["| N (n_rings) | rounds | " + " | ".join(heads)
           + " | s/strain unit: direct f32 / FMM reg. |",
           "|---:|---:|" + "---:|" * len(heads) + "---:|"]
    for r in rows:
        t = r["times"]
        d32 = t.get(("direct float32", 1))
        fr = t.get(cols[-1])
        spu = (f"{RHS_PER_STRAIN * d32[1]:.3g} / "
               + ("–" if fr is None else f"{RHS_PER_STRAIN * fr[1]:.3g}"))
        out.append(f"| {r['n']} ({r['n_rings']}) | {r['rounds']} | "
                   + " | ".join(fmt_ms(t.get(c)) for c in cols) + f" | {spu} |")
    return "\n".join(out)


def table_accuracy(acc) -> str:
    ns = list(acc)
    keys = list(next(iter(acc.values()))[1])
    out = ["| route | " + " | ".join(f"N = {n} ({acc[n][0]})" for n in ns) + " |",
           "|---|" + "---:|" * len(ns)]
    for k in keys:
        out.append(f"| {k} | " + " | ".join(f"{acc[n][1][k]:.1e}" for n in ns) + " |")
    return "\n".join(out)


def chart(rows, c_star, an, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 5))
    styles = [(("direct float64", 1), "direct float64, 1 thread", "tab:blue", "o-"),
              (("direct float32", 1), "direct float32, 1 thread", "tab:orange", "o-"),
              (("direct float64", 2), "direct float64, 2 threads", "tab:blue", "s--"),
              (("FMM singular 1e-03", 1), "FMM3D singular only, 1e-3", "tab:gray", "^:"),
              (("FMM singular 1e-09", 1), "FMM3D singular only, 1e-9", "k", "v:"),
              ((f"FMM regularized 1e-06 c={c_star}", 1),
               f"FMM3D regularized (1e-6, ε² term, near c={c_star})", "tab:green", "D-")]
    for key, label, color, st in styles:
        pts = [(r["n"], r["times"][key][1]) for r in rows if key in r["times"]]
        if pts:
            ax.plot(*zip(*pts), st, color=color, label=label, ms=4)
    if "fmm" in an:                            # the fits, out to the crossovers
        nx = np.geomspace(9000, 1.5 * an[("direct float32", 1)]["crossover"], 50)
        ax.plot(nx, an["fmm"]["b1"] * nx, color="tab:green", lw=0.8, alpha=0.6)
        for key, color in ((("direct float64", 1), "tab:blue"),
                           (("direct float32", 1), "tab:orange")):
            ax.plot(nx, an[key]["a2"] * nx ** 2, color=color, lw=0.8, alpha=0.6)
            ax.plot(an[key]["crossover"], an["fmm"]["b1"] * an[key]["crossover"], "x",
                    color=color, ms=8)
        ax.plot([], [], color="gray", lw=0.8, label="fits a·N², b·N; × crossovers")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("N (nodes)")
    ax.set_ylabel("seconds per evaluation (best of the rounds)")
    sec = ax.secondary_yaxis("right", functions=(lambda t: t * RHS_PER_STRAIN,
                                                 lambda s: s / RHS_PER_STRAIN))
    sec.set_ylabel(f"seconds per strain unit at {RHS_PER_STRAIN} evaluations")
    ax.axvline(9409, color="k", lw=0.6, alpha=0.4)
    ax.text(9409, ax.get_ylim()[0] * 1.5, " n_rings 48", fontsize=7)
    ax.grid(True, which="both", alpha=0.2)
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title("Regularized Stokeslet sum: direct (O(N²)) against FMM3D (O(N))", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def section(rows, acc, an, c_star, seconds, load0, load1, seed, threads_max) -> str:
    r9 = next((r for r in rows if r["n"] == 9409), rows[-1])
    t9 = r9["times"]
    fkey = (f"FMM regularized 1e-06 c={c_star}", 1)
    d64 = an.get(("direct float64", 1), {})
    d32 = an.get(("direct float32", 1), {})
    lines = []
    if fmm3dpy is None:
        lines.append("fmm3dpy is not installed: only the direct timings were measured.")
    else:
        f9 = t9[fkey][1]
        lines.append(
            f"- At n_rings 48 (N = {r9['n']}) one direct evaluation takes "
            f"{1e3 * t9[('direct float64', 1)][1]:.0f} ms (float64) / "
            f"{1e3 * t9[('direct float32', 1)][1]:.0f} ms (float32) on one thread; FMM3D "
            f"at the same accuracy (precision 1e-6, ε² term, near correction c = {c_star}) "
            f"takes {1e3 * f9:.0f} ms, **{f9 / t9[('direct float64', 1)][1]:.1f}× slower than "
            f"float64 direct and {f9 / t9[('direct float32', 1)][1]:.1f}× slower than float32 "
            "direct**. Even its singular sum alone at precision 1e-3 "
            f"({1e3 * t9[('FMM singular 1e-03', 1)][1]:.0f} ms) is slower than the whole "
            "direct float32 sum.")
        fm = an["fmm"]
        lines.append(
            f"- Fits (min times, N ≥ 2000): direct float64 ∝ N^{d64['slope']:.2f}, "
            f"float32 ∝ N^{d32['slope']:.2f} (above 2: the larger N leave the caches, and "
            f"the load); FMM regularized ∝ N^{fm['slope']:.2f} over N ≥ 9000 (not yet 1: its "
            "cost per node still grows). Crossover a·N² = b·N with a and b from the three "
            f"largest N (≥ {LARGE_N:,}, both in their large-N regime; b = "
            f"{1e6 * fm['b1']:.0f} µs per node): **N ≈ {_sig(d64['crossover'])} "
            f"({_sig(d64['crossover_low'])}–{_sig(d64['crossover_high'])}) against float64 "
            f"direct, N ≈ {_sig(d32['crossover'])} ({_sig(d32['crossover_low'])}–"
            f"{_sig(d32['crossover_high'])}) against float32 direct** (median; range from the "
            "spread of a and b; one thread each; the FMM3D build is serial, so against "
            "two-thread direct summation on free cores the crossover moves further out)"
            + (f"; measured: FMM faster than float64 direct from N = "
               f"{d64['measured_crossover']:,}" if d64.get("measured_crossover") else
               "; no measured N has the assembled FMM route faster") + ".")
        lines.append(
            f"- Where its time goes at N = {r9['n']}: singular FMM at 1e-6 "
            f"{1e3 * t9[('FMM singular 1e-06', 1)][1]:.0f} ms, ε² Laplace-dipole FMM "
            f"{1e3 * t9[('FMM eps2 term 1e-06', 1)][1]:.0f} ms, near correction "
            f"(c = {c_star}, {r9['pairs_per_node'][c_star]:.0f} pairs per node, tree "
            f"included) {1e3 * t9[(f'near c={c_star}', 1)][1]:.0f} ms: the near field is cheap; "
            "the FMM itself is what costs. FMM3D evaluates small N directly (precision "
            "1e-6 alone shows 0 error at N = 625).")
        lines.append(
            f"- Lower bound for any FMM3D route: the singular sum alone at precision 1e-3 "
            f"(error ~4e-2 against the regularized sum) costs {1e6 * an['fmm_cheapest_b1']:.0f} "
            f"µs per node at best (N ≥ {LARGE_N:,}); it beats float32 direct only beyond N ≈ "
            f"{_sig(an['fmm_cheapest_b1'] / d32['a2'])} and float64 direct beyond N ≈ "
            f"{_sig(an['fmm_cheapest_b1'] / d64['a2'])}.")
    ratio = ("i.e. at meshes with "
             f"{d64['crossover_low'] / 9409:.0f}–{d32['crossover_high'] / 9409:.0f}× the nodes of "
             "n_rings 48" if d32.get("crossover") and d64.get("crossover")
             else "beyond the measured range")
    spu = [(r["n"], RHS_PER_STRAIN * r["times"][("direct float32", 1)][1]) for r in rows]
    lines.append(
        f"- Time per strain unit at {RHS_PER_STRAIN} evaluations (direct float32, one "
        "thread): " + ", ".join(f"N = {n}: {s:.3g} s" for n, s in spu) + ". The paper's "
        f"800 strain units at n_rings 48 would take ≈ {800 * spu[RINGS.index(48)][1] / 3600:.1f} h "
        "of Stokeslet sums alone if the evaluation count stayed at 400; it does not: the "
        "spectral radius grows ∝ 1/h (1778, 2378, 3574 at n_rings 6, 8, 12, section \"Time "
        "integration\") and RKC's evaluations per strain unit with it (269, 302, 366 at tol "
        "1e-4, ≈ n_rings^0.44), so ≈ 680 at n_rings 48 (extrapolated), ≈ 1.7× more."
        if 48 in RINGS and len(spu) >= len(RINGS) else "")
    if len(spu) >= 2:
        # N at which 800 strain units cost a budget, log-log interpolated between measured N
        ln_n = np.log([q[0] for q in spu])
        ln_run = np.log([800 * q[1] for q in spu])

        def n_for(seconds):
            return float(np.exp(np.interp(np.log(seconds), ln_run, ln_n)))
        hour, day = n_for(3600.0), n_for(86400.0)
        lines.append(
            "- As a run-time budget (direct float32, one thread, 400 evaluations per strain "
            "unit, Stokeslet sums only, interpolated between the measured N): the paper's 800 "
            f"strain units take 1 hour at N ≈ {_sig(hour)} and 1 day at N ≈ {_sig(day)}"
            f" (n_rings ≈ {np.sqrt(hour) / 2:.0f} and {np.sqrt(day) / 2:.0f}), well below "
            "the FMM crossover: "
            "beyond that the limit is the run time of either method, not the choice "
            "between them.")
    return f"""\
One evaluation of the sheet's own regularized-Stokeslet velocities at the default ε
(0.4 h), against N, directly (`sim.hydro.StokesletEvaluator`: pair-symmetric float64,
pair-symmetric float32; two threads: the parallel forms of the same kernels, forced) and with the Flatiron fast multipole library FMM3D (`fmm3dpy` 2.1.0, here
{fmm_origin()}; serial). The PyPI wheel is a generic x86-64 build (no AVX instructions, no
OpenMP runtime linked); the timed one was built from the same sdist for this CPU:
`FFLAGS="-O3 -march=native -funroll-loops" pip install --no-binary fmm3dpy --no-deps
--target DIR fmm3dpy==2.1.0` (gfortran 12), then `--fmm3d-path DIR`. It is 1.2–1.6× faster
than the wheel (measured separately, best of 3, load 2.8: `stfmm3d` at N = 2401, precision
1e-6, 0.139 s against 0.221 s; at N = 9409, 0.676 s against 0.789 s). Case: `disk_mesh(n_rings)` bent to
z = 0.1 x² with roughness 0.05 h, seeded random forces with zero net force (seed {seed}).
n_rings 6–48 are the issue's range; 72, 100, 141 (N ≈ 21k, 40k, 80k, same mesh family, ε ∝ h)
only locate the crossover (one thread, FMM precisions 1e-3 and 1e-6).
Machine: {os.cpu_count()} cores ({platform.processor() or platform.machine()}), 24 GB, no GPU;
numba {numba.__version__} (up to {threads_max} threads), NumPy {np.__version__}. The cores
were shared with other engineers' jobs: load average {load0:.1f} before, {load1:.1f} after;
all variants of one N are timed interleaved, round by round (batches ≥ 20 ms), and cells
give **min / median ms** over the rounds. Produced by
`NUMBA_NUM_THREADS=2 python benchmarks/bench_scaling.py{' --fmm3d-path DIR' if fmm_origin().startswith('a local') else ''}` ({seconds:.0f} s,
{_dt.date.today().isoformat()}).

FMM3D sums *singular* Stokeslets (`stfmm3d`, 1/(8π) included, self term omitted; checked
against a direct singular sum: 5e-15 relative at N = 300, precision 1e-12). The regularized sum is assembled as
u = FMM singular + f_i/(4πε) (self term) + ε²K₂f (one Laplace-dipole FMM with gradients,
`lfmm3d`) + a near correction (G_reg − G_sing − ε²K₂)f over pairs with r < cε (scipy
`cKDTree.query_pairs` built each call + a numba loop), using
G_reg = G_sing + ε²K₂ + O(ε⁴/r⁵), 8πK₂f = f/(2r³) − 3(f·r)r/(2r⁵). The blob of
Cortez et al. differs from the singular kernel only algebraically (ε²/r³), so the plain
near correction (without the ε² term) converges like 1/c² and cannot reach 1e-6 at any
useful c; with the ε² term the error falls like 1/c⁴ (fitted slopes at N = {max(acc)}, c = 4–20:
{_c_slope(acc, 'plain near correction'):.2f} and {_c_slope(acc, 'eps² term + near correction'):.2f}).
The timed FMM route uses precision 1e-6 and c = {c_star}, the smallest of c = 8, 16, 20 whose
assembled error is ≤ {TARGET_ERR:.0e} at every N of the accuracy table (float32 direct:
a few 1e-7).

Accuracy, ‖u − u_direct,float64‖ / ‖u_direct,float64‖ (FMM parts at precision 1e-12
unless stated):

{table_accuracy(acc)}

Time per evaluation (ms, min / median over the rounds; last column: seconds per strain
unit at {RHS_PER_STRAIN} evaluations, min times):

{table_times(rows, c_star)}

Near-correction pairs per node (both directions): c = 4: {r9['pairs_per_node'][4]:.0f},
c = 8: {r9['pairs_per_node'][8]:.0f}, c = {c_star}: {r9['pairs_per_node'][c_star]:.0f}.

Where direct summation stops being right:
{chr(10).join(lines)}
- So for this problem direct summation is right over the whole range the issue asks about
  (n_rings ≤ 48) and well beyond: on these cores it only stops being the faster choice at
  the crossover above, {ratio}. What stops
  finer meshes first is the run time itself (O(N²) per evaluation × more evaluations per
  strain unit), not the algorithm; at such N the better choice would also need an
  FMM-friendly regularization (a blob whose difference from the singular kernel decays
  exponentially, or the ε² term above plus a c ≈ 16–20 near field) and FMM3D's OpenMP
  build, neither of which is needed here. FMM3D is not a dependency of the project; this
  benchmark imports it optionally.

![Direct summation against FMM3D](perf_scaling.png)
"""


def _save(path, rows, acc, c_star, seconds, load0, load1, threads_max) -> None:
    import json
    enc = [{**r, "times": [[k[0], k[1], v[0], v[1]] for k, v in r["times"].items()],
            "pairs_per_node": {str(c): v for c, v in r["pairs_per_node"].items()}}
           for r in rows]
    Path(path).write_text(json.dumps({
        "rows": enc, "acc": {str(n): v for n, v in acc.items()}, "c_star": c_star,
        "seconds": seconds, "load": [load0, load1], "threads_max": threads_max,
        "fmm_origin": fmm_origin()}))


def _load(path):
    import json
    d = json.loads(Path(path).read_text())
    rows = [{**r, "times": {(a, b): (med, mn) for a, b, med, mn in r["times"]},
             "pairs_per_node": {int(c): v for c, v in r["pairs_per_node"].items()}}
            for r in d["rows"]]
    acc = {int(n): (v[0], v[1]) for n, v in d["acc"].items()}
    return (rows, acc, d["c_star"], d["seconds"], d["load"][0], d["load"][1],
            d["threads_max"])


def _import_fmm(path: Path | None) -> None:
    """Import fmm3dpy (optional) into the module global, from ``path`` first if given."""
    global fmm3dpy
    if path is not None:
        sys.path.insert(0, str(Path(path).resolve()))
    try:
        import fmm3dpy as mod
    except ImportError:
        mod = None
    fmm3dpy = mod


def fmm_origin() -> str:
    if fmm3dpy is None:
        return "not installed"
    here = Path(fmm3dpy.__file__).resolve().parent
    return "the PyPI wheel" if "site-packages" in here.parts else "a local build (below)"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-write", action="store_true", help="print only")
    ap.add_argument("--quick", action="store_true", help="few N, few rounds (a check)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--save", type=Path, default=None,
                    help="also write the measurements to this JSON file")
    ap.add_argument("--load", type=Path, default=None,
                    help="re-render the tables/docs from a --save file (no measuring)")
    ap.add_argument("--fmm3d-path", type=Path, default=None,
                    help="folder holding another fmm3dpy build (searched first)")
    args = ap.parse_args(argv)
    _import_fmm(args.fmm3d_path)
    threads_max = min(2, numba.config.NUMBA_NUM_THREADS)
    if fmm3dpy is None:
        print("fmm3dpy is not installed (pip install fmm3dpy): direct timings only",
              file=sys.stderr)
    rings = (6, 12, 24) if args.quick else RINGS
    large = () if args.quick else LARGE_RINGS
    if args.load is not None:
        rows, acc, c_star, seconds, load0, load1, threads_max = _load(args.load)
    else:
        load0 = os.getloadavg()[0]
        t0 = time.perf_counter()
        acc = run_accuracy((12, 24) if args.quick else (12, 24, 48), args.seed)
        c_star = choose_c(acc) if fmm3dpy is not None else 16
        print(f"near-correction radius: c = {c_star}")
        rows = run_timings(rings, large, c_star, args.seed, args.quick, threads_max)
        seconds = time.perf_counter() - t0
        load1 = os.getloadavg()[0]
        if args.save is not None:
            _save(args.save, rows, acc, c_star, seconds, load0, load1, threads_max)
    an = analyse(rows, c_star)
    print(table_accuracy(acc))
    print(table_times(rows, c_star))
    for k, v in an.items():
        print(k, v)
    print(f"{seconds:.1f} s, load average {load0:.1f} -> {load1:.1f}")
    if not args.no_write and not args.quick:
        docs = ROOT / "docs"
        chart(rows, c_star, an, docs / "perf_scaling.png")
        replace_section(docs / "performance.md", TITLE,
                        section(rows, acc, an, c_star, seconds, load0, load1, args.seed,
                                threads_max))
        print(f"wrote {TITLE!r} in {docs / 'performance.md'} and {docs / 'perf_scaling.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
