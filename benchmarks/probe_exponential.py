"""Fewer evaluations per strain unit: an exponential integrator against RKC (measured, not built).

Issue 11 asks for >= 2x fewer right-hand-side evaluations than RKC at tol 1e-4 at equal
error. The stiffness is linear in character (the in-plane stretching modes through the
mobility, a real spectrum up to rho ~ 4,300 at n_rings 12), which is what exponential
integrators treat exactly: the exponential Rosenbrock–Euler scheme

    y_{n+1} = y_n + h phi_1(h J_n) f(y_n),    J_n = f'(y_n),

is second order, exact for linear problems, and stable for any step; its cost is the
Krylov (Arnoldi) approximation of ``phi_1(h J) f``, one Jacobian-vector product (a
forward difference of ``f``: one evaluation) per Krylov vector, about ``sqrt(h rho)`` of
them. Whether it pays is the error constant of its nonlinear remainder on the flapping
sheet. This script measures, on the paper's case (E_V = 47, Ca = 0.01, n_rings 12), a
window of ``--window`` strain units started from the tight reference's state at t = 2
(after the C-shape start's fast transient):

- RKC (the default, adaptive) at tol 1e-4 and 1e-5;
- exponential Rosenbrock–Euler at fixed steps ``--steps``, Krylov to a relative residual
  estimate of 1e-5 (``m`` grows until it holds);

error as in docs/performance.md ("Time integration"): the largest deviation of Δz(t) and
κ_y(t) at the saves (every 0.5) from an RKC run at tol 1e-7, over the reference's range.
Writes the section "## Fewer evaluations: exponential Rosenbrock (measured, not built)" of
docs/notes/2026-performance-log.md.

Usage::

    python benchmarks/probe_exponential.py [--window 4] [--steps 0.025 0.05 0.1 0.2] [--no-write]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numba  # noqa: E402
import numpy as np  # noqa: E402
import scipy.linalg  # noqa: E402
from _docs import publish  # noqa: E402

from sim.mesh import disk_mesh  # noqa: E402
from sim.model import SheetModel  # noqa: E402
from sim.observables import observables  # noqa: E402
from sim.params import SheetParams, SimConfig  # noqa: E402
from sim.run import MemoryWriter, run_simulation  # noqa: E402

DOC = ROOT / "docs" / "notes" / "2026-performance-log.md"  # a probe: the log, not the manual
SECTION = "## Fewer evaluations: exponential Rosenbrock (measured, not built)"
PARAMS = SheetParams(ev=47.0, ca=0.01)
N_RINGS, T_START, SAVE = 12, 2.0, 0.5
KEYS = ("delta_z", "kappa_y")


class Counted:
    """The sheet's right-hand side on flat vectors, counting evaluations."""

    def __init__(self, model: SheetModel):
        self.model, self.n = model, 0
        self._out = np.empty((model.mesh.n_nodes, 3))

    def __call__(self, y: np.ndarray) -> np.ndarray:
        self.n += 1
        return self.model.rhs(0.0, y.reshape(-1, 3), self._out).ravel().copy()


def phi1_krylov(f: Counted, y, fy, h: float, rtol: float, m_max: int = 160):
    """``phi_1(h J) fy`` by Arnoldi, ``J v`` a forward difference; returns (vector, m).

    Stops when the a-posteriori estimate ``beta h h_{m+1,m} |e_m^T phi_2(h H_m) e_1|``
    (Saad 1992; Hochbruck & Lubich 1997) is below ``rtol * |fy|``.
    """
    beta = np.linalg.norm(fy)
    n = fy.size
    v = np.empty((m_max + 1, n))
    hess = np.zeros((m_max + 1, m_max))
    v[0] = fy / beta
    d = 1e-7 * (1.0 + np.linalg.norm(y))
    phi1 = None
    for j in range(m_max):
        w = (f(y + d * v[j]) - fy) / d
        for i in range(j + 1):               # modified Gram–Schmidt
            hess[i, j] = v[i] @ w
            w -= hess[i, j] * v[i]
        hess[j + 1, j] = np.linalg.norm(w)
        m = j + 1
        if m >= 4 and (m % 2 == 0 or m == m_max or hess[j + 1, j] < 1e-12):
            a = np.zeros((m + 2, m + 2))     # phi_1, phi_2 of h H_m: one augmented expm
            a[:m, :m] = h * hess[:m, :m]
            a[0, m] = a[m, m + 1] = 1.0
            e = scipy.linalg.expm(a)
            phi1 = e[:m, m]
            est = h * hess[m, m - 1] * abs(e[m - 1, m + 1])
            if est < rtol or hess[j + 1, j] < 1e-12:
                return beta * (v[:m].T @ phi1), m
        v[j + 1] = w / hess[j + 1, j]
    return beta * (v[:m_max].T @ phi1), m_max


def exprb_euler(model: SheetModel, y0: np.ndarray, t_end: float, h: float, rtol: float):
    """Fixed-step exponential Rosenbrock–Euler; (observables at the saves, rhs, mean m, s)."""
    f = Counted(model)
    y, t, k = y0.ravel().copy(), 0.0, 1
    obs, ms = [observables(y0, model.mesh)], []
    t0 = time.perf_counter()
    while t < t_end - 1e-12:
        step = min(h, k * SAVE - t)
        fy = f(y)
        w, m = phi1_krylov(f, y, fy, step, rtol)
        ms.append(m)
        y = y + step * w
        t += step
        if abs(t - k * SAVE) < 1e-9:
            obs.append(observables(y.reshape(-1, 3), model.mesh))
            k += 1
    wall = time.perf_counter() - t0
    return {key: np.array([o[key] for o in obs]) for key in KEYS}, f.n, float(np.mean(ms)), wall


