"""Speed against accuracy of the time integrators on the paper's case.

E_V = 47, Ca = 0.01, C-shape start (Delta z0 = 1e-4 a), the same case for every
method. For each mesh (n_rings 6, 8, 12, 16) and each integrator over a range
of steps (Euler, Heun: fractions of their own stability limit 2/rho) or
tolerances (RKC), the run goes through the simulator's own loop
(:func:`sim.run.run_simulation`) over a window of ``--window`` strain units
(saves every 0.25), and we record

- wall time per strain unit (the window's time divided by its length),
- right-hand-side evaluations per strain unit,
- the error: the largest deviation of Delta z(t) and of the centre curvature
  kappa_y(t) from a reference run, each divided by the reference's range over
  the window (the issue's "within 1 % of their range" measure). The reference
  is a tight RKC run (local error per step 1e-10) on the same mesh; the mesh
  comparison table puts each mesh's reference against the finest mesh's.

Runs shorter than 5 s are timed best of 3 (the machine is shared). Forward
Euler at the paper's step 6e-5 is timed over a short run (400 steps, best of 5) and its cost extrapolated per strain unit; its error is
extrapolated from the measured Euler points with the method's first order.
Where a method stops being stable is found by running it just beyond its
predicted limit (1.1 * 2/rho): the guard's :class:`InstabilityError` is
recorded as "unstable".

Writes the chart ``docs/integrators_speed_accuracy.png`` and the section
"## Time integration: speed against accuracy" of ``docs/performance.md``.

Usage::

    python benchmarks/bench_integrators.py            # full (< ~10 min on 2 cores)
    python benchmarks/bench_integrators.py --quick    # n_rings 6 and 12 only
"""

from __future__ import annotations

import argparse
import math
import os
import os as _os
import pickle
import platform
import sys
import time
from pathlib import Path

if not ("OMP_WAIT_POLICY" in _os.environ or "GOMP_SPINCOUNT" in _os.environ):
    _os.environ["GOMP_SPINCOUNT"] = "100000"  # as the CLI does (sim.threads), before numba

import matplotlib
import numba
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from _docs import replace_section

from sim.initial import initial_shape
from sim.mesh import disk_mesh
from sim.model import SheetModel
from sim.params import SheetParams, SimConfig
from sim.run import MemoryWriter, SimulationBlowup, run_simulation
from sim.stability import estimate_spectral_radius

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "performance.md"
CHART = ROOT / "docs" / "integrators_speed_accuracy.png"
SECTION = "## Time integration: speed against accuracy"
PARAMS = SheetParams(ev=47.0, ca=0.01)
AMPLITUDE = 1e-4
SAVE_EVERY = 0.25
PAPER_DT = 6e-5
KEYS = ("delta_z", "kappa_y")


def run(n_rings: int, integrator: str, window: float, *, dt: float = 1e-3,
        tol: float | None = None, best_of: int = 3, **options) -> dict:
    """One run through the simulator's loop; timing, observables, cost, status.

    Runs shorter than 5 s are repeated (``best_of`` in all) and the fastest wall
    time is kept: the machine is shared, and the runs are deterministic.
    """
    cfg = SimConfig(n_rings=n_rings, t_end=window, dt=dt, integrator=integrator, tol=tol,
                    perturbation="c-shape", amplitude=AMPLITUDE, save_every=SAVE_EVERY)
    w = MemoryWriter()
    t0 = time.perf_counter()
    try:
        res = run_simulation(PARAMS, cfg, writer=w, integrator_options=options or None)
    except SimulationBlowup as exc:
        return {"status": "unstable", "message": str(exc), "t_fail": exc.t,
                "wall": time.perf_counter() - t0}
    t, _, obs = w.arrays()
    wall = res.wall_s
    for _ in range(best_of - 1):
        if wall > 5.0:
            break
        again = run_simulation(PARAMS, cfg, integrator_options=options or None)
        wall = min(wall, again.wall_s)
    return {"status": "ok", "wall": wall, "t": t, "obs": obs,
            "n_rhs": res.integrator["n_rhs"], "summary": res.integrator, "window": window}


def rel_error(obs: dict, ref: dict) -> float:
    """max over KEYS of max |obs - ref| / range(ref)."""
    return max(float(np.max(np.abs(obs[k] - ref[k])) / np.ptp(ref[k])) for k in KEYS)


