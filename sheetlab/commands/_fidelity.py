"""``--fidelity auto --quantity Q --accuracy A``: shared by simulate, sweep and stability."""

from __future__ import annotations

import argparse

from ..errors import UsageError

__all__ = ["add_fidelity_flags", "fidelity_choice"]


def add_fidelity_flags(p: argparse.ArgumentParser) -> None:
    from ..fidelity import QUANTITIES

    p.add_argument("--fidelity", choices=("auto",), default=None,
                   help="auto: take the mesh, eps/h, RKC tolerance and precision from the "
                   "fidelity table (docs/results/fidelity.csv) for --quantity at --accuracy, "
                   "record the choice and its evidence in the output, refuse a quantity or "
                   "accuracy the table has no evidence for")
    p.add_argument("--quantity", choices=QUANTITIES, default=None,
                   help="with --fidelity auto: the quantity the run is for")
    p.add_argument("--accuracy", type=float, default=None,
                   help="with --fidelity auto: the relative error allowed (regime: the "
                   "fraction of E_V at which the label may differ from a finer mesh's)")


def fidelity_choice(args, *, given: dict, eps_over_h: float | None = None):
    """The :class:`sheetlab.fidelity.FidelityChoice` the flags ask for, or None without them.

    ``given`` maps the option names the choice would set to whether the user set
    them (a conflict is a UsageError).
    """
    from ..fidelity import choose_fidelity

    if args.fidelity is None:
        if args.quantity is not None or args.accuracy is not None:
            raise UsageError("--quantity and --accuracy go with --fidelity auto")
        return None
    if args.quantity is None or args.accuracy is None:
        raise UsageError("--fidelity auto needs --quantity and --accuracy")
    clash = [name for name, set_ in given.items() if set_]
    if clash:
        raise UsageError(f"{', '.join(clash)} cannot be combined with --fidelity auto "
                         "(the fidelity table sets them)")
    try:
        return choose_fidelity(args.quantity, args.accuracy, eps_over_h=eps_over_h)
    except ValueError as exc:
        raise UsageError(f"--fidelity auto: {exc}") from None