def rel_error(obs, ref) -> dict:
    n = len(obs[KEYS[0]])
    return {k: float(np.max(np.abs(obs[k] - ref[k][:n])) / np.ptp(ref[k][:n])) for k in KEYS}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--window", type=float, default=4.0)
    ap.add_argument("--steps", type=float, nargs="+", default=[0.025, 0.05, 0.1, 0.2])
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args(argv)
    numba.set_num_threads(1)
    t_start, load0 = time.perf_counter(), os.getloadavg()[0]
    mesh = disk_mesh(N_RINGS)
    model = SheetModel(mesh, PARAMS)
    w = MemoryWriter()
    run_simulation(PARAMS, SimConfig(n_rings=N_RINGS, t_end=T_START + args.window,
                                     perturbation="c-shape", amplitude=0.1, tol=1e-7), writer=w)
    _, pts, ref = w.arrays()
    k0 = int(round(T_START / SAVE))
    ref = {k: ref[k][k0:] for k in KEYS}
    y0 = pts[k0].copy()
    rows = []
    for tol in (1e-4, 1e-5):
        w2 = MemoryWriter()
        r = run_simulation(PARAMS, SimConfig(n_rings=N_RINGS, t_end=args.window, tol=tol),
                           writer=w2, y0=y0)
        e = rel_error(w2.arrays()[2], ref)
        rows.append(("RKC (default)", f"tol {tol:.0e}", r.integrator["n_rhs"] / args.window,
                     r.integrator["stages_mean"], e, r.wall_s / args.window))
        print(rows[-1], flush=True)
    for h, rtol in [(h, 1e-5) for h in args.steps] + [(0.1, 1e-8)]:
        obs, n_rhs, m_mean, wall = exprb_euler(model, y0, args.window, h, rtol=rtol)
        rows.append(("exp. Rosenbrock–Euler", f"h {h:g}, Krylov {rtol:.0e}", n_rhs / args.window,
                     m_mean, rel_error(obs, ref), wall / args.window))
        print(rows[-1], flush=True)
    load1, total = os.getloadavg()[0], time.perf_counter() - t_start
    rkc = rows[0]
    lines = [
        f"Produced by `python benchmarks/probe_exponential.py` ({time.strftime('%Y-%m-%d')}, "
        f"{total:.0f} s; 2 cores, 24 GB, no GPU, one numba thread, load average {load0:.1f} → "
        f"{load1:.1f}). Case: E_V = 47, Ca = 0.01, n_rings = {N_RINGS} ({mesh.n_nodes} nodes); "
        f"a window of {args.window:g} strain units from the tight reference's state at "
        f"t = {T_START:g} (after the C-shape start's transient). Error: the largest deviation "
        "of Δz and κ_y at the saves from RKC at tol 1e-7, over the reference's range.", "",
        "| method | setting | rhs/strain unit | stages or Krylov vectors per step | "
        "error Δz | error κ_y | s/strain unit |",
        "|---|---|---:|---:|---:|---:|---:|"]
    for name, setting, per_unit, m, e, s in rows:
        lines.append(f"| {name} | {setting} | {per_unit:.0f} | {m:.1f} | {e['delta_z']:.2e} | "
                     f"{e['kappa_y']:.2e} | {s:.3f} |")
    best = min((r for r in rows[2:]), key=lambda r: max(r[4].values()))
    k5 = next(r for r in rows if r[1] == "h 0.1, Krylov 1e-05")
    k8 = rows[-1]
    lines += ["", f"RKC at tol 1e-4 needs {rkc[2]:.0f} evaluations per strain unit for "
              f"{100 * max(rkc[4].values()):.2f} % error. The exponential scheme is stable at "
              "every step, but its error is that of its nonlinear remainder (the sheet's "
              "rotation and bending through large deflections), not of the stiff modes: its "
              f"most accurate step here ({best[1]}) costs {best[2]:.0f} evaluations per strain "
              f"unit for {100 * max(best[4].values()):.2f} %, and longer steps need more Krylov "
              "vectors (≈ √(h ρ)) as well as losing accuracy. The Krylov tolerance is not what "
              f"limits it: at h 0.1 a residual of 1e-8 instead of 1e-5 gives "
              f"{100 * max(k8[4].values()):.1f} % instead of {100 * max(k5[4].values()):.1f} % "
              f"for {k8[2]:.0f} instead of {k5[2]:.0f} evaluations. On this problem the step is set "
              "by the smooth dynamics at h ≈ 0.05–0.1 for any second-order method, where RKC's "
              "√(hρ) stages are already near the minimum for a polynomial (explicit or Krylov) "
              "method; implicit stages cost a dense factorization (≈ 700 evaluations, section "
              "\"Fewer evaluations: implicit stretching\"). Not built."]
    text = "\n".join(lines) + "\n"
    publish(DOC, SECTION, text, write=not args.no_write)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
