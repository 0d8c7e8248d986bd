"""The worker pool of :func:`imaging.extract.extract_kappa` (``jobs > 1``).

One job: run work units in a ``spawn`` process pool and hand each result back as
it completes (:func:`run_in_pool`), with one numba and OpenCV thread per worker
and a watchdog that ends a worker whose parent is gone (:func:`_worker_init`).
Ctrl-C reaches the parent only: the workers start with SIGINT blocked, and on
any exception (Ctrl-C, SIGTERM, an error) the queue is cancelled and the
workers are terminated at once, not after the queue.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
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
        import threading
        import time

        def watch():
            while os.getppid() == parent_pid:
                time.sleep(0.25)
            os._exit(1)  # orphaned: nobody will read our results

        threading.Thread(target=watch, name="parent-watchdog", daemon=True).start()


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
    ctx = mp.get_context("spawn")
    ex = ProcessPoolExecutor(max_workers=int(jobs), mp_context=ctx,
                             initializer=_worker_init, initargs=(os.getpid(),))
    try:
        # workers start with Ctrl-C blocked (inherited): this process handles it
        # and stops them, instead of each printing its own traceback
        old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            futs = {ex.submit(fn, *task): i for i, task in enumerate(tasks)}
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
        for fu in as_completed(futs):
            on_result(futs[fu], fu.result())
    except BaseException:  # Ctrl-C, SIGTERM or an error: stop now, not after the queue
        ex.shutdown(wait=False, cancel_futures=True)
        for proc in list((getattr(ex, "_processes", None) or {}).values()):
            proc.terminate()
        raise
    ex.shutdown()
