"""The ``sheetlab`` command line.

Each subcommand lives in :mod:`sheetlab.commands` as a module with
``add_parser(subparsers)`` and ``run(args) -> int`` that imports its heavy
dependencies inside ``run`` (so ``sheetlab --help`` stays quick). The shared
conventions and helpers are in :mod:`sheetlab._cli_common`. This module alone
maps exceptions to exit codes: bad input (:class:`~sheetlab.errors.UsageError`,
``ValueError``, ``OSError``) is one line on stderr and exit 2; a simulation
that blew up (:class:`sim.errors.SimulationBlowup`) is one line and exit 3.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from . import __version__

__all__ = ["main", "build_parser"]

#: subcommand name -> module in sheetlab.commands
COMMANDS = ("simulate", "extract", "compare", "plot", "render", "sweep", "demo", "calibrate",
            "inspect", "stability")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2 (argparse prints usage too)
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="sheetlab", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"sheetlab {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMANDS:
        try:
            mod = importlib.import_module(f"sheetlab.commands.{name}")
        except ModuleNotFoundError as exc:  # a subcommand not built yet
            if exc.name != f"sheetlab.commands.{name}":
                raise
            continue
        p = mod.add_parser(sub)
        p.set_defaults(_run=mod.run)
    return parser


def _blowup_advice(args, exc) -> str:
    """Flag-level advice for a blow-up: a step for fixed-step runs, a tolerance otherwise."""
    if not getattr(exc, "safe_dt", None) or not hasattr(args, "dt"):
        return ""
    if getattr(exc, "integrator", None) in ("euler", "heun"):
        return f"; try --dt {exc.safe_dt:.3g} or smaller"
    return "; try a smaller --tol"


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, or a one-line usage error
        return int(exc.code or 0)
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    from sim.errors import SimulationBlowup
    from sim.threads import apply_thread_settings

    apply_thread_settings()  # OMP_WAIT_POLICY=PASSIVE unless set (sim.threads explains why)

    from .errors import OutputExistsError, UsageError

    prefix = f"sheetlab {args.command}"
    try:
        return int(args._run(args) or 0)
    except SimulationBlowup as exc:
        where = getattr(exc, "output", None)
        print(f"{prefix}: error: {str(exc).splitlines()[0]}{_blowup_advice(args, exc)}"
              + (f" (frames up to the last save are in {where})" if where else ""),
              file=sys.stderr)
        return 3
    except OutputExistsError as exc:
        print(f"{prefix}: error: {str(exc).splitlines()[0]} (pass --overwrite to replace it)",
              file=sys.stderr)
        return 2
    except (UsageError, ValueError, OSError) as exc:
        msg = str(exc) or type(exc).__name__
        print(f"{prefix}: error: {msg.splitlines()[0]}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prefix}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
