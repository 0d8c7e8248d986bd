"""Fewer evaluations per strain unit: what treating the stretching implicitly would cost.

Issue 11 asks for >= 2x fewer right-hand-side evaluations than RKC at tol 1e-4. The
stiffness is the in-plane stretching seen through the mobility, J_s = M K_s (M the
regularized-Stokeslet mobility, K_s the Hessian of the neo-Hookean energy). Any
linearly implicit scheme (IMEX with stretching implicit, Rosenbrock-W) solves
``(I - h g M K_s) x = b`` at every stage. M is dense, so the solve is either a dense
factorization (``(3N)^3``) or a Krylov method whose matrix-vector product is one
Stokeslet sum (the cost of one evaluation). This script measures, on dense matrices
at n_rings 8 (289 nodes; C-shape 0.1 a, E_V = 47, Ca = 0.01):

- the spectral radii of M K (all forces), M K_s (stretching) and M K_b (bending);
- the spectrum of the preconditioned stage operator and GMRES iteration counts for
  two sparse preconditioners: ``I - h g m K_s`` (m a scalar mobility, the stiffest
  mode's ``rho(M K_s) / rho(K_s)``) and ``I - h g M_near K_s`` (M cut off at 2.5 h);
- the dense factorization time at the paper's N = 625;

and prints the implied evaluations per strain unit of 2- and 3-stage linearly
implicit methods. Writes the section "## Fewer evaluations: implicit stretching
(measured, not built)" of docs/notes/2026-performance-log.md.

Usage::

    python benchmarks/probe_implicit.py [--no-write]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
import scipy.linalg  # noqa: E402
import scipy.sparse.linalg as spla  # noqa: E402
from _docs import publish  # noqa: E402

from sim.elasticity import bending_forces, stretching_forces  # noqa: E402
from sim.hydro import default_epsilon, mobility_matrix  # noqa: E402
from sim.initial import initial_shape  # noqa: E402
from sim.mesh import disk_mesh  # noqa: E402
from sim.params import SheetParams  # noqa: E402

DOC = ROOT / "docs" / "notes" / "2026-performance-log.md"  # a probe: the log, not the manual
SECTION = "## Fewer evaluations: implicit stretching (measured, not built)"
PARAMS = SheetParams(ev=47.0, ca=0.01)
RKC_RHS_PER_UNIT = 326  # RKC tol 1e-4, n_rings 12, 20 strain units (section "Time integration")


def hessian(force, y, step=1e-6):
    """Symmetrized dense ``K = d(force)/dy`` (negative semi-definite) by central differences."""
    n = y.size
    k = np.empty((n, n))
    for c in range(n):
        yp, ym = y.copy().ravel(), y.copy().ravel()
        yp[c] += step
        ym[c] -= step
        k[:, c] = (force(yp.reshape(y.shape)) - force(ym.reshape(y.shape))).ravel() / (2 * step)
    return 0.5 * (k + k.T)


def _time_rhs(mesh, reps: int = 20) -> float:
    """Seconds per right-hand-side evaluation (elastic forces + Stokeslet sum), best batch."""
    from sim.model import SheetModel

    model = SheetModel(mesh, PARAMS)
    y = initial_shape(mesh, "c-shape", 0.1)
    out = np.empty_like(y)
    model.rhs(0.0, y, out)
    t0 = time.perf_counter()
    for _ in range(reps):
        model.rhs(0.0, y, out)
    return (time.perf_counter() - t0) / reps


def gmres_its(a, b, pinv, tol):
    it = [0]

    def cb(_):
        it[0] += 1
    _, info = spla.gmres(a, b, M=pinv, rtol=tol, restart=300, maxiter=2000, callback=cb,
                         callback_type="pr_norm")
    return it[0] if info == 0 else None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-rings", type=int, default=8)
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    load0 = os.getloadavg()[0]
    mesh = disk_mesh(args.n_rings)
    y = initial_shape(mesh, "c-shape", 0.1)
    n3 = 3 * mesh.n_nodes
    m = mobility_matrix(y, default_epsilon(mesh))
    ks = hessian(lambda p: stretching_forces(p, mesh, PARAMS.stretch_coeff), y)
    kb = hessian(lambda p: bending_forces(p, mesh, PARAMS.bend_coeff), y)
    rho = {name: float(np.abs(np.linalg.eigvals(m @ k)).max())
           for name, k in (("all forces", ks + kb), ("stretching", ks), ("bending", kb))}
    rho_ks = float(np.abs(np.linalg.eigvalsh(ks)).max())
    m_scalar = rho["stretching"] / rho_ks
    dist = np.linalg.norm(y[:, None, :] - y[None, :, :], axis=2)
    near = np.kron((dist < 2.5 * mesh.spacing).astype(float), np.ones((3, 3)))
    m_near = m * near
    near15 = np.kron((dist < 1.5 * mesh.spacing).astype(float), np.ones((3, 3)))
    min_eig = {c: float(np.linalg.eigvalsh(m * mk).min())
               for c, mk in ((1.5, near15), (2.5, near))}
    rng = np.random.default_rng(0)
    b = rng.standard_normal(n3)
    rows = []
    for label, mp in (("scalar m K_s", m_scalar * np.eye(n3)), ("near-field M (2.5 h) K_s", m_near)):
        for h in (0.05, 0.25, 1.0):
            a = np.eye(n3) - h * m @ ks
            p = np.eye(n3) - h * mp @ ks
            pinv = np.linalg.inv(p)
            lam = np.linalg.eigvals(pinv @ a)
            rows.append({"pc": label, "h": h, "lo": float(lam.real.min()),
                         "hi": float(lam.real.max()), "imag": float(np.abs(lam.imag).max()),
                         "its4": gmres_its(a, b, pinv, 1e-4), "its8": gmres_its(a, b, pinv, 1e-8),
                         "its_none": gmres_its(a, b, None, 1e-4)})
            print(rows[-1], flush=True)
    # dense factorization at the paper's N = 625
    mesh12 = disk_mesh(12)
    a12 = mobility_matrix(initial_shape(mesh12, "c-shape", 0.1), default_epsilon(mesh12))
    a12 += np.eye(a12.shape[0])
    t_lu = np.inf
    for _ in range(3):  # best of 3, interleaved with the right-hand side it is compared to
        a = a12.copy()
        t1 = time.perf_counter()
        scipy.linalg.lu_factor(a, overwrite_a=True, check_finite=False)
        t_lu = min(t_lu, time.perf_counter() - t1)
        t_rhs = min(_time_rhs(mesh12) for _ in range(3))
    load1 = os.getloadavg()[0]
    total = time.perf_counter() - t0

    sc = [r for r in rows if r["pc"].startswith("scalar") and r["h"] == 0.25][0]
    its = sc["its4"]
    lines = [
        f"Produced by `python benchmarks/probe_implicit.py` ({time.strftime('%Y-%m-%d')}, "
        f"{total:.0f} s; machine shared, load average {load0:.1f} → {load1:.1f}). Dense "
        f"matrices at n_rings = {args.n_rings} ({mesh.n_nodes} nodes), C-shape 0.1 a, E_V = 47, "
        "Ca = 0.01; K from central differences of the analytic forces.", "",
        "Spectral radius of the linearized velocity: "
        + ", ".join(f"{k} {v:.0f}" for k, v in rho.items())
        + f". The stiffest stretching mode sees a mobility m = ρ(M K_s)/ρ(K_s) = {m_scalar:.3f} "
        f"(the self term 1/(4π ε) is {1 / (4 * np.pi * default_epsilon(mesh)):.3f}).", "",
        "Stage operator A = I − h M K_s, preconditioned by P (sparse, factorized once per "
        "step); GMRES on a random right-hand side:", "",
        "| preconditioner P | h | eig(P⁻¹A) real range | GMRES its to 1e-4 | to 1e-8 | "
        "unpreconditioned, to 1e-4 |", "|---|---:|---|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| I − h {r['pc']} | {r['h']:g} | [{r['lo']:.2f}, {r['hi']:.3g}] | "
                     f"{r['its4']} | {r['its8']} | {r['its_none']} |")
    lines += [
        "",
        f"Dense LU of the 1875 × 1875 stage matrix at n_rings 12: {t_lu * 1e3:.0f} ms "
        f"(≈ {t_lu / t_rhs:.0f} evaluations of the right-hand side, {t_rhs * 1e3:.2f} ms in the "
        "same run; best of 3, interleaved), plus forming M K_s.",
        "",
        "What it implies (n_rings 12, RKC at tol 1e-4 needs "
        f"{RKC_RHS_PER_UNIT} evaluations per strain unit at ≈ 0.5 % error):",
        f"- Each linearly implicit stage costs ≈ {its} Stokeslet sums (GMRES to 1e-4 with the "
        "best preconditioner at h = 0.25; the eigenvalues of P⁻¹A are real and spread over "
        "about a decade because M's action on mid-wavelength stretching modes exceeds the "
        "stiffest mode's m). A second-order 2-stage Rosenbrock-W/IMEX step at h = 0.25 then "
        f"costs ≈ {2 * its + 2} evaluations, i.e. ≈ {4 * (2 * its + 2)} per strain unit; with an "
        "error constant like RKC's, second order at h = 0.25 is far from 0.5 % (RKC with "
        "fixed steps of 0.25 is at 5 %; its adaptive steps at 0.5 % average h ≈ 0.06, which "
        f"would cost ≈ {int((2 * its + 2) / 0.06)} per strain unit here). A third-order 3-stage "
        "scheme at h = 0.25: "
        f"≈ {4 * (3 * its + 3)} per strain unit. Neither is 2× below RKC.",
        "- The near-field mobility (cut off at 2.5 h, sparse) is no better a preconditioner "
        "than the scalar one; its smallest eigenvalue is "
        f"{min_eig[2.5]:.3f} (at a 1.5 h cut-off {min_eig[1.5]:.3f}: indefinite, useless).",
        f"- A dense direct solve costs ≈ {t_lu / t_rhs:.0f} evaluations per factorization; the "
        "sheet rotates and bends through the flapping, so a frozen factorization does not "
        "stay a good W-matrix for long.",
        "- Higher-order stabilized explicit methods (ROCK4) need s ≈ √(h ρ / 0.35) stages, so "
        "evaluations per strain unit ≈ √(ρ / (0.35 h)); with ρ ≈ 1.2 × 3574 at n_rings 12 "
        "(section \"Time integration\"), 2× fewer than RKC needs steps h ≳ 0.45 at 0.5 % "
        "error, and saves every 0.25–0.5 strain units cap the step. Its coefficients are tabulated (Abdulle 2002), not derived "
        "in closed form, and were not built here.",
        "",
        "Kept instead: the same RKC with a 1.9× cheaper evaluation (pair-symmetric kernel) "
        "and, optionally, float32 pair terms (section \"800 strain units at the paper's "
        "mesh\").",
    ]
    text = "\n".join(lines) + "\n"
    publish(DOC, SECTION, text, write=not args.no_write)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
