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
            "inspect", "stability", "conditions", "experiment")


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


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so every clean-up path runs; exit 143."""


#: The signal being acted on (None: none yet), and whether main has caught it.
_SIGNAL: dict = {"signum": None, "caught": False}
_RETRY_S = 0.2


def _raise_for(signum):
    import signal

    raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


def _on_signal(signum, frame):
    """SIGINT/SIGTERM: raise, and raise again shortly unless main caught it.

    An exception raised while Python runs a weakref callback or a ``__del__``
    is printed as "Exception ignored" and dropped, so a single raise can be
    lost; a SIGALRM every 0.2 s raises it again until :func:`main` has it,
    unless it is still propagating (clean-up code runs undisturbed).
    """
    import signal

    if _SIGNAL["signum"] is None or signum == signal.SIGTERM:
        _SIGNAL["signum"] = signum
    signal.setitimer(signal.ITIMER_REAL, _RETRY_S)
    _raise_for(_SIGNAL["signum"])


def _on_retry(signum, frame):
    import signal

    if _SIGNAL["signum"] is None or _SIGNAL["caught"]:
        return
    signal.setitimer(signal.ITIMER_REAL, _RETRY_S)
    if isinstance(sys.exc_info()[1], KeyboardInterrupt):
        return  # it is propagating (clean-up in except/finally/__exit__): let it finish
    _raise_for(_SIGNAL["signum"])  # it was dropped: raise it again


def _forget_unhandled_interrupt() -> None:
    """Clear CPython's "unhandled KeyboardInterrupt" flag (it makes the process kill
    itself with SIGINT at exit, whatever the exit code).

    The flag is set when a KeyboardInterrupt leaves code run through
    ``PyRun_String`` (an extension module's import does that), even if Python code
    further up catches it, as :func:`main` does; evaluating anything through the
    same path clears it. Measured: 5 of 80 Ctrl-Cs sent 0.1 s into
    ``extract --jobs 2`` ended "killed by SIGINT" instead of exiting 130.
    """
    try:
        import ctypes

        ctypes.pythonapi.PyRun_SimpleString(b"pass")
    except (ImportError, AttributeError, OSError):  # not CPython: no such flag
        pass


def entry() -> None:
    """The process entry point (``sheetlab``, ``python -m sheetlab``): exit with main's code."""
    code = main()
    if code in (130, 143):
        _forget_unhandled_interrupt()
    sys.exit(code)


def main(argv: list[str] | None = None) -> int:
    """Run one subcommand; returns the exit code (0 ok, 2 bad input, 3 blow-up,
    130 Ctrl-C, 143 SIGTERM). Never a traceback; no temporary file is left."""
    import signal
    import threading

    in_main = threading.current_thread() is threading.main_thread()
    _SIGNAL.update(signum=None, caught=False)
    old = {}
    old_hook = sys.unraisablehook

    def quiet_hook(unraisable):  # a signal's exception dropped in a __del__: raised again
        if not isinstance(unraisable.exc_value, KeyboardInterrupt):
            old_hook(unraisable)

    sys.unraisablehook = quiet_hook
    if in_main:
        for sig, handler in ((signal.SIGTERM, _on_signal), (signal.SIGINT, _on_signal),
                             (signal.SIGALRM, _on_retry)):
            old[sig] = signal.signal(sig, handler)
    # the subcommand's name from the words, for a signal that arrives while the
    # parser is still being built (imports); replaced by the parsed one below
    words = sys.argv[1:] if argv is None else list(argv)
    command = next((w for w in words if not w.startswith("-")), None)
    command = command if command in COMMANDS else None
    try:
        try:
            parser = build_parser()
            args = parser.parse_args(argv)
        except SystemExit as exc:  # --help, --version, or a one-line usage error
            return int(exc.code or 0) if isinstance(exc.code, int | None) else 2
        command = getattr(args, "command", None)
        return _dispatch(parser, args)
    except KeyboardInterrupt as exc:  # Ctrl-C or SIGTERM at any moment, start-up included
        _SIGNAL["caught"] = True
        if in_main:
            signal.setitimer(signal.ITIMER_REAL, 0)
        term = isinstance(exc, Terminated) or _SIGNAL["signum"] == signal.SIGTERM
        word, code = ("terminated", 143) if term else ("interrupted", 130)
        print(f"sheetlab{' ' + command if command else ''}: {word}", file=sys.stderr)
        return code
    finally:
        _SIGNAL["caught"] = True
        if in_main:
            signal.setitimer(signal.ITIMER_REAL, 0)
        from ._atomic import remove_tracked_temps

        remove_tracked_temps()
        sys.unraisablehook = old_hook
        if in_main:
            for sig, handler in old.items():
                signal.signal(sig, handler)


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
            if _SIGNAL["signum"] is not None:
                _raise_for(_SIGNAL["signum"])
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
