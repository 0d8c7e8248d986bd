"""Fewer evaluations: a fourth-order stabilized method and RKC's damping (measured, not built).

Issue 11 asks for >= 2x fewer right-hand-side evaluations per strain unit than RKC at
tol 1e-4, at equal error. A stabilized method's cost per strain unit is about
``sqrt(rho / (c h))`` (``c h**2`` its stability interval per stage squared), so halving it
needs a ~4x longer step at the same error: fourth order. Abdulle's ROCK4 tables were not
available, so this script builds a method of the same class from its definition and
measures it:

- **Stability polynomial** ``R(z) = P_m(z) W(z)``: ``W`` of degree 4 and ``P_m``
  orthogonal on ``[-l, 0]`` for the weight ``W**2 / sqrt(1 - x**2)`` (mapped to
  ``[-1, 1]``), found by the fixed point ``W <- [exp(z) / P_m(z)]_4`` (series truncated at
  degree 4, Gauss-Chebyshev quadrature, Stieltjes recurrence), so ``R = exp(z) + O(z**5)``.
- **Stages**: the ``m`` stages of the three-term recurrence of ``P_m`` (bounded by 1 on
  the interval), then a 4-stage explicit finishing procedure whose 10 coefficients solve
  the 8 order conditions of the *composite* method (least squares, residual ~1e-13).

Part ``order4`` measures its interval and damping, its order on a nonlinear
reaction-diffusion problem against an independent Radau reference, and single steps on
the sheet (E_V = 47, Ca = 0.01) from a state on the slow manifold (t = 2 of a tight run)
against RKC and against the same steps on the sheet linearized at that state. Part ``damping`` charts
RKC's own frontier: error against evaluations for damping 1, 2 and 10 at E_V 10, 47 and
200 (n_rings 12, C-shape 0.1, 20 strain units, error as in docs/performance.md).

Writes the section "## Fewer evaluations: fourth order and damping (measured, not built)"
of docs/performance.md.

Usage::

    python benchmarks/probe_order4.py [--part order4] [--part damping] [--no-write]
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sim.threads import apply_thread_settings  # noqa: E402

apply_thread_settings()

import numba  # noqa: E402
import numpy as np  # noqa: E402
from _docs import publish  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402
from scipy.optimize import least_squares  # noqa: E402

from sim.initial import initial_shape  # noqa: E402
from sim.mesh import disk_mesh  # noqa: E402
from sim.model import SheetModel  # noqa: E402
from sim.params import SheetParams, SimConfig  # noqa: E402
from sim.rkc import RKC  # noqa: E402
from sim.run import MemoryWriter, run_simulation  # noqa: E402
from sim.stability import estimate_spectral_radius  # noqa: E402

DOC = ROOT / "docs" / "performance.md"
SECTION = "## Fewer evaluations: fourth order and damping (measured, not built)"
EXP4 = np.array([1.0, 1.0, 1 / 2, 1 / 6, 1 / 24])


# ------------------------------------------------------------ the stability polynomial
def _smul(a, b):
    c = np.zeros(5)
    for i in range(5):
        c[i:] += a[i] * b[:5 - i]
    return c


def _sdiv(a, b):
    q = np.zeros(5)
    for i in range(5):
        q[i] = (a[i] - q[:i] @ b[i:0:-1]) / b[0]
    return q


def interval_factor(m: int) -> float:
    """``l / (m + 4)**2`` used for ``m`` recurrence stages (stable, damped; see the table)."""
    return 0.26 if m == 2 else 0.28 if m == 3 else 0.30


def _recurrence(m, l, w):
    """Orthonormal recurrence ``x q_k = b_{k+1} q_{k+1} + a_k q_k + b_k q_{k-1}``."""
    n = m + 8                                  # exact for degree 2 m + 8
    x = np.cos((2 * np.arange(1, n + 1) - 1) * np.pi / (2 * n))
    v = (np.pi / n) * np.polyval(w[::-1], (x - 1) * l / 2) ** 2
    a, b = np.zeros(m), np.zeros(m + 1)
    q_prev, q = np.zeros(n), np.full(n, 1 / math.sqrt(v.sum()))
    for k in range(m):
        a[k] = v @ (x * q * q)
        r = (x - a[k]) * q - b[k] * q_prev
        b[k + 1] = math.sqrt(v @ (r * r))
        q_prev, q = q, r / b[k + 1]
    return a, b


def _p_series(m, l, a, b):
    """Degree-4 Taylor series in z of P_m normalized to P_m(0) = 1 (x = 1 + 2 z / l)."""
    xs = np.array([1.0, 2.0 / l, 0, 0, 0])
    qp, q = np.zeros(5), np.eye(5)[0]
    for k in range(m):
        qn = (_smul(xs, q) - a[k] * q - b[k] * qp) / b[k + 1]
        s = abs(qn[0])
        qp, q = q / s, qn / s
    return q / q[0]


def design(m: int, l: float, iters: int = 5000):
    """(W series, recurrence a, b) with P_m W = exp + O(z**5), or None (no fixed point)."""
    w = np.eye(5)[0]
    for _ in range(iters):
        a, b = _recurrence(m, l, w)
        wn = _sdiv(EXP4, _p_series(m, l, a, b))
        if np.max(np.abs(wn - w)) < 1e-14:
            return wn, *_recurrence(m, l, wn)
        w = 0.5 * (w + wn)
    return None


# ------------------------------------------------------------ the method
class Order4:
    """Fixed-step fourth-order stabilized method of the ROCK4 class (this probe's own)."""

    def __init__(self, m: int):
        self.m = m
        self.l = interval_factor(m) * (m + 4) ** 2
        w, a, b = design(m, self.l)
        # normalized recurrence Y_{k+1} = mu_k (1 - a_k) Y_k + mu_k (2 h / l) f(Y_k) - nu_k Y_{k-1}
        q1 = np.zeros(m + 1)
        q1[0] = 1.0
        for k in range(m):
            q1[k + 1] = ((1 - a[k]) * q1[k] - (b[k] * q1[k - 1] if k else 0.0)) / b[k + 1]
        self.mu = q1[:m] / (b[1:] * q1[1:])
        self.nu = np.array([b[k] * q1[k - 1] / (b[k + 1] * q1[k + 1]) if k else 0.0
                            for k in range(m)])
        self.alpha = a
        A = np.zeros((m + 1, m + 1))                       # Butcher rows of Y_0..Y_m
        for k in range(m):
            A[k + 1] = self.mu[k] * (1 - a[k]) * A[k] - (self.nu[k] * A[k - 1] if k else 0)
            A[k + 1, k] += self.mu[k] * 2 / self.l
        self.A, self.w = A, w
        tau = w[1]
        x0 = np.array([tau / 2, 0, tau / 2, 0, 0, tau, tau / 6, tau / 3, tau / 3, tau / 6])
        sol = least_squares(lambda x: self.conditions(x), x0, xtol=1e-15, ftol=1e-15,
                            gtol=1e-15)
        self.x, self.residual = sol.x, float(np.abs(sol.fun).max())

    def composite(self, x):
        """Butcher tableau (A, b) of the whole step (m + 4 evaluations)."""
        m, A = self.m, self.A
        a21, a31, a32, a41, a42, a43, *bf = x
        C = np.zeros((m + 4, m + 4))
        C[:m + 1, :m] = A[:, :m]
        C[m + 1:, :m] = A[m, :m]
        C[m + 1, m] = a21
        C[m + 2, m:m + 2] = a31, a32
        C[m + 3, m:m + 3] = a41, a42, a43
        return C, np.concatenate([A[m, :m], bf])

    def conditions(self, x):
        C, b = self.composite(x)
        c = C.sum(1)
        Ac = C @ c
        return np.array([b.sum() - 1, b @ c - 1 / 2, b @ c**2 - 1 / 3, b @ Ac - 1 / 6,
                         b @ c**3 - 1 / 4, b @ (c * Ac) - 1 / 8, b @ (C @ c**2) - 1 / 12,
                         b @ (C @ Ac) - 1 / 24])

    def step(self, rhs, t, y, h):
        """One step; ``rhs(t, y, out)``; returns y_{n+1}."""
        m, mu, nu, al = self.m, self.mu, self.nu, self.alpha
        C, _ = self.composite(self.x)
        c = C.sum(1)
        f = np.empty_like(y)
        rhs(t, y, f)
        y_prev, y_k = y, y + (mu[0] * 2 * h / self.l) * f
        for k in range(1, m):
            rhs(t + c[k] * h, y_k, f)
            y_prev, y_k = y_k, (mu[k] * (1 - al[k])) * y_k + (mu[k] * 2 * h / self.l) * f \
                - nu[k] * y_prev
        a21, a31, a32, a41, a42, a43, b1, b2, b3, b4 = self.x
        F = [np.empty_like(y) for _ in range(4)]
        rhs(t + c[m] * h, y_k, F[0])
        rhs(t + c[m + 1] * h, y_k + h * a21 * F[0], F[1])
        rhs(t + c[m + 2] * h, y_k + h * (a31 * F[0] + a32 * F[1]), F[2])
        rhs(t + c[m + 3] * h, y_k + h * (a41 * F[0] + a42 * F[1] + a43 * F[2]), F[3])
        return y_k + h * (b1 * F[0] + b2 * F[1] + b3 * F[2] + b4 * F[3])

    def linear_stages(self, z):
        """Stage polynomials at real z (array): max over z of |Y_k|, |K_i| and R."""
        f = lambda _t, y, out: np.multiply(z, y, out=out)
        stages = []

        def rec(t, y, out):
            stages.append(np.abs(y).max())
            return f(t, y, out)

        r = self.step(rec, 0.0, np.ones_like(z), 1.0)
        return max(stages), r


def _jacobian(model, y, d=1e-7):
    """Dense Jacobian of ``model.velocity`` at ``y`` by central differences, (3N, 3N)."""
    n = y.size
    jac = np.empty((n, n))
    for k in range(n):
        dy = np.zeros(n)
        dy[k] = d
        jac[:, k] = (model.velocity(y + dy.reshape(-1, 3))
                     - model.velocity(y - dy.reshape(-1, 3))).ravel() / (2 * d)
    return jac


def stages_for(h_rho: float) -> int:
    m = max(int(math.ceil(math.sqrt(h_rho / 0.30))) - 4, 2)
    while interval_factor(m) * (m + 4) ** 2 < h_rho:
        m += 1
    return m


# ------------------------------------------------------------ part 1: the method itself
def reaction_diffusion(n=50, d=0.5):
    x = np.linspace(0, 1, n + 2)[1:-1]
    dx = x[1] - x[0]

    def rhs(t, u, out):
        lap = -2 * u
        lap[1:] += u[:-1]
        lap[:-1] += u[1:]
        out[:] = d * lap / dx**2 + u * u * (1 - u) + 0.1 * np.sin(t)
        return out

    return rhs, np.exp(-50 * (x - 0.5) ** 2), 4 * d / dx**2


def part_order4(lines):
    rows = []
    for m in (2, 3, 4, 6, 10, 20, 40, 80):
        meth = Order4(m)
        z = np.linspace(-meth.l, 0, 20001)
        smax, r = meth.linear_stages(z)
        inner = np.abs(r[z < -min(5.0, meth.l / 4)]).max()
        rows.append(f"| {m} | {m + 4} | {meth.l / (m + 4) ** 2:.2f} | {np.abs(r).max():.4f} | "
                    f"{inner:.2f} | {smax:.4f} | {meth.residual:.1e} |")
    lines += ["**The method** (its own construction; `l` = stability interval, stages = m + 4 "
              "evaluations per step):", "",
              "| m | stages | l / stages² | max \\|R\\| on [-l, 0] | max \\|R\\| for z < -5 "
              "(damping) | max \\|stage\\| (linear) | order-condition residual |",
              "|---:|---:|---:|---:|---:|---:|---:|", *rows, ""]
    rhs, u0, rho = reaction_diffusion()
    ref = solve_ivp(lambda t, u: rhs(t, u, np.empty_like(u)), (0, 1), u0, method="Radau",
                    rtol=1e-13, atol=1e-13).y[:, -1]
    hs, errs, evals = [1 / 8, 1 / 16, 1 / 32, 1 / 64], [], []
    for h in hs:
        meth = Order4(stages_for(h * rho * 1.05))
        u, t = u0.copy(), 0.0
        for _ in range(round(1 / h)):
            u = meth.step(rhs, t, u, h)
            t += h
        errs.append(float(np.abs(u - ref).max()))
        evals.append(round(1 / h) * (meth.m + 4))
    order = np.polyfit(np.log(hs), np.log(errs), 1)[0]
    last = math.log2(errs[-2] / errs[-1])
    lines += [f"On u_t = 0.5 u_xx + u²(1 - u) + 0.1 sin t (50 nodes, ρ = {rho:.0f}, t ≤ 1, "
              "error against Radau at 1e-13): h = " + ", ".join(f"1/{round(1 / h)}" for h in hs)
              + ": error " + ", ".join(f"{e:.1e}" for e in errs) + ", evaluations "
              + ", ".join(map(str, evals)) + f"; **fitted slope {order:.2f}** ({last:.2f} on the "
              "last halving: fourth order, pre-asymptotic above).", ""]
    print(lines[-2], flush=True)

    # the sheet, from the slow manifold
    numba.set_num_threads(2)
    params = SheetParams(ev=47.0, ca=0.01)
    mesh = disk_mesh(12)
    model = SheetModel(mesh, params)
    y2 = run_simulation(params, SimConfig(n_rings=12, t_end=2.0, amplitude=0.1,
                                          perturbation="c-shape", tol=1e-8)).points
    f2 = model.velocity(y2)
    rho_s = estimate_spectral_radius(model.rhs, 2.0, y2, safety=1.2, rng=0).rho
    jac12 = _jacobian(model, y2)

    def lin12(t, y, out):
        out[:] = (f2.ravel() + jac12 @ (y - y2).ravel()).reshape(y.shape)
        return out

    srows, lin_steps = [], []
    for h in (0.05, 0.125, 0.25, 0.5):
        ref = run_simulation(params, SimConfig(n_rings=12, t_end=h, save_every=h, tol=1e-9),
                             y0=y2, t0=2.0).points
        meth = Order4(stages_for(h * rho_s))
        with np.errstate(all="ignore"):
            y4 = meth.step(model.rhs, 2.0, y2.copy(), h)
        rkc = RKC(None, None)
        rkc.spectral.assume(rho_s)
        yr, _, _ = rkc.advance(model.rhs, 2.0, y2.copy(), h)
        d = h * f2
        e = 1e-6
        jd = (model.velocity(y2 + e * d) - model.velocity(y2 - e * d)) / (2 * e)
        nl = model.velocity(y2 + d) - f2 - jd
        e4 = np.abs(y4 - ref).max()
        with np.errstate(all="ignore"):  # the same step on the sheet linearized at y2
            yl = meth.step(lin12, 2.0, y2.copy(), h)
        lin_steps.append(f"h {h:g}: {np.abs(yl - y2).max():.3f}")
        srows.append(f"| {h:g} | {meth.m + 4} | {e4:.2e} | {rkc.stats.stages_max} | "
                     f"{np.abs(yr - ref).max():.2e} | {np.abs(ref - y2).max():.3f} | "
                     f"{np.abs(nl).max():.2e} |")
        print(srows[-1], flush=True)
    # the same step on the linearized sheet (n_rings 8: dense Jacobian by differences)
    m8 = disk_mesh(8)
    mod8 = SheetModel(m8, params)
    y8 = initial_shape(m8, "c-shape", 0.1, rng=0)
    f8 = mod8.velocity(y8)
    jac = _jacobian(mod8, y8)

    def lin(t, y, out):
        out[:] = (f8.ravel() + jac @ (y - y8).ravel()).reshape(y.shape)
        return out

    eig = np.linalg.eigvals(jac)
    rho8 = float(np.abs(eig).max())
    stiff = eig[np.abs(eig) > 50]
    im_re = float(np.max(np.abs(stiff.imag / stiff.real)))
    lrows = []
    for h in (0.05, 0.25, 0.5):
        meth = Order4(stages_for(1.2 * h * rho8))
        with np.errstate(all="ignore"):
            dl = np.abs(meth.step(lin, 0.0, y8.copy(), h) - y8).max()
            dn = np.abs(meth.step(mod8.rhs, 0.0, y8.copy(), h) - y8).max()
        lrows.append(f"h {h:g}: {dl:.3f} linearized, {dn:.3g} nonlinear")
    lines += [f"**On the sheet** (E_V = 47, n_rings 12, one step from the state at t = 2 of a "
              f"tol-1e-8 run, error = largest node deviation from a tol-1e-9 run; ρ = "
              f"{rho_s:.0f} with the 1.2 safety; RKC at damping 10 with the same ρ; last "
              "column: the nonlinear remainder f(y + h f) - f(y) - J h f, against |f| = "
              f"{np.abs(f2).max():.2f}):", "",
              "| h | stages (order 4) | error (order 4) | stages (RKC) | error (RKC) | "
              "\\|step\\| | nonlinear remainder |", "|---:|---:|---:|---:|---:|---:|---:|",
              *srows, "",
              "The same order-4 steps on the sheet linearized at that state (dense Jacobian by "
              "differences, y' = f(y2) + J (y - y2)) stay bounded, largest node displacement "
              + "; ".join(lin_steps) + ": the linear stability covers the spectrum, and what "
              "breaks the method is the nonlinear remainder of the last column.", "",
              f"Largest node displacement of one order-4 step from the C-shape start at "
              f"n_rings 8 (ρ = {rho8:.0f} from the dense Jacobian; its eigenvalues above 50 have "
              f"|Im/Re| ≤ {im_re:.3f}): " + "; ".join(lrows) + ".", ""]


# ------------------------------------------------------------ part 2: RKC's damping
def part_damping(lines):
    numba.set_num_threads(2)
    keys = ("delta_z", "kappa_y")
    rows = []
    for ev in (10.0, 47.0, 200.0):
        params = SheetParams(ev=ev, ca=0.01)

        def run(tol, **opt):
            w = MemoryWriter()
            cfg = SimConfig(n_rings=12, t_end=20.0, amplitude=0.1, perturbation="c-shape",
                            tol=tol)
            res = run_simulation(params, cfg, writer=w, integrator_options=opt)
            return res.integrator["n_rhs"] / 20.0, w.arrays()[2]

        _, ref = run(1e-7)
        front = {}
        for damping in (1.0, 2.0, 10.0):
            pts = []
            for tol in ((7.5e-5, 1e-4, 3e-4) if damping == 2.0 else (1e-4, 3e-4)):
                nr, obs = run(tol, damping=damping)
                err = max(float(np.max(np.abs(obs[k] - ref[k])) / np.ptp(ref[k]))
                          for k in keys)
                if tol != 7.5e-5:
                    pts.append((err, nr))
                else:
                    default = (err, nr)
                rows.append(f"| {ev:g} | {damping:g} | {tol:.2g} | {nr:.0f} | {100 * err:.3f} % |")
                print(rows[-1], flush=True)
            front[damping] = pts
        (e0, n0), _ = front[10.0]
        for damping in (1.0, 2.0):       # evaluations at damping 10's error (log-log)
            (ea, na), (eb, nb) = front[damping]
            slope = math.log(na / nb) / math.log(ea / eb)
            at = na * (e0 / ea) ** slope
            rows.append(f"| {ev:g} | {damping:g} | at damping 10's error (extrapolated) | "
                        f"{at:.0f} | {100 * e0:.3f} % ({at / n0 - 1:+.0%} evaluations) |")
        rows.append(f"| {ev:g} | **default: 2 at tol 7.5e-5 against 10 at tol 1e-4** | | "
                    f"{default[1]:.0f} against {n0:.0f} ({default[1] / n0 - 1:+.1%}) | "
                    f"{100 * default[0]:.3f} % against {100 * e0:.3f} % |")
    lines += ["**RKC's damping** (n_rings 12, C-shape 0.1, 20 strain units; error = largest "
              "deviation of Δz and κ_y from tol 1e-7 over the reference's range; the 'at "
              "damping 10's error' rows extrapolate log-log from tol 1e-4 and 3e-4, the "
              "'default' rows are measured):", "",
              "| E_V | damping | tol | rhs/strain unit | error |",
              "|---:|---:|---|---:|---:|", *rows, ""]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--part", action="append", choices=("order4", "damping"))
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args(argv)
    parts = args.part or ["order4", "damping"]
    t0 = time.perf_counter()
    load0 = os.getloadavg()[0]
    lines: list[str] = []
    if "order4" in parts:
        part_order4(lines)
    if "damping" in parts:
        part_damping(lines)
    head = [f"Produced by `python benchmarks/probe_order4.py` ({time.strftime('%Y-%m-%d %H:%M')}"
            f", {(time.perf_counter() - t0) / 60:.1f} min; {os.cpu_count()} cores, 24 GB, no "
            f"GPU; load {load0:.1f} at the start). Parts: {', '.join(parts)}.", ""]
    publish(DOC, SECTION, "\n".join(head + lines) + "\n", write=not args.no_write)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
