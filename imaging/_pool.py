"""The worker pool of :func:`imaging.extract.extract_kappa` (``jobs > 1``).

One job: run work units in a ``spawn`` process pool and hand each result back as
it completes (:func:`run_in_pool`), with one numba and OpenCV thread per worker
and a watchdog that ends a worker whose parent is gone (:func:`_worker_init`).
Ctrl-C reaches the parent only: the workers start with SIGINT blocked
(:func:`_sigint_blocked`), this process acts on Ctrl-C and SIGTERM only once
every worker is started and known (:func:`_signals_deferred`), and on any
exception (Ctrl-C, SIGTERM, an error) the queue is cancelled and the workers
are terminated at once, not after the queue.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import threading
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from typing import Any

from ._cv import cv2

__all__ = ["run_in_pool"]


def _worker_init(parent_pid: int | None = None):
    """Pool initializer: one thread per worker (numba and OpenCV), in the worker only;
    and a watchdog that ends the worker when its parent is gone (even SIGKILLed)."""
    import numba

    numba.set_num_threads(1)
    cv2.setNumThreads(1)
    if parent_pid is not None:
        import time

        def watch():
            while os.getppid() == parent_pid:
                time.sleep(0.25)
            os._exit(1)  # orphaned: nobody will read our results

        threading.Thread(target=watch, name="parent-watchdog", daemon=True).start()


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


def run_in_pool(fn: Callable[..., Any], tasks: Sequence[tuple], *, jobs: int,
                on_result: Callable[[int, Any], None]) -> None:
    """Run ``fn(*task)`` for every task in a spawn pool; ``on_result(i, result)`` as each ends.

    Parameters
    ----------
    fn : callable
        Picklable by reference (a module-level function).
    tasks : sequence of tuple
        Positional arguments of each call (picklable).
    jobs : int
        Worker processes.
    on_result : callable
        Called in this process with the task's index and ``fn``'s result, in
        the order the tasks complete.

    Raises
    ------
    BaseException
        Whatever a task, ``on_result`` or a signal raised, after the pending
        tasks were cancelled and the workers terminated.
    """
    ex = None
    try:
        # the workers start (on submit, up to ``jobs``) with Ctrl-C blocked, and this
        # process acts on Ctrl-C and SIGTERM once all of them are started and known
        with _signals_deferred():
            ex = ProcessPoolExecutor(max_workers=int(jobs), mp_context=mp.get_context("spawn"),
                                     initializer=_worker_init, initargs=(os.getpid(),))
            with _sigint_blocked():
                futs = {ex.submit(fn, *task): i for i, task in enumerate(tasks)}
        for fu in as_completed(futs):
            on_result(futs[fu], fu.result())
    except BaseException:  # Ctrl-C, SIGTERM or an error: stop now, not after the queue
        if ex is not None:
            procs = list((getattr(ex, "_processes", None) or {}).values())  # shutdown drops them
            manager = getattr(ex, "_executor_manager_thread", None)      # and this one
            ex.shutdown(wait=False, cancel_futures=True)
            for proc in procs:
                proc.terminate()
            # let the pool's manager thread see its workers gone and close its wakeup
            # pipe now: if it did so during interpreter exit, CPython 3.11's exit hook
            # could write to the pipe as it closes ("Exception ignored ... Bad file
            # descriptor", a traceback after the one-line message)
            if manager is not None and manager.is_alive():
                manager.join(timeout=5.0)
        raise
    ex.shutdown()
