"""How the ``sheetlab`` command line answers SIGINT (Ctrl-C) and SIGTERM.

Both are raised in the main thread as :class:`KeyboardInterrupt` (SIGTERM as its
subclass :class:`Terminated`), so every clean-up path (``finally``, ``__exit__``,
the atomic writers' temporary files) runs; :func:`handled` installs the
handlers for the length of one command and :func:`exit_code` turns the caught
exception into the one-line message and exit code (130, 143).

Two CPython details are handled here so the dispatcher need not know them:

- an exception raised while Python runs a weakref callback or a ``__del__`` is
  printed as "Exception ignored" and dropped, so a single raise can be lost: a
  SIGALRM every :data:`RETRY_S` seconds raises it again until the command line
  has caught it, unless it is already propagating (:func:`_on_retry`);
- a KeyboardInterrupt that left code run through ``PyRun_String`` sets the
  interpreter's "unhandled KeyboardInterrupt" flag, which makes the process kill
  itself with SIGINT at exit whatever its exit code
  (:func:`forget_unhandled_interrupt`).

Worker pools (:mod:`imaging._pool`) are told to stop, not waited for: on the
exception the pending work is cancelled and the workers are terminated.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Iterator

__all__ = ["Terminated", "handled", "exit_code", "reraise_pending", "forget_unhandled_interrupt",
           "RETRY_S"]


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so every clean-up path runs; exit 143."""


#: The signal being acted on (None: none yet), and whether the command line caught it.
_STATE: dict = {"signum": None, "caught": False}
#: Seconds between two raises of a signal's exception that was dropped.
RETRY_S = 0.2


def _raise_for(signum):
    raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


def _on_signal(signum, frame):
    """SIGINT/SIGTERM: raise, and arm the retry timer (SIGTERM takes precedence)."""
    if _STATE["signum"] is None or signum == signal.SIGTERM:
        _STATE["signum"] = signum
    signal.setitimer(signal.ITIMER_REAL, RETRY_S)
    _raise_for(_STATE["signum"])


def _on_retry(signum, frame):
    if _STATE["signum"] is None or _STATE["caught"]:
        return
    signal.setitimer(signal.ITIMER_REAL, RETRY_S)
    if isinstance(sys.exc_info()[1], KeyboardInterrupt):
        return  # it is propagating (clean-up in except/finally/__exit__): let it finish
    _raise_for(_STATE["signum"])  # it was dropped: raise it again


def reraise_pending() -> None:
    """Raise the signal's exception if a signal arrived (for one a library wrapped)."""
    if _STATE["signum"] is not None:
        _raise_for(_STATE["signum"])


def _stop_retry(in_main: bool) -> None:
    _STATE["caught"] = True
    if in_main:
        signal.setitimer(signal.ITIMER_REAL, 0)


@contextlib.contextmanager
def handled() -> Iterator[None]:
    """Install the SIGINT/SIGTERM/SIGALRM handlers for a block (main thread only).

    On leaving, the retry timer is stopped and the previous handlers and
    ``sys.unraisablehook`` are put back.
    """
    in_main = threading.current_thread() is threading.main_thread()
    _STATE.update(signum=None, caught=False)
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
    try:
        yield
    finally:
        _stop_retry(in_main)
        sys.unraisablehook = old_hook
        for sig, handler in old.items():
            signal.signal(sig, handler)


def exit_code(exc: KeyboardInterrupt) -> tuple[str, int]:
    """The word and exit code for a caught signal exception: ("interrupted", 130) or
    ("terminated", 143). Stops the retry timer."""
    _stop_retry(threading.current_thread() is threading.main_thread())
    if isinstance(exc, Terminated) or _STATE["signum"] == signal.SIGTERM:
        return "terminated", 143
    return "interrupted", 130


def forget_unhandled_interrupt() -> None:
    """Clear CPython's "unhandled KeyboardInterrupt" flag before exiting 130 or 143.

    The flag is set when a KeyboardInterrupt leaves code run through
    ``PyRun_String`` (an extension module's import does that), even if Python
    code further up catches it; it makes the process kill itself with SIGINT at
    exit instead of exiting with its code. Evaluating anything through the same
    path clears it.
    """
    try:
        import ctypes

        ctypes.pythonapi.PyRun_SimpleString(b"pass")
    except (ImportError, AttributeError, OSError):  # not CPython: no such flag
        pass
