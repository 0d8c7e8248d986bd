"""The ``sheetlab`` command line.

Each subcommand lives in :mod:`sheetlab.commands` as a module with
``add_parser(subparsers)`` and ``run(args) -> int``. Bad input raises
:class:`sheetlab.errors.UsageError` (or ``ValueError``/``OSError`` from the
libraries' boundary checks) and becomes one line on stderr with exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from . import __version__
from .errors import UsageError

__all__ = ["main", "build_parser"]

#: subcommand name -> module in sheetlab.commands
COMMANDS = ("simulate", "extract", "compare", "plot", "render", "sweep", "demo", "stability")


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


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, or a one-line usage error
        return int(exc.code or 0)
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except (UsageError, ValueError, OSError) as exc:
        msg = str(exc) or type(exc).__name__
        print(f"sheetlab {args.command}: error: {msg.splitlines()[0]}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"sheetlab {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