def euler_limit(n_rings: int) -> tuple[float, float]:
    """(rho, 2/rho) at the initial shape, by converged power iteration."""
    mesh = disk_mesh(n_rings)
    model = SheetModel(mesh, PARAMS)
    y0 = initial_shape(mesh, "c-shape", AMPLITUDE)
    rho = estimate_spectral_radius(model.rhs, 0.0, y0, rtol=1e-4, max_iter=500).raw
    return rho, 2.0 / rho


def euler_paper_cost(n_rings: int, n_steps: int = 400) -> float:
    """Wall seconds per strain unit of forward Euler at dt = 6e-5 (short timed run)."""
    run(n_rings, "euler", 20 * PAPER_DT, dt=PAPER_DT, best_of=1)  # warm-up (numba, caches)
    r = run(n_rings, "euler", n_steps * PAPER_DT, dt=PAPER_DT, best_of=5)
    return r["wall"] / (n_steps * PAPER_DT)


def sweep(n_rings: int, window: float, full: bool, detail: bool = False) -> dict:
    """All runs on one mesh; ``detail`` adds fixed-step RKC and more Euler/Heun steps."""
    rho, lim = euler_limit(n_rings)
    ref = run(n_rings, "rkc", window, tol=1e-10, error_per="step", best_of=1)
    rows = []

    def add(method, setting, r, dt=None):
        row = {"n_rings": n_rings, "method": method, "setting": setting, "dt": dt,
               "status": r["status"]}
        if r["status"] == "ok":
            row.update(wall_per_unit=r["wall"] / window, rhs_per_unit=r["n_rhs"] / window,
                       error=rel_error(r["obs"], ref["obs"]))
            s = r["summary"]
            row["stages_mean"] = s.get("stages_mean")
        else:
            row["message"] = r["message"]
        rows.append(row)
        print(f"  n_rings={n_rings:2d} {method:12s} {setting:>14s}: "
              + (f"{row['wall_per_unit']:8.3f} s/unit {row['rhs_per_unit']:9.0f} rhs/unit "
                 f"err {row['error']:.2e}" if r["status"] == "ok" else "UNSTABLE"),
              flush=True)

    tols = [1e-2, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 1e-6] if full else [1e-3, 1e-4, 1e-5]
    for tol in tols:
        add("rkc", f"tol {tol:.0e}", run(n_rings, "rkc", window, tol=tol))
    if full:
        for tol in (1e-3, 1e-4, 1e-5):
            add("rkc eps=2/13", f"tol {tol:.0e}",
                run(n_rings, "rkc", window, tol=tol, damping=2 / 13))
        for tol in (1e-3, 3e-4, 1e-4, 7.5e-5, 3e-5, 1e-5):   # the default's damping
            add("rkc eps=2", f"tol {tol:.1e}", run(n_rings, "rkc", window, tol=tol, damping=2.0))
    if detail:  # fixed steps, no error control: the damping's effect on stiff transients
        for damping, label in ((10.0, "rkc fixed"), (2 / 13, "rkc fixed eps=2/13")):
            for dt in (0.05, 0.125, 0.25):
                add(label, f"dt {dt:g}", run(n_rings, "rkc", window, dt=dt, damping=damping,
                                             rtol=None, atol=None),  # fixed: no tolerance
                    dt=dt)
    if detail:
        plan = {"euler": [0.9, 0.5, 0.25], "heun": [0.9, 0.5]}
    else:
        plan = {"euler": [0.9, 0.5], "heun": [0.9]} if full else {"euler": [0.9]}
    for method, fracs in plan.items():
        for frac in fracs:
            add(method, f"{frac:g} x 2/rho", run(n_rings, method, window, dt=frac * lim),
                dt=frac * lim)
        add(method, "1.1 x 2/rho", run(n_rings, method, window, dt=1.1 * lim), dt=1.1 * lim)
    cost_paper = euler_paper_cost(n_rings)
    eul = [r for r in rows if r["method"] == "euler" and r["status"] == "ok"]
    finest = min(eul, key=lambda r: r["dt"])
    err_paper = finest["error"] * PAPER_DT / finest["dt"]  # first order
    rows.append({"n_rings": n_rings, "method": "euler", "setting": "dt 6e-5 (paper)",
                 "dt": PAPER_DT, "status": "extrapolated", "wall_per_unit": cost_paper,
                 "rhs_per_unit": 1 / PAPER_DT, "error": err_paper})
    print(f"  n_rings={n_rings:2d} euler dt=6e-5: {cost_paper:.2f} s/unit (timed short run), "
          f"error ~{err_paper:.1e} (first-order extrapolation)", flush=True)
    return {"n_rings": n_rings, "rho": rho, "limit": lim, "rows": rows, "ref": ref}


