"""The project's one worker pool: :func:`imaging.extract.extract_kappa` (``jobs > 1``)
and the parameter sweeps of :mod:`sheetlab.sweep` run through it.

One job: run work units in a ``spawn`` process pool and hand each result back as
it completes (:func:`run_in_pool`), with one numba (and, if asked, OpenCV)
thread per worker and a watchdog that ends a worker whose parent is gone
(:func:`worker_init`). It lives in ``imaging`` because imaging needs it and
``imaging`` may not import ``sheetlab``; ``sheetlab`` imports it (``sim`` needs
no pool). A worker that dies (SIGKILL, the out-of-memory killer, ``os._exit``)
fails only the task it was running: the pool is rebuilt and the other tasks
run again (:func:`run_in_pool`, ``on_error``).
Ctrl-C reaches the parent only: the workers start with SIGINT blocked
(:func:`_sigint_blocked`), this process acts on Ctrl-C and SIGTERM only once
every worker is started and known (:func:`_signals_deferred`), and on any
exception (Ctrl-C, SIGTERM, an error) the queue is cancelled and the workers
are terminated at once, not after the queue.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import signal
import threading
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from typing import Any

__all__ = ["run_in_pool", "worker_init", "WorkerDied", "MAX_JOBS"]

#: Most worker processes a pool starts (a larger ``jobs`` is refused, not clipped).
MAX_JOBS = 512


class WorkerDied(RuntimeError):
    """The worker process running a task died (the task's own failure, not a bug)."""


def worker_init(parent_pid: int | None = None, opencv: bool = True):
    """Pool initializer: one thread per worker (numba, and OpenCV if ``opencv``), in the
    worker only; and a watchdog that ends the worker when its parent is gone (even
    SIGKILLed: the worker is re-parented and ``os.getppid`` changes)."""
    import numba

    numba.set_num_threads(1)
    if opencv:
        from ._cv import cv2

        cv2.setNumThreads(1)
    if parent_pid is not None:
        import time

        def watch():
            while os.getppid() == parent_pid:
                time.sleep(0.25)
            os._exit(1)  # orphaned: nobody will read our results

        threading.Thread(target=watch, name="parent-watchdog", daemon=True).start()


_worker_init = worker_init   # the name benchmarks time


#: held while the pool starts (the workers' start cannot be cut in half)
_HELD = (signal.SIGINT, signal.SIGTERM)


@contextmanager
def _signals_deferred() -> Iterator[None]:
    """Act on SIGINT and SIGTERM only on leaving the block (in the main thread).

    This process' KeyboardInterrupt is raised in the main thread whichever
    thread the kernel hands the signal to (numba's, OpenCV's and FFmpeg's
    threads do not block it). Raised while the pool starts a worker, between
    the worker's ``exec`` and the writing of its start-up data, it leaves a
    worker that is in no list the clean-up terminates, and that dies of
    ``EOFError: Ran out of input``, with a traceback, once this process is
    gone. So the Python handlers of both signals are replaced here by ones that
    only record them; on leaving, the handlers are put back and each recorded
    signal is raised again (:func:`signal.raise_signal`), for the original
    handler to act on with every worker started and known. Outside the main
    thread this does nothing (Python runs signal handlers there only).
    """
    held: list[int] = []
    old_handlers = {}
    if threading.current_thread() is threading.main_thread():
        for sig in _HELD:
            if signal.getsignal(sig) is not None:  # None: set outside Python, left alone
                old_handlers[sig] = signal.signal(sig, lambda signum, frame: held.append(signum))
    try:
        yield
    finally:
        for sig, handler in old_handlers.items():
            signal.signal(sig, handler)
        # SIGTERM first: the first raise ends this block (its handler raises), and
        # the command line gives SIGTERM precedence over SIGINT
        for sig in sorted(dict.fromkeys(held), key=lambda g: g != signal.SIGTERM):
            signal.raise_signal(sig)


@contextmanager
def _sigint_blocked() -> Iterator[None]:
    """Block SIGINT in this thread: processes started in the block inherit it blocked.

    A worker started with the default disposition raises KeyboardInterrupt
    wherever a Ctrl-C to the process group finds it (its imports, a frame) and
    prints a traceback; blocked (``exec`` keeps the mask, Python does not
    unblock it), the signal never reaches it, and the parent, which handles it,
    terminates it. Not around the pool's constructor: starting the resource
    tracker unblocks SIGINT again.
    """
    old_mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old_mask)


