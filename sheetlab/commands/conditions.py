"""``sheetlab conditions``: material and flow -> E_V, Ca, Re with uncertainties (and back)."""

from __future__ import annotations

import argparse
import json

from .._cli_common import add_common_flags, info, summary

HELP = "material and flow -> E_V, Ca, Re with uncertainties, or the conditions for a target E_V"

#: flag -> (library name, factor to SI, help)
FLAGS = {
    "--young-kpa": ("young_pa", 1e3, "Young modulus E, kPa"),
    "--thickness-um": ("thickness_m", 1e-6, "thickness h, micrometres"),
    "--poisson": ("poisson", 1.0, "Poisson ratio nu"),
    "--bending-stiffness": ("bending_stiffness_n_m", 1.0,
                            "bending stiffness K_B, N m (instead of E, h, nu)"),
    "--shear-modulus": ("shear_modulus_n_per_m", 1.0,
                        "2-D shear modulus G, N/m (instead of E, h, nu)"),
    "--radius-mm": ("radius_m", 1e-3, "disk radius a, mm"),
    "--viscosity": ("viscosity_pa_s", 1.0, "fluid viscosity eta, Pa s"),
    "--density": ("density_kg_m3", 1.0, "fluid density rho, kg/m^3 (for Re)"),
    "--shear-rate": ("shear_rate_per_s", 1.0, "shear rate gamma_dot, 1/s"),
    "--ev": ("ev", 1.0, "target E_V: solve for the missing condition"),
    "--ca": ("ca", 1.0, "target Ca: solve for the missing condition"),
}
#: how each quantity is printed: SI name -> (label, factor from SI, unit)
SHOW = {
    "ev": ("E_V", 1.0, ""), "ca": ("Ca", 1.0, ""), "reynolds": ("Re", 1.0, ""),
    "shear_rate_per_s": ("shear rate", 1.0, "1/s"), "radius_m": ("radius", 1e3, "mm"),
    "viscosity_pa_s": ("viscosity", 1.0, "Pa s"), "density_kg_m3": ("density", 1.0, "kg/m^3"),
    "young_pa": ("E", 1e-3, "kPa"), "thickness_m": ("h", 1e6, "um"), "poisson": ("nu", 1.0, ""),
    "bending_stiffness_n_m": ("K_B", 1.0, "N m"), "shear_modulus_n_per_m": ("G", 1.0, "N/m"),
}


def _quantity(flag: str):
    from ..uncertain import Quantity

    def conv(text: str):
        try:
            return Quantity.parse(text, name=flag)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    return conv


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("conditions", help=HELP, description=HELP + ". Every value takes an "
                       "optional one-sigma error: 11.4+-0.2 or 11.4+-2%%. With --ev (and "
                       "--ca) the one (two) missing conditions are solved for, e.g. the "
                       "shear rate that gives E_V.")
    for flag, (_, _, text) in FLAGS.items():
        p.add_argument(flag, type=_quantity(flag), metavar="X[+-ERR]", help=text)
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the Monte Carlo check of the errors (default 0)")
    p.add_argument("--json", action="store_true",
                   help="print the full result as JSON on stdout instead of the summary line")
    add_common_flags(p, writes=False)
    return p


def _fmt(name: str, e) -> str:
    import math

    label, f, unit = SHOW[name]
    if not math.isfinite(e.value):
        return f"{label} n/a"
    s = f"{label} = {e.value * f:.4g}"
    if e.err:
        s += f" +- {e.err * f:.2g}"
    return s + (f" {unit}" if unit else "")


def run(args) -> int:
    from ..conditions import estimate_conditions

    kw = {}
    for flag, (name, factor, _) in FLAGS.items():
        v = getattr(args, flag[2:].replace("-", "_"))
        if v is not None:
            kw[name] = v.scaled(factor)
    res = estimate_conditions(seed=args.seed, **kw)
    if args.json:
        print(json.dumps(res.to_dict(), indent=1))
        return 0
    for name in res.quantities:
        e = res.quantities[name]
        line = f"  {_fmt(name, e)}"
        if name in res.solved:
            line += "  (solved)"
        if res.mc_samples and e.err and e.lo_mc == e.lo_mc:
            f = SHOW[name][1]
            line += f"  [Monte Carlo 68%: {e.lo_mc * f:.4g} to {e.hi_mc * f:.4g}]"
        info(args, line)
    for n in res.notes:
        info(args, f"sheetlab conditions: note: {n}")
    shown = [_fmt(k, res[k]) for k in (*res.solved, "ev", "ca", "reynolds")]
    summary("conditions", "; ".join(shown) + (f" (errors checked by {res.mc_samples} Monte "
                                              f"Carlo draws, seed {res.seed})"
                                              if res.mc_samples else ""))
    return 0