def float32_lever(n_rings: int, window: float, ref_obs: dict) -> list[dict]:
    """RKC with the float64 vs the float32 Stokeslet kernel (same loop, same saves).

    ``SheetModel`` has no precision switch, so this builds the same right-hand
    side (elastic forces, Stokeslet sum, shear) with
    :class:`sim.hydro.StokesletEvaluator` in each precision.
    """
    from sim.elasticity import elastic_forces
    from sim.hydro import StokesletEvaluator
    from sim.observables import observables
    from sim.rkc import RKC

    mesh = disk_mesh(n_rings)
    model = SheetModel(mesh, PARAMS)
    y0 = initial_shape(mesh, "c-shape", AMPLITUDE)
    rows = []
    for precision in ("float64", "float32"):
        stokes = StokesletEvaluator(mesh.n_nodes, model.epsilon, precision=precision)
        forces = np.zeros_like(y0)

        def rhs(t, y, out, stokes=stokes, forces=forces):
            elastic_forces(y, mesh, PARAMS, out=forces)
            stokes(y, forces, out)
            out[:, 0] += y[:, 1]
            return out
        for tol in (1e-4, 1e-5):
            integ = RKC(rtol=tol, atol=tol)
            y, t, dt = y0.copy(), 0.0, 1e-3
            obs = {k: [observables(y, mesh)[k]] for k in KEYS}
            n_save = round(window / SAVE_EVERY)
            t0 = time.perf_counter()
            for k in range(1, n_save + 1):
                while t < k * SAVE_EVERY - 1e-12:
                    y, t, dt = integ.advance(rhs, t, y, min(dt, k * SAVE_EVERY - t))
                o = observables(y, mesh)
                for key in KEYS:
                    obs[key].append(o[key])
            wall = time.perf_counter() - t0
            for _ in range(2):  # best of 3 (same steps: the runs are deterministic)
                integ2, y, t, dt = RKC(rtol=tol, atol=tol), y0.copy(), 0.0, 1e-3
                t1 = time.perf_counter()
                for k in range(1, n_save + 1):
                    while t < k * SAVE_EVERY - 1e-12:
                        y, t, dt = integ2.advance(rhs, t, y, min(dt, k * SAVE_EVERY - t))
                    observables(y, mesh)
                wall = min(wall, time.perf_counter() - t1)
            obs = {k: np.asarray(v) for k, v in obs.items()}
            rows.append({"precision": precision, "tol": tol, "wall_per_unit": wall / window,
                         "rhs_per_unit": integ.stats.n_rhs / window,
                         "error": rel_error(obs, ref_obs)})
            print(f"  float32 lever: {precision} tol {tol:.0e}: {wall / window:.3f} s/unit, "
                  f"err {rows[-1]['error']:.2e}", flush=True)
    return rows


def long_run(n_rings: int = 12, t_end: float = 20.0) -> list[dict]:
    """RKC over ``t_end`` strain units: the steady cost per strain unit, start-up amortized."""
    rows = []
    for tol in (1e-4, 5e-5):
        r = run(n_rings, "rkc", t_end, tol=tol, best_of=1)
        rows.append({"tol": tol, "t_end": t_end, "wall_per_unit": r["wall"] / t_end,
                     "rhs_per_unit": r["n_rhs"] / t_end})
        print(f"  long run n_rings={n_rings} tol {tol:.0e}: {rows[-1]['wall_per_unit']:.3f} "
              f"s/unit, {rows[-1]['rhs_per_unit']:.0f} rhs/unit", flush=True)
    return rows


def mesh_table(results: dict) -> list[dict]:
    """Each mesh's reference observables against the finest mesh's (discretization)."""
    finest = max(results)
    ref = results[finest]["ref"]["obs"]
    out = []
    for n in sorted(results):
        obs = results[n]["ref"]["obs"]
        row = {"n_rings": n}
        for k in KEYS:
            row[k] = float(np.max(np.abs(obs[k] - ref[k])) / np.ptp(ref[k]))
        out.append(row)
    return out


