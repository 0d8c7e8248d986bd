"""``sheetlab simulate``: run the sheet simulator and write an HDF5 trajectory."""

from __future__ import annotations

import argparse

from sim.mesh import TRIANGULATIONS
from sim.params import INTEGRATOR_NAMES, PERTURBATIONS, SHAPES, SheetParams, SimConfig

from .._cli_common import add_common_flags, check_outputs, info, int_at_least, ranged, summary
from ..errors import UsageError
from ._fidelity import add_fidelity_flags, fidelity_choice

HELP = "simulate an elastic disk in simple shear flow (regularized Stokeslets)"

#: The command line's mesh default, shared with demo and sweep: the cheapest mesh whose
#: flapping period and max |a kappa| are within 3 % of the finest run (docs/results.md,
#: "Fidelity"); the Python API's SimConfig keeps its own default.
DEFAULT_N_RINGS = 8


def _default(name: str):
    """SimConfig's default for a field (what the command uses when neither the flag
    nor --config sets it)."""
    from dataclasses import fields

    return next(f.default for f in fields(SimConfig) if f.name == name)


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("simulate", help=HELP, description=HELP)
    p.add_argument("--config", metavar="TOML", help="TOML file with [sheet] and [run] tables; "
                   "command-line options override it")
    p.add_argument("--ev", type=ranged("ev"), help="elasto-viscous number eta*gamma_dot*a^3/K_B")
    p.add_argument("--ca", type=ranged("ca"),
                   help="capillary number eta*gamma_dot*a/G (default 0.01)")
    p.add_argument("--kb-ratio", type=ranged("kb_ratio"),
                   help="dihedral constant over bending stiffness "
                   "k_b/K_B (default 1.09, the paper's; 0.948 is this ring mesh's own "
                   "cylinder calibration, docs/validation.md)")
    p.add_argument("--n-rings", type=ranged("n_rings"),
                   help=f"disk mesh rings (default {DEFAULT_N_RINGS}, as in demo and sweep: "
                   "the cheapest mesh whose flapping period and max |a kappa| are within 3%% "
                   "of the finest run, docs/results.md \"Fidelity\"; 12 = the paper's mesh, "
                   "625 nodes; delta_z needs 16)")
    p.add_argument("--t-end", type=ranged("t_end"), help="final time, strain units (default 50)")
    p.add_argument("--dt", type=ranged("dt"), help="time step, strain units (default: 6e-5, "
                   "the paper's, for euler and heun; the first step, 1e-3, for rkc)")
    p.add_argument("--integrator", choices=sorted(INTEGRATOR_NAMES),
                   help="time integrator (default rkc at --tol 7.5e-5 and --damping 2: "
                   "delta_z and kappa within 1%% of their range over flapping (0.3%%) with "
                   "~50x fewer evaluations than the paper's scheme, which is --integrator "
                   "euler --dt 6e-5)")
    p.add_argument("--tol", type=ranged("tol"), help="error tolerance of rkc, local error per "
                   "strain unit (default 7.5e-5)")
    p.add_argument("--damping", type=ranged("damping"), help="rkc damping (default 2 with the "
                   "default --tol, 10 with an explicit --tol: the setting of the stored results "
                   "and the robust one for forced steps)")
    p.add_argument("--perturbation", choices=PERTURBATIONS,
                   help=f"initial shape (default {_default('perturbation')})")
    p.add_argument("--amplitude", type=ranged("amplitude"),
                   help=f"perturbation size in units of a (default {_default('amplitude'):g})")
    p.add_argument("--seed", type=ranged("seed"), help="seed of the random perturbation")
    p.add_argument("--save-every", type=ranged("save_every"),
                   help=f"strain units between saved frames (default "
                   f"{_default('save_every'):g})")
    p.add_argument("--epsilon", type=ranged("epsilon"), help="Stokeslet regularization (default: "
                   "sim.default_epsilon of the mesh)")
    p.add_argument("--free-surface", type=ranged("free_surface"), metavar="H",
                   help="a flat free surface at height H (units of a) above the disk "
                   "plane, by image Stokeslets (default: free space)")
    p.add_argument("--precision", choices=("float64", "float32"),
                   help="Stokeslet arithmetic (default float64; float32 is faster "
                   "and as accurate over a flapping window, but its round-off seeds "
                   "modes that grow from round-off, e.g. the tilt at E_V >~ 42, hundreds of "
                   "strain units earlier: keep float64 for late-time regimes)")
    p.add_argument("--threads", type=int_at_least("--threads", 1), metavar="N",
                   help="numba threads (default: all cores numba sees; the Stokeslet sum "
                   "times serial against parallel and keeps the faster, with bit-identical "
                   "results either way)")
    p.add_argument("--out", required=True, help="output HDF5 file")
    p.add_argument("--shape", choices=SHAPES, help="the sheet: the unit disk (default) or a "
                   "rectangle of length 2a (a = half-length) and width 2a/aspect-ratio")
    p.add_argument("--aspect-ratio", type=ranged("aspect_ratio"),
                   help="rectangle length over width, >= 1 (default 2)")
    p.add_argument("--triangulation", choices=TRIANGULATIONS,
                   help="how the disk is meshed: concentric rings (default) or a Vogel "
                   "spiral with the same node count (sim.mesh.spiral_disk_mesh)")
    p.add_argument("--orientation", type=_angles, metavar="RX,RY,RZ",
                   help="rotate the initial sheet about the lab x, then y, then z axes by "
                   "these angles in degrees (x flow, y gradient, z vorticity; e.g. 90,0,-10 "
                   "for the paper's tumbling rectangle; default: in the flow-gradient plane)")
    p.add_argument("--force-large", action="store_true",
                   help="run even if the estimate (nodes, steps, frames, memory, disk) "
                   "exceeds sim.estimate.DEFAULT_LIMITS")
    add_fidelity_flags(p)
    add_common_flags(p, writes=True)
    return p


