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
            "inspect", "stability", "infer", "conditions", "experiment")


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


def entry() -> None:
    """The process entry point (``sheetlab``, ``python -m sheetlab``): exit with main's code."""
    code = main()
    if code in (130, 143):
        from ._signals import forget_unhandled_interrupt

        forget_unhandled_interrupt()
    from ._atomic import has_failed_handles

    if has_failed_handles():  # an HDF5 write failed (full disk): HDF5's teardown would crash
        import os

        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


def main(argv: list[str] | None = None) -> int:
    """Run one subcommand; returns the exit code (0 ok, 2 bad input, 3 blow-up,
    130 Ctrl-C, 143 SIGTERM). Never a traceback; no temporary file is left.
    Signals: :mod:`sheetlab._signals`."""
    from . import _signals

    # the subcommand's name from the words, for a signal that arrives while the
    # parser is still being built (imports); replaced by the parsed one below
    words = sys.argv[1:] if argv is None else list(argv)
    command = next((w for w in words if not w.startswith("-")), None)
    command = command if command in COMMANDS else None
    with _signals.handled():
        try:
            try:
                parser = build_parser()
                args = parser.parse_args(argv)
            except SystemExit as exc:  # --help, --version, or a one-line usage error
                return int(exc.code or 0) if isinstance(exc.code, int | None) else 2
            command = getattr(args, "command", None)
            return _dispatch(parser, args)
        except KeyboardInterrupt as exc:  # Ctrl-C or SIGTERM at any moment, start-up included
            word, code = _signals.exit_code(exc)
            print(f"sheetlab{' ' + command if command else ''}: {word}", file=sys.stderr)
            return code
        finally:
            from ._atomic import remove_tracked_temps

            remove_tracked_temps()


def _dispatch(parser, args) -> int:
    import os

    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    from sim.errors import ResourceLimitError, SimulationBlowup
    from sim.threads import apply_thread_settings

    apply_thread_settings()  # a bounded OpenMP spin unless set (sim.threads explains why)

    from .errors import OutputExistsError, UsageError

    prefix = f"sheetlab {args.command}"
    try:
        try:
            return int(args._run(args) or 0)
        except Exception:  # a signal's exception wrapped by a library (e.g. in RuntimeError)
            from ._signals import reraise_pending

            reraise_pending()
            raise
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
    except ResourceLimitError as exc:
        lift = " (pass --force-large to run it anyway)" if hasattr(args, "force_large") else ""
        print(f"{prefix}: error: {str(exc).splitlines()[0]}{lift}", file=sys.stderr)
        return 2
    except MemoryError:
        print(f"{prefix}: error: not enough memory for this input", file=sys.stderr)
        return 2
    except (UsageError, ValueError, OSError) as exc:
        msg = str(exc) or type(exc).__name__
        print(f"{prefix}: error: {msg.splitlines()[0]}", file=sys.stderr)
        return 2
    except Exception as exc:  # a bug: one line, the traceback on request
        if os.environ.get("SHEETLAB_TRACEBACK"):
            raise
        msg = (str(exc) or "").splitlines()[0] if str(exc) else ""
        print(f"{prefix}: internal error: {type(exc).__name__}: {msg} (a bug; set "
              "SHEETLAB_TRACEBACK=1 for the traceback)", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
