"""``sheetlab simulate``: run the sheet simulator and write an HDF5 trajectory."""

from __future__ import annotations

import argparse
import sys

from sim.integrators import INTEGRATORS
from sim.mesh import disk_mesh
from sim.params import PERTURBATIONS, SheetParams, SimConfig
from sim.run import SimulationBlowup

from ..config import load_run_config
from ..errors import UsageError
from ..runner import simulate_to_file
from ..trajectory_file import check_writable

HELP = "simulate an elastic disk in simple shear flow (regularized Stokeslets)"


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("simulate", help=HELP, description=HELP)
    p.add_argument("--config", metavar="TOML", help="TOML file with [sheet] and [run] tables; "
                   "command-line options override it")
    p.add_argument("--ev", type=float, help="elasto-viscous number eta*gamma_dot*a^3/K_B")
    p.add_argument("--ca", type=float, help="capillary number eta*gamma_dot*a/G (default 0.01)")
    p.add_argument("--kb-ratio", type=float, help="dihedral constant over bending stiffness "
                   "k_b/K_B (default 1.09, the paper's; 0.948 is this ring mesh's own "
                   "cylinder calibration, docs/validation.md)")
    p.add_argument("--n-rings", type=int, help="disk mesh rings (12 = paper: 625 nodes)")
    p.add_argument("--t-end", type=float, help="final time, strain units (default 50)")
    p.add_argument("--dt", type=float, help="time step, strain units (default: 6e-5, the "
                   "paper's, for euler and heun; the first step, 1e-3, for rkc)")
    p.add_argument("--integrator", choices=sorted(INTEGRATORS),
                   help="time integrator (default rkc at --tol 1e-4: the fastest measured "
                   "that keeps delta_z and kappa within 1%% of their range over flapping, "
                   "~50x fewer evaluations than the paper's scheme, which is "
                   "--integrator euler --dt 6e-5)")
    p.add_argument("--tol", type=float, help="error tolerance of rkc, local error per "
                   "strain unit (default 1e-4)")
    p.add_argument("--perturbation", choices=PERTURBATIONS, help="initial shape")
    p.add_argument("--amplitude", type=float, help="perturbation size in units of a")
    p.add_argument("--seed", type=int, help="seed of the random perturbation")
    p.add_argument("--save-every", type=float, help="strain units between saved frames")
    p.add_argument("--epsilon", type=float, help="Stokeslet regularization (default: "
                   "sim.default_epsilon of the mesh)")
    p.add_argument("--free-surface", type=float, metavar="H",
                   help="a flat free surface at height H (units of a) above the disk "
                   "plane, by image Stokeslets (default: free space)")
    p.add_argument("--precision", choices=("float64", "float32"),
                   help="Stokeslet arithmetic (float32 is ~2x faster; default float64)")
    p.add_argument("--out", required=True, help="output HDF5 file")
    p.add_argument("--overwrite", action="store_true", help="replace an existing output file")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


_SHEET = ("ev", "ca", "kb_ratio")
_RUN = ("n_rings", "t_end", "dt", "integrator", "tol", "perturbation", "amplitude", "seed",
        "save_every", "epsilon", "precision", "free_surface")


def _resolve(args) -> tuple[SheetParams, SimConfig]:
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
    return SheetParams(**sheet), SimConfig(**run)


def run(args) -> int:
    params, config = _resolve(args)
    if config.integrator in ("euler", "heun") and config.tol is not None:
        raise UsageError(f"--tol needs an adaptive integrator, not {config.integrator}")
    check_writable(args.out, overwrite=args.overwrite)
    mesh = disk_mesh(config.n_rings)
    try:
        result = simulate_to_file(params, config, args.out, mesh=mesh, overwrite=args.overwrite,
                                  progress=not args.quiet)
    except SimulationBlowup as exc:
        print(f"sheetlab simulate: {exc} (frames up to the last save are in {args.out})",
              file=sys.stderr)
        return 3
    o = result.final_observables
    print(f"sheetlab simulate: E_V={params.ev:g} Ca={params.ca:g} n_rings={config.n_rings} "
          f"({mesh.n_nodes} nodes), {config.integrator}: {result.t_end:g} strain units in "
          f"{result.wall_s:.1f} s ({result.integrator.get('n_rhs', 0)} rhs evaluations); "
          f"final delta_z={o['delta_z']:.3g} a, a*kappa_y={o['kappa_y']:.3g}, "
          f"area change {100 * (o['area_ratio'] - 1):+.3f}%; {result.n_saves} frames -> {args.out}")
    return 0