def targets(res12: dict) -> dict:
    rows = res12["rows"]
    rkc_ok = [r for r in rows if r["method"] in ("rkc", "rkc eps=2") and r["status"] == "ok"
              and r["error"] <= 0.01]
    # cheapest by evaluation count: wall times on the shared machine are noisy, while
    # the cost of one evaluation is the same for every method
    best = min(rkc_ok, key=lambda r: r["rhs_per_unit"]) if rkc_ok else None
    paper = next(r for r in rows if r["setting"] == "dt 6e-5 (paper)")
    stable = [r for r in rows if r["method"] == "euler" and r["status"] == "ok"]
    largest = max(stable, key=lambda r: r["dt"]) if stable else None
    out = {"best": best, "paper": paper, "euler_largest": largest}
    if best:
        out["speedup_paper"] = paper["wall_per_unit"] / best["wall_per_unit"]
        out["rhs_ratio_paper"] = paper["rhs_per_unit"] / best["rhs_per_unit"]
        if largest:
            out["speedup_largest"] = largest["wall_per_unit"] / best["wall_per_unit"]
            out["rhs_ratio_largest"] = largest["rhs_per_unit"] / best["rhs_per_unit"]
        out["run800_s"] = 800 * best["wall_per_unit"]
    return out


def plot(results: dict, ax=None, x: str = "wall_per_unit"):
    """Error against cost per strain unit (``x``: wall time or rhs count), per method and mesh."""
    if ax is None:
        _, ax = plt.subplots(figsize=(7.5, 5.2))
    colours = {"rkc": "C0", "rkc eps=2": "C6", "rkc eps=2/13": "C2", "rkc fixed": "C4",
               "rkc fixed eps=2/13": "C5", "euler": "C3", "heun": "C1"}
    styles = {6: ":", 8: "-.", 12: "-", 16: "--"}
    for n, res in sorted(results.items()):
        for method, col in colours.items():
            pts = [r for r in res["rows"] if r["method"] == method and r["status"] == "ok"]
            if not pts:
                continue
            pts.sort(key=lambda r: r[x])
            ax.loglog([r[x] for r in pts], [r["error"] for r in pts],
                      styles.get(n, "-"), marker="o", color=col, ms=4,
                      label=f"{method}, n_rings {n}", alpha=1.0 if n == 12 else 0.55)
            if method == "euler":
                ext = [r for r in res["rows"] if r["status"] == "extrapolated"]
                for r in ext:
                    ax.loglog(r[x], r["error"], marker="o", mfc="none",
                              color=col, ms=7, alpha=1.0 if n == 12 else 0.55)
                    if n == 12:
                        ax.annotate("Euler dt=6e-5\n(extrapolated)",
                                    (r[x], r["error"]), fontsize=7,
                                    textcoords="offset points", xytext=(-70, 8))
                uns = [r for r in res["rows"] if r["method"] == method
                       and r["status"] == "unstable"]
                if uns and n == 12:
                    ax.axhline(1.0, color="0.6", lw=0.8)
                    fastest = min(pts, key=lambda r: r[x])
                    ax.annotate(f"unstable beyond dt = 2/rho = {res['limit']:.2g}",
                                (fastest[x], fastest["error"]), fontsize=7,
                                textcoords="offset points", xytext=(-40, 25),
                                arrowprops={"arrowstyle": "->", "lw": 0.6})
    ax.axhline(0.01, color="k", lw=0.8, ls=":")
    ax.text(ax.get_xlim()[0] * 1.1, 0.0115, "1 % of range", fontsize=7)
    ax.set_xlabel("wall time per strain unit [s] (2 shared cores)" if x == "wall_per_unit"
                  else "right-hand-side evaluations per strain unit")
    ax.set_ylabel("error: max |obs - ref| / range(ref), obs = Δz, κ_centre")
    ax.set_title("E_V = 47, Ca = 0.01, C-shape: speed against accuracy")
    ax.legend(fontsize=6, ncol=2, loc="lower left")
    return ax