def _tracked(marker_dir: str, index: int, fn: Callable[..., Any], *args):
    """Run ``fn(*args)`` in a worker, leaving ``<marker_dir>/<pid>`` (holding ``index``)
    while it runs: after a worker's death the file says which task it had."""
    mark = os.path.join(marker_dir, str(os.getpid()))
    with open(mark + ".tmp", "w") as fh:
        fh.write(str(index))
    os.replace(mark + ".tmp", mark)
    try:
        return fn(*args)
    finally:
        with contextlib.suppress(OSError):
            os.unlink(mark)


def _death_reason(exitcode: int | None) -> str:
    if exitcode is None:
        return "its worker process died"
    if exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        return f"its worker process was killed by {name}"
    return f"its worker process exited with code {exitcode}"


def _check_jobs(jobs) -> int:
    try:
        n = int(jobs)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"jobs must be an integer, got {jobs!r}") from None
    if not 1 <= n <= MAX_JOBS:
        raise ValueError(f"jobs must be in [1, {MAX_JOBS}], got {jobs!r}")
    return n


class _Round:
    """One pool and the tasks submitted to it (rebuilt after a worker's death)."""

    def __init__(self, fn, tasks: dict[int, tuple], jobs: int, opencv: bool, marker_dir):
        self.ex = None
        self.procs: dict = {}
        try:
            # the workers start (on submit, up to ``jobs``) with Ctrl-C blocked, and this
            # process acts on Ctrl-C and SIGTERM once all of them are started and known
            with _signals_deferred():
                self.ex = ProcessPoolExecutor(max_workers=min(jobs, max(len(tasks), 1)),
                                              mp_context=mp.get_context("spawn"),
                                              initializer=worker_init,
                                              initargs=(os.getpid(), opencv))
                with _sigint_blocked():
                    if marker_dir is None:
                        self.futs = {self.ex.submit(fn, *t): i for i, t in tasks.items()}
                    else:
                        self.futs = {self.ex.submit(_tracked, marker_dir, i, fn, *t): i
                                     for i, t in tasks.items()}
                self.procs = dict(getattr(self.ex, "_processes", None) or {})
        except BaseException:  # a signal acted on as the block ends: no worker is left
            self.stop()
            raise

    def stop(self) -> None:
        """Cancel what is queued and end the workers now (they are told, not waited for)."""
        ex = self.ex
        if ex is None:
            return
        procs = list((getattr(ex, "_processes", None) or {}).values()) or \
            list(self.procs.values())                                  # shutdown drops them
        manager = getattr(ex, "_executor_manager_thread", None)      # and this one
        ex.shutdown(wait=False, cancel_futures=True)
        for proc in procs:
            with contextlib.suppress(Exception):
                proc.terminate()
        # let the pool's manager thread see its workers gone and close its wakeup
        # pipe now: if it did so during interpreter exit, CPython 3.11's exit hook
        # could write to the pipe as it closes ("Exception ignored ... Bad file
        # descriptor", a traceback after the one-line message)
        if manager is not None and manager.is_alive():
            manager.join(timeout=1.5)
        self.ex = None