_SHEET = ("ev", "ca", "kb_ratio")
_RUN = ("n_rings", "t_end", "dt", "integrator", "tol", "damping", "perturbation", "amplitude",
        "seed", "save_every", "epsilon", "precision", "free_surface", "shape", "aspect_ratio",
        "orientation", "triangulation")


def _angles(text: str) -> tuple[float, float, float]:
    try:
        vals = tuple(float(v) for v in text.split(","))
    except ValueError:
        vals = ()
    if len(vals) != 3:
        raise argparse.ArgumentTypeError(f"expected three angles RX,RY,RZ in degrees, got {text!r}")
    return vals


_FIDELITY_SET = ("n_rings", "tol", "precision", "epsilon", "integrator", "damping", "shape",
                 "triangulation")


def _resolve(args):
    from sim.mesh import disk_mesh

    from ..config import load_run_config

    sheet, run = ({}, {}) if args.config is None else load_run_config(args.config)
    for k in _SHEET:
        if getattr(args, k) is not None:
            sheet[k] = getattr(args, k)
    for k in _RUN:
        if getattr(args, k) is not None:
            run[k] = getattr(args, k)
    if "ev" not in sheet:
        raise UsageError("--ev is required (or [sheet] ev in --config)")
    sheet.setdefault("ca", 0.01)
    choice = fidelity_choice(args, given={f"--{k.replace('_', '-')}": k in run
                                          for k in _FIDELITY_SET})
    if choice is not None:   # the disk on rings with RKC: the setting the table's evidence has
        run.update(n_rings=choice.n_rings, tol=choice.tol, precision=choice.precision,
                   integrator="rkc", epsilon=choice.epsilon(disk_mesh(choice.n_rings)))
    run.setdefault("n_rings", DEFAULT_N_RINGS)
    return SheetParams(**sheet), SimConfig(**run), choice


def _final_curvature(mesh, points, obs) -> str:
    """The disk's centre a*kappa_y; a rectangle's largest centre-line |a*kappa| (tumbling)."""
    if mesh.kind == "rectangle":
        from sim.tumbling import centreline_curvature

        return f"centre-line max |a*kappa|={abs(centreline_curvature(points, mesh)).max():.3g}"
    return f"a*kappa_y={obs['kappa_y']:.3g}"


def _threads_note(calls: dict) -> str:
    n = sum(calls.values())
    return f", {100 * calls['parallel'] / n:.0f}% on 2+ threads" if n else ""


def run(args) -> int:
    from sim.errors import SimulationBlowup
    from sim.estimate import enforce_limits
    from sim.mesh import sheet_mesh
    from sim.threads import thread_settings

    from ..runner import simulate_to_file

    params, config, choice = _resolve(args)
    if config.integrator in ("euler", "heun") and config.tol is not None:
        raise UsageError(f"--tol needs an adaptive integrator, not {config.integrator}")
    if args.threads is not None:
        import numba

        if args.threads > numba.config.NUMBA_NUM_THREADS:
            raise UsageError(f"--threads {args.threads} exceeds the "
                             f"{numba.config.NUMBA_NUM_THREADS} threads numba can start here")
    check_outputs([args.out], overwrite=args.overwrite)
    limits = None if args.force_large else "default"
    mesh = sheet_mesh(config.shape, config.n_rings, config.aspect_ratio,
                      config.triangulation) \
        if config.shape != "disk" else None  # the disk's size is estimated before it is built
    # the run's one resource check, before the mesh is built (ResourceLimitError: exit 2)
    est = enforce_limits(config, limits, n_nodes=None if mesh is None else mesh.n_nodes)
    if choice is not None:
        info(args, f"sheetlab simulate: {choice.describe()}")
    if not args.quiet:
        took = ""
        if est.n_rhs is not None:  # fixed steps: the time from a quick calibration
            from sim.estimate import rhs_seconds

            sec = est.n_rhs * rhs_seconds(est.n_nodes, precision=config.precision)
            took = f", about {sec:.3g} s"
        info(args, f"sheetlab simulate: estimate: {est.text()}{took}")
    if mesh is None:
        mesh = sheet_mesh(config.shape, config.n_rings, config.aspect_ratio,
                          config.triangulation)
    try:
        with thread_settings(n_threads=args.threads):   # restores numba's count after
            result = simulate_to_file(params, config, args.out, mesh=mesh,
                                      overwrite=args.overwrite, progress=not args.quiet,
                                      limits=None,  # checked above
                                      extra_attrs=None if choice is None else choice.as_attrs())
    except SimulationBlowup as exc:
        exc.output = args.out  # for the CLI's message: where the frames are,
        exc.integrator = config.integrator  # and which advice fits
        raise
    o = result.final_observables
    summary("simulate", f"E_V={params.ev:g} Ca={params.ca:g} {config.shape} "
            f"n_rings={config.n_rings} ({mesh.n_nodes} nodes), {config.integrator}: "
            f"{result.t_end:g} strain units in "
          f"{result.wall_s:.1f} s ({result.integrator.get('n_rhs', 0)} rhs evaluations"
          f"{_threads_note(result.kernel_calls)}); "
          f"final delta_z={o['delta_z']:.3g} a, {_final_curvature(mesh, result.points, o)}, "
          f"area change {100 * (o['area_ratio'] - 1):+.3f}%; {result.n_saves} frames -> {args.out}"
          + ("" if choice is None else f"; fidelity auto: {choice.quantity} to "
             f"{choice.accuracy:g}, shown {choice.error:.3g}"))
    return 0