NOTES = [
    "How the integrators work and what the options mean (sim/rkc.py, sim/stability.py):",
    "",
    "- `--integrator rkc --tol T` runs RKC with rtol = atol = T: the embedded local-error "
    "estimate, in the weighted RMS norm over all node coordinates "
    "(weights atol + rtol·|y|), per strain unit of step, stays below 1. The global error is "
    "then proportional to T (tests/test_integrators.py measures slope 1 on a stiff model "
    "problem). The step and the stage count are the integrator's choice; the output "
    "attributes record n_rhs, rejected steps, stages (max, mean), the spectral radius "
    "estimate and the largest accepted error estimate.",
    "- Stage count: the smallest s with β(s) ≥ dt·ρ, β computed exactly from the damped "
    "Chebyshev polynomial; ρ by nonlinear power iteration on the right-hand side "
    "(warm-started, every 25 steps, after a rejection, and whenever the step's own "
    "|Δf|/|Δy| says the stiffness grew), times 1.2.",
    "- Damping: with error control, damping 10 and the textbook 2/13 land on the same "
    "error-against-cost curve (compare rows at equal error, not equal tolerance). At fixed "
    "steps without error control (rows `rkc fixed`) damping 10 is far more accurate, as the "
    "issue's prototype found: the textbook damping leaves the stiff in-plane modes ringing. "
    "Damping 10 stays the default with an explicit tolerance: it stays accurate when a step "
    "is forced (`--dt` with RKC, or steps the controller has not yet shrunk), and every "
    "stored result was made with it. Damping 2 (rows `rkc eps=2`) lies 6–10 % below it at "
    "equal error over 20 strain units at E_V 10, 47 and 200 (section \"Fewer evaluations: "
    "fourth order and damping\") and is the default's damping.",
    "- Forward Euler at its largest stable step is already accurate to ~1e-3 of the range, "
    "ten times better than the 1 % asked for; going down to the paper's 6e-5 buys "
    "accuracy nobody asked for at ~10× the cost.",
    "- Saves every 0.25 strain units cap the loosest RKC steps (tol 1e-2 and 1e-3 cost "
    "the same); the accepted steps at tol 1e-4 average ~0.06 strain units with ~20 stages.",
    "- Guards: Euler and Heun watch |f_n − f_{n−1}|/|y_n − y_{n−1}| (the stiffness the step "
    "sees) and stop with `InstabilityError` (cause, safe Δt = 0.9·2/ρ) when Δt times it "
    "exceeds 2 while the velocity change grows for 10 steps in a row (or 10-fold in 3); "
    "RKC cuts the step on non-finite stages and stops after 10 rejections in a row.",
    "- ROCK2 was not built: its stability interval per stage squared (≈0.81 s²) is only "
    "~1.25× that of RKC with damping 2/13 (0.65 s²), so at the same steps it would save at "
    "most ~10 % of the evaluations, and RKC with 2/13 already costs the same as damping 10 "
    "at equal error: the cost here is set by the accuracy of the smooth dynamics, not by "
    "the stiff modes. The lever that pays is a cheaper evaluation (float32 table).",
    "- Default (issue 11): `SimConfig()` and `sheetlab simulate` run RKC at tol 7.5e-5 with "
    "damping 2 (an explicit `--tol` keeps damping 10), the pair with the error of the earlier "
    "default (tol 1e-4, damping 10) and 6–10 % fewer evaluations; over 20 strain units of "
    "flapping from a C-shape of 0.1 a at n_rings 12 it stays within 0.3 % of the range of Δz "
    "and κ_y against RKC at tol 1e-7 (slow test in tests/test_rkc_sheet.py; section \"800 "
    "strain units at the paper's mesh\"). `--integrator euler --dt 6e-5` is the paper's scheme.",
    "- Fewer evaluations (IMEX / Rosenbrock-W with the stretching implicit, ROCK4, an "
    "exponential Rosenbrock scheme): measured, not built; sections \"Fewer evaluations: "
    "implicit stretching\" and \"Fewer evaluations: exponential Rosenbrock\".",
]


def _f32_ratio(lever: list | None) -> float | None:
    """Measured float32/float64 wall-time ratio of the lever table (mean over tolerances)."""
    if not lever:
        return None
    r = [a["wall_per_unit"] / b["wall_per_unit"] for a in lever for b in lever
         if a["precision"] == "float32" and b["precision"] == "float64" and a["tol"] == b["tol"]]
    return float(np.mean(r)) if r else None


