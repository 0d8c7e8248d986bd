import signal
import sys


class _EarlyTerm(KeyboardInterrupt):
    """SIGTERM before the command line has installed its own handlers."""


def _early(signum, frame):
    raise _EarlyTerm()


# the entry point's first act: a SIGTERM while the command line is imported is answered
# like one during the run (sheetlab._signals takes over once main starts)
signal.signal(signal.SIGTERM, _early)
try:
    from .cli import entry
except KeyboardInterrupt as exc:  # Ctrl-C or SIGTERM while the command line is imported
    term = isinstance(exc, _EarlyTerm)
    print(f"sheetlab: {'terminated' if term else 'interrupted'}", file=sys.stderr)
    sys.exit(143 if term else 130)

entry()