def run_in_pool(fn: Callable[..., Any], tasks: Sequence[tuple], *, jobs: int,
                on_result: Callable[[int, Any], None],
                on_error: Callable[[int, BaseException], None] | None = None,
                opencv: bool = True) -> None:
    """Run ``fn(*task)`` for every task in a spawn pool; ``on_result(i, result)`` as each ends.

    Parameters
    ----------
    fn : callable
        Picklable by reference (a module-level function).
    tasks : sequence of tuple
        Positional arguments of each call (picklable).
    jobs : int
        Worker processes, in [1, :data:`MAX_JOBS`].
    on_result : callable
        Called in this process with the task's index and ``fn``'s result, in
        the order the tasks complete.
    on_error : callable, optional
        Called with the task's index and the exception when a task raised an
        ``Exception`` or its worker died (:class:`WorkerDied`, saying how); the
        other tasks go on (after a death on a rebuilt pool, the tasks that were
        in flight with it run again). Without it, the first such failure stops
        the pool and is raised.
    opencv : bool
        Also set OpenCV to one thread in each worker (imports OpenCV there).

    Raises
    ------
    BaseException
        Whatever ``on_result``, a signal (KeyboardInterrupt) or, without
        ``on_error``, a task raised, after the pending tasks were cancelled and
        the workers terminated; results that had arrived are handed to
        ``on_result`` first.
    ValueError
        ``jobs`` out of range.
    """
    import shutil
    import tempfile

    jobs = _check_jobs(jobs)
    pending = dict(enumerate(tasks))
    strikes: dict[int, int] = {}
    marker_dir = tempfile.mkdtemp(prefix="sheetlab-pool.") if on_error is not None else None
    try:
        for _ in range(len(pending) + 3):         # one rebuild per death at most, and spare
            if not pending:
                return
            rnd = _Round(fn, pending, jobs, opencv, marker_dir)
            broken = _collect(rnd, pending, on_result, on_error)
            rnd.stop()
            if not broken:
                return
            _blame(rnd, pending, strikes, marker_dir, on_error)
        raise WorkerDied("the pool's workers keep dying")
    finally:
        if marker_dir is not None:
            shutil.rmtree(marker_dir, ignore_errors=True)


def _collect(rnd: _Round, pending: dict, on_result, on_error) -> bool:
    """Hand over the round's results; True if the pool broke (a worker died)."""
    from concurrent.futures.process import BrokenProcessPool

    broken = False
    try:
        for fu in as_completed(rnd.futs):
            i = rnd.futs[fu]
            try:
                res = fu.result()
            except BrokenProcessPool:
                broken = True                     # the others are done at once: keep going
                continue
            except Exception as exc:
                if on_error is None:
                    raise
                del pending[i]
                on_error(i, exc)
                continue
            del pending[i]
            on_result(i, res)
    except BaseException:  # Ctrl-C, SIGTERM or an error: stop now, not after the queue
        with contextlib.suppress(BaseException):
            for fu, i in rnd.futs.items():      # what had arrived is delivered first
                if i in pending and fu.done() and not fu.cancelled() \
                        and fu.exception() is None:
                    del pending[i]
                    on_result(i, fu.result())
        rnd.stop()
        raise
    return broken


def _blame(rnd: _Round, pending: dict, strikes: dict, marker_dir, on_error) -> None:
    """After a worker's death: fail the task it ran, so the rebuilt pool runs the rest."""
    from concurrent.futures.process import BrokenProcessPool

    in_flight: dict[int, int] = {}              # pid -> task index
    for name in os.listdir(marker_dir) if marker_dir else ():
        path = os.path.join(marker_dir, name)
        with contextlib.suppress(OSError, ValueError):
            if name.isdigit():
                with open(path) as fh:
                    in_flight[int(name)] = int(fh.read())
        with contextlib.suppress(OSError):
            os.unlink(path)
    if on_error is None:
        raise BrokenProcessPool("a worker process died")
    dead = []
    for pid, i in in_flight.items():
        proc = rnd.procs.get(pid)
        code = None
        if proc is not None:
            proc.join(timeout=1.0)
            code = proc.exitcode
        if code != -signal.SIGTERM:               # the pool ends the others with SIGTERM
            dead.append((i, code))
    if not dead:                                # no clear culprit: twice in flight at a death
        for i in in_flight.values():
            strikes[i] = strikes.get(i, 0) + 1
            if strikes[i] >= 2:
                dead.append((i, None))
    for i, code in dead:
        if i in pending:
            del pending[i]
            on_error(i, WorkerDied(f"{_death_reason(code)} while running this task"))