def fmt(x, spec=".3g"):
    return "–" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)


def markdown(results: dict, window: float, total_s: float, full: bool,
             lever: list | None = None, longr: list | None = None) -> str:
    lines = [SECTION, "",
             f"Produced by `python benchmarks/bench_integrators.py{'' if full else ' --quick'}"
             f"{'' if numba.get_num_threads() == 1 else f' --threads {numba.get_num_threads()}'}` "
             f"({time.strftime('%Y-%m-%d')}, {total_s / 60:.1f} min in all). Machine: "
             f"{os.cpu_count()} cores, 24 GB, "
             f"{platform.processor() or platform.machine()}, no GPU, numba threads = "
             f"{numba.get_num_threads()}; load average {os.getloadavg()[0]:.1f} at the end "
             f"(the run's own threads count {numba.get_num_threads()}; above that other jobs "
             "shared the cores and the timings are noisy). Stokeslet "
             "kernel: the pair-symmetric float64 default (issue 11; ≈ 1.6–1.9× faster per "
             "evaluation than the one-sided kernel of earlier versions of this table, same "
             "evaluation counts).", "",
             f"Case: E_V = 47, Ca = 0.01, C-shape Δz0 = {AMPLITUDE:g} a, window of {window:g} "
             "strain units through `sim.run.run_simulation` (saves every 0.25). Error = largest "
             "deviation of Δz(t) and centre κ_y(t) from a tight RKC reference on the same mesh "
             "(local error per step 1e-10; its own error is ~2e-6 on this measure), divided by the reference's range over the window. "
             "Euler/Heun steps are fractions of their stability limit 2/ρ (ρ by power "
             "iteration at t = 0); `1.1 x 2/rho` rows show where they stop being stable (the "
             "guard or the run loop stops them). RKC: damping 10 unless marked ε = 2 or 2/13; "
             "`tol` = rtol = atol, local error per strain unit. Euler at the paper's "
             "dt = 6e-5: cost from a 400-step timed run, error extrapolated at first order "
             "from the finest measured Euler point. Runs under 5 s are timed best of 3.", "",
             "| n_rings | ρ | 2/ρ | method | setting | s/strain unit | rhs/strain unit | "
             "mean stages | error | status |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for n, res in sorted(results.items()):
        for r in res["rows"]:
            lines.append(
                f"| {n} | {res['rho']:.0f} | {res['limit']:.2e} | {r['method']} | "
                f"{r['setting']} | {fmt(r.get('wall_per_unit'))} | "
                f"{fmt(r.get('rhs_per_unit'), '.0f')} | {fmt(r.get('stages_mean'), '.1f')} | "
                f"{fmt(r.get('error'), '.2e')} | {r['status']} |")
    lines += ["", "Mesh comparison (each mesh's reference against the finest mesh's, "
              "same error measure):", "", "| n_rings | Δz error | κ_y error |", "|---|---|---|"]
    for r in mesh_table(results):
        lines.append(f"| {r['n_rings']} | {r['delta_z']:.2e} | {r['kappa_y']:.2e} |")
    if lever:
        lines += ["", "Lever: the float32 Stokeslet kernel (`sim.hydro.StokesletEvaluator(precision="
                  "'float32')`), RKC at n_rings = 12, same loop for both precisions:", "",
                  "| kernel | tol | s/strain unit | rhs/strain unit | error |", "|---|---|---|---|---|"]
        for r in lever:
            lines.append(f"| {r['precision']} | {r['tol']:.0e} | {r['wall_per_unit']:.3f} | "
                         f"{r['rhs_per_unit']:.0f} | {r['error']:.2e} |")
    if 12 in results:
        tg = targets(results[12])
        b = tg.get("best")
        lines += ["", "Targets at n_rings = 12 (issue 4), measured in this one run. One "
                  "evaluation costs the same in every method, so the evaluation ratios are "
                  "the robust figures; wall-time ratios move with the load of the shared "
                  "machine (runs minutes apart saw up to 2× different costs per evaluation):",
                  ""]
        if b:
            lines += [
                f"- cheapest RKC point with error ≤ 1 %: {b['setting']}, error {b['error']:.2e}, "
                f"{b['wall_per_unit']:.3f} s per strain unit ({b['rhs_per_unit']:.0f} rhs).",
                f"- against forward Euler at dt = 6e-5 ({tg['paper']['wall_per_unit']:.1f} s per "
                f"strain unit, extrapolated): **{tg['speedup_paper']:.0f}×** faster in wall "
                f"time, {tg['rhs_ratio_paper']:.0f}× fewer right-hand-side evaluations "
                "(target ≥ 50×).",
            ]
            if tg.get("euler_largest"):
                el = tg["euler_largest"]
                lines.append(f"- against forward Euler at its largest stable step measured "
                             f"({el['setting']}, dt = {el['dt']:.2e}, "
                             f"{el['wall_per_unit']:.2f} s per strain unit, error "
                             f"{el['error']:.1e}): **{tg['speedup_largest']:.1f}×** faster "
                             f"in wall time, {tg['rhs_ratio_largest']:.1f}× fewer evaluations "
                             "(target ≥ 5×).")
            lines.append(f"- an 800-strain-unit run at this setting: ≈ {tg['run800_s'] / 60:.1f} "
                         "min (extrapolated from the window; target ≤ 5 min).")
            paper = tg["paper"]
            for lr in longr or []:
                lines.append(
                    f"- long run, RKC tol {lr['tol']:.0e} over {lr['t_end']:g} strain units "
                    f"(start-up transient amortized): {lr['rhs_per_unit']:.0f} rhs and "
                    f"{lr['wall_per_unit']:.3f} s per strain unit, i.e. "
                    f"{paper['rhs_per_unit'] / lr['rhs_per_unit']:.0f}× fewer evaluations than "
                    f"Euler at 6e-5; 800 strain units ≈ {800 * lr['wall_per_unit'] / 60:.1f} min"
                    + (f", ≈ {800 * lr['wall_per_unit'] * f32 / 60:.1f} min with the float32 "
                       "kernel" if (f32 := _f32_ratio(lever)) else "") + ".")
        else:
            lines.append("- no RKC point reached 1 % error.")
    lines += ["", f"![speed against accuracy]({CHART.name})", "", *NOTES, ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="n_rings 6 and 12, fewer points")
    ap.add_argument("--window", type=float, default=4.0, help="strain units per run")
    ap.add_argument("--threads", type=int, default=1,
                    help="numba threads (default 1: the parallel kernel degrades badly on "
                         "shared cores)")
    ap.add_argument("--meshes", type=int, nargs="*", default=None)
    ap.add_argument("--no-write", action="store_true", help="print only")
    ap.add_argument("--save", type=Path, help="pickle the measured results here")
    ap.add_argument("--load", type=Path, help="re-render the doc and chart from a pickle")
    args = ap.parse_args(argv)
    numba.set_num_threads(args.threads)
    meshes = args.meshes or ([6, 12] if args.quick else [6, 8, 12, 16])
    full = not args.quick
    t0 = time.perf_counter()
    if args.load:
        with open(args.load, "rb") as fh:
            saved = pickle.load(fh)
        results, lever, total = saved["results"], saved["lever"], saved["total"]
        longr = saved.get("long")
        args.window, full = saved["window"], saved["full"]
    else:
        results = {}
        for n in meshes:
            print(f"n_rings = {n}", flush=True)
            results[n] = sweep(n, args.window, full=full or n == 12, detail=n == 12)
        lever = (float32_lever(12, args.window, results[12]["ref"]["obs"])
                 if 12 in results else None)
        longr = long_run() if 12 in results and full else None
        total = time.perf_counter() - t0
    if args.save:
        with open(args.save, "wb") as fh:
            pickle.dump({"results": results, "lever": lever, "total": total, "long": longr,
                         "window": args.window, "full": full}, fh)
    text = markdown(results, args.window, total, full, lever, longr)
    print(text)
    if not args.no_write:
        fig, axes = plt.subplots(1, 2, figsize=(14, 5.4))
        plot(results, ax=axes[0])
        plot(results, ax=axes[1], x="rhs_per_unit")
        axes[1].get_legend().remove()
        fig.tight_layout()
        fig.savefig(CHART, dpi=130)
        plt.close(fig)
        replace_section(DOC, SECTION, text.split("\n", 1)[1])
        print(f"wrote {CHART} and the section of {DOC}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
